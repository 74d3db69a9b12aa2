"""``qubegen all``: every stage, in order, on one parameter set and one design request.

derive-check -> model -> analysis -> design -> closed-loop simulation (noise
and quantization) -> advice for a failing design (tuned weights,
:mod:`qubegen.tune.advice`; poles scaled, :mod:`qubegen.sim.advice`) ->
robustness (margins, figures, a short Monte Carlo; cached,
:mod:`qubegen.robust.brief`) -> swing-up from hanging -> C generation ->
cffi build -> closed-loop verification of the C controller -> the paper's
reproduction -> report. Each stage's
outcome is a :class:`StageRecord` in the :class:`PipelineResult`;
:mod:`qubegen.report.markdown` turns it into ``report.md`` and the summary
table. A stage is ``ok`` (ran, and what it checks passed), ``FAIL`` (ran,
but a requirement or a verification failed), ``ERROR`` (a
:class:`QubegenError` on the user's input: recorded, not raised, so the
report can say why) or ``skipped`` (a stage it needs did not succeed).

The output folder holds only this run's files (:mod:`qubegen.report.outputs`):
a failed design leaves no controller there.
"""
from dataclasses import dataclass, field
from pathlib import Path
import subprocess
import sys
import tempfile
import time

import numpy as np

from qubegen.analysis.structure import analysis_report
from qubegen.codegen.build import CController
from qubegen.codegen.render import render_controller
from qubegen.controller.reference import ReferenceController
from qubegen.controller.request import DesignRequest, design_request
from qubegen.errors import QubegenError
from qubegen.fileio import atomic_writer
from qubegen.model.linear import OUTPUT_NAMES, linear_model
from qubegen.model.nonlinear import dynamics_function
from qubegen.model.params import load_parameters
from qubegen.model.stamp import DERIVED_FILES, ROOT, STAMP_NAME, stamp_mismatch
from qubegen.report.outputs import OutputFolder
from qubegen.sim.advice import advise
from qubegen.sim.metrics import check_requirements, step_metrics
from qubegen.sim.simulate import SimOptions, simulate

#: Largest closed-loop difference of the angles (rad) of the C controller from
#: the Python reference. The float build is compared without quantization: with
#: it, a 1e-5 V rounding difference eventually moves one reading across an
#: encoder count (2 pi / 2048 = 3.1e-3 rad), and the two runs then differ by
#: about one count -- a property of quantization, not of the controller.
VERIFY_TOL = {"double": 1e-9, "float": 1e-3}
#: How ``qubegen all`` checks ``generated/``: against its stamp, by re-deriving, or not.
DERIVE_CHECKS = ("stamp", "full", "off")
STATUSES = ("ok", "FAIL", "ERROR", "skipped")


@dataclass(frozen=True)
class StageRecord:
    """One stage: its name, wall time (s), status (one of :data:`STATUSES`) and a one-line note."""

    name: str
    seconds: float
    status: str
    note: str

    @property
    def ok(self):
        """True when the stage ran and what it checks passed."""
        return self.status == "ok"


@dataclass
class PipelineResult:
    """Everything ``qubegen all`` computed (filled in stage by stage)."""

    params: object
    variant: str
    out_dir: Path
    request: DesignRequest = field(default_factory=DesignRequest)
    stages: list = field(default_factory=list)
    model: object = None
    analysis: dict = None
    designs: dict = field(default_factory=dict)        # label -> Design (None: a given K)
    specs: dict = field(default_factory=dict)          # label -> ControllerSpec
    runs: dict = field(default_factory=dict)           # label -> (SimResult, metrics, requirements)
    advice: dict = field(default_factory=dict)         # label -> Advice of a failing run
    c_files: tuple = ()
    verification: dict = field(default_factory=dict)   # real -> max angle difference (rad)
    paper: object = None
    section51: tuple = ()
    derive_check: str = ""
    files: list = field(default_factory=list)
    removed: list = field(default_factory=list)        # stale files of an earlier run
    swingup: tuple = ()                                # (SimResult, CatchMetrics) from hanging
    swingup_advice: str = ""                           # a simulated swing-up cap that works
    robustness: object = None                          # RobustnessBrief of the requested design

    @property
    def primary(self):
        """The label of the requested design (the one generated as C)."""
        return self.request.label()

    @property
    def errors(self):
        """The stages that raised an error on the user's input."""
        return [s for s in self.stages if s.status == "ERROR"]

    @property
    def ok(self):
        """True when every stage ran and every requirement and verification passed."""
        return bool(self.runs) and all(s.ok for s in self.stages)


def derive_check(mode="stamp"):
    """Check ``generated/``: against its stamp, falling back to (or, ``"full"``, always) re-deriving."""
    if mode == "off":
        return "skipped (--no-derive-check)"
    if not (ROOT / "derive" / "__main__.py").is_file():
        return "skipped (no derive/ beside the package)"
    if mode == "stamp":
        why = stamp_mismatch()
        if not why:
            return "generated/ matches its stamp (derive/, SymPy unchanged; --derive-check re-derives)"
    with tempfile.TemporaryDirectory() as tmp:
        proc = subprocess.run([sys.executable, "-m", "derive", tmp], cwd=ROOT,
                              capture_output=True, text=True)
        if proc.returncode != 0:
            raise QubegenError(f"derive failed: {proc.stderr.strip().splitlines()[-1]}")
        stale = [n for n in DERIVED_FILES + (STAMP_NAME,)
                 if (Path(tmp) / n).read_bytes() != (ROOT / "generated" / n).read_bytes()]
    if stale:
        raise QubegenError(f"generated/ is stale ({', '.join(stale)}): run `make derive`")
    return "generated/ is up to date (re-derived)"


def papers_pendulum(params):
    """True for the paper's own pendulum: the values of Table 1 (``qube_servo2``) or of ``paper``.

    Compared by value, so a user's copy of the file counts and a renamed
    variation does not: only there are the paper's Section 5.1 results a
    reference for the figures.
    """
    return any(params.values() == load_parameters(name).values()
               for name in ("qube_servo2", "paper"))


class _Pipeline:
    """The stages of one run, as methods; each returns its note or ``("FAIL", note)``."""

    def __init__(self, result, folder, check, progress):
        self.result, self.folder, self.check, self.progress = result, folder, check, progress
        self.params = result.params
        self.plant = dynamics_function(self.params, result.variant)
        self.options = SimOptions()
        self.controllers = {}

    def stage_derive(self):
        self.result.derive_check = derive_check(self.check)
        return self.result.derive_check

    def stage_model(self):
        m = self.result.model = linear_model(self.params, self.result.variant, "upright")
        unstable = [z for z in m.eigenvalues if z.real > 0]
        return (f"{len(unstable)} unstable open-loop pole(s): "
                + ", ".join(f"{z.real:.4g} 1/s" for z in unstable))

    def stage_analysis(self):
        a = self.result.analysis = analysis_report(*self.result.model.exact_matrices(),
                                                   output_names=OUTPUT_NAMES)
        return (f"ctrb rank {a['ctrb_rank']}, obsv rank {a['obsv_rank']}, "
                f"minimal: {a['minimal']}")

    def stage_design(self):
        r = self.result
        requests = [r.request] + ([DesignRequest(method="acker")] if r.request.is_default else [])
        for request in requests:
            d, spec = design_request(request, self.params, r.model)
            r.designs[request.label()], r.specs[request.label()] = d, spec
        return f"K ({r.primary}) = [" + ", ".join(f"{k:.4g}" for k in r.specs[r.primary].K) + "]"

    def stage_simulate(self):
        r = self.result
        for label, spec in r.specs.items():
            sim = simulate(self.plant, ReferenceController(spec), self.options)
            metrics = step_metrics(sim)
            r.runs[label] = (sim, metrics, check_requirements(metrics))
        sim, metrics, reqs = r.runs[r.primary]
        sim.to_csv(r.out_dir / "trajectory.csv")
        r.files.append(self.folder.record(r.out_dir / "trajectory.csv"))
        self._figures(sim, reqs)
        failed = [f"{label}:{name}" for label, (_, _, reqs) in r.runs.items()
                  for name, c in reqs.items() if not c["pass"]]
        return ("FAIL", "requirements missed: " + ", ".join(failed)) if failed \
            else "all requirements met"

    def _figures(self, sim, reqs):
        from qubegen.report.figures import plot_figures
        r = self.result
        title = (f"{r.params.name}, variant {r.variant}, design {r.primary}: "
                 + ("PASS" if all(c["pass"] for c in reqs.values()) else "FAIL"))
        try:
            paths = plot_figures(sim, r.out_dir, title=title,
                                 paper_values=r.request.is_default and papers_pendulum(r.params))
        except QubegenError as exc:  # matplotlib missing: the figures are optional
            self.progress(f"      figures skipped: {exc}")
            return
        r.files.extend(self.folder.record(p) for p in paths)

    def stage_advice(self):
        r = self.result
        failing = [label for label, (_, _, reqs) in r.runs.items()
                   if not all(c["pass"] for c in reqs.values())]
        if not failing:
            return "no requirement failed: nothing to advise"
        requests = {r.request.label(): r.request, "acker": DesignRequest(method="acker")}
        for label in failing:
            request = requests[label]
            if request.method == "acker":  # poles, no weights: the fast search of the poles
                r.advice[label] = advise(self.params, r.variant, r.model, request, self.options)
            else:  # weights: tune them (imported here: a passing run never pays for it)
                from qubegen.tune.advice import tuned_advice
                r.advice[label] = tuned_advice(self.params, r.variant, r.model, request,
                                               self.options)
        found = sum(a.request is not None for a in r.advice.values())
        return f"{found} of {len(failing)} failing design(s) with a simulated fix"

    def stage_robustness(self):
        from qubegen.robust.brief import robustness_brief
        r = self.result
        try:
            brief = r.robustness = robustness_brief(self.params, r.variant, r.specs[r.primary])
        except QubegenError as exc:  # an unstable sampled-data loop has no margins
            return ("FAIL", str(exc))
        for name, data in brief.figures.items():
            with atomic_writer(r.out_dir / name, binary=True) as handle:
                handle.write(data)
            r.files.append(self.folder.record(r.out_dir / name))
        if brief.note:
            self.progress(f"      {brief.note}")
        m = brief.margins
        note = (f"gain margin {m.gain_margin[0]:.3g} .. {m.gain_margin[1]:.3g}, phase margin "
                f"{m.phase_margin_deg:.3g} deg, disk margin {m.disk.alpha:.3g}")
        if brief.monte_carlo is not None:
            note += (f"; Monte Carlo {100 * brief.monte_carlo.success_rate:.1f} % of "
                     f"{brief.monte_carlo.runs} succeed")
        return note + (" (cached)" if brief.cached else "")

    def stage_swingup(self):
        r = self.result
        spec = r.specs[r.primary]
        if spec.supervisor is None:
            return "a given K is balance-only: no swing-up"
        from qubegen.sim.catch import cap_advice, cap_advice_text, run_from_hanging
        sim, catch = r.swingup = run_from_hanging(self.plant, spec)
        self._swingup_figure(sim, catch)
        note = (f"caught at {catch.catch_time:.3g} s, {catch.final_deviation_deg:.2g} deg at "
                f"10 s, |V| <= {catch.max_voltage:.3g} V, |theta| <= {catch.max_abs_theta:.3g} rad")
        if catch.success:
            return note
        r.swingup_advice = cap_advice_text(cap_advice(self.params, r.variant, spec), spec)
        return ("FAIL", "; ".join(catch.failures()) + "; " + r.swingup_advice)

    def _swingup_figure(self, sim, catch):
        """swingup.png, and swingup.gif up to a second and a half past the catch."""
        from qubegen.report.swingup_animation import animate_swingup
        from qubegen.report.swingup_figure import plot_swingup
        r = self.result
        caught = catch.catch_time == catch.catch_time  # NaN: never caught, the whole run
        until = catch.catch_time + 1.5 if caught else float(sim.t[-1])
        try:
            paths = (plot_swingup(sim, catch, r.out_dir / "swingup.png",
                                  title=f"{r.params.name}, variant {r.variant}, design {r.primary}"),
                     animate_swingup(sim, r.params, r.out_dir / "swingup.gif", until_s=until))
        except QubegenError as exc:  # matplotlib or Pillow missing: the figures are optional
            self.progress(f"      figure skipped: {exc}")
            return
        r.files.extend(self.folder.record(path) for path in paths)

    def stage_codegen(self):
        r = self.result
        spec = r.specs[r.primary]
        closed = r.model.A - r.model.B @ np.array(spec.K)[None, :]
        if not (np.all(np.isfinite(closed)) and max(np.linalg.eigvals(closed).real) < 0):
            raise QubegenError(f"the gain of {r.primary}, K = {list(spec.K)}, does not stabilize "
                               "the linear model: no controller is written")
        r.c_files = tuple(self.folder.record(p) for p in render_controller(spec, r.out_dir / "c"))
        r.files.extend(r.c_files)
        return f"{len(r.c_files)} files in {r.out_dir / 'c'}"

    def stage_build(self):
        for real in ("double", "float"):
            self.controllers[real] = CController(self.result.specs[self.result.primary], real)
        return "double and float built with -std=c99 -Wall -Wextra -Werror"

    def stage_verify(self):
        r = self.result
        notes, failed = [], False
        for real, ctrl in self.controllers.items():
            opts = self.options if real == "double" else SimOptions(quantize=False)
            reference = (r.runs[r.primary][0] if real == "double" else
                         simulate(self.plant, ReferenceController(r.specs[r.primary]), opts))
            sim = simulate(self.plant, ctrl, opts)
            diff = float(np.abs(sim.x[:, :2] - reference.x[:, :2]).max())
            r.verification[real] = diff
            bad = not diff <= VERIFY_TOL[real]
            failed |= bad
            notes.append(f"{real} {diff:.2g} rad" + (f" > {VERIFY_TOL[real]:g}" if bad else ""))
        note = "max angle difference C - Python: " + ", ".join(notes)
        return ("FAIL", note) if failed else note

    def stage_paper(self):
        from qubegen.paper.reproduction import paper_report
        from qubegen.paper.section51 import section51_runs
        self.result.paper = paper_report()
        self.result.section51 = section51_runs()
        return self.result.paper.summary

    def stages(self):
        """(name, method, the stages it needs): a stage whose inputs failed is skipped."""
        return [("derive-check", self.stage_derive, ()), ("model", self.stage_model, ()),
                ("analysis", self.stage_analysis, ("model",)),
                ("design", self.stage_design, ("model",)),
                ("simulate", self.stage_simulate, ("design",)),
                ("advice", self.stage_advice, ("simulate",)),
                ("robustness", self.stage_robustness, ("design",)),
                ("swing-up from hanging", self.stage_swingup, ("design",)),
                ("codegen", self.stage_codegen, ("design",)),
                ("build", self.stage_build, ("codegen",)),
                ("verify C closed loop", self.stage_verify, ("simulate", "build")),
                ("the paper's reproduction", self.stage_paper, ())]


def _run_stage(result, name, func, skip, index, total, progress):
    """Run one stage into ``result.stages``; returns its record."""
    counter = f"[{index}/{total}]".rjust(len(f"[{total}/{total}]"))
    if skip:
        record = StageRecord(name, 0.0, "skipped", f"{', '.join(skip)} did not run")
    else:
        start = time.perf_counter()
        try:
            outcome = func() or ""
            status, note = outcome if isinstance(outcome, tuple) else ("ok", outcome)
        except QubegenError as exc:
            status, note = "ERROR", str(exc)
        record = StageRecord(name, time.perf_counter() - start, status, note)
    result.stages.append(record)
    progress(f"{counter} {name:24s} {record.seconds:6.2f} s  {record.status:7s} {record.note}")
    return record


def _needs(requires, done):
    """The stages in ``requires`` that did not run: a ``FAIL`` ran (its results exist)."""
    return [need for need in requires if done.get(need) not in ("ok", "FAIL")]


def run_all(params_spec=None, variant="quanser", out_dir="out", progress=print,
            derive="stamp", request=None):
    """Run every stage; returns a :class:`PipelineResult` (see :attr:`PipelineResult.ok`).

    Parameters
    ----------
    params_spec : str or path-like, optional
        Parameter file or shipped set (default ``qube_servo2``).
    variant : {"quanser", "rigid"}
        The nonlinear model simulated and verified against.
    out_dir : path-like
        Where ``report.md``, the figures, the C code and the CSV go; it keeps
        only this run's files (:mod:`qubegen.report.outputs`).
    progress : callable
        Receives one line per stage.
    derive : {"stamp", "full", "off"}
        How ``generated/`` is checked (:func:`derive_check`).
    request : DesignRequest, optional
        The design (default: LQR with the paper's weights, compared with
        Ackermann on the paper's poles).
    """
    if derive not in DERIVE_CHECKS:
        raise QubegenError(f"derive: expected one of {DERIVE_CHECKS}, got {derive!r}")
    params = load_parameters(params_spec)
    folder = OutputFolder(out_dir)
    result = PipelineResult(params=params, variant=variant, out_dir=folder.path,
                            request=request or DesignRequest())
    pipeline = _Pipeline(result, folder, derive, progress)
    stages = pipeline.stages()
    total = len(stages) + 1
    done = {}
    try:
        for index, (name, func, requires) in enumerate(stages, 1):
            record = _run_stage(result, name, func, _needs(requires, done), index, total, progress)
            done[name] = record.status
        from qubegen.report.markdown import write_report
        _run_stage(result, "report", lambda: str(folder.record(write_report(result))), (),
                   total, total, progress)
    finally:
        result.removed = folder.finish()
    return result
