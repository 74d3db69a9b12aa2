"""The handlers of ``qubegen experiment`` and ``qubegen identify``: your own pendulum's parameters.

``experiment`` writes the input signal a user plays on the hardware (checked
by simulation first); ``identify`` fits the model to the logged runs and
writes a parameter file that every command takes with ``--params``.
"""
import json

from qubegen.commands import file_flag


def cmd_experiment(args):
    """``qubegen experiment KIND --out FILE``: one input signal as CSV at 1 kHz."""
    from qubegen.identify.experiments import experiment
    if args.out != "-":
        file_flag(args.out, "--out")
    result = experiment(args.kind, args.params, args.out, seed=args.seed)
    if args.json:
        print(json.dumps(result.to_json(), indent=2, allow_nan=False))
    elif args.out != "-":
        print(result.to_text(), end="" if result.to_text().endswith("\n") else "\n")
    return 0


def cmd_identify(args):
    """``qubegen identify LOG... --params PRIOR --out FILE.toml``; exit 1 if the fit did not converge."""
    from qubegen.identify.run import identify
    for path, flag in ((args.out, "--out"), (args.plot, "--plot")):
        if path is not None:  # before the fit writes anything
            file_flag(path, flag)
    result = identify(args.logs, args.params, args.out, figure=args.plot)
    if args.json:
        print(json.dumps(result.to_json(), indent=2, allow_nan=False))
    else:
        print(result.to_text(), end="" if result.to_text().endswith("\n") else "\n")
    return 0 if str(result.status).startswith("Solve") else 1
