"""The whole controller in closed loop from hanging: Python, the C build, the C SIL, faults, Monte Carlo.

The plant is the nonlinear ``quanser`` model of the default parameter set
(the paper's damping) unless said otherwise, 1 kHz, with the paper's noise
and the 2048-count encoder. The independent side of every bit-exact check
is :func:`qubegen.sim.simulate.simulate` stepping the Python reference
(:class:`qubegen.controller.reference.ReferenceController` with the
supervisor); the C side is the generated controller through cffi
(:class:`qubegen.codegen.build.CController`), or the whole loop in C
(:mod:`qubegen.sim.sil`), plant faults included.

The float build is bounded, not bit-exact: replayed on the double run's own
measurements (rounded to float), it gives the same status on every sample
and the same voltage to a median of about 4e-6 V, 99.9 % of samples within
1e-3 V and all within 0.05 V (a switching condition of the law, such as
the relay's sign or a clamp, that falls on the other side by rounding would
differ by up to 2 QUBE_SWINGUP_V_MAX; none does on these runs). In closed
loop the rounding moves the trajectory, like any encoder-count crossing,
so there it must only do the job: catch, balance, no fault.
"""
import dataclasses
import math
import shutil

import numpy as np
import pytest

from qubegen.codegen.build import CController
from qubegen.controller.from_design import spec_from_design, with_supervisor
from qubegen.controller.reference import ReferenceController
from qubegen.controller.spec import (FAULT_ARM_LIMIT, FAULT_SENSOR, FAULT_STALL, FLAG_BALANCING,
                                     FLAG_FAULT, FLAG_SWINGING, sample_count)
from qubegen.controller.supervisor import MODE_BALANCING
from qubegen.design.gain import design
from qubegen.model.linear import linear_model
from qubegen.model.params import PARAMETER_NAMES, load_parameters
from qubegen.sim import sil
from qubegen.sim.closed_loop import plant_for
from qubegen.sim.simulate import HANGING, SimOptions, hanging, simulate
from qubegen.sim.sil_whole import swingup_statistics

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")

PARAMS = load_parameters()
QUANSER_DAMPING = PARAMS.replace(Dr=1e-3, Dp=5e-5)
#: Quanser's damping on a motor whose kt / Rm is 18 % above nominal: the law
#: brings the pendulum up too fast for the LQR.
STRONG_AND_LIGHT = QUANSER_DAMPING.replace(kt=PARAMS.kt * 1.09, Rm=PARAMS.Rm * 0.92)
LIN = linear_model(PARAMS, "quanser")
SPEC = spec_from_design(design(LIN.A, LIN.B, "lqr"), PARAMS, "quanser")
SUP = SPEC.supervisor
FROM_HANGING = hanging(duration=10.0, seed=3)


def deviation_deg(alpha):
    """|wrap(alpha - pi)| in degrees."""
    return math.degrees(abs(math.remainder(alpha - math.pi, 2 * math.pi)))


def catch_time(result):
    """First sample with BALANCING after one with SWINGING, in s (None: none)."""
    swung = np.cumsum((result.flags & FLAG_SWINGING) != 0) > 0
    caught = np.nonzero(((result.flags & FLAG_BALANCING) != 0) & swung)[0]
    return float(result.t[caught[0]]) if caught.size else None


@pytest.fixture(scope="module")
def build_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("swingup")


@pytest.fixture(scope="module")
def plant():
    return plant_for(PARAMS, "quanser")


@pytest.fixture(scope="module")
def reference_run(plant):
    controller = ReferenceController(SPEC)
    result = simulate(plant, controller, FROM_HANGING)
    return result, controller.fault


@pytest.fixture(scope="module")
def fixed_sil(plant, build_dir):
    return sil.build_sil(plant, SPEC, build_dir=build_dir)


def test_the_hanging_start():
    assert HANGING == (0.0, 0.0, 0.0, 0.0)
    options = hanging(duration=2.0)
    assert options.x0 == HANGING and options.step_size == 0.0 and not options.has_faults


def test_swing_up_from_hanging_catches_and_balances(reference_run):
    result, fault = reference_run
    t = catch_time(result)
    assert t is not None and t < 5.0
    assert fault == 0 and FLAG_FAULT not in result.flags
    assert result.flags[-1] & FLAG_BALANCING
    assert deviation_deg(result.x[-1, 1]) < 3.0
    assert np.max(np.abs(result.x[:, 0])) < SUP.arm_limit
    assert np.max(np.abs(result.u)) <= SPEC.V_max
    swinging = (result.flags & FLAG_SWINGING) != 0
    assert np.max(np.abs(result.u[swinging])) <= SUP.swingup_v_max


def test_the_kick_from_rest_starts_the_motion(plant):
    """Exactly at rest, no noise: the relay kicks and the pendulum swings within 0.1 s."""
    result = simulate(plant, ReferenceController(SPEC),
                      hanging(duration=0.1, noise=False, quantize=False))
    assert result.u[0] == SUP.swingup_v_max
    assert np.max(np.abs(result.x[:, 1])) > math.radians(5.0)
    assert np.max(np.abs(result.x[:, 0])) > 0.05


def test_c_double_build_equals_the_reference_from_hanging(plant, reference_run, build_dir):
    result, fault = reference_run
    controller = CController(SPEC, "double", build_dir)
    c_run = simulate(plant, controller, FROM_HANGING)
    np.testing.assert_array_equal(c_run.x, result.x)
    np.testing.assert_array_equal(c_run.u, result.u)
    np.testing.assert_array_equal(c_run.flags, result.flags)
    assert controller.fault == fault


def test_c_sil_equals_the_reference_from_hanging(fixed_sil, reference_run):
    result, _ = reference_run
    run = fixed_sil.run(FROM_HANGING)
    np.testing.assert_array_equal(run.x, result.x)
    np.testing.assert_array_equal(run.u, result.u)
    np.testing.assert_array_equal(run.y, result.y)
    np.testing.assert_array_equal(run.flags, result.flags)


FAULTY = {
    "blocked arm": hanging(duration=4.0, seed=1, block_time=0.5),
    "encoder loss": hanging(duration=3.0, seed=1, encoder_loss_time=1.5),
    "end stops": hanging(duration=5.0, seed=1, end_stops=1.0),
    # 9 rad/s: the pendulum falls past the 30 deg fall window and is swung up again;
    # a 10 rad/s push drives the arm past QUBE_ARM_LIMIT, which latches (tested below)
    "push": SimOptions(duration=6.0, seed=1, step_size=0.0, push=(1.0, 9.0)),
    "reference step": SimOptions(duration=3.0, seed=1, step_time=1.0, step_size=2.4),
}


@pytest.mark.parametrize("name", sorted(FAULTY))
def test_c_sil_equals_the_reference_with_plant_faults(plant, fixed_sil, name):
    options = FAULTY[name]
    python = simulate(plant, ReferenceController(SPEC), options)
    run = fixed_sil.run(options)
    np.testing.assert_array_equal(run.x, python.x)
    np.testing.assert_array_equal(run.y, python.y)  # NaN where the encoders are gone
    np.testing.assert_array_equal(run.flags, python.flags)


def test_a_blocked_arm_latches_the_stall_at_the_stall_time(plant):
    stall = sample_count(SUP.stall_time, SPEC.Ts)
    controller = ReferenceController(SPEC)
    result = simulate(plant, controller, hanging(duration=4.0, block_time=0.0))
    latched = int(np.argmax(result.flags == FLAG_FAULT))
    assert controller.fault == FAULT_STALL
    assert abs(latched + 1 - stall) <= 1  # QUBE_STALL_TIME +- 1 sample
    assert np.all(result.x[:, 0] == 0.0) and np.all(result.x[:, 2] == 0.0)  # blocked
    assert np.max(np.abs(result.x[:, 1])) < 0.01  # the held arm does not shake the pendulum
    assert np.all(result.u[latched:] == 0.0)


def test_a_blocked_arm_during_swing_up_latches_the_stall(plant):
    controller = ReferenceController(SPEC)
    result = simulate(plant, controller, hanging(duration=8.0, block_time=1.0))
    assert controller.fault == FAULT_STALL
    latched = result.t[int(np.argmax(result.flags == FLAG_FAULT))]
    assert 1.0 + SUP.stall_time <= latched < 1.0 + 2 * SUP.stall_time


def test_an_arm_driven_past_the_limit_latches_at_the_limit(plant):
    """Balancing with a reference beyond the arm limit: the fault at the first sample past it."""
    controller = ReferenceController(SPEC)
    result = simulate(plant, controller, FAULTY["reference step"])
    assert controller.fault == FAULT_ARM_LIMIT
    latched = int(np.argmax(result.flags == FLAG_FAULT))
    assert abs(result.y[latched, 0]) > SUP.arm_limit
    assert np.all(np.abs(result.y[:latched, 0]) <= SUP.arm_limit)
    assert np.all(result.flags[:latched] & FLAG_BALANCING)


def test_encoder_loss_latches_after_its_timeout(plant):
    controller = ReferenceController(SPEC)
    options = FAULTY["encoder loss"]
    result = simulate(plant, controller, options)
    lost = options.sample_at(options.encoder_loss_time)
    timeout = sample_count(SUP.sensor_timeout, SPEC.Ts)
    assert controller.fault == FAULT_SENSOR
    assert int(np.argmax(result.flags == FLAG_FAULT)) == lost + timeout - 1
    assert np.all(np.isnan(result.y[lost:])) and np.all(result.u[lost:] == 0.0)


def test_a_push_during_balance_is_recaught(plant):
    controller = ReferenceController(SPEC)
    result = simulate(plant, controller, FAULTY["push"])
    pushed = FAULTY["push"].sample_at(1.0)
    after = result.flags[pushed:]
    assert np.all(result.flags[:pushed] == FLAG_BALANCING)
    assert np.any(after & FLAG_SWINGING)  # it fell beyond the fall window ...
    assert after[-1] & FLAG_BALANCING and controller.fault == 0  # ... and was caught again
    assert deviation_deg(result.x[-1, 1]) < 3.0


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_the_lqr_recovers_from_the_edge_of_the_fall_window(plant, sign):
    """Balancing (no catch from swing-up) at 29.9 degrees at rest: back upright, arm inside its limit."""
    controller = ReferenceController(SPEC)
    controller._supervisor.mode = MODE_BALANCING  # as if balancing when the pendulum got there
    tilted = SimOptions(duration=5.0, step_size=0.0,
                        x0=(0.0, math.pi + sign * math.radians(29.9), 0.0, 0.0))
    result = simulate(plant, _NoReset(controller), tilted)
    assert np.all(result.flags & FLAG_BALANCING) and controller.fault == 0
    assert deviation_deg(result.x[-1, 1]) < 1.0
    assert np.max(np.abs(result.x[:, 0])) < SUP.arm_limit


class _NoReset:
    """A controller whose reset() keeps the state it was given (simulate resets first)."""

    def __init__(self, inner):
        self.inner = inner

    @property
    def status(self):
        return self.inner.status

    def reset(self):
        pass

    def step(self, theta, alpha, theta_ref):
        return self.inner.step(theta, alpha, theta_ref)


def test_end_stops_hold_the_arm(plant):
    result = simulate(plant, ReferenceController(SPEC), FAULTY["end stops"])
    assert np.max(np.abs(result.x[:, 0])) == 1.0


@pytest.mark.parametrize("params", [
    pytest.param(PARAMS, id="paper damping"),
    pytest.param(PARAMS.replace(Dr=1.25e-3, Dp=2e-4), id="between"),
    pytest.param(QUANSER_DAMPING, id="quanser damping"),
])
def test_swing_up_on_the_damping_range(params):
    """The controller designed on the nominal set, the plant with the damping changed."""
    controller = ReferenceController(SPEC)
    result = simulate(plant_for(params, "quanser"), controller, FROM_HANGING)
    assert catch_time(result) is not None and controller.fault == 0
    assert deviation_deg(result.x[-1, 1]) < 3.0


def test_a_catch_too_fast_is_refused_and_the_pendulum_comes_round(build_dir):
    """The catch gate (QUBE_CATCH_V) in closed loop, the C equal to the reference on it.

    Without the gate the same pendulum is caught on its first arrival and
    thrown, and never balances in the 10 s.
    """
    plant = plant_for(STRONG_AND_LIGHT, "quanser")
    controller = ReferenceController(SPEC)
    result = simulate(plant, controller, FROM_HANGING)
    assert controller.fault == 0 and result.flags[-1] & FLAG_BALANCING
    assert deviation_deg(result.x[-1, 1]) < 3.0
    in_window = np.array([deviation_deg(a) for a in result.y[:, 1]]) \
        <= math.degrees(SUP.catch_window)
    assert np.any(in_window & ((result.flags & FLAG_SWINGING) != 0)), "a catch was refused"
    c_run = simulate(plant, CController(SPEC, "double", build_dir), FROM_HANGING)
    np.testing.assert_array_equal(c_run.u, result.u)
    np.testing.assert_array_equal(c_run.flags, result.flags)
    ungated = dataclasses.replace(SPEC, supervisor=dataclasses.replace(SUP, catch_overdrive=1e6))
    thrown = simulate(plant, ReferenceController(ungated), FROM_HANGING)
    assert catch_time(thrown) < 1.0 and deviation_deg(thrown.x[-1, 1]) > 30.0


def test_the_margin_grows_when_the_pump_stalls(build_dir):
    """The law derived from a set with Quanser's light damping, on such a pendulum whose
    motor is 8 % weaker (Rm): its margin is too small to reach the window; after T_relax
    it grows (margin_grow) and the pendulum is caught. Without the growth, never.
    """
    light = PARAMS.replace(Dr=1e-3, Dp=5e-5)
    lin = linear_model(light, "quanser")
    spec = spec_from_design(design(lin.A, lin.B, "lqr"), light, "quanser")
    law = spec.supervisor.swingup
    plant = plant_for(light.replace(Rm=PARAMS.Rm * 1.08), "quanser")
    controller = ReferenceController(spec)
    result = simulate(plant, controller, FROM_HANGING)
    assert catch_time(result) > law.n_relax * spec.Ts and controller.fault == 0
    assert deviation_deg(result.x[-1, 1]) < 3.0
    c_run = simulate(plant, CController(spec, "double", build_dir), FROM_HANGING)
    np.testing.assert_array_equal(c_run.u, result.u)
    np.testing.assert_array_equal(c_run.flags, result.flags)
    no_growth = dataclasses.replace(spec, supervisor=dataclasses.replace(
        spec.supervisor, swingup=dataclasses.replace(law, margin_grow=0.0)))
    assert catch_time(simulate(plant, ReferenceController(no_growth), FROM_HANGING)) is None


def test_refused_catches_cut_the_margin_until_the_pendulum_is_caught(build_dir):
    """The QUBE-Servo 3 set with a pendulum 5 % longer and 5 % lighter arrives too fast
    again and again; each refused arrival cuts the law's margin by margin_cut, and it is
    caught and balanced. Without the cut (margin_cut = 1) the arm limit latches."""
    params = load_parameters("qube_servo3")
    lin = linear_model(params, "quanser")
    spec = spec_from_design(design(lin.A, lin.B, "lqr"), params, "quanser")
    plant = plant_for(params.replace(Lp=params.Lp * 1.05, mp=params.mp * 0.95), "quanser")
    controller = ReferenceController(spec)
    result = simulate(plant, controller, FROM_HANGING)
    assert controller.fault == 0 and result.flags[-1] & FLAG_BALANCING
    assert deviation_deg(result.x[-1, 1]) < 3.0
    # independently of the supervisor's count: a sample in the window while swinging is a
    # refusal, and each run of them one arrival
    in_window = np.array([deviation_deg(a) for a in result.y[:, 1]]) \
        <= math.degrees(spec.supervisor.catch_window)
    refused = (in_window & ((result.flags & FLAG_SWINGING) != 0)).astype(int)
    arrivals = int(np.sum(np.diff(np.concatenate([[0], refused])) == 1))
    assert arrivals >= 2
    # the controller replayed on the run's own measurements: the margin's scale just
    # before the catch is one cut per arrival, and the catch restores it
    replay = ReferenceController(spec)
    scales = []
    for y, reference in zip(result.y, result.theta_ref):
        replay.step(y[0], y[1], reference)
        scales.append(replay._supervisor._margin_scale)
    caught = int(np.argmax((result.flags & FLAG_BALANCING) != 0))
    assert scales[caught - 1] == pytest.approx(0.7 ** arrivals, rel=1e-15)
    assert scales[caught] == 1.0
    c_run = simulate(plant, CController(spec, "double", build_dir), FROM_HANGING)
    np.testing.assert_array_equal(c_run.u, result.u)
    np.testing.assert_array_equal(c_run.flags, result.flags)
    uncut = dataclasses.replace(spec, supervisor=dataclasses.replace(spec.supervisor,
                                                                     margin_cut=1.0))
    controller = ReferenceController(uncut)
    simulate(plant, controller, FROM_HANGING)
    assert controller.fault == FAULT_ARM_LIMIT


def test_refused_catches_slow_the_pump_until_the_pendulum_is_caught(build_dir):
    """The QUBE-Servo 3 set with a pendulum 8 % lighter on a stronger motor (kt +8 %, Rm
    -5 %): its pump brings the pendulum up with the arm running with it, too fast for the
    LQR. The refusals cut the margin and slow the pump (W_keep), and it is caught within
    2 s and balanced. With the pump's speed uncut (W_keep = 1), it is never caught."""
    params = load_parameters("qube_servo3")
    lin = linear_model(params, "quanser")
    spec = spec_from_design(design(lin.A, lin.B, "lqr"), params, "quanser")
    plant = plant_for(params.replace(mp=params.mp * 0.92, kt=params.kt * 1.08,
                                     Rm=params.Rm * 0.95), "quanser")
    controller = ReferenceController(spec)
    result = simulate(plant, controller, FROM_HANGING)
    assert controller.fault == 0 and catch_time(result) < 2.0
    assert deviation_deg(result.x[-1, 1]) < 3.0
    in_window = np.array([deviation_deg(a) for a in result.y[:, 1]]) \
        <= math.degrees(spec.supervisor.catch_window)
    assert np.any(in_window & ((result.flags & FLAG_SWINGING) != 0)), "an arrival was refused"
    c_run = simulate(plant, CController(spec, "double", build_dir), FROM_HANGING)
    np.testing.assert_array_equal(c_run.u, result.u)
    np.testing.assert_array_equal(c_run.flags, result.flags)
    law = spec.supervisor.swingup
    uncut = dataclasses.replace(spec, supervisor=dataclasses.replace(
        spec.supervisor, swingup=dataclasses.replace(law, W_keep=1.0)))
    assert catch_time(simulate(plant, ReferenceController(uncut), FROM_HANGING)) is None


def test_float_build_is_bounded_on_the_same_inputs(reference_run, build_dir):
    result, _ = reference_run
    y = result.y.astype(np.float32).astype(float)
    reference = ReferenceController(SPEC)
    expected = np.array([reference.step(a, b, r) for a, b, r in zip(y[:, 0], y[:, 1],
                                                                     result.theta_ref)])
    single = CController(SPEC, "float", build_dir)
    u, flags = single.step_many(y[:, 0], y[:, 1], result.theta_ref)
    difference = np.abs(u - expected)
    np.testing.assert_array_equal(flags, result.flags)
    assert np.median(difference) < 1e-5
    assert np.mean(difference > 1e-3) <= 1e-3 and np.max(difference) < 0.05


def test_float_build_swings_up_and_balances_in_closed_loop(plant, build_dir):
    single = CController(SPEC, "float", build_dir)
    result = simulate(plant, single, FROM_HANGING)
    assert catch_time(result) is not None and single.fault == 0
    assert deviation_deg(result.x[-1, 1]) < 3.0


def monte_carlo_sets(n, seed):
    """Every parameter +-10 %, the damping uniform between Quanser's tuned and the paper's."""
    sets = sil.perturbed_parameter_sets(PARAMS, n, spread=0.1, seed=seed)
    rng = np.random.default_rng(seed + 1)
    sets[:, PARAMETER_NAMES.index("Dr")] = rng.uniform(1e-3, 1.5e-3, n)
    sets[:, PARAMETER_NAMES.index("Dp")] = rng.uniform(5e-5, 5e-4, n)
    return sets


def test_monte_carlo_from_hanging_in_the_c_batch(build_dir, capsys):
    """50 pendulums from hanging at rest, noise and quantization: the statistics, printed."""
    sets = monte_carlo_sets(50, seed=7)
    batch = sil.simulate_batch("quanser", SPEC, FROM_HANGING, sets, build_dir=build_dir)
    stats = swingup_statistics(batch, SUP.arm_limit)
    with capsys.disabled():
        print(f"\nswing-up Monte Carlo, {stats['runs']} runs from hanging (+-10 %, Dr in "
              f"[1e-3, 1.5e-3], Dp in [5e-5, 5e-4]): success {100 * stats['success_rate']:.1f} %, "
              f"catch median {stats['catch_median']:.2f} s, p90 {stats['catch_p90']:.2f} s, "
              f"max {stats['catch_max']:.2f} s, peak |V| {stats['peak_voltage']:.1f} V, "
              f"peak |theta| {stats['peak_theta']:.2f} rad, {stats['faults']} faults")
    assert stats["success_rate"] >= 0.8
    assert stats["catch_median"] < 2.0 and stats["peak_voltage"] <= SPEC.V_max
    # the supervisor's invariant: an arm well past its limit has latched the fault
    past = batch.max_abs_theta > SUP.arm_limit + 0.02
    assert np.all(batch.fault[past] == FAULT_ARM_LIMIT)
    # a row of the batch is its run alone, and the summaries are that run's
    parametric = sil.build_sil_parametric("quanser", SPEC, build_dir=build_dir)
    row = int(np.argmax(batch.fault != 0)) if np.any(batch.fault) else 0
    run = parametric.run(FROM_HANGING, sets[row])
    np.testing.assert_array_equal(run.x[-1], batch.x_final[row])
    assert batch.max_abs_theta[row] == np.max(np.abs(run.x[:, 0]))
    expected = catch_time(run)
    assert (math.isnan(batch.catch_time[row]) if expected is None
            else batch.catch_time[row] == expected)
    assert (batch.fault[row] != 0) == (run.flags[-1] == FLAG_FAULT)


@pytest.mark.parametrize("push", [10.0, -10.0])
def test_a_10_rad_s_push_is_recaught_inside_the_arm_limit(plant, push):
    """The braking curve stops the arm at theta_soft while the pendulum swings back up."""
    controller = ReferenceController(SPEC)
    result = simulate(plant, controller, dataclasses.replace(FAULTY["push"], push=(1.0, push)))
    assert controller.fault == 0 and result.flags[-1] & FLAG_BALANCING
    assert np.max(np.abs(result.x[:, 0])) < SUP.arm_limit
    assert deviation_deg(result.x[-1, 1]) < 3.0


def test_a_harder_push_latches_the_arm_limit_instead_of_hitting_the_cable(plant):
    options = dataclasses.replace(FAULTY["push"], push=(1.0, 14.0))
    controller = ReferenceController(SPEC)
    result = simulate(plant, controller, options)
    assert controller.fault == FAULT_ARM_LIMIT
    first = int(np.argmax(result.flags == FLAG_FAULT))
    # independently: the first sample whose measured arm angle is beyond the limit
    beyond = int(np.argmax(np.abs(result.y[:, 0]) > SUP.arm_limit))
    assert first == beyond and np.all(result.u[first:] == 0.0)


@pytest.mark.parametrize("name", ["long_pendulum", "qube_servo3"])
def test_the_other_shipped_sets_swing_up_and_the_c_equals_the_reference(name, build_dir):
    """Each set's own whole controller (the law's constants derived from it), from hanging."""
    params = load_parameters(name)
    lin = linear_model(params, "quanser")
    spec = spec_from_design(design(lin.A, lin.B, "lqr"), params, "quanser")
    plant = plant_for(params, "quanser")
    controller = ReferenceController(spec)
    result = simulate(plant, controller, FROM_HANGING)
    assert catch_time(result) is not None and controller.fault == 0
    assert result.flags[-1] & FLAG_BALANCING and deviation_deg(result.x[-1, 1]) < 3.0
    assert np.max(np.abs(result.x[:, 0])) < spec.supervisor.arm_limit
    c_run = simulate(plant, CController(spec, "double", build_dir), FROM_HANGING)
    np.testing.assert_array_equal(c_run.u, result.u)
    np.testing.assert_array_equal(c_run.flags, result.flags)


def test_a_lower_swing_up_cap_still_brings_the_qube_servo_3_up(build_dir):
    # the QUBE-Servo 3's set +-10 % at 8 V (C batch, noise and quantization): with the
    # prediction lead scaled as 1 / V_max 6.5 % of 200 (seed 0, over-pumped), with the
    # 10 V lead 99.5 %
    params = load_parameters("qube_servo3")
    lin = linear_model(params, "quanser", "upright")
    spec = with_supervisor(spec_from_design(design(lin.A, lin.B, "lqr"), params, "quanser"),
                           params, v_max=8.0)
    sets = sil.perturbed_parameter_sets(params, 100, spread=0.1, seed=0)
    batch = sil.simulate_batch("quanser", spec, FROM_HANGING, sets, build_dir=build_dir)
    stats = swingup_statistics(batch, spec.supervisor.arm_limit)
    assert stats["success_rate"] >= 0.95


def test_the_heavy_ratios_bring_most_24_cm_pendulums_up(build_dir):
    # the 24 cm pendulum's set +-10 % from hanging (the C batch, noise and quantization):
    # with the tuned ratios 54 % of 500 (seed 0, the README), with its heavy ratios 94 %
    params = load_parameters("long_pendulum")
    lin = linear_model(params, "quanser", "upright")
    spec = spec_from_design(design(lin.A, lin.B, "lqr"), params, "quanser")
    sets = sil.perturbed_parameter_sets(params, 100, spread=0.1, seed=0)
    batch = sil.simulate_batch("quanser", spec, FROM_HANGING, sets, build_dir=build_dir)
    stats = swingup_statistics(batch, spec.supervisor.arm_limit)
    assert stats["success_rate"] >= 0.85 and stats["faults"] <= 1
