"""The PIL report of one target and build: :func:`pil_report` and :class:`PilReport`.

:func:`pil_report` builds the firmware, runs the open-loop corpus (the
hostile samples, a recorded 10-s balance run and, for the whole
controller, the swing-up and fault sequences of
:func:`qubegen.pil.corpus.swingup_sequences`) and the closed loop (from
hanging for the whole controller) on the emulator against the host build
of the same precision, voltage, status and latched fault at every sample;
probes the target's arithmetic against IEEE 754 and its ``sin``/``cos``
against the host's; and measures the cost (:mod:`qubegen.pil.cost`),
the worst step per mode (balance, swing-up, fault, bad input). It works
for the balance-only controller and the whole one.
:func:`qubegen.pil.table.table_text` lays several reports side by side.

The verdict (:attr:`PilReport.verdict`): ``bit-exact``; ``bounded`` when
the only differences are voltages of swing-up steps (the one place the
controller calls ``sin`` and ``cos``, which each libm rounds its own way,
:mod:`qubegen.pil.verify`), with the status and fault equal at every
sample open loop, the target's IEEE operations exact, and the closed loop
caught on both sides; ``DIFFERS`` otherwise.
"""
from dataclasses import dataclass
import time

import numpy as np

from qubegen.codegen.build import CController
from qubegen.controller.spec import spec_sha256
from qubegen.controller.spec import FLAG_SWINGING
from qubegen.pil.corpus import default_loop, hostile_samples, recorded_run, swingup_sequences
from qubegen.pil.cost import (calibration_error, call_graph, double_precision_uses,
                              section_sizes, stack_usage, static_stack_bound, symbol_size,
                              worst_by_mode)
from qubegen.pil.firmware import CALIBRATION_NOPS, build_firmware
from qubegen.pil.probe import probe_operations
from qubegen.pil.run import Session
from qubegen.pil.table import closed_text, probe_text
from qubegen.pil.targets import PilError, check_build, require_tools
from qubegen.pil.verify import closed_loop, open_loop

#: A typical Cortex-M4F clock (STM32F407), quoted beside the AN386's 25 MHz.
FAST_M4_HZ = 168_000_000
#: Share of the sample period the worst step may take for the loop to "fit
#: with margin": the rest is the encoder read, the motor write, the
#: application and the interrupt latencies.
MARGIN = 0.5


@dataclass(frozen=True)
class PilReport:
    """Size, cost and agreement with the host of one target and build.

    Attributes
    ----------
    target, build, description : str
        ``"cortex-m4f"``/``"atmega328p"``, ``"float"``/``"double"``, and the core and emulator.
    cflags : tuple of str
        The controller's compile flags.
    text_bytes, data_bytes, bss_bytes : int
        What the controller adds to the firmware (against the baseline), its
        library routines included; ``bss_bytes`` includes its state
        ``qube_ctrl_t`` (``state_bytes``), which the caller owns.
    stack_bytes : int
        The larger of ``stack_painted_bytes`` (the deepest a step went,
        measured) and ``stack_static_bytes`` (``-fstack-usage`` frames of the
        controller's own functions on its deepest call path).
    stack_library_calls : tuple of str
        Callees without a frame size (library routines, covered by painting).
    object_text_bytes : int
        ``.text`` of ``qube_controller.o`` alone.
    cycles_per_step : int
        Worst ``qube_ctrl_step`` over every sample run (``count_unit``).
    typical_per_step : int
        Median over the recorded run.
    count_unit : str
        ``"cycles"`` (exact) or ``"instructions"`` (exact count, a lower bound on cycles).
    clock_hz : int
    period_s : float
        The controller's sample time.
    worst_sample : tuple of float
        ``(theta, alpha, theta_ref)`` of the worst step.
    calibration_error : int
        Counted minus true nops of the harness's calibration (0: exact).
    open_loop_samples, open_loop_mismatches : int
        Hostile corpus and recorded run together.
    max_abs_diff_V : float
        Largest voltage difference to the host build, open and closed loop.
    closed_loop : qubegen.pil.verify.ClosedLoop or None
    probe : qubegen.pil.verify.OperationProbe or None
    double_uses : tuple of str or None
        Double-precision arithmetic in the Cortex-M4F object (None elsewhere).
    spec_sha256 : str
    seconds : float
        Wall time of the whole report.
    by_mode : dict
        Mode (``balance``, ``swing-up``, ``fault``, ``bad input``, ``out of
        window``) -> ``(worst count, (theta, alpha, theta_ref) of it, median
        count)`` over every sample run, open and closed loop.
    sequences : dict
        Open-loop sequence name -> ``qubegen.pil.verify.OpenLoop``.
    """

    target: str
    build: str
    description: str
    cflags: tuple
    text_bytes: int
    data_bytes: int
    bss_bytes: int
    state_bytes: int
    stack_bytes: int
    stack_painted_bytes: int
    stack_static_bytes: int
    stack_library_calls: tuple
    object_text_bytes: int
    cycles_per_step: int
    typical_per_step: int
    count_unit: str
    clock_hz: int
    period_s: float
    worst_sample: tuple
    calibration_error: int
    open_loop_samples: int
    open_loop_mismatches: int
    max_abs_diff_V: float
    closed_loop: object
    probe: object
    double_uses: tuple
    spec_sha256: str
    seconds: float
    by_mode: dict = None
    sequences: dict = None

    @property
    def period_share(self):
        """Share of one sample period the worst step takes at ``clock_hz`` (one cycle per count)."""
        return self.cycles_per_step / (self.clock_hz * self.period_s)

    @property
    def bit_exact(self):
        """True when every open-loop output and the closed loop equal the host's to the bit."""
        closed = self.closed_loop is None or self.closed_loop.bit_exact
        return self.open_loop_mismatches == 0 and closed

    @property
    def verdict(self):
        """``"bit-exact"``, ``"bounded"`` (the module docstring says when) or ``"DIFFERS"``."""
        if self.bit_exact:
            return "bit-exact"
        runs = (self.sequences or {}).values()
        flags_equal = all(run.flag_mismatches == 0 for run in runs)
        only_swinging = all(np.all(run.differing_status & FLAG_SWINGING) for run in runs)
        ieee = self.probe is None or self.probe.ieee_exact
        closed = self.closed_loop
        caught = closed is None or closed.bit_exact or (
            closed.catch_time_s is not None and None not in closed.catch_time_s)
        return "bounded" if flags_equal and only_swinging and ieee and caught else "DIFFERS"

    @property
    def fits(self):
        """True when the worst step of every mode takes at most :data:`MARGIN` of the period."""
        return self.period_share <= MARGIN

    def period_share_of(self, count):
        """Share of one sample period ``count`` cycles take at ``clock_hz``."""
        return count / (self.clock_hz * self.period_s)

    def to_json(self):
        """The ``--json`` dict: ``target``, ``build``, ``text_bytes``, ``data_bytes``,
        ``bss_bytes``, ``stack_bytes``, ``cycles_per_step``, ``max_abs_diff_V``, then the rest."""
        closed = self.closed_loop
        return {
            "target": self.target, "build": self.build, "text_bytes": self.text_bytes,
            "data_bytes": self.data_bytes, "bss_bytes": self.bss_bytes,
            "stack_bytes": self.stack_bytes, "cycles_per_step": self.cycles_per_step,
            "max_abs_diff_V": self.max_abs_diff_V,
            "flash_bytes": self.text_bytes + self.data_bytes,
            "ram_bytes": self.data_bytes + self.bss_bytes + self.stack_bytes,
            "state_bytes": self.state_bytes, "stack_painted_bytes": self.stack_painted_bytes,
            "stack_static_bytes": self.stack_static_bytes,
            "object_text_bytes": self.object_text_bytes, "count_unit": self.count_unit,
            "typical_per_step": self.typical_per_step, "clock_hz": self.clock_hz,
            "period_share": self.period_share, "worst_sample": list(self.worst_sample),
            "calibration_error": self.calibration_error, "bit_exact": self.bit_exact,
            "open_loop_samples": self.open_loop_samples,
            "open_loop_mismatches": self.open_loop_mismatches,
            "closed_loop_s": None if closed is None else closed.duration_s,
            "closed_loop_bit_exact": None if closed is None else closed.bit_exact,
            "closed_loop_max_angle_diff_rad": None if closed is None else closed.max_angle_diff_rad,
            "closed_loop_wall_s": None if closed is None else closed.seconds,
            "operation_probe": None if self.probe is None else {
                "pairs": self.probe.pairs, "mismatches": dict(self.probe.mismatches)},
            "double_precision_uses": None if self.double_uses is None else list(self.double_uses),
            "cflags": list(self.cflags), "spec_sha256": self.spec_sha256,
            "wall_s": self.seconds, **self._json_additions()}

    def _json_additions(self):
        """The keys added with the whole controller: per-mode cost, sequences, verdict."""
        closed, probe, by_mode = self.closed_loop, self.probe, self.by_mode or {}
        return {
            "verdict": self.verdict,
            "cycles_per_step_by_mode": {m: c for m, (c, _, _) in by_mode.items()},
            "period_share_by_mode": {m: self.period_share_of(c)
                                     for m, (c, _, _) in by_mode.items()},
            "typical_per_step_by_mode": {m: t for m, (_, _, t) in by_mode.items()},
            "worst_sample_by_mode": {m: list(x) for m, (_, x, _) in by_mode.items()},
            "fits_1khz_with_margin": self.fits,
            "open_loop_sequences": {name: {
                "samples": run.samples, "mismatches": run.mismatches,
                "voltage_mismatches": run.voltage_mismatches,
                "flag_mismatches": run.flag_mismatches, "max_abs_diff_V": run.max_abs_diff_V,
                "faults": sorted({int(f) for f in run.fault if f})}
                for name, run in (self.sequences or {}).items()},
            "closed_loop_start": None if closed is None else closed.start,
            "closed_loop_flags_equal": None if closed is None else closed.flags_equal,
            "closed_loop_voltage_mismatches": None if closed is None
            else closed.voltage_mismatches,
            "closed_loop_max_diff_V": None if closed is None else closed.max_diff_V,
            "closed_loop_catch_time_s": None if closed is None else list(closed.catch_time_s),
            "libm_mismatches": None if probe is None else probe.libm_mismatches,
            "libm_max_ulps": None if probe is None else probe.libm_max_ulps,
        }

    def to_text(self):
        """Lines with units: size, stack, the worst step and its share of the period, agreement."""
        ms = self.period_s * 1e3
        share = f"{100 * self.period_share:.2f} % of {ms:g} ms at {self.clock_hz / 1e6:g} MHz"
        if self.target == "cortex-m4f":
            share += (f", {100 * self.cycles_per_step / (FAST_M4_HZ * self.period_s):.2f} % "
                      f"at {FAST_M4_HZ / 1e6:g} MHz (one cycle per instruction)")
        theta, alpha, ref = self.worst_sample
        lines = [
            f"{self.target} {self.build}: {self.description}",
            f"  flags: {' '.join(self.cflags)}",
            f"  flash {self.text_bytes + self.data_bytes} B (.text {self.text_bytes} + .data "
            f"{self.data_bytes}; qube_controller.o alone .text {self.object_text_bytes}), RAM "
            f"{self.data_bytes + self.bss_bytes + self.stack_bytes} B (.data {self.data_bytes} "
            f"+ .bss {self.bss_bytes}, of it qube_ctrl_t {self.state_bytes}, + stack "
            f"{self.stack_bytes})",
            f"  stack {self.stack_bytes} B: painted {self.stack_painted_bytes} B, -fstack-usage "
            f"{self.stack_static_bytes} B + " + (", ".join(self.stack_library_calls) or "none"),
            f"  worst-case step {self.cycles_per_step} {self.count_unit} ({share}); "
            f"typical {self.typical_per_step}; worst at theta={theta:.9g}, alpha={alpha:.9g}, "
            f"theta_ref={ref:.9g} rad; counter calibration error {self.calibration_error}",
            f"  open loop: {self.open_loop_samples} samples, {self.open_loop_mismatches} differ "
            f"from the host {self.build} build; max |u - u_host| = {self.max_abs_diff_V:.3g} V",
        ]
        if self.by_mode:
            lines.append("  worst step per mode: " + "; ".join(
                f"{mode} {count} ({100 * self.period_share_of(count):.2f} %, median {median})"
                for mode, (count, _, median) in self.by_mode.items()))
        over = [mode for mode, (count, _, _) in (self.by_mode or {}).items()
                if self.period_share_of(count) > MARGIN]
        lines.append(f"  a {1 / self.period_s:g} Hz loop at {self.clock_hz / 1e6:g} MHz: " + (
            f"fits with margin (worst step {100 * self.period_share:.1f} % of the period, "
            f"at most {100 * MARGIN:g} %)" if self.fits else
            f"does NOT fit with margin: the worst {', '.join(over) or 'step'} step takes "
            f"{100 * self.period_share:.1f} % of the period (at most {100 * MARGIN:g} % "
            f"leaves room for the rest of the firmware)"))
        for name, run in (self.sequences or {}).items():
            faults = sorted({int(f) for f in run.fault if f})
            lines.append(f"    {name}: {run.samples} samples, {run.voltage_mismatches} voltages "
                         f"and {run.flag_mismatches} status/fault differ, max |du| "
                         f"{run.max_abs_diff_V:.3g} V" + (f", faults {faults}" if faults else ""))
        if self.closed_loop is not None:
            lines.append(closed_text(self.closed_loop))
        if self.probe is not None:
            lines.append(probe_text(self.probe))
        if self.double_uses is not None:
            lines.append("  double-precision arithmetic in the object: "
                         + (f"{len(self.double_uses)} uses, e.g. {self.double_uses[:3]}"
                            if self.double_uses else "none"))
        lines.append(f"  verdict: {self.verdict}")
        return "\n".join(lines)


def pil_report(target, real, spec=None, plant=None, closed_loop_s=10.0, recorded_s=10.0,
               probe_pairs=4000, build_dir=None, seed=0):
    """Build, run and measure the controller of ``spec`` on ``target`` in precision ``real``.

    Parameters
    ----------
    target : {"cortex-m4f", "atmega328p"}
    real : {"float", "double"}
        ``"double"`` only on the Cortex-M4F.
    spec : ControllerSpec, optional
        Default: the design ``generated/`` holds (:func:`qubegen.pil.corpus.default_loop`).
    plant : casadi.Function, optional
        The plant of the recorded run and the closed loop (default: that of
        the default parameter set).
    closed_loop_s : float
        Length of the closed loop, s (0: none).
    recorded_s : float
        Length of the recorded host run fed in open loop, s.
    probe_pairs : int
        Operand pairs of the arithmetic probe (0: none).
    build_dir : str or os.PathLike, optional
    seed : int
        Noise and fuzz seed.

    Returns
    -------
    PilReport

    Raises
    ------
    PilError
        If the tools are missing (with the install command), a build or
        run fails, or the target's counter does not calibrate.
    """
    # Long because it is the report's recipe, step after step, in one place.
    start = time.perf_counter()
    target = require_tools(check_build(target, real))
    default_plant, default_spec = default_loop()
    spec = default_spec if spec is None else spec
    plant = default_plant if plant is None else plant
    firmware = build_firmware(spec, target, real, build_dir)
    host = CController(spec, real, build_dir)
    sequences = {"hostile": [hostile_samples(spec, seed)],
                 "recorded": [recorded_run(plant, spec, recorded_s, seed)[0]]}
    if spec.supervisor is not None:
        sequences.update((name, segments) for name, (segments, _) in
                         swingup_sequences(plant, spec, seed, recorded_s).items())
    with Session(firmware, build_dir) as session:
        greeting = session.greeting
        if greeting.sha256 != spec_sha256(spec):
            raise PilError(f"{firmware.elf}: runs spec {greeting.sha256}, not {spec_sha256(spec)}")
        named = {name: open_loop(session, host, segments) for name, segments in sequences.items()}
        closed = None
        if closed_loop_s:
            closed = closed_loop(session, plant, spec, closed_loop_s, seed, build_dir)
    runs = list(named.values())
    error = calibration_error(target, greeting, CALIBRATION_NOPS)
    if error != 0:
        raise PilError(f"{target.name}: the step counter miscounts {CALIBRATION_NOPS} nops "
                       f"by {error}: its cycle figures would be wrong")
    probe = probe_operations(spec, target, real, None, build_dir) if probe_pairs else None
    full, base = section_sizes(target, firmware.elf), section_sizes(target, firmware.baseline_elf)
    state = symbol_size(target, firmware.elf, "pil_ctrl")
    static, library = static_stack_bound(stack_usage(firmware.stack_usage),
                                         call_graph(target, firmware.controller_object))
    counts = np.concatenate([run.counts for run in runs] + ([closed.counts] if closed else []))
    status = np.concatenate([run.status for run in runs] + ([closed.status] if closed else []))
    worst = int(np.argmax(counts))
    samples = np.vstack([s for segments in sequences.values() for s in segments]
                        + ([closed.samples] if closed else []))
    by_mode = {mode: (count, tuple(float(v) for v in samples[i]), median)
               for mode, (count, i, median) in worst_by_mode(counts, status).items()}
    painted = int(max(run.stack.max() for run in runs))
    diffs = [run.max_abs_diff_V for run in runs] + ([closed.max_diff_V] if closed else [])
    double_uses = None
    if target.name == "cortex-m4f":
        double_uses = tuple(double_precision_uses(target, firmware.controller_object))
    return PilReport(
        target=target.name, build=real, description=target.description, cflags=firmware.cflags,
        text_bytes=full["text"] - base["text"], data_bytes=full["data"] - base["data"],
        bss_bytes=full["bss"] - base["bss"] + state, state_bytes=state,
        stack_bytes=max(painted, static), stack_painted_bytes=painted,
        stack_static_bytes=static, stack_library_calls=tuple(library),
        object_text_bytes=section_sizes(target, firmware.controller_object)["text"],
        cycles_per_step=int(counts[worst]),
        typical_per_step=int(np.median(named["recorded"].counts)),
        count_unit=target.count_unit, clock_hz=target.clock_hz, period_s=spec.Ts,
        worst_sample=tuple(float(v) for v in samples[worst]), calibration_error=error,
        open_loop_samples=sum(run.samples for run in runs),
        open_loop_mismatches=sum(run.mismatches for run in runs),
        max_abs_diff_V=float(max(diffs)), closed_loop=closed, probe=probe,
        double_uses=double_uses, spec_sha256=spec_sha256(spec),
        seconds=time.perf_counter() - start, by_mode=by_mode, sequences=named)
