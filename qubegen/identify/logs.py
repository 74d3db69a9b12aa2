"""Logged runs: read, check and describe a CSV of time, voltage and the two angles.

A log is a CSV file with a header row naming at least these columns, in
any order (other columns are ignored):

=========  ============  ===============================================
column     or            meaning
=========  ============  ===============================================
``t``      ``t_s``       time in s, a uniform grid at the sample time
``V_m``    ``V_m_V``     motor voltage in V, held from this sample to the next
``theta``  ``theta_rad`` arm angle in rad, as the encoder counts it
``alpha``  ``alpha_rad`` pendulum angle in rad, 0 hanging, as the encoder counts it
=========  ============  ===============================================

The second spellings are those of ``qubegen simulate --csv``, so a
simulated run is a valid log (its ``theta_rad``, ``alpha_rad`` are the
plant's angles, without the encoder's quantization or noise), and its last
row, the state after the last period without a voltage, is dropped (and
said so). A log is refused with one line naming the file, the row (1 is the
header), the column and the value for: a missing or doubled column, a cell
that is not a number or is empty (a gap), NaN or infinity, a time that
does not increase, a step of the time grid that is not the sample time (a
missing sample is a gap), a sample time other than the expected one, and
an angle that jumps by more than half a turn in one sample (:data:`MAX_STEP`:
no pendulum turns at 3,000 rad/s, a corrupt cell or a missed unwrap does).
Voltages at the rail (``|V_m| >= V_rail``) are counted and reported; beyond
it (a command the amplifier cannot have applied) they are clipped to the
rail, and the log's notes say how many.
"""
import csv
from dataclasses import dataclass, field, replace
import math
from pathlib import Path

import numpy as np

from qubegen.errors import QubegenError
from qubegen.fileio import write_text

#: Largest change of an angle between two samples, rad: half a turn in one period.
MAX_STEP = math.pi
#: Column -> the spellings accepted for it, in the order tried.
COLUMNS = {"t": ("t", "t_s"), "V_m": ("V_m", "V_m_V"), "theta": ("theta", "theta_rad"),
           "alpha": ("alpha", "alpha_rad")}
#: The sample time the experiments are played at (s).
SAMPLE_TIME = 1e-3
#: The amplifier's rail (V): the paper's saturation (and ControllerSpec's V_max).
V_RAIL = 15.0
#: A step of the time grid may differ from the sample time by this fraction.
GRID_TOLERANCE = 0.01
#: :func:`trim_rest`: an end is at rest within this band (rad) of its final angles,
REST_BAND = 0.02
#: of which this much (s) is kept, and the start is cut this many samples before motion.
TAIL_KEEP = 0.2
LEAD_BACKOFF = 5


class LogError(QubegenError):
    """A log cannot be used: the message names the file, the row, the column and the value."""


@dataclass(frozen=True, eq=False)
class Log:
    """A checked log (arrays of one row per sample).

    Attributes
    ----------
    path : str
    t, V, theta, alpha : numpy.ndarray
        Time (s), voltage (V), arm and pendulum angles (rad).
    Ts : float
        Sample time (s).
    saturated : int
        Samples with ``|V| >= V_rail``.
    notes : tuple of str
        What was done to the file (a dropped last row, clipped voltages).
    """

    path: str
    t: np.ndarray
    V: np.ndarray
    theta: np.ndarray
    alpha: np.ndarray
    Ts: float
    saturated: int = 0
    notes: tuple = field(default=())

    @property
    def duration(self):
        """Samples times the sample time (s)."""
        return len(self.t) * self.Ts

    def head(self, n):
        """The first ``n`` samples as a log of its own."""
        return replace(self, t=self.t[:n], V=self.V[:n], theta=self.theta[:n],
                       alpha=self.alpha[:n])

    def split(self, fraction):
        """``(fit, held_out)``: the log cut at ``fraction`` of its samples."""
        n = int(round(len(self.t) * fraction))
        tail = replace(self, t=self.t[n:], V=self.V[n:], theta=self.theta[n:],
                       alpha=self.alpha[n:], notes=self.notes + (f"samples {n} on only",))
        return self.head(n), tail

    def describe(self):
        """One line: file, samples, duration, rate, saturation."""
        text = (f"{self.path}: {len(self.t)} samples, {self.duration:g} s at "
                f"{1.0 / self.Ts:g} Hz, |V| <= {np.max(np.abs(self.V)):.3g} V")
        if self.saturated:
            text += f", {self.saturated} samples at the rail"
        return text + "".join(f"; {note}" for note in self.notes)


def _columns(path, header):
    found = {}
    for key, spellings in COLUMNS.items():
        hits = [i for i, name in enumerate(header) if name.strip() in spellings]
        if not hits:
            raise LogError(f"{path}: row 1: no column {spellings[0]!r} (or {spellings[1]!r}); "
                           f"found {', '.join(repr(h) for h in header)}")
        if len(hits) > 1:
            raise LogError(f"{path}: row 1: column {spellings[0]!r} appears {len(hits)} times "
                           f"(as {', '.join(repr(header[i]) for i in hits)})")
        found[key] = hits[0]
    return found


def _number(path, row, name, text):
    cell = text.strip()
    if not cell:
        raise LogError(f"{path}: row {row}, column {name!r}: empty (a gap in the log)")
    try:
        value = float(cell)
    except ValueError:
        raise LogError(f"{path}: row {row}, column {name!r}: {cell[:40]!r} is not a number") \
            from None
    if not math.isfinite(value):
        raise LogError(f"{path}: row {row}, column {name!r}: {cell!r} is not finite")
    return value


def _rows(path):
    try:
        with open(path, newline="", encoding="utf-8-sig") as handle:
            return list(csv.reader(handle))
    except FileNotFoundError:
        raise LogError(f"{path}: log not found") from None
    except UnicodeDecodeError as exc:
        raise LogError(f"{path}: not UTF-8 text ({exc.reason})") from None
    except (OSError, csv.Error) as exc:
        raise LogError(f"{path}: cannot read the log ({exc})") from None


def read_log(path, Ts=SAMPLE_TIME, V_rail=V_RAIL):
    """Read and check one log (see the module docstring).

    Parameters
    ----------
    path : str or os.PathLike
    Ts : float
        The expected sample time (s).
    V_rail : float
        The amplifier's rail (V).

    Returns
    -------
    Log

    Raises
    ------
    LogError
    """
    path = str(path)
    rows = _rows(path)
    if not rows:
        raise LogError(f"{path}: empty file, expected a header row and samples")
    where = _columns(path, rows[0])
    names = {key: rows[0][i].strip() for key, i in where.items()}
    body = rows[1:]
    notes = []
    while body and not any(c.strip() for c in body[-1]):
        body = body[:-1]                            # blank lines at the end
    last = body[-1] if body else None
    if last is not None and (len(last) <= where["V_m"] or not last[where["V_m"]].strip()):
        body = body[:-1]
        notes.append("last row without a voltage dropped (the final state of a simulated run)")
    if len(body) < 2:
        raise LogError(f"{path}: {len(body)} samples, expected at least 2")
    data = np.empty((len(body), 4))
    for n, row in enumerate(body):
        for j, key in enumerate(COLUMNS):
            if where[key] >= len(row):
                raise LogError(f"{path}: row {n + 2}, column {names[key]!r}: missing "
                               f"(the row has {len(row)} cells)")
            data[n, j] = _number(path, n + 2, names[key], row[where[key]])
    t, V, theta, alpha = data.T
    _check_time(path, names["t"], t, Ts)
    for key, angle in (("theta", theta), ("alpha", alpha)):
        _check_steps(path, names[key], angle)
    V, saturated, clipped = _rail(V, V_rail)
    if clipped:
        notes.append(f"{clipped} voltages beyond +-{V_rail:g} V clipped to the rail")
    return Log(path=path, t=t - t[0], V=V, theta=theta, alpha=alpha, Ts=float(Ts),
               saturated=saturated, notes=tuple(notes))


def _check_time(path, name, t, Ts):
    step = np.diff(t)
    bad = np.flatnonzero(step <= 0.0)
    if bad.size:
        k = int(bad[0]) + 1
        raise LogError(f"{path}: row {k + 2}, column {name!r}: {float(t[k])!r} s does not "
                       f"increase (after {float(t[k - 1])!r} s)")
    median = float(np.median(step))
    if abs(median - Ts) > GRID_TOLERANCE * Ts:
        raise LogError(f"{path}: column {name!r}: sample time {median:.6g} s "
                       f"({1.0 / median:.6g} Hz), expected {Ts:g} s ({1.0 / Ts:g} Hz)")
    off = np.flatnonzero(np.abs(step - Ts) > GRID_TOLERANCE * Ts)
    if off.size:
        k = int(off[0]) + 1
        kind = "a gap" if step[k - 1] > Ts else "off the grid"
        raise LogError(f"{path}: row {k + 2}, column {name!r}: {float(t[k])!r} s is "
                       f"{step[k - 1] / Ts:.4g} samples after {float(t[k - 1])!r} s ({kind}; "
                       f"expected one sample of {Ts:g} s)")


def _check_steps(path, name, angle):
    """Refuse an angle that jumps by more than :data:`MAX_STEP` in one sample."""
    jumps = np.flatnonzero(np.abs(np.diff(angle)) > MAX_STEP)
    if jumps.size:
        k = int(jumps[0]) + 1
        raise LogError(f"{path}: row {k + 2}, column {name!r}: {float(angle[k])!r} rad, "
                       f"{float(angle[k] - angle[k - 1]):.4g} rad from the sample before "
                       f"(more than half a turn in one sample: a corrupt cell, or an angle "
                       f"wrapped to one turn; log it as the encoder counts, unwrapped)")


def _rail(V, V_rail):
    at = np.abs(V) >= V_rail * (1.0 - 1e-9)
    beyond = np.abs(V) > V_rail * (1.0 + 1e-9)
    return np.clip(V, -V_rail, V_rail), int(np.count_nonzero(at)), int(np.count_nonzero(beyond))


def trim_rest(log, quantum=2.0 * math.pi / 2048):
    """The log without the rest at its ends, where neither angle nor the voltage changes.

    A pendulum held before its release, or come to rest at the end of a free
    swing, tells nothing of the parameters, and a joint at rest is where the
    smoothed Coulomb friction is stiff: both slow the fit. The start is cut
    :data:`LEAD_BACKOFF` samples before either angle first differs from its
    first value by more than 3 encoder counts (or the voltage changes), the
    end :data:`TAIL_KEEP` s after either last differs from its final value by
    more than :data:`REST_BAND`. The notes say what was cut.
    """
    y = np.column_stack([log.theta, log.alpha])
    n = len(log.t)
    lead = np.flatnonzero((np.abs(y - y[0]).max(axis=1) > 3 * quantum) | (log.V != log.V[0]))
    tail = np.flatnonzero((np.abs(y - y[-1]).max(axis=1) > REST_BAND) | (log.V != log.V[-1]))
    if lead.size == 0:
        raise LogError(f"{log.path}: nothing moves in the log (both angles within 3 encoder "
                       f"counts, the voltage constant)")
    begin = max(0, int(lead[0]) - LEAD_BACKOFF)
    end = min(n, int(tail[-1]) + 1 + int(round(TAIL_KEEP / log.Ts))) if tail.size else n
    if begin == 0 and end == n:
        return log
    notes = []
    if begin:
        notes.append(f"first {begin * log.Ts:g} s at rest cut")
    if end < n:
        notes.append(f"last {(n - end) * log.Ts:g} s at rest cut")
    return replace(log, t=log.t[begin:end] - log.t[begin], V=log.V[begin:end],
                   theta=log.theta[begin:end], alpha=log.alpha[begin:end],
                   notes=log.notes + tuple(notes))


def read_logs(paths, Ts=SAMPLE_TIME, V_rail=V_RAIL):
    """:func:`read_log` of each path; at least one path."""
    paths = [Path(p) for p in paths]
    if not paths:
        raise LogError("logs: expected at least one log file")
    return tuple(read_log(p, Ts, V_rail) for p in paths)


def write_log(path, t, V, theta, alpha):
    """Write a log in this module's format (``t, V_m, theta, alpha``), atomically."""
    lines = ["t,V_m,theta,alpha"]
    lines += [f"{a!r},{b!r},{c!r},{d!r}" for a, b, c, d in
              zip(np.asarray(t, float).tolist(), np.asarray(V, float).tolist(),
                  np.asarray(theta, float).tolist(), np.asarray(alpha, float).tolist())]
    return write_text(path, "\n".join(lines) + "\n")
