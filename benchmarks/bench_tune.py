"""Benchmark: ``qubegen tune``, the gradient method against SciPy's derivative-free baselines.

Prints one table, a row per way of finding the weights (Q diagonal, R = 1):

* the paper's weights (31), not tuned;
* ``gradient``: Sobol sample and SLSQP on the CasADi surrogate (gradients
  through the unrolled noise-free loop and the Riccati solution), corrected
  by true runs (:mod:`qubegen.tune.gradient`); then again with the sweep of
  voltage targets that fills the front (printed, with the paper's weights
  among its points; ``--figure`` draws it);
* ``derivative-free``: :func:`scipy.optimize.differential_evolution` on the
  true objective, for each of ``--budgets`` designs (seed fixed), and
  Nelder-Mead from the paper's weights with the first budget;
* ``gradient, robust N``: the worst case over the nominal and ``--robust``
  perturbed pendulums (+-10 %, C batch engine). The derivative-free methods
  are not run robustly: each robust design costs a C build of the batch
  module (several seconds, printed), so a budget of hundreds of designs
  would take the better part of an hour.

Columns: closed-loop runs of the true loop (each perturbed pendulum
counts), designs simulated, surrogate evaluations, wall time of the
tuning, the nominal settling time and peak voltage of the design found
(seed 0), then the design checked again, apart from the tuning, on the
same ``--robust`` perturbed pendulums through the C batch engine
(:func:`qubegen.sim.sil.simulate_batch`): the worst settling time and peak
voltage, and how many pendulums meet the paper's requirements and how many
also stay within the caps and the 1.0-s target.

The model is ``quanser`` on the default parameters, the loop is the true one
(1 kHz, noise and quantization, seed 0). The surrogate is compiled before
the clock starts (about 5 s, once per machine: it is cached under
``build/tune/``); so is nothing else. The machine is printed first; other
load on it shows in the times.

Run from the repository root: ``python benchmarks/bench_tune.py``
(``--quick`` for small budgets).
"""
import argparse
import math
import os
import platform
import time

import numpy as np

from qubegen.model.params import load_parameters
from qubegen.sim.batch import perturbed_parameter_sets
from qubegen.sim.sil import simulate_batch
from qubegen.sim.simulate import SimOptions
from qubegen.tune import front_figure, tune
from qubegen.tune.objective import TrueLoop, run_passes, run_within_caps
from qubegen.tune.requirements import default_requirements
from qubegen.tune.surrogate import Surrogate

VARIANT = "quanser"
SEED = 0


def machine():
    """One line: CPU model, cores, Python."""
    model = platform.processor() or "unknown CPU"
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as info:
            for line in info:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} cores, {platform.system()}, Python {platform.python_version()}"


def robust_check(params, Q, n, req):
    """The design ``diag(Q)``, R = 1 on ``n`` perturbed pendulums, C batch: (worst ts, worst V, met, on target, build+run s)."""
    loop = TrueLoop(params, VARIANT, req, SEED)
    spec = loop.spec(Q, 1.0)
    sets = perturbed_parameter_sets(params, n, req.spread, SEED)
    start = time.perf_counter()
    metrics = simulate_batch(VARIANT, spec, SimOptions(seed=SEED), sets, metrics=True).metrics
    seconds = time.perf_counter() - start
    ts = np.array([m.settling_time for m in metrics])
    on_target = sum(run_within_caps(m, req) and m.settling_time <= req.target_settling_time
                    for m in metrics)
    return (float(np.max(ts)) if not np.isnan(ts).any() else math.nan,
            max(m.max_voltage for m in metrics), sum(run_passes(m, req) for m in metrics),
            on_target, seconds)


def row(name, result, params, n, req, evaluation=None):
    """One table row (a tuple of strings) for a TuneResult (or the paper's evaluation)."""
    e = evaluation or result.tuned
    worst_ts, worst_v, met, on_target, _ = robust_check(params, e.Q, n, req)
    timing = ("-", "-", "-", "-") if evaluation else (
        str(result.simulations), str(result.candidates), str(result.surrogate_evaluations),
        f"{result.wall_time:.1f}")
    return (name, *timing, f"{e.nominal.settling_time:.3f}", f"{e.nominal.max_voltage:.2f}",
            f"{worst_ts:.3f}", f"{worst_v:.2f}", f"{met}/{n}", f"{on_target}/{n}",
            ", ".join(f"{q:.4g}" for q in e.Q))


def print_table(rows):
    head = ("method", "runs", "designs", "surrogate", "wall s", "t_s (s)", "peak V",
            "worst t_s", "worst V", "req. met", "on target", "Q diagonal (R = 1)")
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]
    for r in [head, *rows]:
        print("  ".join(cell.ljust(w) for cell, w in zip(r, widths)).rstrip())


def print_front(result):
    """The front of settling time against peak voltage (nominal pendulum), the paper's weights on it."""
    paper = result.paper.nominal
    print(f"\nfront of settling time against peak voltage ({len(result.front)} designs, nominal "
          "pendulum; --figure draws it):")
    print(f"  {'peak V':>7}  {'t_s (s)':>8}  {'alpha (deg)':>11}  {'overshoot %':>11}  Q diagonal")
    points = [(p.max_voltage, p.settling_time, p.max_alpha_deviation_deg, p.overshoot_percent,
               ", ".join(f"{q:.4g}" for q in p.Q)) for p in result.front]
    points.append((paper.max_voltage, paper.settling_time, paper.max_alpha_deviation_deg,
                   paper.overshoot_percent, "the paper's weights (31)"))
    for volts, ts, alpha, overshoot, name in sorted(points):
        print(f"  {volts:7.3f}  {ts:8.3f}  {alpha:11.2f}  {overshoot:11.2f}  {name}")
    beaten = [p for p in result.front if p.max_voltage <= paper.max_voltage
              and p.settling_time < paper.settling_time]
    print(f"  {len(beaten)} front designs settle faster than the paper's weights at no more "
          f"than their {paper.max_voltage:.2f} V")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budgets", default="400,1600",
                        help="designs for differential evolution, comma-separated")
    parser.add_argument("--robust", type=int, default=100, help="perturbed pendulums")
    parser.add_argument("--quick", action="store_true", help="small budgets (smoke test)")
    parser.add_argument("--figure", help="write the front of the gradient method here (PNG)")
    args = parser.parse_args(argv)
    small = {"samples": 16, "starts": 1, "rounds": 2} if args.quick else {}
    budgets = [12] if args.quick else [int(b) for b in args.budgets.split(",")]
    n = 3 if args.quick else args.robust
    params, req = load_parameters(), default_requirements()
    print(f"machine: {machine()}")
    start = time.perf_counter()
    Surrogate([params.values()])  # compiled (or loaded from build/tune/) before the clock
    print(f"surrogate ready in {time.perf_counter() - start:.1f} s (not in the times below)")
    gradient = tune(params, VARIANT, seed=SEED, front=False, **small)
    swept = tune(params, VARIANT, seed=SEED, **small)
    if args.figure:
        front_figure(swept, args.figure)
    print_front(swept)
    rows = [row("paper's weights (31)", gradient, params, n, req, evaluation=gradient.paper),
            row("gradient (SLSQP, surrogate)", gradient, params, n, req),
            row(f"gradient + front ({len(swept.front)} points)", swept, params, n, req)]
    runs = [("differential-evolution", b) for b in budgets] + [("nelder-mead", budgets[0])]
    for optimizer, budget in runs:
        result = tune(params, VARIANT, seed=SEED, method="derivative-free", budget=budget,
                      optimizer=optimizer)
        rows.append(row(f"{optimizer}, budget {budget}", result, params, n, req))
    robust = tune(params, VARIANT, seed=SEED, robust=n, front=False, **small)
    rows.append(row(f"gradient, robust {n}", robust, params, n, req))
    print(f"\nqubegen tune, {VARIANT} model, default parameters, seed {SEED}; targets: t_s <= "
          f"{req.target_settling_time:g} s, peak <= {req.target_voltage:g} V (cap "
          f"{req.voltage_cap:g} V), |alpha - pi| <= {req.alpha_cap:g} deg, overshoot <= "
          f"{req.overshoot_cap:g} %; worst/met over {n} pendulums at +-{100 * req.spread:g} %, "
          f"C batch\n")
    print_table(rows)
    worst = robust.tuned.worst
    print(f"\nrobust design: worst settling time {worst.settling_time:.3f} s over the nominal and "
          f"{n} perturbed pendulums; target {req.target_settling_time:g} s "
          + ("met" if worst.settling_time <= req.target_settling_time else
             f"missed by {worst.settling_time - req.target_settling_time:.3f} s"))


if __name__ == "__main__":
    main()
