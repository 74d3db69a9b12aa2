"""Figures of the robustness analysis and the Monte Carlo, as PNG with deterministic bytes.

As :mod:`qubegen.report.figures`: matplotlib (the ``plot`` extra) is imported
only when a figure is drawn, on the Agg canvas directly (no pyplot, no global
state), and saved without the ``Software`` key through
:func:`qubegen.fileio.atomic_writer`, so the same input gives the same bytes.

* :func:`plot_loop`: the Nyquist plot of ``L(e^{j omega Ts})`` with -1, the
  unit circle, the gain-margin crossings, the phase margin at the crossover
  and the critical disk of the disk margin; beside it ``|L|`` and its phase;
* :func:`plot_disk_margin`: the disk-based gain and phase margins at each
  frequency (as MATLAB's ``diskmarginplot``) and the disk of factors ``F``
  the loop tolerates, with the classical gain margins on the real axis;
* :func:`plot_monte_carlo`: one histogram per metric with its median and
  5/95 % percentiles; :func:`plot_monte_carlo_hanging` those of the runs
  from hanging (catch time, peak voltage and arm angle, final deviation).
"""
import math
from pathlib import Path

import numpy as np

from qubegen.errors import QubegenError
from qubegen.png import figure_class, save_png
from qubegen.robust.margins import frequency_grid



def _frequencies(loop):
    """Normalised frequencies (no 0, where L is infinite) and the same in rad/s."""
    theta = frequency_grid()[1:]
    return theta, theta / loop.Ts


def _nyquist(ax, loop, margins):
    theta, _ = _frequencies(loop)
    L = loop.loop_gain(theta)
    ax.plot(L.real, L.imag, color="C0", label=r"$L(e^{j\omega T_s})$, $\omega > 0$")
    ax.plot(L.real, -L.imag, color="C0", linewidth=0.6, linestyle="--",
            label=r"$\omega < 0$")
    circle = np.exp(1j * np.linspace(0.0, 2.0 * math.pi, 361))
    ax.plot(circle.real, circle.imag, color="0.6", linewidth=0.8, linestyle=":")
    g_min, g_max = margins.disk.gain_range
    # the factors F of the disk move -1 to -1/F: a disk through -1/g_min and -1/g_max
    left, right = -1.0 / g_min, (-1.0 / g_max if math.isfinite(g_max) else 0.0)
    disk = 0.5 * (left + right) + 0.5 * (right - left) * circle
    ax.fill(disk.real, disk.imag, color="C3", alpha=0.15,
            label=rf"critical disk ($\alpha$ = {margins.disk.alpha:.3g})")
    ax.plot([-1.0], [0.0], "k+", markersize=10, label="-1")
    for g, w in zip(margins.gain_margin, margins.gain_margin_frequencies):
        if math.isfinite(g) and g > 0.0:
            ax.plot([-1.0 / g], [0.0], "o", color="C1", markersize=5)
            ax.annotate(f"GM x{g:.3g}\n{w:.3g} rad/s", (-1.0 / g, 0.0), fontsize="x-small",
                        xytext=(4, 6), textcoords="offset points")
    if math.isfinite(margins.phase_margin_deg):
        Lc = loop.loop_gain(np.array([margins.crossover_frequency * loop.Ts]))[0]
        ax.plot([0.0, Lc.real], [0.0, Lc.imag], color="C2", linewidth=1.0)
        ax.plot([Lc.real], [Lc.imag], "s", color="C2", markersize=5,
                label=f"PM {margins.phase_margin_deg:.3g} deg at "
                      f"{margins.crossover_frequency:.3g} rad/s")
    lower = margins.gain_margin[0]
    # wide enough to show the lower gain margin's crossing at -1/g_lower
    left = min(-3.0, -1.25 / lower) if lower > 0.0 else -3.0
    ax.set_xlim(left, 1.0)
    ax.set_ylim(-0.5 * (1.0 - left), 0.5 * (1.0 - left))
    ax.set_aspect("equal")
    ax.set_xlabel(r"Re $L$")
    ax.set_ylabel(r"Im $L$")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower left", fontsize="x-small")


def _bode(ax_mag, ax_phase, loop, margins):
    theta, omega = _frequencies(loop)
    L = loop.loop_gain(theta)
    ax_mag.semilogx(omega, 20.0 * np.log10(np.abs(L)), color="C0")
    ax_mag.axhline(0.0, color="0.5", linewidth=0.8)
    ax_mag.set_ylabel(r"$|L|$ (dB)")
    ax_phase.semilogx(omega, np.degrees(np.unwrap(np.angle(L))), color="C0")
    for level in (-180.0, 180.0):
        ax_phase.axhline(level, color="0.5", linewidth=0.8, linestyle=":")
    for w in margins.gain_margin_frequencies:
        if math.isfinite(w) and w > 0.0:
            for ax in (ax_mag, ax_phase):
                ax.axvline(w, color="C1", linewidth=0.8, linestyle="--")
    if math.isfinite(margins.crossover_frequency):
        for ax in (ax_mag, ax_phase):
            ax.axvline(margins.crossover_frequency, color="C2", linewidth=0.8, linestyle="--")
    ax_phase.set_ylabel(r"arg $L$ (deg)")
    ax_phase.set_xlabel(r"$\omega$ (rad/s), up to $\pi / T_s$")
    for ax in (ax_mag, ax_phase):
        ax.grid(True, which="both", alpha=0.3)


def plot_loop(loop, margins, path, title=""):
    """Write the Nyquist and loop-gain figure of a loop with its margins marked.

    Parameters
    ----------
    loop : qubegen.robust.loop.SampledLoop
    margins : qubegen.robust.margins.Margins
        Of ``loop`` (:func:`qubegen.robust.margins.loop_margins`).
    path : str or os.PathLike
        The PNG file.
    title : str
        A second title line (which design).

    Returns
    -------
    pathlib.Path
    """
    Figure = figure_class()
    fig = Figure(figsize=(10.0, 5.0), layout="constrained")
    axes = fig.subplot_mosaic([["nyquist", "mag"], ["nyquist", "phase"]],
                              width_ratios=[1.1, 1.0])
    _nyquist(axes["nyquist"], loop, margins)
    _bode(axes["mag"], axes["phase"], loop, margins)
    fig.suptitle("Loop broken at the plant input: gain, phase and disk margins"
                 + (f"\n{title}" if title else ""))
    return save_png(fig, path)


def plot_disk_margin(loop, margins, path, title=""):
    """Write the disk-margin figure: margins against frequency and the disk of tolerated factors.

    Parameters
    ----------
    loop : qubegen.robust.loop.SampledLoop
    margins : qubegen.robust.margins.Margins
    path : str or os.PathLike
    title : str

    Returns
    -------
    pathlib.Path
    """
    Figure = figure_class()
    theta, omega = _frequencies(loop)
    alpha = 1.0 / np.abs(0.5 - loop.complementary(theta))
    with np.errstate(divide="ignore", invalid="ignore"):
        gain_db = np.where(alpha < 2.0, 20.0 * np.log10((1 + alpha / 2) / (1 - alpha / 2)),
                           np.inf)
    phase = np.degrees(2.0 * np.arctan(alpha / 2.0))
    fig = Figure(figsize=(10.0, 4.5), layout="constrained")
    ax_freq, ax_disk = fig.subplots(1, 2, width_ratios=[1.3, 1.0])
    ax_phase = ax_freq.twinx()
    ax_freq.semilogx(omega, np.minimum(gain_db, 60.0), color="C0", label="disk gain margin")
    ax_phase.semilogx(omega, phase, color="C1", label="disk phase margin")
    disk = margins.disk
    ax_freq.axvline(disk.frequency, color="C3", linestyle="--", linewidth=0.8,
                    label=rf"minimum at {disk.frequency:.3g} rad/s, $\alpha$ = {disk.alpha:.3g}")
    ax_freq.set_xlabel(r"$\omega$ (rad/s)")
    ax_freq.set_ylabel("disk gain margin (dB)", color="C0")
    ax_phase.set_ylabel("disk phase margin (deg)", color="C1")
    ax_freq.set_ylim(0.0, 60.0)
    ax_phase.set_ylim(0.0, 90.0)
    ax_freq.grid(True, which="both", alpha=0.3)
    handles = ax_freq.get_legend_handles_labels()
    more = ax_phase.get_legend_handles_labels()
    ax_freq.legend(handles[0] + more[0], handles[1] + more[1], fontsize="x-small",
                   loc="upper center")

    g_min, g_max = disk.gain_range
    circle = np.exp(1j * np.linspace(0.0, 2.0 * math.pi, 361))
    if math.isfinite(g_max):
        shape = 0.5 * (g_min + g_max) + 0.5 * (g_max - g_min) * circle
        ax_disk.fill(shape.real, shape.imag, color="C0", alpha=0.2,
                     label=f"tolerated F: gain {g_min:.3g} .. {g_max:.3g}, "
                           f"phase +-{disk.phase_deg:.3g} deg")
    ax_disk.plot(circle.real, circle.imag, color="0.6", linewidth=0.8, linestyle=":")
    ax_disk.plot([1.0], [0.0], "k+", markersize=10, label="nominal F = 1")
    lower, upper = margins.gain_margin
    shown_upper = min(upper, 3.0) if math.isfinite(upper) else 3.0
    ax_disk.plot([lower, shown_upper], [0.0, 0.0], color="C1", linewidth=3.0,
                 label=f"classical gain margins {lower:.3g} .. {upper:.3g}")
    for sign in (1.0, -1.0):
        angle = math.radians(sign * disk.phase_deg)
        ax_disk.plot([0.0, math.cos(angle)], [0.0, math.sin(angle)], color="C2", linewidth=0.8)
    ax_disk.set_xlim(-0.2, 3.0)
    ax_disk.set_ylim(-1.6, 1.6)
    ax_disk.set_aspect("equal")
    ax_disk.set_xlabel("Re F")
    ax_disk.set_ylabel("Im F")
    ax_disk.grid(True, alpha=0.3)
    ax_disk.legend(fontsize="x-small", loc="lower right")
    fig.suptitle("Disk margin (skew 0): gain and phase changes F in L the loop tolerates together"
                 + (f"\n{title}" if title else ""))
    return save_png(fig, path)


def _histogram(ax, values, title, lines):
    """One metric's histogram (its finite values, 40 bins) with vertical ``lines``.

    ``lines``: ``(x, colour, linestyle, legend label or None)`` each; drawn
    whatever the values, so that a limit shows on an empty plot too.
    """
    values = values[np.isfinite(values)]
    if values.size:
        ax.hist(values, bins=40, color="C0", alpha=0.8)
    for x, colour, style, label in lines:
        ax.axvline(x, color=colour, linewidth=1.0, linestyle=style, label=label)
    if lines:
        ax.legend(fontsize="xx-small")
    ax.set_title(title, fontsize="small")
    ax.tick_params(labelsize="x-small")


def plot_monte_carlo(result, path, title=""):
    """Write one histogram per metric of a Monte Carlo, with median and 5/95 % lines.

    Parameters
    ----------
    result : qubegen.robust.montecarlo.MonteCarloResult
    path : str or os.PathLike
    title : str

    Returns
    -------
    pathlib.Path
    """
    Figure = figure_class()
    fig = Figure(figsize=(12.0, 6.0), layout="constrained")
    axes = fig.subplots(2, 4).ravel()
    for j, (ax, summary) in enumerate(zip(axes, result.summaries)):
        values = result.metrics[:, j]
        lines = ((summary.median, "k", "-", "median"), (summary.p5, "C1", "--", "5 / 95 %"),
                 (summary.p95, "C1", "--", None)) if np.isfinite(values).any() else ()
        _histogram(ax, values, f"{summary.label} ({summary.unit})", lines)
    axes[-1].axis("off")
    axes[-1].text(0.0, 0.9, f"{result.runs} runs, +-{100 * result.spread:g} % parameters\n"
                            f"seed {result.seed}\n"
                            f"success {100 * result.success_rate:.2f} %\n"
                            f"balanced {100 * result.balanced_rate:.2f} %",
                  va="top", fontsize="small", transform=axes[-1].transAxes)
    fig.suptitle("Monte Carlo on the C batch engine" + (f"\n{title}" if title else ""))
    return save_png(fig, path)


def plot_monte_carlo_hanging(result, path, title=""):
    """Write the histograms of a Monte Carlo from hanging: catch time, peaks, final deviation.

    Parameters
    ----------
    result : qubegen.robust.montecarlo_hanging.HangingMonteCarloResult
    path : str or os.PathLike
    title : str

    Returns
    -------
    pathlib.Path
    """
    Figure = figure_class()
    fig = Figure(figsize=(12.0, 3.6), layout="constrained")
    axes = fig.subplots(1, 4)
    b = result.batch
    columns = ((b.catch_time, "catch time (s)", None),
               (b.max_abs_voltage, "peak |V_m| (V)", None),
               (b.max_abs_theta, "peak |theta| (rad)", result.arm_limit),
               (result.final_deviation_deg, "|alpha - pi| at the end (deg)", 3.0))
    for ax, (values, label, limit) in zip(axes, columns):
        finite = values[np.isfinite(values)]
        lines = ((float(np.median(finite)), "k", "-", "median"),) if finite.size else ()
        if limit is not None:
            lines += ((limit, "C3", "--", "limit"),)
        _histogram(ax, values, label, lines)
    s = result.statistics
    fig.suptitle(f"Monte Carlo from hanging, {result.runs} runs, +-{100 * result.spread:g} % "
                 f"parameters, seed {result.seed}: success {100 * s['success_rate']:.2f} %, "
                 f"{s['faults']} faults" + (f"\n{title}" if title else ""), fontsize="medium")
    return save_png(fig, path)


def plot_robustness(loop, margins, out_dir, title=""):
    """Write ``loop_gain.png`` and ``disk_margin.png`` into ``out_dir``; returns both paths."""
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise QubegenError(f"out_dir: expected a writable directory, got {exc}") from exc
    return (plot_loop(loop, margins, out_dir / "loop_gain.png", title),
            plot_disk_margin(loop, margins, out_dir / "disk_margin.png", title))
