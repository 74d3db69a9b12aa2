"""The PIL reports as text: the table of :func:`table_text` and the lines of one report.

The table (``make pil``, ``benchmarks/bench_pil.py``) has one row per target
and build: flash (``.text + .data``), RAM (``.data + .bss`` with the
controller's state, + the stack), the worst ``qube_ctrl_step`` in each
mode (balance, swing-up, fault; cycles on the ATmega328P, instructions on
the Cortex-M4F), the worst step's share of the 1 ms period at the target's
clock (16 MHz on the ATmega328P; the AN386's 25 MHz at one cycle per
instruction on the Cortex-M4F), the largest voltage difference against
the host build and the verdict.
"""

#: The modes of the table's columns (the others are in each report's text).
TABLE_MODES = ("balance", "swing-up", "fault")


def table_text(reports):
    """The reports side by side: flash, RAM, worst step per mode, share of 1 ms, max |du|."""
    header = (f"{'target':<11} {'build':<6} {'flash B':>7} {'RAM B':>6} {'stack B':>7} "
              + " ".join(f"{mode:>8}" for mode in TABLE_MODES)
              + f" {'unit':<12} {'of 1 ms':>7} {'max |du| V':>10}  verdict")
    rows = [header, "-" * len(header)]
    for r in reports:
        by_mode = r.by_mode or {}
        cells = " ".join(f"{by_mode[m][0] if m in by_mode else '-':>8}" for m in TABLE_MODES)
        rows.append(f"{r.target:<11} {r.build:<6} {r.text_bytes + r.data_bytes:>7} "
                    f"{r.data_bytes + r.bss_bytes + r.stack_bytes:>6} {r.stack_bytes:>7} "
                    f"{cells} {r.count_unit:<12} {100 * r.period_share:>6.2f}% "
                    f"{r.max_abs_diff_V:>10.3g}  {r.verdict}")
    return "\n".join(rows)


def closed_text(c):
    """The closed loop's line of :meth:`qubegen.pil.report.PilReport.to_text`."""
    text = (f"  closed loop from {c.start}: {c.duration_s:g} s, one sample per exchange "
            f"({c.seconds:.1f} s wall): ")
    if c.bit_exact:
        return text + "bit-exact with the host build (states, voltages, status, faults)"
    catch = ", ".join("never" if t is None else f"{t:.3f} s" for t in (c.catch_time_s or ()))
    return text + (f"{c.voltage_mismatches} voltages differ, the first at "
                   f"{c.first_difference_s:g} s; max |du| {c.max_diff_V:.3g} V, max angle "
                   f"difference {c.max_angle_diff_rad:.3g} rad; status and faults "
                   f"{'equal' if c.flags_equal else 'differ'}; caught at {catch} "
                   f"(target, host)")


def probe_text(probe):
    """The arithmetic probe's line of :meth:`qubegen.pil.report.PilReport.to_text`."""
    bad = {k: v for k, v in probe.mismatches.items() if v}
    verdict = (f"DIFFER from IEEE 754: {bad} (first {probe.first})" if bad
               else "equal IEEE 754 (NumPy) to the bit")
    text = (f"  arithmetic probe: {probe.pairs} operand pairs, + - * fmod and comparisons "
            f"{verdict}")
    if probe.libm_mismatches is not None:
        text += "; libm against the host's: " + ", ".join(
            f"{name} differs on {probe.libm_mismatches[name]} (at most "
            f"{probe.libm_max_ulps[name]} ulp for |a| <= {probe.angle_bound:g})"
            for name in probe.libm_mismatches)
    return text
