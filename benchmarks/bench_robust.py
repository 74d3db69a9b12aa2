"""Benchmark: ``qubegen montecarlo`` on the C batch engine, by number of workers, and ``qubegen robustness``.

Prints one table:

* the Monte Carlo of ``--runs`` pendulums (default 10,000; 10-s runs at
  1 kHz, RK4 4 x 0.25 ms, noise and quantization on, every parameter but
  ``g`` scaled by up to +-10 %, seed 0) through
  :func:`qubegen.robust.montecarlo.monte_carlo`: wall time, runs per second
  and the speed-up over one worker, for each ``--workers`` count (1 runs in
  this process, more on a fork pool), then on a ``dask.distributed``
  ``LocalCluster`` of two single-threaded worker processes (the cluster is
  started before the clock and the C module is already built, so the row
  times the scheduling and the runs, not the start-up); every row must
  give the same results (checked, "same results: yes");
* the Monte Carlo from hanging (``--start hanging``: the whole controller
  swings each pendulum up, ``--hanging-runs`` of them, default 1,000) for
  each ``--workers`` count: wall time, success, catch times, faults, and
  whether every split gives the same results;
* :func:`qubegen.robust.robustness.robustness_report` of the same design
  (margins and K sensitivity).

The ``cpu`` column is the CPU time of this process and its finished
children (the pool's workers; not the Dask workers'): with the machine to
itself, ``wall`` is about ``cpu / workers``; more means other load.

The design is the LQR gain for the paper's weights (31) on the default
parameters, the ``quanser`` model. Timings are the best of ``--repeat``
runs; the machine's other load shows in them.

Run from the repository root: ``python benchmarks/bench_robust.py``.
"""
import argparse
import json
import os
import resource
import time

from qubegen.controller.from_design import spec_from_design
from qubegen.design.gain import design
from qubegen.model.linear import linear_model
from qubegen.model.params import load_parameters
from qubegen.robust.montecarlo import monte_carlo
from qubegen.robust.robustness import robustness_report
from qubegen.sim.sil import build_sil_parametric

VARIANT = "quanser"
SPREAD = 0.1
SEED = 0


def cpu_seconds():
    """CPU time of this process and its finished children (the pool's workers), in s."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def best_of(repeat, call):
    """(best wall time in s, its CPU time in s, last result) of ``repeat`` calls."""
    best, cpu, result = float("inf"), float("nan"), None
    for _ in range(repeat):
        start, start_cpu = time.perf_counter(), cpu_seconds()
        result = call()
        elapsed = time.perf_counter() - start
        if elapsed < best:
            best, cpu = elapsed, cpu_seconds() - start_cpu
    return best, cpu, result


def deterministic(result):
    """The result's JSON without the split, as text: equal for equal results."""
    data = result.to_json()
    data.pop("split")
    rows = (result.metrics.tobytes() if hasattr(result, "metrics") else
            result.batch.x_final.tobytes() + result.batch.catch_time.tobytes())
    return json.dumps(data, sort_keys=True) + rows.hex()


def hanging_rows(params, spec, runs, worker_counts, repeat):
    """Print the Monte Carlo from hanging for each worker count."""
    print(f"\nfrom hanging (the whole controller), {runs} runs x 10 s, +-{100 * SPREAD:g} % "
          "parameters:")
    print(f"{'workers':>8} {'wall (s)':>9} {'success':>8} {'catch median':>13} {'p90':>6} "
          f"{'max':>6} {'faults':>7}  same results")
    reference = None
    for workers in worker_counts:
        elapsed, _, result = best_of(repeat, lambda: monte_carlo(
            params, VARIANT, spec, runs, SPREAD, SEED, workers=workers, start="hanging"))
        reference = reference or deterministic(result)
        s = result.statistics
        print(f"{workers:>8} {elapsed:>9.2f} {100 * s['success_rate']:>7.1f}% "
              f"{s['catch_median']:>12.2f}s {s['catch_p90']:>5.2f}s {s['catch_max']:>5.2f}s "
              f"{s['faults']:>7}  {'yes' if deterministic(result) == reference else 'NO'}")


def dask_row(params, spec, runs, repeat):
    """Best wall time and result on a two-process LocalCluster, or None without dask."""
    try:
        from dask.distributed import LocalCluster
    except ImportError:
        return None
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        # one small call warms the workers (imports, module load) before the clock
        monte_carlo(params, VARIANT, spec, 8, SPREAD, SEED, scheduler=address)
        elapsed, _, result = best_of(repeat, lambda: monte_carlo(
            params, VARIANT, spec, runs, SPREAD, SEED, scheduler=address))
        return elapsed, float("nan"), result   # the workers' CPU time is not ours to read


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10_000, help="pendulums per Monte Carlo")
    parser.add_argument("--workers", type=int, nargs="+",
                        default=sorted({1, os.cpu_count() or 1}), help="worker counts to time")
    parser.add_argument("--repeat", type=int, default=1, help="runs per timing (best is kept)")
    parser.add_argument("--no-dask", action="store_true", help="skip the LocalCluster row")
    parser.add_argument("--hanging-runs", type=int, default=1000,
                        help="pendulums of the Monte Carlo from hanging (0: none)")
    args = parser.parse_args()

    params = load_parameters()
    lin = linear_model(params, VARIANT)
    spec = spec_from_design(design(lin.A, lin.B, "lqr"), params, VARIANT)
    build_sil_parametric(VARIANT, spec)  # compile outside the timing

    load = os.getloadavg()
    rows = []
    reference = None
    for workers in args.workers:
        elapsed, cpu, result = best_of(args.repeat, lambda: monte_carlo(
            params, VARIANT, spec, args.runs, SPREAD, SEED, workers=workers))
        reference = reference or deterministic(result)
        label = "this process (workers=1)" if result.backend == "serial" else \
            "process pool (fork)"
        rows.append((label, args.runs, workers, elapsed, cpu, result))
    if not args.no_dask:
        found = dask_row(params, spec, args.runs, args.repeat)
        if found is not None:
            rows.append(("dask LocalCluster, 2 processes", args.runs, 2, *found))
    one_worker = next((t for _, _, w, t, _, _ in rows if w == 1), None)

    print(f"qubegen Monte Carlo benchmark: {args.runs} runs x 10 s at 1 kHz, '{VARIANT}', "
          f"+-{100 * SPREAD:g} % parameters, {os.cpu_count()} cores")
    print(f"load average before: {' '.join(f'{v:.2f}' for v in load)} (other work on the "
          "machine slows the rows)")
    print(f"{'backend':<30} {'runs':>7} {'workers':>8} {'wall (s)':>9} {'cpu (s)':>8} "
          f"{'runs/s':>8} {'scaling':>8}  same results")
    for label, runs, workers, elapsed, cpu, result in rows:
        scaling = f"{one_worker / elapsed:.2f}x" if one_worker else "-"
        same = "yes" if deterministic(result) == reference else "NO"
        print(f"{label:<30} {runs:>7} {workers:>8} {elapsed:>9.2f} {cpu:>8.2f} "
              f"{runs / elapsed:>8.0f} {scaling:>8}  {same}")
    last = rows[0][5]
    print(f"success rate {100 * last.success_rate:.2f} %, "
          f"balanced {100 * last.balanced_rate:.2f} %")
    if args.hanging_runs:
        hanging_rows(params, spec, args.hanging_runs, args.workers, args.repeat)
    elapsed, _, report = best_of(max(args.repeat, 3),
                              lambda: robustness_report(params, VARIANT, spec))
    print(f"robustness_report (margins + K sensitivity): {elapsed * 1e3:.0f} ms; gain margin "
          f"{report.margins.gain_margin[0]:.4g} .. {report.margins.gain_margin[1]:.4g}, "
          f"phase margin {report.margins.phase_margin_deg:.4g} deg, disk alpha "
          f"{report.margins.disk.alpha:.4g}")


if __name__ == "__main__":
    main()
