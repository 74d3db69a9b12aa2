"""Tests of qubegen.analysis.structure and qubegen.analysis.transfer against numpy, scipy,
python-control and SymPy's symbolic inverse."""
import json

import control
import numpy as np
import pytest
import scipy.signal
import sympy

from qubegen.analysis.structure import (
    analysis_report, analyze, controllability_matrix, numerical_rank,
    observability_matrix)
from qubegen.errors import QubegenError
from qubegen.analysis.transfer import transfer_matrix, transfer_matrix_exact

# The paper's printed eq (24).
PAPER_A = np.array([[0, 0, 1, 0], [0, 0, 0, 1],
                    [0, -41.6, -4.16, 1.37], [0, 72.4, -4.11, -2.40]])
PAPER_B = np.array([[0], [0], [13.9], [13.7]])
PAPER_C = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])


def random_system(seed, n=4, m=2, l=2):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, n)), rng.normal(size=(n, m)), rng.normal(size=(l, n))


# --- controllability and observability -------------------------------------

@pytest.mark.parametrize("seed", range(5))
def test_ctrb_and_obsv_matrices_match_python_control(seed):
    A, B, C = random_system(seed)
    np.testing.assert_allclose(controllability_matrix(A, B), control.ctrb(A, B),
                               rtol=1e-13, atol=0)
    np.testing.assert_allclose(observability_matrix(A, C), control.obsv(A, C),
                               rtol=1e-13, atol=0)


def test_paper_system_is_minimal_with_eigenvalue_poles():
    facts = analyze(PAPER_A, PAPER_B, PAPER_C)
    assert facts.n == 4
    assert facts.ctrb_rank == np.linalg.matrix_rank(control.ctrb(PAPER_A, PAPER_B)) == 4
    assert facts.obsv_rank == np.linalg.matrix_rank(control.obsv(PAPER_A, PAPER_C)) == 4
    assert facts.minimal is True
    np.testing.assert_allclose(facts.poles, np.sort_complex(np.linalg.eigvals(PAPER_A)),
                               rtol=0, atol=1e-12)


def test_decoupled_modes_are_uncontrollable_or_unobservable():
    """diag(-1, -2) driven only in state 1 cannot reach state 2; measuring
    only state 1 cannot see state 2."""
    A = np.diag([-1.0, -2.0])
    partial, full = np.array([[1.0], [0.0]]), np.array([[1.0], [1.0]])
    uncontrollable = analyze(A, partial, full.T)
    assert (uncontrollable.ctrb_rank, uncontrollable.obsv_rank) == (1, 2)
    assert uncontrollable.ctrb_rank == np.linalg.matrix_rank(control.ctrb(A, partial))
    assert uncontrollable.minimal is False
    unobservable = analyze(A, full, partial.T)
    assert (unobservable.ctrb_rank, unobservable.obsv_rank) == (2, 1)
    assert unobservable.obsv_rank == np.linalg.matrix_rank(control.obsv(A, partial.T))
    assert unobservable.minimal is False


@pytest.mark.parametrize("seed", range(5))
def test_numerical_rank_matches_numpy_on_rank_deficient_products(seed):
    rng = np.random.default_rng(seed)
    rank = int(rng.integers(0, 5))
    M = rng.normal(size=(6, rank)) @ rng.normal(size=(rank, 5)) * 10.0 ** rng.integers(-3, 4)
    assert numerical_rank(M) == np.linalg.matrix_rank(M) == rank


def test_numerical_rank_rejects_a_bad_tolerance():
    with pytest.raises(QubegenError, match=r"^rtol: expected a finite number"):
        numerical_rank(np.eye(2), rtol=float("nan"))


# --- transfer matrix ---------------------------------------------------------

def assert_same_rational(num, den, ref_num, ref_den, rtol):
    """num/den == ref_num/ref_den, compared by cross multiplication."""
    left, right = np.polymul(num, ref_den), np.polymul(ref_num, den)
    size = max(left.size, right.size)
    left, right = np.pad(left, (size - left.size, 0)), np.pad(right, (size - right.size, 0))
    np.testing.assert_allclose(left, right, rtol=0, atol=rtol * np.abs(right).max())


@pytest.mark.parametrize("seed", range(5))
def test_transfer_matrix_matches_scipy_ss2tf(seed):
    A, B, C = random_system(seed)
    G = transfer_matrix(A, B, C)
    assert G.shape == (2, 2)
    for j in range(B.shape[1]):
        ref_num, ref_den = scipy.signal.ss2tf(A, B, C, np.zeros((2, 2)), input=j)
        for i in range(C.shape[0]):
            element = G.elements[i][j]
            assert element.den[0] == 1.0
            assert_same_rational(element.num, element.den, ref_num[i], ref_den, rtol=1e-10)


@pytest.mark.parametrize("seed", range(5))
def test_transfer_matrix_matches_frequency_response(seed):
    A, B, C = random_system(seed)
    G = transfer_matrix(A, B, C)
    for omega in (0.3, 1.0, 7.0, 50.0):
        jw = 1j * omega
        reference = C @ np.linalg.solve(jw * np.eye(4) - A, B)
        ours = np.array([[np.polyval(e.num, jw) / np.polyval(e.den, jw) for e in row]
                         for row in G.elements])
        np.testing.assert_allclose(ours, reference, rtol=1e-10)


def test_paper_transfer_functions_match_scipy_and_minreal():
    """theta: 4th order, no cancellation; alpha: the pole at s = 0 cancels
    exactly (theta does not enter the dynamics), leaving 3rd order, as in the
    structure of the paper's eq (25)."""
    theta, alpha = (row[0] for row in transfer_matrix(PAPER_A, PAPER_B, PAPER_C).elements)
    ref_num, ref_den = scipy.signal.ss2tf(PAPER_A, PAPER_B, PAPER_C, np.zeros((2, 1)))
    np.testing.assert_allclose(theta.den, ref_den, rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(theta.num, ref_num[0, 2:], rtol=1e-12)
    assert len(alpha.den) == 4 and len(alpha.num) == 2
    minimal_alpha = control.minreal(control.tf(ref_num[1], ref_den), verbose=False)
    np.testing.assert_allclose(alpha.den, minimal_alpha.den[0][0], rtol=1e-12)
    np.testing.assert_allclose(alpha.num, minimal_alpha.num[0][0][-2:], rtol=1e-9)
    np.testing.assert_allclose(theta.zeros, np.sort_complex(np.roots(ref_num[0, 2:])),
                               rtol=1e-12)
    np.testing.assert_allclose(alpha.poles, np.sort_complex(np.roots(ref_den[:-1])),
                               rtol=1e-12)


def test_exact_transfer_matrix_equals_sympy_inverse():
    s = sympy.Symbol("s")
    A = sympy.Matrix([[0, 1, 0], [0, 0, 1], [-6, -11, -6]])
    B = sympy.Matrix([[0, 1], [0, 0], [1, 2]])
    C = sympy.Matrix([[1, 0, 0], [3, 1, 0]])
    reference = C * (s * sympy.eye(3) - A).inv() * B
    G = transfer_matrix_exact(np.array(A, dtype=float), np.array(B, dtype=float),
                              np.array(C, dtype=float), s)
    for ours, ref in zip(G, reference):
        assert sympy.cancel(ours - ref) == 0


def test_float_data_with_an_exact_common_factor_cancels():
    """diag(-0.1, -0.3) seen only through state 1: the (s + 0.3) factor is
    common to numerator and denominator in exact arithmetic and must go."""
    element = transfer_matrix(np.diag([-0.1, -0.3]), np.array([1.0, 1.0]),
                              np.array([[1.0, 0.0]])).elements[0][0]
    assert element.num == (1.0,)
    assert element.den == (1.0, 0.1)
    assert element.zeros == () and element.poles == (-0.1 + 0j,)


def test_repeated_pole_of_a_double_integrator_is_exact():
    element = transfer_matrix(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([0.0, 1.0]),
                              np.array([1.0, 0.0])).elements[0][0]
    assert element.num == (1.0,) and element.den == (1.0, 0.0, 0.0)
    assert element.poles == (0j, 0j)


def test_zero_element_is_zero_over_one():
    element = transfer_matrix(np.eye(2), np.ones((2, 1)), np.zeros((1, 2))).elements[0][0]
    assert (element.num, element.den, element.zeros, element.poles) == ((0.0,), (1.0,), (), ())


# --- the JSON report ---------------------------------------------------------

def test_analysis_report_of_the_paper_system():
    report = analysis_report(PAPER_A, PAPER_B, PAPER_C)
    assert set(report) == {"ctrb_rank", "obsv_rank", "minimal", "transfer_functions",
                           "smith_mcmillan", "poles", "transmission_zeros"}
    assert json.loads(json.dumps(report, allow_nan=False)) == report
    assert (report["ctrb_rank"], report["obsv_rank"], report["minimal"]) == (4, 4, True)
    theta, alpha = report["transfer_functions"]
    assert (theta["output"], alpha["output"]) == ("theta", "alpha")
    ref_num, ref_den = scipy.signal.ss2tf(PAPER_A, PAPER_B, PAPER_C, np.zeros((2, 1)))
    np.testing.assert_allclose(theta["den"], ref_den, rtol=1e-13, atol=1e-12)
    # SIMO with coprime numerators: M = [1/d; 0], d the lcm = det(sI - A).
    smf = report["smith_mcmillan"]
    assert smf["zero_polynomial"] == [1.0]
    assert smf["diagonal"] == [[[1.0], smf["pole_polynomial"]]]
    np.testing.assert_allclose(smf["pole_polynomial"], np.poly(PAPER_A), rtol=1e-13, atol=1e-12)
    assert report["transmission_zeros"] == []
    eig = np.sort_complex(np.linalg.eigvals(PAPER_A))
    np.testing.assert_allclose([complex(re, im) for re, im in report["poles"]], eig,
                               rtol=0, atol=1e-12)


def test_analysis_report_names_outputs_and_rejects_bad_names():
    report = analysis_report(PAPER_A, PAPER_B, PAPER_C, output_names=["arm", "link"])
    assert [tf["output"] for tf in report["transfer_functions"]] == ["arm", "link"]
    with pytest.raises(QubegenError, match=r"^output_names: expected 2 strings"):
        analysis_report(PAPER_A, PAPER_B, PAPER_C, output_names=("theta",))
    with pytest.raises(QubegenError, match=r"^output_names: expected 2 strings"):
        analysis_report(PAPER_A, PAPER_B, PAPER_C, output_names="theta")


def test_analysis_report_requires_a_single_input():
    with pytest.raises(QubegenError, match=r"^B: expected a single input column"):
        analysis_report(PAPER_A, np.hstack([PAPER_B, PAPER_B]), PAPER_C)


# --- bad input ---------------------------------------------------------------

GOOD = {"A": PAPER_A, "B": PAPER_B, "C": PAPER_C}


@pytest.mark.parametrize("name, value, message", [
    ("A", np.zeros((4, 3)), r"expected a square"),
    ("A", np.zeros((0, 0)), r"expected a square"),
    ("A", np.zeros((2, 2, 2)), r"expected a 2-D array"),
    ("A", np.where(PAPER_A == 1, np.nan, PAPER_A), r"expected finite entries"),
    ("A", PAPER_A * 1j, r"expected a real numeric array"),
    ("A", [["a", "b"], ["c", "d"]], r"expected a real numeric array"),
    ("B", np.zeros((3, 1)), r"expected shape \(4, m\)"),
    ("B", np.zeros((4, 0)), r"expected shape \(4, m\)"),
    ("B", np.array([[0], [0], [np.inf], [1]]), r"expected finite entries"),
    ("B", [[0], [0], [1, 2], [1]], r"expected a real numeric array"),
    ("C", np.zeros((2, 3)), r"expected shape \(l, 4\)"),
    ("C", [[1, 0, 0, None], [0, 1, 0, 0]], r"expected a real numeric array"),
    ("C", np.array([[np.nan, 0, 0, 0]]), r"expected finite entries"),
])
@pytest.mark.parametrize("function", [analyze, analysis_report, transfer_matrix,
                                      transfer_matrix_exact])
def test_bad_matrices_raise_naming_the_argument(function, name, value, message):
    arguments = dict(GOOD, **{name: value})
    with pytest.raises(QubegenError, match=rf"^{name}: {message}"):
        function(**arguments)


def test_overflowing_powers_of_a_raise_naming_a():
    with pytest.raises(QubegenError, match=r"^A: .*overflow"):
        analyze(np.full((4, 4), 1e200), np.ones((4, 1)), np.ones((1, 4)))


def test_ctrb_and_obsv_validate_their_arguments():
    with pytest.raises(QubegenError, match=r"^B: expected shape \(4, m\)"):
        controllability_matrix(PAPER_A, np.zeros((3, 1)))
    with pytest.raises(QubegenError, match=r"^C: expected shape \(l, 4\)"):
        observability_matrix(PAPER_A, np.zeros((1, 3)))


def test_exact_model_keeps_the_exact_zero_of_G_alpha():
    from qubegen.analysis.structure import analysis_report
    from qubegen.model.linear import linear_model
    from qubegen.model.params import load_parameters
    params = load_parameters()
    lin = linear_model(params)
    A, B, C = lin.exact_matrices()
    assert all(entry.is_Rational for entry in list(A) + list(B))
    np.testing.assert_allclose(np.array(A.tolist(), dtype=float), lin.A, rtol=1e-14, atol=1e-13)
    np.testing.assert_allclose(np.array(B.tolist(), dtype=float), lin.B, rtol=1e-14)
    # the physics behind the zero: the motor adds -(Dr Rm + km kt)/Rm theta_dot to
    # the torque kt V/Rm, so the theta_dot column of A is exactly that multiple of B
    q = {name: sympy.Rational(value) for name, value in params.as_dict().items()}
    ratio = -(q["Dr"] * q["Rm"] + q["km"] * q["kt"]) / q["kt"]
    assert A[2:, 2] == ratio * B[2:, :]  # the acceleration rows
    exact = analysis_report(A, B, C)["transfer_functions"][1]["num"]
    rounded = analysis_report(lin.A, lin.B, lin.C)["transfer_functions"][1]["num"]
    assert exact[-1] == 0.0 and rounded[-1] != 0.0 and abs(rounded[-1]) < 1e-12
    assert exact[0] == pytest.approx(rounded[0], rel=1e-14)


def test_a_symbolic_matrix_must_be_rational():
    from qubegen.analysis.structure import analysis_report
    A = sympy.Matrix([[0, 1], [sympy.pi, 0]])
    with pytest.raises(QubegenError, match="A: expected a matrix of rational numbers, got pi"):
        analysis_report(A, [0, 1], [[1, 0]], output_names=("y",))


def test_designing_a_gain_does_not_import_sympy():
    """SymPy's import alone costs 0.3-0.6 s of every start; only the exact analysis
    (``analysis_report``, G(s), Smith-McMillan) needs it, not the numeric ranks a
    design and the Monte Carlo use. A fresh interpreter, so earlier tests do not count."""
    import subprocess
    import sys
    code = ("import sys, qubegen.design.gain, qubegen.robust.montecarlo, qubegen.commands; "
            "import qubegen.analysis.structure as s; "
            "s.controllability_matrix([[0.0, 1.0], [0.0, 0.0]], [0.0, 1.0]); "
            "print('sympy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
