"""Every numeric flag of the command line under hostile values (hypothesis).

The independent side is the flag's documented range, written out here per
flag (not read from the parser): a value outside it, non-finite or not a
number at all must be refused by ``qubegen.cli.main`` with exit code 2 and
one line that names the flag as typed and the value as typed, before any
stage runs, and the edges of the range taken. The rewriting of ``--flag
-value`` is checked against argparse's own reading of ``--flag=-value``.
"""
import math

import hypothesis.strategies as st
import pytest
from hypothesis import HealthCheck, given, settings

from qubegen.cli import build_parser, main, value_flags
from qubegen.cli_values import join_negative_values

#: (sub-command and the flags it needs, flag, the values it takes: low, high, integer).
NUMERIC_FLAGS = (
    (["simulate"], "--duration", (0.0, 3600.0, False)),
    (["simulate"], "--step", (-math.pi, math.pi, False)),
    (["simulate"], "--seed", (0, None, True)),
    (["simulate", "--start", "hanging"], "--end-stops", (0.0, 180.0, False)),
    (["simulate", "--start", "hanging"], "--block-arm", (0.0, None, False)),
    (["simulate", "--start", "hanging"], "--encoder-loss", (0.0, None, False)),
    (["simulate"], "--coulomb-arm", (0.0, None, False)),
    (["montecarlo"], "--runs", (1, None, True)),
    (["montecarlo"], "--spread", (0.0, 1.0, False)),
    (["montecarlo"], "--seed", (0, None, True)),
    (["montecarlo"], "--workers", (1, None, True)),
    (["tune"], "--robust", (0, None, True)),
    (["tune"], "--seed", (0, None, True)),
    (["experiment", "multisine", "--out", "-"], "--seed", (0, None, True)),
    (["pil"], "--closed-loop", (0.0, 3600.0, False)),
)

WORDS = st.sampled_from(["nan", "-nan", "inf", "-inf", "", "abc", "1,2", "0x10", "1e"])


def outside(low, high, integer):
    """Numbers outside ``[low, high]`` (below, or above a finite high), as typed."""
    below = (st.integers(max_value=low - 1) if integer
             else st.floats(max_value=low, exclude_max=True, allow_nan=False,
                            allow_infinity=False))
    if high is None:
        return below.map(repr)
    above = st.floats(min_value=high, exclude_min=True, allow_nan=False, allow_infinity=False)
    return st.one_of(below, above).map(repr)


@pytest.mark.parametrize("command, flag, bounds", NUMERIC_FLAGS,
                         ids=[f"{c[0]} {f}" for c, f, _ in NUMERIC_FLAGS])
@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])  # read out every example
@given(data=st.data())
def test_a_bad_number_is_one_line_naming_the_flag_and_the_value(command, flag, bounds, data,
                                                                capsys):
    low, high, integer = bounds
    text = data.draw(st.one_of(WORDS, outside(low, high, integer)), label="value")
    code = main([*command, flag, text])
    err = capsys.readouterr().err
    assert code == 2, (text, err)
    assert err.count("\n") == 1 and "Traceback" not in err
    assert f"--{flag.lstrip('-')}" in err and repr(text) in err, err


PARSER = build_parser()
VALUE_FLAGS = value_flags(PARSER)


@given(st.floats(min_value=-math.pi, max_value=math.pi))
def test_a_negative_number_after_its_flag_reads_as_its_value(value):
    # argparse's own reading of --flag=value is the reference (out-of-range values: above)
    text = repr(value)
    spaced = PARSER.parse_args(join_negative_values(["simulate", "--step", text, "--linear"],
                                                    VALUE_FLAGS))
    assert spaced == PARSER.parse_args(["simulate", f"--step={text}", "--linear"])


def test_a_switch_a_comma_list_and_the_end_of_options():
    assert join_negative_values(["design", "--poles", "-5,-8.8+5j,-8.8-5j,-10"], VALUE_FLAGS) == \
        ["design", "--poles=-5,-8.8+5j,-8.8-5j,-10"]
    assert "--linear" not in VALUE_FLAGS and "--json" not in VALUE_FLAGS
    assert join_negative_values(["simulate", "--linear", "-1"], VALUE_FLAGS) == \
        ["simulate", "--linear", "-1"]  # argparse then says: unrecognized arguments: -1
    argv = ["identify", "--out", "x.toml", "--", "-1.5"]  # a log named -1.5
    assert join_negative_values(argv, VALUE_FLAGS) == argv
    assert PARSER.parse_args(argv).logs == ["-1.5"]


#: (sub-command and the flags it needs, flag, values at the edges of its range, accepted).
EDGE_VALUES = (
    (["simulate"], "--duration", ("0.001", "3600", "1e1")),
    (["simulate"], "--step", (repr(math.pi), repr(-math.pi), "0.00307")),
    (["simulate", "--start", "hanging"], "--end-stops", ("180", "1e-3")),
    (["simulate"], "--arm-torque", ("-0.075", "0")),
    (["simulate"], "--coulomb-arm", ("0",)),
    (["montecarlo"], "--spread", ("0", "0.999")),
    (["montecarlo"], "--runs", ("1",)),
    (["tune"], "--robust", ("0",)),
    (["pil"], "--closed-loop", ("0", "3600")),
)


@pytest.mark.parametrize("command, flag, values", EDGE_VALUES,
                         ids=[f"{c[0]} {f}" for c, f, _ in EDGE_VALUES])
def test_the_edges_of_each_range_are_taken(command, flag, values):
    for text in values:
        args = PARSER.parse_args(join_negative_values([*command, flag, text], VALUE_FLAGS))
        assert getattr(args, flag.lstrip("-").replace("-", "_")) == float(text)
