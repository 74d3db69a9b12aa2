"""Integral action (``--method lqi``): the gain, the disturbance it rejects, the C it becomes.

Independent checks: SciPy's Riccati solver on the augmented matrices, the
steady state of the linear model with the disturbance entered through the
mass matrix (not through the voltage-equivalent the plant uses), the
continuous closed loop's matrix exponential for the reference feed, closed
forms for the anti-windup, and the Python reference for the C.
"""
import math
import shutil

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from qubegen.cli import main
from qubegen.codegen.build import CController
from qubegen.codegen.render import render_texts
from qubegen.controller.from_design import balance_only
from qubegen.controller.reference import ReferenceController, integral_limit
from qubegen.controller.request import DesignRequest, design_request
from qubegen.controller.spec import FLAG_SATURATED, ControllerSpec, canonical_json
from qubegen.design.gain import design
from qubegen.design.lqi import LQI_Q_DIAGONAL, augment, sampled_loop
from qubegen.errors import QubegenError
from qubegen.model import eom
from qubegen.model.linear import linear_model
from qubegen.model.params import load_parameters
from qubegen.sim.closed_loop import plant_for
from qubegen.sim.metrics import check_requirements, step_metrics
from qubegen.sim.simulate import SimOptions, simulate

needs_gcc = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")
PARAMS = load_parameters()
LIN = linear_model(PARAMS, "quanser", "upright")
TORQUE = 0.005  # N m on the arm: 1 V of the QUBE-Servo 2's motor (Rm/kt = 200 V/(N m))
QUIET = SimOptions(duration=10.0, noise=False, quantize=False, step_size=0.0)


def spec_of(method, **flags):
    return design_request(DesignRequest(method=method, **flags), PARAMS, LIN)[1]


LQI = spec_of("lqi")
LQR = spec_of("lqr")


def test_gain_is_scipy_care_on_the_augmented_model():
    A_a = np.block([[LIN.A, np.zeros((4, 1))], [np.eye(1, 4), np.zeros((1, 1))]])
    B_a = np.vstack([LIN.B.reshape(4, 1), [[0.0]]])
    P = scipy.linalg.solve_continuous_are(A_a, B_a, np.diag(LQI_Q_DIAGONAL), np.eye(1))
    expected = (B_a.T @ P).ravel()
    d = design(LIN.A, LIN.B, "lqi")
    np.testing.assert_allclose(d.K + (d.K_i,), expected, rtol=1e-9)
    np.testing.assert_array_equal(augment(LIN.A, LIN.B)[0], A_a)
    np.testing.assert_allclose(sorted(np.linalg.eigvals(A_a - B_a @ expected[None]).real),
                               sorted(z.real for z in d.closed_loop_poles), rtol=1e-8)
    # the sampled loop (ZOH plant, forward-Euler integrator) is stable too
    assert max(abs(np.linalg.eigvals(sampled_loop(LIN.A, LIN.B, d.K, d.K_i, 1e-3)))) < 1.0


def test_reference_feed_leaves_the_slow_mode_unexcited():
    # the continuous closed loop from the step's initial condition [-e1, c]:
    # with the feed c the state is ~0 once the fast poles (<= -5 1/s) have
    # died, without it the integrator's mode (-0.83 1/s) is still there
    d = design(LIN.A, LIN.B, "lqi")
    A_a, B_a = augment(LIN.A, LIN.B)
    closed = A_a - B_a @ np.array([d.K + (d.K_i,)])
    at_4s = {c: np.max(np.abs(scipy.linalg.expm(closed * 4.0) @ np.array([-1.0, 0, 0, 0, c])))
             for c in (0.0, d.integral_feed)}
    assert at_4s[0.0] > 1e-2 and at_4s[d.integral_feed] < 1e-6
    t = np.linspace(0.0, 8.0, 801)
    theta = [(scipy.linalg.expm(closed * s) @ np.array([-1.0, 0, 0, 0, d.integral_feed]))[0]
             for s in t]
    assert max(theta) < 1e-9  # no overshoot of the step on the linear model


def disturbance_offset(spec):
    """theta at rest under TORQUE: -(A - BK)^-1 E d, E from the mass matrix at upright."""
    M = np.array(eom.function("quanser", "mass_matrix")((0.0, math.pi, 0.0, 0.0), PARAMS,
                                                        math.sin, math.cos))
    E = np.concatenate([np.zeros(2), np.linalg.solve(M, [1.0, 0.0])])
    closed = LIN.A - LIN.B.reshape(4, 1) @ np.array([spec.K])
    return float(-np.linalg.solve(closed, E * TORQUE)[0])


def test_lqr_leaves_the_predicted_offset_and_lqi_removes_it():
    plant = plant_for(PARAMS, "quanser", arm_torque=TORQUE)
    lqr_run = simulate(plant, ReferenceController(LQR), QUIET)
    predicted = disturbance_offset(LQR)
    assert predicted < -0.2  # a quarter radian: the offset is not small
    assert lqr_run.x[-1, 0] == pytest.approx(predicted, rel=1e-4)
    lqi_run = simulate(plant, ReferenceController(LQI), SimOptions(duration=20.0, noise=False,
                                                                   quantize=False, step_size=0.0))
    assert abs(lqi_run.x[-1, 0]) < 1e-4


def test_with_noise_and_the_step_lqi_meets_the_requirements_and_lqr_does_not():
    plant = plant_for(PARAMS, "quanser", arm_torque=TORQUE)
    lqi = step_metrics(simulate(plant, ReferenceController(LQI), SimOptions()))
    lqr = step_metrics(simulate(plant, ReferenceController(LQR), SimOptions()))
    assert abs(lqi.steady_state_error) < 5e-3 < 0.2 < lqr.steady_state_error
    assert all(check["pass"] for check in check_requirements(lqi).values())
    assert not check_requirements(lqr)["settled"]["pass"]


def test_without_disturbance_the_step_does_not_overshoot():
    # the reference feed keeps the pi/2 step as LQR's: within the 2 % band
    plant = plant_for(PARAMS, "quanser")
    metrics = step_metrics(simulate(plant, ReferenceController(LQI), SimOptions()))
    assert metrics.overshoot_percent < 2.0 and metrics.settling_time < 1.5
    assert all(check["pass"] for check in check_requirements(metrics).values())


def steps(controller, samples):
    out = []
    for sample in samples:
        out.append((controller.step(*sample), controller.status))
    return out


def test_anti_windup_freezes_the_integrator_while_saturated_and_outside_the_window():
    spec = ControllerSpec(K=(-5.0, 0.0, 0.0, 0.0), K_i=-2.0)
    ctrl = ReferenceController(spec)
    up = math.pi
    # 100 saturated samples (e = 10 rad: u = 50 V), 50 outside the window
    history = steps(ctrl, [(10.0, up, 0.0)] * 100 + [(0.1, up + 1.0, 0.0)] * 50)
    assert all(status & FLAG_SATURATED for _, status in history[:100])
    # then e = 0.1 rad: had z integrated, u would carry it; it is the bare K e
    u, _ = ctrl.step(0.1, up, 0.0), None
    assert u == 5.0 * 0.1
    # unsaturated samples integrate by forward Euler: u_k = 0.5 + 2 (k Ts 0.1)
    z = 1e-3 * 0.1
    for _ in range(10):
        assert ctrl.step(0.1, up, 0.0) == 5.0 * 0.1 + 2.0 * z
        z += 1e-3 * 0.1


def test_integrator_is_bounded_by_v_max_over_k_i():
    spec = ControllerSpec(K=(-5.0, 0.0, 0.0, 0.0), K_i=-2.0, integral_feed=0.5)
    ctrl = ReferenceController(spec)
    ctrl.step(0.0, math.pi, 0.0)
    u = ctrl.step(1e5, math.pi, 1e5)  # a huge reference step: z = 0.5 * 1e5, clamped
    assert u == 2.0 * integral_limit(spec) == spec.V_max


def test_spec_hash_and_code_unchanged_without_integral_action():
    assert "K_i" not in canonical_json(LQR) and "integral_feed" not in canonical_json(LQR)
    assert '"K_i":' in canonical_json(LQI)
    for name, text in render_texts(balance_only(LQR)) + render_texts(LQR):
        assert "QUBE_K_I" not in text and "integral" not in text
    header = dict(render_texts(LQI))["qube_controller.h"]
    assert "#define QUBE_K_I (" in header and "#define QUBE_Z_MAX (" in header


@pytest.mark.parametrize("fields, message", [
    (dict(K_i=0.0), "K_i: expected None"), (dict(K_i=math.nan), "K_i: expected a finite"),
    (dict(K_i=1e-320), "V_max / |K_i| finite"),
    (dict(integral_feed=0.5), "integral_feed: expected 0"),
])
def test_spec_refuses_bad_integral_fields(fields, message):
    with pytest.raises(QubegenError, match=message.replace("|", r"\|")):
        ControllerSpec(K=(1.0, 2.0, 3.0, 4.0), **fields)


def test_flags_round_trip():
    request = DesignRequest.from_flags("lqi", Q="15,4,0.5,0.2,30", R="2")
    assert request.flags() == "--method lqi --Q 15,4,0.5,0.2,30 --R 2"
    assert DesignRequest.from_flags(*request.flags().split()[1::2][:1],
                                    Q="15,4,0.5,0.2,30", R="2") == request


@pytest.mark.parametrize("argv, message", [
    (["design", "--method", "lqi", "--Q", "1,2,3"], "--Q: expected 4 entries"),
    (["design", "--Q", "1,2,3,4,5"], "--Q: expected 4 entries, got 5"),
    (["design", "--method", "lqi", "--Q", "15,4,0.5,0.2,-1"],
     "Q: expected a positive semidefinite matrix, got eigenvalue -1"),
    (["simulate", "--arm-torque", "nan"], "--arm-torque: expected a finite number in N m, got 'nan'"),
    (["simulate", "--coulomb-arm", "-0.1"], "--coulomb-arm: expected a finite number >= 0 N m"),
    (["simulate", "--arm-torque", "abc"], "--arm-torque"),
])
def test_bad_flags_are_one_line_and_exit_2(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and "Traceback" not in err


@pytest.fixture(scope="module")
def c_builds(tmp_path_factory):
    root = tmp_path_factory.mktemp("lqi_c")
    return {(name, real): CController(spec, real, root)
            for name, spec in (("whole", LQI), ("balance", balance_only(LQI)))
            for real in ("double", "float")}


@needs_gcc
@pytest.mark.parametrize("name", ["whole", "balance"])
def test_c_double_equals_the_reference_in_closed_loop_with_the_integrator(c_builds, name):
    spec = LQI if name == "whole" else balance_only(LQI)
    plant = plant_for(PARAMS, "quanser", arm_torque=TORQUE)
    reference = simulate(plant, ReferenceController(spec), SimOptions())
    c_run = simulate(plant, c_builds[name, "double"], SimOptions())
    np.testing.assert_array_equal(c_run.u, reference.u)
    np.testing.assert_array_equal(c_run.flags, reference.flags)
    assert abs(step_metrics(reference).steady_state_error) < 5e-3  # the integrator worked
    float_run = simulate(plant, c_builds[name, "float"], SimOptions(quantize=False))
    unquantized = simulate(plant, ReferenceController(spec), SimOptions(quantize=False))
    assert np.max(np.abs(float_run.x[:, :2] - unquantized.x[:, :2])) < 1e-3


SPECIAL = [math.nan, math.inf, -math.inf, 1e308, -1e308, 1e6, -1e6, 0.0]
angles = st.one_of(st.floats(-20.0, 20.0), st.sampled_from(SPECIAL), st.floats())
pendulum = st.one_of(st.floats(math.pi - 0.6, math.pi + 0.6), angles)
samples = st.lists(st.tuples(angles, pendulum, angles), min_size=1, max_size=80)


@needs_gcc
@settings(max_examples=200, deadline=None)
@given(sequence=samples, name=st.sampled_from(["whole", "balance"]))
def test_c_with_the_integrator_is_safe_and_equals_the_reference_on_any_input(c_builds, sequence,
                                                                            name):
    spec = LQI if name == "whole" else balance_only(LQI)
    theta, alpha, ref = (np.array(column) for column in zip(*sequence))
    reference = ReferenceController(spec)
    expected = [(reference.step(*s), reference.status) for s in sequence]
    for real in ("double", "float"):
        c = c_builds[name, real]
        c.reset()
        u, flags = c.step_many(theta, alpha, ref)
        u = u.astype(float)
        assert np.all(np.isfinite(u)) and np.all(np.abs(u) <= spec.V_max)
        if real == "double":
            np.testing.assert_array_equal(u, [e[0] for e in expected])
            np.testing.assert_array_equal(flags.astype(int), [e[1] for e in expected])
