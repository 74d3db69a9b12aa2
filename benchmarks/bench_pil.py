"""Benchmark: the whole controller on emulated microcontrollers (processor-in-the-loop).

Per target and build (Cortex-M4F float and double under QEMU mps2-an386,
ATmega328P float under simavr at 16 MHz): flash (.text + .data), RAM
(.data + .bss with the controller's state, + the stack), the worst
``qube_ctrl_step`` per mode (balance, swing-up, fault: exact cycles on the
ATmega328P, exact instruction counts on the Cortex-M4F) over the hostile
corpus, the swing-up and fault sequences and the 10-s closed loop from
hanging, the worst step's share of a 1 ms period, the largest voltage
difference against the host build, and the verdict. Without the cross
tools it prints one line and exits 0.

Run from the repository root: ``python benchmarks/bench_pil.py [--closed-loop S]``.
"""
import argparse
import time

from qubegen.pil.report import pil_report
from qubegen.pil.table import table_text
from qubegen.pil.targets import TARGETS, install_command, missing_tools


def main():
    """Build, run and measure every target and build; print the table and the per-mode lines."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--closed-loop", type=float, default=10.0, metavar="S",
                        help="closed loop from hanging on the emulator, s (default 10)")
    parser.add_argument("--probe-pairs", type=int, default=4000,
                        help="operand pairs of the arithmetic probe (default 4000; 0: none)")
    args = parser.parse_args()
    missing = [name for name in TARGETS if missing_tools(name)]
    if missing:
        print(f"qubegen PIL benchmark skipped: cross tools missing for {', '.join(missing)} "
              f"({install_command(missing)})")
        return
    reports = []
    start = time.perf_counter()
    for name, target in TARGETS.items():
        for build in target.builds:
            reports.append(pil_report(name, build, closed_loop_s=args.closed_loop,
                                      probe_pairs=args.probe_pairs))
    seconds = time.perf_counter() - start
    print(f"qubegen PIL: the whole controller, {args.closed_loop:g} s closed loop from hanging "
          f"per build ({seconds:.1f} s wall in all)")
    print(table_text(reports))
    print("worst step per mode in cycles (ATmega328P) or instructions (Cortex-M4F); of 1 ms: "
          "the worst step at 16 MHz (ATmega328P) or 25 MHz, one cycle per instruction "
          "(Cortex-M4F, a lower bound)")
    for r in reports:
        modes = ", ".join(f"{mode} {count} ({100 * r.period_share_of(count):.1f} %, median "
                          f"{median})" for mode, (count, _, median) in r.by_mode.items())
        print(f"  {r.target} {r.build}: {modes}; 1 kHz fits with margin: "
              f"{'yes' if r.fits else 'NO'}")


if __name__ == "__main__":
    main()
