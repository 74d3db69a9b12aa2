"""The command line's value types: each flag's value checked by argparse where it is typed.

A value out of its range is refused before any stage runs, as ``simulate:
argument --duration: expected ..., got 'nan'`` (one line, exit code 2, by
:class:`qubegen.cli._Parser`): the message names the flag as the user typed
it, not the API field behind it (``SimOptions.duration``), and a bad
``--plot`` is refused before ten seconds of tuning, not after. The stages
check their inputs again, in their own names, for callers of the API.

:func:`join_negative_values` lets a flag take a negative number
(``--arm-torque -0.01``, ``--duration -inf``): argparse alone would read
``-inf`` as an unknown option and say the flag's value is missing.
"""
import argparse
import math


def real(low=-math.inf, high=math.inf, *, above=False, below=False, unit=""):
    """An argparse type: a finite float in ``[low, high]``, open at ``low`` with ``above``, at
    ``high`` with ``below``."""
    def parse(text):
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and (value > low if above else value >= low)
                and (value < high if below else value <= high)):
            raise argparse.ArgumentTypeError(
                f"expected {_range_text(low, high, above, below, unit)}, got {text!r}")
        return value
    return parse


def integer(low=0, high=None):
    """An argparse type: an integer ``>= low`` (and ``<= high``)."""
    def parse(text):
        try:
            value = int(text, 10)
        except ValueError:
            value = None
        if value is None or value < low or (high is not None and value > high):
            bound = f">= {low}" if high is None else f"in [{low}, {high}]"
            raise argparse.ArgumentTypeError(f"expected an integer {bound}, got {text!r}")
        return value
    return parse


def seconds(zero=False):
    """An argparse type: a run time in s, ``> 0`` (``>= 0`` with ``zero``), at most
    :data:`qubegen.sim.simulate.MAX_DURATION`."""
    def parse(text):
        from qubegen.sim.simulate import MAX_DURATION  # 0.1 s of imports: only if given
        return real(0.0, MAX_DURATION, above=not zero, unit="s")(text)
    return parse


def duration(text):
    """An argparse type: a simulated time in s, ``> 0``, a whole number of the simulator's
    samples (``SimOptions.Ts``, 1 ms), at most :data:`qubegen.sim.simulate.MAX_DURATION`."""
    from qubegen.sim.simulate import SimOptions
    value = seconds()(text)
    ts = SimOptions.Ts
    samples = round(value / ts)
    if samples < 1 or abs(samples * ts - value) > 1e-9 * value:
        raise argparse.ArgumentTypeError(
            f"expected a whole number of {ts * 1e3:g} ms samples in s, got {text!r}")
    return value


def name(kind):
    """An argparse type: a non-empty file or folder name (``''`` would be the current folder)."""
    def parse(text):
        if not text:
            raise argparse.ArgumentTypeError(f"expected {kind}, got ''")
        return text
    return parse


def join_negative_values(argv, value_flags):
    """``argv`` with ``--flag -value`` written ``--flag=-value`` where ``--flag`` is one of
    ``value_flags`` (the options that take a value) and ``-value`` is a number.

    A number is anything ``float`` or ``complex`` reads in the first of its
    comma-separated items (``-inf``, ``-1e300``, ``-5,-8.8+5j``): no option
    of qubegen looks like one. A switch (``--linear -1``) and everything after
    ``--`` are left as they are.
    """
    out = []
    for i, arg in enumerate(argv):
        if arg == "--":
            return out + list(argv[i:])
        flag = out[-1] if out else ""
        if flag in value_flags and arg.startswith("-") and _is_number(arg.split(",")[0]):
            out[-1] = f"{flag}={arg}"
        else:
            out.append(arg)
    return out


def _is_number(text):
    for kind in (float, complex):
        try:
            kind(text)
            return True
        except ValueError:
            continue
    return False


def _range_text(low, high, above, below, unit):
    unit = f" {unit}" if unit else ""
    if high == math.inf and low == -math.inf:
        return f"a finite number{' in' + unit if unit else ''}"
    if high == math.inf:
        return f"a finite number {'>' if above else '>='} {low:g}{unit}"
    if low == -math.inf:
        return f"a finite number {'<' if below else '<='} {high:g}{unit}"
    return f"a number in {'(' if above else '['}{low:g}, {high:g}{')' if below else ']'}{unit}"
