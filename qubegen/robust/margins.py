"""Stability margins of the sampled-data loop at the plant input.

All margins are read off ``T(e^{j theta}) = L / (1 + L)``, ``theta = omega Ts``
in ``[0, pi]``, computed from the stable closed loop
(:meth:`qubegen.robust.loop.SampledLoop.complementary`), so nothing is
infinite where the open loop has its pole at ``z = 1``:

* **gain margins** ``[g_lower, g_upper]``: the loop with its gain multiplied
  by any real ``g`` strictly between them is stable. A closed-loop pole is on
  the unit circle at ``g`` exactly where ``1 + g L = 0``, i.e. where ``T`` is
  real and ``g = 1 - 1 / T``; the stable interval around ``g = 1`` is bounded
  by the nearest such ``g`` on each side (at ``theta = 0``, ``T = 1`` gives
  ``g = 0``: without feedback the arm's pole is on the circle);
* **phase margin** (degrees): at each gain crossover ``|L| = 1``
  (equivalently ``Re T = 1/2``) the phase ``arg L + 180``, wrapped to
  ``[-180, 180)``; the one of smallest magnitude is reported (as
  python-control's ``stability_margins`` does);
* **delay margin**: extra plant-input delay that first puts a pole on the unit
  circle, ``min (PM_i mod 360) / omega_i`` over the crossovers, in seconds
  and in samples (MATLAB's discrete-time convention; for whole samples it is
  exact: ``floor`` of it samples keep the loop stable). A delay that is not a
  whole number of samples is not a phase ``e^{-j omega tau}`` of the
  discrete loop but splits the held input between two samples; the
  **exact delay margin** of the sampled-data loop is found on that model
  (:meth:`qubegen.robust.loop.SampledLoop.closed_loop_with_delay`) by a scan
  around the discrete one and bisection on the closed-loop eigenvalues;
* **disk margin** (MATLAB's ``diskmargin``, skew ``sigma = 0``): the loop is
  stable for every complex factor ``F = (1 + delta/2) / (1 - delta/2)``,
  ``|delta| < alpha``, multiplying ``L``, where
  ``alpha = 1 / max_omega |S - 1/2| = 1 / ||(S - T)/2||_inf``,
  ``S = 1 / (1 + L)``. The disk's real-axis intercepts are the disk-based gain
  margin ``[(1 - alpha/2)/(1 + alpha/2), (1 + alpha/2)/(1 - alpha/2)]`` and
  its phase ``+-2 atan(alpha/2)`` the disk-based phase margin.

Crossings are found on a dense grid (:func:`frequency_grid`) and polished
by Brent's method to machine precision; the peak of ``|S - 1/2|`` by a
bounded scalar search around each local maximum of the grid.
"""
from dataclasses import dataclass
import math

import numpy as np
import scipy.optimize

from qubegen.errors import QubegenError
from qubegen.robust.loop import SampledLoop, is_stable, spectral_radius

#: Points of the frequency grid (half logarithmic from 1e-6 pi, half linear).
GRID_POINTS = 4000
#: How many local maxima of |S - 1/2| on the grid are refined.
PEAKS_REFINED = 8
#: A gain factor this close to 0 is 0: at theta = 0, ``1 - 1 / T`` with ``T = 1``
#: up to rounding (without feedback the arm's pole sits on the circle).
ZERO_SCALE = 1e-9
#: A closed-loop pole this close to the unit circle is marginal, not stable: rounding
#: puts the arm's pole of ``K = (0, ...)`` (no feedback of the arm angle) 7e-15 inside
#: it, and a pole at the threshold would decay over 1e6 s at 1 kHz.
MARGINAL = 1e-9
#: Longest delay margin, in samples, the exact delay margin is searched for.
MAX_DELAY_SCAN = 2000


@dataclass(frozen=True)
class DiskMargin:
    """The disk margin of MATLAB's ``diskmargin`` (skew 0).

    Attributes
    ----------
    alpha : float
        Disk size ``1 / max |S - 1/2|``.
    gain_range : tuple of float
        ``(g_min, g_max)``: the disk's real-axis intercepts (``inf`` for ``alpha >= 2``).
    phase_deg : float
        Disk-based phase margin ``2 atan(alpha / 2)`` in degrees.
    frequency : float
        Where ``|S - 1/2|`` peaks, in rad/s.
    """

    alpha: float
    gain_range: tuple
    phase_deg: float
    frequency: float

    def to_json(self):
        """A JSON-ready dict (``inf`` as ``None``)."""
        return {"alpha": self.alpha, "gain_range": [json_number(g) for g in self.gain_range],
                "phase_deg": self.phase_deg, "frequency_rad_s": self.frequency}


@dataclass(frozen=True)
class Margins:
    """Classical and disk margins of a loop (see the module docstring).

    Attributes
    ----------
    gain_margin : tuple of float
        ``(g_lower, g_upper)`` as factors on the loop gain (``inf`` if none).
    gain_margin_frequencies : tuple of float
        Phase-crossover frequencies of the two bounds in rad/s (``nan`` if none).
    phase_margin_deg : float
        Smallest-magnitude phase margin in degrees (``inf`` without crossover).
    crossover_frequency : float
        Its gain-crossover frequency in rad/s.
    delay_margin_s : float
        Extra plant-input delay that destabilises the loop, in seconds.
    delay_margin_samples : float
        The same in samples of ``Ts``.
    delay_margin_exact_s : float
        The continuous delay (any fraction of a sample) that first
        destabilises the sampled-data loop, in seconds (``nan`` if not found).
    disk : DiskMargin
    phase_crossings : tuple of (float, float)
        All ``(frequency rad/s, g)`` where a real gain ``g > 0`` puts a pole on the circle.
    gain_crossovers : tuple of (float, float)
        All ``(frequency rad/s, phase margin deg)`` at ``|L| = 1``.
    """

    gain_margin: tuple
    gain_margin_frequencies: tuple
    phase_margin_deg: float
    crossover_frequency: float
    delay_margin_s: float
    delay_margin_samples: float
    delay_margin_exact_s: float
    disk: DiskMargin
    phase_crossings: tuple
    gain_crossovers: tuple

    def to_json(self):
        """A JSON-ready dict: ``gain_margin``, ``phase_margin_deg``, ``delay_margin_s``, ``disk_margin``, ..."""
        return {
            "gain_margin": [json_number(g) for g in self.gain_margin],
            "gain_margin_frequencies_rad_s": [json_number(w) for w in self.gain_margin_frequencies],
            "gain_margin_db": [json_number(20.0 * math.log10(g)) if g > 0 else None
                               for g in self.gain_margin],
            "phase_margin_deg": json_number(self.phase_margin_deg),
            "crossover_frequency_rad_s": json_number(self.crossover_frequency),
            "delay_margin_s": json_number(self.delay_margin_s),
            "delay_margin_samples": json_number(self.delay_margin_samples),
            "delay_margin_exact_s": json_number(self.delay_margin_exact_s),
            "disk_margin": self.disk.to_json(),
        }


def json_number(value):
    """``value`` for JSON: ``None`` if it is infinite or nan."""
    return float(value) if math.isfinite(value) else None


def frequency_grid(points=GRID_POINTS):
    """Normalised frequencies ``theta = omega Ts`` in ``[0, pi]``, dense at low frequency.

    Half the points are logarithmic from ``1e-6 pi`` (the loop's dynamics
    are slow against 1 kHz, so the interesting part is at small ``theta``),
    half linear up to ``pi``; both ends are included.
    """
    half = max(points // 2, 2)
    grid = np.concatenate(([0.0], np.geomspace(1e-6 * math.pi, math.pi, half),
                           np.linspace(0.0, math.pi, half)))
    return np.unique(grid)


def _sign_change_roots(fun, grid, values):
    """Roots of a real function of ``theta`` between grid points where ``values`` changes sign."""
    roots = []
    for i in np.nonzero(values[:-1] * values[1:] <= 0.0)[0]:
        lo, hi = grid[i], grid[i + 1]
        if values[i] == 0.0:
            roots.append(float(lo))
            continue
        if values[i + 1] == 0.0:
            continue  # the next interval's root
        f_lo, f_hi = fun(lo), fun(hi)  # pointwise: may round apart from the vectorised values
        if f_lo * f_hi < 0.0:
            roots.append(float(scipy.optimize.brentq(fun, lo, hi, xtol=1e-16, rtol=1e-15)))
        else:  # a sign change within rounding: the root is the end nearer zero
            roots.append(float(lo if abs(f_lo) <= abs(f_hi) else hi))
    return sorted(set(roots))


def real_crossings(response, grid=None):
    """Frequencies where a complex response ``G(e^{j theta})`` is real, with its values there.

    Parameters
    ----------
    response : callable
        ``response(theta_array) -> complex array`` (conjugate-symmetric, so
        real at ``theta = 0`` and ``pi``).
    grid : array_like, optional
        Default :func:`frequency_grid`.

    Returns
    -------
    list of (float, float)
        ``(theta, Re G(theta))``, ``theta`` ascending; both ends included.
    """
    grid = frequency_grid() if grid is None else np.asarray(grid, dtype=float)
    values = response(grid)

    def imag(theta):
        return float(np.imag(response(np.array([theta]))[0]))

    # the ends are real by symmetry: their rounding noise must not count as crossings
    thetas = [float(grid[0]), *_sign_change_roots(imag, grid[1:-1], np.imag(values[1:-1])),
              float(grid[-1])]
    reals = np.real(response(np.array(thetas)))
    return list(zip(thetas, reals.tolist()))


def stable_interval(candidates, centre=0.0):
    """``(lower, upper)``: the nearest candidate below and above ``centre`` (``-inf``/``inf`` if none)."""
    below = [c for c in candidates if c < centre]
    above = [c for c in candidates if c > centre]
    return (max(below) if below else -math.inf), (min(above) if above else math.inf)


def require_stable(loop):
    """Raise :class:`QubegenError` unless ``loop`` is a SampledLoop whose closed loop is stable."""
    if not isinstance(loop, SampledLoop):
        raise QubegenError(f"loop: expected a SampledLoop, got {type(loop).__name__}")
    radius = spectral_radius(loop.closed_loop())
    if not radius < 1.0 - MARGINAL:
        raise QubegenError(f"loop: expected a stable closed loop (spectral radius below 1 - "
                           f"{MARGINAL:g}; margins measure a stable loop's distance to "
                           f"instability), got {radius!r}")


def gain_margins(loop, grid=None):
    """``((g_lower, g_upper), (omega_lower, omega_upper), crossings)`` of a stable loop.

    ``crossings`` lists every ``(omega rad/s, g)`` with ``g > 0`` at which the
    loop with its gain times ``g`` has a pole on the unit circle.
    """
    require_stable(loop)
    found = []
    for theta, t in real_crossings(loop.complementary, grid):
        if t != 0.0 and 1.0 - 1.0 / t > ZERO_SCALE:
            found.append((theta / loop.Ts, 1.0 - 1.0 / t))
    # g = 0 (no feedback) leaves the arm's pole on the circle: the interval ends there at least
    lower, upper = stable_interval([g for _, g in found], centre=1.0)
    lower = max(lower, 0.0)
    where = {g: w for w, g in found}
    return ((lower, upper), (where.get(lower, 0.0 if lower == 0.0 else math.nan),
                             where.get(upper, math.nan)), tuple(found))


def gain_crossovers(loop, grid=None):
    """Every ``(omega rad/s, phase margin deg)`` at a gain crossover ``|L| = 1`` (``Re T = 1/2``)."""
    grid = frequency_grid() if grid is None else np.asarray(grid, dtype=float)

    def excess(theta):
        return float(np.real(loop.complementary(np.array([theta]))[0])) - 0.5

    roots = _sign_change_roots(excess, grid, np.real(loop.complementary(grid)) - 0.5)
    out = []
    for theta in roots:
        if theta > 0.0:
            L = loop.loop_gain(np.array([theta]))[0]
            out.append((theta / loop.Ts, float(np.remainder(np.degrees(np.angle(L)), 360.0)
                                               - 180.0)))
    return tuple(out)


def disk_margin(loop, grid=None):
    """The :class:`DiskMargin` of a stable loop (module docstring)."""
    require_stable(loop)
    grid = frequency_grid() if grid is None else np.asarray(grid, dtype=float)

    def size(theta):  # |S - 1/2| = |1/2 - T|
        return np.abs(0.5 - loop.complementary(np.atleast_1d(theta)))

    values = size(grid)
    best_theta, best = float(grid[np.argmax(values)]), float(np.max(values))
    interior = np.nonzero((values[1:-1] >= values[:-2]) & (values[1:-1] >= values[2:]))[0] + 1
    for i in sorted(interior, key=lambda i: -values[i])[:PEAKS_REFINED]:
        found = scipy.optimize.minimize_scalar(lambda t: -size(t)[0], method="bounded",
                                               bounds=(grid[i - 1], grid[i + 1]),
                                               options={"xatol": 1e-13})
        if -found.fun > best:
            best_theta, best = float(found.x), float(-found.fun)
    alpha = 1.0 / best
    return DiskMargin(alpha=alpha, gain_range=disk_gain_range(alpha),
                      phase_deg=math.degrees(2.0 * math.atan(alpha / 2.0)),
                      frequency=best_theta / loop.Ts)


def disk_gain_range(alpha):
    """Real-axis intercepts ``(g_min, g_max)`` of the skew-0 disk of size ``alpha``."""
    g_min = (1.0 - alpha / 2.0) / (1.0 + alpha / 2.0)
    g_max = (1.0 + alpha / 2.0) / (1.0 - alpha / 2.0) if alpha < 2.0 else math.inf
    return (g_min, g_max)


def disk_factor(delta):
    """The factor ``F = (1 + delta/2) / (1 - delta/2)`` of the skew-0 disk (``|delta| <= alpha``)."""
    return (1.0 + delta / 2.0) / (1.0 - delta / 2.0)


def exact_delay_margin(loop, estimate):
    """The smallest continuous plant-input delay (s) that destabilises the loop, near ``estimate``.

    Scans ``estimate +- 2 Ts`` in sixteenths of a sample (on to ``estimate +
    10 Ts`` if needed) for the first unstable delay, then bisects between it
    and the last stable one to 1e-12 s. Whole-sample delays up to ``estimate``
    are stable by the discrete margin, so the scan starts below it.

    Returns
    -------
    float
        Seconds; ``nan`` if ``estimate`` is not finite or no unstable delay is found.
    """
    if not math.isfinite(estimate) or estimate / loop.Ts > MAX_DELAY_SCAN:
        return math.nan
    step = loop.Ts / 16.0
    stable_at = max(estimate - 2.0 * loop.Ts, 0.0)
    tau = stable_at
    while tau <= estimate + 10.0 * loop.Ts:
        if not is_stable(loop.closed_loop_with_delay(tau)):
            low, high = stable_at, tau
            while high - low > 1e-12:
                middle = 0.5 * (low + high)
                low, high = (middle, high) if is_stable(loop.closed_loop_with_delay(middle)) \
                    else (low, middle)
            return 0.5 * (low + high)
        stable_at = tau
        tau += step
    return math.nan


def loop_margins(loop, grid=None):
    """All margins of a stable :class:`qubegen.robust.loop.SampledLoop`.

    Parameters
    ----------
    loop : SampledLoop
    grid : array_like, optional
        Normalised frequencies to search (default :func:`frequency_grid`).

    Returns
    -------
    Margins

    Raises
    ------
    QubegenError
        If the nominal closed loop is unstable.
    """
    (lower, upper), frequencies, crossings = gain_margins(loop, grid)
    crossovers = gain_crossovers(loop, grid)
    if crossovers:
        omega_c, pm = min(crossovers, key=lambda c: abs(c[1]))
        # the delay first rotates the crossover whose (positive) phase reserve lasts least
        delays = [math.radians(p % 360.0 or 360.0) / w for w, p in crossovers]
        delay = min(delays)
    else:
        omega_c, pm, delay = math.nan, math.inf, math.inf
    return Margins(gain_margin=(lower, upper), gain_margin_frequencies=frequencies,
                   phase_margin_deg=pm, crossover_frequency=omega_c,
                   delay_margin_s=delay, delay_margin_samples=delay / loop.Ts,
                   delay_margin_exact_s=exact_delay_margin(loop, delay),
                   disk=disk_margin(loop, grid), phase_crossings=crossings,
                   gain_crossovers=crossovers)
