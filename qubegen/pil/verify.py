"""The PIL comparisons: the target against the host build of the same precision.

* :func:`open_loop`: a sequence of samples (one segment, or several with a
  ``qube_ctrl_init`` before each) through the target and through the
  host's cffi build (:class:`qubegen.codegen.build.CController`): voltage
  bits, status and latched fault compared sample by sample.
* :func:`closed_loop`: :func:`qubegen.sim.simulate.simulate` twice on the
  same plant and options, once with the controller on the emulated MCU
  (:class:`qubegen.pil.run.PilController`, one exchange per sample), once
  with the host build; the trajectories, status and faults compared. The
  whole controller starts hanging at rest (swing-up, catch, balance).

The target's arithmetic itself is probed in :mod:`qubegen.pil.probe`.

Where the target and the host differ. ``+ - * /``, ``fmod``, ``fabs``,
``copysign`` and the comparisons are exact IEEE operations on both
(``-ffp-contract=off``: no fused multiply-add), so the balance law, the
filters, the bad-input rule and the supervisor agree to the bit. ``sin``
and ``cos`` are not IEEE operations: each libm rounds them its own way
(glibc's are correctly rounded in practice, newlib's and avr-libc's are
within an ulp or so but not always the nearest), and only the swing-up law
calls them. So on swing-up samples a target's voltage can differ from the
host's by the law's response to one ulp of ``sin`` or ``cos``; in closed
loop that difference then feeds back through the plant.
"""
from dataclasses import dataclass
import math
import time

import numpy as np

from qubegen.codegen.build import CController
from qubegen.controller.spec import FLAG_BALANCING, FLAG_SWINGING
from qubegen.pil.cost import step_count
from qubegen.pil.run import PilController
from qubegen.sim.simulate import SimOptions, hanging, simulate

_DTYPES = {"double": (np.float64, np.uint64), "float": (np.float32, np.uint32)}


@dataclass(frozen=True)
class OpenLoop:
    """Target against host on one batch of samples.

    Attributes
    ----------
    samples : int
    mismatches : int
        Samples whose voltage bits, status or fault differ.
    max_abs_diff_V : float
        Largest ``|u_target - u_host|`` in V (0.0 when bit-exact).
    voltage_mismatches : int
        Samples whose voltage bits differ.
    flag_mismatches : int
        Samples whose status or latched fault differ.
    differing_status : numpy.ndarray of int
        The host's status of the samples whose voltage differs.
    status : numpy.ndarray of int
        The target's status after each step.
    fault : numpy.ndarray of int
        The target's ``qube_ctrl_fault`` after each step.
    counts : numpy.ndarray of int
        Instructions or cycles of each step (:func:`qubegen.pil.cost.step_count`).
    stack : numpy.ndarray of int
        Stack bytes each step used.
    seconds : float
        Wall time of the target run.
    """

    samples: int
    mismatches: int
    max_abs_diff_V: float
    counts: np.ndarray
    stack: np.ndarray
    seconds: float
    voltage_mismatches: int = 0
    flag_mismatches: int = 0
    differing_status: np.ndarray = None
    status: np.ndarray = None
    fault: np.ndarray = None


@dataclass(frozen=True)
class ClosedLoop:
    """The closed loop with the controller on the target against the host build.

    Attributes
    ----------
    duration_s : float
    bit_exact : bool
        States, voltages, status and faults identical to the bit.
    max_angle_diff_rad : float
    max_diff_V : float
    start : str
        ``"hanging"`` (at rest, the whole controller) or ``"upright"``.
    flags_equal : bool
        Status and latched fault identical at every sample.
    voltage_mismatches : int
        Samples whose voltage bits differ.
    first_difference_s : float or None
        Time of the first sample whose voltage differs (None: none).
    catch_time_s : tuple of 2 float or None
        First balancing sample after swinging, target and host (None
        each when it never happens).
    status : numpy.ndarray of int
        The target's status at each sample.
    seconds : float
        Wall time of the PIL run (one exchange per sample).
    samples : numpy.ndarray
        What the target's controller saw, shape (N, 3): measured theta,
        alpha and the reference.
    counts : numpy.ndarray of int
        Instructions or cycles of each of its steps.
    """

    duration_s: float
    bit_exact: bool
    max_angle_diff_rad: float
    max_diff_V: float
    seconds: float
    samples: np.ndarray
    counts: np.ndarray
    start: str = "upright"
    flags_equal: bool = True
    voltage_mismatches: int = 0
    first_difference_s: float = None
    catch_time_s: tuple = None
    status: np.ndarray = None


def open_loop(session, host, samples):
    """Run ``samples`` through the target of ``session`` and the host controller ``host``.

    Parameters
    ----------
    session : qubegen.pil.run.Session
    host : qubegen.codegen.build.CController
        The host build of the same spec and precision.
    samples : array_like (N, 3) or list of them
        Rows ``(theta, alpha, theta_ref)``; a list is a sequence of
        segments with a ``qube_ctrl_init`` before each (a reset mid-sequence).
        Both sides start from ``qube_ctrl_init``; the inputs are rounded
        to ``qube_real_t`` the same way on both (NumPy's IEEE conversion).

    Returns
    -------
    OpenLoop
    """
    segments = [np.asarray(s, dtype=np.float64).reshape(-1, 3)
                for s in (samples if isinstance(samples, (list, tuple)) else [samples])]
    start = time.perf_counter()
    batches = []
    for segment in segments:
        session.reset()
        batches.append(session.run_batch(segment))
    seconds = time.perf_counter() - start
    u = np.concatenate([b.u for b in batches])
    status = np.concatenate([b.status for b in batches])
    fault = np.concatenate([b.fault for b in batches])
    u_host, status_host, fault_host = host_steps(host, segments)
    itype = _DTYPES[session.real][1]
    volts = u.view(itype) != u_host.view(itype)
    flags = (status != status_host) | (fault != fault_host)
    diff = np.abs(u.astype(np.float64) - u_host.astype(np.float64))
    target = session.firmware.target
    counts = np.array([step_count(target, t, session.greeting)
                       for b in batches for t in b.ticks], dtype=np.int64)
    return OpenLoop(samples=int(u.size), mismatches=int(np.count_nonzero(volts | flags)),
                    max_abs_diff_V=float(np.max(diff, initial=0.0)), counts=counts,
                    stack=np.concatenate([b.stack for b in batches]), seconds=seconds,
                    voltage_mismatches=int(np.count_nonzero(volts)),
                    flag_mismatches=int(np.count_nonzero(flags)),
                    differing_status=status_host[volts], status=status, fault=fault)


def host_steps(host, segments):
    """The host build's ``(u, status, fault)`` for ``segments``, reset before each.

    The inputs are rounded to ``qube_real_t`` by NumPy first (as
    :func:`qubegen.pil.run.encode` does for the target), so the C call
    receives the very value the target does.
    """
    dtype = _DTYPES[host.real][0]
    u, status, fault = [], [], []
    step = host.step
    for segment in segments:
        host.reset()
        with np.errstate(over="ignore"):
            rows = segment.astype(dtype).astype(np.float64).tolist()
        for theta, alpha, ref in rows:
            u.append(step(theta, alpha, ref))
            status.append(host.status)
            fault.append(host.fault)
    return (np.array(u, dtype=dtype), np.array(status, dtype=np.int64),
            np.array(fault, dtype=np.int64))


class _Recording:
    """A controller that keeps the latched fault after each step (for the host side)."""

    def __init__(self, controller):
        self.controller = controller
        self.faults = []

    @property
    def status(self):
        return self.controller.status

    def reset(self):
        self.controller.reset()
        self.faults = []

    def step(self, theta, alpha, theta_ref):
        u = self.controller.step(theta, alpha, theta_ref)
        self.faults.append(self.controller.fault)
        return u


def closed_loop(session, plant, spec, duration=10.0, seed=0, build_dir=None, options=None):
    """Simulate ``duration`` s with the controller on the target and with the host build.

    Noise and quantization on. The whole controller (a spec with a
    supervisor) starts hanging at rest with no reference step
    (:func:`qubegen.sim.simulate.hanging`: swing-up, catch, balance); the
    balance-only one upright, with the pi/2 step of the arm at 1 s
    (:class:`qubegen.sim.simulate.SimOptions`' defaults). ``options``
    replaces either.

    Returns
    -------
    ClosedLoop
    """
    whole = spec.supervisor is not None
    if options is None:
        make = hanging if whole else SimOptions
        options = make(duration=duration, noise=True, quantize=True, seed=seed)
    host_controller = _Recording(CController(spec, session.real, build_dir))
    host = simulate(plant, host_controller, options)
    controller = PilController(session)
    start = time.perf_counter()
    target = simulate(plant, controller, options)
    seconds = time.perf_counter() - start
    firmware_target = session.firmware.target
    counts = np.array([step_count(firmware_target, t, session.greeting)
                       for t in controller.ticks], dtype=np.int64)
    flags_equal = (np.array_equal(target.flags, host.flags)
                   and controller.faults == host_controller.faults)
    itype = _DTYPES[session.real][1]
    volts = (target.u.astype(_DTYPES[session.real][0]).view(itype)
             != host.u.astype(_DTYPES[session.real][0]).view(itype))
    same = (np.array_equal(target.x, host.x, equal_nan=True) and not volts.any()
            and flags_equal)
    with np.errstate(invalid="ignore"):
        angles = np.nan_to_num(np.abs(target.x[:, :2] - host.x[:, :2]), nan=math.inf)
        diff_v = np.nan_to_num(np.abs(target.u - host.u), nan=math.inf)
    first = np.flatnonzero(volts)
    return ClosedLoop(duration_s=float(options.duration), bit_exact=bool(same),
                      max_angle_diff_rad=float(np.max(angles, initial=0.0)),
                      max_diff_V=float(np.max(diff_v, initial=0.0)), seconds=seconds,
                      samples=np.column_stack([target.y, target.theta_ref]), counts=counts,
                      start="hanging" if tuple(options.x0) == (0.0, 0.0, 0.0, 0.0)
                      else "upright", flags_equal=bool(flags_equal),
                      voltage_mismatches=int(np.count_nonzero(volts)),
                      first_difference_s=float(first[0] * options.Ts) if first.size else None,
                      catch_time_s=(catch_time(target.flags, options.Ts),
                                    catch_time(host.flags, options.Ts)),
                      status=target.flags)


def catch_time(flags, Ts):
    """Time of the first balancing sample after a swinging one, s (None: none)."""
    flags = np.asarray(flags)
    swung = np.flatnonzero(flags & FLAG_SWINGING)
    if not swung.size:
        return None
    caught = np.flatnonzero(flags[swung[0]:] & FLAG_BALANCING)
    return float((swung[0] + caught[0]) * Ts) if caught.size else None
