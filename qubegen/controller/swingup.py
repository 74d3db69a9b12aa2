"""Swing-up from hanging for the QUBE-Servo 2: the law, its constants and its modes.

The step from hanging to upright, written as small pure functions of floats
so that the Python reference and the generated C can do the same arithmetic
in the same order (the C copies :func:`swingup_voltage` line by line; every
constant is a field of :class:`SwingUpSpec`, a C struct of doubles).

Inputs per sample: ``theta``, ``alpha`` (rad; ``alpha = 0`` hanging, as the
encoders count, not wrapped) and ``theta_dot``, ``alpha_dot``, the
estimates of the controller's high-pass filters ``50 s / (s + 50)`` (Tustin,
1 ms). Output: the motor voltage, ``|V| <= V_max``.

The law (one sample; ``J = Jp + mp Lp^2 / 4``, ``mgl = mp g Lp / 2``,
``m_c = mp Lp Lr / 2``, ``kappa = m_c / J``, ``w0^2 = mgl / J``)
--------------------------------------------------------------------------

1. Pendulum rate in the inertial sense, ``w = alpha_dot + kappa cos(alpha)
   theta_dot`` (its angular momentum over ``J``: continuous when the arm
   jerks), and the swing energy ``E = mgl (1 - cos alpha) + J/2 (alpha_dot^2
   + lam (w^2 - alpha_dot^2))`` (0 hanging at rest, ``E_up = 2 mgl`` upright
   at rest). ``lam`` mixes the arm-frame energy (``lam = 0``, fooled by arm
   accelerations) and the momentum energy (``lam = 1``, fooled by a spinning
   arm).
2. The arm's *velocity* pumps ``E``: ``dE/dt = theta_dot B + ...``, ``B =
   Dp' kappa cos(alpha) w - m_c sin(alpha) (w0^2 cos(alpha) + w^2)`` (``Dp'
   = dp_weight Dp``: moving with the pendulum through the bottom halves its
   damping loss), on the state predicted ``t_lead`` ahead (``alpha + t_lead
   alpha_dot + t_lead^2/2 a``, ``w + t_lead a``, ``a = -w0^2 sin alpha``):
   the filters lag ``1/omega_f``, an arm reversal takes ``W J_a Rm / (kt
   V_lead)``, ``V_lead = max(V_max, 10 V)``: below the 10 V design cap the
   arm's reversals do not slow as ``1 / V_max`` (measured: the longer lead
   over-pumps, see *Result*).
3. Arm speed reference ``r = W g sat(B / B0)``, energy gain ``g = sat((E_t -
   E) / (band E_up))``, target ``E_t = E_up (1 + margin (1 + cos alpha) / 2
   (1 - margin_ramp f) G)``: higher at the bottom than at the top, it pays
   the damping loss on the way up and asks for no excess at the top. The
   margin is ``margin_loss L + margin_0``, ``L = 2 Dp / (J w0)`` the loss of
   a swing from the bottom to the top over ``E_up`` (``Dp`` times the
   integral of ``alpha_dot`` at ``E_up``, ``4 w0``); it starts at
   ``margin_min`` of itself and grows as ``f`` relaxes, then ``G = 1 +
   margin_grow sat01((n - N_relax) / N_grow)`` gives a pump that stalled
   short of the window more. Above horizontal ``r`` is scaled by ``1 + k_up
   cos alpha``: the arm's centrifugal torque ``c_s sin cos theta_dot^2``
   pulls the pendulum back to 90 degrees, weighing ``c_s / m_c = Lp / (2
   Lr)`` against the pump, so ``k_up = min(k_up_max, k_up_c (c_s /
   m_c)^2)`` (0.30 on the QUBE-Servo 2, 1 on the 24 cm pendulum).
   **Kick from rest**: while ``E < E_kick`` the reference is the relay ``W
   copysign(1, B)``; at rest ``B = +0`` and the arm starts at ``+W``.
4. Arm centring (the cable): ``r -= k_c f theta``; then the braking curve,
   ``-k_soft (theta_soft + theta) <= r <= k_soft (theta_soft - theta)``:
   the arm slows near ``theta_soft`` and cannot pass it, whatever the pump
   asks; then ``r = sat(r, W_max)``. ``f = max(r_min, 1 - n / N_relax)``
   relaxes the centring with the samples ``n`` in swing-up (a stalled pump
   gets more arm travel), and ``W`` grows by ``W_grow (1 - f)``. ``W`` and
   ``W_max`` are multiples of ``w0`` (the arm's swing is ``W / w0`` rad).
   The supervisor's ``scale`` (its cut after refused catches) multiplies
   the margin and, beyond ``W_keep``, the pump's speed: ``W (W_keep + (1 -
   W_keep) scale)``.
5. Arm speed servo through the model: ``a = (r - theta_dot) / tau`` and the
   collocated partial feedback linearisation of the arm (Spong 1995) solves
   the arm row of ``M q'' = f`` for the torque that gives ``theta'' = a``,
   with ``Dr``, the back-EMF and the pendulum's reaction: ``V = Rm/kt [(M11
   - M12^2/J) a - f1 + (M12/J) f2] + km theta_dot``, clipped to ``+-V_max``.

Why this law
------------
Tried first (default parameters, 10 s, 10 V, noise and quantization):
Åström & Furuta's law with ``V = mr Lr Rm u / kt`` (the issue's check):
no catch, peak 2.5 V, nor saturated at 10 V: on this arm ``Dr + kt km /
Rm = 1.7e-3 N m s/rad`` makes the arm a lag of 0.14 s and drains the
hanging mode (damping ratio 0.53). The energy law on the arm
*acceleration* with feedback linearisation and PD centring: Quanser's
damping caught in 0.6 s, the paper's never (the energy stalls at 0.4-0.5
E_up: an arm at 15 rad/s spends 5 V on ``Dr`` and its centrifugal term
holds the pendulum near 90 degrees). Voltage bang-bang on ``sign(alpha_dot
cos alpha)``: no catch on the paper's damping for any of 12 gain sets.
Optimal control (CasADi/IPOPT, 10 V, ``|theta| <= 1``) reaches upright in
2.0 s with a voltage that follows the sign of ``B`` 55 ms ahead in 94 % of
its saturated samples: that is this law. Without the prediction, or with
a voltage relay instead of the speed servo, it spins the arm away
(co-rotation fools the momentum energy); without the relaxation and the
margin ramp the failures are limit cycles at 95-135 degrees or
over-pumped arrivals.

Issue 11's second round (``benchmarks/bench_swingup.py``) made the law
generalise: ``W``, ``W_max`` as multiples of ``w0`` (not of the motor's free
speed, which sent the 24 cm pendulum and the QUBE-Servo 3 into the arm
limit); the margin from the damping loss ``L``; the braking curve; ``k_up``;
the catch at 17 degrees. Its third: the margin's growth ``margin_grow``
(derived from the QUBE-Servo 2 set with Quanser's damping, the law swung
up 80.3 % of ``--damping quanser``, seeds 0, 1, 81.2 %; then 99.7 %, 99.8 %,
with ``W_keep`` 99.6 %, 99.9 %; every other set and range the same or
better), and the supervisor's catch gate with its cut of the margin
(``scale``, see :mod:`qubegen.controller.supervisor`). Its fourth: the cut
slows the pump too (``W_keep``). Tried and dropped: the arm speed to 0 near upright once
the energy suffices; a larger ``W``, a stiffer or growing braking curve,
another lead; an energy mix ``lam`` lower at the top (the QUBE-Servo 3
+-10 % 99.5-99.9 %, but the QUBE-Servo 2's range 94.8-96.7 % and the
light set 84.8-98.5 %: the sets want different mixes); a second
evolution-strategy round on seed 0 (``benchmarks/tune_swingup.py``:
training score 291 -> 270, held-out seeds 1-3 861 -> 884, the draw's
noise).

Result (the whole controller), 1,000 runs each, noise and quantization,
10 s, seeds 0 to 5: 97.4, 97.2, 97.4, 97.5, 98.1, 97.8 % success, catch
median 0.81 s, no fault. Every failure (26 of seed 0) is a pendulum never
caught, with ``Dp >= 4.4e-4`` and a weaker motor, the pump's limit cycle
short of the window at 10 V nearly all the time (11 V: 99.3 %).
The shipped sets, 50 noise seeds: all caught and balanced, catch median
``qube_servo2`` 3.6 s, ``qube_servo3`` 2.4 s, ``long_pendulum`` 2.9 s; the
QUBE-Servo 3 set +-10 %: 99.6-100.0 %. The paper's damping on every run:
51.9 %; Quanser's: 100.0 %. The 24 cm pendulum's set +-10 %: 54.0 % with
these ratios, the law's limit, not physics (optimal control swings 10 of
10 of its failures up to rest, 9 within 2.1 s, with arm swings to the
braking limit); a pendulum heavy for its motor therefore gets its own
ratios (:data:`qubegen.controller.law_ratios.HEAVY_RATIOS`, a larger and
later-braked arm swing): 91.4-94.0 % on seeds 0 to 3.
Below the 10 V cap the lead stays the 10 V one (C batch, seeds 0 and 1,
success with the lead scaled as ``1 / V_max`` -> kept): the QUBE-Servo 3 set
+-10 % (200 runs) at 6 V 0 -> 95.0, 92.5 %, 7 V 0 -> 98.5, 98.5 %, 8 V 6.5,
7.5 -> 99.5, 99.5 %, 9 V 99.0, 96.0 -> 100, 99.5 %; the QUBE-Servo 2's range
(400 runs) at 6 V 0.2 -> 36.0, 35.0 %, 8 V 62.3, 61.5 -> 75.0, 75.5 %, 9 V
(seed 1) 88.5 -> 89.0 %. Above it the scaled lead is kept: the 10 V lead at
12 and 14 V lifts the QUBE-Servo 2's range (99.5 -> 100, 97.5 -> 99.0 %) but
slows the QUBE-Servo 3's catch (median 0.88 -> 1.94 s at 12 V) and costs the
24 cm pendulum 3 % at 14 V.

Assumptions: the model of :mod:`qubegen.model.nonlinear` (``quanser``
variant) with the nominal parameters in the servo; velocities from the
controller's filters only; the arm starts near ``theta = 0`` (the cable's
centre at power-up) and the pendulum near hanging.

The modes (swing-up drives this law, balance the LQR; the filters run in
both, so nothing is initialised at the catch) are the supervisor's,
:mod:`qubegen.controller.supervisor`; the law proposes their windows
(``catch_enter``, ``catch_exit``) and the arm limit :data:`ARM_LIMIT`.
"""
from dataclasses import dataclass
import math

from qubegen.controller.law_ratios import LawRatios, default_ratios
from qubegen.controller.reference import clamp
from qubegen.errors import ParameterError
from qubegen.model.params import Parameters

#: Default swing-up voltage cap in V (``QUBE_SWINGUP_V_MAX``), the issue's <= 10 V.
SWINGUP_V_MAX = 10.0
#: Proposed ``QUBE_ARM_LIMIT`` in rad. The QUBE-Servo 2's arm is stopped by
#: the pendulum module's cable at about +-2.3 rad (TU Darmstadt's
#: ``quanser_robots`` Qube environment: sensor range +-2.3 rad, episodes end
#: at +-2.0 rad, a soft action limiter from 1.5 rad; its calibration drives
#: the arm into both stops). 2.0 rad keeps 0.3 rad (17 degrees) for the fault
#: latch to stop an arm moving at 10 rad/s.
ARM_LIMIT = 2.0


@dataclass(frozen=True)
class SwingUpSpec:
    """The constants of the swing-up law and its modes (SI units, all floats).

    Built by :func:`swingup_spec`; each field's derivation is in its
    comment there. Physical: ``J`` (kg m^2), ``mgl`` (N m), ``E_up`` (J),
    ``m_c`` (kg m^2), ``kappa``, ``w0_sq`` (1/s^2), ``J_a``, ``c_s``
    (kg m^2), ``Dr``, ``Dp`` (N m s/rad), ``Rm_kt`` (V/(N m)), ``km``
    (V s/rad). Design: the rest (see :func:`swingup_spec`).
    """

    V_max: float
    J: float
    mgl: float
    E_up: float
    m_c: float
    kappa: float
    w0_sq: float
    half_J: float
    lam: float
    E_kick: float
    margin_half: float
    margin_ramp: float
    margin_grow: float
    inv_band: float
    t_lead: float
    half_lead_sq: float
    dp_pump: float
    inv_B0: float
    W: float
    W_grow: float
    W_keep: float
    W_max: float
    k_center: float
    r_min: float
    relax_per_sample: float
    n_relax: float
    n_grow: float
    n_max: float
    theta_soft: float
    k_soft: float
    inv_tau: float
    J_a: float
    c_s: float
    Dr: float
    Dp: float
    Rm_kt: float
    km: float
    catch_enter: float
    catch_exit: float
    arm_limit: float
    k_up: float


def swingup_spec(params, v_max=SWINGUP_V_MAX, omega_f=50.0, Ts=1e-3, ratios=None):
    """The :class:`SwingUpSpec` of a parameter set.

    Parameters
    ----------
    params : qubegen.model.params.Parameters
        The nominal model (the servo and the energy use it).
    v_max : float
        Swing-up voltage cap ``QUBE_SWINGUP_V_MAX`` in V, ``0 < v_max``.
    omega_f : float
        Cut-off of the controller's velocity filters in rad/s (the lag the
        prediction makes up for).
    Ts : float
        Sample time in s (the relaxation counts samples).
    ratios : LawRatios, optional
        The design ratios (default: :func:`qubegen.controller.law_ratios.default_ratios`,
        the tuned ones, or the heavy pendulum's below its torque ratio).

    Raises
    ------
    ParameterError
        If ``params`` is not a :class:`Parameters` or a number is out of range.
    """
    if not isinstance(params, Parameters):
        raise ParameterError(f"params: expected Parameters, got {type(params).__name__}")
    for name, value in (("v_max", v_max), ("omega_f", omega_f), ("Ts", Ts)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value) or value <= 0.0:
            raise ParameterError(f"{name}: expected a finite number > 0, got {value!r}")
    q = default_ratios(params, float(v_max)) if ratios is None else ratios
    if not isinstance(q, LawRatios):
        raise ParameterError(f"ratios: expected LawRatios or None, got {type(q).__name__}")
    p = params
    v_max, omega_f, Ts = float(v_max), float(omega_f), float(Ts)
    J = p.Jp + p.mp * p.Lp ** 2 / 4.0       # pendulum inertia about its pivot
    mgl = p.mp * p.g * p.Lp / 2.0           # gravity torque at 90 degrees
    m_c = p.mp * p.Lp * p.Lr / 2.0          # arm-pendulum coupling (M12 / cos alpha)
    w0_sq = mgl / J                         # hanging frequency^2 with the arm held
    J_a = p.Jr + p.mp * p.Lr ** 2           # arm inertia with the pendulum at its tip
    torque_lead = p.kt * max(v_max, SWINGUP_V_MAX) / p.Rm  # stall torque the lead assumes
    w0 = math.sqrt(w0_sq)
    loss = 2.0 * p.Dp / (J * w0)            # damping loss bottom to top, over E_up
    c_s = p.mp * p.Lp ** 2 / 4.0            # the centrifugal coefficient of the pendulum
    W = q.w * w0                            # arm speed amplitude of the pump
    t_lead = 1.0 / omega_f + W * J_a / torque_lead + q.lead_extra  # filter lag + reversal time
    n_relax, n_grow = float(math.ceil(q.t_relax / Ts)), float(math.ceil(q.t_grow / Ts))
    return SwingUpSpec(
        V_max=v_max, J=J, mgl=mgl, E_up=2.0 * mgl, m_c=m_c, kappa=m_c / J, w0_sq=w0_sq,
        half_J=0.5 * J, lam=q.lam,
        E_kick=q.e_kick * 2.0 * mgl,        # below it the relay kicks
        margin_half=0.5 * (q.margin * loss + q.margin_0),  # E_t of step 3
        margin_ramp=1.0 - q.margin_min,     # the margin starts at q.margin_min of itself
        inv_band=1.0 / (q.band * 2.0 * mgl),  # energy gain slope, 1/J
        t_lead=t_lead, half_lead_sq=0.5 * t_lead * t_lead,
        dp_pump=q.dp_weight * p.Dp * (m_c / J),  # Dp' kappa of B
        inv_B0=1.0 / (q.b0 * m_c * w0_sq),  # relay's linear zone
        W=W, W_grow=q.w_grow, W_keep=q.w_keep, W_max=q.w_max * w0,
        k_center=q.k_center * w0,           # 1/s: arm centring rate
        r_min=q.r_min, relax_per_sample=Ts / q.t_relax, n_relax=n_relax, margin_grow=q.margin_grow,
        n_grow=n_grow, n_max=n_relax + n_grow,  # the swing-up count saturates at n_max
        theta_soft=q.theta_soft, k_soft=q.k_soft * w0,
        inv_tau=omega_f / q.tau_omega_f,    # 1/tau of the arm speed servo
        J_a=J_a, c_s=c_s, Dr=p.Dr, Dp=p.Dp, Rm_kt=p.Rm / p.kt, km=p.km,
        catch_enter=q.catch_enter, catch_exit=q.catch_exit, arm_limit=ARM_LIMIT,
        k_up=min(q.k_up_max, q.k_up * (c_s / m_c) ** 2))  # c_s / m_c = Lp / (2 Lr) for a rod


def pendulum_rate(spec, alpha, theta_dot, alpha_dot):
    """``w = alpha_dot + kappa cos(alpha) theta_dot`` in rad/s (momentum over ``J``)."""
    return alpha_dot + spec.kappa * math.cos(alpha) * theta_dot


def swing_energy(spec, alpha, alpha_dot, w):
    """``E = mgl (1 - cos alpha) + J/2 (alpha_dot^2 + lam (w^2 - alpha_dot^2))`` in J."""
    ad2 = alpha_dot * alpha_dot
    return spec.mgl * (1.0 - math.cos(alpha)) + spec.half_J * (ad2 + spec.lam * (w * w - ad2))


def pump_sensitivity(spec, alpha, alpha_dot, w):
    """``B`` (N m s) of the state predicted ``t_lead`` ahead: ``dE/dt`` per unit arm speed."""
    acc = -spec.w0_sq * math.sin(alpha)
    a_p = alpha + spec.t_lead * alpha_dot + spec.half_lead_sq * acc
    w_p = w + spec.t_lead * acc
    c_p = math.cos(a_p)
    return spec.dp_pump * c_p * w_p - spec.m_c * math.sin(a_p) * (spec.w0_sq * c_p + w_p * w_p)


def relax_factor(spec, n):
    """Centring factor ``f = max(r_min, 1 - n relax_per_sample)`` after ``n`` swing-up samples."""
    f = 1.0 - n * spec.relax_per_sample
    return spec.r_min if f < spec.r_min else f


def margin_growth(spec, n):
    """``1 + margin_grow h`` after ``n`` samples, ``h = (n - n_relax) / n_grow`` within [0, 1]."""
    h = (n - spec.n_relax) / spec.n_grow
    if h < 0.0:
        h = 0.0
    elif h > 1.0:
        h = 1.0
    return 1.0 + spec.margin_grow * h


def arm_speed_reference(spec, theta, alpha, theta_dot, alpha_dot, f, growth=1.0, scale=1.0):
    """The arm speed reference ``r`` in rad/s (steps 1-4); ``scale`` (the supervisor's cut)
    multiplies the margin and the pump's speed beyond ``W_keep``."""
    w = pendulum_rate(spec, alpha, theta_dot, alpha_dot)
    E = swing_energy(spec, alpha, alpha_dot, w)
    B = pump_sensitivity(spec, alpha, alpha_dot, w)
    W = spec.W * (1.0 + spec.W_grow * (1.0 - f)) * (spec.W_keep + (1.0 - spec.W_keep) * scale)
    if E < spec.E_kick:
        r = math.copysign(W, B)
    else:
        c = math.cos(alpha)
        E_t = spec.E_up * (1.0 + spec.margin_half * scale * (1.0 + c)
                           * (1.0 - spec.margin_ramp * f) * growth)
        r = W * clamp((E_t - E) * spec.inv_band, 1.0) * clamp(B * spec.inv_B0, 1.0)
        if c < 0.0:
            r *= 1.0 + spec.k_up * c  # less arm speed above horizontal: its centrifugal pull
    r -= spec.k_center * f * theta
    if r > spec.k_soft * (spec.theta_soft - theta):
        r = spec.k_soft * (spec.theta_soft - theta)  # the braking curve of the arm limit
    elif r < -spec.k_soft * (spec.theta_soft + theta):
        r = -spec.k_soft * (spec.theta_soft + theta)
    return clamp(r, spec.W_max)


def arm_voltage(spec, alpha, theta_dot, alpha_dot, accel):
    """Voltage for the arm acceleration ``accel`` (rad/s^2) by the model, unclipped (step 5)."""
    s = math.sin(alpha)
    c = math.cos(alpha)
    m12 = spec.m_c * c
    m12_j = m12 / spec.J
    m_eff = spec.J_a + spec.c_s * s * s - m12 * m12_j
    f1 = -spec.Dr * theta_dot + spec.m_c * s * alpha_dot * alpha_dot \
        - 2.0 * spec.c_s * s * c * alpha_dot * theta_dot
    f2 = -spec.Dp * alpha_dot - spec.mgl * s + spec.c_s * s * c * theta_dot * theta_dot
    return spec.Rm_kt * (m_eff * accel - f1 + m12_j * f2) + spec.km * theta_dot


def swingup_voltage(spec, theta, alpha, theta_dot, alpha_dot, n, scale=1.0):
    """The swing-up voltage (V, ``|V| <= V_max``) after ``n`` samples, cut by ``scale``."""
    f = relax_factor(spec, n)
    r = arm_speed_reference(spec, theta, alpha, theta_dot, alpha_dot, f, margin_growth(spec, n),
                            scale)
    accel = (r - theta_dot) * spec.inv_tau
    return clamp(arm_voltage(spec, alpha, theta_dot, alpha_dot, accel), spec.V_max)
