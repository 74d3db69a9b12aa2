"""The handlers of the verification subcommands: ``robustness``, ``montecarlo``, ``pil``.

Each takes the design flags of :mod:`qubegen.commands` (``--params``,
``--variant``, ``--method``, ``--Q``, ``--R``, ``--poles``, ``--K``),
returns the exit code and raises :class:`QubegenError` on a user error.
"""
import json

from qubegen.commands import file_flag, folder_flag, gain_flags, load_model, spec_from_args
from qubegen.errors import QubegenError


def cmd_robustness(args):
    """``qubegen robustness``: margins of the sampled-data loop and the sensitivity of K."""
    from qubegen.robust.loop import loop_for
    from qubegen.robust.robustness import format_robustness, robustness_report
    params, lin = load_model(args)
    spec = spec_from_args(args, params, lin)
    if args.plot:
        folder_flag(args.plot, "--plot", make=False)
    try:
        report = robustness_report(params, lin.variant, spec)
    except QubegenError as exc:  # an unstable loop: say which gain the user gave
        raise QubegenError(f"{gain_flags(args)}: {exc}") from None
    figures = ()
    if args.plot:
        from qubegen.robust.figures import plot_robustness
        figures = plot_robustness(loop_for(params, lin.variant, spec), report.margins, args.plot,
                                  title=f"{params.name}, variant {lin.variant}")
    if args.json:
        print(json.dumps(report.to_json(), indent=2, allow_nan=False))
        return 0
    print(format_robustness(report), end="")
    for path in figures:
        print(f"wrote {path}")
    return 0


def cmd_montecarlo(args):
    """``qubegen montecarlo``: perturbed pendulums on the C batch engine; exit 1 below 100 %."""
    from qubegen.robust.montecarlo import format_monte_carlo, monte_carlo
    from qubegen.robust.montecarlo_hanging import format_monte_carlo_hanging
    params, lin = load_model(args)
    spec = spec_from_args(args, params, lin)
    if args.plot:  # --runs, --workers: their ranges are the parser's (qubegen.cli_values)
        file_flag(args.plot, "--plot")
    result = monte_carlo(params, lin.variant, spec, runs=args.runs, spread=args.spread,
                         seed=args.seed, workers=args.workers, scheduler=args.scheduler,
                         start=args.start)
    if args.plot:
        from qubegen.robust.figures import plot_monte_carlo, plot_monte_carlo_hanging
        plot = plot_monte_carlo_hanging if args.start == "hanging" else plot_monte_carlo
        plot(result, args.plot, title=f"{params.name}, variant {lin.variant}")
    if args.json:
        print(json.dumps(result.to_json(), indent=2, allow_nan=False))
    else:
        text = format_monte_carlo_hanging if args.start == "hanging" else format_monte_carlo
        print(text(result), end="")
        if args.plot:
            print(f"wrote {args.plot}")
    return 0 if result.success_rate == 1.0 else 1


def cmd_pil(args):
    """``qubegen pil``: :mod:`qubegen.pil` on the requested targets and builds."""
    from qubegen.pil.__main__ import main as pil_main
    argv = ["--target", args.target, "--build", args.build, "--closed-loop",
            repr(args.closed_loop)] + ["--install"] * args.install + ["--json"] * args.json
    return pil_main(argv)


def cmd_tune(args):
    """``qubegen tune``: diagonal Q (R = 1) that meet the requirements with margin; exit 1 if the
    targets were not met."""
    import sys
    from qubegen.tune import front_figure, tune
    if args.plot:
        file_flag(args.plot, "--plot")
    log = (lambda line: print(line, file=sys.stderr)) if args.json else print
    result = tune(args.params, args.variant, requirements=args.requirements, robust=args.robust,
                  seed=args.seed, method=args.method, log=log)
    if args.plot:
        front_figure(result, args.plot)
    if args.json:
        print(json.dumps(result.to_json(), indent=2, allow_nan=False))
    else:
        print(result.to_text(), end="" if result.to_text().endswith("\n") else "\n")
        if args.plot:
            print(f"wrote {args.plot}")
    return 0 if result.target_met else 1
