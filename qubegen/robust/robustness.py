"""``qubegen robustness``: the margins and the gain sensitivity of a design, as data and as text.

:func:`robustness_report` builds the sampled-data loop of a parameter set,
model variant and controller (:func:`qubegen.robust.loop.loop_for`), and
computes its margins (:func:`qubegen.robust.margins.loop_margins`) and the
sensitivity to its gains (:func:`qubegen.robust.k_sensitivity.k_sensitivity`);
:func:`format_robustness` prints the report, :meth:`RobustnessReport.to_json`
is the ``--json`` output.
"""
from dataclasses import dataclass
import math

from qubegen.robust.k_sensitivity import KSensitivity, k_sensitivity
from qubegen.robust.loop import loop_for
from qubegen.robust.margins import Margins, loop_margins


@dataclass(frozen=True)
class RobustnessReport:
    """Margins and gain sensitivity of one design.

    Attributes
    ----------
    parameter_set : str
        Name of the parameter set.
    variant : str
        The model variant linearized.
    K : tuple of float
        The controller's gain.
    K_i : float or None
        Its integral gain (``--method lqi``), in V/(rad s); None without.
    loop : str
        What loop was analysed (model, sampling, filters, timing).
    input_delay : int
        Extra samples of plant-input delay in the analysed loop (0: as simulated).
    margins : qubegen.robust.margins.Margins
    k_sensitivity : qubegen.robust.k_sensitivity.KSensitivity
    """

    parameter_set: str
    variant: str
    K: tuple
    loop: str
    input_delay: int
    margins: Margins
    k_sensitivity: KSensitivity
    K_i: float = None

    def to_json(self):
        """The ``--json`` dict of the report.

        Keys ``gain_margin``, ``phase_margin_deg``, ``delay_margin_s``,
        ``disk_margin``, ``k_sensitivity`` and more. Infinite values (no
        upper gain margin, for example) are ``None``.
        """
        out = {"parameter_set": self.parameter_set, "variant": self.variant,
               "K": list(self.K), "K_i": self.K_i, "loop": self.loop,
               "input_delay_samples": self.input_delay}
        out.update(self.margins.to_json())
        out["k_sensitivity"] = self.k_sensitivity.to_json()
        return out


def robustness_report(params, variant, spec, input_delay=0):
    """Margins and K sensitivity of ``spec`` on the upright linearization of ``params``/``variant``.

    Parameters
    ----------
    params : qubegen.model.params.Parameters
    variant : str
        ``"quanser"``, ``"rigid"`` or ``"paper"``.
    spec : qubegen.controller.spec.ControllerSpec
    input_delay : int
        Extra samples of delay at the plant input (default 0, as the
        simulator and the generated C run).

    Returns
    -------
    RobustnessReport

    Raises
    ------
    QubegenError
        If the nominal sampled-data loop is unstable, or an argument is invalid.
    """
    loop = loop_for(params, variant, spec, input_delay)
    return RobustnessReport(parameter_set=params.name, variant=variant, K=tuple(spec.K),
                            loop=loop.description, input_delay=loop.input_delay,
                            margins=loop_margins(loop), k_sensitivity=k_sensitivity(loop),
                            K_i=spec.K_i)


def _number(value, digits=4):
    """``value`` with ``digits`` significant digits; ``inf`` as "none"."""
    if math.isinf(value):
        return "none" if value > 0 else "-inf"
    if math.isnan(value):
        return "-"
    return f"{value:.{digits}g}"


def _db(value):
    return "" if not (value > 0 and math.isfinite(value)) else f"{20 * math.log10(value):+.2f} dB"


def format_robustness(report):
    """The report as text: margins, then one line per gain, then the structured radii.

    Parameters
    ----------
    report : RobustnessReport

    Returns
    -------
    str
        Lines ending in ``\\n``.
    """
    m, ks = report.margins, report.k_sensitivity
    lower, upper = m.gain_margin
    w_lower, w_upper = m.gain_margin_frequencies
    disk = m.disk
    lines = [
        f"Robustness of the sampled-data loop ({report.parameter_set}, variant {report.variant})",
        f"  loop: {report.loop}",
        "  K = [" + ", ".join(f"{k:.6g}" for k in report.K) + "]  (u = -K (x - x_r))"
        if report.K_i is None else
        "  K = [" + ", ".join(f"{k:.6g}" for k in report.K) + f"], K_i = {report.K_i:.6g}  "
        "(u = -K (x - x_r) - K_i z, z_k+1 = z_k + Ts (theta_k - theta_r))",
        "Margins at the plant input",
        f"  gain margin   {_number(lower)} .. {_number(upper)} x the loop gain "
        f"({_db(lower) or '-'} / {_db(upper) or 'none'}; at {_number(w_lower)} / "
        f"{_number(w_upper)} rad/s)",
        f"  phase margin  {_number(m.phase_margin_deg)} deg at "
        f"{_number(m.crossover_frequency)} rad/s",
        f"  delay margin  {_number(m.delay_margin_s * 1e3, 6)} ms = "
        f"{_number(m.delay_margin_samples, 6)} samples of extra plant-input delay (discrete "
        f"loop); {_number(m.delay_margin_exact_s * 1e3, 6)} ms as a continuous delay in the ZOH",
        f"  disk margin   alpha = {_number(disk.alpha)}: gain {_number(disk.gain_range[0])} .. "
        f"{_number(disk.gain_range[1])} and phase +-{_number(disk.phase_deg)} deg together "
        f"(peak of |S - 1/2| at {_number(disk.frequency)} rad/s)",
        "Gain sensitivity: one entry of K" + ("" if report.K_i is None else " (or K_i)")
        + " scaled, the others fixed",
        f"  {'gain':<12} {'nominal':>10}  {'stable scaling':>20}  {'stable values':>24}",
    ]
    for interval in ks.intervals:
        scale = f"{_number(interval.scale[0])} .. {_number(interval.scale[1])}"
        gains = f"{_number(interval.gains[0])} .. {_number(interval.gains[1])}"
        lines.append(f"  {interval.name:<12} {interval.nominal:>10.4g}  {scale:>20}  {gains:>24}")
    lines += [
        "Smallest change of K" + ("" if report.K_i is None else " and K_i")
        + " that destabilises (relative, any direction)",
        f"  every gain off by up to {100 * ks.radius_inf:.3g} % stays stable (max-norm); at that "
        "size: delta = [" + ", ".join(f"{100 * d:+.3g}" for d in ks.direction_inf) + "] % "
        f"(pole on the circle at {_number(ks.frequency_inf)} rad/s)",
        f"  2-norm radius {100 * ks.radius_2:.3g} %: delta = ["
        + ", ".join(f"{100 * d:+.3g}" for d in ks.direction_2) + "] % "
        f"(at {_number(ks.frequency_2)} rad/s)",
    ]
    return "\n".join(lines) + "\n"
