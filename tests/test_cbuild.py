"""The generated C controller: built with cffi and checked against the Python reference.

Also compiled strictly with gcc, run under AddressSanitizer and UBSan on a
fuzz corpus, and inspected with nm for leaked symbols.
"""
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from qubegen.codegen.build import (DEFAULT_BUILD_DIR, CController, build_controller,
                            compile_cffi_module)
from qubegen.codegen.cformat import c_literal
from qubegen.codegen.render import render_controller
from qubegen.controller.from_design import with_supervisor
from qubegen.controller.reference import PI, ReferenceController
from qubegen.errors import CodegenError
from qubegen.controller.spec import (FLAG_BAD_INPUT, FLAG_BALANCING, FLAG_OUT_OF_WINDOW,
                          FLAG_SATURATED, ControllerSpec)
from qubegen.model.params import load_parameters

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")

REPO = Path(__file__).resolve().parent.parent
K_PAPER = (-3.8730, 51.2299, -2.2650, 4.3458)
SPECS = {"tustin": ControllerSpec(K=K_PAPER, provenance=(("method", "lqr"),)),
         "backward_euler": ControllerSpec(K=K_PAPER, discretization="backward_euler")}
#: The whole controller (swing-up, supervisor) around the paper gain; its
#: behaviour is tested in tests/test_supervisor.py, its build here.
WHOLE = with_supervisor(SPECS["tustin"], load_parameters())
VALID_STATUS = {FLAG_BAD_INPUT, FLAG_OUT_OF_WINDOW, FLAG_BALANCING,
                FLAG_BALANCING | FLAG_SATURATED}
SPECIAL_VALUES = [math.nan, math.inf, -math.inf, 1e308, -1e308, 1.7976931348623157e308,
                  1e300, -1e300, 5e-324, -5e-324, 2.2250738585072014e-308, 0.0, -0.0]
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wshadow", "-Werror"]


@pytest.fixture(scope="module")
def build_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("cbuild")


@pytest.fixture(scope="module")
def controllers(build_dir):
    """C controllers by (discretization, real), each built once."""
    return {(name, real): CController(spec, real, build_dir)
            for name, spec in SPECS.items() for real in ("double", "float")
            if real == "double" or name == "tustin"}


def reference_run(spec, theta, alpha, theta_ref):
    reference = ReferenceController(spec)
    u, flags = [], []
    for sample in zip(theta, alpha, theta_ref):
        u.append(reference.step(*sample))
        flags.append(reference.status)
    return np.array(u), np.array(flags)


def c_run(controller, theta, alpha, theta_ref):
    controller.reset()
    u, flags = controller.step_many(theta, alpha, theta_ref)
    return u.astype(float), flags.astype(int)


angles = st.one_of(st.floats(-20.0, 20.0), st.sampled_from(SPECIAL_VALUES), st.floats())
pendulum = st.one_of(st.floats(PI - 0.6, PI + 0.6), angles)
samples = st.lists(st.tuples(angles, pendulum, angles), min_size=1, max_size=80)


@settings(max_examples=300, deadline=None)
@given(sequence=samples, discretization=st.sampled_from(sorted(SPECS)))
def test_double_build_matches_reference_on_any_input(controllers, sequence, discretization):
    theta, alpha, ref = (np.array(column) for column in zip(*sequence))
    spec = SPECS[discretization]
    u_c, flags_c = c_run(controllers[discretization, "double"], theta, alpha, ref)
    u_py, flags_py = reference_run(spec, theta, alpha, ref)
    assert np.all(np.abs(u_c - u_py) <= 1e-12)
    np.testing.assert_array_equal(flags_c, flags_py)
    assert np.all(np.isfinite(u_c)) and np.all(np.abs(u_c) <= spec.V_max)
    assert set(flags_c) <= VALID_STATUS


def plausible_signals(seed, n, step, jump_rate, bad_rate):
    """Random-walk encoder angles with arm jumps up to 1 rad, reference steps and bad samples."""
    rng = np.random.default_rng(seed)
    theta = rng.uniform(-3.0, 3.0) + np.cumsum(rng.uniform(-step, step, n))
    theta += np.cumsum((rng.random(n) < jump_rate) * rng.uniform(-1.0, 1.0, n))
    alpha = PI + np.clip(np.cumsum(rng.uniform(-step, step, n)), -0.6, 0.6)
    ref = np.repeat(rng.choice([0.0, PI / 2, -PI / 2, 1.0], n // 50 + 1), 50)[:n]
    for signal in (theta, alpha, ref):
        bad = rng.random(n) < bad_rate
        signal[bad] = rng.choice([math.nan, math.inf, -math.inf], bad.sum())
    return theta, alpha, ref


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 3000),
       step=st.floats(0.0, 0.01), jump_rate=st.floats(0.0, 0.02),
       bad_rate=st.floats(0.0, 0.05), discretization=st.sampled_from(sorted(SPECS)))
def test_double_build_matches_reference_on_long_runs(controllers, seed, n, step, jump_rate,
                                                     bad_rate, discretization):
    signals = plausible_signals(seed, n, step, jump_rate, bad_rate)
    u_c, flags_c = c_run(controllers[discretization, "double"], *signals)
    u_py, flags_py = reference_run(SPECS[discretization], *signals)
    assert np.max(np.abs(u_c - u_py)) <= 1e-12
    np.testing.assert_array_equal(flags_c, flags_py)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 3000),
       step=st.floats(0.0, 0.01), jump_rate=st.floats(0.0, 0.02),
       bad_rate=st.floats(0.0, 0.05))
def test_float_build_matches_reference(controllers, seed, n, step, jump_rate, bad_rate):
    """Float build within 1e-4 V of the double reference, on the same float inputs.

    Inputs are physically plausible (|angles| < ~30 rad, at most 10 rad/s
    between jumps of at most 1 rad): single precision has a 24-bit mantissa,
    and the bound is a statement about such signals. Flags must agree except
    where float rounding may land on the other side of a threshold:

    * SATURATED may differ when the reference output is within 1e-4 V of V_max;
    * samples within 1e-5 rad of the window edge are not compared (rounding
      of alpha - pi in float is below 5e-7 rad for |alpha| < 8 rad); the
      filter states are committed either way, so later samples still are.
    """
    spec = SPECS["tustin"]
    signals = [s.astype(np.float32).astype(float)
               for s in plausible_signals(seed, n, step, jump_rate, bad_rate)]
    u_c, flags_c = c_run(controllers["tustin", "float"], *signals)
    u_py, flags_py = reference_run(spec, *signals)
    with np.errstate(invalid="ignore"):  # NaN samples are never at the edge
        deviation = np.abs(np.remainder(signals[1], 2 * PI) - PI)  # |wrap(alpha - pi)|
        edge = np.abs(deviation - spec.window) < 1e-5
    compared = ~edge
    assert np.max(np.abs(u_c - u_py)[compared], initial=0.0) <= 1e-4
    differ = compared & (flags_c != flags_py)
    assert np.all((flags_c[differ] ^ flags_py[differ]) == FLAG_SATURATED)
    assert np.all(np.abs(u_py[differ]) >= spec.V_max - 1e-4)


def test_step_and_step_many_agree(controllers):
    controller = controllers["tustin", "double"]
    theta, alpha, ref = plausible_signals(5, 500, 0.005, 0.01, 0.02)
    controller.reset()
    assert controller.status == 0
    stepped = []
    for sample in zip(theta, alpha, ref):
        stepped.append((controller.step(*sample), controller.status))
    controller.reset()
    u, flags = controller.step_many(theta, alpha, ref)
    assert stepped == list(zip(u.tolist(), flags.tolist()))
    with pytest.raises(CodegenError, match="three 1-D arrays of one length"):
        controller.step_many(theta, alpha, ref[:-1])


def test_builds_coexist_and_are_cached(controllers, build_dir):
    double = controllers["tustin", "double"]
    single = controllers["tustin", "float"]
    assert double._lib is not single._lib
    assert build_controller(SPECS["tustin"], "double", build_dir) is build_controller(
        SPECS["tustin"], "double", build_dir)
    double.reset()
    single.reset()
    # pi/2 is not a float: the two builds see different inputs and differ slightly
    u_double, u_single = (c.step(1.5, PI + 0.01, PI / 2) for c in (double, single))
    assert u_double != u_single and u_double == pytest.approx(u_single, abs=1e-5)
    assert double.status == single.status == FLAG_BALANCING
    assert DEFAULT_BUILD_DIR == REPO / "build"


def test_second_build_in_a_fresh_process_imports_without_compiling(controllers, build_dir):
    """A finished build is reused by a new process: no compiler, no source rewritten."""
    module = build_controller(SPECS["tustin"], "double", build_dir)
    work = build_dir / module.__name__
    mtimes = {path.name: path.stat().st_mtime_ns for path in work.iterdir() if path.is_file()}
    script = (
        "from qubegen.codegen.build import CController, build_controller\n"
        "from qubegen.controller.spec import ControllerSpec\n"
        f"spec = ControllerSpec(K={K_PAPER!r}, provenance=(('method', 'lqr'),))\n"
        f"print(build_controller(spec, 'double', {str(build_dir)!r}).__name__)\n"
        f"print(repr(CController(spec, 'double', {str(build_dir)!r}).step(1.5, {PI!r} + 0.01,"
        f" {PI!r} / 2)))\n")
    env = dict(os.environ, CC="/nonexistent/bin/qubegen-no-cc")
    done = subprocess.run([sys.executable, "-c", script], cwd=REPO, env=env,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    name, u = done.stdout.split()
    controller = controllers["tustin", "double"]
    controller.reset()
    assert name == module.__name__
    assert float(u) == controller.step(1.5, PI + 0.01, PI / 2)
    assert {path.name: path.stat().st_mtime_ns for path in work.iterdir()
            if path.is_file()} == mtimes


def test_missing_compiler_is_a_codegen_error(build_dir, monkeypatch):
    monkeypatch.setenv("CC", "/nonexistent/bin/qubegen-no-cc")
    with pytest.raises(CodegenError, match=r"C compiler not found \(CC is"):
        compile_cffi_module("_qubegen_no_cc", "int f(void);", "static int f(void) { return 1; }",
                            [], [], build_dir / "no_cc")


def test_compiler_failure_carries_compiler_stderr(build_dir):
    with pytest.raises(CodegenError, match="failed") as error:
        compile_cffi_module("_qubegen_broken", "int f(void);",
                            "static int f(void) { return undeclared_thing; }",
                            [], [], build_dir / "broken")
    assert "undeclared_thing" in str(error.value) and "error" in str(error.value)


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    """Rendered sources by (discretization, real)."""
    root = tmp_path_factory.mktemp("generated")
    return {(name, real): render_controller(spec, root / f"{name}_{real}", real)
            for name, spec in dict(SPECS, whole=WHOLE).items() for real in ("double", "float")}


def gcc(*args, cwd=None):
    result = subprocess.run(["gcc", *map(str, args)], capture_output=True, text=True, cwd=cwd)
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""  # not even a note
    return result


@pytest.mark.parametrize("discretization", sorted(SPECS) + ["whole"])
@pytest.mark.parametrize("real", ["double", "float"])
def test_generated_code_compiles_strictly(generated, discretization, real, tmp_path):
    header, source = generated[discretization, real]
    extra = ["-Wdouble-promotion"] if real == "float" else []
    gcc(*STRICT, *extra, "-O2", "-c", source, "-o", tmp_path / "q.o")
    # the header alone is self-contained
    (tmp_path / "h.c").write_text('#include "qube_controller.h"\n')
    gcc(*STRICT, *extra, "-I", header.parent, "-c", tmp_path / "h.c", "-o", tmp_path / "h.o")


@pytest.mark.parametrize("name", ["tustin", "whole"])
@pytest.mark.parametrize("real", ["double", "float"])
def test_only_prefixed_symbols_no_data_no_io(generated, name, real, tmp_path):
    _, source = generated[name, real]
    obj = tmp_path / "q.o"
    gcc("-std=c99", "-O0", "-c", source, "-o", obj)
    listing = subprocess.run(["nm", str(obj)], capture_output=True, text=True,
                             check=True).stdout.split("\n")
    defined, undefined = [], []
    for line in filter(None, listing):
        fields = line.split()
        if fields[0] == "U":
            undefined.append(fields[1])
        else:
            defined.append((fields[1], fields[2]))
    exported = {symbol for kind, symbol in defined if kind.isupper()}
    # one API for both: the balance-only controller's qube_ctrl_fault returns 0
    assert exported == {"qube_ctrl_init", "qube_ctrl_step", "qube_ctrl_status", "qube_ctrl_fault"}
    assert {kind for kind, _ in defined} <= {"T", "t"}  # code only: no globals, no statics
    # no heap, no I/O: C99 <math.h> only (the compiler may pair sin and cos of
    # one angle into glibc's sincos, which gives the same bits)
    math_h = {"fmod", "fabs"} | ({"sin", "cos", "sincos", "copysign"} if name == "whole" else set())
    assert set(undefined) <= math_h | {f + "f" for f in math_h}


FUZZ_DRIVER = r"""
#include <math.h>
#include <stdio.h>
#include "qube_controller.h"

#define MAX_VALUES 64
#ifdef QUBE_MODE_NONE
#define WHOLE 1 /* the whole controller: its statuses, and a latched fault is no lockout */
#else
#define WHOLE 0
#endif

static int valid(const qube_ctrl_t *c, qube_real_t u, qube_real_t th, qube_real_t al,
                 qube_real_t ref)
{
    unsigned s = qube_ctrl_status(c);
    if (!isfinite(u) || fabs((double)u) > (double)QUBE_V_MAX)
        return 0;
#if WHOLE
    if (!(isfinite(th) && isfinite(al) && isfinite(ref)) && s != QUBE_CTRL_BAD_INPUT
        && s != QUBE_CTRL_FAULT)
        return 0;
    if (s != QUBE_CTRL_BAD_INPUT && s != QUBE_CTRL_FAULT && s != QUBE_CTRL_SWINGING
        && s != (QUBE_CTRL_SWINGING | QUBE_CTRL_SATURATED) && s != QUBE_CTRL_BALANCING
        && s != (QUBE_CTRL_BALANCING | QUBE_CTRL_SATURATED))
        return 0;
    if ((s == QUBE_CTRL_BAD_INPUT || s == QUBE_CTRL_FAULT) && u != 0)
        return 0;
    if ((s == QUBE_CTRL_FAULT) != (qube_ctrl_fault(c) != 0u))
        return 0;
#else
    if (!(isfinite(th) && isfinite(al) && isfinite(ref)) && s != QUBE_CTRL_BAD_INPUT)
        return 0;
    if (s != QUBE_CTRL_BAD_INPUT && s != QUBE_CTRL_OUT_OF_WINDOW && s != QUBE_CTRL_BALANCING
        && s != (QUBE_CTRL_BALANCING | QUBE_CTRL_SATURATED))
        return 0;
    if ((s == QUBE_CTRL_BAD_INPUT || s == QUBE_CTRL_OUT_OF_WINDOW) && u != 0)
        return 0;
    if (qube_ctrl_fault(c) != 0u) /* the whole controller's API; no fault latches here */
        return 0;
#endif
    return 1;
}

int main(int argc, char **argv)
{
    qube_real_t v[MAX_VALUES];
    qube_ctrl_t c;
    int n = 0, i, j, k, pass;
    long steps = 0;
    FILE *corpus;

    if (argc != 2 || !(corpus = fopen(argv[1], "r")))
        return 2;
    while (n < MAX_VALUES && fscanf(corpus, SCAN_FORMAT, &v[n]) == 1)
        ++n;
    fclose(corpus);
    /* every ordered triple in one continuous run, then each triple from a
     * fresh state followed by a plausible sample */
    for (pass = 0; pass < 2; ++pass) {
        qube_ctrl_init(&c);
        for (i = 0; i < n; ++i)
            for (j = 0; j < n; ++j)
                for (k = 0; k < n; ++k) {
                    qube_real_t u;
                    if (pass == 1)
                        qube_ctrl_init(&c);
                    u = qube_ctrl_step(&c, v[i], v[j], v[k]);
                    if (!valid(&c, u, v[i], v[j], v[k])) {
                        printf("invalid at %d %d %d\n", i, j, k);
                        return 1;
                    }
                    u = qube_ctrl_step(&c, (qube_real_t)0.1, (qube_real_t)3.2, (qube_real_t)0.0);
                    if (!valid(&c, u, (qube_real_t)0.1, (qube_real_t)3.2, (qube_real_t)0.0)) {
                        printf("invalid after %d %d %d\n", i, j, k);
                        return 1;
                    }
                    /* no lockout: the plausible sample is accepted after anything */
                    if (qube_ctrl_status(&c) == QUBE_CTRL_BAD_INPUT) {
                        printf("locked out after %d %d %d\n", i, j, k);
                        return 1;
                    }
#if WHOLE
                    /* but a latched fault, which init clears */
                    if (qube_ctrl_status(&c) == QUBE_CTRL_FAULT) {
                        qube_ctrl_init(&c);
                        (void)qube_ctrl_step(&c, (qube_real_t)0.1, (qube_real_t)3.2,
                                             (qube_real_t)0.0);
                        if (qube_ctrl_status(&c) == QUBE_CTRL_FAULT
                            || qube_ctrl_status(&c) == QUBE_CTRL_BAD_INPUT) {
                            printf("init did not clear after %d %d %d\n", i, j, k);
                            return 1;
                        }
                    }
#endif
                    steps += 2;
                }
    }
    printf("values %d steps %ld\n", n, steps);
    return 0;
}
"""

FUZZ_CORPUS = SPECIAL_VALUES + [-2.2250738585072014e-308, 1e-310, math.pi, math.pi + 0.1,
                                math.pi - 0.34, 2 * math.pi, -1e6, 1e6, 1000000.1, 1e15, 3.4e38,
                                -3.4e38, 1e39, 0.5, -0.5, 100.0, math.pi / 2, -math.pi / 2]


@pytest.mark.parametrize("name", ["tustin", "whole"])
@pytest.mark.parametrize("real", ["double", "float"])
def test_sanitizers_run_the_fuzz_corpus_clean(generated, name, real, tmp_path):
    header, source = generated[name, real]
    (tmp_path / "fuzz.c").write_text(FUZZ_DRIVER)
    (tmp_path / "corpus.txt").write_text("\n".join(repr(v) for v in FUZZ_CORPUS) + "\n")
    scan = '"%lf"' if real == "double" else '"%f"'  # strtof: out of range -> +-HUGE_VALF
    exe = tmp_path / "fuzz"
    gcc("-std=c99", "-g", "-O1", "-Wall", "-Wextra", "-Werror", "-ffp-contract=off",
        "-fsanitize=address,undefined", "-fno-sanitize-recover=all",
        f"-DSCAN_FORMAT={scan}", "-I", header.parent, tmp_path / "fuzz.c", source,
        "-lm", "-o", exe)
    env = dict(os.environ, ASAN_OPTIONS="detect_leaks=0:abort_on_error=0",
               UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1")
    result = subprocess.run([str(exe), str(tmp_path / "corpus.txt")], capture_output=True,
                            text=True, env=env, timeout=60)
    n = len(FUZZ_CORPUS)
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stdout == f"values {n} steps {4 * n ** 3}\n"
    assert result.stderr == ""


@pytest.mark.parametrize("name", ["tustin", "whole"])
@pytest.mark.parametrize("real", ["double", "float"])
def test_example_compiles_against_generated_header(generated, name, real, tmp_path):
    # one example for both controllers (the same API); -O2 for gcc's flow warnings
    header, source = generated[name, real]
    example = REPO / "examples" / "qube_loop.c"
    gcc("-std=c99", "-Wall", "-Wextra", "-Werror", "-I", header.parent, "-c", example,
        "-o", tmp_path / "loop.o")
    gcc(*STRICT, "-O2", "-I", header.parent, example, source, "-lm", "-o", tmp_path / "loop")


def test_c_literal_values_reach_the_build(controllers):
    """The first sample of the float build is the closed form in float arithmetic."""
    single = controllers["tustin", "float"]
    single.reset()
    theta, alpha = np.float32(0.25), np.float32(PI + 0.05)
    u = single.step(float(theta), float(alpha), 0.0)
    k0, k1 = (np.float32(c_literal(k, "float")[:-1]) for k in K_PAPER[:2])
    pi = np.float32(c_literal(PI, "float")[:-1])
    expected = -(k0 * theta + k1 * (alpha - pi) + np.float32(0) + np.float32(0))
    assert u == float(expected)
