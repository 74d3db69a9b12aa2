"""The swing-up law behind the one narrow interface the whole controller calls.

The law is :mod:`qubegen.controller.swingup` (arm-speed energy pumping on a
predicted state, a kick from rest, arm centring and a braking curve at a soft arm limit, and an
arm speed servo through the model's collocated partial feedback
linearisation; its module docstring says why). The whole controller
(:mod:`qubegen.controller.supervisor`) uses nothing of it but this module:

* :class:`SwingUpSpec`, the law's frozen dataclass of constants (floats,
  derived from the parameter set); it enters the controller's spec and
  hash, and every field becomes a ``QUBE_LAW_<NAME>`` macro of the generated
  C, documented by :data:`LAW_FIELD_DOCS`;
* :func:`swingup_spec` ``(params, v_max, omega_f, Ts, ratios)``, the constants
  (:class:`LawRatios`, the law's design ratios, default the tuned ones);
* :func:`swingup_voltage` ``(sw, theta, alpha, theta_dot, alpha_dot, n, scale)``,
  the voltage in V (the law caps it at ``sw.V_max``), and
  :func:`next_swing_count`, the law's one piece of state: ``n``, the
  swing-up samples since swing-up was entered (0 on entering, one more per
  swing-up sample, saturating at ``sw.n_max``). The C twin of the law is
  ``swingup_voltage()`` in ``templates/qube_controller.c.j2``, the same
  operations in the same order (each ``sin``/``cos`` of the same angle
  computed once, which gives the same bits), so the double build agrees
  to the bit.
"""
from dataclasses import fields
import math

from qubegen.controller.law_ratios import LawRatios
from qubegen.controller.swingup import SwingUpSpec
from qubegen.controller.swingup import swingup_spec as _law_spec
from qubegen.controller.swingup import swingup_voltage as _law_voltage
from qubegen.errors import ParameterError

__all__ = ["LAW_FIELD_DOCS", "LAW_NAME", "LawRatios", "SwingUpSpec", "check_law",
           "next_swing_count", "swingup_spec", "swingup_voltage"]

#: Which law the controller runs (printed in the generated header).
LAW_NAME = ("qubegen.controller.swingup: arm-speed energy pumping on a predicted state, "
            "kick from rest, braking curve at the soft arm limit, arm speed servo by "
            "partial feedback linearisation")
#: One line per constant of :class:`SwingUpSpec` for the generated header (SI units).
LAW_FIELD_DOCS = {
    "V_max": "the law's voltage cap, V",
    "J": "pendulum inertia about its pivot, Jp + mp Lp^2/4, kg m^2",
    "mgl": "mp g Lp/2, N m",
    "E_up": "energy upright at rest, 2 mgl, J",
    "m_c": "arm-pendulum coupling mp Lp Lr/2, kg m^2",
    "kappa": "m_c/J",
    "w0_sq": "hanging frequency squared mgl/J, 1/s^2",
    "half_J": "J/2, kg m^2",
    "lam": "energy mix: 0 arm frame, 1 momentum",
    "E_kick": "kick from rest while E below it, J",
    "margin_half": "half the energy margin at the bottom (damping loss and a constant)",
    "margin_ramp": "the margin starts at (1 - margin_ramp) of itself and ramps up as f relaxes",
    "inv_band": "energy gain slope, 1/J",
    "t_lead": "prediction time of B, s",
    "half_lead_sq": "t_lead^2/2, s^2",
    "dp_pump": "damping weight of B, N m s/rad",
    "inv_B0": "1/B0, width of the relay's linear zone, 1/(N m s)",
    "W": "arm speed amplitude of the pump, rad/s",
    "W_grow": "growth of W as the centring relaxes",
    "W_keep": "share of W the supervisor's cuts keep: W (W_keep + (1 - W_keep) scale)",
    "W_max": "arm speed reference limit, rad/s",
    "k_center": "arm centring rate, 1/s",
    "r_min": "smallest centring factor",
    "relax_per_sample": "centring relaxation per swing-up sample",
    "n_relax": "swing-up samples to full relaxation",
    "margin_grow": "then the margin grows by this fraction over n_grow samples",
    "n_grow": "swing-up samples of the margin's growth after n_relax",
    "n_max": "the swing-up count saturates there, n_relax + n_grow",
    "theta_soft": "soft arm limit of the law: the braking curve stops the arm there, rad",
    "k_soft": "slope of the braking curve, 1/s",
    "inv_tau": "1/tau of the arm speed servo, 1/s",
    "J_a": "arm inertia with the pendulum at its tip, Jr + mp Lr^2, kg m^2",
    "c_s": "mp Lp^2/4, kg m^2",
    "Dr": "arm viscous damping, N m s/rad",
    "Dp": "pendulum viscous damping, N m s/rad",
    "Rm_kt": "Rm/kt, V/(N m)",
    "km": "back-EMF constant, V s/rad",
    "catch_enter": "the law's proposed catch window, rad (the controller uses QUBE_CATCH_WINDOW)",
    "catch_exit": "the law's proposed fall window, rad (the controller uses QUBE_FALL_WINDOW)",
    "arm_limit": "the law's proposed arm limit, rad (the controller uses QUBE_ARM_LIMIT)",
    "k_up": "pump slowed above horizontal by 1 + k_up cos(alpha)",
}


def swingup_spec(params, v_max, omega_f, Ts, ratios=None):
    """The law's constants for a parameter set, a voltage cap (V), the filters' cut-off (rad/s),
    Ts (s) and the design ratios (a :class:`LawRatios`, None for the tuned ones)."""
    return _law_spec(params, v_max=v_max, omega_f=omega_f, Ts=Ts, ratios=ratios)


def swingup_voltage(sw, theta, alpha, theta_dot, alpha_dot, n, scale=1.0):
    """The law's voltage (V, within ``+-sw.V_max``) after ``n`` swing-up samples, its energy
    margin and the pump's speed beyond ``sw.W_keep`` times ``scale`` (the supervisor's cut
    after refused catches)."""
    return _law_voltage(sw, theta, alpha, theta_dot, alpha_dot, n, scale)


def next_swing_count(sw, n):
    """``n`` after one more swing-up sample: ``n + 1``, saturating at ``sw.n_max``."""
    return n + 1.0 if n < sw.n_max else n


def check_law(sw):
    """Raise a one-line ParameterError unless ``sw`` is a SwingUpSpec of finite floats."""
    if not isinstance(sw, SwingUpSpec):
        raise ParameterError(f"swingup: expected a SwingUpSpec, got {type(sw).__name__}")
    for item in fields(sw):
        value = getattr(sw, item.name)
        if isinstance(value, bool) or not isinstance(value, float) or not math.isfinite(value):
            raise ParameterError(
                f"swingup.{item.name}: expected a finite float, got {value!r}")
    if not sw.n_grow > 0.0:  # the margin's growth divides by it
        raise ParameterError(f"swingup.n_grow: expected a number > 0, got {sw.n_grow!r}")
    if not 0.0 <= sw.W_keep <= 1.0:  # outside, a cut would reverse or speed up the pump
        raise ParameterError(f"swingup.W_keep: expected a number in [0, 1], got {sw.W_keep!r}")
    if not sw.n_max >= sw.n_relax + sw.n_grow:  # else the count stops before the growth ends
        raise ParameterError(f"swingup.n_max: expected at least n_relax + n_grow = "
                             f"{sw.n_relax + sw.n_grow!r}, got {sw.n_max!r}")
