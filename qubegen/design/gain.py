"""Controller design: the paper's Section 5 choices behind one call.

:func:`design` computes the balance gain by Ackermann's formula
(:func:`qubegen.design.placement.acker`), continuous LQR (:func:`qubegen.design.lqr.lqr`),
discrete LQR on the zero-order-hold sampled model (:func:`dlqr`) or LQR with
integral action on the arm error (:func:`qubegen.design.lqi.lqi`, ``"lqi"``:
``u = -K (x - x_r) - K_i z``), and returns a frozen :class:`Design`.  Gains
are for ``u = -K (x - x_r)`` with
``x = [theta, alpha - pi, theta_dot, alpha_dot]`` (rad, rad/s) and ``u`` the
motor voltage in volts.

The paper's defaults: LQR weights ``Q = diag(15, 4, 0.5, 0.2)``, ``R = 1``
(eq (31)); poles ``-5, -8.8 +- 5i, -10`` (eq (28)).

A placement is checked after the fact: the eigenvalues of ``A - b K`` are
matched to the requested poles (:func:`qubegen.design.conditioning.pole_mismatch`).
Up to :data:`POLE_NOTE_RTOL` they count as placed; up to
:data:`POLE_FAIL_RTOL` the design stands with its ``pole_error`` and a
``note``; beyond it the gain of ``scipy.signal.place_poles`` is tried (for a
single input the placing gain is unique, so this is the same gain computed by
a better-conditioned method) and used, with a note, if it reaches the poles;
otherwise the design is refused.
"""
from dataclasses import dataclass
import math
import warnings

import numpy as np

from qubegen.errors import DesignError
from qubegen.design.conditioning import pole_mismatch
from qubegen.design.lqr import lqr
from qubegen.design.riccati import sorted_poles
# zoh_discretize is re-exported: callers sample the model through this module.
from qubegen.design.dlqr import dlqr, zoh_discretize  # noqa: F401
from qubegen.design.lqi import LQI_Q_DIAGONAL, augment, check_sampled_loop, integral_feed, lqi
from qubegen.design.placement import acker, as_finite_array, input_column, system_matrix

METHODS = ("lqr", "acker", "dlqr", "lqi")

#: The paper's state weight, eq (31), for x = [theta, alpha - pi, theta_dot, alpha_dot].
PAPER_Q_DIAGONAL = (15.0, 4.0, 0.5, 0.2)
#: The paper's input weight, eq (31), in 1/V^2 relative to Q.
PAPER_R = 1.0
#: The paper's closed-loop poles for Ackermann's formula, eq (28), in 1/s.
PAPER_POLES = (-5.0, -8.8 + 5.0j, -8.8 - 5.0j, -10.0)

#: Achieved poles within this of the requested ones (relative to
#: ``max(|pole|, 1)``, after matching) count as placed: about 1e10 times the
#: rounding unit, where the paper's poles are reached to 1e-13.
POLE_NOTE_RTOL = 1e-6
#: Beyond this the closed loop is another design (time constants off by more
#: than 1 %), and the placement counts as failed.  Between the two, the gain is
#: right but the closed loop is so sensitive (``|K| = 3.5e7`` for poles at
#: -500 ... -800) that rounding alone moves its poles: the design carries a note.
POLE_FAIL_RTOL = 1e-2


@dataclass(frozen=True)
class Design:
    """A single-input state-feedback design.

    Attributes
    ----------
    method : str
        ``"lqr"``, ``"acker"``, ``"dlqr"`` or ``"lqi"``.
    K : tuple of float
        Gain for ``u = -K (x - x_r)`` (continuous) or ``u_k = -K x_k`` (dlqr).
    closed_loop_poles : tuple of complex
        Eigenvalues of ``A - B K`` (s-plane), of ``A_d - B_d K`` (z-plane)
        for ``"dlqr"``, or of the augmented ``A_a - B_a [K, K_i]`` for
        ``"lqi"`` (n + 1 poles); sorted by real then imaginary part.
    Q : tuple of tuple of float or None
        The state weight (LQR methods; (n + 1) x (n + 1) for ``"lqi"``, the
        last row and column for ``z``), ``None`` for ``"acker"``.
    R : tuple of tuple of float or None
        The input weight (LQR methods), ``None`` for ``"acker"``.
    poles : tuple of complex or None
        The requested poles (``"acker"``), ``None`` otherwise.
    Ts : float or None
        Sample time in seconds (``"dlqr"``), ``None`` otherwise.
    pole_error : float or None
        ``"acker"``: the largest distance between a requested pole and the
        computed eigenvalue of ``A - b K`` matched to it, relative to
        ``max(|pole|, 1)``.
    note : str or None
        One line for the user when the design stands but is not exact
        (``pole_error`` above :data:`POLE_NOTE_RTOL`, or the gain came from
        ``scipy.signal.place_poles``); ``None`` otherwise.
    K_i : float or None
        ``"lqi"``: the gain on ``z``, the integral of ``theta - theta_r``
        (V/(rad s)), in ``u = -K (x - x_r) - K_i z``; ``None`` otherwise.
    integral_feed : float or None
        ``"lqi"``: the reference's feed into ``z`` in s
        (:func:`qubegen.design.lqi.integral_feed`); ``None`` otherwise.
    """

    method: str
    K: tuple
    closed_loop_poles: tuple
    Q: tuple = None
    R: tuple = None
    poles: tuple = None
    Ts: float = None
    pole_error: float = None
    note: str = None
    K_i: float = None
    integral_feed: float = None


def parse_vector(text, name="Q"):
    """Parse a comma-separated list of finite floats such as ``"15,4,0.5,0.2"``.

    Parameters
    ----------
    text : str
    name : str, optional
        The field named in error messages (the CLI flag).

    Returns
    -------
    tuple of float

    Raises
    ------
    DesignError
        If ``text`` is empty or an item is not a finite number.
    """
    if not isinstance(text, str) or not text.strip():
        raise DesignError(f"{name}: expected comma-separated numbers, got {text!r}")
    values = []
    for item in text.split(","):
        try:
            value = float(item)
        except ValueError:
            raise DesignError(f"{name}: expected a number, got {item.strip()!r}") from None
        if not math.isfinite(value):
            raise DesignError(f"{name}: expected finite numbers, got {item.strip()!r}")
        values.append(value)
    return tuple(values)


def _weight_matrix(name, value, size):
    """A weight given as a scalar (size 1), a diagonal vector or a matrix, as a matrix."""
    array = as_finite_array(name, value)
    if array.ndim == 0:
        array = array.reshape(1)
    if array.ndim == 1:
        if array.shape != (size,):
            raise DesignError(f"{name}: expected a diagonal of {size} entries, got {array.size}")
        return np.diag(array)
    return array


def _knv_gain(A, b, poles):
    """The gain of ``scipy.signal.place_poles`` (KNV), or ``None`` where it does not apply.

    It refuses poles repeated more often than the number of inputs, and its
    convergence warnings are no news here: the poles it reaches are checked.
    """
    import scipy.signal  # here, not at the top: importing it costs 0.8 s, and only a
    # placement that Ackermann's formula missed needs it
    poles = np.array(poles)
    if not np.any(poles.imag):
        poles = poles.real  # a complex dtype sends KNV down its (worse here) complex path
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            return scipy.signal.place_poles(A, b.reshape(-1, 1), poles).gain_matrix[0]
        except (ValueError, np.linalg.LinAlgError):
            return None


def _pole_text(z):
    """A pole to four significant digits."""
    z = complex(z)
    return f"{z.real:.4g}" if z.imag == 0 else f"{z.real:.4g}{z.imag:+.4g}j"


def place_checked(A, b, requested):
    """Ackermann's gain for ``requested``, checked against the poles it achieves.

    Returns
    -------
    tuple
        ``(K, achieved poles, pole_error, note)``; see the module docstring
        for the tolerances and the fallback to ``scipy.signal.place_poles``.

    Raises
    ------
    DesignError
        As :func:`qubegen.design.placement.acker`, or when neither gain
        reaches the poles within :data:`POLE_FAIL_RTOL`, naming the worst
        requested and achieved pole.
    """
    K = acker(A, b, requested)
    achieved = np.linalg.eigvals(A - np.outer(b, K))
    error, wanted, got = pole_mismatch(requested, achieved)
    if error <= POLE_FAIL_RTOL:
        note = None if error <= POLE_NOTE_RTOL else (
            f"poles: computed {_pole_text(got)} for {_pole_text(wanted)} (error {error:.2g} "
            f"relative): with |K| = {np.max(np.abs(K)):.2g} the closed loop's poles move that "
            f"much under rounding-level changes of A, B or K")
        return K, achieved, error, note
    K_knv = _knv_gain(A, b, requested)
    if K_knv is not None:
        achieved_knv = np.linalg.eigvals(A - np.outer(b, K_knv))
        error_knv = pole_mismatch(requested, achieved_knv)[0]
        if error_knv <= POLE_FAIL_RTOL:
            note = (f"poles: Ackermann's formula missed {_pole_text(wanted)} by {error:.2g} "
                    f"relative; K is scipy.signal.place_poles's (the same unique gain, better "
                    f"conditioned), error {error_knv:.2g}")
            return K_knv, achieved_knv, error_knv, note
    raise DesignError(
        f"poles: expected the placement to reach the requested poles within {POLE_FAIL_RTOL:g} "
        f"relative, got {_pole_text(got)} for {_pole_text(wanted)} (placement failed "
        f"numerically: |K| = {np.max(np.abs(K)):.2g} makes the closed loop too ill-conditioned "
        f"for double precision)")


def _as_tuples(matrix):
    """A matrix as a tuple of row tuples of float (hashable, frozen)."""
    return tuple(tuple(float(x) for x in row) for row in matrix)


def design(A, B, method, Q=None, R=None, poles=None, Ts=1e-3):
    """Design the single-input balance gain by the chosen method.

    Parameters
    ----------
    A : array_like, shape (n, n)
        Continuous state matrix of the upright linearisation.
    B : array_like, shape (n,) or (n, 1)
        Input vector (V -> state derivatives).
    method : {"lqr", "acker", "dlqr", "lqi"}
    Q : array_like, optional
        LQR state weight: a diagonal of n entries or an (n, n) matrix
        (n + 1 for ``"lqi"``, the last for ``z``).
        Default: the paper's ``diag(15, 4, 0.5, 0.2)`` (eq (31)); for
        ``"lqi"`` :data:`qubegen.design.lqi.LQI_Q_DIAGONAL`.  Not
        allowed with ``"acker"``.
    R : float or array_like, optional
        LQR input weight; default 1 (eq (31)).  Not allowed with ``"acker"``.
    poles : sequence of complex, optional
        Poles for ``"acker"``; default ``-5, -8.8 +- 5i, -10`` (eq (28)).
        Not allowed with the LQR methods.
    Ts : float, optional
        Sample time in seconds, used by ``"dlqr"`` and, for the check that
        the sampled loop is stable, by ``"lqi"`` (default 1 ms).

    Returns
    -------
    Design

    Raises
    ------
    DesignError
        For an unknown method, an option that does not belong to it, a
        placement that misses its poles (:func:`place_checked`), or any
        error of the underlying design function.
    """
    if method not in METHODS:
        raise DesignError(f"method: expected one of {METHODS}, got {method!r}")
    A = system_matrix(A)
    n = A.shape[0]
    b = input_column(B, n, name="B")
    if method == "acker":
        if Q is not None or R is not None:
            raise DesignError("Q, R: expected no LQR weights with method 'acker', got them")
        requested = tuple(complex(p) for p in (PAPER_POLES if poles is None else poles))
        K, achieved, error, note = place_checked(A, b, requested)
        return Design(method=method, K=tuple(float(k) for k in K),
                      closed_loop_poles=sorted_poles(achieved), poles=requested,
                      pole_error=error, note=note)
    if poles is not None:
        raise DesignError(f"poles: expected no poles with method {method!r}, got {poles!r}")
    if method == "lqi":
        return _lqi_design(A, b, Q, R, Ts)
    Q = _weight_matrix("Q", PAPER_Q_DIAGONAL if Q is None else Q, n)
    R = _weight_matrix("R", PAPER_R if R is None else R, 1)
    if method == "lqr":
        result = lqr(A, b.reshape(n, 1), Q, R)
    else:
        result = dlqr(A, b.reshape(n, 1), Q, R, Ts)
    return Design(method=method, K=tuple(float(k) for k in result.K.ravel()),
                  closed_loop_poles=result.closed_loop_poles, Q=_as_tuples(Q), R=_as_tuples(R),
                  Ts=result.Ts)


def _lqi_design(A, b, Q, R, Ts):
    """The ``"lqi"`` design: LQR on the augmented model, checked on the sampled loop."""
    n = A.shape[0]
    Q = _weight_matrix("Q", LQI_Q_DIAGONAL if Q is None else Q, n + 1)
    R = _weight_matrix("R", PAPER_R if R is None else R, 1)
    result = lqi(A, b, Q, R)
    gains = tuple(float(k) for k in result.K.ravel())
    check_sampled_loop(A, b, gains[:n], gains[n], Ts)
    feed = integral_feed(*augment(A, b), result.K)
    return Design(method="lqi", K=gains[:n], K_i=gains[n], integral_feed=feed,
                  closed_loop_poles=result.closed_loop_poles, Q=_as_tuples(Q), R=_as_tuples(R))
