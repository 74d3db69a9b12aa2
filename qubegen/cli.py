"""The ``qubegen`` command line: the parser, and :func:`main` over the handlers.

Exit codes: 0 done; 1 a requirement or a verification failed (``simulate``,
``all``); 2 a user error (a :class:`qubegen.errors.QubegenError`, a bad
flag), with one line on stderr, never a traceback; 130 interrupted (Ctrl-C),
with one line; 141 standard output closed by its reader (``| head``), quietly,
as other command-line tools end on SIGPIPE.
"""
import argparse
import math
import os
import sys

from qubegen.cli_values import duration, integer, join_negative_values, name, real, seconds
from qubegen.commands import cmd_all, cmd_analyze, cmd_design, cmd_model, cmd_paper
from qubegen.commands_codegen import cmd_codegen
from qubegen.commands_simulate import cmd_simulate
from qubegen.commands_identify import cmd_experiment, cmd_identify
from qubegen.commands_verify import cmd_montecarlo, cmd_pil, cmd_robustness, cmd_tune
from qubegen.errors import QubegenError
from qubegen.model.eom import EQUILIBRIA, VARIANTS

_JSON_HELP = "print one JSON object instead of the text"


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line and exit code 2."""

    def error(self, message):
        command = self.prog.removeprefix("qubegen").strip()
        raise QubegenError(f"{command}: {message}" if command else message)


def _add_params(p, variants=VARIANTS):
    p.add_argument("--params", metavar="FILE", default=None, type=name("a parameter file"),
                   help="parameter file (TOML) or shipped set name (default: qube_servo2)")
    p.add_argument("--variant", choices=variants, default="quanser",
                   help="model variant (default: quanser)")


def _model_flags(p):
    _add_params(p)
    p.add_argument("--at", choices=EQUILIBRIA, default="upright",
                   help="equilibrium (default: upright)")


def _design_flags(p):
    _add_params(p)
    _add_design(p)


def _swingup_cap_flag(p):
    p.add_argument("--swingup-v-max", type=real(), default=None, metavar="V",
                   help="the swing-up's voltage cap QUBE_SWINGUP_V_MAX in V, the law derived "
                        "for it (default: 10; 1 to V_max = 15): a pendulum heavy for its "
                        "motor may need more; check the arm's travel with montecarlo "
                        "--start hanging first (the README)")


def _simulate_flags(p):
    _design_flags(p)
    _swingup_cap_flag(p)
    p.add_argument("--K", metavar="k1,k2,k3,k4", help="use this gain instead of a design")
    p.add_argument("--step", type=real(-math.pi, math.pi, unit="rad"), default=None,
                   help="step of theta_r in rad at 1 s, |step| <= pi (default: pi/2; 0 from "
                        "hanging)")
    p.add_argument("--duration", type=duration, default=10.0,
                   help="simulated time in s (default: 10)")
    p.add_argument("--noise", action=argparse.BooleanOptionalAction, default=True,
                   help="measurement noise, std 0.001 rad held 10 ms (default: on)")
    p.add_argument("--quantize", action=argparse.BooleanOptionalAction, default=True,
                   help="encoder quantization, 2048 counts/rev (default: on)")
    p.add_argument("--linear", action="store_true", help="simulate the linear model instead")
    p.add_argument("--seed", type=integer(0), default=0, help="noise seed (default: 0)")
    p.add_argument("--csv", metavar="FILE", type=name("a file name or '-'"),
                   help="write the trajectory as CSV ('-': standard output, the text to stderr)")
    p.add_argument("--plot", metavar="DIR", type=name("a folder"),
                   help="write Figures 3 and 4 (from hanging: swingup.png) as PNG into DIR")
    p.add_argument("--start", choices=("upright", "hanging"), default="upright",
                   help="upright (default), or hanging at rest: the swing-up brings it up")
    p.add_argument("--end-stops", type=real(0.0, 180.0, above=True, unit="deg"), metavar="DEG",
                   help="inelastic end stops of the arm at |theta| = DEG (default: none)")
    p.add_argument("--block-arm", type=real(0.0, unit="s"), metavar="T",
                   help="the arm is blocked from T s")
    p.add_argument("--encoder-loss", type=real(0.0, unit="s"), metavar="T",
                   help="both encoders read NaN from T s")
    p.add_argument("--push", metavar="T,DALPHA", help="push the pendulum: DALPHA rad/s at T s")
    p.add_argument("--arm-torque", type=real(unit="N m"), default=0.0, metavar="NM",
                   help="a constant disturbance torque on the arm, N m (default: 0)")
    p.add_argument("--coulomb-arm", type=real(0.0, unit="N m"), default=None, metavar="NM",
                   help="the arm's Coulomb friction torque Cr, N m (default: the parameter set's)")


def _codegen_flags(p):
    _design_flags(p)
    _swingup_cap_flag(p)
    p.add_argument("--K", metavar="k1,k2,k3,k4", help="use this gain instead of a design")
    p.add_argument("--float", action="store_true", help="single precision (qube_real_t = float)")
    p.add_argument("--out", metavar="DIR", required=True, type=name("a folder"),
                   help="directory for qube_controller.h/.c")
    p.add_argument("--build", action="store_true", help="also compile it with cffi into build/")
    p.add_argument("--allow-unstable", action="store_true",
                   help="generate even a gain that does not stabilize the linear model")
    p.add_argument("--balance-only", action="store_true",
                   help="the balance controller alone (default: swing-up, balance, supervisor)")


def _all_flags(p):
    _add_params(p, variants=("quanser", "rigid"))
    _add_design(p)
    p.add_argument("--K", metavar="k1,k2,k3,k4", help="use this gain instead of a design")
    p.add_argument("--out", metavar="DIR", default="out", type=name("a folder"),
                   help="output folder (default: out); it keeps only this run's files")
    check = p.add_mutually_exclusive_group()
    check.add_argument("--derive-check", action="store_true",
                       help="re-derive the model to check generated/ (default: check its stamp)")
    check.add_argument("--no-derive-check", action="store_true",
                       help="do not check generated/")


def _gain_flags(p):
    _design_flags(p)
    p.add_argument("--K", metavar="k1,k2,k3,k4", help="use this gain instead of a design")


def _robustness_flags(p):
    _gain_flags(p)
    p.add_argument("--plot", metavar="DIR", type=name("a folder"),
                   help="write loop_gain.png and disk_margin.png into DIR")


def _montecarlo_flags(p):
    _gain_flags(p)
    _swingup_cap_flag(p)
    p.add_argument("--runs", type=integer(1), default=1000,
                   help="perturbed pendulums (default: 1000)")
    p.add_argument("--spread", type=real(0.0, 1.0, below=True), default=0.1,
                   help="largest relative change of each parameter but g (default: 0.1)")
    p.add_argument("--start", choices=("upright", "hanging"), default="upright",
                   help="where each run starts (default: upright, the pi/2 step at 1 s)")
    p.add_argument("--seed", type=integer(0), default=0, help="seed of the draws and the noise")
    p.add_argument("--workers", type=integer(1), default=None,
                   help="worker processes (default: one per core)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on this dask.distributed scheduler (tcp://host:8786)")
    p.add_argument("--plot", metavar="FILE", type=name("a file name"),
                   help="write the histograms as PNG")


def _tune_flags(p):
    _add_params(p, variants=("quanser", "rigid"))
    p.add_argument("--requirements", metavar="FILE", default=None, type=name("a file name"),
                   help="requirements and targets (TOML; default: qubegen/data/requirements.toml)")
    p.add_argument("--robust", type=integer(0), default=0, metavar="N",
                   help="take the worst case over N perturbed pendulums (+-10 %%; default 0)")
    p.add_argument("--method", choices=("gradient", "derivative-free"), default="gradient",
                   help="gradient (CasADi surrogate and dK/dQ) or SciPy's differential evolution")
    p.add_argument("--seed", type=integer(0), default=0,
                   help="seed of the noise, pendulums and search")
    p.add_argument("--plot", metavar="FILE", type=name("a file name"),
                   help="write the settling-time/voltage front as PNG")


def _experiment_flags(p):
    p.add_argument("kind", choices=("free-swing", "staircase", "multisine"),
                   help="free swing (motor off), voltage staircase, or multisine (hanging)")
    p.add_argument("--params", metavar="FILE", default=None, type=name("a parameter file"),
                   help="the prior the signal is checked on (default: qube_servo2)")
    p.add_argument("--out", metavar="FILE", required=True, type=name("a file name or '-'"),
                   help="the CSV of voltages at 1 kHz ('-': standard output)")
    p.add_argument("--seed", type=integer(0), default=0,
                   help="the multisine's phases (default: 0)")


def _identify_flags(p):
    p.add_argument("logs", nargs="+", metavar="LOG", type=name("a log file"),
                   help="logged runs: CSV with t, V_m, theta, alpha (as simulate --csv writes)")
    p.add_argument("--params", metavar="PRIOR", default=None, type=name("a parameter file"),
                   help="the prior parameter set (default: qube_servo2)")
    p.add_argument("--out", metavar="FILE.toml", required=True, type=name("a file name"),
                   help="the identified parameter file (every command takes it)")
    p.add_argument("--plot", metavar="FILE", type=name("a file name"),
                   help="write the validation figure as PNG")


def _pil_flags(p):
    p.add_argument("--target", default="all", choices=("cortex-m4f", "atmega328p", "all"),
                   help="emulated microcontroller (default: all)")
    p.add_argument("--build", default="all", choices=("float", "double", "all"),
                   help="qube_real_t (default: every build the target has)")
    p.add_argument("--closed-loop", type=seconds(zero=True), default=10.0, metavar="S",
                   help="closed-loop seconds on the emulator (default 10; 0: none)")
    p.add_argument("--install", action="store_true",
                   help="install missing cross tools with apt-get (root only)")


_EXIT_1 = "; exit code 1 when a requirement {}fails, 2 on a user error."
#: (name, help, description or None, flags, handler), in the order of ``qubegen --help``.
SUBCOMMANDS = (
    ("model", "linear model A, B, C and open-loop poles", None, _model_flags, cmd_model),
    ("analyze", "controllability, G(s), Smith-McMillan form, poles, zeros", None, _add_params,
     cmd_analyze),
    ("design", "state-feedback gain K by LQR, Ackermann, discrete LQR or LQI", None, _design_flags,
     cmd_design),
    ("simulate", "fixed-step closed loop with filters, noise, quantization",
     "Simulate the closed loop" + _EXIT_1.format("of the paper's Section 5 "), _simulate_flags,
     cmd_simulate),
    ("codegen", "render the C99 controller of a design", None, _codegen_flags, cmd_codegen),
    ("paper", "the paper-reproduction report (Sections 4-5)", None, lambda p: None, cmd_paper),
    ("robustness", "margins of the sampled-data loop and the sensitivity of K", None,
     _robustness_flags, cmd_robustness),
    ("montecarlo", "perturbed pendulums in C on every core (or a Dask cluster)",
     "Run perturbed pendulums on the C batch engine; exit code 1 when not every run succeeds",
     _montecarlo_flags, cmd_montecarlo),
    ("tune", "LQR weights that meet the requirements with margin, on the sampled-data loop",
     "Tune the diagonal of Q (R = 1) against the requirements; exit code 1 when a target "
     "is missed", _tune_flags, cmd_tune),
    ("experiment", "an input signal to play on your pendulum, for identify", None,
     _experiment_flags, cmd_experiment),
    ("identify", "fit the model to your logged runs; write a parameter file",
     "Fit the model to logged runs; exit code 1 when the fit did not converge",
     _identify_flags, cmd_identify),
    ("pil", "the C controller on emulated microcontrollers: bit-exactness, size, cycles",
     "Cross-compile the controller, run it under QEMU (Cortex-M4F) and simavr (ATmega328P), "
     "compare with the host build; exit code 1 when not bit-exact", _pil_flags, cmd_pil),
    ("all", "every stage: model, design, simulation, C, verification, report",
     "Every stage on one pendulum and design" + _EXIT_1.format("or a verification "),
     _all_flags, cmd_all),
)


def build_parser():
    """The argument parser of every subcommand (:data:`SUBCOMMANDS`)."""
    import qubegen
    parser = _Parser(prog="qubegen", description=qubegen.__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"qubegen {qubegen.__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, summary, description, add_flags, handler in SUBCOMMANDS:
        p = sub.add_parser(name, help=summary, description=description or summary)
        add_flags(p)
        json_help = _JSON_HELP + (" (progress to stderr)" if name == "all" else "")
        p.add_argument("--json", action="store_true", help=json_help)
        p.set_defaults(handler=handler)
    return parser


def _add_design(p):
    p.add_argument("--method", choices=("lqr", "acker", "dlqr", "lqi"), default="lqr",
                   help="design method (default: lqr with the paper's weights (31)); lqi: LQR "
                        "with integral action on the arm error")
    p.add_argument("--Q", metavar="q1,q2,q3,q4[,qi]",
                   help="diagonal of Q (default: 15,4,0.5,0.2); with lqi a fifth entry weighs "
                        "the integral z (default: 10)")
    p.add_argument("--R", metavar="r", help="input weight R (default: 1)")
    p.add_argument("--poles", metavar="p1,p2,...",
                   help="poles for acker, e.g. -5,-8.8+5j,-8.8-5j,-10 (the default, eq (28))")


def value_flags(parser):
    """The option strings, in every sub-command, that take a value (argparse's ``nargs`` not 0).

    argparse lists a parser's actions only in its private ``_actions``.
    """
    flags = set()
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                flags |= value_flags(sub)
        elif action.option_strings and action.nargs != 0:
            flags.update(action.option_strings)
    return frozenset(flags)


def main(argv=None):
    """Run the CLI; returns the exit code (see the module docstring)."""
    try:
        parser = build_parser()
        argv = join_negative_values(sys.argv[1:] if argv is None else list(argv),
                                    value_flags(parser))
        args = parser.parse_args(argv)
        return args.handler(args)
    except QubegenError as exc:
        print(f"qubegen: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("qubegen: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away: point stdout at /dev/null so the interpreter's
        # final flush does not fail again on the closed pipe
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
