"""Tune the swing-up law's design ratios over several distributions of pendulums.

A (1+1) evolution strategy over :class:`qubegen.controller.law_ratios.LawRatios`
and the supervisor's ``catch_overdrive`` and ``margin_cut``: log-normal
steps on one to four of them at a time, the step size times 1.5 on an
improvement and 0.96 on a rejection (it settles near a 9 % success rate,
below the one-fifth rule's, for a landscape of plateaus), ties accepted.

A candidate's score, lower is better: per 1,000 runs of each distribution
of :data:`SUITE` (each with its own derived controller in the C batch, the
same draws and noise for every candidate, so the comparison is exact), 1
per failed run and 2 more per run with a latched fault, times the
distribution's weight (0.5 for the 24 cm pendulum, which runs its own
heavy-pendulum ratios whatever the candidate, else 1); plus 50 per shipped set and noise seed (8
per draw seed) not caught and balanced.

``--check`` scores the given ratios on other seeds instead (the tuner sees
draw seed 0 and shipped noise seeds 100-107 only; draw seed ``s`` uses
shipped noise seeds ``100 + 8 s`` to ``107 + 8 s``). Run from the
repository root, it takes minutes::

    python benchmarks/tune_swingup.py --minutes 60 --seed 1 > tune.jsonl
    python benchmarks/tune_swingup.py --check --ratios '{"w": 0.8}' --seeds 1 2 3

Each line of the output is a JSON record (the candidate, its score, its
figures); the last line of a run is the best candidate.
"""
import argparse
import dataclasses
import json
import math
import os
import random
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_swingup import parameter_sets  # noqa: E402  (a sibling script)

from qubegen.controller.from_design import (  # noqa: E402
    balance_only, spec_from_design, with_supervisor)
from qubegen.controller.spec import SupervisorSpec  # noqa: E402
from qubegen.controller.law_ratios import HEAVY_RATIOS, LawRatios, default_ratios  # noqa: E402
from qubegen.controller.swingup import SWINGUP_V_MAX  # noqa: E402
from qubegen.design.gain import design  # noqa: E402
from qubegen.errors import ParameterError  # noqa: E402
from qubegen.model.linear import linear_model  # noqa: E402
from qubegen.model.params import PARAMETER_NAMES, load_parameters  # noqa: E402
from qubegen.sim import sil  # noqa: E402
from qubegen.sim.sil_whole import swingup_statistics  # noqa: E402
from qubegen.sim.simulate import HANGING, SimOptions  # noqa: E402

#: The supervisor's fields the tuner varies beside the law's ratios.
SUPERVISOR_FIELDS = ("catch_overdrive", "margin_cut")
#: Ratios varied additively (they may cross zero or are angles), by this step at sigma 1.
ADDITIVE = {"lead_extra": 0.05, "catch_enter": math.radians(25.0)}
#: Bounds a step may not leave.
BOUNDS = {"catch_overdrive": (1.0, 2.0), "margin_cut": (0.3, 0.95), "r_min": (0.02, 0.9),
          "margin_min": (0.1, 1.0), "catch_enter": (math.radians(10.0), math.radians(20.0)),
          "k_up": (0.0, 2.0), "w_grow": (0.0, 1.5), "margin_grow": (0.0, 2.0),
          "w_keep": (0.0, 1.0)}
#: Ratios the tuner leaves alone: the kick's threshold, the energy mix, the
#: braking curve's end (the arm limit's design), the cap of k_up, the fall
#: window and the time of the margin's growth (a grid search's).
FIXED = ("e_kick", "lam", "theta_soft", "k_up_max", "catch_exit", "t_grow")


def _quanser_light():
    """The QUBE-Servo 2 set with Quanser's tuned damping (its own controller)."""
    return load_parameters().replace(Dr=1e-3, Dp=5e-5)


#: (label, the controller's parameter set, the draws' base set, damping, runs, weight):
#: the damping is bench_swingup's (range, quanser) or the base set's own (+-10 %).
SUITE = (("range", load_parameters, load_parameters, "range", 1000, 1.0),
         ("quanser", load_parameters, load_parameters, "quanser", 500, 1.0),
         ("servo3", lambda: load_parameters("qube_servo3"),
          lambda: load_parameters("qube_servo3"), "own", 1000, 1.0),
         ("light", _quanser_light, load_parameters, "quanser", 1000, 1.0),
         ("long", lambda: load_parameters("long_pendulum"),
          lambda: load_parameters("long_pendulum"), "own", 500, 0.5))
SHIPPED = ("qube_servo2", "qube_servo3", "long_pendulum")


def whole_spec(params, ratios, supervisor):
    """The whole controller for ``params`` with these ratios and supervisor fields.

    A pendulum heavy for its motor keeps its own ratios (``HEAVY_RATIOS``, as
    the shipped controller does): the strategy tunes the standard set, and the
    heavy distribution scores what that costs the supervisor's fields.
    """
    lin = linear_model(params, "quanser", "upright")
    spec = balance_only(spec_from_design(design(lin.A, lin.B, "lqr"), params, "quanser"))
    if default_ratios(params, SWINGUP_V_MAX) is HEAVY_RATIOS:
        ratios = HEAVY_RATIOS
    return with_supervisor(spec, params, ratios=ratios, **supervisor)


def draws(base, runs, seed, damping):
    """The parameter sets of one distribution (every parameter +-10 %)."""
    if damping == "own":
        return sil.perturbed_parameter_sets(base, runs, spread=0.1, seed=seed)
    return parameter_sets(base, runs, seed=seed, damping=damping)


def run_batch(spec, sets, seed):
    """Success statistics of ``sets`` from hanging, noise seed ``seed``."""
    batch = sil.simulate_batch("quanser", spec, SimOptions(x0=HANGING, step_size=0.0, seed=seed),
                               sets)
    return swingup_statistics(batch, spec.supervisor.arm_limit)


def evaluate(ratios, supervisor, seeds=(0,), runs=None):
    """(score, figures) of a candidate on draw ``seeds``; ``runs`` overrides the suite's."""
    score, figures = 0.0, {}
    for label, make_params, make_base, damping, suite_runs, weight in SUITE:
        spec = whole_spec(make_params(), ratios, supervisor)
        for seed in seeds:
            s = run_batch(spec, draws(make_base(), runs or suite_runs, seed, damping), seed)
            failures = s["runs"] - s["successes"]
            median = s["catch_median"]  # nan without a catch, which JSON has no word for
            figures[f"{label}/{seed}"] = (round(100.0 * s["success_rate"], 2), s["faults"],
                                          round(median, 3) if math.isfinite(median) else None)
            score += weight * 1000.0 * (failures + 2 * s["faults"]) / s["runs"]
    missed = 0
    for name in SHIPPED:
        params = load_parameters(name)
        spec = whole_spec(params, ratios, supervisor)
        nominal = np.array([[getattr(params, n) for n in PARAMETER_NAMES]])
        missed += sum(run_batch(spec, nominal, 100 + 8 * seed + k)["successes"] == 0
                      for seed in seeds for k in range(8))
    figures["shipped missed"] = missed
    return score + 50.0 * missed, figures


def mutate(rng, x, sigma):
    """``x`` with one to four entries stepped by ``sigma`` (log-normal or additive), in bounds."""
    y = dict(x)
    for key in rng.sample(sorted(x), rng.choice((1, 2, 3, 4))):
        if key in ADDITIVE:
            y[key] = x[key] + rng.gauss(0.0, sigma) * ADDITIVE[key]
        else:
            y[key] = x[key] * math.exp(rng.gauss(0.0, sigma))
        low, high = BOUNDS.get(key, (-math.inf, math.inf))
        y[key] = min(high, max(low, y[key]))
    return y


def split(x):
    """A flat candidate as (LawRatios, supervisor fields)."""
    supervisor = {k: x[k] for k in SUPERVISOR_FIELDS}
    return LawRatios(**{k: v for k, v in x.items() if k not in SUPERVISOR_FIELDS}), supervisor


def start_point(text):
    """The shipped ratios and supervisor defaults, with the JSON object ``text`` applied."""
    try:
        overrides = json.loads(text)
    except json.JSONDecodeError as error:
        fail(f"expected a JSON object, got {text!r} ({error.msg})")
    if not isinstance(overrides, dict):
        fail(f"expected a JSON object, got {text!r}")
    x = {f.name: getattr(LawRatios(), f.name) for f in dataclasses.fields(LawRatios)
         if f.name not in FIXED}
    x.update({k: getattr(SupervisorSpec, k) for k in SUPERVISOR_FIELDS})
    unknown = sorted(set(overrides) - set(x) - set(FIXED))
    if unknown:
        fail(f"unknown fields {unknown}")
    x.update(overrides)
    try:
        split(x)
    except (ParameterError, TypeError) as error:
        fail(str(error))
    return x


def fail(message):
    """One line on stderr and exit status 2: a bad ``--ratios``."""
    print(f"tune_swingup: --ratios: {message}", file=sys.stderr)
    raise SystemExit(2)


def tune(x, minutes, rng):
    """The (1+1)-ES from ``x`` for ``minutes``; prints a JSON line per candidate."""
    fixed = {k: v for k, v in x.items() if k in FIXED}
    free = {k: v for k, v in x.items() if k not in FIXED}
    best, figures = evaluate(*split({**free, **fixed}))
    print(json.dumps({"candidate": 0, "score": best, "figures": figures, "x": free}), flush=True)
    sigma, deadline, n = 0.06, time.monotonic() + 60.0 * minutes, 0
    while time.monotonic() < deadline:
        n += 1
        y = mutate(rng, free, sigma)
        score, figures = evaluate(*split({**y, **fixed}))
        accepted = score <= best  # ties drift along the plateau
        sigma = min(0.25, max(0.03, sigma * (1.5 if score < best else 1.0 if accepted else 0.96)))
        if accepted:
            free, best = y, score
        print(json.dumps({"candidate": n, "score": score, "accepted": accepted,
                          "figures": figures, "x": y}), flush=True)
    print(json.dumps({"best": best, "x": {**free, **fixed}}), flush=True)


def main():
    """Tune, or ``--check`` a candidate on held-out seeds."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=60.0, help="tuning time (default: 60)")
    parser.add_argument("--seed", type=int, default=1, help="the strategy's random seed")
    parser.add_argument("--ratios", default="{}", help="JSON object: the start (or the checked "
                        "candidate), fields of LawRatios and " + ", ".join(SUPERVISOR_FIELDS))
    parser.add_argument("--check", action="store_true", help="score --ratios on --seeds")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3],
                        help="held-out seeds of --check (default: 1 2 3)")
    parser.add_argument("--runs", type=int, default=None,
                        help="runs per distribution of --check (default: the suite's)")
    args = parser.parse_args()
    x = start_point(args.ratios)
    if args.check:
        score, figures = evaluate(*split(x), seeds=tuple(args.seeds), runs=args.runs)
        print(json.dumps({"score": score, "figures": figures, "x": x}))
    else:
        tune(x, args.minutes, random.Random(args.seed))


if __name__ == "__main__":
    main()
