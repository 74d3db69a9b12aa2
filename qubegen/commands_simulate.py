"""The handler of ``qubegen simulate``: the sampled closed loop, from upright or from hanging.

From upright it reports the step metrics and the paper's requirements;
from hanging (``--start hanging``) the swing-up's catch, faults and the
criteria it missed. Both take the plant faults (``--end-stops``,
``--block-arm``, ``--encoder-loss``, ``--push``), each checked here against
the run so that a fault after its end is refused rather than ignored.
"""
import json
import math
import sys

from qubegen.commands import folder_flag, load_model, spec_from_args
from qubegen.errors import QubegenError
from qubegen.model.eom import check_variant

#: Largest ``--push`` in rad/s: the plant's 0.25 ms Runge-Kutta substep then turns the
#: pendulum at most 0.025 rad, which it integrates accurately (a hammer blow is not a push).
MAX_PUSH = 100.0


def cmd_simulate(args):
    """``qubegen simulate``: the fixed-step closed loop and its step metrics; exit 1 on a failed
    requirement."""
    from qubegen.sim.metrics import check_requirements, step_metrics
    from qubegen.controller.reference import ReferenceController
    from qubegen.sim.closed_loop import closed_loop, plant_for
    params, lin = load_model(args)
    spec = spec_from_args(args, params, lin)
    if args.plot is not None:  # refused before the CSV is written
        folder_flag(args.plot, "--plot", make=False)
    options = _sim_options(args, spec, lin)
    plant = plant_for(_plant_parameters(args, params, spec.V_max), lin.variant,
                      lin if args.linear else None,
                      arm_torque=_torque(args.arm_torque, "--arm-torque", params, spec.V_max))
    controller = ReferenceController(spec)
    result = closed_loop(plant, spec, options, controller)
    if args.start == "hanging":
        return _report_swingup(args, params, lin, spec, result, controller.fault)
    metrics = step_metrics(result)
    requirements = check_requirements(metrics)
    passed = all(c["pass"] for c in requirements.values())
    # the CSV may go to standard output: then the text goes to stderr, not into the CSV
    out = sys.stderr if args.csv is not None and _is_stdout(args.csv) else sys.stdout
    if args.csv:
        result.to_csv(args.csv)
    figures = ()
    if args.plot:
        from qubegen.report.figures import plot_figures
        title = (f"{params.name}, variant {lin.variant}, "
                 f"K = [{', '.join(f'{k:.4g}' for k in spec.K)}]: {'PASS' if passed else 'FAIL'}")
        figures = plot_figures(result, folder_flag(args.plot, "--plot"), title=title)
    linear = bool(args.linear) or lin.variant == "paper"  # eq (23) is linear as printed
    if args.json:
        print(json.dumps({"metrics": metrics.to_dict(), "requirements": requirements,
                          "variant": lin.variant, "linear": linear, "K": list(spec.K),
                          "K_i": spec.K_i, "arm_torque": args.arm_torque,
                          "diverged_at": result.diverged_at, "pass": passed}, indent=2),
              file=out)
        return 0 if passed else 1
    _print_run(out, args, params, lin, spec, linear, result, metrics, requirements)
    for path in ([args.csv] if args.csv else []) + list(figures):
        print(f"wrote {path}", file=out)
    return 0 if passed else 1


def _sim_options(args, spec, lin):
    """The run's SimOptions from the flags, refused here if the start cannot make sense."""
    from qubegen.sim.simulate import ENCODER_QUANTUM, SimOptions
    if args.step is None:  # the paper's step from upright; none while swinging up
        args.step = 0.0 if args.start == "hanging" else math.pi / 2
    if args.start == "upright" and abs(args.step) < ENCODER_QUANTUM:
        # the step metrics divide by the step: below one count they measure the encoder
        raise QubegenError(f"--step: expected |step| >= one encoder count, {ENCODER_QUANTUM:.6g} "
                           f"rad, from upright, got {args.step!r}")
    if args.start == "hanging":  # a linear model about upright cannot start from hanging
        if spec.supervisor is None:
            raise QubegenError("--start hanging: expected the whole controller, got a "
                               "balance-only gain (a given --K); design one with "
                               "--method/--Q/--R instead")
        if args.linear:
            raise QubegenError("--start hanging: expected the nonlinear plant, got --linear "
                               "(the model linearized about upright)")
        check_variant(lin.variant, nonlinear=True)
    options = SimOptions(duration=args.duration, step_size=args.step, noise=args.noise,
                         quantize=args.quantize, seed=args.seed, **_plant_options(args))
    _check_fault_samples(args, options)
    if args.start == "upright" and options.step_index > options.n_steps - 2:
        # the step metrics need the response: refused before the run, not after it
        raise QubegenError(f"--duration: expected a run of more than {options.step_time:g} s "
                           f"plus two samples (the step at {options.step_time:g} s and its "
                           f"response) from upright, got {args.duration!r}")
    return options


def _report_swingup(args, params, lin, spec, result, fault_bits):
    """``simulate --start hanging``: the catch, not the step; exit 1 unless it succeeded."""
    from qubegen.controller.spec import swingup_cap
    from qubegen.sim.catch import catch_metrics
    if args.csv:
        result.to_csv(args.csv)
    catch = catch_metrics(result, spec.supervisor.arm_limit, fault_bits)
    cap = swingup_cap(spec)  # the owner's --swingup-v-max, or the default
    out = sys.stderr if args.csv is not None and _is_stdout(args.csv) else sys.stdout
    figures = []
    if args.plot:
        from qubegen.report.swingup_figure import plot_swingup
        figures.append(plot_swingup(result, catch, folder_flag(args.plot, "--plot") / "swingup.png",
                                    title=f"{params.name}, variant {lin.variant}"))
    if args.json:
        print(json.dumps({"swingup": catch.to_dict(), "variant": lin.variant, "K": list(spec.K),
                          "swingup_v_max": cap, "diverged_at": result.diverged_at,
                          "pass": catch.success}, indent=2), file=out)
    else:
        print(f"from hanging: {lin.variant} plant, parameters {params.name}, "
              f"{args.duration:g} s at 1 kHz, swing-up cap {cap:g} V", file=out)
        units = {"catch_time": "s", "final_deviation_deg": "deg", "fault_time": "s",
                 "max_voltage": "V", "max_abs_theta": "rad"}
        for key, unit in units.items():
            value = getattr(catch, key)
            print(f"  {key:22s} {'-' if not math.isfinite(value) else f'{value:.4g} {unit}'}",
                  file=out)
        verdict = ("PASS (caught, within 3 deg at the end, no fault, arm within its limit)"
                   if catch.success else f"FAIL ({'; '.join(catch.failures())})")
        print(f"  result: {verdict}", file=out)
        for path in ([args.csv] if args.csv else []) + figures:
            print(f"wrote {path}", file=out)
    return 0 if catch.success else 1


def _torque(value, flag, params, v_max):
    """A torque flag's value in N m, at most the motor's stall torque at the balance cap ``v_max``
    (V, the spec's ``V_max``).

    A larger disturbance or friction is more than the motor can ever answer:
    the run would only show the arm driven away (or never moving).
    """
    stall = params.kt * v_max / params.Rm
    if not abs(value) <= stall:
        raise QubegenError(f"{flag}: expected a torque within +-{stall:.4g} N m (the motor's "
                           f"stall torque at {v_max:g} V, kt V / Rm of {params.name}), "
                           f"got {value!r}")
    return value


def _plant_parameters(args, params, v_max):
    """The simulated plant's parameters: ``params`` with ``--coulomb-arm`` as Cr, if given.

    Only the plant changes: the design and the controller's provenance keep
    the parameter set (the linear models have no Coulomb friction anyway).
    """
    if args.coulomb_arm is None:
        return params
    return params.replace(Cr=_torque(args.coulomb_arm, "--coulomb-arm", params, v_max))


def _plant_options(args):
    """The start and the injected plant faults of ``simulate`` as SimOptions fields."""
    from qubegen.sim.simulate import HANGING
    options = {"end_stops": None if args.end_stops is None else math.radians(args.end_stops),
               "block_time": args.block_arm, "encoder_loss_time": args.encoder_loss}
    if args.start == "hanging":
        options["x0"] = HANGING
    if args.push is not None:
        from qubegen.design.gain import parse_vector
        push = parse_vector(args.push, "--push")
        if len(push) != 2 or not push[0] >= 0.0 or not abs(push[1]) <= MAX_PUSH:
            raise QubegenError(f"--push: expected T,DALPHA with T >= 0 s and |DALPHA| <= "
                               f"{MAX_PUSH:g} rad/s, got {args.push!r}")
        options["push"] = push
    return options


def _check_fault_samples(args, options):
    """Refuse a fault that would act at or after the run's last sample: it would never act."""
    last = (options.n_steps - 1) * options.Ts
    for flag, t in (("--block-arm", options.block_time),
                    ("--encoder-loss", options.encoder_loss_time),
                    ("--push", None if options.push is None else options.push[0])):
        if t is not None and options.sample_at(t) >= options.n_steps:
            raise QubegenError(f"{flag}: expected a time up to the run's last sample at "
                               f"{last:g} s (--duration {args.duration:g}), got {t!r}")


def _is_stdout(path):
    import os
    return path == "-" or os.path.realpath(path) == os.path.realpath("/dev/stdout")


def _print_run(out, args, params, lin, spec, linear, result, metrics, requirements):
    """The text of ``qubegen simulate`` (units on every line)."""
    from qubegen.report.markdown import METRIC_UNITS, requirement_text
    plant = "linear" if linear else "nonlinear"
    integral = "" if spec.K_i is None else f", K_i = {spec.K_i:.6g} V/(rad s)"
    print(f"closed loop: {plant} {lin.variant} plant, parameters {params.name}, "
          f"K = [{', '.join(f'{k:.6g}' for k in spec.K)}] (V/rad, V s/rad){integral}", file=out)
    if args.arm_torque or args.coulomb_arm is not None:
        print(f"disturbance on the arm: constant torque {args.arm_torque:g} N m, Coulomb "
              f"friction Cr = {_plant_parameters(args, params, spec.V_max).Cr:g} N m", file=out)
    print(f"step of theta_r: {args.step:g} rad at t = 1 s, {args.duration:g} s at 1 kHz, "
          f"noise {'on' if args.noise else 'off'}, quantization {'on' if args.quantize else 'off'}",
          file=out)
    if result.diverged_at is not None:
        print(f"  the closed loop diverged at t = {result.diverged_at:.4g} s; the run ends there",
              file=out)
    for key, value in metrics.to_dict().items():
        if key == "undefined_because":
            if value:
                print(f"  step metrics undefined: {value}", file=out)
            continue
        text = "-" if value is None else f"{value:.4g} {METRIC_UNITS[key]}"
        print(f"  {key:26s} {text}", file=out)
    for name, check in requirements.items():
        print(f"  requirement {requirement_text(name, check)}", file=out)
