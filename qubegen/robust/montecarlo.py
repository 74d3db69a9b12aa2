"""``qubegen montecarlo``: many perturbed pendulums on the C batch engine, on every core or a Dask cluster.

:func:`monte_carlo` draws **all** parameter sets from the seed first
(:func:`qubegen.sim.batch.perturbed_parameter_sets`), then splits the rows
into contiguous chunks and runs each chunk with
:func:`qubegen.sim.sil.simulate_batch` (the whole loop in C, with the step
metrics of each run): in this process (one worker), on a pool of worker
processes (default: one per core), or, given a scheduler address, on a
``dask.distributed`` cluster (:mod:`qubegen.robust.split`). From hanging
(``start="hanging"``) the runs are swing-ups, summarised by
:mod:`qubegen.robust.montecarlo_hanging`. Every run shares the options (initial state,
reference, and the noise sequence drawn from ``options.seed``) and differs
only in its parameters, and a batch row does not depend on the other rows of
its chunk, so the same seed gives the same results, to the bit, whatever the
split.

A run **succeeds** when it meets every requirement of the paper's Section 5
(:func:`qubegen.sim.metrics.check_requirements`); it is **balanced** when its
pendulum stayed within the +-20 degree window (its step metrics are defined).
Each metric is summarised over the runs where it is defined: median, 5th and
95th percentiles (``numpy.percentile``, linear interpolation) and the worst
run (largest value; largest magnitude for the steady-state error).
"""
from dataclasses import dataclass
import math

import numpy as np

from qubegen.errors import QubegenError
from qubegen.robust.montecarlo_hanging import monte_carlo_hanging
from qubegen.robust.split import CONNECT_TIMEOUT, check_counts, run_split, split_rows
from qubegen.sim.batch import perturbed_parameter_sets
from qubegen.sim.metrics import check_requirements
from qubegen.sim.sil import build_sil_parametric, simulate_batch
from qubegen.sim.simulate import SimOptions

#: (StepMetrics field, label, unit) of every metric summarised, in column order.
METRICS = (("rise_time", "rise time", "s"), ("settling_time", "settling time", "s"),
           ("overshoot_percent", "overshoot", "%"),
           ("steady_state_error", "steady-state error", "rad"),
           ("max_voltage", "max |V_m|", "V"),
           ("max_alpha_deviation_deg", "max |alpha - pi|", "deg"),
           ("saturated_samples", "saturated samples", "samples"))
#: The requirements of :func:`qubegen.sim.metrics.check_requirements`, in column order.
REQUIREMENTS = ("voltage", "pendulum_deviation", "no_overshoot", "settled")
#: Start positions: upright (the step response) or hanging (the swing-up,
#: :mod:`qubegen.robust.montecarlo_hanging`).
STARTS = ("upright", "hanging")


@dataclass(frozen=True)
class MetricSummary:
    """The distribution of one metric over the runs where it is defined.

    Attributes
    ----------
    name, label, unit : str
        StepMetrics field, printed name and unit.
    defined : int
        Runs with a finite value.
    median, p5, p95 : float
        Median and 5th/95th percentiles (``nan`` if no run has a value).
    worst : float
        The worst value (largest; largest magnitude for the steady-state error).
    worst_run : int
        Row of the worst run in the parameter sets (-1 if none).
    """

    name: str
    label: str
    unit: str
    defined: int
    median: float
    p5: float
    p95: float
    worst: float
    worst_run: int

    def to_json(self):
        """A JSON-ready dict (``nan`` as ``None``)."""
        def number(v):
            return float(v) if math.isfinite(v) else None
        return {"unit": self.unit, "defined": self.defined, "median": number(self.median),
                "p5": number(self.p5), "p95": number(self.p95), "worst": number(self.worst),
                "worst_run": self.worst_run}


@dataclass(frozen=True, eq=False)
class MonteCarloResult:
    """What :func:`monte_carlo` found (read-only arrays, one row per run).

    Attributes
    ----------
    parameter_set, variant, start : str
    runs : int
    spread : float
        Largest relative change of each parameter (``g`` is not changed).
    seed : int
        Seed of the parameter draws (and, by default, of the noise).
    options : SimOptions
        Shared by every run.
    param_sets : numpy.ndarray, shape (runs, 12)
    metrics : numpy.ndarray, shape (runs, len(METRICS))
        Step metrics, columns in :data:`METRICS` order (``nan`` where undefined).
    requirements : numpy.ndarray of bool, shape (runs, len(REQUIREMENTS))
    balanced, passed : numpy.ndarray of bool, shape (runs,)
    summaries : tuple of MetricSummary
    backend : str
        ``"serial"``, ``"processes"`` or ``"dask"`` (how the runs were split).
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
    param_sets: np.ndarray
    metrics: np.ndarray
    requirements: np.ndarray
    balanced: np.ndarray
    passed: np.ndarray
    summaries: tuple
    backend: str
    chunks: tuple

    def __post_init__(self):
        for name in ("param_sets", "metrics", "requirements", "balanced", "passed"):
            getattr(self, name).setflags(write=False)

    @property
    def success_rate(self):
        """Fraction of runs that met every requirement."""
        return float(np.mean(self.passed))

    @property
    def balanced_rate(self):
        """Fraction of runs whose pendulum stayed in the window."""
        return float(np.mean(self.balanced))

    def to_json(self):
        """A JSON-ready dict; everything but ``split`` depends only on the arguments, not the split."""
        return {"parameter_set": self.parameter_set, "variant": self.variant,
                "start": self.start, "runs": self.runs, "spread": self.spread, "seed": self.seed,
                "noise_seed": self.options.seed, "success_rate": self.success_rate,
                "balanced_rate": self.balanced_rate,
                "requirement_pass_rates": {name: float(np.mean(self.requirements[:, j]))
                                           for j, name in enumerate(REQUIREMENTS)},
                "metrics": {s.name: s.to_json() for s in self.summaries},
                "split": {"backend": self.backend, "chunks": list(self.chunks)}}


def summarise(metrics):
    """The :class:`MetricSummary` of each column of a (runs, len(METRICS)) array."""
    out = []
    for j, (name, label, unit) in enumerate(METRICS):
        column = metrics[:, j]
        rows = np.nonzero(np.isfinite(column))[0]
        values = column[rows]
        if values.size == 0:
            out.append(MetricSummary(name, label, unit, 0, math.nan, math.nan, math.nan,
                                     math.nan, -1))
            continue
        key = np.abs(values) if name == "steady_state_error" else values
        worst = int(np.argmax(key))
        p5, median, p95 = (float(v) for v in np.percentile(values, [5.0, 50.0, 95.0]))
        out.append(MetricSummary(name, label, unit, int(values.size), median, p5, p95,
                                 float(values[worst]), int(rows[worst])))
    return tuple(out)


def run_chunk(variant, spec, options, rows, real="double"):
    """Run one chunk of parameter sets in C; the worker function of every backend.

    Returns
    -------
    dict
        ``metrics`` (n, len(METRICS)) float, ``requirements`` (n, len(REQUIREMENTS))
        bool and ``balanced`` (n,) bool.
    """
    batch = simulate_batch(variant, spec, options, rows, real=real, metrics=True)
    metrics = np.array([[float(getattr(m, name)) for name, _, _ in METRICS]
                        for m in batch.metrics], dtype=float).reshape(-1, len(METRICS))
    checks = [check_requirements(m) for m in batch.metrics]
    requirements = np.array([[c[name]["pass"] for name in REQUIREMENTS] for c in checks],
                            dtype=bool).reshape(-1, len(REQUIREMENTS))
    balanced = np.array([not m.undefined_because for m in batch.metrics], dtype=bool)
    return {"metrics": metrics, "requirements": requirements, "balanced": balanced}


def monte_carlo(params, variant, spec, runs, spread, seed, workers=None, scheduler=None,
                start="upright", options=None, real="double"):
    """Run ``runs`` perturbed pendulums in closed loop and summarise them (module docstring).

    Parameters
    ----------
    params : qubegen.model.params.Parameters
        The nominal pendulum.
    variant : {"quanser", "rigid"}
        The nonlinear model.
    spec : qubegen.controller.spec.ControllerSpec
    runs : int
        Number of pendulums, ``>= 1``.
    spread : float
        Every parameter but ``g`` is scaled by ``1 + U(-spread, spread)``, ``0 <= spread < 1``.
    seed : int
        Seed of the parameter draws, and of the noise unless ``options`` is given.
    workers : int, optional
        Worker processes; default ``os.cpu_count()``; 1 runs in this process.
        With ``scheduler``, the cluster's threads to plan for (default: all
        of them). The rows go in
        :data:`qubegen.robust.split.CHUNKS_PER_WORKER` chunks per worker.
    scheduler : str or dask.distributed.Client, optional
        Address of a ``dask.distributed`` scheduler (``"tcp://host:8786"``) to
        run the chunks on instead of local processes.
    start : {"upright", "hanging"}
        Where each run starts. ``"hanging"`` needs the whole controller (the
        swing-up and the supervisor) and returns a
        :class:`qubegen.robust.montecarlo_hanging.HangingMonteCarloResult`.
    options : SimOptions, optional
        Default ``SimOptions(seed=seed)``: 10 s from upright, the pi/2 step at
        1 s, noise and quantization on (from hanging: at rest, no step).
    real : {"double", "float"}
        The controller's real type.

    Returns
    -------
    MonteCarloResult or HangingMonteCarloResult

    Raises
    ------
    QubegenError
        For an invalid argument, a balance-only controller from hanging, a
        scheduler that cannot be reached or dask not installed.
    """
    if start not in STARTS:
        raise QubegenError(f"start: expected one of {STARTS}, got {start!r}")
    if start == "hanging":
        return monte_carlo_hanging(params, variant, spec, runs, spread, seed, workers,
                                   scheduler, options, real)
    runs, seed, workers = check_counts(runs, seed, workers)
    options = SimOptions(seed=seed) if options is None else options
    if not isinstance(options, SimOptions):
        raise QubegenError(f"options: expected SimOptions, got {type(options).__name__}")
    # every row is drawn before any split, so the split cannot change a row
    param_sets = perturbed_parameter_sets(params, runs, spread=spread, seed=seed)
    # build (or load) the C module once here: workers then never compile concurrently
    build_sil_parametric(variant, spec, options.Ts, options.substep, real)

    def make_tasks(parts):
        return [(variant, spec, options, param_sets[a:b], real)
                for a, b in split_rows(runs, parts)]

    tasks, parts, backend = run_split(run_chunk, make_tasks, workers, scheduler,
                                      CONNECT_TIMEOUT)
    metrics = np.concatenate([p["metrics"] for p in parts])
    requirements = np.concatenate([p["requirements"] for p in parts])
    balanced = np.concatenate([p["balanced"] for p in parts])
    return MonteCarloResult(
        parameter_set=params.name, variant=variant, start=start, runs=runs, spread=float(spread),
        seed=seed, options=options, param_sets=np.array(param_sets), metrics=metrics,
        requirements=requirements, balanced=balanced, passed=np.all(requirements, axis=1),
        summaries=summarise(metrics), backend=backend,
        chunks=tuple(len(task[3]) for task in tasks))


def format_monte_carlo(result):
    """The result as text: what was run, the success rates, then one line per metric.

    Parameters
    ----------
    result : MonteCarloResult

    Returns
    -------
    str
        Lines ending in ``\\n``.
    """
    o = result.options
    noise = "noise and quantization on" if o.noise and o.quantize else \
        f"noise {'on' if o.noise else 'off'}, quantization {'on' if o.quantize else 'off'}"
    lines = [
        f"Monte Carlo: {result.runs} runs of {result.parameter_set} ('{result.variant}'), every "
        f"parameter but g scaled by 1 + U(-{result.spread:g}, {result.spread:g}), seed "
        f"{result.seed}",
        f"  {o.duration:g} s from {result.start}, step of {o.step_size:.4g} rad at "
        f"{o.step_time:g} s, {noise} (noise seed {o.seed}); C batch engine, "
        f"{result.backend}, {len(result.chunks)} chunk{'s' if len(result.chunks) > 1 else ''}",
        f"  success (every requirement met): {100 * result.success_rate:.2f} %   "
        f"balanced (pendulum in the window): {100 * result.balanced_rate:.2f} %",
        "  requirement pass rates: " + ", ".join(
            f"{name} {100 * float(np.mean(result.requirements[:, j])):.2f} %"
            for j, name in enumerate(REQUIREMENTS)),
        f"  {'metric':<20} {'unit':<8} {'runs':>6} {'median':>11} {'p5':>11} {'p95':>11} "
        f"{'worst':>11}",
    ]
    for s in result.summaries:
        values = " ".join(f"{v:>11.4g}" for v in (s.median, s.p5, s.p95, s.worst))
        lines.append(f"  {s.label:<20} {s.unit:<8} {s.defined:>6} {values}")
    return "\n".join(lines) + "\n"
