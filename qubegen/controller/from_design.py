"""A design's gain, with its provenance, as a :class:`ControllerSpec`.

The step from the design stage to the controller: the gain is rounded so
that the generated C does not depend on the BLAS kernel, and the parameter
set, variant and method are recorded (they enter the hash of the C). By
default the spec is the whole controller (swing-up, catch, balance and the
supervisor, :func:`supervisor_for`); ``whole=False`` is the balance-only one.
"""
from dataclasses import replace

from qubegen.controller.modes import LAW_NAME, swingup_spec
from qubegen.controller.spec import ControllerSpec, SupervisorSpec
from qubegen.controller.swingup import SWINGUP_V_MAX
from qubegen.design.gain import Design
from qubegen.errors import DesignError


#: Significant digits a designed gain is rounded to before it becomes a
#: controller. The last bits of an LQR or Ackermann gain depend on the BLAS
#: kernel the CPU selects (about 1e-15 relative); rounding to 12 digits makes
#: the generated C byte-identical across machines, at a change far below any
#: physical meaning. A user-given K is used exactly.
GAIN_DIGITS = 12


def supervisor_for(params, v_max=SWINGUP_V_MAX, omega_f=50.0, Ts=1e-3, ratios=None, **settings):
    """The :class:`SupervisorSpec` of a parameter set: the swing-up law's constants and the defaults.

    The catch window, the fall window and the arm limit default to what the
    law proposes (``catch_enter``, ``catch_exit``, ``arm_limit``: 17 degrees,
    30 degrees, 2.0 rad).

    Parameters
    ----------
    params : qubegen.model.params.Parameters
        The swing-up law's constants are derived from it.
    v_max : float
        Cap of the swing-up voltage in V (``QUBE_SWINGUP_V_MAX``).
    omega_f, Ts : float
        The controller's filter cut-off (rad/s) and sample time (s), which
        the law's prediction and relaxation use.
    ratios : qubegen.controller.modes.LawRatios, optional
        The law's design ratios (default: the tuned ones).
    **settings
        Other :class:`SupervisorSpec` fields (``arm_limit``, ``stall_time``, ...).
    """
    law = swingup_spec(params, v_max=v_max, omega_f=omega_f, Ts=Ts, ratios=ratios)
    settings.setdefault("fall_window", law.catch_exit)
    settings.setdefault("arm_limit", law.arm_limit)
    return SupervisorSpec(swingup=law, swingup_v_max=v_max, **settings)


def with_supervisor(spec, params, v_max=SWINGUP_V_MAX, ratios=None, **settings):
    """``spec`` as the whole controller for ``params`` (see :func:`supervisor_for`)."""
    provenance = tuple(pair for pair in spec.provenance if pair[0] != "swing-up law")
    supervisor = supervisor_for(params, v_max, spec.omega_f, spec.Ts, ratios, **settings)
    return replace(spec, supervisor=supervisor,
                   provenance=provenance + (("swing-up law", LAW_NAME),))


def balance_only(spec):
    """``spec`` without its supervisor: the balance-only controller (``qubegen codegen --balance-only``)."""
    return replace(spec, supervisor=None,
                   provenance=tuple(pair for pair in spec.provenance if pair[0] != "swing-up law"))


def spec_from_design(design, params, variant, whole=True):
    """The :class:`ControllerSpec` of a design, with its provenance.

    Parameters
    ----------
    design : qubegen.design.gain.Design or tuple of 4 float
        The gain (``u = -K (x - x_r)``); a bare tuple is a user-given K.
        A designed gain is rounded to :data:`GAIN_DIGITS` significant digits.
    params : qubegen.model.params.Parameters
        Named, with all its values, in the provenance (and so in the hash of
        the generated code).
    variant : str
    whole : bool
        True (default): the whole controller, with the swing-up and the
        supervisor of :func:`supervisor_for` for ``params`` (from hanging to
        balanced; from an upright start it balances exactly as the
        balance-only controller). False: the balance-only controller.
    """
    if isinstance(design, Design):
        method = "dlqr (Ts = 1 ms, ZOH)" if design.method == "dlqr" else design.method
        weights = []
        if design.Q is not None:
            weights.append(("Q", "diag(" + ", ".join(repr(design.Q[i][i])
                                                     for i in range(len(design.Q))) + ")"))
            weights.append(("R", repr(design.R[0][0])))
        if design.poles is not None:
            weights.append(("poles", ", ".join(repr(complex(z)) for z in design.poles)))
        K = tuple(float(f"{k:.{GAIN_DIGITS}g}") for k in design.K)
        K_i = None if design.K_i is None else float(f"{design.K_i:.{GAIN_DIGITS}g}")
        feed = 0.0 if design.K_i is None else float(f"{design.integral_feed:.{GAIN_DIGITS}g}")
        method += f" (K rounded to {GAIN_DIGITS} significant digits)"
    else:
        K = tuple(float(k) for k in design)
        if len(K) != 4:
            raise DesignError(f"K: expected 4 gains, got {len(K)}")
        method, weights, K_i, feed = "given K", [], None, 0.0
    values = ", ".join(f"{name}={value!r}" for name, value in params.as_dict().items())
    provenance = (("parameter set", params.name), ("parameters (SI)", values),
                  ("variant", variant), ("method", method), *weights)
    spec = ControllerSpec(K=K, provenance=provenance, K_i=K_i, integral_feed=feed)
    return with_supervisor(spec, params) if whole else spec
