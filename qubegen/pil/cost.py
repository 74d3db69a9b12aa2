"""What the controller costs on a target: flash, RAM, stack and the time of a step.

* **Size**: the firmware and its baseline (the same harness around a
  controller that computes nothing, :mod:`qubegen.pil.firmware`) are
  measured with the cross ``size`` (Berkeley format: ``text`` is code and
  read-only data, ``data`` initialised RAM, whose initial values also take
  flash, ``bss`` zeroed RAM); the difference is the controller with every
  library routine it pulls in (``fmod``, the soft-float routines, newlib's
  ``errno`` data). The controller's state, ``qube_ctrl_t``, is the caller's:
  its size comes from the harness's ``pil_ctrl`` symbol.
* **Stack**: :func:`static_stack_bound` adds the ``-fstack-usage`` frames of
  the controller's own functions along their call graph (from the object's
  call relocations); library routines have no ``.su`` (they are prebuilt),
  so the harness also paints the free stack before every step and reports
  the deepest byte changed. The report takes the larger.
* **Time**: the harness reads a counter just before and after
  ``qube_ctrl_step`` and once around nothing (the overhead). On the
  ATmega328P the counter is Timer1 on the core clock, so the difference is
  the exact cycle count (simavr times every instruction and the timer by
  the cycle). QEMU does not model the Cortex-M4's DWT cycle counter (reads
  as 0); under ``-icount shift=10`` every instruction advances QEMU's
  virtual clock by 1024 ns, so the 25 MHz SysTick advances 25.6 ticks per
  instruction and :func:`step_count` recovers the exact count of executed
  instructions by rounding. An instruction count is not a cycle count: on
  a Cortex-M4 most data-processing and single-precision VFP instructions
  take 1 cycle, loads 2 (1 when pipelined), taken branches 2 to 4,
  ``vdiv.f32`` 14, plus flash wait states, so the cycles are at least the
  instructions and typically some tens of per cent more.
"""
import re
import subprocess

import numpy as np

from qubegen.controller.spec import (FLAG_BAD_INPUT, FLAG_BALANCING, FLAG_FAULT,
                                     FLAG_OUT_OF_WINDOW, FLAG_SWINGING)
from qubegen.pil.targets import ICOUNT_SHIFT, SYSTICK_NS, PilError, get_target

#: Relocation types of a call or tail call, per target.
_CALL_RELOCATIONS = {
    "cortex-m4f": ("R_ARM_THM_CALL", "R_ARM_THM_JUMP24", "R_ARM_CALL", "R_ARM_JUMP24"),
    "atmega328p": ("R_AVR_CALL", "R_AVR_13_PCREL"),
}
#: C99 <math.h> functions: a call to one without the ``f`` suffix in a
#: float build is double-precision arithmetic.
_MATH_FUNCTIONS = frozenset(
    "fabs fmod sqrt sin cos tan asin acos atan atan2 sinh cosh tanh exp exp2 expm1 log log2 "
    "log10 log1p pow floor ceil round trunc rint nearbyint lround lrint fmin fmax fdim "
    "copysign hypot cbrt remainder remquo modf frexp ldexp scalbn nextafter erf erfc tgamma "
    "lgamma ilogb logb fma".split())
#: libgcc's double routines: the ARM EABI names (__aeabi_dadd, __aeabi_f2d,
#: __aeabi_i2d ...) and the generic ones (__adddf3, __extendsfdf2, __fixdfsi ...).
SOFT_DOUBLE = re.compile(r"^__aeabi_(d\w+|\w+2d)$"
                         r"|^__(add|sub|mul|div|neg|eq|ne|lt|le|gt|ge|unord|cmp)df[23]$"
                         r"|^__(extendsfdf2|truncdfsf2)$|^__fix(uns)?df[sdt]i$"
                         r"|^__float(un)?[sdt]idf$")


def section_sizes(target, elf):
    """``{"text", "data", "bss"}`` bytes of ``elf`` (or an object) by the cross ``size``."""
    target = get_target(target)
    words = _tool(target, "size", str(elf)).splitlines()[1].split()
    return {"text": int(words[0]), "data": int(words[1]), "bss": int(words[2])}


def symbol_size(target, elf, name):
    """Size in bytes of the symbol ``name`` in ``elf`` (``nm -S``).

    Raises
    ------
    PilError
        If the symbol is not there.
    """
    for line in _tool(get_target(target), "nm", "-S", str(elf)).splitlines():
        words = line.split()
        if len(words) == 4 and words[3] == name:
            return int(words[1], 16)
    raise PilError(f"{elf}: no symbol {name!r} with a size")


def stack_usage(path):
    """``{function: bytes}`` from a ``-fstack-usage`` file.

    Its lines are ``file:line:col:function<TAB>bytes<TAB>kind``.

    Raises
    ------
    PilError
        If a function's usage is not ``static`` (a variable-length frame
        has no bound).
    """
    usage = {}
    for line in open(path, encoding="utf-8").read().splitlines():
        where, size, kind = line.split("\t")
        if kind.strip() != "static":
            raise PilError(f"{path}: {where} has a {kind.strip()} stack frame, no static bound")
        usage[where.rsplit(":", 1)[1]] = int(size)
    return usage


def call_graph(target, obj):
    """``{function: set of callees}`` of an object compiled with ``-ffunction-sections``.

    Read from ``objdump -dr``: every call-type relocation inside a
    function's section names a callee (a function symbol, or the section
    ``.text.NAME`` of a static one); branches within the function are not calls.
    """
    target = get_target(target)
    kinds = _CALL_RELOCATIONS[target.name]
    graph = {}
    current = None
    for line in _tool(target, "objdump", "-dr", str(obj)).splitlines():
        header = re.match(r"^[0-9a-f]+ <([^>]+)>:$", line)
        if header:
            current = header.group(1)
            graph[current] = set()
            continue
        words = line.split()
        if current is not None and len(words) == 3 and words[1] in kinds:
            callee = re.sub(r"\+0x[0-9a-f]+$", "", words[2])
            callee = callee[len(".text."):] if callee.startswith(".text.") else callee
            if callee != current:
                graph[current].add(callee)
    return graph


def static_stack_bound(usage, graph, root="qube_ctrl_step"):
    """Worst stack of ``root`` over its call graph from the ``-fstack-usage`` frames.

    Returns
    -------
    (int, list of str)
        The bound in bytes (the frames of the compiled functions on the
        deepest path; on AVR a frame includes its return address), and the
        callees without a frame size (library routines), which the painted
        measurement covers.
    """
    unknown = set()

    def bound(name, path):
        if name not in usage:
            unknown.add(name)
            return 0
        if name in path:
            raise PilError(f"{name}: recursive call graph, no static stack bound")
        callees = graph.get(name, ())
        return usage[name] + max((bound(c, path | {name}) for c in callees), default=0)

    return bound(root, frozenset()), sorted(unknown)


def counter_count(target, ticks):
    """The instructions (Cortex-M4F) or cycles (ATmega328P) of a raw tick count."""
    target = get_target(target)
    if target.name == "cortex-m4f":
        # 2**ICOUNT_SHIFT ns per instruction, SYSTICK_NS per tick: the
        # tick count is within one tick of 25.6 n, so rounding gives n
        return round(ticks * SYSTICK_NS / 2 ** ICOUNT_SHIFT)
    return int(ticks)


def step_count(target, ticks, greeting):
    """Instructions or cycles of a measured step: its ticks less the empty measurement.

    Raises
    ------
    PilError
        If the counter overflowed (``0xffffffff``: an AVR step of 65,536
        cycles or more).
    """
    if ticks == 0xFFFFFFFF:
        raise PilError(f"{get_target(target).name}: the step counter overflowed "
                       f"(a step of 65536 cycles or more)")
    return counter_count(target, ticks) - counter_count(target, greeting.ticks_empty)


def calibration_error(target, greeting, nops=500):
    """Measured minus true count of ``nops`` no-op instructions (0: the counter is exact).

    The harness times ``nops`` and ``2 nops`` nops in code of one shape, so
    the difference of the two counts is the nops' alone.
    """
    once, twice = greeting.ticks_nops
    return counter_count(target, twice) - counter_count(target, once) - nops


def double_precision_uses(target, obj):
    """Double-precision arithmetic in a Cortex-M4F object: the reasons it is not single-only.

    Returns
    -------
    list of str
        Each undefined symbol that is a libgcc double routine
        (``__aeabi_d*``, ``__aeabi_f2d`` ...) or a double ``<math.h>``
        function (``fmod`` where the float build calls ``fmodf``), and each
        disassembled instruction with a ``.f64`` type (``vadd.f64``,
        ``vcvt.f64.f32``: none exists on the FPv4-SP, so the compiler
        would call the library instead). Empty for a clean float build.
    """
    target = get_target(target)
    found = []
    for line in _tool(target, "nm", "-u", str(obj)).splitlines():
        name = line.split()[-1]
        if SOFT_DOUBLE.match(name) or name in _MATH_FUNCTIONS:
            found.append(f"call {name}")
    for line in _tool(target, "objdump", "-d", str(obj)).splitlines():
        if re.search(r"\tv[\w.]*\.f64\b", line):
            found.append(line.strip())
    return found


def _tool(target, name, *args):
    program = target.tool(name)
    try:
        out = subprocess.run([program, *args], capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise PilError(f"{program}: cannot run it ({exc}): {target.install_command()}") from None
    if out.returncode != 0:
        raise PilError(f"{program} {' '.join(args)} failed: {out.stderr.strip()}")
    return out.stdout


#: The controller's modes a step is counted in, by the status it leaves:
#: the fault's steps are the latching one and the latched ones; out of
#: window is the balance-only controller's.
MODES = (("balance", FLAG_BALANCING), ("swing-up", FLAG_SWINGING), ("fault", FLAG_FAULT),
         ("bad input", FLAG_BAD_INPUT), ("out of window", FLAG_OUT_OF_WINDOW))


def worst_by_mode(counts, status):
    """``{mode: (worst count, its index, median count)}`` of each mode that occurs.

    Parameters
    ----------
    counts : array_like of int
        Instructions or cycles per step.
    status : array_like of int
        The status after each step.
    """
    counts = np.asarray(counts, dtype=np.int64)
    status = np.asarray(status, dtype=np.int64)
    worst = {}
    for name, bit in MODES:
        where = np.flatnonzero(status & bit)
        if where.size:
            i = int(where[np.argmax(counts[where])])
            worst[name] = (int(counts[i]), i, int(np.median(counts[where])))
    return worst
