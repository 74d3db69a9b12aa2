"""The controller specification: everything the digital controller is.

A :class:`ControllerSpec` is the one object that the Python reference
controller (:mod:`qubegen.controller.reference`) and the C code generator
(:mod:`qubegen.codegen.render`) are built from, so the two cannot disagree.
Its optional :class:`SupervisorSpec` makes it the whole hardware controller
(swing-up from hanging, catch, balance, and the faults that latch; see
:mod:`qubegen.controller.supervisor`); without it (``supervisor=None``) it is
the balance-only controller, unchanged to the byte in the generated C. Its
optional ``K_i`` adds integral action on the arm error (``--method lqi``);
without it (None) the generated C is unchanged to the byte as well.

Sign convention (everywhere in qubegen): ``u = -K (x - x_r)`` with the
upright state ``x = [theta, alpha - pi, theta_dot, alpha_dot]`` in rad and
rad/s, ``u`` the motor voltage in volts.
"""
from dataclasses import asdict, dataclass, field
import hashlib
import json
import math
import numbers

from qubegen.errors import ParameterError

#: Status bit: the controller is inside the balance window and drives the motor.
FLAG_BALANCING = 1
#: Status bit: |wrap(alpha - pi)| exceeds the window; the output is 0 V.
FLAG_OUT_OF_WINDOW = 2
#: Status bit: an input was not finite; the output is 0 V, filters untouched.
FLAG_BAD_INPUT = 4
#: Status bit: the unsaturated command exceeded +-V_max and was clipped.
FLAG_SATURATED = 8
#: Status bit (whole controller): the swing-up law drives the motor.
FLAG_SWINGING = 16
#: Status bit (whole controller): a fault has latched; the output is 0 V until reset.
FLAG_FAULT = 32

#: Fault bit: ``|theta|`` exceeded the arm limit.
FAULT_ARM_LIMIT = 1
#: Fault bit: a stalled motor (a large voltage, no arm speed) for the stall time.
FAULT_STALL = 2
#: Fault bit: bad samples (not finite or out of bound) for the sensor timeout.
FAULT_SENSOR = 4
#: The fault bits by the names the command line and its JSON give them.
FAULT_NAMES = (("arm_limit", FAULT_ARM_LIMIT), ("stall", FAULT_STALL), ("sensor", FAULT_SENSOR))

DISCRETIZATIONS = ("tustin", "backward_euler")


@dataclass(frozen=True)
class ControllerSpec:
    """A validated discrete balance controller.

    Attributes
    ----------
    K : tuple of 4 float
        State-feedback gain for ``x = [theta, alpha - pi, theta_dot, alpha_dot]``
        (V/rad, V/rad, V s/rad, V s/rad), used as ``u = -K (x - x_r)``.
        Any sequence of 4 real numbers, or a (1, 4) array, is accepted.
    Ts : float
        Sample time in seconds (the paper: 1 ms).
    omega_f : float
        Cut-off of the high-pass velocity filters ``omega_f s / (s + omega_f)``
        in rad/s (the paper's eq (27): 50 rad/s).
    V_max : float
        Saturation of the motor voltage in volts (the paper: 15 V).
    window : float
        Balance window in rad: beyond ``|wrap(alpha - pi)| > window`` the
        output is 0 V (the paper: 20 degrees).
    discretization : str
        ``"tustin"`` (default) or ``"backward_euler"`` for the filters.
    provenance : tuple of (str, str)
        Where the gain came from (parameter set, variant, method, Q, R or
        poles), in a fixed order; printed in the generated C header.
    supervisor : SupervisorSpec or None
        The whole controller's swing-up, catch and fault settings; None
        (default) is the balance-only controller. Left out of
        :func:`canonical_json` when None, so a balance-only spec keeps the
        hash it had before this field existed.
    K_i : float or None
        Integral gain (V/(rad s)) of ``--method lqi``:
        ``u = -K (x - x_r) - K_i z`` with ``z`` the sampled integral of the
        arm error (:mod:`qubegen.controller.reference`, step 7); None
        (default) is no integral action. Left out of :func:`canonical_json`
        when None, as ``supervisor``, so every spec without it keeps its hash.
    integral_feed : float
        With ``K_i``: the integrator's feed from the arm reference, in s
        (``z`` grows by it times each change of ``theta_ref``), so a
        reference step does not excite the integrator's slow mode; 0
        (default) is none. Must be 0 without ``K_i``; left out of
        :func:`canonical_json` with it.

    Raises
    ------
    ParameterError
        If a field has the wrong type or is out of range; the message names
        the field, what was expected and what was got. Numbers are stored
        as Python ``float`` and ``K``/``provenance`` as tuples, so equal
        specifications compare, hash and serialise equally.
    """

    K: tuple
    Ts: float = 1e-3
    omega_f: float = 50.0
    V_max: float = 15.0
    window: float = math.radians(20.0)
    discretization: str = "tustin"
    provenance: tuple = field(default=())
    supervisor: object = None
    K_i: float = None
    integral_feed: float = 0.0

    def __post_init__(self):
        # frozen: normalise through object.__setattr__ (the dataclass idiom)
        k = self.K
        if getattr(k, "shape", None) == (1, 4):  # a gain row as control.lqr returns it
            k = k[0]
        k = _as_sequence("K", k)
        if len(k) != 4:
            raise ParameterError(f"K: expected 4 gains, got {len(k)}")
        object.__setattr__(self, "K", tuple(
            _finite_float(f"K[{i}]", value) for i, value in enumerate(k)))
        for name in ("Ts", "omega_f", "V_max"):
            value = _finite_float(name, getattr(self, name))
            if not value > 0.0:
                raise ParameterError(f"{name}: expected a number > 0, got {value!r}")
            object.__setattr__(self, name, value)
        window = _finite_float("window", self.window)
        if not 0.0 < window <= math.pi:
            raise ParameterError(
                f"window: expected 0 < window <= pi rad, got {window!r}")
        object.__setattr__(self, "window", window)
        if self.discretization not in DISCRETIZATIONS:
            raise ParameterError(
                f"discretization: expected one of {DISCRETIZATIONS}, "
                f"got {self.discretization!r}")
        object.__setattr__(self, "provenance", _provenance(self.provenance))
        if self.K_i is not None:
            k_i = _finite_float("K_i", self.K_i)
            if k_i == 0.0 or not math.isfinite(self.V_max / abs(k_i)):  # the bound on z
                raise ParameterError(f"K_i: expected None (no integral action) or a gain in "
                                     f"V/(rad s) with V_max / |K_i| finite, got {k_i!r}")
            object.__setattr__(self, "K_i", k_i)
        feed = _finite_float("integral_feed", self.integral_feed)
        if self.K_i is None and feed != 0.0:
            raise ParameterError(f"integral_feed: expected 0 without an integral gain K_i, "
                                 f"got {feed!r}")
        object.__setattr__(self, "integral_feed", feed)
        if self.supervisor is not None:
            if not isinstance(self.supervisor, SupervisorSpec):
                raise ParameterError(f"supervisor: expected a SupervisorSpec or None, got "
                                     f"{type(self.supervisor).__name__}")
            self.supervisor.check_sample_time(self.Ts, self.window)
            if not math.isfinite(catch_voltage(self)):
                raise ParameterError(
                    f"supervisor.catch_overdrive: expected catch_overdrive V_max (QUBE_CATCH_V) "
                    f"finite, got catch_overdrive = {self.supervisor.catch_overdrive!r} with "
                    f"V_max = {self.V_max!r} V")
            if not math.isfinite(self.supervisor.catch_rate * self.Ts):  # QUBE_CATCH_STEP
                raise ParameterError(
                    f"supervisor.catch_rate: expected catch_rate Ts finite, got catch_rate = "
                    f"{self.supervisor.catch_rate!r} rad/s with Ts = {self.Ts!r} s")


#: Largest sample count of the stall time or the sensor timeout, so that the
#: count fits the C ``unsigned`` of any C99 compiler (at least 16 bits).
MAX_COUNT = 65534


@dataclass(frozen=True)
class SupervisorSpec:
    """The whole controller's part beyond balancing: swing-up, catch and faults.

    The catch from swing-up is ``catch_window`` (the law's 17 degrees), an
    upright start balances within the spec's ``window`` (the paper's 20 degrees); see
    :mod:`qubegen.controller.supervisor` for what each number does and why
    its default is what it is. All angles in rad, speeds in rad/s, times in s.

    Attributes
    ----------
    swingup : qubegen.controller.swingup.SwingUpSpec
        The swing-up law's constants (derived from a parameter set); its
        own soft arm limit ``theta_soft`` steers the arm back during
        swing-up and must lie inside ``arm_limit``.
    swingup_v_max : float
        Cap of the swing-up voltage (V); the controller caps at
        ``min(swingup_v_max, V_max)``, ``QUBE_SWINGUP_V_MAX``
        (:func:`swingup_cap`).
    catch_window : float or None
        Swinging goes to balancing when ``|wrap(alpha - pi)| <= catch_window``
        (``QUBE_CATCH_WINDOW``), at most the balance window ``window``; None
        (default) is the law's proposal ``swingup.catch_enter`` (17 degrees).
        A start inside ``window`` (no swing-up yet) balances at once.
    catch_overdrive : float
        A catch is taken only if the LQR's first command (the arm error 0)
        is at most ``catch_overdrive V_max`` in magnitude (``QUBE_CATCH_V``);
        a pendulum arriving faster stays in swing-up, which takes its excess
        energy away, and comes round again (``> 0``; default 4/3: 20 V at
        the paper's 15 V).
    margin_cut, margin_floor : float
        Each refused catch (each arrival, not each sample) multiplies the
        swing-up law's energy margin by ``margin_cut`` while the product stays
        at least ``margin_floor``, and a catch restores it (``QUBE_MARGIN_CUT``,
        ``QUBE_MARGIN_FLOOR``, both in ``(0, 1]``; defaults 0.7 and 0.05, at
        most 8 cuts; ``margin_cut`` 1 never cuts): a pendulum that keeps
        arriving too fast is brought up with less energy and a slower pump
        (the same factor on the law's arm speed beyond its ``W_keep``).
    fall_window : float
        Hysteresis: balancing goes back to swing-up when
        ``|wrap(alpha - pi)| > fall_window``, at least the catch window.
    arm_limit : float
        ``|theta|`` beyond it latches ``FAULT_ARM_LIMIT``.
    catch_rate : float
        After a catch the arm reference starts where the arm is and moves
        to ``theta_ref`` at this rate (``> 0``).
    stall_voltage, stall_speed, stall_time : float
        A sample with ``|V| >= stall_voltage`` and ``|theta_dot| <= stall_speed``
        counts up, any other good sample down; ``stall_time`` of counts (a
        steady stall for that long) latches ``FAULT_STALL``.
    sensor_timeout : float
        Consecutive bad samples for this long latch ``FAULT_SENSOR``.

    Raises
    ------
    ParameterError
        One line naming the field, what was expected and what was got.
    """

    swingup: object
    swingup_v_max: float = 10.0
    catch_window: float = None
    catch_overdrive: float = 4.0 / 3.0
    margin_cut: float = 0.7
    margin_floor: float = 0.05
    fall_window: float = math.radians(30.0)
    arm_limit: float = 2.0
    catch_rate: float = 0.5
    stall_voltage: float = 5.0
    stall_speed: float = 0.5
    stall_time: float = 3.0
    sensor_timeout: float = 0.1

    def __post_init__(self):
        from qubegen.controller.modes import check_law  # the law's module, below this one
        check_law(self.swingup)
        if self.catch_window is None:
            object.__setattr__(self, "catch_window", self.swingup.catch_enter)
        for name in ("swingup_v_max", "catch_window", "catch_overdrive", "margin_cut",
                     "margin_floor", "fall_window",
                     "arm_limit", "catch_rate",
                     "stall_voltage", "stall_time", "sensor_timeout"):
            value = _finite_float(name, getattr(self, name))
            if not value > 0.0:
                raise ParameterError(f"{name}: expected a number > 0, got {value!r}")
            object.__setattr__(self, name, value)
        value = _finite_float("stall_speed", self.stall_speed)
        if not value >= 0.0:
            raise ParameterError(f"stall_speed: expected a number >= 0, got {value!r}")
        object.__setattr__(self, "stall_speed", value)
        for name in ("margin_cut", "margin_floor"):
            if getattr(self, name) > 1.0:
                raise ParameterError(
                    f"{name}: expected a number in (0, 1], got {getattr(self, name)!r}")
        if self.fall_window > math.pi:
            raise ParameterError(
                f"fall_window: expected at most pi rad, got {self.fall_window!r}")
        if not self.swingup.theta_soft < self.arm_limit:
            raise ParameterError(
                f"arm_limit: expected more than the swing-up's soft arm limit theta_soft = "
                f"{self.swingup.theta_soft!r} rad, got {self.arm_limit!r}")
        if self.arm_limit > 1e6:  # the controller's input bound (reference.ANGLE_LIMIT)
            raise ParameterError(f"arm_limit: expected at most 1e6 rad, got {self.arm_limit!r}")

    def check_sample_time(self, Ts, window):
        """Raise unless the counts at ``Ts`` fit and the windows nest."""
        if self.catch_window > window:
            raise ParameterError(f"supervisor.catch_window: expected at most the balance window "
                                 f"(window = {window!r} rad), got {self.catch_window!r}")
        if self.fall_window < window:
            raise ParameterError(f"supervisor.fall_window: expected at least the balance window "
                                 f"(window = {window!r} rad), got {self.fall_window!r}")
        for name in ("stall_time", "sensor_timeout"):
            count = sample_count(getattr(self, name), Ts)
            if not 1 <= count <= MAX_COUNT:
                raise ParameterError(
                    f"supervisor.{name}: expected 1 to {MAX_COUNT} samples of Ts = {Ts!r} s, "
                    f"got {getattr(self, name)!r} s ({count} samples)")


def catch_voltage(spec):
    """``QUBE_CATCH_V``: the largest first LQR command of a catch, ``catch_overdrive V_max`` (V)."""
    return spec.supervisor.catch_overdrive * spec.V_max


def swingup_cap(spec):
    """``QUBE_SWINGUP_V_MAX``: the swing-up cap, never above the spec's ``V_max`` (V)."""
    return min(spec.supervisor.swingup_v_max, spec.V_max)


def sample_count(seconds, Ts):
    """Samples in ``seconds`` at the sample time ``Ts``: ``round(seconds / Ts)``."""
    return round(seconds / Ts)


def _as_sequence(name, value):
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise ParameterError(
            f"{name}: expected a sequence of numbers, got {type(value).__name__}")
    return tuple(value)


def _finite_float(name, value):
    """``value`` as a finite Python float, or a ParameterError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(
            f"{name}: expected a finite real number, got {type(value).__name__} {value!r}")
    result = float(value)
    if not math.isfinite(result):
        raise ParameterError(f"{name}: expected a finite real number, got {result!r}")
    return result


def _provenance(value):
    items = _as_sequence("provenance", value)
    result = []
    for i, item in enumerate(items):
        if (not isinstance(item, (tuple, list)) or len(item) != 2
                or not all(isinstance(part, str) for part in item)):
            raise ParameterError(
                f"provenance[{i}]: expected a (str, str) pair, got {item!r}")
        result.append((item[0], item[1]))
    return tuple(result)


def canonical_json(spec):
    """The specification as canonical JSON (sorted keys, no spaces, lossless floats).

    Parameters
    ----------
    spec : ControllerSpec

    Returns
    -------
    str
        ``json.dumps`` of the fields with ``sort_keys=True``; floats are
        printed by ``repr`` and so round-trip exactly.
    """
    document = asdict(spec)
    if document["supervisor"] is None:  # balance-only: the hash it always had
        del document["supervisor"]
    if document["K_i"] is None:  # no integral action: the hash it always had
        del document["K_i"], document["integral_feed"]
    return json.dumps(document, sort_keys=True, separators=(",", ":"), allow_nan=False)


def spec_sha256(spec):
    """SHA-256 (hex) of :func:`canonical_json`: the identity of a controller."""
    return hashlib.sha256(canonical_json(spec).encode("utf-8")).hexdigest()
