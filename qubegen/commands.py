"""The handlers of the ``qubegen`` subcommands: each reads its parsed flags, calls the API, prints.

:mod:`qubegen.cli` parses the command line and maps each subcommand to one
``cmd_*`` function here or in ``commands_codegen``, ``commands_simulate``,
``commands_verify`` and ``commands_identify`` (which share this module's
helpers: the model, the spec and the folders the flags name); every handler
returns the exit code (0 done, 1 a requirement or a verification failed)
and raises :class:`QubegenError` for a user error (exit code 2, one line).
"""
import json
import sys

import numpy as np

from qubegen.errors import QubegenError


def complex_pairs(values):
    """Complex numbers as ``[real, imag]`` pairs, for JSON."""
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


def gain_flags(args):
    """The gain as the user asked for it, for messages: ``--K 0.0,43.6,...``, ``--R 4``, or
    the paper's design when no flag was given."""
    return request_from_args(args).flags() or "the paper's LQR design (no --K, --method, --Q, --R)"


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


def folder_flag(path, flag, make=True):
    """The folder a ``flag`` names (made if missing and ``make``), or one line naming the flag.

    ``make=False`` only checks, so that a command can refuse a bad folder before it writes
    anything else.
    """
    from pathlib import Path
    if not str(path):
        raise QubegenError(f"{flag}: expected a folder, got ''")
    folder = Path(path)
    if folder.is_symlink() and not folder.exists():
        raise QubegenError(f"{flag}: expected a folder, got {path!r}, a dangling symbolic link")
    if folder.exists() and not folder.is_dir():
        raise QubegenError(f"{flag}: expected a folder, got {path!r}, which is not a folder")
    if make:
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise QubegenError(f"{flag}: expected a writable folder, got {path!r} "
                               f"({exc.strerror})") from exc
    return folder


def file_flag(path, flag):
    """``path`` if a ``flag`` can write a file there, else one line naming the flag: checked
    before the work, not after ten seconds of it.

    A path that is a folder is refused, and one below a file (``afile/x.png``);
    missing folders are left to :mod:`qubegen.fileio`, which makes them.
    """
    from pathlib import Path
    target = Path(path)
    if target.is_dir():
        raise QubegenError(f"{flag}: expected a file name, got {path!r}, which is a folder")
    ancestor = next(p for p in target.absolute().parents if p.exists())
    if not ancestor.is_dir():
        raise QubegenError(f"{flag}: expected a file name, got {path!r}, below {str(ancestor)!r}, "
                           f"which is not a folder")
    return path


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
