"""The animated swing-up of ``qubegen all``: the pendulum from hanging to balanced, as a GIF.

Drawn with Pillow (matplotlib's own image library, so the ``plot`` extra
brings it) straight onto small palette frames: matplotlib's animation
writer renders each frame through a whole figure, about 20 ms a frame,
which would cost ``qubegen all`` seconds; these frames take well under a
millisecond each. The same run gives the same bytes (no timestamps; Pillow's
GIF writer stores none).

The view is the derivation's geometry (:mod:`derive.lagrange`): the arm tip
at ``Lr r(theta)``, ``r = (cos theta, sin theta, 0)``, and the pendulum's end
at the tip plus ``Lp e(alpha)``, ``e = sin(alpha) t(theta) - cos(alpha) z``,
``t = (-sin theta, cos theta, 0)``, seen from the side and a little above
(:data:`ELEVATION`), ``x`` to the right and ``z`` up.
"""
import math

import numpy as np

from qubegen.controller.spec import FLAG_BALANCING, FLAG_FAULT, FLAG_SWINGING
from qubegen.errors import QubegenError
from qubegen.fileio import atomic_writer

#: Frames per second of the GIF (every 40th sample of a 1 kHz run).
FPS = 25
#: Seconds drawn: the swing-up, the catch and a second of balance fit in the default run's 10 s.
DURATION_S = 10.0
#: Frame size in pixels (square).
SIZE = 240
#: Viewing angle above the horizontal plane, rad: the arm's circle is seen as an ellipse.
ELEVATION = math.radians(20.0)
#: Palette indices of the frames (one fixed palette: no per-frame quantizing).
_BACKGROUND, _ARM, _TEXT, _IDLE, _SWINGING, _BALANCING, _FAULT, _GUIDE = range(8)
_PALETTE = ((255, 255, 255), (40, 70, 160), (0, 0, 0), (120, 120, 120),
            (230, 130, 20), (30, 140, 60), (200, 30, 30), (210, 210, 210))
#: The pendulum's colour by mode, the first matching bit wins (a fault over everything).
MODE_COLOURS = ((FLAG_FAULT, _FAULT), (FLAG_BALANCING, _BALANCING), (FLAG_SWINGING, _SWINGING))


def pendulum_points(theta, alpha, Lr, Lp):
    """Arm tip and pendulum end in 3-D (m), each of shape ``(n, 3)``, for angle arrays in rad."""
    r = np.stack([np.cos(theta), np.sin(theta), np.zeros_like(theta)], axis=-1)
    t = np.stack([-np.sin(theta), np.cos(theta), np.zeros_like(theta)], axis=-1)
    tip = Lr * r
    e = np.sin(alpha)[:, None] * t
    e[:, 2] -= np.cos(alpha)
    return tip, tip + Lp * e


def project(points, scale, centre):
    """Pixel coordinates (x right, y down) of 3-D points seen from ``-y`` at :data:`ELEVATION`."""
    x = points[..., 0]
    depth = points[..., 1]
    up = points[..., 2] * math.cos(ELEVATION) + depth * math.sin(ELEVATION)
    return np.stack([centre + scale * x, centre - scale * up], axis=-1)


def _frame_colour(flags):
    """The pendulum's colour for one sample's status bits."""
    for flag, colour in MODE_COLOURS:
        if flags & flag:
            return colour
    return _IDLE


def animate_swingup(result, params, path, until_s=DURATION_S, fps=FPS):
    """Write the run from hanging as an animated GIF at ``path``; returns the path.

    Parameters
    ----------
    result : qubegen.sim.simulate.SimResult
        A run from hanging with the whole controller (``x``, ``t``, ``flags``).
    params : qubegen.model.params.Parameters
        Its lengths ``Lr``, ``Lp`` (m) scale the drawing.
    path : str or os.PathLike
    until_s : float
        Seconds of the run drawn from its start (the pipeline: the catch and
        a little balance), at most the run's length.
    fps : int
        Frames per second, ``1 <= fps <= 100``.

    Raises
    ------
    QubegenError
        If Pillow is missing (the ``plot`` extra), or ``fps`` or ``until_s``
        is out of range.
    """
    try:
        from PIL import Image, ImageDraw
    except ImportError as exc:
        raise QubegenError("animation: expected Pillow (install the 'plot' extra: "
                           f"pip install 'qubegen[plot]'), got ImportError: {exc}") from exc
    if isinstance(fps, bool) or not isinstance(fps, int) or not 1 <= fps <= 100:
        raise QubegenError(f"fps: expected an integer in 1..100, got {fps!r}")
    if isinstance(until_s, bool) or not isinstance(until_s, (int, float)) \
            or not until_s > 0.0:
        raise QubegenError(f"until_s: expected a number of seconds > 0, got {until_s!r}")
    dt = float(result.t[1] - result.t[0])
    stride = max(1, round(1.0 / (fps * dt)))
    index = np.arange(0, min(len(result.flags), int(round(until_s / dt)) + 1), stride)
    tip, end = pendulum_points(result.x[index, 0], result.x[index, 1], params.Lr, params.Lp)
    scale = 0.42 * SIZE / (params.Lr + params.Lp)
    tip_px, end_px = project(tip, scale, SIZE / 2), project(end, scale, SIZE / 2)
    hub = tuple(project(np.zeros(3), scale, SIZE / 2))
    background = _background(Image, ImageDraw, params.Lr, scale)
    frames = []
    for k, i in enumerate(index):
        image = background.copy()
        draw = ImageDraw.Draw(image)
        draw.line([hub, tuple(tip_px[k])], fill=_ARM, width=5)
        draw.line([tuple(tip_px[k]), tuple(end_px[k])], fill=_frame_colour(int(result.flags[i])),
                  width=4)
        draw.text((6, 6), f"t = {result.t[i]:.2f} s", fill=_TEXT)
        frames.append(image)
    with atomic_writer(path, binary=True) as handle:
        frames[0].save(handle, format="GIF", save_all=True, append_images=frames[1:],
                       duration=round(1000 * stride * dt), loop=0, optimize=False)
    return path


def _background(Image, ImageDraw, Lr, scale):
    """The palette frame every frame starts from: the arm tip's circle and a legend."""
    image = Image.new("P", (SIZE, SIZE), _BACKGROUND)
    image.putpalette([c for rgb in _PALETTE for c in rgb])
    draw = ImageDraw.Draw(image)
    centre = SIZE / 2
    half_width, half_height = scale * Lr, scale * Lr * math.sin(ELEVATION)
    draw.ellipse([centre - half_width, centre - half_height, centre + half_width,
                  centre + half_height], outline=_GUIDE)
    for row, (name, colour) in enumerate((("swinging", _SWINGING), ("balancing", _BALANCING),
                                          ("fault", _FAULT))):
        y = SIZE - 14 * (3 - row)
        draw.line([(6, y + 5), (18, y + 5)], fill=colour, width=4)
        draw.text((22, y), name, fill=_TEXT)
    return image
