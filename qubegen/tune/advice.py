"""The advice of ``qubegen all`` for a weighted design that misses a requirement: tuned weights.

For an LQR design (any ``--Q``/``--R``, ``--method dlqr`` or ``lqi``, or a
given ``--K``) the advice is what ``qubegen tune`` finds on the same
pendulum, model and requirements (:func:`qubegen.tune.tuning.tune`, the
gradient method, nominal pendulum, noise seed of the failing run; without
its sweep of the front, which only fills the figure). The tuned weights are
then simulated once more exactly as the failing run was (the same
nonlinear plant, noise, quantization and seed:
:func:`qubegen.sim.advice.requirement_checks`) and named, as the flags
``--Q ... --R ...`` that reproduce them, only if every requirement of the
paper's Section 5 passes there. Otherwise the advice says that none were
found and what limits the design (:func:`qubegen.sim.advice.no_fix_text`).

It costs a tuning, some 6-15 s on a 2-core machine; only a failing design
pays it. Pole placement (``--method acker``) keeps the fast search of its
poles (:func:`qubegen.sim.advice.advise`): there are no weights to tune.
"""
import math
import time

from qubegen.controller.request import DesignRequest
from qubegen.errors import QubegenError
from qubegen.sim.advice import Advice, no_fix_text, requirement_checks
from qubegen.tune.tuning import tune


def _metrics_text(metrics):
    return (f"t_s {metrics.settling_time:.3g} s, overshoot {metrics.overshoot_percent:.2g} %, "
            f"|V| <= {metrics.max_voltage:.3g} V, |alpha - pi| <= "
            f"{metrics.max_alpha_deviation_deg:.3g} deg")


def tuned_advice(params, variant, lin, request, options):
    """The advice for a failing weighted ``request``: see the module docstring.

    Parameters
    ----------
    params : qubegen.model.params.Parameters
    variant : {"quanser", "rigid"}
        The nonlinear model of the failing run.
    lin : qubegen.model.linear.LinearModel
        The upright model the designs are computed on.
    request : DesignRequest
        The request whose run failed (anything but ``method="acker"``).
    options : qubegen.sim.simulate.SimOptions
        The failing run's options: the tuning uses its noise seed, the check
        of the tuned weights all of it.

    Returns
    -------
    qubegen.sim.advice.Advice
        ``request`` is the tuned design when it passed, else None; ``tried``
        the closed-loop runs of the tuning and the check.
    """
    start = time.perf_counter()
    try:
        result = tune(params, variant, seed=options.seed, front=False)
    except QubegenError as exc:
        return Advice(f"`qubegen tune` could not tune this design: {exc}", None, 0)
    candidate = DesignRequest(Q=result.Q, R=result.R)
    try:
        metrics, failed = requirement_checks(params, variant, lin, candidate, options)
    except QubegenError as exc:
        return Advice(f"the weights `qubegen tune` found could not be designed: {exc}", None,
                      result.simulations)
    tried = result.simulations + 1
    seconds = time.perf_counter() - start
    if failed:
        return Advice(no_fix_text(request, lin, params, (failed, candidate), tried,
                                  what=f"`qubegen tune` ({seconds:.0f} s) found no design")
                      + f"; its best, `{candidate.flags()}`, was simulated as this run was",
                      None, tried)
    if request.K is not None:
        switch = " (an LQR design, instead of the given --K)"
    elif request.method != "lqr":
        switch = f" (continuous LQR, instead of --method {request.method})"
    else:
        switch = ""
    target = "" if math.isfinite(metrics.settling_time) and result.target_met else \
        "; it does not reach the tuning's targets (qubegen/data/requirements.toml)"
    return Advice(f"use `{candidate.flags()}`{switch}: the weights `qubegen tune` finds "
                  f"(in {seconds:.1f} s, {tried} closed-loop runs), simulated on the same "
                  f"nonlinear plant with the same noise, quantization and seed as this run: "
                  f"{_metrics_text(metrics)}, every requirement met{target}", candidate, tried)
