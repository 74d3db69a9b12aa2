"""``qubegen montecarlo --start hanging``: the whole controller from hanging, many perturbed pendulums.

Each run starts with the pendulum hanging at rest; the controller of
:func:`qubegen.controller.from_design.spec_from_design` (swing-up, catch,
balance and supervisor) brings it up, in the C batch engine
(:func:`qubegen.sim.sil.simulate_batch`), with noise and quantization and no
step of the reference. The rows are drawn from the seed first
(:func:`qubegen.sim.batch.perturbed_parameter_sets`) and split as the runs
from upright are (:mod:`qubegen.robust.split`), so the same seed gives the
same results, to the bit, whatever the split. The statistics are those of
:func:`qubegen.sim.sil_whole.swingup_statistics`: a run **succeeds** when it
was caught, ends within 3 degrees of upright, latched no fault and kept the
arm within the supervisor's arm limit.
"""
from dataclasses import dataclass, fields, replace
import math

import numpy as np

from qubegen.controller.spec import FAULT_NAMES, swingup_cap
from qubegen.errors import QubegenError
from qubegen.robust.split import CONNECT_TIMEOUT, check_counts, run_split, split_rows
from qubegen.sim.batch import perturbed_parameter_sets
from qubegen.sim.sil import build_sil_parametric, simulate_batch
from qubegen.sim.sil_whole import BALANCED_DEG, swingup_statistics
from qubegen.sim.simulate import HANGING, SimOptions


@dataclass(frozen=True, eq=False)
class HangingMonteCarloResult:
    """What :func:`monte_carlo_hanging` found.

    Attributes
    ----------
    parameter_set, variant : str
    start : str
        ``"hanging"``.
    runs : int
    spread : float
    seed : int
    options : SimOptions
        Shared by every run (hanging at rest, no step).
    arm_limit : float
        rad, the supervisor's limit a success stays within.
    swingup_v_max : float
        V, the swing-up law's cap (``QUBE_SWINGUP_V_MAX``).
    batch : qubegen.sim.sil_whole.SwingUpBatchResult
        Every run's catch time, latched fault, largest ``|theta|`` and
        ``|V_m|``, final state (rows as ``batch.params``).
    statistics : dict
        :func:`qubegen.sim.sil_whole.swingup_statistics` of ``batch``.
    backend : str
        ``"serial"``, ``"processes"`` or ``"dask"``.
    chunks : tuple of int
        Runs per chunk.
    """

    parameter_set: str
    variant: str
    start: str
    runs: int
    spread: float
    seed: int
    options: SimOptions
    arm_limit: float
    swingup_v_max: float
    batch: object
    statistics: dict
    backend: str
    chunks: tuple

    @property
    def success_rate(self):
        """Fraction of runs that succeeded (module docstring)."""
        return self.statistics["success_rate"]

    @property
    def final_deviation_deg(self):
        """Each run's ``|wrap(alpha - pi)|`` at the end, degrees."""
        final = np.remainder(self.batch.x_final[:, 1], 2.0 * math.pi) - math.pi
        return np.degrees(np.abs(final))

    def fault_counts(self):
        """Runs that latched each fault kind (:data:`qubegen.controller.spec.FAULT_NAMES`)."""
        return {name: int(np.count_nonzero(self.batch.fault & bit)) for name, bit in FAULT_NAMES}

    def to_json(self):
        """A JSON-ready dict; everything but ``split`` depends only on the arguments.

        Keys: ``parameter_set``, ``variant``, ``start`` ("hanging"), ``runs``,
        ``spread``, ``seed``, ``noise_seed``, ``duration_s``, ``arm_limit_rad``,
        ``swingup_v_max`` (V), ``balanced_deg`` (the final window of a success), ``successes``,
        ``success_rate``, ``caught`` (runs caught at all), ``catch_time_s``
        (``median``, ``p90``, ``max`` over the caught runs; None if none),
        ``peak_voltage`` (V) and ``peak_theta`` (rad), the largest over the
        runs, ``faults`` (runs with a latched fault) and ``faults_by_kind``
        (``arm_limit``, ``stall``, ``sensor``), and ``split``.
        """
        s = self.statistics

        def number(v):
            return float(v) if math.isfinite(v) else None
        return {"parameter_set": self.parameter_set, "variant": self.variant,
                "start": self.start, "runs": self.runs, "spread": self.spread,
                "seed": self.seed, "noise_seed": self.options.seed,
                "duration_s": self.options.duration, "arm_limit_rad": self.arm_limit,
                "swingup_v_max": self.swingup_v_max, "balanced_deg": BALANCED_DEG, "successes": s["successes"],
                "success_rate": s["success_rate"],
                "caught": int(np.count_nonzero(np.isfinite(self.batch.catch_time))),
                "catch_time_s": {"median": number(s["catch_median"]),
                                 "p90": number(s["catch_p90"]), "max": number(s["catch_max"])},
                "peak_voltage": s["peak_voltage"], "peak_theta": s["peak_theta"],
                "faults": s["faults"], "faults_by_kind": self.fault_counts(),
                "split": {"backend": self.backend, "chunks": list(self.chunks)}}


def run_hanging_chunk(variant, spec, options, rows, real="double"):
    """Run one chunk from hanging in C; the worker function of every backend (the batch result)."""
    return simulate_batch(variant, spec, options, rows, real=real)


def merge_batches(batches):
    """One batch result of the chunks' results, rows in order (every array field concatenated)."""
    first = batches[0]
    arrays = [f.name for f in fields(first) if isinstance(getattr(first, f.name), np.ndarray)]
    return replace(first, **{name: np.concatenate([getattr(b, name) for b in batches])
                             for name in arrays})


def monte_carlo_hanging(params, variant, spec, runs, spread, seed, workers=None,
                        scheduler=None, options=None, real="double"):
    """Runs from hanging; the arguments of :func:`qubegen.robust.montecarlo.monte_carlo`.

    ``options`` defaults to ``SimOptions(x0=HANGING, step_size=0.0,
    seed=seed)``: 10 s from hanging at rest, noise and quantization on.

    Returns
    -------
    HangingMonteCarloResult

    Raises
    ------
    QubegenError
        For a balance-only controller (no swing-up), or an invalid argument.
    """
    if getattr(spec, "supervisor", None) is None:
        raise QubegenError("start 'hanging': expected the whole controller (swing-up and "
                           "supervisor), got a balance-only one")
    runs, seed, workers = check_counts(runs, seed, workers)
    options = SimOptions(x0=HANGING, step_size=0.0, seed=seed) if options is None else options
    if not isinstance(options, SimOptions):
        raise QubegenError(f"options: expected SimOptions, got {type(options).__name__}")
    param_sets = perturbed_parameter_sets(params, runs, spread=spread, seed=seed)
    build_sil_parametric(variant, spec, options.Ts, options.substep, real)

    def make_tasks(parts):
        return [(variant, spec, options, param_sets[a:b], real)
                for a, b in split_rows(runs, parts)]

    tasks, parts, backend = run_split(run_hanging_chunk, make_tasks, workers, scheduler,
                                      CONNECT_TIMEOUT)
    batch = merge_batches(parts)
    arm_limit = spec.supervisor.arm_limit
    return HangingMonteCarloResult(
        parameter_set=params.name, variant=variant, start="hanging", runs=runs,
        spread=float(spread), seed=seed, options=options, arm_limit=arm_limit,
        swingup_v_max=swingup_cap(spec), batch=batch,
        statistics=swingup_statistics(batch, arm_limit), backend=backend,
        chunks=tuple(len(task[3]) for task in tasks))


def format_monte_carlo_hanging(result):
    """The result as text: what was run, the success rate, catch times, peaks and faults."""
    s, o = result.statistics, result.options
    kinds = ", ".join(f"{name} {n}" for name, n in result.fault_counts().items())
    caught = result.to_json()["caught"]
    return "\n".join([
        f"Monte Carlo from hanging: {result.runs} runs of {result.parameter_set} "
        f"('{result.variant}'), every parameter but g scaled by 1 + U(-{result.spread:g}, "
        f"{result.spread:g}), seed {result.seed}",
        f"  {o.duration:g} s from hanging at rest, the whole controller (swing-up, catch, "
        f"balance, supervisor), noise {'on' if o.noise else 'off'}, quantization "
        f"{'on' if o.quantize else 'off'} (noise seed {o.seed}); C batch engine, "
        f"{result.backend}, {len(result.chunks)} chunk{'s' if len(result.chunks) > 1 else ''}, "
        f"swing-up cap {result.swingup_v_max:g} V",
        f"  success (caught, within {BALANCED_DEG:g} deg of upright at the end, no fault, "
        f"|theta| <= {result.arm_limit:g} rad): {100 * s['success_rate']:.2f} % "
        f"({s['successes']} of {s['runs']})",
        f"  caught: {caught} runs" + ("" if not caught else
                                      f"; catch time median {s['catch_median']:.3g} s, p90 "
                                      f"{s['catch_p90']:.3g} s, max {s['catch_max']:.3g} s"),
        f"  peak |V_m| {s['peak_voltage']:.4g} V, peak |theta| {s['peak_theta']:.4g} rad",
        f"  faults latched: {s['faults']} runs ({kinds})",
    ]) + "\n"
