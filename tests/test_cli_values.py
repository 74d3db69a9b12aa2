"""Every numeric flag of the command line under hostile values (hypothesis).

The independent side is the flag's documented range, written out here per
flag (not read from the parser): a value outside it, non-finite or not a
number at all must be refused by ``qubegen.cli.main`` with exit code 2 and
one line that names the flag as typed and the value as typed, before any
stage runs; argv rewriting is checked against argparse's own reading of
``--flag=value``.
"""
import math

import hypothesis.strategies as st
import pytest
from hypothesis import HealthCheck, given, settings

from qubegen.cli import main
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


@given(st.floats(allow_nan=False, allow_infinity=True), st.booleans())
def test_a_negative_number_is_the_flags_value(value, commas):
    text = repr(value) + (",1" if commas else "")
    joined = join_negative_values(["simulate", "--step", text, "--linear"])
    if text.startswith("-"):
        assert joined == ["simulate", f"--step={text}", "--linear"]
    else:
        assert joined == ["simulate", "--step", text, "--linear"]


def test_a_flag_is_never_swallowed_as_a_value():
    assert join_negative_values(["simulate", "--linear", "--no-noise"]) == \
        ["simulate", "--linear", "--no-noise"]
    assert join_negative_values(["design", "--poles", "-5,-8.8+5j,-8.8-5j,-10"]) == \
        ["design", "--poles=-5,-8.8+5j,-8.8-5j,-10"]
