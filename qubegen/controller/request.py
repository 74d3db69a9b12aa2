"""What the user asked the controller to be: a design method and its settings, or a gain.

``qubegen design``, ``simulate``, ``codegen`` and ``all`` take the same
flags (``--method`` lqr, acker, dlqr or lqi, ``--Q``, ``--R``, ``--poles``, ``--K``); a
:class:`DesignRequest` holds them, checked once, and :func:`design_request`
turns it into the design and the :class:`ControllerSpec`. Its
:meth:`DesignRequest.flags` prints the request back as flags, so advice can
name a command the user can paste. :func:`with_swingup_cap` derives the
swing-up law for another cap (``--swingup-v-max`` of ``codegen``,
``simulate`` and ``montecarlo``).
"""
from dataclasses import dataclass, replace

from qubegen.controller.from_design import spec_from_design
from qubegen.controller.modes import swingup_spec
from qubegen.design.gain import PAPER_POLES, PAPER_Q_DIAGONAL, PAPER_R, design, parse_vector
from qubegen.design.lqi import LQI_Q_INTEGRAL
from qubegen.design.placement import format_complex, parse_poles
from qubegen.errors import DesignError

METHODS = ("lqr", "acker", "dlqr", "lqi")
#: Smallest swing-up cap ``--swingup-v-max`` takes, V: a smaller one is a typo,
#: not a design (at 1 V the strongest shipped set, the QUBE-Servo 3, swings
#: 22 degrees from hanging; ``qubegen simulate --params qube_servo3 --start
#: hanging --swingup-v-max 1``).
SWINGUP_CAP_MIN = 1.0


@dataclass(frozen=True)
class DesignRequest:
    """A design method with its settings, or a given gain ``K`` (``u = -K (x - x_r)``).

    Attributes
    ----------
    method : {"lqr", "acker", "dlqr", "lqi"}
    Q : tuple of 4 float (5 with "lqi") or None
        Diagonal of the LQR state weight (None: the paper's (31)). With
        ``"lqi"`` a fifth entry weighs the integral ``z`` of the arm error
        (1/(rad s)^2); without it, :data:`qubegen.design.lqi.LQI_Q_INTEGRAL`.
    R : float or None
        LQR input weight (None: the paper's (31)).
    poles : tuple of complex or None
        Ackermann poles in 1/s (None: the paper's (28)).
    K : tuple of 4 float or None
        A given gain (V/rad, V s/rad); excludes the other fields.
    """

    method: str = "lqr"
    Q: tuple = None
    R: float = None
    poles: tuple = None
    K: tuple = None

    def __post_init__(self):
        if self.method not in METHODS:
            raise DesignError(f"--method: expected one of {METHODS}, got {self.method!r}")
        if self.K is not None and (self.method != "lqr" or self.Q or self.R is not None
                                   or self.poles):
            raise DesignError("--K: a given gain excludes --method/--Q/--R/--poles")
        if self.method == "acker" and (self.Q is not None or self.R is not None):
            raise DesignError("--Q/--R: weights are for --method lqr, dlqr or lqi, not acker")
        if self.method != "acker" and self.poles is not None:
            raise DesignError(f"--poles: poles are for --method acker, not {self.method}")
        if self.K is not None and len(self.K) != 4:
            raise DesignError(f"--K: expected 4 gains k1,k2,k3,k4 (V/rad, V s/rad), got "
                              f"{len(self.K)}")
        sizes = (4, 5) if self.method == "lqi" else (4,)
        if self.Q is not None and len(self.Q) not in sizes:
            expected = ("4 entries (theta, alpha, theta_dot, alpha_dot), or 5 with the weight "
                        "on the integral z last" if self.method == "lqi" else "4 entries")
            raise DesignError(f"--Q: expected {expected}, got {len(self.Q)}")

    @classmethod
    def from_flags(cls, method="lqr", Q=None, R=None, poles=None, K=None):
        """The request of the CLI's flag texts (``"15,4,0.5,0.2"``, ``"1"``, ...), checked."""
        r = parse_vector(R, "--R") if R is not None else None
        if r is not None and len(r) != 1:
            raise DesignError(f"--R: expected one number (single input), got {len(r)}")
        return cls(method=method,
                   Q=parse_vector(Q, "--Q") if Q is not None else None,
                   R=r[0] if r is not None else None,
                   poles=parse_poles(poles, "--poles") if poles is not None else None,
                   K=parse_vector(K, "--K") if K is not None else None)

    @property
    def is_default(self):
        """True for the paper's LQR design (no flag given)."""
        return self == DesignRequest()

    def with_weights(self, Q=None, R=None):
        """This LQR request with other weights (None keeps the current one)."""
        return replace(self, Q=self.Q if Q is None else tuple(Q), R=self.R if R is None else R)

    def flags(self):
        """The request as CLI flags, e.g. ``"--Q 15,4,0.5,0.2 --R 4"`` (``""`` for the default).

        Every number is printed in the shortest text that reads back to the
        same double, so the flags reproduce the request exactly (advice names
        a change that was simulated: pasting it must run the same design).
        """
        if self.K is not None:
            return "--K " + ",".join(repr(k) for k in self.K)
        method = [] if self.method == "lqr" else [f"--method {self.method}"]
        return " ".join(method + self._setting_flags())

    def label(self):
        """A short name for tables and figures: ``lqr``, ``lqr (--R 4)``, ``given K``."""
        if self.K is not None:
            return "given K"
        settings = " ".join(self._setting_flags())
        return f"{self.method} ({settings})" if settings else self.method

    def _setting_flags(self):
        parts = []
        if self.Q is not None:
            parts.append("--Q " + ",".join(format_complex(q) for q in self.Q))
        if self.R is not None:
            parts.append(f"--R {format_complex(self.R)}")
        if self.poles is not None:
            parts.append("--poles " + ",".join(format_complex(p) for p in self.poles))
        return parts


def design_request(request, params, lin):
    """The design (None for a given K) and the :class:`ControllerSpec` of ``request``.

    Parameters
    ----------
    request : DesignRequest
    params : qubegen.model.params.Parameters
        Recorded in the spec's provenance.
    lin : qubegen.model.linear.LinearModel
        The upright model the gain is designed on.
    """
    if request.K is not None:
        return None, spec_from_design(request.K, params, lin.variant)
    try:
        d = _design_of(request, lin)
    except DesignError as exc:  # the design's own message names its matrix (Q, R, poles)
        asked = request.flags() or "the paper's LQR design"
        raise DesignError(f"{asked} on {params.source}: {exc}") from None
    return d, spec_from_design(d, params, lin.variant)


def _design_of(request, lin):
    if request.method == "acker":
        return design(lin.A, lin.B, "acker",
                      poles=PAPER_POLES if request.poles is None else request.poles)
    Q = PAPER_Q_DIAGONAL if request.Q is None else request.Q
    if request.method == "lqi" and len(Q) == 4:
        Q = tuple(Q) + (LQI_Q_INTEGRAL,)
    R = PAPER_R if request.R is None else request.R
    return design(lin.A, lin.B, request.method, Q=Q, R=R, Ts=1e-3)


def with_swingup_cap(spec, params, cap):
    """``spec`` (the whole controller) with its swing-up law derived for the cap ``cap`` in V;
    the supervisor's other settings are kept.

    Raises
    ------
    DesignError
        For a balance-only ``spec``, or unless ``SWINGUP_CAP_MIN <= cap <=
        spec.V_max`` (nan included): a cap above the balance law's would be
        cut to it without a word.
    """
    if spec.supervisor is None:
        raise DesignError(f"--swingup-v-max: the balance-only controller has no swing-up, "
                          f"got --swingup-v-max {cap!r} with --balance-only")
    if isinstance(cap, bool) or not isinstance(cap, (int, float)) \
            or not SWINGUP_CAP_MIN <= cap <= spec.V_max:
        raise DesignError(f"--swingup-v-max: expected a voltage in [{SWINGUP_CAP_MIN:g}, "
                          f"{spec.V_max:g}] V (at most V_max, the balance law's cap), "
                          f"got {cap!r}")
    law = swingup_spec(params, float(cap), spec.omega_f, spec.Ts)
    return replace(spec, supervisor=replace(spec.supervisor, swingup=law,
                                            swingup_v_max=float(cap)))
