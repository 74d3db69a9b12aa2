"""``python -m qubegen.pil``: the PIL report (``make pil``; ``qubegen pil`` once wired).

    python -m qubegen.pil --target cortex-m4f|atmega328p|all [--build float|double|all]
                          [--json] [--closed-loop S] [--install]

Prints the table and each report (or, with ``--json``, a JSON list of the
report dicts, one per target and build). Without the cross tools it prints
the one install command and exits 2; ``--install`` runs it first when this
is root on a system with apt-get.
"""
import argparse
import json
import os
import shutil
import subprocess
import sys

from qubegen.errors import QubegenError
from qubegen.pil.report import pil_report
from qubegen.pil.table import table_text
from qubegen.pil.targets import TARGETS, get_target, install_command, missing_tools


def main(argv=None):
    """Parse the flags, run and print the reports; exit code 0 ok (bit-exact or bounded), 1 differs, 2 error."""
    parser = argparse.ArgumentParser(prog="python -m qubegen.pil",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--target", default="all", choices=(*TARGETS, "all"))
    parser.add_argument("--build", default="all", choices=("float", "double", "all"),
                        help="qube_real_t (default: every build the target has)")
    parser.add_argument("--json", action="store_true", help="a JSON list of report dicts")
    parser.add_argument("--closed-loop", type=float, default=10.0, metavar="S",
                        help="closed-loop seconds on the emulator (default 10; 0: none)")
    parser.add_argument("--install", action="store_true",
                        help="install missing cross tools with apt-get (root only)")
    args = parser.parse_args(argv)
    targets = list(TARGETS) if args.target == "all" else [args.target]
    try:
        _ensure_tools(targets, args.install)
        jobs = [(t, b) for t in targets for b in get_target(t).builds
                if args.build in ("all", b)]
        if not jobs:
            raise QubegenError(f"--build {args.build}: {args.target} has no such build")
        reports = [pil_report(t, b, closed_loop_s=args.closed_loop) for t, b in jobs]
    except QubegenError as exc:
        print(f"qubegen pil: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    if args.json:
        print(json.dumps([r.to_json() for r in reports], indent=2))
    else:
        print(table_text(reports))
        for report in reports:
            print()
            print(report.to_text())
    return 0 if all(r.verdict != "DIFFERS" for r in reports) else 1


def _ensure_tools(targets, install):
    """Install what is missing (``install``, root, apt-get) or fail with the one command."""
    missing = [t for t in targets if missing_tools(t)]
    if not missing:
        return
    command = install_command(missing)
    if install and os.geteuid() == 0 and shutil.which("apt-get"):
        env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
        for step in ("apt-get update", command):
            if subprocess.run(step.split(), env=env).returncode != 0:
                raise QubegenError(f"'{step}' failed")
        missing = [t for t in targets if missing_tools(t)]
        if not missing:
            return
    raise QubegenError(f"cross tools missing for {', '.join(missing)}; install them with: "
                       f"{'sudo ' if os.geteuid() != 0 else ''}{command}")


if __name__ == "__main__":
    sys.exit(main())
