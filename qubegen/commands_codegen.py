"""The handler of ``qubegen codegen``: render the C controller, check it, optionally build it.

Before it writes, the gain is checked on the linear model (a closed loop
that overflows or is unstable is refused). After it writes, the whole
controller's swing-up is tried on the nominal pendulum (the run of
``qubegen simulate --start hanging``, on a nonlinear variant): an owner who
brings a pendulum the law cannot bring up hears so before flashing, on
stderr with the way out (with ``--json``, in its ``swingup_check``).
"""
import json
import sys

import numpy as np

from qubegen.commands import complex_pairs, folder_flag, gain_flags, load_model, spec_from_args
from qubegen.controller.spec import swingup_cap
from qubegen.errors import QubegenError


def cmd_codegen(args):
    """``qubegen codegen``: render (and optionally build) the C controller of a design."""
    from qubegen.codegen.render import render_controller
    params, lin = load_model(args)
    spec = spec_from_args(args, params, lin)
    folder_flag(args.out, "--out", make=False)  # refused before any work
    with np.errstate(over="ignore", invalid="ignore"):  # overflow is refused just below
        closed_loop = lin.A - lin.B @ np.array(spec.K)[None, :]
    if not np.all(np.isfinite(closed_loop)):
        raise QubegenError(f"{gain_flags(args)}: expected gains whose closed loop A - BK is "
                           f"finite, got K = {list(spec.K)} (A - BK overflows double precision)")
    poles = np.linalg.eigvals(closed_loop)
    if max(poles.real) >= 0 and not args.allow_unstable:
        raise QubegenError(
            f"{gain_flags(args)}: expected a stable closed loop A - BK on the linear model, got "
            "poles "
            + ", ".join(f"{z:.4g}" for z in poles)
            + " (pass --allow-unstable to generate it anyway)")
    real = "float" if args.float else "double"
    paths = render_controller(spec, folder_flag(args.out, "--out"), real)
    built = None
    if args.build:
        from qubegen.codegen.build import build_controller
        built = build_controller(spec, real).__file__
    check, advice = _swingup_check(params, lin.variant, spec)
    if args.json:
        print(json.dumps({"files": [str(p) for p in paths], "K": list(spec.K), "real": real,
                          "closed_loop_poles": complex_pairs(poles), "built": built,
                          "swingup_check": None if check is None else
                          {**check.to_dict(), "swingup_v_max": swingup_cap(spec),
                           "advice": advice}}, indent=2))
        return 0
    for path in paths:
        print(f"wrote {path}")
    print("K = [" + ", ".join(f"{k:.6g}" for k in spec.K) + f"] ({real}), u = -K (x - x_r)")
    if built:
        print(f"built {built} (gcc -std=c99 -Wall -Wextra -Werror)")
    if check is not None:
        ok, text = swingup_check_text(check, params, spec, advice)
        print(text, file=sys.stdout if ok else sys.stderr)
    elif spec.supervisor is not None:
        print(f"swing-up check skipped: variant {lin.variant!r} is the linear eq (23) about "
              "upright, which cannot start from hanging (check with --variant quanser)")
    return 0


def _swingup_check(params, variant, spec):
    """The nominal run from hanging and, if it failed, the cap advice's sentence:
    ``(catch, advice)``; ``advice`` is None after a success.

    ``(None, None)`` for a balance-only spec and for a linear variant (no run from hanging).
    """
    from qubegen.model.eom import NONLINEAR_VARIANTS
    from qubegen.sim.catch import cap_advice, cap_advice_text, nominal_swingup
    if spec.supervisor is None or variant not in NONLINEAR_VARIANTS:
        return None, None
    check = nominal_swingup(params, variant, spec)
    if check.success:
        return check, None
    return check, cap_advice_text(cap_advice(params, variant, spec), spec)


def swingup_check_text(catch, params, spec, advice):
    """One line on the nominal run from hanging, and whether it succeeded: ``(ok, text)``.

    ``advice`` is :func:`qubegen.sim.catch.cap_advice_text`'s sentence for a failed run.
    """
    run = (f"swing-up check (nominal {params.name}, 10 s from hanging, noise and quantization, "
           f"swing-up cap {swingup_cap(spec):g} V)")
    if catch.success:
        return True, (f"{run}: caught at {catch.catch_time:.3g} s, "
                      f"{catch.final_deviation_deg:.2g} deg from upright at the end, "
                      f"peak |theta| {catch.max_abs_theta:.3g} rad")
    why = "; ".join(catch.failures())
    return False, f"warning: {run}: {why}; {advice}"
