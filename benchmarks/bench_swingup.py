"""Benchmark: the whole controller from hanging, 1,000 perturbed pendulums in the C batch.

Every physical parameter off by up to +-10 %, the damping uniform between
Quanser's tuned values (Dr = 1e-3, Dp = 5e-5) and the paper's (1.5e-3,
5e-4), hanging at rest, noise and quantization on, 10 s each. Success:
caught, within 3 degrees of upright at 10 s, no fault, the arm within
QUBE_ARM_LIMIT. Printed beside QuanserComponents.jl's published figures.

Run from the repository root: ``python benchmarks/bench_swingup.py [--runs N] [--seed S]``
(the seed draws both the parameter sets and the noise sequence; the
published numbers are for seeds 0, 1 and 2). ``--v-max V`` derives the law
for another swing-up cap; ``--damping quanser|paper`` draws the damping
+-10 % around Quanser's tuned values or the paper's (the default set's,
which ``qubegen montecarlo --start hanging --spread 0.1`` varies).
"""
import argparse
import os
import platform
import time

import numpy as np

from qubegen.controller.from_design import balance_only, spec_from_design, with_supervisor
from qubegen.controller.swingup import SWINGUP_V_MAX
from qubegen.design.gain import design
from qubegen.model.linear import linear_model
from qubegen.model.params import PARAMETER_NAMES, load_parameters
from qubegen.sim import sil
from qubegen.sim.sil_whole import swingup_statistics
from qubegen.sim.simulate import HANGING, SimOptions


#: The damping of each draw, (Dr, Dp) ranges in N m s/rad: the issue's range
#: between Quanser's tuned values and the paper's, or either end +-10 %.
DAMPING = {"range": ((1e-3, 1.5e-3), (5e-5, 5e-4)),
           "quanser": ((0.9e-3, 1.1e-3), (4.5e-5, 5.5e-5)),
           "paper": ((1.35e-3, 1.65e-3), (4.5e-4, 5.5e-4))}


def parameter_sets(params, n, seed, damping="range"):
    """Every parameter +-10 %, the damping uniform in :data:`DAMPING` ``[damping]``."""
    sets = sil.perturbed_parameter_sets(params, n, spread=0.1, seed=seed)
    rng = np.random.default_rng(seed + 1)
    (dr_low, dr_high), (dp_low, dp_high) = DAMPING[damping]
    sets[:, PARAMETER_NAMES.index("Dr")] = rng.uniform(dr_low, dr_high, n)
    sets[:, PARAMETER_NAMES.index("Dp")] = rng.uniform(dp_low, dp_high, n)
    return sets


def main():
    """Run the batch and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000, help="pendulums (default: 1000)")
    parser.add_argument("--seed", type=int, default=0,
                        help="draw of the parameter sets and of the noise (default: 0)")
    parser.add_argument("--v-max", type=float, default=SWINGUP_V_MAX,
                        help="QUBE_SWINGUP_V_MAX in V, the law derived for it (default: 10)")
    parser.add_argument("--damping", choices=tuple(DAMPING), default="range",
                        help="Dr, Dp between Quanser's and the paper's (range, the default) "
                             "or either end +-10 %%")
    args = parser.parse_args()
    if args.runs < 1 or args.seed < 0 or not 0 < args.v_max <= 15:
        parser.error("--runs: expected an integer >= 1, --seed an integer >= 0 and --v-max "
                     "in (0, 15] V")
    params = load_parameters()
    lin = linear_model(params, "quanser", "upright")
    spec = with_supervisor(balance_only(spec_from_design(design(lin.A, lin.B, "lqr"), params,
                                                         "quanser")), params, v_max=args.v_max)
    options = SimOptions(x0=HANGING, step_size=0.0, seed=args.seed)
    sets = parameter_sets(params, args.runs, seed=args.seed, damping=args.damping)
    start = time.perf_counter()
    batch = sil.simulate_batch("quanser", spec, options, sets)
    seconds = time.perf_counter() - start
    s = swingup_statistics(batch, spec.supervisor.arm_limit)
    print(f"whole controller from hanging, QUBE_SWINGUP_V_MAX = {args.v_max:g} V, "
          f"damping {args.damping} {DAMPING[args.damping]}, "
          f"{s['runs']} runs in the C batch (seed {args.seed}), "
          f"{seconds:.1f} s "
          f"({platform.machine()}, {os.cpu_count()} cores)")
    print(f"{'':28} {'success':>8} {'catch median':>13} {'p90':>7} {'max':>7} "
          f"{'peak |V|':>9} {'peak |theta|':>13}")
    print(f"{'qubegen':28} {100 * s['success_rate']:7.1f}% {s['catch_median']:12.2f}s "
          f"{s['catch_p90']:6.2f}s {s['catch_max']:6.2f}s {s['peak_voltage']:8.1f}V "
          f"{s['peak_theta']:11.2f}rad")
    print(f"{'QuanserComponents.jl (pub.)':28} {98.0:7.1f}% {1.96:12.2f}s {'-':>7} {'-':>7} "
          f"{'-':>9} {'-':>13}")
    print(f"faults latched: {s['faults']} of {s['runs']}")


if __name__ == "__main__":
    main()
