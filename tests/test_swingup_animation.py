"""The swing-up GIF: geometry against sympy.physics.mechanics' frames, frames, colours, bytes."""
import math
from types import SimpleNamespace

import numpy as np
import pytest
import sympy as sp
import sympy.physics.mechanics as me

pytest.importorskip("PIL")
from PIL import Image  # noqa: E402

from qubegen.controller.spec import FLAG_BALANCING, FLAG_SWINGING  # noqa: E402
from qubegen.errors import QubegenError  # noqa: E402
from qubegen.model.params import load_parameters  # noqa: E402
from qubegen.report import swingup_animation as anim  # noqa: E402


def _mechanics_points(theta, alpha, Lr, Lp):
    """Arm tip and pendulum end by rotating frames: theta about z, then alpha about the arm."""
    th, al = sp.symbols("theta alpha")
    N = me.ReferenceFrame("N")
    A = N.orientnew("A", "Axis", [th, N.z])
    B = A.orientnew("B", "Axis", [al, A.x])
    tip = Lr * A.x
    end = tip - Lp * B.z  # hanging (alpha = 0) straight down
    values = {th: theta, al: alpha}
    as_array = [[float(v.dot(axis).subs(values)) for axis in (N.x, N.y, N.z)] for v in (tip, end)]
    return np.array(as_array[0]), np.array(as_array[1])


@pytest.mark.parametrize("theta, alpha", [(0.0, 0.0), (0.3, math.pi), (-1.1, 2.0), (2.5, -0.7)])
def test_points_match_rotated_frames(theta, alpha):
    tip, end = anim.pendulum_points(np.array([theta]), np.array([alpha]), 0.085, 0.129)
    want_tip, want_end = _mechanics_points(theta, alpha, 0.085, 0.129)
    np.testing.assert_allclose(tip[0], want_tip, atol=1e-15)
    np.testing.assert_allclose(end[0], want_end, atol=1e-15)


def _result(n=2001, Ts=1e-3):
    """A made-up run: the pendulum turns from hanging to upright, swinging then balancing."""
    t = np.arange(n) * Ts
    x = np.zeros((n, 4))
    x[:, 1] = np.linspace(0.0, math.pi, n)
    flags = np.where(t[:-1] < 1.0, FLAG_SWINGING, FLAG_BALANCING).astype(np.int64)
    return SimpleNamespace(t=t, x=x, flags=flags)  # what the animation reads of a SimResult


def test_frames_duration_and_mode_colours(tmp_path):
    params = load_parameters()
    path = anim.animate_swingup(_result(), params, tmp_path / "a.gif", until_s=2.0, fps=25)
    with Image.open(path) as gif:
        assert gif.n_frames == 50  # samples 0, 40, ..., 1960 (2000 has no status)
        assert gif.info["duration"] == 40
        gif.seek(gif.n_frames - 1)  # near upright, balancing: the pendulum's middle is green
        frame = gif.convert("RGB")
    scale = 0.42 * anim.SIZE / (params.Lr + params.Lp)
    tip, end = anim.pendulum_points(np.array([0.0]), _result().x[1960:1961, 1], params.Lr, params.Lp)
    middle = anim.project((tip[0] + end[0]) / 2, scale, anim.SIZE / 2)
    assert frame.getpixel((round(middle[0]), round(middle[1]))) == anim._PALETTE[anim._BALANCING]


def test_same_run_same_bytes(tmp_path):
    params = load_parameters()
    a = anim.animate_swingup(_result(), params, tmp_path / "a.gif", until_s=1.0)
    b = anim.animate_swingup(_result(), params, tmp_path / "b.gif", until_s=1.0)
    assert a.read_bytes() == b.read_bytes()


@pytest.mark.parametrize("kwargs", [{"fps": 0}, {"fps": 2.5}, {"fps": True}, {"until_s": -1.0},
                                    {"until_s": float("nan")}])
def test_bad_settings_are_one_line(tmp_path, kwargs):
    with pytest.raises(QubegenError) as info:
        anim.animate_swingup(_result(), load_parameters(), tmp_path / "a.gif", **kwargs)
    assert "\n" not in str(info.value)
