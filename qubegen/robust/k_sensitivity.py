"""How much the gain K may change before the sampled-data loop goes unstable.

The paper warns that "the stability of the system is sensitive to small
changes in the values in state gain matrix" without a number; these are the
numbers. With the relative change ``k_i -> k_i (1 + delta_i)`` of the
entries ``k`` of the loop's gain (the four of ``K`` and, with integral
action, ``K_i`` as a fifth, labelled ``"K_i"``: the integrator's gain is as
much a number of the C as the others) the closed loop's characteristic
polynomial is affine in ``delta`` (``u = -k f`` enters through the rank-one
``B_0 k M``), and by the matrix determinant lemma a pole sits at ``z`` on
the unit circle exactly where

.. math:: 1 + \\sum_i \\delta_i k_i g_i(z) = 0,
   \\qquad g(z) = M (z I - A_{cl})^{-1} B_0

(:meth:`qubegen.robust.loop.SampledLoop.feature_response`, from the stable
nominal closed loop). So:

* **one gain at a time**: with only ``delta_i``, the condition needs
  ``k_i g_i(z)`` real, and then ``delta_i = -1 / (k_i g_i)``; the stable
  interval of scalings ``1 + delta_i`` around 1 is bounded by the nearest
  such values on each side (:func:`qubegen.robust.margins.real_crossings`);
* **any direction**: at each frequency the condition is two real linear
  equations in ``delta`` (its real and imaginary parts), ``a . delta = -1``,
  ``b . delta = 0`` with ``a + j b = k * g(z)``. Their smallest solution is
  closed-form: in the 2-norm ``1 / |a_perp|`` (``a_perp``: ``a`` minus its
  projection on ``b``), in the max-norm ``max_i |b_i| / sum_k |a_i b_k - a_k
  b_i|`` (LP duality: the dual optimum lies on a ray orthogonal to a column
  of ``[a; b]``). Any perturbation that destabilises must cross the set of
  these solutions, so the smallest over frequency is the exact structured
  distance to instability: every ``delta`` shorter than it keeps the loop
  stable, and the minimiser ``delta*`` puts a pole on the unit circle.
"""
from dataclasses import dataclass
import math

import numpy as np
import scipy.optimize

from qubegen.robust.margins import ZERO_SCALE, frequency_grid, json_number, real_crossings, \
    require_stable, stable_interval


@dataclass(frozen=True)
class GainInterval:
    """The scalings of one entry of K that keep the loop stable (the others fixed).

    Attributes
    ----------
    name : str
        ``"K_theta"``, ``"K_alpha"``, ``"K_theta_dot"``, ``"K_alpha_dot"`` or
        (integral action) ``"K_i"``.
    nominal : float
        The entry of K.
    scale : tuple of float
        ``(s_lower, s_upper)``: stable for the entry times ``s`` with
        ``s_lower < s < s_upper`` (``-inf``/``inf`` where no bound exists).
    gains : tuple of float
        The same interval as values of the entry (ordered low to high).
    frequencies : tuple of float
        Where a pole reaches the unit circle at each end, rad/s (``nan`` if unbounded).
    """

    name: str
    nominal: float
    scale: tuple
    gains: tuple
    frequencies: tuple

    def to_json(self):
        """A JSON-ready dict (``inf`` as ``None``)."""
        return {"name": self.name, "nominal": self.nominal,
                "scale": [json_number(s) for s in self.scale],
                "gains": [json_number(g) for g in self.gains],
                "frequencies_rad_s": [json_number(w) for w in self.frequencies]}


@dataclass(frozen=True)
class KSensitivity:
    """Stability of the loop under changes of K (module docstring).

    Attributes
    ----------
    intervals : tuple of GainInterval
        One per entry of K, then one for ``K_i`` with integral action.
    radius_2 : float
        Smallest ``||delta||_2`` (relative changes) that destabilises.
    direction_2 : tuple of float
        That ``delta`` (one entry per interval): ``K (1 + delta)`` has a pole
        on the unit circle.
    frequency_2 : float
        Where that pole is, rad/s.
    radius_inf : float
        Smallest ``max_i |delta_i|`` that destabilises: every gain off by less
        than this fraction, in any combination, keeps the loop stable.
    direction_inf : tuple of float
    frequency_inf : float
    """

    intervals: tuple
    radius_2: float
    direction_2: tuple
    frequency_2: float
    radius_inf: float
    direction_inf: tuple
    frequency_inf: float

    def to_json(self):
        """A JSON-ready dict: ``intervals`` and the two radii with their directions."""
        return {"intervals": [i.to_json() for i in self.intervals],
                "radius_2": self.radius_2, "direction_2": list(self.direction_2),
                "frequency_2_rad_s": self.frequency_2,
                "radius_inf": self.radius_inf, "direction_inf": list(self.direction_inf),
                "frequency_inf_rad_s": self.frequency_inf}


def gain_intervals(loop, grid=None):
    """The :class:`GainInterval` of each entry of the loop's gain (K, then K_i) for a stable loop."""
    require_stable(loop)
    out = []
    for i, name in enumerate(loop.gain_names):
        k_i = float(loop.K[i])
        found = []
        if k_i != 0.0:
            def response(theta, i=i):
                return loop.K[i] * loop.feature_response(theta)[:, i]
            for theta, value in real_crossings(response, grid):
                if value != 0.0:
                    scale = 1.0 - 1.0 / value  # s = 1 + delta
                    # at theta = 0 an exact s = 0 (the arm's pole at z = 1 without
                    # K_theta, the integrator's without K_i) comes out as rounding;
                    # keep it exact
                    found.append((theta / loop.Ts, 0.0 if abs(scale) < ZERO_SCALE else scale))
        lower, upper = stable_interval([s for _, s in found], centre=1.0)
        where = {s: w for w, s in found}
        # + 0.0: a bound at scale 0 is the gain 0, not -0
        gains = tuple(sorted((k_i * lower + 0.0, k_i * upper + 0.0))) if k_i else (0.0, 0.0)
        out.append(GainInterval(name=name, nominal=k_i, scale=(lower, upper),
                                gains=gains,
                                frequencies=(where.get(lower, math.nan),
                                             where.get(upper, math.nan))))
    return tuple(out)


def _parts(loop, theta):
    """``a, b`` (real, imaginary parts of ``K * g``), shape (n, entries of K) each."""
    kg = loop.feature_response(theta) * loop.K[None, :]
    return np.real(kg), np.imag(kg)


def _radius_2(a, b):
    """Smallest ||delta||_2 with a.delta = -1 and b.delta = 0, per row (and the delta)."""
    bb = np.sum(b * b, axis=1, keepdims=True)
    # with b = 0 (theta = 0 or pi) only the real equation remains
    proj = np.where(bb > 0.0, np.sum(a * b, axis=1, keepdims=True) / np.where(bb > 0, bb, 1.0),
                    0.0)
    a_perp = a - proj * b
    norm2 = np.sum(a_perp * a_perp, axis=1)
    with np.errstate(divide="ignore"):
        return 1.0 / np.sqrt(norm2), -a_perp / norm2[:, None]


def _radius_inf(a, b):
    """Smallest max|delta_i| with a.delta = -1 and b.delta = 0, per row (closed form)."""
    cross = np.abs(a[:, :, None] * b[:, None, :] - a[:, None, :] * b[:, :, None])
    denominators = np.sum(cross, axis=2)                    # sum_k |a_i b_k - a_k b_i|
    with np.errstate(divide="ignore", invalid="ignore"):
        ratios = np.where(denominators > 0.0, np.abs(b) / denominators, 0.0)
        value = np.max(ratios, axis=1)
        real_only = 1.0 / np.sum(np.abs(a), axis=1)        # b = 0: one equation
    degenerate = np.max(np.abs(b), axis=1) == 0.0
    return np.where(degenerate, real_only, value)


def _minimise(fun, grid):
    """Global minimum of a scalar function of theta: the grid, then bounded refinement."""
    values = fun(grid)
    order = np.argsort(values)[:8]
    best_theta, best = float(grid[order[0]]), float(values[order[0]])
    for i in order:
        lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
        found = scipy.optimize.minimize_scalar(lambda t: fun(np.array([t]))[0], method="bounded",
                                               bounds=(lo, hi), options={"xatol": 1e-13})
        if found.fun < best:
            best_theta, best = float(found.x), float(found.fun)
    return best_theta, best


def _inf_direction(a, b, radius):
    """A ``delta`` with ``max|delta_i| = radius`` solving the two equations (the LP's vertex)."""
    n = a.size
    # variables [delta (n), t]: minimise t with -t <= delta_i <= t
    cost = np.zeros(n + 1)
    cost[-1] = 1.0
    upper = np.hstack([np.vstack([np.eye(n), -np.eye(n)]), -np.ones((2 * n, 1))])
    equal = np.hstack([np.vstack([a, b]), np.zeros((2, 1))])
    found = scipy.optimize.linprog(cost, A_ub=upper, b_ub=np.zeros(2 * n), A_eq=equal,
                                   b_eq=[-1.0, 0.0], bounds=[(None, None)] * (n + 1),
                                   method="highs")
    if not found.success:  # b = 0 exactly: the real equation alone, all entries at the bound
        return tuple(float(-radius * math.copysign(1.0, v)) if v else 0.0 for v in a)
    return tuple(float(v) for v in found.x[:n])


def k_sensitivity(loop, grid=None):
    """The :class:`KSensitivity` of a stable loop.

    Parameters
    ----------
    loop : qubegen.robust.loop.SampledLoop
    grid : array_like, optional
        Normalised frequencies (default :func:`qubegen.robust.margins.frequency_grid`).

    Returns
    -------
    KSensitivity
    """
    intervals = gain_intervals(loop, grid)
    grid = frequency_grid() if grid is None else np.asarray(grid, dtype=float)
    theta_2, radius_2 = _minimise(lambda t: _radius_2(*_parts(loop, t))[0], grid)
    a2, b2 = _parts(loop, np.array([theta_2]))
    direction_2 = tuple(float(v) for v in _radius_2(a2, b2)[1][0])
    theta_inf, radius_inf = _minimise(lambda t: _radius_inf(*_parts(loop, t)), grid)
    a_inf, b_inf = _parts(loop, np.array([theta_inf]))
    direction_inf = _inf_direction(a_inf[0], b_inf[0], radius_inf)
    return KSensitivity(intervals=intervals, radius_2=radius_2, direction_2=direction_2,
                        frequency_2=theta_2 / loop.Ts, radius_inf=radius_inf,
                        direction_inf=direction_inf, frequency_inf=theta_inf / loop.Ts)
