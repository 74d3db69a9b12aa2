"""Margins and gain sensitivity of the loop with integral action (``--method lqi``).

The loop is rebuilt here without qubegen.robust, from the controller's own
recursion (qubegen.controller.reference): the ZOH plant sampled by SciPy,
and a controller whose states are ``y_{k-1}``, ``v_{k-1}`` and the
integrator ``z`` (``z_{k+1} = z_k + Ts theta_k``, ``u_k = -K [y_k; v_k] -
K_i z_k``). python-control gets it as two state-space blocks in series
(``control.ss``) for ``stability_margins`` and ``disk_margins``, and
``control.feedback`` closes it; the closed-loop matrix with a gain, a
complex factor, a delay or a changed gain inserted decides stability by its
eigenvalues.
"""
import json
import math

import numpy as np
import pytest
import scipy.signal

import control as ct

from qubegen.cli import main
from qubegen.controller.from_design import spec_from_design
from qubegen.controller.reference import filter_coefficients
from qubegen.design.gain import design
from qubegen.model.linear import linear_model
from qubegen.model.params import load_parameters
from qubegen.robust.k_sensitivity import k_sensitivity
from qubegen.robust.loop import loop_for
from qubegen.robust.margins import loop_margins
from qubegen.robust.robustness import format_robustness, robustness_report

VARIANT = "quanser"
STEP = 1e-3


@pytest.fixture(scope="module")
def case():
    """The default LQI design on the default pendulum, and what qubegen.robust makes of it."""
    params = load_parameters()
    lin = linear_model(params, VARIANT)
    spec = spec_from_design(design(lin.A, lin.B, "lqi"), params, VARIANT)
    assert spec.K_i is not None
    loop = loop_for(params, VARIANT, spec)
    return {"params": params, "lin": lin, "spec": spec, "loop": loop,
            "margins": loop_margins(loop), "ks": k_sensitivity(loop)}


def _plant(case):
    lin, spec = case["lin"], case["spec"]
    Ad, Bd, *_ = scipy.signal.cont2discrete((lin.A, lin.B, lin.C, np.zeros((2, 1))), spec.Ts,
                                            method="zoh")
    return Ad, Bd, np.asarray(lin.C, dtype=float)


def _controller(case, gains=None):
    """``(A, B, C, D)`` of the controller y_k -> u_k with states [y_prev (2), v_prev (2), z]."""
    spec = case["spec"]
    gains = np.array(tuple(spec.K) + (spec.K_i,) if gains is None else gains, dtype=float)
    K, K_i = gains[:4], gains[4]
    a, b = filter_coefficients(spec)
    Ky, Kv = K[:2], K[2:]
    A = np.zeros((5, 5))
    B = np.zeros((5, 2))
    B[0:2] = np.eye(2)                              # y_prev <- y
    A[2:4, 0:2] = -b * np.eye(2)                    # v_prev <- a v_prev + b (y - y_prev)
    A[2:4, 2:4] = a * np.eye(2)
    B[2:4] = b * np.eye(2)
    A[4, 4] = 1.0                                   # z <- z + Ts theta
    B[4, 0] = spec.Ts
    # u = -(Ky y + Kv v) - K_i z, v = a v_prev + b (y - y_prev)
    C = np.zeros((1, 5))
    C[0, 0:2] = b * Kv
    C[0, 2:4] = -a * Kv
    C[0, 4] = -K_i
    D = -(Ky + b * Kv)[None, :]
    return A, B, C, D


def closed_loop(case, gain=1.0, delay=0, gains=None):
    """The closed loop with ``gain`` (real or complex) and ``delay`` samples at the plant input."""
    Ad, Bd, Cy = _plant(case)
    Ac, Bc, Cc, Dc = _controller(case, gains)
    n = 9 + delay
    A = np.zeros((n, n), dtype=complex)
    row_u = np.zeros(n, dtype=complex)               # u_k as a function of the state
    row_u[:4], row_u[4:9] = Dc @ Cy, Cc
    row_u *= gain
    A[:4, :4] = Ad
    A[4:9, :4] = Bc @ Cy
    A[4:9, 4:9] = Ac
    if delay == 0:
        A[:4] += Bd @ row_u[None, :]
    else:
        A[9] = row_u                                 # the delay line holds w_{k-1} ... w_{k-d}
        for j in range(1, delay):
            A[9 + j, 9 + j - 1] = 1.0
        A[:4, 9 + delay - 1] = Bd[:, 0]
    return A


def same_spectrum(first, second, tol=1e-9):
    """Two eigenvalue lists equal up to order: matched greedily, each within ``tol``."""
    rest = list(np.asarray(second, dtype=complex))
    if len(rest) != len(first):
        return False
    for value in first:
        i = int(np.argmin(np.abs(np.array(rest) - value)))
        if abs(rest[i] - value) > tol:
            return False
        rest.pop(i)
    return True


def radius(matrix):
    return float(np.max(np.abs(np.linalg.eigvals(matrix))))


def stable(matrix):
    return radius(matrix) < 1.0


@pytest.fixture(scope="module")
def python_control_loop(case):
    """L(z) = -C(z) P(z) as python-control state space, from the sampled matrices above."""
    Ad, Bd, Cy = _plant(case)
    Ts = case["spec"].Ts
    plant = ct.ss(Ad, Bd, Cy, np.zeros((2, 1)), Ts)
    controller = ct.ss(*_controller(case), Ts)
    return -(controller * plant)


def test_the_loop_has_the_integrator(case, python_control_loop):
    loop = case["loop"]
    assert loop.gain_names[-1] == "K_i" and loop.K[-1] == case["spec"].K_i
    theta = np.array([1e-5, 1e-3, 0.05, 0.5, 3.0])
    expected = np.array([complex(python_control_loop(np.exp(1j * t))) for t in theta])
    assert np.allclose(loop.loop_gain(theta), expected, rtol=1e-9)
    # python-control's feedback and the recursion's matrix: the same closed loop (the
    # recursion keeps y_prev, a mode at 0 the minimal loop does not have)
    poles = ct.feedback(python_control_loop, 1).poles()
    assert same_spectrum(poles, np.linalg.eigvals(closed_loop(case)))
    ours = np.linalg.eigvals(loop.closed_loop())
    assert same_spectrum(ours, poles[np.abs(poles) > 1e-9])
    # the integrator's slow pole is there (about -0.8 1/s), and the loop is stable
    assert np.min(np.abs(np.log(ours) / case["spec"].Ts)) < 2.0
    assert stable(closed_loop(case))
    # z is a state of the loop: with K_i = 0 its pole stays on the unit circle
    without = np.array(tuple(case["spec"].K) + (0.0,))
    assert radius(loop.closed_loop(K=without)) >= 1.0 - 1e-12


def test_margins_agree_with_python_control(case, python_control_loop):
    m = case["margins"]
    omega = np.geomspace(1e-2, math.pi / case["spec"].Ts * (1 - 1e-9), 20000)
    gm, pm, _, w180, wc, _ = ct.stability_margins(ct.frd(python_control_loop, omega),
                                                  returnall=True)
    for g, w in zip(m.gain_margin, m.gain_margin_frequencies):
        i = np.argmin(np.abs(gm / g - 1.0))
        assert gm[i] == pytest.approx(g, rel=1e-6)
        assert w180[i] == pytest.approx(w, rel=1e-6)
    assert pm[np.argmin(np.abs(pm))] == pytest.approx(m.phase_margin_deg, rel=1e-6)
    assert wc[np.argmin(np.abs(pm))] == pytest.approx(m.crossover_frequency, rel=1e-6)
    assert m.delay_margin_s * m.crossover_frequency == pytest.approx(
        math.radians(m.phase_margin_deg), rel=1e-12)


def test_disk_margin_agrees_with_python_control(case, python_control_loop):
    disk = case["margins"].disk
    omega = np.concatenate([np.geomspace(1e-2, math.pi / case["spec"].Ts * (1 - 1e-9), 20000),
                            np.linspace(0.99, 1.01, 2001) * disk.frequency])
    alpha, _, _ = ct.disk_margins(python_control_loop, np.sort(omega))
    assert alpha == pytest.approx(disk.alpha, rel=1e-6)


@pytest.mark.parametrize("side", [0, 1])
def test_gain_margin_is_the_stability_boundary(case, python_control_loop, side):
    g = case["margins"].gain_margin[side]
    inside, outside = (1 + STEP, 1 - STEP) if side == 0 else (1 - STEP, 1 + STEP)
    assert stable(closed_loop(case, gain=g * inside))
    assert not stable(closed_loop(case, gain=g * outside))
    # the same through python-control's feedback
    assert np.max(np.abs(ct.feedback(g * inside * python_control_loop, 1).poles())) < 1.0
    assert np.max(np.abs(ct.feedback(g * outside * python_control_loop, 1).poles())) > 1.0


def test_phase_and_delay_margins_are_stability_boundaries(case):
    m, loop, Ts = case["margins"], case["loop"], case["spec"].Ts
    phi = math.radians(m.phase_margin_deg)
    assert stable(closed_loop(case, gain=np.exp(-1j * phi * (1 - STEP))))
    assert not stable(closed_loop(case, gain=np.exp(-1j * phi * (1 + STEP))))
    d = math.floor(m.delay_margin_samples)
    assert stable(closed_loop(case, delay=d))
    assert not stable(closed_loop(case, delay=d + 1))
    for whole in (0, 3):   # the exact-delay model against the independent delay line
        assert radius(loop.closed_loop_with_delay(whole * Ts)) == pytest.approx(
            radius(closed_loop(case, delay=whole)), rel=1e-12)
    tau = m.delay_margin_exact_s
    assert abs(tau - m.delay_margin_s) < Ts
    assert stable(loop.closed_loop_with_delay(tau * (1 - STEP)))
    assert not stable(loop.closed_loop_with_delay(tau * (1 + STEP)))


def test_one_sample_of_input_delay_costs_one_sample_of_margin(case):
    late = loop_margins(loop_for(case["params"], VARIANT, case["spec"], input_delay=1))
    assert late.delay_margin_samples == pytest.approx(
        case["margins"].delay_margin_samples - 1.0, rel=1e-9)


def test_every_factor_inside_the_disk_keeps_the_loop_stable(case):
    alpha = case["margins"].disk.alpha
    for r in np.linspace(0.2, 1.0, 5) * alpha * (1 - STEP):
        for angle in np.linspace(0.0, 2 * math.pi, 24, endpoint=False):
            delta = r * np.exp(1j * angle)
            assert stable(closed_loop(case, gain=(1 + delta / 2) / (1 - delta / 2))), (r, angle)


def test_each_gain_interval_is_the_stability_boundary(case):
    gains = np.array(tuple(case["spec"].K) + (case["spec"].K_i,))
    intervals = case["ks"].intervals
    assert [i.name for i in intervals] == ["K_theta", "K_alpha", "K_theta_dot", "K_alpha_dot",
                                           "K_i"]
    for i, interval in enumerate(intervals):
        lower, upper = interval.scale
        assert lower < 1.0 < upper
        for bound, inside, outside in ((lower, 1 + STEP, 1 - STEP), (upper, 1 - STEP, 1 + STEP)):
            assert math.isfinite(bound), interval
            scaled_in, scaled_out = gains.copy(), gains.copy()
            if bound == 0.0:   # K_i = 0 leaves the integrator's pole at z = 1
                scaled_in[i], scaled_out[i] = gains[i] * STEP, -gains[i] * STEP
            else:
                scaled_in[i], scaled_out[i] = gains[i] * bound * inside, \
                    gains[i] * bound * outside
            assert stable(closed_loop(case, gains=scaled_in)), (interval.name, bound)
            assert not stable(closed_loop(case, gains=scaled_out)), (interval.name, bound)
    assert intervals[4].scale[0] == 0.0   # a K_i of the wrong sign destabilises the integrator


@pytest.mark.parametrize("norm", ["2", "inf"])
def test_smallest_destabilising_change_of_the_five_gains(case, norm):
    ks = case["ks"]
    gains = np.array(tuple(case["spec"].K) + (case["spec"].K_i,))
    size, direction = (ks.radius_2, np.array(ks.direction_2)) if norm == "2" else \
        (ks.radius_inf, np.array(ks.direction_inf))
    assert direction.size == 5
    assert stable(closed_loop(case, gains=gains * (1 + (1 - STEP) * direction)))
    assert not stable(closed_loop(case, gains=gains * (1 + (1 + STEP) * direction)))
    rng = np.random.default_rng(2)
    for _ in range(200):
        d = rng.standard_normal(5)
        d *= size * (1 - STEP) / (np.linalg.norm(d) if norm == "2" else np.max(np.abs(d)))
        assert stable(closed_loop(case, gains=gains * (1 + d))), d
    for signs in np.array(np.meshgrid(*[[-1, 1]] * 5)).T.reshape(-1, 5):
        assert stable(closed_loop(case, gains=gains * (1 + ks.radius_inf * (1 - STEP) * signs)))


def test_report_json_and_text(case):
    report = robustness_report(case["params"], VARIANT, case["spec"])
    data = json.loads(json.dumps(report.to_json(), allow_nan=False))
    assert data["K_i"] == case["spec"].K_i
    assert [i["name"] for i in data["k_sensitivity"]["intervals"]][-1] == "K_i"
    assert data["gain_margin"] == list(case["margins"].gain_margin)
    text = format_robustness(report)
    assert "K_i = " in text and "integrator" in text


def test_cli_robustness_method_lqi(capsys):
    assert main(["robustness", "--method", "lqi", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert len(data["k_sensitivity"]["intervals"]) == 5
    assert data["phase_margin_deg"] > 0
