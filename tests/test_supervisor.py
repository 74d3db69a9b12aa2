"""The whole controller's state machine (qubegen.controller.supervisor), sample by sample.

Each mode change, each fault with its latch and its reset, the catch that
does not kick the motor, the spec's validation and hash, the header's
documentation, and the generated C against the Python reference on hostile
inputs (bit for bit in double; never locked out but by a latched fault,
which init clears). The closed loops are in tests/test_swingup_closed_loop.py.
"""
from dataclasses import replace
import math
import re
import shutil

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from qubegen.codegen.build import CController
from qubegen.codegen.render import render_texts
from qubegen.controller.from_design import (balance_only, spec_from_design, supervisor_for,
                                            with_supervisor)
from qubegen.controller.modes import swingup_voltage
from qubegen.controller.reference import PI, ReferenceController, wrap_angle
from qubegen.controller.spec import (FAULT_ARM_LIMIT, FAULT_SENSOR, FAULT_STALL, FLAG_BAD_INPUT,
                                     FLAG_BALANCING, FLAG_FAULT, FLAG_OUT_OF_WINDOW,
                                     FLAG_SATURATED, FLAG_SWINGING, ControllerSpec,
                                     SupervisorSpec, canonical_json, sample_count, spec_sha256)
from qubegen.controller.supervisor import MODE_BALANCING, MODE_NONE, MODE_SWINGING
from qubegen.design.gain import design
from qubegen.errors import ParameterError
from qubegen.model.linear import linear_model
from qubegen.model.params import load_parameters

needs_gcc = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")

PARAMS = load_parameters()
LIN = linear_model(PARAMS, "quanser")
WHOLE = spec_from_design(design(LIN.A, LIN.B, "lqr"), PARAMS, "quanser")
BALANCE = balance_only(WHOLE)
SUP = WHOLE.supervisor
STALL = sample_count(SUP.stall_time, WHOLE.Ts)
SENSOR = sample_count(SUP.sensor_timeout, WHOLE.Ts)
WHOLE_STATUS = {FLAG_BAD_INPUT, FLAG_FAULT, FLAG_SWINGING, FLAG_SWINGING | FLAG_SATURATED,
                FLAG_BALANCING, FLAG_BALANCING | FLAG_SATURATED}


def steps(controller, samples):
    """(u, status) over ``samples``, continuing from the controller's state."""
    return [(float(controller.step(*sample)), controller.status) for sample in samples]


def tilt(degrees):
    """The encoder's alpha for a pendulum ``degrees`` from upright."""
    return PI + math.radians(degrees)


# -- the spec ---------------------------------------------------------------------------

def test_the_default_is_the_whole_controller_and_balance_only_keeps_its_hash():
    assert WHOLE.supervisor is not None and BALANCE.supervisor is None
    assert spec_from_design(design(LIN.A, LIN.B, "lqr"), PARAMS, "quanser", whole=False) == BALANCE
    assert '"supervisor"' not in canonical_json(BALANCE)  # as before the field existed
    assert '"supervisor":{' in canonical_json(WHOLE)
    assert ("swing-up law", WHOLE.provenance[-1][1]) == WHOLE.provenance[-1]
    assert with_supervisor(BALANCE, PARAMS) == WHOLE


@pytest.mark.parametrize("change", [
    {"fall_window": math.radians(31.0)}, {"arm_limit": 1.9}, {"catch_rate": 0.4},
    {"stall_voltage": 4.0}, {"stall_speed": 0.4}, {"stall_time": 2.0},
    {"sensor_timeout": 0.2}, {"swingup_v_max": 9.0}, {"catch_window": math.radians(12.0)},
    {"catch_overdrive": 1.5}, {"margin_cut": 0.8}, {"margin_floor": 0.1}])
def test_every_supervisor_field_enters_the_hash(change):
    other = replace(WHOLE, supervisor=replace(SUP, **change))
    assert spec_sha256(other) != spec_sha256(WHOLE)


def test_the_law_enters_the_hash():
    other = replace(WHOLE, supervisor=replace(SUP, swingup=replace(SUP.swingup, W=8.0)))
    assert spec_sha256(other) != spec_sha256(WHOLE)


@pytest.mark.parametrize("change, message", [
    ({"fall_window": math.radians(19.0)}, r"^supervisor\.fall_window: expected at least the "
                                          r"balance window"),
    ({"fall_window": 4.0}, r"^fall_window: expected at most pi rad"),
    ({"catch_window": math.radians(21.0)}, r"^supervisor\.catch_window: expected at most the "
                                           r"balance window"),
    ({"catch_window": 0.0}, r"^catch_window: expected a number > 0"),
    ({"arm_limit": 1.5}, r"^arm_limit: expected more than the swing-up's soft arm limit"),
    ({"arm_limit": math.inf}, r"^arm_limit: expected a finite real number"),
    ({"stall_speed": -1.0}, r"^stall_speed: expected a number >= 0"),
    ({"stall_voltage": 0.0}, r"^stall_voltage: expected a number > 0"),
    ({"stall_time": 100.0}, r"^supervisor\.stall_time: expected 1 to 65534 samples"),
    ({"sensor_timeout": 1e-5}, r"^supervisor\.sensor_timeout: expected 1 to 65534 samples"),
    ({"catch_rate": "fast"}, r"^catch_rate: expected a finite real number, got str"),
    ({"margin_cut": 1.5}, r"^margin_cut: expected a number in \(0, 1\], got 1.5"),
    ({"margin_cut": 0.0}, r"^margin_cut: expected a number > 0"),
    ({"margin_floor": 2.0}, r"^margin_floor: expected a number in \(0, 1\], got 2.0"),
    ({"catch_overdrive": math.nan}, r"^catch_overdrive: expected a finite real number"),
    ({"swingup": None}, r"^swingup: expected a SwingUpSpec, got NoneType"),
    ({"swingup": replace(SUP.swingup, n_grow=0.0)}, r"^swingup\.n_grow: expected a number > 0"),
    ({"swingup": replace(SUP.swingup, n_max=SUP.swingup.n_relax)},
     "^" + re.escape(f"swingup.n_max: expected at least n_relax + n_grow = "
                     f"{SUP.swingup.n_relax + SUP.swingup.n_grow!r}, got {SUP.swingup.n_relax!r}")
     + "$"),
    ({"catch_overdrive": 1e308}, r"^supervisor\.catch_overdrive: expected catch_overdrive V_max "
                                 r"\(QUBE_CATCH_V\) finite, got catch_overdrive = 1e\+308 with "
                                 r"V_max = 15\.0 V$"),
    ({"swingup": replace(SUP.swingup, W_keep=-1.0)},
     r"^swingup\.W_keep: expected a number in \[0, 1\], got -1\.0$"),
])
def test_bad_supervisor_fields_are_one_line_errors(change, message):
    with pytest.raises(ParameterError, match=message) as error:
        replace(WHOLE, supervisor=replace(SUP, **change))
    assert "\n" not in str(error.value)


def test_a_bad_law_constant_and_a_bad_supervisor_are_refused():
    with pytest.raises(ParameterError, match=r"^swingup\.W: expected a finite float, got nan$"):
        replace(SUP, swingup=replace(SUP.swingup, W=math.nan))
    with pytest.raises(ParameterError, match=r"^supervisor: expected a SupervisorSpec or None"):
        ControllerSpec(K=WHOLE.K, supervisor={"arm_limit": 2.0})


def test_the_swingup_cap_never_exceeds_v_max():
    tight = replace(WHOLE, V_max=6.0)
    controller = ReferenceController(tight)
    u, status = steps(controller, [(0.0, 0.0, 0.0)])[0]
    assert status == FLAG_SWINGING | FLAG_SATURATED and abs(u) == 6.0
    header = dict(render_texts(tight))["qube_controller.h"]
    assert "#define QUBE_SWINGUP_V_MAX (6.0)" in header


# -- modes ----------------------------------------------------------------------------

def test_start_hanging_swings_and_start_upright_balances():
    hanging, upright = ReferenceController(WHOLE), ReferenceController(WHOLE)
    assert hanging.status == 0 and hanging._supervisor.mode == MODE_NONE
    assert steps(hanging, [(0.0, 0.0, 0.0)])[0][1] & FLAG_SWINGING
    assert hanging._supervisor.mode == MODE_SWINGING
    assert steps(upright, [(0.0, PI, 0.0)])[0][1] == FLAG_BALANCING
    assert upright._supervisor.mode == MODE_BALANCING


def test_the_kick_from_rest_drives_the_motor():
    """Hanging still, the law's relay starts the arm at +W: a full positive voltage."""
    u, status = steps(ReferenceController(WHOLE), [(0.0, 0.0, 0.0)])[0]
    assert u == SUP.swingup_v_max and status == FLAG_SWINGING | FLAG_SATURATED
    assert swingup_voltage(SUP.swingup, 0.0, 0.0, 0.0, 0.0, 0.0) == SUP.swingup.V_max


def _arrive(controller, speed):
    """From 120 degrees (held 60 ms: the filters settle) into the catch window at ``speed``
    deg/s. The arm reads still while the law drives it, so the sequence must stay short of
    the stall time."""
    degrees, e = 120.0, math.radians(120.0)
    for _ in range(60):
        controller.step(0.0, tilt(degrees), 0.0)
    while abs(e) > SUP.catch_window:  # the controller's own test of the window
        degrees -= speed * WHOLE.Ts
        controller.step(0.0, tilt(degrees), 0.0)
        e = wrap_angle(tilt(degrees) - PI)
    for _ in range(5):  # a few more samples inside: still the same arrival
        controller.step(0.0, tilt(degrees), 0.0)


def test_refused_arrivals_cut_the_margin_to_the_floor_and_a_catch_restores_it():
    """One cut per too-fast arrival (not per sample), none below margin_floor, and the next
    swing-up after a catch starts with the whole margin: a run of knock-downs cannot
    leave the law too weak to bring the pendulum up."""
    controller = ReferenceController(WHOLE)
    sup = controller._supervisor
    expected = 1.0
    for _ in range(12):
        _arrive(controller, 1500.0)
        assert sup.mode == MODE_SWINGING
        if expected * SUP.margin_cut >= SUP.margin_floor:
            expected *= SUP.margin_cut
        assert sup._margin_scale == expected
    assert expected == SUP.margin_cut ** 8  # 0.7^8 = 0.058 >= 0.05 > 0.7^9
    _arrive(controller, 200.0)  # slow: caught
    assert controller.fault == 0
    assert sup.mode == MODE_BALANCING and sup._margin_scale == 1.0


def test_catch_fall_and_hysteresis():
    """Each angle held for 0.2 s, so the filters settle and the catch gate lets it in."""
    catch = math.degrees(SUP.catch_window)
    assert catch == math.degrees(SUP.swingup.catch_enter) < 20.0  # the law's, inside the window
    controller = ReferenceController(WHOLE)
    modes = []
    for degrees in (180.0, 25.0, 19.9, catch + 0.01, catch - 0.01, 25.0, 29.9, 30.1, 25.0,
                    19.9, catch - 0.01):
        for _ in range(200):
            controller.step(0.0, tilt(degrees), 0.0)
        modes.append(controller._supervisor.mode)
    S, B = MODE_SWINGING, MODE_BALANCING
    # caught only within the catch window, fall only beyond 30
    assert modes == [S, S, S, S, B, B, B, S, S, S, B]


def test_a_catch_too_fast_for_the_lqr_is_refused():
    """The gate against the design's K: caught iff |K [0, e, theta_dot, alpha_dot]| <= 20 V.

    The pendulum is brought into the window at a range of speeds; the
    filters' estimates after the crossing sample give the LQR's first
    command, computed here from the design's gain (the arm error 0).
    """
    limit = SUP.catch_overdrive * WHOLE.V_max
    assert limit == pytest.approx(20.0)
    K = np.array(WHOLE.K)
    outcomes = set()
    for speed in np.linspace(50.0, 1500.0, 30):  # deg/s towards upright
        controller = ReferenceController(WHOLE)
        degrees, e = 120.0, math.radians(120.0)
        for _ in range(300):  # swinging, the filters settled
            controller.step(0.0, tilt(degrees), 0.0)
        while abs(e) > SUP.catch_window:  # the controller's own test of the window
            degrees -= speed * WHOLE.Ts
            controller.step(0.0, tilt(degrees), 0.0)
            e = wrap_angle(tilt(degrees) - PI)
        command = -K @ [0.0, e, controller._theta_dot, controller._alpha_dot]
        caught = controller._supervisor.mode == MODE_BALANCING
        assert caught == (abs(command) <= limit), (speed, command)
        outcomes.add(caught)
    assert outcomes == {True, False}  # the sweep crosses the gate


def test_an_upright_start_balances_in_the_whole_balance_window():
    """From no mode (init), a start within the 20 degree window balances at once."""
    for degrees in (19.9, -19.9):
        controller = ReferenceController(WHOLE)
        controller.step(0.0, tilt(degrees), 0.0)
        assert controller._supervisor.mode == MODE_BALANCING
    controller = ReferenceController(WHOLE)
    controller.step(0.0, tilt(20.1), 0.0)
    assert controller._supervisor.mode == MODE_SWINGING


def test_the_catch_starts_the_arm_error_at_zero_and_ramps_the_offset():
    controller = ReferenceController(WHOLE)
    inside = math.degrees(SUP.catch_window) - 1.0
    steps(controller, [(0.8, tilt(25.0), 0.0)] * 50)  # swinging, the filters settled
    controller.step(0.8, tilt(inside), 0.0)  # caught
    sup = controller._supervisor
    assert sup.mode == MODE_BALANCING
    step = SUP.catch_rate * WHOLE.Ts
    assert sup._offset == pytest.approx(0.8 - step, abs=1e-15)
    n = math.ceil(0.8 / step)
    for _ in range(n):
        controller.step(0.8, tilt(inside), 0.0)
    assert sup._offset == 0.0


def test_the_first_balance_sample_uses_settled_estimates_no_kick():
    """Filters run in every mode: at the catch the estimates are the balance-only ones."""
    rng = np.random.default_rng(4)
    n = 300
    theta = 0.3 + np.cumsum(rng.normal(0.0, 2e-3, n))
    alpha = np.linspace(tilt(60.0), tilt(10.0), n)  # swinging up into the window
    whole, alone = ReferenceController(WHOLE), ReferenceController(BALANCE)
    for sample in zip(theta, alpha, np.zeros(n)):
        u = whole.step(*sample)
        alone.step(*sample)
        if whole.status & FLAG_BALANCING:
            break
    assert whole._theta_dot == alone._theta_dot != 0.0
    assert whole._alpha_dot == alone._alpha_dot != 0.0
    k = WHOLE.K
    x1 = math.remainder(float(sample[1]) - PI, 2 * PI)
    expected = -(k[0] * 0.0 + k[1] * x1 + k[2] * whole._theta_dot + k[3] * whole._alpha_dot)
    assert u == pytest.approx(expected, abs=1e-12)  # the arm error is exactly 0


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 2000))
def test_from_upright_the_whole_controller_is_the_balance_only_one_to_the_bit(seed, n):
    rng = np.random.default_rng(seed)
    theta = np.cumsum(rng.uniform(-0.01, 0.01, n))
    alpha = PI + np.clip(np.cumsum(rng.uniform(-0.01, 0.01, n)), -0.34, 0.34)
    ref = np.repeat(rng.choice([0.0, 0.5, -1.0], n // 100 + 1), 100)[:n]
    samples = list(zip(theta, alpha, ref))
    assert steps(ReferenceController(WHOLE), samples) == \
        steps(ReferenceController(BALANCE), samples)


# -- faults -----------------------------------------------------------------------------

def test_a_single_bad_sample_is_bad_input_with_zero_volts():
    controller = ReferenceController(WHOLE)
    out = steps(controller, [(0.0, PI, 0.0), (math.nan, PI, 0.0), (0.0, PI, 0.0)])
    assert out[1] == (0.0, FLAG_BAD_INPUT)
    assert out[2][1] == FLAG_BALANCING and controller.fault == 0


def test_sensor_loss_latches_after_its_timeout_and_init_clears_it():
    controller = ReferenceController(WHOLE)
    steps(controller, [(0.0, PI, 0.0)])
    out = steps(controller, [(0.0, math.nan, 0.0)] * (SENSOR + 5))
    assert out[:SENSOR - 1] == [(0.0, FLAG_BAD_INPUT)] * (SENSOR - 1)
    assert out[SENSOR - 1:] == [(0.0, FLAG_FAULT)] * 6
    assert controller.fault == FAULT_SENSOR
    assert steps(controller, [(0.0, PI, 0.0)]) == [(0.0, FLAG_FAULT)]  # latched
    controller.reset()
    assert controller.fault == 0 and controller.status == 0
    assert steps(controller, [(0.0, PI, 0.0)])[0][1] == FLAG_BALANCING


def test_a_good_sample_restarts_the_sensor_count():
    controller = ReferenceController(WHOLE)
    bad = [(math.inf, PI, 0.0)] * (SENSOR - 1)
    steps(controller, bad + [(0.0, PI, 0.0)] + bad + [(0.0, PI, 0.0)])
    assert controller.fault == 0


def test_the_arm_limit_latches_at_the_first_sample_beyond_it():
    limit = SUP.arm_limit
    theta = [1.9, limit, math.nextafter(limit, 3.0), 1.0]
    controller = ReferenceController(WHOLE)
    out = steps(controller, [(t, PI, 0.0) for t in theta])
    assert [status & ~FLAG_SATURATED for _, status in out] == [
        FLAG_BALANCING, FLAG_BALANCING, FLAG_FAULT, FLAG_FAULT]
    assert controller.fault == FAULT_ARM_LIMIT and out[2][0] == 0.0
    negative = ReferenceController(WHOLE)
    steps(negative, [(-limit - 1e-9, 0.0, 0.0)])
    assert negative.fault == FAULT_ARM_LIMIT


def test_a_stall_from_the_first_sample_latches_after_exactly_the_stall_time():
    """Hanging still with a blocked arm: the kick holds +10 V and theta_dot stays 0."""
    controller = ReferenceController(WHOLE)
    out = steps(controller, [(0.0, 0.0, 0.0)] * (STALL + 2))
    assert all(abs(u) >= SUP.stall_voltage for u, _ in out[:STALL - 1])
    assert all(status & FLAG_SWINGING for _, status in out[:STALL - 1])
    assert out[STALL - 1] == (0.0, FLAG_FAULT) and controller.fault == FAULT_STALL
    assert STALL == 3000  # 3 s at 1 kHz
    controller.reset()
    assert steps(controller, [(0.0, 0.0, 0.0)])[0][1] & FLAG_SWINGING


def test_the_stall_count_goes_down_with_free_samples_and_resets_on_bad_ones():
    controller = ReferenceController(WHOLE)
    steps(controller, [(0.0, 0.0, 0.0)] * 100)
    assert controller._supervisor._stall == 100
    steps(controller, [(0.02 * k, 0.0, 0.0) for k in range(1, 11)])  # the arm moves
    assert controller._supervisor._stall == 90
    steps(controller, [(math.nan, PI, 0.0)])
    assert controller._supervisor._stall == 0


def test_the_first_fault_is_the_one_kept():
    controller = ReferenceController(WHOLE)
    steps(controller, [(3.0, PI, 0.0)] + [(math.nan, PI, 0.0)] * (SENSOR + 1))
    assert controller.fault == FAULT_ARM_LIMIT


# -- the header ---------------------------------------------------------------------

@pytest.mark.parametrize("real", ["double", "float"])
def test_the_header_documents_every_mode_bit_and_constant(real):
    header = dict(render_texts(WHOLE, real))["qube_controller.h"]
    text = " ".join(header.replace("*", " ").split())
    for name in ("QUBE_CTRL_SWINGING 16u", "QUBE_CTRL_FAULT 32u", "QUBE_FAULT_ARM_LIMIT 1u",
                 "QUBE_FAULT_STALL 2u", "QUBE_FAULT_SENSOR 4u", "QUBE_MODE_NONE 0u",
                 "QUBE_MODE_SWINGING 1u", "QUBE_MODE_BALANCING 2u",
                 f"QUBE_STALL_SAMPLES {STALL}u", f"QUBE_SENSOR_SAMPLES {SENSOR}u",
                 "QUBE_SWINGUP_V_MAX (", "QUBE_ARM_LIMIT (", "QUBE_FALL_WINDOW (",
                 "QUBE_STALL_V (", "QUBE_STALL_SPEED (", "QUBE_STALL_TIME (",
                 "QUBE_CATCH_STEP (", "QUBE_SOFT_ARM_LIMIT QUBE_LAW_THETA_SOFT",
                 "QUBE_CATCH_WINDOW (",
                 "unsigned qube_ctrl_fault(const qube_ctrl_t c);",
                 "What this controller does not do", "the balance-only controller, bit for bit",
                 "qube_ctrl_init() clears", "Signs and set-up",
                 "a positive voltage turns the arm towards positive theta"):
        assert name in text, name
    for field in ("W", "E_kick", "inv_tau", "n_relax", "k_up"):
        assert f"#define QUBE_LAW_{field.upper()} (" in header
    assert "QUBE_CTRL_OUT_OF_WINDOW 2u" in header  # defined, never set


def test_balance_only_rendering_has_the_api_but_none_of_the_law():
    # one firmware builds against either controller: the same functions and bits, the
    # whole controller's never set here; but no law, no modes and no supervisor
    header, source = (text for _, text in render_texts(BALANCE))
    for name in ("#define QUBE_CTRL_SWINGING 16u", "#define QUBE_CTRL_FAULT 32u",
                 "#define QUBE_FAULT_ARM_LIMIT 1u", "#define QUBE_FAULT_STALL 2u",
                 "#define QUBE_FAULT_SENSOR 4u", "unsigned qube_ctrl_fault(const qube_ctrl_t *c);",
                 "What this controller does not do: swing the pendulum up",
                 "Signs and set-up", "makes alpha read negative"):
        assert name in header, name
    for word in ("QUBE_LAW_", "QUBE_MODE_", "QUBE_ARM_LIMIT", "QUBE_STALL", "sin(", "cos("):
        assert word not in header + source, word


# -- the C against the reference --------------------------------------------------------

@pytest.fixture(scope="module")
def c_whole(tmp_path_factory):
    build_dir = tmp_path_factory.mktemp("supervisor")
    return {real: CController(WHOLE, real, build_dir) for real in ("double", "float")}


SPECIAL = [math.nan, math.inf, -math.inf, 1e308, -1e308, 1e6, -1e6, 1e300, 5e-324, 0.0, -0.0,
           3.4e38, 2.0, -2.0, 2.0000001, PI, -PI]
hostile = st.one_of(st.floats(), st.sampled_from(SPECIAL), st.floats(-2.5, 2.5))
pendulum = st.one_of(hostile, st.floats(-10.0, 10.0), st.floats(PI - 0.7, PI + 0.7))
sample = st.tuples(hostile, pendulum, st.one_of(hostile, st.floats(-1.0, 1.0)))
runs = st.lists(st.one_of(sample.map(lambda s: [s]),
                          st.tuples(sample, st.integers(1, 150)).map(lambda t: [t[0]] * t[1])),
                min_size=1, max_size=12).map(lambda parts: [s for p in parts for s in p])
ordinary = st.tuples(st.floats(-1.5, 1.5), st.floats(-10.0, 10.0), st.floats(-1.0, 1.0))


@needs_gcc
@settings(max_examples=300, deadline=None)
@given(history=runs, good=st.lists(ordinary, min_size=1, max_size=4))
def test_c_whole_controller_on_hostile_input(c_whole, history, good):
    """Double: the reference to the bit. Both builds: finite, within V_max, a valid
    status; after any history an ordinary sample is accepted unless a fault
    latched, and init clears the fault."""
    samples = history + good
    columns = [np.array(column, dtype=float) for column in zip(*samples)]
    reference = ReferenceController(WHOLE)
    expected = steps(reference, samples)
    for real, controller in c_whole.items():
        controller.reset()
        u, flags = controller.step_many(*columns)
        assert np.all(np.isfinite(u)) and np.all(np.abs(u) <= WHOLE.V_max)
        assert set(flags.tolist()) <= WHOLE_STATUS
        assert np.all(u[(flags == FLAG_BAD_INPUT) | (flags == FLAG_FAULT)] == 0.0)
        if real == "double":
            assert list(zip(u.tolist(), flags.tolist())) == expected
            assert controller.fault == reference.fault
        for status in flags[len(history):]:
            assert status != FLAG_BAD_INPUT and status != FLAG_OUT_OF_WINDOW
            assert (status == FLAG_FAULT) == (controller.fault != 0)
        controller.reset()
        assert controller.fault == 0 and controller.status == 0
        controller.step(*good[-1])
        assert controller.status not in (FLAG_BAD_INPUT, FLAG_FAULT)


@needs_gcc
def test_c_faults_latch_and_reset_like_the_reference(c_whole):
    for samples, fault in [([(0.0, 0.0, 0.0)] * (STALL + 3), FAULT_STALL),
                           ([(0.0, PI, 0.0)] + [(0.0, math.nan, 0.0)] * SENSOR, FAULT_SENSOR),
                           ([(0.0, PI, 0.0), (2.5, PI, 0.0)], FAULT_ARM_LIMIT)]:
        reference = ReferenceController(WHOLE)
        expected = steps(reference, samples)
        controller = c_whole["double"]
        controller.reset()
        assert steps(controller, samples) == expected
        assert controller.fault == reference.fault == fault
        controller.reset()
        assert controller.fault == 0


def test_supervisor_for_other_parameter_sets():
    for name in ("paper", "qube_servo3", "long_pendulum"):
        sup = supervisor_for(load_parameters(name))
        assert isinstance(sup, SupervisorSpec) and sup.arm_limit == 2.0


def test_a_catch_step_that_overflows_is_refused_in_the_spec():
    # catch_rate Ts is QUBE_CATCH_STEP of the C: refused here, not at render
    with pytest.raises(ParameterError, match=r"^supervisor\.catch_rate: expected catch_rate Ts "
                                             r"finite, got catch_rate = 1e\+308 rad/s with "
                                             r"Ts = 2\.0 s$"):
        replace(WHOLE, Ts=2.0, supervisor=replace(SUP, catch_rate=1e308, sensor_timeout=2.0))
