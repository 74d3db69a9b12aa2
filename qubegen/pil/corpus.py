"""The inputs the PIL runs feed the target: the hostile corpus and a recorded closed-loop run.

:func:`hostile_samples` is one continuous stream (the controller is never
reset inside it, so every sample meets the state the ones before left):
the host tests' bad inputs (``tests/test_c_lockout.py``: NaN, +-inf,
1e308, the largest double, values just beyond ``ANGLE_LIMIT``) and in-bound
extremes in every input position, float-specific ones (subnormals, values
that overflow a float), subnormal probes (after a restart, so that the
output is the product of the tiny angle and a gain alone), gaps of bad samples just under and over
``max_gap``, the angles that make ``fmod`` work hardest (``|alpha|`` near
1e6 rad, inside the balance window and out of it) and a seeded fuzz of
random IEEE bit patterns. :func:`recorded_run` is the measured angles of
a host simulation with noise and quantization, the ordinary workload.

:func:`swingup_sequences` is the whole controller's corpus, each sequence
the measured angles of a host simulation (the Python reference controller,
noise and quantization on) of one path through its state machine: from
hanging at rest through swing-up and catch to balance; a blocked arm (the
stall fault); an arm driven past ``QUBE_ARM_LIMIT`` (the arm-limit fault);
the encoders lost during the swing-up (non-finite samples for longer than
the sensor timeout: the sensor fault); and the blocked arm again with a
``qube_ctrl_init`` after its fault, which clears it, so the controller
swings against the blocked arm anew and latches again.
"""
import math

import numpy as np

from qubegen.controller.reference import (ANGLE_LIMIT, PI, TWO_PI, ReferenceController,
                                          filter_max_gap)
from qubegen.controller.request import DesignRequest, design_request
from qubegen.controller.spec import FLAG_FAULT
from qubegen.model.linear import linear_model
from qubegen.model.nonlinear import dynamics_function
from qubegen.model.params import load_parameters
from qubegen.sim.simulate import SimOptions, hanging, simulate

#: Inputs beyond the bound or not finite (bad input in every build).
OUT_OF_BOUND = (math.nan, math.inf, -math.inf, 1e308, -1e308, 1.7976931348623157e308,
                math.nextafter(ANGLE_LIMIT, math.inf), -2e6, 1e300)
#: Inputs at the edges of what is accepted; in float 1e5 and 1e6 are exact.
IN_BOUND_EXTREMES = (ANGLE_LIMIT, -ANGLE_LIMIT, 1e5, -1e5, 5e-324, 0.0, -0.0)
#: Float edges: subnormal floats, the largest float, values that round to
#: +-inf in float (bad there, in bound nowhere), a float NaN's neighbours.
FLOAT_EDGES = (1e-40, -1.4e-45, 1.17549435e-38, 3.4028234e38, 3.5e38, -1e39,
               math.nextafter(ANGLE_LIMIT, 0.0), 999999.9, -999999.93, 32768.5, 65504.0)
#: Tiny angles sent right after a restart, where nothing else contributes to
#: u: subnormal in float (1e-40, 1.4e-45) or double (1e-310, 5e-324), and
#: the smallest normal float.
SUBNORMAL_PROBES = (1e-40, -1e-40, 1.4e-45, 1e-310, 5e-324, 1.1754944e-38, 3e-39)
#: Samples of the fuzz part of :func:`hostile_samples`.
FUZZ_SAMPLES = 2000
#: When the arm is blocked, and the encoders lost, in the fault sequences (s):
#: half a second into the swing-up.
FAULT_AT_S = 0.5
#: How far the arm reference is stepped beyond ``arm_limit`` (rad), at 0.5 s
#: of balance: the LQR drives the arm past the limit.
ARM_LIMIT_OVERSHOOT = 0.5


def default_loop(parameter_set=None, variant="quanser"):
    """The plant and the default controller spec (the design ``generated/`` holds).

    Returns
    -------
    (casadi.Function, ControllerSpec)
        The nonlinear plant of ``parameter_set`` (default ``qube_servo2``)
        and ``variant``, and the spec of the paper's LQR weights on it.
    """
    params = load_parameters(parameter_set)
    lin = linear_model(params, variant)
    return dynamics_function(params, variant), design_request(DesignRequest(), params, lin)[1]


def ordinary(n, start=0.0):
    """``n`` good samples: a slow arm ramp near upright, inside the window."""
    k = np.arange(n)
    return np.column_stack([start + 1e-3 * k, PI + 0.01 * np.sin(0.05 * k), np.full(n, 0.1)])


def hostile_samples(spec, seed=0):
    """The hostile corpus for ``spec``: an array of shape (N, 3) of (theta, alpha, theta_ref).

    Parameters
    ----------
    spec : ControllerSpec
        For its ``max_gap`` (the gap lengths tried).
    seed : int
        Seed of the fuzz part.
    """
    parts = [ordinary(5)]
    # issue 10 section 7: theta = 1e308 with ref 1e308, then ordinary samples
    parts += [np.array([[1e308, PI, 1e308]]), ordinary(30, 0.005)]
    for value in OUT_OF_BOUND + IN_BOUND_EXTREMES + FLOAT_EDGES:
        for position in range(3):
            sample = np.array([[0.01, PI + 0.02, 0.0]])
            sample[0, position] = value
            parts += [sample, ordinary(3, 0.01)]
    gap = filter_max_gap(spec)
    for n_bad in (1, gap - 1, gap, gap + 1, 2 * gap + 3):
        parts += [np.tile([[math.nan, PI, 0.0]], (n_bad, 1)), ordinary(5, 0.02)]
    for tiny in SUBNORMAL_PROBES:
        # a restart, then u = -K0 tiny: a subnormal product a flush-to-zero
        # arithmetic would return as 0
        parts += [np.tile([[math.nan, PI, 0.0]], (gap + 1, 1)), np.array([[tiny, PI, 0.0]]),
                  np.array([[0.0, PI, -tiny]])]
    parts.append(_fmod_workers())
    parts.append(_fuzz(seed))
    parts.append(ordinary(20, 0.03))
    return np.vstack(parts)


def _fmod_workers():
    """|alpha| near the bound, where fmod's exponent loop is longest: balanced
    (alpha within the window of pi + 2 pi k) and out of the window."""
    rows = []
    turns = math.floor((ANGLE_LIMIT - PI) / TWO_PI)
    for k in (turns, turns - 1, turns // 2, 1000, 10):
        for sign in (1.0, -1.0):
            upright = sign * (PI + TWO_PI * k)
            for alpha in (upright, upright + 0.01, upright + 1.0, math.nextafter(upright, 0.0)):
                # two samples each: the second continues the filters at this angle
                rows += [(0.0, alpha, 0.0), (0.001, alpha + 1e-3, 0.0)]
    # every binade of |alpha| up to the bound: fmod's work grows with the
    # exponent difference to 2 pi, and each library loops in its own way
    for magnitude in np.geomspace(1.0, ANGLE_LIMIT, 121):
        for sign in (1.0, -1.0):
            alpha = sign * float(magnitude)
            upright = alpha - math.remainder(alpha - PI, TWO_PI)  # nearest pi + 2 pi k
            rows += [(0.0, alpha, 0.0), (0.0, upright, 0.0), (0.001, upright + 1e-3, 0.0)]
    rows += [(0.0, ANGLE_LIMIT, 0.0), (0.0, -ANGLE_LIMIT, 0.0), (ANGLE_LIMIT, PI, -ANGLE_LIMIT)]
    return np.array(rows)


def _fuzz(seed):
    """Seeded mixture: ordinary angles, the listed edges, and random IEEE bit patterns."""
    rng = np.random.default_rng(seed)
    edges = np.array(OUT_OF_BOUND + IN_BOUND_EXTREMES + FLOAT_EDGES)
    n = FUZZ_SAMPLES
    plain = np.column_stack([rng.uniform(-20, 20, n), PI + rng.uniform(-0.6, 0.6, n),
                             rng.uniform(-20, 20, n)])
    bits = rng.integers(0, 2 ** 63, size=(n, 3), dtype=np.int64).astype(np.uint64)
    bits |= rng.integers(0, 2, size=(n, 3)).astype(np.uint64) << np.uint64(63)
    random_doubles = bits.view(np.float64)
    choice = rng.integers(0, 3, size=(n, 3))
    picked = edges[rng.integers(0, edges.size, size=(n, 3))]
    return np.where(choice == 0, plain, np.where(choice == 1, picked, random_doubles))


def recorded_run(plant, spec, duration=10.0, seed=0):
    """A host closed loop with the Python reference, noise and quantization on.

    Returns
    -------
    (numpy.ndarray, SimResult)
        The samples the controller saw, shape (N, 3) of (theta, alpha,
        theta_ref) as measured, and the run itself.
    """
    options = SimOptions(duration=duration, noise=True, quantize=True, seed=seed)
    result = simulate(plant, ReferenceController(spec), options)
    return np.column_stack([result.y[:, 0], result.y[:, 1], result.theta_ref]), result


def swingup_sequences(plant, spec, seed=0, duration=10.0):
    """The whole controller's sequences (see the module docstring), recorded on the host.

    Parameters
    ----------
    plant : casadi.Function
    spec : ControllerSpec
        With a supervisor (its stall time, sensor timeout and arm limit
        set the lengths and the reference step).
    seed : int
        Noise seed.
    duration : float
        Length of the run from hanging, s.

    Returns
    -------
    dict
        Name -> ``(segments, result)``: the list of sample arrays (N, 3) of
        ``(theta, alpha, theta_ref)`` as measured, with a ``qube_ctrl_init``
        before each, and the host simulation they come from. Names:
        ``swing-up``, ``stall``, ``arm-limit``, ``encoder-loss``, ``reset``.
    """
    supervisor = spec.supervisor
    reference = ReferenceController(spec)

    def run(options):
        result = simulate(plant, reference, options)
        return np.column_stack([result.y[:, 0], result.y[:, 1], result.theta_ref]), result

    def after(seconds):  # a run that lasts ``seconds`` past the fault time, to 1 ms
        return round(FAULT_AT_S + seconds + 0.5, 3)

    common = dict(noise=True, quantize=True, seed=seed)
    swing, swing_run = run(hanging(duration=duration, **common))
    stall, stall_run = run(hanging(duration=after(supervisor.stall_time), block_time=FAULT_AT_S,
                                   **common))
    limit, limit_run = run(SimOptions(duration=3.0, step_time=0.5,
                                      step_size=supervisor.arm_limit + ARM_LIMIT_OVERSHOOT,
                                      **common))
    loss, loss_run = run(hanging(duration=after(supervisor.sensor_timeout),
                                 encoder_loss_time=FAULT_AT_S, **common))
    # the reset half a second after the stall latched: a fresh controller
    # meets the still blocked arm, swings against it and stalls again
    twice, twice_run = run(hanging(duration=round(2 * after(supervisor.stall_time), 3),
                                   block_time=FAULT_AT_S, **common))
    latch = int(np.flatnonzero(twice_run.flags & FLAG_FAULT)[0]) + round(0.5 / spec.Ts)
    return {"swing-up": ([swing], swing_run), "stall": ([stall], stall_run),
            "arm-limit": ([limit], limit_run), "encoder-loss": ([loss], loss_run),
            "reset": ([twice[:latch], twice[latch:]], twice_run)}
