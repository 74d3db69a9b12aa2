"""The swing-up law's design ratios: the dimensionless numbers :func:`qubegen.controller.swingup.swingup_spec` scales by the parameter set.

Kept apart from the law so that a tuner (``benchmarks/tune_swingup.py``) or
an owner can change them as data: a :class:`LawRatios` is checked when it
is made, and the law derives every constant of ``QUBE_SWINGUP_*`` from it
and the model. Two sets ship: the tuned ``LawRatios()`` and
:data:`HEAVY_RATIOS` for a pendulum heavy for its motor
(:func:`default_ratios` picks one by :func:`torque_ratio`).
"""
from dataclasses import dataclass, fields
import math

from qubegen.errors import ParameterError


@dataclass(frozen=True)
class LawRatios:
    """The law's design ratios (dimensionless unless stated); :func:`swingup_spec` scales them.

    Most were tuned by a (1+1) evolution strategy on the Monte Carlo batch of
    ``benchmarks/bench_swingup.py`` and the three shipped sets from hanging;
    ``k_up`` was raised by hand, ``margin_grow`` and ``t_grow`` come from a
    grid search, ``w_keep`` from a sweep (``benchmarks/tune_swingup.py
    --check``, which also runs the strategy again over all of them).
    """

    w: float = 0.808            # W / w0: the pump's arm swing, rad
    w_max: float = 1.874        # W_max / w0
    b0: float = 0.0131          # B0 / (m_c w0^2): width of the relay's linear zone
    lead_extra: float = -0.00083  # s, added to the filter lag and the reversal time
    tau_omega_f: float = 0.561  # tau * omega_f: the servo is about twice as fast as the filter
    margin: float = 1.158       # margin per unit of the damping loss L = 2 Dp / (J w0)
    margin_0: float = 0.439     # margin beyond the damping loss (the arm's drain, centrifugal pull)
    margin_min: float = 0.626   # fraction of the margin on entering swing-up (f = 1)
    band: float = 0.0295        # the energy gain saturates at E_t -+ band E_up
    lam: float = 1.0            # energy mix: 0 arm frame, 1 momentum
    dp_weight: float = 0.559    # weight of the damping term of B
    e_kick: float = 0.01        # kick below E_kick = 0.01 E_up (a swing of 11 degrees)
    k_center: float = 0.5955    # k_c / w0 (1/s per rad/s)
    theta_soft: float = 1.5     # rad, where the braking curve stops the arm
    k_soft: float = 0.619       # k_soft / w0: slope of the braking curve, 1/s per rad/s
    t_relax: float = 3.03       # s, centring relaxed to r_min after this long in swing-up
    margin_grow: float = 0.6    # then the margin grows by this fraction over t_grow
    t_grow: float = 2.0         # s (a grid search on light-damping sets: 0.3 is too little)
    r_min: float = 0.2          # smallest centring factor
    w_grow: float = 0.3         # W grows by this fraction as the centring relaxes
    w_keep: float = 0.3         # share of W that refused catches leave the pump, in [0, 1]
    k_up: float = 0.51          # k_up / (c_s / m_c)^2 (the search's 0.478, raised: 1 at 24 cm)
    k_up_max: float = 1.0       # k_up at most: no pumping at upright
    catch_enter: float = math.radians(17.0)  # inside the paper's 20 degrees: fast arrivals go on
    catch_exit: float = math.radians(30.0)   # hysteresis: a fall is 10 degrees past it

    def __post_init__(self):
        for item in fields(self):
            value = getattr(self, item.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value):
                raise ParameterError(f"ratios.{item.name}: expected a finite number, got {value!r}")
            object.__setattr__(self, item.name, float(value))  # frozen: the dataclass idiom
        for name in ("b0", "tau_omega_f", "band", "t_relax", "t_grow"):  # divisors
            if not getattr(self, name) > 0.0:
                raise ParameterError(
                    f"ratios.{name}: expected a number > 0, got {getattr(self, name)!r}")
        if not 0.0 <= self.w_keep <= 1.0:
            raise ParameterError(f"ratios.w_keep: expected a number in [0, 1], got {self.w_keep!r}")


#: The ratios for a pendulum heavy for its motor: the pump swings the arm
#: further and faster (``w`` 1.3 instead of 0.808) and brakes it later
#: (``k_soft`` 1.5); ``lead_extra`` -0.03 s keeps the prediction lead near
#: the tuned one (60 against 63 ms on the 24 cm pendulum), which the larger
#: arm speed's longer reversal time would otherwise lengthen. Optimal control
#: brings such pendulums up with arm swings to the braking limit at 9-16
#: rad/s, which the tuned ratios do not allow. Found by a grid search on the
#: 24 cm pendulum's set +-10 % (seed 0), checked on seeds 1-3 (C batch, 500
#: runs each): 93.8, 91.4, 94.0, 93.4 % against 54.0, 49.2, 54.8, 56.6 %.
#: On the QUBE-Servo 2 they would cost 5 % (its range 97.4 -> 92.3 %, 27 arm-limit
#: faults per 1,000: their arm travel), hence two sets.
HEAVY_RATIOS = LawRatios(w=1.3, k_soft=1.5, lead_extra=-0.03)

#: Below this motor-to-gravity torque ratio (:func:`torque_ratio`) a pendulum
#: is heavy. The shipped sets at 10 V: the 24 cm pendulum 1.06, the QUBE-Servo
#: 2 3.27, the QUBE-Servo 3 3.68. The ratio is that of the set the controller
#: is designed for (and its swing-up cap), not of the unit it meets.
HEAVY_TORQUE_RATIO = 2.0


def torque_ratio(params, v_max):
    """The motor's stall torque at ``v_max`` (V), ``kt v_max / Rm``, over the gravity torque at 90
    degrees, ``mp g Lp / 2`` (dimensionless), of a :class:`qubegen.model.params.Parameters`."""
    p = params
    return (p.kt * v_max / p.Rm) / (p.mp * p.g * p.Lp / 2.0)


def default_ratios(params, v_max):
    """:data:`HEAVY_RATIOS` below :data:`HEAVY_TORQUE_RATIO`, else the tuned ``LawRatios()``."""
    return HEAVY_RATIOS if torque_ratio(params, v_max) < HEAVY_TORQUE_RATIO else LawRatios()
