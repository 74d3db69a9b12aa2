"""What to change when a pole-placement design misses a requirement: its poles, scaled and simulated.

Advice names a change only after the toolchain has simulated it (the same
nonlinear plant, noise, quantization and seed as the failing run) and seen
every requirement pass. This module is the fast search for
``--method acker``, where the LQR weights that ``qubegen tune`` tunes do not
apply: a few scalings of the requested poles, then the paper's LQR, tried
in a fixed order (about 0.1 s a candidate). The advice for a weighted
design (LQR, a given gain) comes from the tuning itself
(:mod:`qubegen.tune.advice`), which uses :func:`requirement_checks` and
:func:`no_fix_text` of this module. When nothing passes, the advice says
which requirement still fails at best and what limits the design, with the
numbers.
"""
from dataclasses import dataclass
import math

from qubegen.controller.request import DesignRequest, design_request
from qubegen.controller.reference import filter_coefficients
from qubegen.design.gain import PAPER_POLES
from qubegen.errors import QubegenError
from qubegen.sim.closed_loop import closed_loop, plant_for
from qubegen.sim.metrics import VOLTAGE_LIMIT, check_requirements, step_metrics
from qubegen.sim.simulate import ENCODER_QUANTUM

#: Factors tried on every Ackermann pole (nearer the origin: slower, less voltage).
POLE_FACTORS = (0.8, 0.6, 1.25)


@dataclass(frozen=True)
class Advice:
    """The outcome of the search.

    Attributes
    ----------
    text : str
        One sentence for the report.
    request : DesignRequest or None
        The change that was simulated and passed, or None.
    tried : int
        Number of changes simulated.
    """

    text: str
    request: DesignRequest = None
    tried: int = 0


def candidates(request):
    """The small changes of an Ackermann ``request`` to try, in order (a tuple of DesignRequest)."""
    if request.method != "acker":
        raise QubegenError(f"advice: the small-change search is for --method acker, got "
                           f"{request.method!r} (weights are tuned: qubegen.tune.advice)")
    poles = PAPER_POLES if request.poles is None else request.poles
    return tuple(DesignRequest(method="acker", poles=tuple(f * complex(p) for p in poles))
                 for f in POLE_FACTORS) + (DesignRequest(),)


def requirement_checks(params, variant, lin, request, options):
    """``(step metrics, the checks that failed)`` of ``request`` simulated as the failing run was.

    The same nonlinear plant (:func:`qubegen.sim.closed_loop.plant_for`), and
    ``options`` (noise, quantization, seed) of the failing run. Raises
    QubegenError where the design cannot be computed.
    """
    _, spec = design_request(request, params, lin)
    metrics = step_metrics(closed_loop(plant_for(params, variant), spec, options))
    checks = check_requirements(metrics)
    return metrics, {name: c for name, c in checks.items() if not c["pass"]}


def advise(params, variant, lin, request, options):
    """Search :func:`candidates` of an Ackermann ``request`` for a passing change.

    Parameters
    ----------
    params : qubegen.model.params.Parameters
    variant : str
        The nonlinear model the failing run used.
    lin : qubegen.model.linear.LinearModel
        The upright model the designs are computed on.
    request : DesignRequest
        The request whose run failed (``method="acker"``).
    options : qubegen.sim.simulate.SimOptions
        The failing run's options (the candidates run with the same).

    Returns
    -------
    Advice
    """
    best = None  # (the failed checks, request)
    tried = 0
    for candidate in candidates(request):
        try:
            _, failed = requirement_checks(params, variant, lin, candidate, options)
        except QubegenError:
            continue
        tried += 1
        if not failed:
            change = candidate.flags() or "the default design (no design flags)"
            return Advice(f"use `{change}`: simulated on the same plant with the same noise "
                          "and seed, it meets every requirement", candidate, tried)
        if best is None or len(failed) < len(best[0]):
            best = (failed, candidate)
    return Advice(no_fix_text(request, lin, params, best, tried), None, tried)


def no_fix_text(request, lin, params, best, tried, what="no small change of the design was found"):
    """Why no change was found: ``what``, the requirement that still fails at best, what limits it.

    ``best`` is ``(failed checks, request)`` of the best candidate (or None),
    ``tried`` the number of designs simulated.
    """
    text = f"{what} that meets every requirement ({tried} tried"
    if best is None:
        return text + ")"
    failed, _ = best
    name, check = next(iter(failed.items()))
    text += f", the best still fails {name}"
    if check.get("because"):
        text += f": {check['because']}"
    elif check.get("saturated_samples"):
        text += f": the command is clipped at +-{VOLTAGE_LIMIT:g} V on {check['saturated_samples']} samples"
    elif check["value"] is not None:
        text += f": {check['value']:.4g} against {check['limit']:.4g}"
    text += ")"
    if name == "voltage":
        text += "; " + _count_voltage_text(request, params, lin)
    return text


def _count_voltage_text(request, params, lin):
    """The voltage that one encoder count of alpha asks for through the gain."""
    try:
        _, spec = design_request(request, params, lin)
    except QubegenError:
        return "the design itself could not be computed"
    _, b = filter_coefficients(spec)
    per_count = abs(spec.K[1]) * ENCODER_QUANTUM + abs(spec.K[3]) * b * ENCODER_QUANTUM
    limit = (f"what limits it is the measurement: one encoder count of alpha "
             f"({ENCODER_QUANTUM:.3g} rad) asks for {per_count:.3g} V through K_alpha = "
             f"{spec.K[1]:.4g} V/rad and K_alpha_dot = {spec.K[3]:.4g} V s/rad")
    if per_count >= VOLTAGE_LIMIT / 10:
        limit += f" ({per_count / VOLTAGE_LIMIT:.0%} of the {VOLTAGE_LIMIT:g} V limit)"
    return limit if math.isfinite(per_count) else "the gain is not finite"
