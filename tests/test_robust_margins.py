"""Margins and K sensitivity of the sampled-data loop, against independent computations.

The loop is rebuilt here without qubegen.robust: python-control's ZOH of the
plant and the filters as transfer functions (for ``stability_margins`` and
``disk_margins``), and a closed-loop matrix written from the controller's
own recursion (``y_{k-1}``, ``v_{k-1}`` as states, as
qubegen.controller.reference keeps them) with a gain, a complex factor or a
delay inserted at the plant input, whose eigenvalues decide stability.
"""
import json
import math

import numpy as np
import pytest
import scipy.signal

import control as ct

from qubegen.controller.from_design import spec_from_design
from qubegen.controller.reference import filter_coefficients
from qubegen.design.gain import design
from qubegen.errors import QubegenError
from qubegen.model.linear import linear_model
from qubegen.model.params import load_parameters
from qubegen.robust.k_sensitivity import k_sensitivity
from qubegen.robust.loop import loop_for
from qubegen.robust.margins import loop_margins
from qubegen.robust.robustness import format_robustness, robustness_report

VARIANT = "quanser"
STEP = 1e-3


@pytest.fixture(scope="module", params=["lqr", "acker"])
def case(request):
    """The paper's two designs on the default pendulum (Ackermann's has two gain crossovers)."""
    params = load_parameters()
    lin = linear_model(params, VARIANT)
    spec = spec_from_design(design(lin.A, lin.B, request.param), params, VARIANT)
    loop = loop_for(params, VARIANT, spec)
    return {"params": params, "lin": lin, "spec": spec, "loop": loop,
            "margins": loop_margins(loop), "ks": k_sensitivity(loop)}


def closed_loop(case, gain=1.0, delay=0, K=None):
    """The closed loop with ``gain`` (real or complex) and ``delay`` samples at the plant input."""
    lin, spec = case["lin"], case["spec"]
    K = np.array(spec.K if K is None else K, dtype=float)
    Ad, Bd, *_ = scipy.signal.cont2discrete((lin.A, lin.B, lin.C, np.zeros((2, 1))), spec.Ts,
                                            method="zoh")
    a, b = filter_coefficients(spec)
    C = lin.C
    # u_c = -K [y; v], v = a v_prev + b (y - y_prev), y = C x
    Fx = -(K[:2] + b * K[2:]) @ C
    Fyp, Fvp = b * K[2:], -a * K[2:]
    n = 8 + delay
    A = np.zeros((n, n), dtype=complex)
    row_u = np.zeros(n, dtype=complex)
    row_u[:4], row_u[4:6], row_u[6:8] = Fx, Fyp, Fvp
    row_u *= gain
    A[:4, :4] = Ad
    if delay == 0:
        A[:4] += Bd @ row_u[None, :]
    else:
        A[8] = row_u                       # the delay line holds w_{k-1} ... w_{k-d}
        for j in range(1, delay):
            A[8 + j, 8 + j - 1] = 1.0
        A[:4, 8 + delay - 1] = Bd[:, 0]
    A[4:6, :4] = C                         # y_prev <- y
    A[6:8, :4] = b * C                     # v_prev <- a v_prev + b (y - y_prev)
    A[6:8, 4:6] = -b * np.eye(2)
    A[6:8, 6:8] = a * np.eye(2)
    return A


def radius(matrix):
    return float(np.max(np.abs(np.linalg.eigvals(matrix))))


def stable(matrix):
    return radius(matrix) < 1.0


@pytest.fixture(scope="module")
def python_control_loop(case):
    """L(z) built by python-control alone: ZOH plant times the filtered-state controller."""
    lin, spec = case["lin"], case["spec"]
    K = spec.K
    a, b = filter_coefficients(spec)
    H = ct.tf([b, -b], [1, -a], spec.Ts)
    L = 0
    for angle in (0, 1):   # SISO pieces: python-control converts MIMO only with slycot
        plant = ct.c2d(ct.ss(lin.A, lin.B, lin.C[angle:angle + 1], 0), spec.Ts, method="zoh")
        L = L + ct.ss(K[angle] + K[angle + 2] * H) * plant   # state space: no polynomials
    return L


def test_nominal_loop_matches_the_independent_build(case, python_control_loop):
    theta = np.array([1e-3, 0.05, 0.5, 3.0])
    expected = np.array([complex(python_control_loop(np.exp(1j * t))) for t in theta])
    assert np.allclose(case["loop"].loop_gain(theta), expected, rtol=1e-9)
    assert stable(closed_loop(case))


def test_margins_agree_with_python_control(case, python_control_loop):
    m = case["margins"]
    omega = np.geomspace(1e-2, math.pi / case["spec"].Ts * (1 - 1e-9), 20000)
    gm, pm, _, w180, wc, _ = ct.stability_margins(ct.frd(python_control_loop, omega),
                                                  returnall=True)
    for g in m.gain_margin:
        assert np.min(np.abs(gm / g - 1.0)) < 1e-6
    assert np.min(np.abs(w180 / m.gain_margin_frequencies[0] - 1.0)) < 1e-6
    nearest = min(gm, key=lambda g: abs(math.log(g)))
    assert nearest == pytest.approx(min(m.gain_margin, key=lambda g: abs(math.log(g))), rel=1e-6)
    assert pm[np.argmin(np.abs(pm))] == pytest.approx(m.phase_margin_deg, rel=1e-6)
    assert wc[np.argmin(np.abs(pm))] == pytest.approx(m.crossover_frequency, rel=1e-6)


@pytest.mark.parametrize("side", [0, 1])
def test_gain_margin_is_the_stability_boundary(case, side):
    g = case["margins"].gain_margin[side]
    inside, outside = (1 + STEP, 1 - STEP) if side == 0 else (1 - STEP, 1 + STEP)
    assert stable(closed_loop(case, gain=g * inside))
    assert not stable(closed_loop(case, gain=g * outside))


def test_delay_margin_in_whole_samples(case):
    m = case["margins"]
    d = math.floor(m.delay_margin_samples)
    assert m.delay_margin_s == pytest.approx(m.delay_margin_samples * case["spec"].Ts, rel=1e-12)
    assert stable(closed_loop(case, delay=d))
    assert not stable(closed_loop(case, delay=d + 1))
    # crossover and phase: a delay of exactly the margin uses up the phase margin
    assert m.delay_margin_s * m.crossover_frequency == pytest.approx(
        math.radians(m.phase_margin_deg), rel=1e-12)


def test_exact_delay_margin_of_the_sampled_data_loop(case):
    m, loop, Ts = case["margins"], case["loop"], case["spec"].Ts
    for d in (0, 3):   # whole samples: the same loop as the independent delay line
        assert radius(loop.closed_loop_with_delay(d * Ts)) == pytest.approx(
            radius(closed_loop(case, delay=d)), rel=1e-12)
    tau = m.delay_margin_exact_s
    assert abs(tau - m.delay_margin_s) < Ts   # fractions of a sample differ, not more
    assert stable(loop.closed_loop_with_delay(tau * (1 - STEP)))
    assert not stable(loop.closed_loop_with_delay(tau * (1 + STEP)))


def test_one_sample_of_input_delay_costs_exactly_one_sample_of_margin(case):
    late = loop_margins(loop_for(case["params"], VARIANT, case["spec"], input_delay=1))
    assert late.delay_margin_samples == pytest.approx(
        case["margins"].delay_margin_samples - 1.0, rel=1e-9)
    assert late.crossover_frequency == pytest.approx(case["margins"].crossover_frequency,
                                                     rel=1e-9)


def test_phase_margin_at_the_crossover(case, python_control_loop):
    m = case["margins"]
    L = complex(python_control_loop(np.exp(1j * m.crossover_frequency * case["spec"].Ts)))
    assert abs(L) == pytest.approx(1.0, rel=1e-9)
    assert 180.0 + math.degrees(np.angle(L)) == pytest.approx(m.phase_margin_deg, rel=1e-9)
    # the one crossover: a complex factor e^{-j phi} destabilises from phi = PM on
    phi = math.radians(m.phase_margin_deg)
    assert stable(closed_loop(case, gain=np.exp(-1j * phi * (1 - STEP))))
    assert not stable(closed_loop(case, gain=np.exp(-1j * phi * (1 + STEP))))


def test_disk_margin_agrees_with_python_control(case, python_control_loop):
    disk = case["margins"].disk
    omega = np.concatenate([np.geomspace(1e-2, math.pi / case["spec"].Ts * (1 - 1e-9), 20000),
                            np.linspace(0.99, 1.01, 2001) * disk.frequency])
    alpha, _, _ = ct.disk_margins(python_control_loop, np.sort(omega))
    assert alpha == pytest.approx(disk.alpha, rel=1e-6)
    g_min, g_max = disk.gain_range
    assert g_min == pytest.approx((1 - disk.alpha / 2) / (1 + disk.alpha / 2), rel=1e-12)
    assert g_max == pytest.approx(1 / g_min, rel=1e-12)
    assert disk.phase_deg == pytest.approx(math.degrees(2 * math.atan(disk.alpha / 2)), rel=1e-12)


def test_every_factor_inside_the_disk_keeps_the_loop_stable(case, python_control_loop):
    disk = case["margins"].disk
    for r in np.linspace(0.2, 1.0, 5) * disk.alpha * (1 - STEP):
        for angle in np.linspace(0.0, 2 * math.pi, 24, endpoint=False):
            delta = r * np.exp(1j * angle)
            F = (1 + delta / 2) / (1 - delta / 2)
            assert stable(closed_loop(case, gain=F)), (r, angle)
    # and the boundary is reached: the factor that moves L(omega*) onto -1
    L = complex(python_control_loop(np.exp(1j * disk.frequency * case["spec"].Ts)))
    F = -1.0 / L
    delta = 2 * (F - 1) / (F + 1)
    assert abs(delta) == pytest.approx(disk.alpha, rel=1e-6)
    assert radius(closed_loop(case, gain=F)) == pytest.approx(1.0, abs=1e-9)
    beyond = delta * (1 + STEP)
    assert not stable(closed_loop(case, gain=(1 + beyond / 2) / (1 - beyond / 2)))


def test_each_gain_interval_is_the_stability_boundary(case):
    K = np.array(case["spec"].K)
    for i, interval in enumerate(case["ks"].intervals):
        lower, upper = interval.scale
        assert lower < 1.0 < upper
        for bound, inside, outside in ((lower, 1 + STEP, 1 - STEP), (upper, 1 - STEP, 1 + STEP)):
            assert math.isfinite(bound), interval
            scaled_in, scaled_out = K.copy(), K.copy()
            if bound == 0.0:   # K_theta = 0 leaves the arm's pole at z = 1
                scaled_in[i], scaled_out[i] = K[i] * STEP, -K[i] * STEP
            else:
                scaled_in[i], scaled_out[i] = K[i] * bound * inside, K[i] * bound * outside
            assert stable(closed_loop(case, K=scaled_in)), (interval.name, bound)
            assert not stable(closed_loop(case, K=scaled_out)), (interval.name, bound)
        assert sorted((K[i] * lower, K[i] * upper)) == pytest.approx(list(interval.gains))


@pytest.mark.parametrize("norm", ["2", "inf"])
def test_smallest_destabilising_change_of_K(case, norm):
    ks = case["ks"]
    K = np.array(case["spec"].K)
    size, direction = (ks.radius_2, np.array(ks.direction_2)) if norm == "2" else \
        (ks.radius_inf, np.array(ks.direction_inf))
    measured = np.linalg.norm(direction) if norm == "2" else np.max(np.abs(direction))
    assert measured == pytest.approx(size, rel=1e-6)
    assert stable(closed_loop(case, K=K * (1 + (1 - STEP) * direction)))
    assert not stable(closed_loop(case, K=K * (1 + (1 + STEP) * direction)))
    rng = np.random.default_rng(1)
    for _ in range(300):
        d = rng.standard_normal(4)
        d *= size * (1 - STEP) / (np.linalg.norm(d) if norm == "2" else np.max(np.abs(d)))
        assert stable(closed_loop(case, K=K * (1 + d))), d
    # the max-norm ball's corners are the hardest; all 16 of them stay stable
    for signs in np.array(np.meshgrid(*[[-1, 1]] * 4)).T.reshape(-1, 4):
        assert stable(closed_loop(case, K=K * (1 + ks.radius_inf * (1 - STEP) * signs)))


def test_an_unstable_loop_has_no_margins(case):
    spec = spec_from_design((0.0, 0.0, 0.0, 0.0), case["params"], VARIANT)
    with pytest.raises(QubegenError, match="expected a stable closed loop"):
        loop_margins(loop_for(case["params"], VARIANT, spec))
    with pytest.raises(QubegenError, match="input_delay"):
        loop_for(case["params"], VARIANT, case["spec"], input_delay=-1)


def test_report_json_and_text(case):
    report = robustness_report(case["params"], VARIANT, case["spec"])
    data = json.loads(json.dumps(report.to_json(), allow_nan=False))
    for key in ("gain_margin", "phase_margin_deg", "delay_margin_s", "disk_margin",
                "k_sensitivity"):
        assert key in data
    assert data["gain_margin"] == list(case["margins"].gain_margin)
    assert len(data["k_sensitivity"]["intervals"]) == 4
    text = format_robustness(report)
    assert "gain margin" in text and "K_alpha_dot" in text and "no computational delay" in text


def test_figures_have_deterministic_bytes(tmp_path):
    pytest.importorskip("matplotlib")
    from qubegen.robust.figures import plot_robustness
    params = load_parameters()
    lin = linear_model(params, VARIANT)
    loop = loop_for(params, VARIANT, spec_from_design(design(lin.A, lin.B, "lqr"), params,
                                                      VARIANT))
    margins = loop_margins(loop)
    first = [p.read_bytes() for p in plot_robustness(loop, margins, tmp_path / "a", title="t")]
    second = [p.read_bytes() for p in plot_robustness(loop, margins, tmp_path / "b", title="t")]
    assert first == second and all(b.startswith(b"\x89PNG") for b in first)


def test_a_sign_change_only_in_the_rounding_of_the_grid_is_not_refined():
    # the grid's vectorised values may round to the other side of zero than the pointwise
    # function (K = (1e-300, ...) once sent brentq a bracket without a sign change): such a
    # crossing is kept at the end nearer zero (1e-17 from a root, within rounding), and
    # the real root beside it is still refined
    from qubegen.robust.margins import _sign_change_roots
    fun = lambda theta: 1e-17 + theta * (0.75 - theta)  # 1e-17 at 0, a root near 0.75
    grid = np.array([0.0, 0.25, 1.0])
    rounded = np.array([-1e-17, fun(0.25), fun(1.0)])  # the grid's value at 0 rounded below 0
    roots = _sign_change_roots(fun, grid, rounded)
    assert roots == [0.0, pytest.approx(0.75, abs=1e-15)]
