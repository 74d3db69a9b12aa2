"""Benchmark: the generated C controller and the whole-loop C simulation.

Prints one table:

* ns per ``qube_ctrl_step`` in a C loop over 10^7 steps (gcc -O2, double
  and float): a small driver compiled in a temporary folder, the controller
  in its own translation unit (no LTO, so the call cannot be dropped), the
  outputs summed into a ``volatile``; inputs cycle through 1024 angles near
  upright, for the balance-only controller (``--balance-only``) and the
  whole one balancing, and near hanging for the whole one swinging up (its
  every step the swing-up law: checked to stay in swing-up, no fault);
* the cffi call overhead per step: ``CController.step``, the bare
  ``lib.qube_ctrl_step`` and a no-op cffi function of the same signature;
* ``.text`` of ``qube_controller.o`` (``size -A``) and ``sizeof(qube_ctrl_t)``, both builds;
* 10 s of closed loop at 1 kHz, side by side: the whole loop in C
  (:mod:`qubegen.sim.sil`), a hand-written C RK4 + controller loop (the peer),
  the Python-stepped simulator with the C controller and with the Python
  reference, and python-control's equivalent (``python_control_run`` of
  ``bench_simulate.py``: the plant as a discrete ``nlsys`` integrating one
  period through a ``FunctionBuffer``, the controller as a discrete
  ``nlsys``, ``interconnect``, ``input_output_response``);
* 1,000 closed-loop runs with every parameter but ``g`` scaled by up to
  +-10 % (:func:`qubegen.sim.sil.simulate_batch`).

The peer: the right-hand side is the generated equations of motion
(``generated/qube_eom.py``, the same expressions CasADi's model is built
from) printed to C by SymPy (``cse`` + ``ccode``) with the parameters as
``static const double``; the RK4 over one period and the loop (measurement,
the generated controller, zero-order hold) are written by hand below.

The closed loops use the LQR gain for the paper's weights (31) on the
default parameters, the ``quanser`` model, RK4 with 0.25 ms sub-steps (and
1 ms, one RK4 step per period, as a second line), the pi/2 step at 1 s.
python-control's controller has no measurement model, so the side-by-side
rows run with noise and quantization off; the SIL and Python rows are also
timed with them on. Timings are the best of ``--repeat`` runs.

Run from the repository root: ``python benchmarks/bench_controller.py``.
"""
import argparse
import math
from pathlib import Path
import re
import subprocess
import sys
import tempfile
from types import SimpleNamespace

import numpy as np
import sympy

from qubegen.model import eom

from qubegen.sim import sil
from qubegen.codegen.build import CController, EXTRA_COMPILE_ARGS, compile_cffi_module
from qubegen.codegen.cformat import c_literal
from qubegen.codegen.render import render_controller
from qubegen.controller.reference import ReferenceController
from qubegen.design.gain import design
from qubegen.model.linear import linear_model
from qubegen.model.params import PARAMETER_NAMES, load_parameters
from qubegen.sim.simulate import ENCODER_QUANTUM, SimOptions, period_map, simulate
from qubegen.controller.from_design import balance_only, spec_from_design
from qubegen.sim.closed_loop import plant_for

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_simulate import best_time, python_control_run  # noqa: E402  (sibling script)

VARIANT = "quanser"
C_FLAGS = ["-std=c99", "-O2", "-ffp-contract=off"]
CONTROLLER_STEPS = 10_000_000
CFFI_CALLS = 200_000

_CONTROLLER_DRIVER = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>

#include "qube_controller.h"

#define N_STEPS %(steps)dL
#define N_INPUTS 1024

static double seconds(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

int main(void)
{
    static qube_real_t theta[N_INPUTS];
    static qube_real_t alpha[N_INPUTS];
    volatile qube_real_t sink;
    qube_real_t sum = 0;
    qube_ctrl_t c;
    double start;
    double elapsed;
    long k;

    for (k = 0; k < N_INPUTS; ++k) {
        theta[k] = (qube_real_t)(0.002 * (double)(k %% 37) - 0.036);
        alpha[k] = (qube_real_t)(%(alpha)s + 0.001 * (double)(k %% 53) - 0.026);
    }
    qube_ctrl_init(&c);
    start = seconds();
    for (k = 0; k < N_STEPS; ++k) {
        sum += qube_ctrl_step(&c, theta[k & (N_INPUTS - 1)], alpha[k & (N_INPUTS - 1)],
                              (qube_real_t)0);
    }
    elapsed = seconds() - start;
    sink = sum;
    (void)sink;
    printf("%%.3f %%u\n", 1e9 * elapsed / (double)N_STEPS, (unsigned)sizeof(qube_ctrl_t));
    return 0;
}
"""

_PEER_LOOP = r"""
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <time.h>

#include "qube_controller.h"

#define N_STEPS %(n_steps)dL
#define STEP_INDEX %(step_index)dL
#define N_SUB %(n_sub)d
#define TS %(Ts)s
#define STEP_SIZE %(step_size)s
#define QUANTUM %(quantum)s
#define QUANTIZE %(quantize)d

%(rhs)s

/* One control period of classical RK4 with u held. */
static void rk4_period(double x[4], double u)
{
    const double h = TS / N_SUB;
    double k1[4], k2[4], k3[4], k4[4], z[4];
    int i, j;

    for (i = 0; i < N_SUB; ++i) {
        rhs(x, u, k1);
        for (j = 0; j < 4; ++j) z[j] = x[j] + (h / 2) * k1[j];
        rhs(z, u, k2);
        for (j = 0; j < 4; ++j) z[j] = x[j] + (h / 2) * k2[j];
        rhs(z, u, k3);
        for (j = 0; j < 4; ++j) z[j] = x[j] + h * k3[j];
        rhs(z, u, k4);
        for (j = 0; j < 4; ++j) x[j] = x[j] + (h / 6) * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]);
    }
}

static double measure(double angle)
{
    return QUANTIZE ? QUANTUM * floor(angle / QUANTUM + 0.5) : angle;
}

static void run(double x[4])
{
    qube_ctrl_t c;
    long k;

    x[0] = 0.0; x[1] = 3.141592653589793; x[2] = 0.0; x[3] = 0.0;
    qube_ctrl_init(&c);
    for (k = 0; k < N_STEPS; ++k) {
        double ref = k >= STEP_INDEX ? STEP_SIZE : 0.0;
        double u = qube_ctrl_step(&c, measure(x[0]), measure(x[1]), ref);
        rk4_period(x, u);
    }
}

static double seconds(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

int main(void)
{
    double x[4];
    double best = 1e9;
    int r;

    for (r = 0; r < %(repeat)d; ++r) {
        double start = seconds();
        run(x);
        if (seconds() - start < best) best = seconds() - start;
    }
    printf("%%.9e %%.17g %%.17g %%.17g %%.17g\n", best, x[0], x[1], x[2], x[3]);
    return 0;
}
"""


def compile_and_run(sources, include_dir, out, extra=()):
    """Compile C sources with gcc -O2 into ``out``, run it and return its stdout."""
    subprocess.run(["gcc", *C_FLAGS, *extra, "-I", str(include_dir), *map(str, sources),
                    "-lm", "-o", str(out)], check=True)
    return subprocess.run([str(out)], check=True, capture_output=True, text=True).stdout


def text_size(source, include_dir, out):
    """Bytes of ``.text`` in the -O2 object of ``source`` (``size -A``)."""
    subprocess.run(["gcc", *C_FLAGS, "-c", "-I", str(include_dir), str(source), "-o", str(out)],
                   check=True)
    listing = subprocess.run(["size", "-A", str(out)], check=True, capture_output=True,
                             text=True).stdout
    return int(re.search(r"^\.text\s+(\d+)", listing, re.MULTILINE).group(1))


#: The controller's inputs: angles near upright (balancing) or near hanging
#: (the whole controller swings: the swing-up law, its sin and cos, every step).
MODES = {"balancing": "3.141592653589793", "swinging": "0.5"}


def controller_in_c(spec, real, work, mode="balancing"):
    """(ns per step over 10^7 steps, sizeof(qube_ctrl_t), .text bytes) for one real type."""
    folder = work / f"{real}_{mode}_{'whole' if spec.supervisor else 'balance'}"
    header, source = render_controller(spec, folder, real)
    driver = folder / "driver.c"
    driver.write_text(_CONTROLLER_DRIVER % {"steps": CONTROLLER_STEPS, "alpha": MODES[mode]})
    ns, size = compile_and_run([driver, source], folder, folder / "driver").split()
    return float(ns), int(size), text_size(source, folder, folder / "qube_controller.o")


def cffi_overheads(spec, work, repeat):
    """ns per call: CController.step, bare lib.qube_ctrl_step, a no-op cffi function."""
    controller = CController(spec, "double", work / "cffi")
    noop = compile_cffi_module(
        "_qube_bench_noop",
        "double qube_bench_noop(void *c, double theta, double alpha, double theta_ref);",
        "double qube_bench_noop(void *c, double theta, double alpha, double theta_ref)\n"
        "{ (void)c; (void)theta; (void)alpha; (void)theta_ref; return 0.0; }\n",
        [], [], work / "noop")
    state = controller._state  # the bare call needs the same C struct
    step, lib_step = controller.step, controller._lib.qube_ctrl_step
    noop_call = noop.lib.qube_bench_noop
    samples = [(0.001 * (k % 37), math.pi + 0.001 * (k % 53) - 0.026) for k in range(1024)]

    def timed(call, with_state):
        def loop():
            for k in range(CFFI_CALLS):
                theta, alpha = samples[k & 1023]
                if with_state:
                    call(state, theta, alpha, 0.0)
                else:
                    call(theta, alpha, 0.0)
        return best_time(loop, repeat)[0] / CFFI_CALLS * 1e9

    def empty():
        for k in range(CFFI_CALLS):
            theta, alpha = samples[k & 1023]
        return theta, alpha

    baseline = best_time(empty, repeat)[0] / CFFI_CALLS * 1e9
    return {"CController.step": timed(step, False) - baseline,
            "lib.qube_ctrl_step": timed(lib_step, True) - baseline,
            "no-op cffi function": timed(noop_call, True) - baseline}


def peer_rhs(params, variant):
    """C of ``rhs(x, u, dx)`` from the generated equations, by SymPy cse + ccode."""
    x = sympy.symbols("x0:4")
    u = sympy.Symbol("u")
    names = SimpleNamespace(**{name: sympy.Symbol(f"p_{name}") for name in PARAMETER_NAMES})
    rhs = eom.function(variant, "state_derivative")(x, u, names, sympy.sin, sympy.cos)
    temporaries, outputs = sympy.cse(rhs, symbols=sympy.numbered_symbols("t"))
    lines = [f"static const double p_{name} = {c_literal(value)};"
             for name, value in zip(PARAMETER_NAMES, params.values())]
    lines.append("static void rhs(const double x[4], double u, double dx[4])\n{")
    lines += [f"    const double x{i} = x[{i}];" for i in range(4)]
    lines += [f"    const double {name} = {sympy.ccode(value)};" for name, value in temporaries]
    lines += [f"    dx[{i}] = {sympy.ccode(value)};" for i, value in enumerate(outputs)]
    lines.append("}")
    return "\n".join(lines)


def peer_run(params, spec, options, work, repeat):
    """Best wall time (s) of the hand-written C loop and its final state."""
    folder = work / f"peer_{round(options.Ts / options.substep)}"
    header, source = render_controller(spec, folder, "double")
    loop = folder / "peer.c"
    loop.write_text(_PEER_LOOP % {
        "n_steps": options.n_steps, "step_index": options.step_index,
        "n_sub": round(options.Ts / options.substep), "Ts": c_literal(options.Ts),
        "step_size": c_literal(options.step_size), "quantum": c_literal(ENCODER_QUANTUM),
        "quantize": int(options.quantize), "rhs": peer_rhs(params, VARIANT),
        "repeat": max(repeat, 10)})
    words = compile_and_run([loop, source], folder, folder / "peer").split()
    return float(words[0]), np.array([float(w) for w in words[1:]])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs per timing (best is kept)")
    parser.add_argument("--runs", type=int, default=1000, help="runs in the batch")
    args = parser.parse_args()

    params = load_parameters()
    lin = linear_model(params, VARIANT)
    spec = spec_from_design(design(lin.A, lin.B, "lqr", Q=(15, 4, 0.5, 0.2), R=1),
                            params, VARIANT)
    plant = plant_for(params, VARIANT)
    clean = SimOptions(noise=False, quantize=False)
    noisy = SimOptions()
    one_step = SimOptions(noise=False, quantize=False, substep=1e-3)
    rows = []

    with tempfile.TemporaryDirectory(prefix="qubegen_bench_") as tmp:
        work = Path(tmp)
        for real in ("double", "float"):
            for label, build, mode in (("balance-only", balance_only(spec), "balancing"),
                                       ("whole, balancing", spec, "balancing"),
                                       ("whole, swinging", spec, "swinging")):
                ns, size, text = controller_in_c(build, real, work, mode)
                rows.append((f"qube_ctrl_step in a C loop, {real}, {label} (10^7 steps)",
                             f"{ns:.2f} ns/step", ""))
                if mode == "balancing":
                    rows.append((f"  .text of qube_controller.o, {real}, {label.split(',')[0]}",
                                 f"{text} B", f"sizeof(qube_ctrl_t) = {size} B"))
        overheads = cffi_overheads(spec, work, args.repeat)
        for label, ns in overheads.items():
            rows.append((f"from Python: {label}", f"{ns:.0f} ns/call",
                         "minus the Python loop itself"))
        peers = {opts.substep: peer_run(params, spec, opts, work, args.repeat)
                 for opts in (clean, one_step)}

    # build (or load from the cache) before timing
    sil_modules = {opts.substep: sil.build_sil(plant, spec, opts.Ts, opts.substep)
                   for opts in (clean, one_step)}
    c_controller = CController(spec)
    reference = simulate(plant, ReferenceController(spec), clean)
    t_sil, sil_run = best_time(lambda: sil_modules[clean.substep].run(clean), args.repeat)
    t_peer, x_peer = peers[clean.substep]
    loops = [
        ("whole loop in C (qubegen.sim.sil)", t_sil, sil_run.x),
        ("hand-written C RK4 + controller loop (peer)", t_peer, None),
        ("Python-stepped, C controller (cffi)",
         *best_time(lambda: simulate(plant, c_controller, clean).x, args.repeat)),
        ("Python-stepped, Python reference controller",
         *best_time(lambda: simulate(plant, ReferenceController(spec), clean).x, args.repeat)),
        ("python-control interconnect + input_output_response",
         *best_time(lambda: python_control_run(period_map(plant, clean.Ts, clean.substep), spec,
                                               clean, mode="buffer"), 1)),
    ]
    header = (f"10 s closed loop at 1 kHz, '{VARIANT}', RK4 4 x 0.25 ms, "
              f"noise and quantization off")
    rows.append((header, "", ""))
    for label, t, x in loops:
        diff = "" if x is None else f"max |dx| vs Python ref {np.max(np.abs(x - reference.x)):.1e}"
        rows.append((f"  {label}", f"{t * 1e3:.2f} ms", f"{t / t_sil:.2f} x SIL  {diff}"))
    rows.append(("  peer final state vs SIL final state", "",
                 f"max |dx| {np.max(np.abs(x_peer - sil_run.x[-1])):.1e}"))
    t_noisy_sil, noisy_run = best_time(lambda: sil_modules[clean.substep].run(noisy), args.repeat)
    t_noisy_py, noisy_py = best_time(lambda: simulate(plant, ReferenceController(spec), noisy),
                                     args.repeat)
    rows.append(("  whole loop in C, noise + quantization on", f"{t_noisy_sil * 1e3:.2f} ms",
                 f"max |dx| vs Python ref {np.max(np.abs(noisy_run.x - noisy_py.x)):.1e}"))
    rows.append(("  Python-stepped reference, noise + quantization on",
                 f"{t_noisy_py * 1e3:.2f} ms", f"{t_noisy_py / t_noisy_sil:.1f} x SIL"))
    t_sil1, _ = best_time(lambda: sil_modules[one_step.substep].run(one_step), args.repeat)
    t_peer1 = peers[one_step.substep][0]
    rows.append(("  RK4 1 x 1 ms: whole loop in C / peer", f"{t_sil1 * 1e3:.2f} ms",
                 f"peer {t_peer1 * 1e3:.2f} ms, SIL = {t_sil1 / t_peer1:.2f} x peer"))

    param_sets = sil.perturbed_parameter_sets(params, args.runs, spread=0.1, seed=0)
    for opts, label in ((noisy, "RK4 4 x 0.25 ms"), (SimOptions(substep=1e-3), "RK4 1 x 1 ms")):
        sil.build_sil_parametric(VARIANT, spec, opts.Ts, opts.substep)  # compile outside timing
        t_batch, batch = best_time(
            lambda: sil.simulate_batch(VARIANT, spec, opts, param_sets), 1)
        fell = int(np.count_nonzero(batch.max_alpha_deviation_deg > math.degrees(spec.window)))
        rows.append((f"batch of {args.runs} runs, +-10 % parameters, {label}",
                     f"{t_batch:.2f} s", f"{t_batch / args.runs * 1e3:.2f} ms/run, one core; "
                     f"max |alpha - pi| {batch.max_alpha_deviation_deg.max():.1f} deg, "
                     f"{fell} left the window"))

    width = max(len(label) for label, _, _ in rows)
    print(f"qubegen controller benchmark (gcc {' '.join(C_FLAGS)}; cffi flags "
          f"{' '.join(EXTRA_COMPILE_ARGS)})")
    for label, value, note in rows:
        print(f"{label:<{width}}  {value:>14}  {note}")


if __name__ == "__main__":
    main()
