"""Fixtures shared by the test modules."""
from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parent.parent / "qubegen" / "data"


@pytest.fixture
def weak_long_pendulum(tmp_path):
    """The 24 cm pendulum on a motor 15 % weaker (kt = km x 0.85), as a parameter file.

    Its motor-to-gravity torque ratio is 0.90 at 10 V: the swing-up law (its
    heavy-pendulum ratios) does not bring it up at the default 10 V, at 11 V
    it does: the case of the swing-up cap advice.
    """
    text = (DATA / "long_pendulum.toml").read_text()
    weak = text.replace("kt = 0.042 ", "kt = 0.0357 ").replace("km = 0.042 ", "km = 0.0357 ")
    assert weak.count("0.0357") == 2
    path = tmp_path / "weak_long.toml"
    path.write_text(weak)
    return path
