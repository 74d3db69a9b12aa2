"""``report.md``, the summary table and the JSON of ``qubegen all``.

The report is about the user's pendulum and design; the paper's own numbers
are in a last section of their own, which says that it is about the paper,
not about the user's parameters. Every number carries its unit. A failed
requirement comes with its advice (:mod:`qubegen.tune.advice` for weights,
:mod:`qubegen.sim.advice` for poles): a change that was simulated and
passed, or why none was found. The robustness section
(:mod:`qubegen.robust.brief`) has the margins, the sensitivity of K, the
loop-gain and disk-margin figures and a short Monte Carlo with its
histograms.
"""
import math

from qubegen.design.placement import format_complex
from qubegen.fileio import write_text
from qubegen.model.params import PARAMETER_TABLE

#: The unit of each step metric, as printed.
METRIC_UNITS = {"rise_time": "s", "settling_time": "s", "overshoot_percent": "%",
                "steady_state_error": "rad", "max_voltage": "V",
                "max_alpha_deviation_deg": "deg", "undefined_because": ""}
#: The unit of each requirement's value and limit.
REQUIREMENT_UNITS = {"voltage": "V", "pendulum_deviation": "deg", "no_overshoot": "%",
                     "settled": "s"}


def _fmt(x, digits=4):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.{digits}g}"


def _matrix(M):
    return "\n".join("    " + "  ".join(f"{v:11.5g}" for v in row) for row in M)


def _poles(values, digits=4):
    return ", ".join(format_complex(complex(round(z.real, digits), round(z.imag, digits)))
                     for z in values)


def requirement_text(name, check):
    """``voltage PASS (value 5.9 V, limit 15 V, margin 9.1 V)``, with the saturation count."""
    unit = REQUIREMENT_UNITS.get(name, "")
    text = (f"{name} {'PASS' if check['pass'] else 'FAIL'} (value {_fmt(check['value'])} {unit}, "
            f"limit {_fmt(check['limit'])} {unit}, margin {_fmt(check['margin'])} {unit}")
    if check.get("saturated_samples"):
        text += f", clipped at +-15 V on {check['saturated_samples']} samples"
    if check.get("because"):
        text += f"; {check['because']}"
    return text + ")"


def requirement_lines(result):
    """One line per failed requirement: which, by how much; then the advice per design."""
    lines = []
    for label, (_, _, reqs) in result.runs.items():
        failed = [requirement_text(n, c) for n, c in reqs.items() if not c["pass"]]
        lines += [f"{label}: {text}" for text in failed]
        if failed and label in result.advice:
            lines.append(f"{label}: advice: {result.advice[label].text}")
    return lines


def _run_text(metrics, reqs):
    verdict = "PASS" if all(c["pass"] for c in reqs.values()) else "FAIL"
    if metrics.undefined_because:
        return (f"{metrics.undefined_because}; |V| {_fmt(metrics.max_voltage)} V, "
                f"|alpha-pi| {_fmt(metrics.max_alpha_deviation_deg)} deg: {verdict}")
    return (f"t_r {_fmt(metrics.rise_time)} s, t_s {_fmt(metrics.settling_time)} s, overshoot "
            f"{_fmt(metrics.overshoot_percent, 2)} %, |V| {_fmt(metrics.max_voltage)} V, "
            f"|alpha-pi| {_fmt(metrics.max_alpha_deviation_deg)} deg: {verdict}")


def _swingup_text(catch):
    caught = (f"caught at {catch.catch_time:.3g} s" if math.isfinite(catch.catch_time)
              else "never caught")
    return (f"{caught}, {_fmt(catch.final_deviation_deg, 2)} deg from upright at the end, "
            f"|V| <= {_fmt(catch.max_voltage)} V, |theta| <= {_fmt(catch.max_abs_theta)} rad"
            + ("" if math.isnan(catch.fault_time) else f", fault at {catch.fault_time:.3g} s")
            + (": PASS" if catch.success else f": FAIL ({'; '.join(catch.failures())})"))


def _swingup_lines(result):
    if not result.swingup:
        return []
    advice = [f"Advice: {result.swingup_advice}.", ""] if result.swingup_advice else []
    return ["", "## Swing-up from hanging (the whole controller, noise and quantization on)", "",
            _swingup_text(result.swingup[1]) + ".", ""] + advice + [
            "![theta, alpha, V and the mode against time](swingup.png)", "",
            "![the pendulum from hanging to balanced (orange: swinging, green: balancing, "
            "red: fault)](swingup.gif)"]


def _margin_rows(m, ks):
    lower, upper = m.gain_margin
    disk = m.disk
    return ["| margin | value |", "|---|---|",
            f"| gain margin (factor on the loop gain) | {_fmt(lower)} .. {_fmt(upper)} |",
            f"| phase margin | {_fmt(m.phase_margin_deg)} deg at "
            f"{_fmt(m.crossover_frequency)} rad/s |",
            f"| delay margin | {_fmt(m.delay_margin_s * 1e3)} ms "
            f"({_fmt(m.delay_margin_samples)} samples of extra delay"
            + (f"; {_fmt(m.delay_margin_exact_s * 1e3)} ms as a continuous delay) |"
               if math.isfinite(m.delay_margin_exact_s) else ") |"),
            f"| disk margin | alpha {_fmt(disk.alpha)}: gain {_fmt(disk.gain_range[0])} .. "
            f"{_fmt(disk.gain_range[1])} and phase +-{_fmt(disk.phase_deg)} deg together |",
            f"| every gain of K{' and K_i' if len(ks.intervals) > 4 else ''} off by up to "
            f"(any combination) | {100 * ks.radius_inf:.3g} % |"]


def _monte_carlo_lines(mc):
    by_name = {s.name: s for s in mc.summaries}
    lines = ["", f"Monte Carlo: {mc.runs} pendulums, every parameter but g off by up to "
             f"+-{100 * mc.spread:g} %, 10 s each with noise and quantization, in the C batch "
             f"(seed {mc.seed}): {100 * mc.success_rate:.1f} % meet every requirement, "
             f"{100 * mc.balanced_rate:.1f} % stay in the window.", "",
             "| metric | median | p5 | p95 | worst |", "|---|---|---|---|---|"]
    for name in ("settling_time", "overshoot_percent", "max_voltage", "max_alpha_deviation_deg"):
        s = by_name[name]
        label = s.label.replace("|", "\\|")  # a bar would end the table's cell
        lines.append(f"| {label} ({s.unit}) | {_fmt(s.median)} | {_fmt(s.p5)} | "
                     f"{_fmt(s.p95)} | {_fmt(s.worst)} |")
    return lines


def _robustness_lines(result):
    brief = result.robustness
    if brief is None:
        return []
    lines = ["", f"## Robustness of {result.primary} (the sampled-data loop, broken at the "
             "plant input)", ""] + _margin_rows(brief.margins, brief.k_sensitivity)
    lines += ["", "K's sensitivity, each entry, and the margins in full: `qubegen robustness` "
              "with the same design flags."]
    if brief.monte_carlo is not None:
        lines += _monte_carlo_lines(brief.monte_carlo)
    captions = {"loop_gain.png": "Nyquist plot and loop gain, margins marked",
                "disk_margin.png": "disk margin against frequency, and the tolerated factors",
                "montecarlo.png": "Monte Carlo histograms"}
    lines += [""] + [f"![{captions[name]}]({name})" for name in brief.figures]
    if brief.note:
        lines += ["", f"{brief.note[0].upper()}{brief.note[1:]}."]
    return lines


def summary_table(result):
    """The short table ``qubegen all`` prints at the end."""
    rows = [("parameter set", f"{result.params.name} ({result.params.source})"),
            ("variant", result.variant), ("design", result.primary)]
    if result.model is not None:
        rows.append(("open-loop poles", _poles(result.model.eigenvalues) + " (1/s)"))
    for label, spec in result.specs.items():
        rows.append((f"K ({label})", "[" + ", ".join(f"{k:.5g}" for k in spec.K) + "]"))
    for label, (_, m, reqs) in result.runs.items():
        rows.append((f"closed loop ({label})", _run_text(m, reqs)))
    if result.swingup:
        catch = result.swingup[1]
        rows.append(("swing-up from hanging", _swingup_text(catch)))
    for real, diff in result.verification.items():
        rows.append((f"C {real} vs Python", f"max angle difference {diff:.3g} rad in closed loop"
                     + (" (quantization off)" if real == "float" else "")))
    if result.paper is not None:
        rows.append(("the paper's numbers", result.paper.summary))
    rows.append(("total time", f"{sum(s.seconds for s in result.stages):.1f} s"))
    rows.append(("result", "OK" if result.ok else "FAILED"))
    width = max(len(k) for k, _ in rows)
    lines = [f"{k:<{width}}  {v}" for k, v in rows]
    lines += requirement_lines(result)
    lines += [f"stage {s.name} {s.status}: {s.note}" for s in result.stages
              if s.status in ("ERROR", "skipped")]
    return "\n".join(lines)


def _parameter_lines(params):
    lines = ["", "## Parameters", "", f"From `{params.source}`.", "",
             "| name | value | unit | meaning |", "|---|---|---|---|"]
    values = params.as_dict()
    lines += [f"| {info.name} | {values[info.name]!r} | {info.unit} | {info.doc} |"
              for info in PARAMETER_TABLE]
    return lines


def _model_lines(result):
    lines = []
    if result.model is not None:
        m = result.model
        lines += ["", "## Linear model at upright", "", "```", "A =", _matrix(m.A), "B =",
                  _matrix(m.B), "```", "", f"Open-loop poles (1/s): {_poles(m.eigenvalues, 5)}"]
    if result.analysis is not None:
        a = result.analysis
        lines += ["", "## Analysis", "", f"- controllability rank {a['ctrb_rank']}, observability "
                  f"rank {a['obsv_rank']}, minimal: {a['minimal']}"]
        for tf in a["transfer_functions"]:
            lines.append(f"- G_{tf['output']}(s): num {[round(c, 6) for c in tf['num']]}, "
                         f"den {[round(c, 6) for c in tf['den']]}")
        sm = a["smith_mcmillan"]
        lines.append(f"- Smith-McMillan pole polynomial "
                     f"{[round(c, 6) for c in sm['pole_polynomial']]}, "
                     f"zero polynomial {sm['zero_polynomial']}")
    return lines


def _design_lines(result):
    if not result.specs:
        return []
    lines = ["", "## Designs", "", "u = -K (x - x_r); K in V/rad and V s/rad.", "",
             "| design | K | closed-loop poles (1/s) |", "|---|---|---|"]
    for label, spec in result.specs.items():
        d = result.designs.get(label)
        poles = _poles(d.closed_loop_poles) if d is not None else "-"
        lines.append(f"| {label} | {', '.join(f'{k:.6g}' for k in spec.K)} | {poles} |")
    return lines


def _run_lines(result):
    if not result.runs:
        return []
    lines = ["", "## Closed loop (nonlinear plant, noise and quantization on, step pi/2 rad "
             "at 1 s)", "",
             "| design | rise (s) | settling (s) | overshoot (%) | ss error (rad) | max V (V) | "
             "max alpha dev (deg) | requirements |", "|---|---|---|---|---|---|---|---|"]
    for label, (_, m, reqs) in result.runs.items():
        verdict = ", ".join(requirement_text(n, c).replace(" FAIL ", " **FAIL** ")
                            for n, c in reqs.items())
        lines.append(f"| {label} | {_fmt(m.rise_time)} | {_fmt(m.settling_time)} | "
                     f"{_fmt(m.overshoot_percent)} | {_fmt(m.steady_state_error)} | "
                     f"{_fmt(m.max_voltage)} | {_fmt(m.max_alpha_deviation_deg)} | {verdict} |")
    lines += ["", "The paper's requirements (Section 5): |V| <= 15 V and never clipped, "
              "|alpha - pi| <= 20 deg, no overshoot (<= 2 %, the settling band), settled "
              "within the run."]
    lines += [f"- {line}" for line in requirement_lines(result)]
    return lines


def _c_lines(result):
    if not result.c_files:
        return ["", "## C controller", "", "No controller was written: the design did not "
                "run to a stable gain (see Stages)."]
    lines = ["", "## C controller", "", "Files: " + ", ".join(f"`{f}`" for f in result.c_files)]
    if result.verification:
        lines += ["", "| build | max closed-loop difference from the Python reference (rad) |",
                  "|---|---|"]
        lines += [f"| {real} | {diff:.3g} |" for real, diff in result.verification.items()]
        lines += ["", "The float build is compared with quantization off: with it, a 1e-5 V "
                  "rounding difference eventually moves one reading across an encoder count "
                  "(3.1e-3 rad)."]
    return lines


def _paper_lines(result):
    if result.paper is None:
        return []
    from qubegen.paper.tables import report_markdown as paper_markdown
    from qubegen.paper.section51 import section51_table
    return ["", "## About the paper, not your pendulum: its printed numbers recomputed", "",
            "This section checks the reference paper (Räsänen & Pyrhönen) against qubegen on "
            "the paper's own parameters, whatever parameter set this report is about.", "",
            paper_markdown(result.paper),
            "### Section 5.1 with the printed gain (32), noise and quantization on", "",
            section51_table(result.section51), ""]


def report_markdown(result):
    """The text of ``report.md``."""
    p = result.params
    lines = [f"# qubegen report: `{p.name}`, variant `{result.variant}`, "
             f"design `{result.primary}`: {'OK' if result.ok else 'FAILED'}", "",
             "Sign convention: u = -K (x - x_r), x = [theta, alpha - pi, theta_dot, alpha_dot] "
             "(rad, rad/s), u = V_m (V).", "", "## Stages", "",
             "| stage | time (s) | status | note |", "|---|---|---|---|"]
    lines += [f"| {s.name} | {s.seconds:.2f} | {s.status if s.ok else f'**{s.status}**'} | "
              f"{s.note} |" for s in result.stages]
    lines += _parameter_lines(p) + _model_lines(result) + _design_lines(result)
    lines += _run_lines(result) + _robustness_lines(result) + _swingup_lines(result)
    lines += _c_lines(result) + _paper_lines(result)
    lines += ["", f"Derivation check: {result.derive_check}", ""]
    return "\n".join(lines)


def result_json(result):
    """The JSON object of ``qubegen all --json``."""
    return {
        "ok": result.ok, "params": {"name": result.params.name, "source": result.params.source},
        "variant": result.variant, "design": result.primary,
        "stages": [{"name": s.name, "status": s.status, "seconds": s.seconds, "note": s.note}
                   for s in result.stages],
        "K": {label: list(spec.K) for label, spec in result.specs.items()},
        "runs": {label: {"metrics": m.to_dict(), "requirements": reqs}
                 for label, (_, m, reqs) in result.runs.items()},
        "advice": {label: {"text": a.text, "flags": a.request.flags() if a.request else None}
                   for label, a in result.advice.items()},
        "robustness": _robustness_json(result.robustness),
        "swingup": ({**result.swingup[1].to_dict(), "advice": result.swingup_advice or None}
                    if result.swingup else None),
        "verification": result.verification,
        "paper": result.paper.summary if result.paper is not None else None,
        "files": [str(f) for f in result.files],
        "removed": [str(f) for f in result.removed],
    }


def _robustness_json(brief):
    if brief is None:
        return None
    out = {"margins": brief.margins.to_json(), "k_sensitivity": brief.k_sensitivity.to_json()}
    if brief.monte_carlo is not None:
        mc = brief.monte_carlo.to_json()
        out["monte_carlo"] = {k: mc[k] for k in ("runs", "spread", "seed", "success_rate",
                                                 "balanced_rate", "metrics")}
    return out


def write_report(result):
    """Write ``report.md`` into the result's folder; returns its path."""
    path = write_text(result.out_dir / "report.md", report_markdown(result))
    result.files.append(path)
    return path
