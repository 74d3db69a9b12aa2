"""Fixtures shared by the test modules."""
from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parent.parent / "qubegen" / "data"


@pytest.fixture
def weak_long_pendulum(tmp_path):
    """The 24 cm pendulum on a motor 10 % weaker (kt = km x 0.9), as a parameter file.

    The swing-up law at the default 10 V does not bring it up, at 11 V it does
    (the README's motor-to-gravity table): the case of the swing-up cap advice.
    """
    text = (DATA / "long_pendulum.toml").read_text()
    weak = text.replace("kt = 0.042 ", "kt = 0.0378 ").replace("km = 0.042 ", "km = 0.0378 ")
    assert weak.count("0.0378") == 2
    path = tmp_path / "weak_long.toml"
    path.write_text(weak)
    return path
