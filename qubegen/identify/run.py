"""``identify(logs, prior, out)``: from logged runs to a parameter file, end to end.

1. Read and check the logs (:mod:`qubegen.identify.logs`), cut their resting
   ends, and hold out the last ``holdout`` of each (or use ``validation``
   logs) for the prediction test.
2. Decide what the logs determine (:func:`qubegen.identify.identifiability.select`)
   from the sensitivities at the prior, over the candidates in order of
   preference: the mass and lengths (``mr``, ``Lr``, ``mp``, ``Lp``) are
   measured with a scale and a ruler and ``g`` is known, so by default they
   are not candidates; of the rest, what the logs cannot tell apart stays
   at the prior, with the reason.
3. Choose the input delay (0 to 2 samples) by short fits, then fit
   (:func:`qubegen.identify.fit.fit`).
4. Standard errors and correlations from the residuals
   (:func:`qubegen.identify.identifiability.covariance`), NRMSE on the fitted
   samples, and the prediction of the held-out samples by the prior and by
   the identified model (each from its own best initial state, fitted on the
   first :data:`X0_WINDOW` s with the parameters fixed; the prior without
   a delay, as the rest of the toolchain simulates it).
5. Write the parameter file (:mod:`qubegen.identify.output`) and, if asked,
   the validation figure (:mod:`qubegen.identify.figure`).
"""
from dataclasses import replace
import time

import numpy as np

from qubegen.errors import QubegenError
from qubegen.identify import identifiability as ident, kkt
from qubegen.identify.figure import validation_figure
from qubegen.identify.fit import INTERVAL, Oracle, choose_delay, delayed, fit
from qubegen.identify.logs import SAMPLE_TIME, V_RAIL, read_logs, trim_rest
from qubegen.identify.output import (FittedValue, IdentifyResult, correlations, nrmse,
                                     write_parameter_file)
from qubegen.identify.space import free_parameters
from qubegen.identify.sweep import NX, Sweeper
from qubegen.model.params import PARAMETER_NAMES, Parameters, load_parameters

#: The candidates, in order of preference: what a logged swing shows best first.
#: ``kt`` before ``Rm`` (a multimeter measures Rm) and ``km``: only ``kt / Rm``
#: and ``kt km / Rm`` enter the model.
CANDIDATES = ("Jp", "Dp", "Cp", "Jr", "Dr", "Cr", "kt", "km", "Rm")
#: Parameters a user measures or knows, never fitted by default.
MEASURED = ("mr", "Lr", "mp", "Lp", "g")
#: Seconds of a held-out segment its initial state is fitted on.
X0_WINDOW = 0.3
#: Bartlett window of the standard errors (s).
LAG_TIME = 0.2
#: Seconds of a held-out segment scored beyond its initial state's window, at least.
MIN_SCORED = 0.1
#: A held-out log whose pendulum is above the horizontal for more than this
#: fraction of its samples is a balancing (closed-loop) run: the open-loop
#: model is unstable about upright, so its free-run prediction diverges
#: whatever the parameters (held-out NRMSE of 34 and 565 on a good fit of a
#: simulated balance log), and it is not scored.
UPRIGHT_SHARE = 0.5


def _prior(prior_params):
    if isinstance(prior_params, Parameters):
        return prior_params
    return load_parameters(prior_params)


def _analysis(sweeper, candidates, logs, delay, tol, interval, nodes=None):
    """:func:`qubegen.identify.identifiability.select` on the information at ``candidates``' prior.

    ``nodes``: the node states (by default the measured angles' estimates).
    """
    oracle = Oracle(sweeper, candidates, logs, delay, interval)
    nodes = oracle.s0.ravel() if nodes is None else nodes
    info = kkt.information(oracle, np.concatenate([candidates.start(), nodes]))
    values, vectors = np.linalg.eigh(0.5 * (info + info.T))
    root = np.sqrt(np.maximum(values, 0.0))[:, None] * vectors.T   # root^T root = info
    labels = [f"{n}/{s:g}" if lin else f"ln {n}"
              for n, lin, s in zip(candidates.names, candidates.linear, candidates.scale)]
    return ident.select(root, candidates.names, None, tol, labels)


def _statistics(sweeper, free, logs, result, interval, lags):
    """Covariance of ``z``, residual RMS and NRMSE per channel at the solution."""
    oracle = Oracle(sweeper, free, logs, result.delay, interval)
    cov, rms = kkt.covariance(oracle, result.w, lags)
    modelled = oracle.evaluate(result.w, False)["xs"][:, :2]
    scores = {c: nrmse(oracle.y[:, j], modelled[:, j]) for j, c in enumerate(("theta", "alpha"))}
    return cov, rms, scores


def predict(sweeper, p, log, delay, window=X0_WINDOW):
    """The model's angles over ``log`` from the initial state fitted on its first ``window`` s."""
    none = free_parameters((), _as_params(p), log.Ts)
    n0 = max(2 * NX, min(len(log.t), int(round(window / log.Ts))))
    x0 = fit(sweeper, none, [log.head(n0)], delay=delay, max_iter=50).x0[0]
    out = sweeper.run(x0[None, :], [len(log.t)], delayed(log.V, delay), p)
    return out["xs"][:, :2], n0


def _as_params(p):
    return Parameters(**dict(zip(PARAMETER_NAMES, (float(v) for v in p))), name="fit")


def _validation(sweeper, prior, p_fit, delay, logs):
    scores = {"prior": {}, "identified": {}}
    curves = []
    for which, p, d in (("prior", np.array(prior.values()), 0), ("identified", p_fit, delay)):
        measured, modelled = [], []
        for log in logs:
            angles, n0 = predict(sweeper, p, log, d)
            measured.append(np.column_stack([log.theta, log.alpha])[n0:])
            modelled.append(angles[n0:])
            curves.append((which, log, angles, n0))
        measured, modelled = np.vstack(measured), np.vstack(modelled)
        scores[which] = {c: nrmse(measured[:, j], modelled[:, j])
                         for j, c in enumerate(("theta", "alpha"))}
    return scores, curves


def upright_share(log):
    """Fraction of ``log``'s samples with the pendulum above the horizontal (``cos alpha < 0``)."""
    return float(np.mean(np.cos(log.alpha) < 0.0))


def _scored(held):
    """The held-out logs a free-run prediction can score, and a note for each one left out."""
    kept, notes = [], []
    for log in held:
        share = upright_share(log)
        if log.duration <= X0_WINDOW + MIN_SCORED:
            notes.append(f"held out {log.path}: {log.duration:.3g} s, no longer than the "
                         f"{X0_WINDOW:g} s its initial state is fitted on plus {MIN_SCORED:g} s "
                         "to score: not scored (log a longer run)")
        elif share > UPRIGHT_SHARE:
            notes.append(f"held out {log.path}: the pendulum is above the horizontal for "
                         f"{100 * share:.0f} % of it (a balancing run): the open-loop model is "
                         "unstable there, so a free-run prediction diverges whatever the "
                         "parameters; not scored (hold out a swing, or check the balance with "
                         "qubegen simulate --params on the identified file)")
        else:
            kept.append(log)
    return tuple(kept), tuple(notes)


def _split(logs, validation, holdout, Ts, V_rail, trim):
    if validation:
        held = read_logs(validation, Ts, V_rail)
        return logs, tuple(trim_rest(log) for log in held) if trim else held
    if not 0.0 <= holdout < 0.9:
        raise QubegenError(f"holdout: expected a fraction 0 <= holdout < 0.9, got {holdout!r}")
    if holdout == 0.0:
        return logs, ()
    parts = [log.split(1.0 - holdout) for log in logs]
    return tuple(a for a, _ in parts), tuple(b for _, b in parts)


def identify(log_paths, prior_params, out_path, *, candidates=CANDIDATES, variant="quanser",
             delay=None, holdout=0.2, validation=(), Ts=SAMPLE_TIME, V_rail=V_RAIL,
             figure=None, n_sub=1, interval=INTERVAL, tol=ident.TOLERANCE, trim=True,
             build_dir=None):
    """Identify the pendulum of ``log_paths`` and write the parameter file ``out_path``.

    Parameters
    ----------
    log_paths : sequence of path
        The logs (:mod:`qubegen.identify.logs`).
    prior_params : Parameters or str
        The prior (a set or a ``--params`` value): the start, and the value
        of everything not fitted.
    out_path : path
        The TOML parameter file to write.
    candidates : sequence of str
        Parameters that may be fitted, in order of preference.
    delay : int, optional
        Input delay in samples; by default chosen from 0 to 2.
    holdout : float
        Fraction at the end of each log kept for the prediction test.
    validation : sequence of path
        Whole logs for the prediction test instead (no holdout then).
    figure : path, optional
        Where to write the validation figure (PNG).
    n_sub, interval, tol, trim
        RK4 steps per sample, samples per shooting interval, the
        identifiability tolerance, cutting resting ends.

    Returns
    -------
    IdentifyResult
    """
    began = time.perf_counter()
    prior = _prior(prior_params)
    logs = read_logs(log_paths, Ts, V_rail)
    if trim:
        logs = tuple(trim_rest(log) for log in logs)
    fit_logs, held = _split(logs, validation, holdout, Ts, V_rail, trim)
    sweeper = Sweeper(variant, Ts, n_sub, build_dir)
    h = Ts / n_sub
    unknown = [c for c in candidates if c not in PARAMETER_NAMES]
    if unknown:
        raise QubegenError(f"candidates: unknown parameter {unknown[0]!r}")
    analysis = _analysis(sweeper, free_parameters(tuple(candidates), prior, h), fit_logs,
                         delay or 0, tol, interval)
    free = free_parameters(analysis.fitted, prior, h)
    costs = {}
    if delay is None:
        delay, costs = choose_delay(sweeper, free, fit_logs)
    result = fit(sweeper, free, fit_logs, delay=delay, interval=interval)
    # what the logs determine, again at the estimate (the prior may be far off)
    estimate = prior.replace(**dict(zip(PARAMETER_NAMES, result.p.tolist())))
    again = _analysis(sweeper, free_parameters(tuple(candidates), estimate, h), fit_logs, delay,
                      tol, interval, nodes=result.w[len(free.names):])
    if again.fitted != analysis.fitted:
        analysis, previous = again, free
        free = free_parameters(analysis.fitted, prior, h)
        z0 = np.clip(free.z_of(result.p), free.lower, free.upper)
        result = fit(sweeper, free, fit_logs, delay=delay, interval=interval, z0=z0,
                     s0=result.w[len(previous.names):])
    cov, rms, scores = _statistics(sweeper, free, fit_logs, result, interval,
                                   max(1, int(round(LAG_TIME / Ts))))
    std = free.dpdz(result.z) * np.sqrt(np.maximum(np.diag(cov), 0.0))
    fitted = tuple(FittedValue(n, float(prior.values()[i]), float(result.p[i]), float(s))
                   for n, i, s in zip(free.names, free.index, std))
    values = dict(zip(PARAMETER_NAMES, result.p.tolist()))
    params = prior.replace(**values)
    scored, notes = _scored(held)
    validation_scores, curves = _validation(sweeper, prior, result.p, delay, scored) if scored \
        else (None, ())
    if figure and not curves and held:
        figure, notes = None, notes + ("no validation figure: no held-out log was scored",)
    fixed = [(n, getattr(prior, n), reason) for n, reason in analysis.fixed]
    fixed += [(n, getattr(prior, n), "measured or known: not a candidate")
              for n in PARAMETER_NAMES if n not in candidates and n not in free.names]
    out = IdentifyResult(
        out_path=str(out_path), prior_name=f"{prior.name} ({prior.source})",
        logs=tuple(log.describe() for log in fit_logs) + tuple(
            f"held out: {log.describe()}" for log in held),
        delay=int(delay), delay_costs=costs, fitted=fitted, fixed=tuple(fixed),
        correlations=correlations(cov, free.names), nrmse_fit=scores,
        validation=validation_scores, iterations=result.iterations, status=result.status,
        fit_seconds=result.seconds, seconds=0.0, residual_rms=tuple(float(v) for v in rms),
        singular_values=analysis.singular_values, directions=analysis.directions,
        figure_path=str(figure) if figure else None, notes=notes)
    write_parameter_file(out_path, params, out)
    if figure:
        validation_figure(figure, curves, validation_scores)
    return replace(out, seconds=time.perf_counter() - began)
