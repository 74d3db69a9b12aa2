"""Processor-in-the-loop (issue 14): the generated controller on emulated microcontrollers.

The Cortex-M4F (QEMU mps2-an386, float and double builds) and the
ATmega328P (simavr at 16 MHz, float build) run the controller through the
harness; every output (voltage, status, latched fault) is compared with
the host's cffi build of the same precision, open loop (the hostile corpus,
a recorded 10-s balance run and the whole controller's swing-up and fault
sequences) and closed loop (the plant on the host, one sample per exchange,
10 s from hanging at rest: swing-up, catch, balance); the target's
arithmetic is probed against IEEE 754 and its sin/cos against the host's;
the cost is measured per mode. Each test that needs a cross tool skips with
one line naming the command that installs it. The full reports (10-s
closed loop, every sequence) take about 6 s per Cortex-M4F build and 17 s
on the ATmega328P, so the tests run the whole 10 s.

sin and cos are the one place the arithmetic is not IEEE operations (each
libm rounds them its own way), and only the swing-up law calls them: the
voltages of swing-up samples may differ from the host's. The bound for a
float build is the float build's own rounding: the target's voltages and
trajectory differ from the host float build's by less than the host float
build differs from the host double build on the same samples and loop.
For the double build, ``tests/test_pil_swingup.py`` shows the difference
is the libm's alone: the Python reference with the target's sin and cos
equals the target to the bit.
"""
import json
import math
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from qubegen.codegen.build import CController
from qubegen.codegen.render import render_controller
from qubegen.controller.from_design import balance_only
from qubegen.controller.spec import FAULT_ARM_LIMIT, FAULT_SENSOR, FAULT_STALL, FLAG_SWINGING
from qubegen.pil.corpus import default_loop, hostile_samples, swingup_sequences
from qubegen.pil.cost import (SOFT_DOUBLE, call_graph, double_precision_uses, stack_usage,
                              static_stack_bound)
from qubegen.pil.firmware import build_firmware, build_runner, compile_object
from qubegen.pil.report import pil_report
from qubegen.pil.table import table_text
from qubegen.pil.run import Session, decode, encode
from qubegen.pil.targets import PilError, check_build, require_tools, skip_reason
from qubegen.pil.verify import catch_time, host_steps
from qubegen.sim.simulate import hanging, simulate

REPO = Path(__file__).resolve().parent.parent
EXAMPLES = REPO / "examples" / "firmware"
BUILDS = [("cortex-m4f", "float"), ("cortex-m4f", "double"), ("atmega328p", "float")]
JSON_KEYS = ("target", "build", "text_bytes", "data_bytes", "bss_bytes", "stack_bytes",
             "cycles_per_step", "max_abs_diff_V")


def needs(target):
    """Skip with the one install line unless ``target``'s tools are there."""
    reason = skip_reason(target)
    if reason is not None:
        pytest.skip(reason)


@pytest.fixture(scope="module")
def build_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("pil")


@pytest.fixture(scope="module")
def loop():
    return default_loop()


@pytest.fixture(scope="module")
def reports(build_dir):
    """One full report per build, made on first use (10-s closed loop, 4000-pair probe)."""
    cache = {}

    def get(target, real):
        needs(target)
        if (target, real) not in cache:
            cache[(target, real)] = pil_report(target, real, closed_loop_s=10.0,
                                               build_dir=build_dir)
        return cache[(target, real)]

    return get


# ---- without cross tools -------------------------------------------------

def test_a_missing_tool_is_one_line_with_the_install_command(monkeypatch):
    monkeypatch.setenv("PATH", "")
    for target in ("cortex-m4f", "atmega328p"):
        reason = skip_reason(target)
        assert reason.count("\n") == 0 and "apt-get install" in reason
        with pytest.raises(PilError, match="apt-get install .*(gcc-arm-none-eabi|gcc-avr)"):
            require_tools(target)


def test_builds_that_make_no_sense_are_refused():
    with pytest.raises(PilError, match="4 bytes"):
        check_build("atmega328p", "double")
    with pytest.raises(PilError, match="target"):
        check_build("riscv", "float")


def test_the_wire_format_is_the_ieee_bits_rounded_as_c_converts():
    assert encode([1.0, -0.0, math.inf], "double") == [
        "3ff0000000000000", "8000000000000000", "7ff0000000000000"]
    # float: 1e308 overflows to inf, as the C conversion of the host build does
    assert encode([1e308, 0.1, 1e-46], "float") == ["7f800000", "3dcccccd", "00000000"]
    assert decode("3dcccccd", "float") == np.float32(0.1)
    assert math.isnan(decode("7ff8000000000001", "double"))


# ---- open loop, closed loop, arithmetic -----------------------------------

#: Open-loop sequences without a swing-up sample: no sin or cos, so bit-exact.
NO_SWINGUP = ("hostile", "recorded", "arm-limit")
#: The fault each fault sequence must latch (on the host and the target alike).
FAULTS = {"stall": FAULT_STALL, "arm-limit": FAULT_ARM_LIMIT, "encoder-loss": FAULT_SENSOR,
          "reset": FAULT_STALL}


@pytest.fixture(scope="module")
def float_yardstick(build_dir, loop):
    """Per sequence, the host float build's largest voltage difference to the host double
    build on swing-up samples: the float rounding the libm differences are held against."""
    spec = loop[1]
    builds = {real: CController(spec, real, build_dir) for real in ("float", "double")}
    bounds = {}
    for name, (segments, _) in swingup_sequences(*loop).items():
        u_f, status, _ = host_steps(builds["float"], segments)
        u_d = host_steps(builds["double"], segments)[0]
        swinging = (status & FLAG_SWINGING) != 0
        bounds[name] = float(np.max(np.abs(u_f.astype(float) - u_d)[swinging], initial=0.0))
    return bounds


@pytest.mark.parametrize("target,real", BUILDS)
def test_open_loop_status_and_faults_equal_the_host_at_every_sample(reports, target, real):
    report = reports(target, real)
    assert report.open_loop_samples > 35_000  # hostile, 10 s balance, 10 s swing-up, faults
    for name, run in report.sequences.items():
        assert run.flag_mismatches == 0, name
        # a voltage may differ only where the swing-up law called sin and cos
        assert np.all(run.differing_status & FLAG_SWINGING), name
    for name in NO_SWINGUP:
        assert report.sequences[name].mismatches == 0
        assert report.sequences[name].max_abs_diff_V == 0.0
    assert report.verdict in ("bit-exact", "bounded")


@pytest.mark.parametrize("target,real", BUILDS)
def test_the_fault_sequences_latch_their_fault_on_the_target(reports, target, real):
    sequences = reports(target, real).sequences
    for name, bit in FAULTS.items():
        assert set(sequences[name].fault) == {0, bit}, name
    assert not sequences["swing-up"].fault.any()
    # the reset: qube_ctrl_init clears the stall fault, which latches again
    reset = sequences["reset"]
    latched = np.flatnonzero(np.diff((reset.fault != 0).astype(int)))
    assert len(latched) == 3  # latch, cleared by the reset, latch again


@pytest.mark.parametrize("target,real", [b for b in BUILDS if b[1] == "float"])
def test_float_open_loop_differences_are_below_the_float_rounding(reports, float_yardstick,
                                                                  target, real):
    for name, run in reports(target, real).sequences.items():
        if name in float_yardstick:
            assert run.max_abs_diff_V <= float_yardstick[name], name


@pytest.mark.parametrize("target,real", BUILDS)
def test_closed_loop_from_hanging_on_the_target_against_the_host(reports, build_dir, loop,
                                                                 target, real):
    """The whole controller swings up, catches and balances on the target as on the host;
    the angles part by less than the float build's own rounding moves them (host float
    against host double), the catch by less than the sensor noise moves it (its seed)."""
    closed = reports(target, real).closed_loop
    assert closed.duration_s == 10.0 and closed.start == "hanging"
    if closed.bit_exact:
        return
    t_target, t_host = closed.catch_time_s
    assert t_target is not None and t_host is not None
    plant, spec = loop
    runs = {}
    for build in ("float", "double"):
        for seed in range(4):
            options = hanging(duration=10.0, noise=True, quantize=True, seed=seed)
            runs[build, seed] = simulate(plant, CController(spec, build, build_dir), options)
    yardstick = float(np.max(np.abs(runs["float", 0].x[:, :2] - runs["double", 0].x[:, :2])))
    assert closed.max_angle_diff_rad <= yardstick
    caught = [catch_time(runs[real, seed].flags, spec.Ts) for seed in range(4)]
    assert abs(t_target - t_host) <= max(caught) - min(caught)


@pytest.mark.parametrize("target,real", BUILDS)
def test_the_targets_arithmetic_is_ieee_754(reports, target, real):
    """+, -, *, fmod and comparisons equal NumPy's IEEE operations on random operands,
    so the bit-exact runs are not luck of the corpus."""
    probe = reports(target, real).probe
    assert probe.pairs >= 4000
    assert probe.ieee_exact and not any(probe.mismatches.values()), probe
    # sin and cos are the library's: measured, not required to agree
    assert set(probe.libm_mismatches) == {"sin", "cos"}


def test_the_hostile_corpus_has_what_it_claims(loop):
    samples = hostile_samples(loop[1])
    values = samples.ravel()
    assert np.isnan(values).any() and np.isinf(values).any()
    assert (np.abs(values[np.isfinite(values)]) > 1e6).any()
    assert (np.abs(values[np.isfinite(values)]) >= 1e308).any()
    assert ((values != 0) & (np.abs(values) < 1.2e-38)).any()  # float subnormals
    assert (np.abs(samples[:, 1]) > 9.9e5).any()  # fmod's hardest work


# ---- cost -----------------------------------------------------------------

@pytest.mark.parametrize("target,real", BUILDS)
def test_cost_is_measured_and_a_1khz_loop_fits(reports, target, real):
    report = reports(target, real)
    assert report.calibration_error == 0  # 500 nops counted as 500
    assert 0 < report.object_text_bytes <= report.text_bytes
    assert report.stack_bytes >= report.stack_static_bytes > 0
    assert report.typical_per_step <= report.cycles_per_step
    modes = report.by_mode
    assert {"balance", "swing-up", "fault", "bad input"} <= set(modes)
    assert max(count for count, _, _ in modes.values()) == report.cycles_per_step
    # the balance law fits a 1 kHz loop with margin on the 16 MHz AVR
    # (cycles) and the 25 MHz AN386 (instructions)
    assert report.period_share_of(modes["balance"][0]) < 0.5, report.to_text()
    # the whole controller: the report says whether it fits
    assert report.fits == (report.period_share <= 0.5)
    assert ("does NOT fit" in report.to_text()) == (not report.fits)
    if target == "atmega328p":
        assert report.count_unit == "cycles" and modes["balance"][0] < 8000


def test_the_json_and_the_table(reports):
    report = reports("atmega328p", "float")
    data = json.loads(json.dumps(report.to_json()))
    assert list(data)[:len(JSON_KEYS)] == list(JSON_KEYS)
    assert data["target"] == "atmega328p" and data["build"] == "float"
    assert all(isinstance(data[k], int) for k in JSON_KEYS[2:7])
    assert data["cycles_per_step_by_mode"]["swing-up"] <= data["cycles_per_step"]
    assert data["closed_loop_start"] == "hanging"
    assert data["verdict"] in ("bit-exact", "bounded")
    table = table_text([report])
    assert "atmega328p" in table and "cycles" in table and "swing-up" in table
    assert "of 1 ms at 16 MHz" in report.to_text()


def test_the_static_stack_bound_follows_the_call_graph(build_dir, loop):
    needs("cortex-m4f")
    firmware = build_firmware(loop[1], "cortex-m4f", "float", build_dir)
    graph = call_graph("cortex-m4f", firmware.controller_object)
    assert "fmodf" in graph["qube_ctrl_step"]
    usage = stack_usage(firmware.stack_usage)
    bound, library = static_stack_bound(usage, graph)
    # the whole controller's swing-up law adds sinf and cosf beside the wrap's fmodf
    assert bound == usage["qube_ctrl_step"] and "fmodf" in library
    assert set(library) <= {"fmodf", "sinf", "cosf"}


# ---- no double precision in the float build --------------------------------

def test_the_cortex_m4f_float_build_has_no_double_precision_arithmetic(build_dir, loop):
    needs("cortex-m4f")
    float_build = build_firmware(loop[1], "cortex-m4f", "float", build_dir)
    assert double_precision_uses("cortex-m4f", float_build.controller_object) == []
    # the check sees double arithmetic where there is some: the double build ...
    double_build = build_firmware(loop[1], "cortex-m4f", "double", build_dir)
    uses = double_precision_uses("cortex-m4f", double_build.controller_object)
    assert "call __aeabi_dmul" in uses and "call fmod" in uses


def test_the_double_check_catches_a_stray_literal_and_libm_call(tmp_path):
    needs("cortex-m4f")
    source = tmp_path / "stray.c"
    source.write_text("#include <math.h>\n"
                      "float gain(float x) { return x * 0.1; }\n"  # 0.1 is a double
                      "float wrap(float x) { return (float)fmod(x, 6.28f); }\n")
    obj = compile_object("cortex-m4f", source, tmp_path / "stray.o", ("-Wno-double-promotion",))
    uses = double_precision_uses("cortex-m4f", obj)
    assert {"call __aeabi_f2d", "call __aeabi_dmul", "call fmod"} <= set(uses)
    # and -Wdouble-promotion, on by default for this target, stops such a build
    with pytest.raises(PilError, match="double-promotion"):
        compile_object("cortex-m4f", source, tmp_path / "stray2.o")


def test_avr_gcc_double_is_4_bytes_so_the_float_build_is_the_real_one(tmp_path):
    needs("atmega328p")
    out = subprocess.run(["avr-gcc", "-mmcu=atmega328p", "-dM", "-E", "-x", "c", os.devnull],
                         capture_output=True, text=True, check=True).stdout
    size = int(re.search(r"__SIZEOF_DOUBLE__ (\d+)", out).group(1))
    if size == 8:
        pytest.skip("this avr-gcc has a 64-bit double: a double build would make sense")
    assert size == 4


def test_the_harness_runs_only_the_controller_it_was_built_with(build_dir, loop):
    needs("atmega328p")
    firmware = build_firmware(loop[1], "atmega328p", "float", build_dir)
    with Session(firmware, build_dir) as session:
        assert session.greeting.real_bytes == 4
        assert session.greeting.sha256 in firmware.folder.joinpath("qube_controller.h").read_text()
        u, status, fault, _, _ = session.step(math.nan, math.pi, 0.0)
        assert (float(u), status, fault) == (0.0, 4, 0)  # BAD_INPUT, no fault


# ---- the firmware examples -------------------------------------------------

@pytest.mark.parametrize("whole", [True, False], ids=["whole", "balance-only"])
@pytest.mark.parametrize("target", ["cortex-m4f", "atmega328p"])
def test_the_firmware_examples_build(tmp_path, loop, target, whole):
    # the examples use the whole API (the fault latch) and build against either controller
    needs(target)
    if shutil.which("make") is None:
        pytest.skip("make not found: apt-get install make")
    controller = tmp_path / "float"
    render_controller(loop[1] if whole else balance_only(loop[1]), controller, "float")
    out = tmp_path / "elf"
    proc = subprocess.run(["make", "-C", str(EXAMPLES), target, f"CONTROLLER={controller}",
                           f"OUT={out}"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    prefix = target.replace("-", "_")
    tools = "arm-none-eabi-" if target == "cortex-m4f" else "avr-"
    handler = {"cortex-m4f": "SysTick_Handler", "atmega328p": "__vector_11"}[target]
    for variant in ("loop", "timer"):
        elf = out / f"{prefix}_{variant}.elf"
        symbols = subprocess.run([tools + "nm", str(elf)], capture_output=True, text=True,
                                 check=True).stdout
        assert re.search(r" T qube_ctrl_step$", symbols, re.M)
        if target == "cortex-m4f":
            # float build: no double routine or double libm call linked in
            # (on the AVR fmodf is fmod, and double is float)
            names = [line.split()[-1] for line in symbols.splitlines()]
            assert not [n for n in names if SOFT_DOUBLE.match(n) or n == "fmod"], names
        if variant == "timer":  # the interrupt handler is the one that runs the step
            assert re.search(rf" T {handler}$", symbols, re.M)
        size = subprocess.run([tools + "size", str(elf)], capture_output=True, text=True,
                              check=True).stdout.splitlines()[1].split()
        assert int(size[0]) + int(size[1]) < 32 * 1024  # fits the ATmega328P's flash too


# the examples' stop, run: a missed deadline and a latched fault stop the motor for good
BOARD = REPO / "tests" / "data"


@pytest.mark.parametrize("scenario, expected", [
    # samples 0-5 drive the motor (the kick, then swing-up), the 6th overruns: 0 V, off, why
    (1, ["V"] * 6 + ["V0", "OFF", "STOP overrun"]),
    # sample 5 reads the arm past its limit: the latched step's 0 V, then the stop's
    (2, ["V"] * 5 + ["V0", "V0", "OFF", "STOP arm_limit"])])
@pytest.mark.parametrize("variant", ["loop", "timer"])
def test_the_cortex_m4f_examples_stop_for_good(tmp_path, loop, variant, scenario, expected):
    needs("cortex-m4f")
    controller = tmp_path / "float"
    render_controller(loop[1], controller, "float")
    # QEMU loads the code at 0: the examples' memory map moved there, nothing else changed
    script = (EXAMPLES / "cortex_m4f.ld").read_text().replace(
        "ORIGIN = 0x08000000, LENGTH = 1024K", "ORIGIN = 0x00000000, LENGTH = 4M")
    (tmp_path / "qemu.ld").write_text(script)
    elf = tmp_path / "example.elf"
    subprocess.run(["arm-none-eabi-gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror",
                    "-ffp-contract=off", "-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16",
                    "-mfloat-abi=hard", "-nostartfiles", "--specs=nano.specs",
                    "--specs=nosys.specs", "-T", str(tmp_path / "qemu.ld"), f"-I{BOARD}",
                    f"-I{EXAMPLES}", f"-I{controller}", "-DCPU_HZ=25000000u",
                    f"-DSCENARIO={scenario}", '-DQUBE_BOARD_HEADER="qube_board_scripted.h"',
                    str(EXAMPLES / f"cortex_m4f_{variant}.c"),
                    str(EXAMPLES / "cortex_m4f_startup.c"), str(controller / "qube_controller.c"),
                    "-lm", "-o", str(elf)], check=True, capture_output=True)
    command = ["qemu-system-arm", "-M", "mps2-an386", "-nodefaults", "-display", "none",
               "-monitor", "none", "-serial", "none", "-semihosting-config",
               "enable=on,target=native", "-icount", "shift=4", "-kernel", str(elf)]
    try:  # a stopped example sleeps for ever: what it printed by then is the answer
        proc = subprocess.run(command, capture_output=True, timeout=2.0)
        output = proc.stdout + proc.stderr
    except subprocess.TimeoutExpired as stopped:
        output = (stopped.stdout or b"") + (stopped.stderr or b"")
    lines = [line for line in output.decode().splitlines() if not line.startswith("qemu")]
    assert lines == expected  # and nothing after: no sample, no voltage once stopped


@pytest.mark.parametrize("whole, scenario, expected", [
    # balance-only, hanging: 0 V on every sample and no overrun, until the board ends the run
    (False, 0, ["V0"] * 98),
    # balance-only, sample 5 spins past the next tick: samples 0-5, the stop's 0 V, off, why
    (False, 1, ["V0"] * 7 + ["OFF", "STOP overrun"]),
    # the whole controller: its swing-up step is longer than 1 ms here, so the loop stops at
    # once (the README's warning), having driven the motor for the samples before
    (True, 0, ["V", "V", "V0", "OFF", "STOP overrun"])])
@pytest.mark.parametrize("variant", ["loop", "timer"])
def test_the_atmega328p_examples_keep_time_or_stop_for_good(tmp_path, build_dir, loop, variant,
                                                           whole, scenario, expected):
    needs("atmega328p")
    controller = tmp_path / "float"
    render_controller(loop[1] if whole else balance_only(loop[1]), controller, "float")
    elf = tmp_path / "example.elf"
    subprocess.run(["avr-gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror",
                    "-ffp-contract=off", "-mmcu=atmega328p", "-DF_CPU=16000000ul", f"-I{BOARD}",
                    f"-I{EXAMPLES}", f"-I{controller}", f"-DSCENARIO={scenario}",
                    '-DQUBE_BOARD_HEADER="qube_board_scripted_avr.h"',
                    str(EXAMPLES / f"atmega328p_{variant}.c"), str(controller / "qube_controller.c"),
                    "-lm", "-o", str(elf)], check=True, capture_output=True)
    # the runner blocks only when every input line is answered: newlines keep it running
    proc = subprocess.run([str(build_runner(build_dir)), str(elf)], input=b"\n" * 100000,
                          capture_output=True, timeout=120)
    assert proc.returncode == 0, proc.stderr  # the board's end: interrupts off, asleep
    assert proc.stdout.decode().splitlines() == expected
