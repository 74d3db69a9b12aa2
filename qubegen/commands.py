"""The handlers of the ``qubegen`` subcommands: each reads its parsed flags, calls the API, prints.

:mod:`qubegen.cli` parses the command line and maps each subcommand to one
``cmd_*`` function here; every handler returns the exit code (0 done, 1 a
requirement or a verification failed) and raises :class:`QubegenError` for
a user error (exit code 2, one line).
"""
import json
import math
import sys

import numpy as np

from qubegen.errors import QubegenError


def complex_pairs(values):
    return [[float(np.real(z)), float(np.imag(z))] for z in values]


def _matrix_text(name, M):
    rows = [" ".join(f"{v:12.6g}" for v in row) for row in np.atleast_2d(M)]
    return f"{name} =\n" + "\n".join("  " + r for r in rows)


def load_model(args, at="upright"):
    """Parameters and linear model named by ``--params``/``--variant``.

    The ``paper`` variant defaults to the ``paper`` parameter set (the values
    behind the paper's printed numbers); every other variant to ``qube_servo2``.
    """
    from qubegen.model.linear import linear_model
    from qubegen.model.params import load_parameters
    default = "paper" if args.variant == "paper" else None
    params = load_parameters(args.params if args.params is not None else default)
    return params, linear_model(params, args.variant, at)


def cmd_model(args):
    """``qubegen model``: A, B, C and the eigenvalues of A."""
    params, lin = load_model(args, args.at)
    if args.json:
        print(json.dumps({
            "variant": lin.variant, "at": lin.at, "state": list(lin.state),
            "A": lin.A.tolist(), "B": lin.B.tolist(), "C": lin.C.tolist(),
            "eigenvalues": complex_pairs(lin.eigenvalues),
            "params": {"name": params.name, "source": params.source, **params.as_dict()},
        }, indent=2))
        return 0
    print(f"variant {lin.variant}, linearized at {lin.at}, "
          f"parameters {params.name} ({params.source})")
    print("state x = [" + ", ".join(lin.state) + "], input u = V_m (V)")
    print(_matrix_text("A", lin.A))
    print(_matrix_text("B", lin.B))
    print(_matrix_text("C", lin.C))
    print("eigenvalues of A: " + ", ".join(f"{z:.6g}" for z in lin.eigenvalues))
    return 0


def cmd_analyze(args):
    """``qubegen analyze``: ranks, G(s), Smith-McMillan form, poles and zeros."""
    from qubegen.analysis.structure import analysis_report
    from qubegen.model.linear import OUTPUT_NAMES
    params, lin = load_model(args)
    report = analysis_report(*lin.exact_matrices(), output_names=OUTPUT_NAMES)
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    print(f"variant {lin.variant} at upright, parameters {params.name}")
    print(f"rank of the controllability matrix (2): {report['ctrb_rank']} of 4")
    print(f"rank of the observability matrix (3):   {report['obsv_rank']} of 4")
    print(f"minimal realization: {'yes' if report['minimal'] else 'no'}")
    for tf in report["transfer_functions"]:
        print(f"G_{tf['output']}(s) = ({_poly_text(tf['num'])}) / ({_poly_text(tf['den'])})")
    sm = report["smith_mcmillan"]
    for i, (num, den) in enumerate(sm["diagonal"], 1):
        print(f"Smith-McMillan eps_{i}/psi_{i} = ({_poly_text(num)}) / ({_poly_text(den)})")
    print(f"pole polynomial p(s) = {_poly_text(sm['pole_polynomial'])}")
    print(f"zero polynomial z(s) = {_poly_text(sm['zero_polynomial'])}")
    print("poles: " + ", ".join(_complex_text(re, im) for re, im in report["poles"]))
    zeros = report["transmission_zeros"]
    print("transmission zeros: " + (", ".join(_complex_text(re, im) for re, im in zeros) or "none"))
    return 0


def request_from_args(args):
    """The :class:`DesignRequest` of ``--method/--Q/--R/--poles`` (and ``--K`` where it exists)."""
    from qubegen.controller.request import DesignRequest
    return DesignRequest.from_flags(args.method, args.Q, args.R, args.poles,
                                    getattr(args, "K", None))


def spec_from_args(args, params, lin):
    """The controller spec of ``--K`` (a given gain) or of the requested design: balance-only
    for ``--balance-only``, its swing-up law derived for ``--swingup-v-max`` (where the
    command has them; with_swingup_cap refuses the two together)."""
    from qubegen.controller.from_design import balance_only
    from qubegen.controller.request import design_request, with_swingup_cap
    spec = design_request(request_from_args(args), params, lin)[1]
    if getattr(args, "balance_only", False):
        spec = balance_only(spec)
    cap = getattr(args, "swingup_v_max", None)
    return spec if cap is None else with_swingup_cap(spec, params, cap)


def design_json(d, variant):
    """The JSON object of ``qubegen design --json``."""
    data = {"method": d.method, "variant": variant, "K": list(d.K),
            "closed_loop_poles": complex_pairs(d.closed_loop_poles),
            "Q": None if d.Q is None else [list(r) for r in d.Q],
            "R": None if d.R is None else d.R[0][0]}
    if d.poles is not None:
        data["poles"] = complex_pairs(d.poles)
    if d.Ts is not None:
        data["Ts"] = d.Ts
    if d.method == "acker":
        data["pole_error"], data["note"] = d.pole_error, d.note or None
    if d.K_i is not None:
        data["K_i"], data["integral_feed"] = d.K_i, d.integral_feed
    return data


def cmd_design(args):
    """``qubegen design``: K by LQR (default, the paper's weights (31)), Ackermann or dLQR."""
    from qubegen.design.placement import format_complex
    from qubegen.controller.request import design_request
    params, lin = load_model(args)
    d, _ = design_request(request_from_args(args), params, lin)
    if args.json:
        print(json.dumps(design_json(d, lin.variant), indent=2))
        return 0
    print(f"{d.method} design, variant {lin.variant}, parameters {params.name}; u = -K (x - x_r)")
    if d.Q is not None:
        print("Q = diag(" + ", ".join(f"{d.Q[i][i]:g}" for i in range(len(d.Q)))
              + f"), R = {d.R[0][0]:g}")
    if d.poles is not None:
        print("requested poles: " + ", ".join(format_complex(z) for z in d.poles))
    print("K = [" + ", ".join(f"{k:.6g}" for k in d.K) + "]")
    if d.K_i is not None:
        print(f"K_i = {d.K_i:.6g} V/(rad s) on z = integral of (theta - theta_r): "
              f"u = -K (x - x_r) - K_i z; reference feed into z {d.integral_feed:.6g} s")
    if d.note:
        print(f"note: {d.note}")
    stable = all((abs(z) < 1) if d.method == "dlqr" else (z.real < 0) for z in d.closed_loop_poles)
    if not stable:
        print("warning: these poles make the closed loop UNSTABLE")
    plane = "z-plane (Ts = 1 ms)" if d.method == "dlqr" else "s-plane"
    rounded = (complex(float(f"{z.real:.6g}"), float(f"{z.imag:.6g}")) for z in d.closed_loop_poles)
    print(f"closed-loop poles ({plane}): " + ", ".join(format_complex(z) for z in rounded))
    return 0


def cmd_simulate(args):
    """``qubegen simulate``: the fixed-step closed loop and its step metrics; exit 1 on a failed
    requirement."""
    from qubegen.sim.metrics import check_requirements, step_metrics
    from qubegen.sim.simulate import SimOptions
    from qubegen.controller.reference import ReferenceController
    from qubegen.sim.closed_loop import closed_loop, plant_for
    params, lin = load_model(args)
    spec = spec_from_args(args, params, lin)
    if args.step is None:  # the paper's step from upright; none while swinging up
        args.step = 0.0 if args.start == "hanging" else math.pi / 2
    options = SimOptions(duration=args.duration, step_size=args.step, noise=args.noise,
                         quantize=args.quantize, seed=args.seed, **_plant_options(args))
    plant = plant_for(_plant_parameters(args, params), lin.variant, lin if args.linear else None,
                      arm_torque=_torque(args.arm_torque, "--arm-torque"))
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
        figures = plot_figures(result, args.plot, title=title)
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


def _report_swingup(args, params, lin, spec, result, fault_bits):
    """``simulate --start hanging``: the catch, not the step; exit 1 unless it succeeded."""
    from qubegen.controller.spec import swingup_cap
    from qubegen.sim.catch import catch_metrics
    if spec.supervisor is None:
        raise QubegenError("--start hanging: expected the whole controller, got a balance-only "
                           "gain (a given --K); design one with --method/--Q/--R instead")
    if args.csv:
        result.to_csv(args.csv)
    catch = catch_metrics(result, spec.supervisor.arm_limit, fault_bits)
    cap = swingup_cap(spec)  # the owner's --swingup-v-max, or the default
    out = sys.stderr if args.csv is not None and _is_stdout(args.csv) else sys.stdout
    if args.json:
        print(json.dumps({"swingup": catch.to_dict(), "variant": lin.variant, "K": list(spec.K),
                          "swingup_v_max": cap, "diverged_at": result.diverged_at, "pass": catch.success}, indent=2),
              file=out)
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
    return 0 if catch.success else 1


def _torque(value, flag, low=-math.inf):
    """A torque flag's value in N m, finite and at least ``low``."""
    if not (math.isfinite(value) and value >= low):
        bound = "a finite torque" if low == -math.inf else f"a finite torque >= {low:g}"
        raise QubegenError(f"{flag}: expected {bound} in N m, got {value!r}")
    return value


def _plant_parameters(args, params):
    """The simulated plant's parameters: ``params`` with ``--coulomb-arm`` as Cr, if given.

    Only the plant changes: the design and the controller's provenance keep
    the parameter set (the linear models have no Coulomb friction anyway).
    """
    if args.coulomb_arm is None:
        return params
    return params.replace(Cr=_torque(args.coulomb_arm, "--coulomb-arm", low=0.0))


def _plant_options(args):
    """The start and the injected plant faults of ``simulate`` as SimOptions fields."""
    import math
    from qubegen.sim.simulate import HANGING
    options = {"end_stops": None if args.end_stops is None else math.radians(args.end_stops),
               "block_time": args.block_arm, "encoder_loss_time": args.encoder_loss}
    if args.start == "hanging":
        options["x0"] = HANGING
    if args.push is not None:
        from qubegen.design.gain import parse_vector
        push = parse_vector(args.push, "--push")
        if len(push) != 2:
            raise QubegenError(f"--push: expected T,DALPHA (s, rad/s), got {args.push!r}")
        options["push"] = push
    return options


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
              f"friction Cr = {_plant_parameters(args, params).Cr:g} N m", file=out)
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


def cmd_paper(args):
    """``qubegen paper``: every number printed in Sections 4-5, the paper's against ours, and
    which unmodelled effects move the simulated Section 5.1 step toward the hardware's eq (33)."""
    from qubegen.identify.paper_gap import paper_gap_table
    from qubegen.paper.reproduction import paper_report
    from qubegen.paper.tables import format_table, report_json
    from qubegen.paper.section51 import section51_runs, section51_table
    report = paper_report()
    runs = section51_runs()
    gap = paper_gap_table()
    if args.json:
        data = report_json(report)
        data["section_5_1"] = [{"variant": r.variant, "plant": r.plant,
                                "metrics": r.metrics.to_dict(), "requirements": r.requirements}
                               for r in runs]
        data["hardware_gap"] = gap.to_json()
        print(json.dumps(data, allow_nan=False, indent=2))
    else:
        print(format_table(report))
        print("Section 5.1 with the printed gain (32), noise and quantization on:")
        print(section51_table(runs))
        print()
        print("The paper's hardware response, eq (33), against unmodelled effects in the plant:")
        print(gap.to_text())
    return 0


def cmd_all(args):
    """``qubegen all``: every stage; exit code 1 when a requirement or a verification
    fails, 2 when a stage could not run on the user's input (the last line says why)."""
    from qubegen.pipeline import run_all
    from qubegen.report.markdown import result_json, summary_table
    request = request_from_args(args)
    derive = "off" if args.no_derive_check else ("full" if args.derive_check else "stamp")
    progress = (lambda line: print(line, file=sys.stderr)) if args.json else print
    result = run_all(args.params, args.variant, args.out, progress=progress, derive=derive,
                     request=request)
    if args.json:
        print(json.dumps(result_json(result), indent=2, allow_nan=False))
    else:
        print()
        print(summary_table(result))
        print()
        print("files: " + ", ".join(str(f) for f in result.files))
        if result.removed:
            print("removed (an earlier run's, not written this time): "
                  + ", ".join(str(f) for f in result.removed))
    if result.errors:
        first = result.errors[0]
        raise QubegenError(f"{first.name}: {first.note}")
    return 0 if result.ok else 1


def _poly_text(coeffs):
    n = len(coeffs) - 1
    terms = []
    for k, c in enumerate(coeffs):
        power = n - k
        if c == 0 and len(coeffs) > 1:
            continue
        mono = "" if power == 0 else ("s" if power == 1 else f"s^{power}")
        terms.append(f"{c:.6g}" + (f" {mono}" if mono else ""))
    return " + ".join(terms).replace("+ -", "- ") or "0"


def _complex_text(re, im):
    return f"{re:.6g}" if im == 0 else f"{re:.6g}{im:+.6g}j"
