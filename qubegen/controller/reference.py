"""The reference digital balance controller, in plain Python.

:class:`ReferenceController` is the specification of the generated C
controller (``templates/qube_controller.c.j2``): the C does the same
arithmetic in the same order, so the double build agrees with it to the last
bit (the tests allow 1e-12 V). Read this module to know what the C does.

One step per sample at ``Ts``:

1. **Inputs.** ``theta`` and ``alpha`` as the encoders report them (rad,
   ``alpha = 0`` hanging, not wrapped) and the reference ``theta_ref`` (rad).
2. **Bad input.** An input with ``|value| > ANGLE_LIMIT`` (1e6 rad, see
   :data:`ANGLE_LIMIT` for why) or not finite makes the sample bad: the
   step returns 0 V, the status is exactly ``FLAG_BAD_INPUT``, and the
   sample does not enter the filter state; only the count of consecutive
   bad samples grows (it saturates at ``max_gap + 1``).
3. **Velocity estimates.** The high-pass filters ``omega_f s / (s + omega_f)``
   (the paper's eq (27)) act on the *raw* measured angles, so a step of the
   reference or a wrap of the angle error never kicks them. Both
   discretizations are the recursion

   .. math:: v_k = a v_{k-1} + b (y_k - y_{k-1})

   with (``w = omega_f``, ``T = Ts``)

   * Tustin (bilinear, the default): ``a = (2 - w T) / (2 + w T)``,
     ``b = 2 w / (2 + w T)``;
   * backward Euler (``s = (1 - z^-1) / T``): ``a = 1 / (1 + w T)``,
     ``b = w / (1 + w T)``.

   ``y_{k-1}`` and ``v_{k-1}`` are those of the last accepted sample. If at
   most ``max_gap`` (:func:`filter_max_gap`, 20 samples for the paper's
   filter) bad samples came since, the filters continue, seeing the gap's
   motion as one sample's. Otherwise, and on the first sample after
   init/reset, they *restart* at rest at the new sample:
   ``y_{k-1} = y_k``, ``v_{k-1} = 0``, so both estimates are 0.
4. **State and command.** ``x = [theta - theta_ref, wrap(alpha - pi),
   theta_dot_est, alpha_dot_est]`` and
   ``u = -(K0 x0 + K1 x1 + K2 x2 + K3 x3)``, summed left to right.
5. **Overflow (all or nothing).** If continuing made either velocity
   estimate or ``u`` non-finite (not for in-bound inputs and moderate
   gains, but the check stays), both filters restart as in 3 and ``u`` is
   computed again; if even that ``u`` is not finite (absurd gains) the
   sample is bad as in 2. So a sample that a freshly reset controller
   accepts is accepted after any history: the controller never locks
   itself out.
6. **Balance window.** Otherwise the new filter state is kept. If
   ``|wrap(alpha - pi)| > window`` the output is 0 V and the status is
   ``FLAG_OUT_OF_WINDOW``.
7. **Integral action** (only with ``spec.K_i``, ``--method lqi``). Otherwise
   the integrator ``z`` (rad s) first takes the reference's feed: ``z``
   grows by ``integral_feed`` (s) times the change of the arm reference
   since the last balance sample (none on the first), which keeps a
   reference step from exciting the integrator's slow mode (without it a
   step of ``theta_ref`` overshoots, since the error's integral over the
   response must come back to 0; :mod:`qubegen.design.lqi`). The command
   is ``v = u - K_i z``. If ``-V_max <= v <= V_max`` (the output will not
   saturate), the integrator advances by forward Euler,
   ``z <- z + Ts e_theta`` with ``e_theta = theta - theta_ref``. After
   each update ``z`` is clamped to ``+-V_max / |K_i|``
   (:func:`integral_limit`), so ``|K_i z| <= V_max``. The integrator stops
   (anti-windup) while the output saturates, outside the balance window
   (step 6) and on bad input; init/reset sets ``z = 0`` and forgets the
   reference. Forward Euler means ``u_k`` depends on the errors of earlier
   samples only, the sampled twin of the design's integrator.
8. **Saturation.** The status is ``FLAG_BALANCING``; ``u`` (``v`` with
   integral action) beyond ``+-V_max`` is clipped to it and
   ``FLAG_SATURATED`` is added.

So the output is always finite with ``|u| <= V_max``, whatever is fed.

A spec with a supervisor is the whole controller: the same filters,
balance law and bad-input rule inside the state machine of
:mod:`qubegen.controller.supervisor` (swing-up, catch, faults).
"""
import math

from qubegen.errors import ParameterError
from qubegen.controller.spec import (FLAG_BAD_INPUT, FLAG_BALANCING, FLAG_OUT_OF_WINDOW,
                          FLAG_SATURATED, ControllerSpec)

#: pi as a double; the C code uses the same literal.
PI = math.pi
#: 2 pi as a double (exactly twice ``PI``); the C code uses the same literal.
TWO_PI = 2.0 * math.pi
#: Bound on ``|theta|``, ``|alpha|`` and ``|theta_ref|`` in rad; beyond it an
#: input is bad. The encoders count from power-up, not wrapped: the arm
#: turns a few turns at most (its cable), the pendulum may wind on, but
#: 1e6 rad (159,000 turns) is hours of spinning, so no real reading is
#: refused; and with moderate gains in-bound inputs keep every operation
#: finite (a velocity estimate is at most ``2 ANGLE_LIMIT / Ts`` for a
#: filter pole ``a >= 0``).
#: 1e6 is exact in float too, where its quantum is 0.0625 rad.
ANGLE_LIMIT = 1e6
#: Largest :func:`filter_max_gap`, so that the gap count ``max_gap + 1``
#: fits the C ``unsigned`` of any C99 compiler (at least 16 bits).
MAX_GAP_LIMIT = 65534


def filter_coefficients(spec):
    """Coefficients ``(a, b)`` of the discrete velocity filter ``v_k = a v_{k-1} + b (y_k - y_{k-1})``.

    Parameters
    ----------
    spec : ControllerSpec
        Supplies ``omega_f`` (rad/s), ``Ts`` (s) and ``discretization``.

    Returns
    -------
    a : float
        Pole of the discrete filter (dimensionless).
    b : float
        Gain on the angle increment, in 1/s.
    """
    w_t = spec.omega_f * spec.Ts
    if spec.discretization == "tustin":
        return (2.0 - w_t) / (2.0 + w_t), 2.0 * spec.omega_f / (2.0 + w_t)
    return 1.0 / (1.0 + w_t), spec.omega_f / (1.0 + w_t)


def filter_max_gap(spec):
    """Most consecutive bad samples across which the velocity filters continue.

    At a constant velocity ``V`` the filter is at ``v = V``, and ``b Ts = 1 - a``.
    Continuing across ``n`` missed samples sees ``(n + 1) V Ts`` as one
    increment and errs by ``n (1 - a) V``; restarting at rest errs by ``V``;
    both errors then decay alike, as ``a^k``. So the filters continue while
    ``n (1 - a) <= 1``: the gap is ``floor(1 / (1 - a))``, about the filter's
    time constant ``1 / (omega_f Ts)`` in samples (20 for 50 rad/s at 1 kHz).

    Parameters
    ----------
    spec : ControllerSpec

    Returns
    -------
    int
        ``floor(1 / (1 - a))`` with ``a`` of :func:`filter_coefficients`,
        at most :data:`MAX_GAP_LIMIT` (also when ``a`` rounds to 1).
    """
    a, _ = filter_coefficients(spec)
    one_minus_a = 1.0 - a
    if one_minus_a * MAX_GAP_LIMIT <= 1.0:
        return MAX_GAP_LIMIT
    return int(1.0 / one_minus_a)


def integral_limit(spec):
    """The bound on ``|z|`` of the integrator, ``V_max / |K_i|`` (rad s); None without ``K_i``."""
    return None if spec.K_i is None else spec.V_max / abs(spec.K_i)


def wrap_angle(x):
    """``x - 2 pi k`` in ``[-pi, pi)``, computed exactly for any finite ``x``.

    ``fmod`` is exact, and the one correction by ``2 pi`` is exact as well
    (Sterbenz: both operands lie within a factor 2 of each other), so the
    result is the exact remainder of ``x`` modulo the double ``TWO_PI``;
    huge angles such as 1e308 are handled without loss. The C code uses
    ``fmod`` (``fmodf`` in the float build) the same way.

    Parameters
    ----------
    x : float
        A finite angle in rad.

    Returns
    -------
    float
        The wrapped angle in rad, ``-PI <= result < PI``.
    """
    r = math.fmod(x, TWO_PI)
    if r >= PI:
        r -= TWO_PI
    elif r < -PI:
        r += TWO_PI
    return r


class ReferenceController:
    """The discrete controller of :mod:`qubegen.controller.reference`, one step per sample.

    With ``spec.supervisor`` set it is the whole controller of
    :mod:`qubegen.controller.supervisor` (swing-up, catch, balance, faults);
    its balance and its filters are the ones documented here.

    Parameters
    ----------
    spec : ControllerSpec
        Gain, sample time, filter, saturation and window (and supervisor).

    Attributes
    ----------
    spec : ControllerSpec
        The specification this controller implements.
    """

    def __init__(self, spec):
        if not isinstance(spec, ControllerSpec):
            raise ParameterError(
                f"spec: expected a ControllerSpec, got {type(spec).__name__}")
        self.spec = spec
        self._a, self._b = filter_coefficients(spec)
        self._max_gap = filter_max_gap(spec)
        self._z_max = integral_limit(spec)
        self._supervisor = None
        if spec.supervisor is not None:
            from qubegen.controller.supervisor import Supervisor  # it builds on this module
            self._supervisor = Supervisor(spec)
        self.reset()

    def reset(self):
        """Forget all samples: the next accepted sample starts the filters at rest.

        The whole controller also clears its mode and any latched fault.
        """
        self._missed = self._max_gap + 1  # as after a long outage: restart
        self._theta_prev = 0.0
        self._alpha_prev = 0.0
        self._theta_dot = 0.0
        self._alpha_dot = 0.0
        self._status = 0
        self._reset_integral()  # the integral of the arm error (with K_i), rad s
        if self._supervisor is not None:
            self._supervisor.reset()

    @property
    def status(self):
        """int: bit flags (``FLAG_*`` of :mod:`qubegen.controller.spec`) of the last step; 0 after reset."""
        return self._status

    @property
    def fault(self):
        """int: the latched fault (``FAULT_*`` bits), 0 if none; always 0 balance-only."""
        return 0 if self._supervisor is None else self._supervisor.fault

    def step(self, theta, alpha, theta_ref):
        """Process one sample and return the motor voltage.

        Parameters
        ----------
        theta : float
            Measured arm angle in rad.
        alpha : float
            Measured pendulum angle in rad, 0 hanging, as the encoder reports it.
        theta_ref : float
            Reference arm angle in rad.

        Returns
        -------
        float
            Motor voltage in V: finite, ``|u| <= V_max``; 0 V on bad input
            or outside the balance window (see the module docstring).
        """
        theta, alpha, theta_ref = float(theta), float(alpha), float(theta_ref)
        if self._supervisor is not None:
            return self._supervisor.step(self, theta, alpha, theta_ref)
        if not (_in_bound(theta) and _in_bound(alpha) and _in_bound(theta_ref)):
            return self._reject()
        e_theta = theta - theta_ref
        e_alpha = wrap_angle(alpha - PI)
        u = self._accept(theta, alpha, e_theta, e_alpha)
        if u is None:
            return self._reject()
        return self._output(e_alpha, u, e_theta, theta_ref)

    def _accept(self, theta, alpha, e_theta, e_alpha):
        """Steps 3-5: the filters and ``u = -K x``; None if the sample is bad (state untouched)."""
        restart = self._missed > self._max_gap
        if not restart:
            theta_dot = self._a * self._theta_dot + self._b * (theta - self._theta_prev)
            alpha_dot = self._a * self._alpha_dot + self._b * (alpha - self._alpha_prev)
            u = self._command(e_theta, e_alpha, theta_dot, alpha_dot)
            restart = not (math.isfinite(theta_dot) and math.isfinite(alpha_dot)
                           and math.isfinite(u))
        if restart:
            theta_dot = 0.0
            alpha_dot = 0.0
            u = self._command(e_theta, e_alpha, theta_dot, alpha_dot)
            if not math.isfinite(u):
                return None

        self._missed = 0
        self._theta_prev = theta
        self._alpha_prev = alpha
        self._theta_dot = theta_dot
        self._alpha_dot = alpha_dot
        return u

    def _command(self, e_theta, e_alpha, theta_dot, alpha_dot):
        """The unclipped ``u = -K x``, summed left to right as the C does."""
        k = self.spec.K
        return -(k[0] * e_theta + k[1] * e_alpha + k[2] * theta_dot + k[3] * alpha_dot)

    def _integral_action(self, u, e_theta, reference):
        """Step 7: ``u - K_i z`` and the integrator's update (``u`` itself without K_i).

        ``reference`` is the arm reference of ``e_theta`` (rad): its change
        since the last call feeds ``z``.
        """
        k_i = self.spec.K_i
        if k_i is None:
            return u
        if self._z_reference is None:  # the first balance sample: nothing to feed
            self._z_reference = reference
        z = clamp(self._z + self.spec.integral_feed * (reference - self._z_reference),
                  self._z_max)
        self._z_reference = reference
        v = u - k_i * z
        if -self.spec.V_max <= v <= self.spec.V_max:
            z = clamp(z + self.spec.Ts * e_theta, self._z_max)
        self._z = z
        return v

    def _reset_integral(self):
        """The integrator at 0, its reference forgotten (init; the whole controller off balance)."""
        self._z = 0.0
        self._z_reference = None

    def _output(self, e_alpha, u, e_theta, theta_ref):
        """Balance window, integral action and saturation of an accepted sample; sets the status."""
        if abs(e_alpha) > self.spec.window:
            self._status = FLAG_OUT_OF_WINDOW
            return 0.0
        u = self._integral_action(u, e_theta, theta_ref)
        self._status = FLAG_BALANCING
        if u > self.spec.V_max:
            self._status |= FLAG_SATURATED
            return self.spec.V_max
        if u < -self.spec.V_max:
            self._status |= FLAG_SATURATED
            return -self.spec.V_max
        return u

    def _reject(self):
        """Bad sample: 0 V, only FLAG_BAD_INPUT; the filter state is not touched."""
        self._status = FLAG_BAD_INPUT
        if self._missed <= self._max_gap:  # saturates: one past the gap is restart
            self._missed += 1
        return 0.0


def clamp(x, limit):
    """``x`` limited to ``[-limit, limit]`` (``limit > 0``): two comparisons, no arithmetic,
    as the C's ``clamp``."""
    if x > limit:
        return limit
    if x < -limit:
        return -limit
    return x


def _in_bound(x):
    """``|x| <= ANGLE_LIMIT``; false for NaN and +-Inf as well."""
    return abs(x) <= ANGLE_LIMIT
