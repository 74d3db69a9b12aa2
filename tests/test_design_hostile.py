"""Hostile weights and poles (issue 10, section 3): a correct gain or one clean DesignError.

Every gain that comes back is checked against references computed apart
from the design code: a 50-digit Kleinman (continuous) or Hewer (discrete)
iteration in mpmath, the exact identity ``K_theta = -sqrt(q_theta / R)`` of
the continuous QUBE problem (theta does not enter the dynamics, so entry
(1, 1) of eq (12) reads ``q_theta - (B^T P)_1^2 / R = 0``), and, for
placements, 50-digit eigenvalues of the closed loop the returned gain makes.
"""
import re
import subprocess
import sys
import warnings
from pathlib import Path

import hypothesis.strategies as st
import mpmath
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from qubegen.design.conditioning import pole_mismatch
from qubegen.design.gain import PAPER_POLES, POLE_FAIL_RTOL, POLE_NOTE_RTOL, design
from qubegen.design.dlqr import dlqr, zoh_discretize
from qubegen.design.lqr import lqr
from qubegen.design.riccati import COMPONENTWISE_RTOL
from qubegen.errors import DesignError
from qubegen.model.linear import linear_model
from qubegen.model.params import load_parameters

ROOT = Path(__file__).resolve().parents[1]
LIN = linear_model(load_parameters())
A, B = np.array(LIN.A, dtype=float), np.array(LIN.B, dtype=float).reshape(4, 1)
Q_PAPER = (15.0, 4.0, 0.5, 0.2)
DIGITS = 50


def mp_matrix(M):
    return mpmath.matrix([[mpmath.mpf(float(x)) for x in row] for row in np.atleast_2d(M)])


def mp_lyapunov(closed_loop, W, discrete):
    """P of ``Acl^T P + P Acl = -W`` (or ``Acl^T P Acl - P = -W``) by a Kronecker solve."""
    n = closed_loop.rows
    system, rhs = mpmath.zeros(n * n, n * n), mpmath.zeros(n * n, 1)
    for i in range(n):
        for j in range(n):
            row = i * n + j
            rhs[row] = -W[i, j]
            if discrete:
                system[row, row] -= 1
                for k in range(n):
                    for m in range(n):
                        system[row, k * n + m] += closed_loop[k, i] * closed_loop[m, j]
            else:
                for k in range(n):
                    system[row, k * n + j] += closed_loop[k, i]
                    system[row, i * n + k] += closed_loop[k, j]
    x = mpmath.lu_solve(system, rhs)
    return mpmath.matrix([[x[i * n + j] for j in range(n)] for i in range(n)])


def mp_reference_gain(A, B, Q, R, K0, discrete=False, iterations=80):
    """Kleinman's (Hewer's) iteration at 50 digits from the stabilizing ``K0``."""
    with mpmath.workdps(DIGITS):
        A_, B_, Q_, R_ = mp_matrix(A), mp_matrix(B), mp_matrix(Q), mp_matrix(R)
        K = mp_matrix(K0)
        for _ in range(iterations):
            P = mp_lyapunov(A_ - B_ * K, Q_ + K.T * R_ * K, discrete)
            if discrete:
                new = mpmath.inverse(R_ + B_.T * P * B_) * B_.T * P * A_
            else:
                new = (mpmath.inverse(R_) * B_.T * P)
            change = max(abs(new[0, j] - K[0, j]) / max(abs(new[0, j]), mpmath.mpf(10) ** -300)
                         for j in range(K.cols))
            K = new
            if change < mpmath.mpf(10) ** -30:
                return np.array([float(K[0, j]) for j in range(K.cols)])
    raise AssertionError("the 50-digit reference did not converge from the returned gain")


def mp_poles(M):
    with mpmath.workdps(DIGITS):
        return np.array([complex(z) for z in mpmath.eig(mp_matrix(M), left=False, right=False)])


def assert_gain_matches(K, reference, rtol):
    """Every entry of K to ``rtol`` of its own size: no small entry hides behind a large one."""
    K = np.ravel(K)
    assert np.all(np.abs(K - reference) <= rtol * np.abs(reference)), (K, reference)


def entrywise_residual(A, B, Q, R, P, discrete):
    """``max |F_ij| / (sum of |terms|)_ij`` of the Riccati equation, written out afresh here."""
    if discrete:
        E, G_inv = A - np.eye(len(A)), np.linalg.inv(R + B.T @ P @ B)
        APB = A.T @ P @ B
        terms = [E.T @ P @ E, E.T @ P, P @ E, -APB @ G_inv @ APB.T, Q]
        sizes = [abs(E.T) @ abs(P) @ abs(E), abs(E.T) @ abs(P), abs(P) @ abs(E),
                 abs(APB) @ abs(G_inv) @ abs(APB.T), abs(Q)]
    else:
        R_inv, PB = np.linalg.inv(R), P @ B
        terms = [A.T @ P, P @ A, -PB @ R_inv @ PB.T, Q]
        sizes = [abs(A.T) @ abs(P), abs(P) @ abs(A), abs(PB) @ abs(R_inv) @ abs(PB.T), abs(Q)]
    size = sum(sizes)
    return np.max(np.abs(sum(terms))[size > 0] / size[size > 0])


def exact_scale(R):
    """The power of two nearest R: dividing by it is exact, as the solvers do."""
    return 2.0 ** round(np.log2(R))


def cli(*argv):
    return subprocess.run([sys.executable, "-m", "qubegen", "design", *argv], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)


# --- the cases of the report -------------------------------------------------

def test_expensive_control_R_1e20_is_solved_to_many_digits():
    # before: K_theta = -4.11e-8, a hundred times the exact -sqrt(15 / 1e20)
    d = design(A, B, "lqr", Q=Q_PAPER, R=1e20)
    assert d.K[0] == pytest.approx(-np.sqrt(15.0 / 1e20), rel=1e-12)
    assert_gain_matches(d.K, mp_reference_gain(A, B, np.diag(Q_PAPER), [[1e20]], [d.K]), 1e-10)
    slowest = min(d.closed_loop_poles, key=abs)
    exact = min(mp_poles(A - B @ np.array([d.K])), key=abs)
    # resolved, as POLE_RTOL promises: the double-precision value to about five digits
    assert slowest.real < 0 and abs(slowest - exact) <= 1e-4 * abs(exact)


def test_cheap_control_R_1e_12_is_solved_not_refused_as_indefinite():
    # before: "R: expected a positive definite matrix, got smallest eigenvalue 1e-12"
    d = design(A, B, "lqr", Q=Q_PAPER, R=1e-12)
    assert d.K[0] == pytest.approx(-np.sqrt(15.0 / 1e-12), rel=1e-8)
    assert_gain_matches(d.K, mp_reference_gain(A, B, np.diag(Q_PAPER), [[1e-12]], [d.K]), 1e-8)


def test_huge_theta_weight_is_refused_as_ill_conditioned_not_undetectable():
    # before: "(Q, A): expected a detectable pair" although Q > 0
    with pytest.raises(DesignError) as info:
        design(A, B, "lqr", Q=(1e20, 4, 0.5, 0.2), R=1.0)
    message = str(info.value)
    assert "detectable" not in message and message.startswith("Q/R:")
    assert "ill-conditioned" in message and "1e+20" in message and "\n" not in message


def test_definiteness_of_R_is_judged_relative_to_R_itself():
    # a scalar R > 0 is definite at any size; a matrix R by its condition number
    from qubegen.design.checks import lqr_problem
    lqr_problem(A, B, np.diag(Q_PAPER), 1e-300)
    with pytest.raises(DesignError, match=r"R: expected a positive definite matrix \(smallest "
                                          r"eigenvalue above 1e-12 x the largest\)"):
        lqr_problem(A, np.hstack([B, B + 1.0]), np.diag(Q_PAPER), np.diag([1.0, 1e-13]))
    with pytest.raises(DesignError, match="R: expected a positive definite"):
        design(A, B, "lqr", R=0.0)


def test_positive_definite_weights_skip_the_detectability_test():
    # a huge weight once made the PBH tolerance 1e10 times too coarse
    d = design(A, B, "lqr", Q=(1e8, 4, 0.5, 0.2), R=1.0)
    assert d.K[0] == pytest.approx(-1e4, rel=1e-9)
    with pytest.raises(DesignError, match="detectable"):
        design(A, B, "lqr", Q=(0, 0, 1e20, 0), R=1.0)   # theta unweighted: 0 is unobservable


@pytest.mark.parametrize("R", [1e24, 1e300])
def test_weights_that_leave_an_unresolvable_pole_are_refused_with_the_reason(R):
    with pytest.raises(DesignError) as info:
        design(A, B, "lqr", Q=Q_PAPER, R=R)
    message = str(info.value)
    assert message.startswith("Q/R:") and "resolved" in message and "success" not in message


def test_R_1e300_on_the_command_line_is_one_clean_line():
    # before: a CasADi warning, then "... non-finite entries (success)"
    result = cli("--R", "1e300")
    assert result.returncode == 2 and result.stdout == ""
    assert result.stderr.count("\n") == 1 and "CasADi" not in result.stderr
    assert result.stderr.startswith("qubegen: error: --R 1e+300 on ")  # the flag as given
    assert ": Q/R: expected" in result.stderr
    assert "success" not in result.stderr


def test_fast_poles_are_refused_as_a_numerical_placement_failure():
    # before: K ~ 4e21 printed with "these poles make the closed loop UNSTABLE"
    with pytest.raises(DesignError) as info:
        design(A, B, "acker", poles=(-1e6, -2e6, -3e6, -4e6))
    message = str(info.value)
    assert message.startswith("poles:") and "failed numerically" in message and "for -" in message
    result = cli("--method", "acker", "--poles", "-1e6,-2e6,-3e6,-4e6")
    assert result.returncode == 2 and "UNSTABLE" not in result.stdout + result.stderr
    assert result.stderr.count("\n") == 1


def test_poles_reached_only_approximately_carry_their_error_and_a_note():
    # before: achieved poles 0.2 % off, without a word
    d = design(A, B, "acker", poles=(-500, -600, -700, -800))
    achieved = np.linalg.eigvals(A - B @ np.array([d.K]))
    assert d.pole_error == pytest.approx(pole_mismatch(d.poles, achieved)[0], rel=1e-6)
    assert POLE_NOTE_RTOL < d.pole_error < POLE_FAIL_RTOL
    assert d.note.startswith("poles: computed") and "\n" not in d.note
    exact = design(A, B, "acker", poles=PAPER_POLES)
    assert exact.pole_error < 1e-12 and exact.note is None


def test_where_ackermann_misses_the_poles_place_poles_gain_is_used_and_said(monkeypatch):
    # the single-input placing gain is unique; where Ackermann's formula misses it, KNV's
    # computation of it is used. Which poles make Ackermann miss depends on the CPU's
    # LAPACK rounding (-2632, -36919, -88, -13696: 24 % off on one machine, 1.2 % on
    # another, 0.26 % in 50 digits), so the miss is injected: Ackermann's gain 5 % off
    import qubegen.design.gain as gain
    exact = gain.acker
    monkeypatch.setattr(gain, "acker", lambda A, b, poles: 1.05 * exact(A, b, poles))
    requested = (-20.0, -30.0, -40.0, -50.0)
    d = design(A, B, "acker", poles=requested)
    assert "Ackermann's formula missed" in d.note and "place_poles" in d.note
    assert d.pole_error <= POLE_FAIL_RTOL
    assert pole_mismatch(requested, mp_poles(A - B @ np.array([d.K])))[0] <= POLE_FAIL_RTOL


def test_discrete_expensive_control_keeps_the_integrator_weight():
    # entry (1, 1) of the DARE with A_d e_1 = e_1: K_theta^2 (R + B_d^T P B_d) = q_theta
    result = dlqr(A, B, np.diag(Q_PAPER), [[1e16]], 1e-3)
    _, Bd = zoh_discretize(A, B, 1e-3)
    gram = 1e16 + (Bd.T @ result.P @ Bd).item()
    assert result.K[0, 0] ** 2 * gram == pytest.approx(15.0, rel=1e-8)


# --- classes of bad input ----------------------------------------------------

EXPONENT = st.floats(min_value=-10, max_value=20, allow_nan=False)
#: The gains' accuracy, entry by entry, against the 50-digit reference.  The
#: solvers accept a componentwise residual up to COMPONENTWISE_RTOL (1e-8) and
#: a gain that one more Newton step moves by up to 1e-6; where the equation
#: amplifies rounding (Q = diag(3e15, 2e4, 2e4, 3) sampled at 1 ms) the gain
#: is still off by up to about 2e-5, which this bound allows with margin.
GAIN_RTOL = 1e-4
#: R over the whole hostile range, and more often where Q/R leaves a design.
R_EXPONENT = st.one_of(st.floats(min_value=-15, max_value=25),
                       st.floats(min_value=-15, max_value=300))
#: Derandomized, so that CI sees the same examples on every run.
HOSTILE = settings(max_examples=60, deadline=None, derandomize=True,
                   suppress_health_check=[HealthCheck.too_slow])


def outcome(call):
    """The result of ``call``, or None for a DesignError; warnings are failures here."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            return call()
        except DesignError as exc:
            # one line, naming the field first, without solver status words
            assert re.match(r"^(Q/R|P|poles): expected ", str(exc)), str(exc)
            assert "\n" not in str(exc) and "success" not in str(exc)
            return None


@HOSTILE
@given(r=R_EXPONENT, q=st.tuples(EXPONENT, EXPONENT, EXPONENT, EXPONENT))
def test_lqr_gives_an_independently_verified_gain_or_a_design_error(r, q):
    Q, R = tuple(10.0 ** e for e in q), 10.0 ** r
    d = outcome(lambda: design(A, B, "lqr", Q=Q, R=R))
    if d is None:
        return
    assert d.K[0] == pytest.approx(-np.sqrt(Q[0] / R), rel=1e-7)
    assert max(np.linalg.eigvals(A - B @ np.array([d.K])).real) < 0
    # the same problem scaled exactly: where P B cancels, the entrywise residual
    # depends on the last bit of P, and dividing by R itself would round it
    c = exact_scale(R)
    P = lqr(A, B, np.diag(Q), [[R]]).P / c
    assert entrywise_residual(A, B, np.diag(Q) / c, np.array([[R / c]]), P, False) \
        <= 2 * COMPONENTWISE_RTOL
    assert_gain_matches(d.K, mp_reference_gain(A, B, np.diag(Q), [[R]], [d.K]), GAIN_RTOL)


@HOSTILE
@given(r=R_EXPONENT, q=st.tuples(EXPONENT, EXPONENT, EXPONENT, EXPONENT))
def test_dlqr_gives_an_independently_verified_gain_or_a_design_error(r, q):
    Q, R = np.diag([10.0 ** e for e in q]), np.array([[10.0 ** r]])
    result = outcome(lambda: dlqr(A, B, Q, R, 1e-3))
    if result is None:
        return
    Ad, Bd = zoh_discretize(A, B, 1e-3)
    assert max(abs(np.linalg.eigvals(Ad - Bd @ result.K))) < 1
    c = exact_scale(R[0, 0])
    residual = entrywise_residual(Ad, Bd, Q / c, R / c, result.P / c, True)
    assert residual <= 2 * COMPONENTWISE_RTOL
    assert_gain_matches(result.K, mp_reference_gain(Ad, Bd, Q, R, result.K, discrete=True),
                        GAIN_RTOL)


def conjugate_closed(magnitudes, pair):
    """Four poles from magnitudes: two real, then a pair at 45 degrees or two more real ones."""
    poles = [-magnitudes[0], -magnitudes[1]]
    if pair:
        poles += [magnitudes[2] * (-1 + 1j) / np.sqrt(2), magnitudes[2] * (-1 - 1j) / np.sqrt(2)]
    else:
        poles += [-magnitudes[2], -magnitudes[3]]
    return tuple(poles)


@HOSTILE
@given(m=st.lists(st.floats(min_value=-1, max_value=7), min_size=4, max_size=4),
       pair=st.booleans())
def test_placement_reaches_its_poles_or_says_so(m, pair):
    requested = conjugate_closed([10.0 ** e for e in m], pair)
    d = outcome(lambda: design(A, B, "acker", poles=requested))
    if d is None:
        return
    truth = mp_poles(A - B @ np.array([d.K]))   # the closed loop of the returned gain
    assert pole_mismatch(requested, truth)[0] <= 2 * POLE_FAIL_RTOL
    assert d.pole_error <= POLE_FAIL_RTOL
    assert (d.note is None) == (d.pole_error <= POLE_NOTE_RTOL) or "place_poles" in d.note
