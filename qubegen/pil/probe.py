"""The target's arithmetic, operation by operation, against IEEE 754 and the host's libm.

:func:`probe_operations` runs the operation probe
(:func:`qubegen.pil.firmware.build_ops_firmware`) on operand pairs
(:func:`operand_pairs`) and holds each answer against

* NumPy's IEEE 754 ``+``, ``-``, ``*``, ``fmod`` and comparisons: these must
  agree to the bit on any conforming target (``fmod`` is exact in IEEE
  arithmetic, so a correct library has no choice); a NaN result is compared
  as "a NaN" only: IEEE leaves a NaN's sign and payload open (x86 SSE gives
  a negative quiet NaN for inf - inf, the Cortex-M4F's VFP a positive one),
  and the controller never outputs one;
* the host's C library ``sin`` and ``cos`` (``sinf``, ``cosf`` in float),
  the ones the host build links: these are *not* IEEE operations, each
  libm rounds them its own way, so the probe counts the operands where
  the two differ and the largest difference in ulps. They are what the
  swing-up law of the whole controller adds to the arithmetic, and the only
  reason a target's output can differ from the host build's.
"""
from dataclasses import dataclass
import ctypes
import ctypes.util
import math

import numpy as np

from qubegen.pil.firmware import build_ops_firmware
from qubegen.pil.run import Session

_DTYPES = {"double": (np.float64, np.uint64), "float": (np.float32, np.uint32)}
#: Operations of the probe, in the order the harness answers them.
OPERATIONS = ("add", "sub", "mul", "fmod", "sin", "cos")
#: Those that are IEEE 754 operations (exact on every conforming target).
IEEE_OPERATIONS = ("add", "sub", "mul", "fmod")
#: The library functions, compared with the host's libm.
LIBM_OPERATIONS = ("sin", "cos")


@dataclass(frozen=True)
class OperationProbe:
    """The target's arithmetic against IEEE 754 (NumPy) and the host's libm on random operands.

    Attributes
    ----------
    pairs : int
    mismatches : dict
        ``add``, ``sub``, ``mul``, ``fmod``, ``compare`` -> number of operand
        pairs whose result differs from IEEE 754 (0 on a conforming target).
    first : tuple
        ``(operation, a, b, target bits, IEEE bits)`` of the first IEEE mismatch, or ().
    libm_mismatches : dict
        ``sin``, ``cos`` -> operands whose result differs from the host
        libm's (None when the host's libm cannot be loaded).
    libm_max_ulps : dict
        ``sin``, ``cos`` -> largest difference in ulps over the operands with
        ``|a| <= angle_bound`` (the controller's inputs) where both are finite.
    angle_bound : float
        The bound of ``libm_max_ulps``, rad.
    """

    pairs: int
    mismatches: dict
    first: tuple
    libm_mismatches: dict = None
    libm_max_ulps: dict = None
    angle_bound: float = 1e6

    @property
    def ieee_exact(self):
        """True when every IEEE operation and comparison agreed to the bit."""
        return not any(self.mismatches.values())


def operand_pairs(real, n=4000, seed=0):
    """Random operand pairs ``(a, b)``, shape (n, 2), for :func:`probe_operations`.

    A quarter each: random IEEE bit patterns of ``real`` (NaNs, infinities,
    subnormals included); log-uniform magnitudes over the whole range with
    random signs; the controller's own kind (``|a|`` up to 1e6 against
    2 pi, gains times angles, near-cancelling sums); special values.
    """
    dtype, itype = _DTYPES[real]
    rng = np.random.default_rng(seed)
    q = n // 4
    bits = rng.integers(0, np.iinfo(itype).max, size=(q, 2), dtype=itype, endpoint=True)
    with np.errstate(invalid="ignore"):  # NaN patterns stay NaN
        patterns = bits.view(dtype).astype(np.float64)
    tiny, huge = (np.finfo(dtype).smallest_subnormal, np.finfo(dtype).max)
    logs = rng.uniform(np.log10(tiny), np.log10(huge), size=(q, 2))
    spread = np.sign(rng.uniform(-1, 1, (q, 2))) * 10.0 ** logs
    a = rng.uniform(-1e6, 1e6, q) * 10.0 ** -rng.integers(0, 7, q)
    kind = np.column_stack([a, np.where(rng.uniform(size=q) < 0.5, 2 * math.pi,
                                        a * (1 + rng.normal(0, 1e-6, q)))])
    specials = np.array([0.0, -0.0, math.inf, -math.inf, math.nan, float(huge), float(tiny),
                         float(np.finfo(dtype).tiny), 1.0, -1.0, math.pi, 2 * math.pi, 1e6])
    special = specials[rng.integers(0, specials.size, size=(n - 3 * q, 2))]
    with np.errstate(over="ignore", invalid="ignore"):
        return np.vstack([patterns, spread, kind, special]).astype(dtype).astype(np.float64)


def host_libm(real):
    """The host C library's ``(sin, cos)`` of ``real`` as vectorised functions, or None.

    ``ctypes`` calls ``sin``/``cos`` (``sinf``/``cosf``) of the C math
    library the host build links; None where it cannot be found.
    """
    name = ctypes.util.find_library("m")
    try:
        lib = ctypes.CDLL(name)
    except OSError:
        return None
    ctype = ctypes.c_double if real == "double" else ctypes.c_float
    dtype = _DTYPES[real][0]
    functions = []
    for base in LIBM_OPERATIONS:
        function = getattr(lib, base if real == "double" else base + "f")
        function.restype, function.argtypes = ctype, [ctype]
        functions.append(lambda x, f=function: np.array([f(float(v)) for v in x], dtype=dtype))
    return tuple(functions)


def ulp_distance(x, y, real):
    """``|x - y|`` in units in the last place of ``real``, for finite values of at most
    half the largest magnitude (such as sines): the count of ``real`` values between them."""
    dtype, itype = _DTYPES[real]
    mask = np.array(np.iinfo(itype).max >> 1, dtype=itype)

    def ordered(v):
        # sign and magnitude onto one monotone integer line, -0 and +0 both at 0
        bits = np.asarray(v, dtype=dtype).view(itype)
        magnitude = (bits & mask).astype(np.int64)
        return np.where(bits > mask, -magnitude, magnitude)

    return np.abs(ordered(x) - ordered(y))


def probe_operations(spec, target, real, pairs=None, build_dir=None, angle_bound=1e6):
    """Hold the target's arithmetic against IEEE 754 and the host's libm on ``pairs``.

    Parameters
    ----------
    spec : ControllerSpec
        Supplies the header (``qube_real_t``).
    target : str or Target
    real : {"float", "double"}
    pairs : array_like (N, 2), optional
        Default :func:`operand_pairs`.
    build_dir : str or os.PathLike, optional
    angle_bound : float
        ``|a|`` up to which the libm ulp differences are collected (the
        controller's input bound).

    Returns
    -------
    OperationProbe
    """
    pairs = operand_pairs(real) if pairs is None else np.asarray(pairs, dtype=np.float64)
    dtype, itype = _DTYPES[real]
    firmware = build_ops_firmware(spec, target, real, build_dir)
    with Session(firmware, build_dir) as session:
        bits, flags = session.run_operations(pairs)
    a, b = (pairs[:, 0].astype(dtype), pairs[:, 1].astype(dtype))
    with np.errstate(all="ignore"):
        expected = np.column_stack([a + b, a - b, a * b, np.fmod(a, b)]).astype(dtype)
        want_flags = ((a <= b).astype(int) | (a < b).astype(int) << 1 | (a >= b).astype(int) << 2
                      | (a > b).astype(int) << 3 | np.isfinite(a).astype(int) << 4)
    got = bits.view(dtype)
    ieee = len(IEEE_OPERATIONS)
    same = (bits[:, :ieee] == expected.view(itype)) | (np.isnan(got[:, :ieee])
                                                       & np.isnan(expected))
    mismatches = {name: int(np.count_nonzero(~same[:, i]))
                  for i, name in enumerate(IEEE_OPERATIONS)}
    mismatches["compare"] = int(np.count_nonzero(flags != want_flags))
    first = ()
    bad = np.argwhere(~same)
    if bad.size:
        i, j = bad[0]
        first = (OPERATIONS[j], float(a[i]), float(b[i]), hex(int(bits[i, j])),
                 hex(int(expected.view(itype)[i, j])))
    libm_mismatches = libm_max_ulps = None
    functions = host_libm(real)
    if functions is not None:
        libm_mismatches, libm_max_ulps = {}, {}
        near = np.isfinite(a) & (np.abs(a) <= angle_bound)
        for column, (name, function) in enumerate(zip(LIBM_OPERATIONS, functions), ieee):
            mine, theirs = got[:, column], function(a)
            differ = ~((mine.view(itype) == theirs.view(itype))
                       | (np.isnan(mine) & np.isnan(theirs)))
            libm_mismatches[name] = int(np.count_nonzero(differ))
            ulps = ulp_distance(mine[near], theirs[near], real)
            libm_max_ulps[name] = int(ulps.max(initial=0))
    return OperationProbe(pairs=int(pairs.shape[0]), mismatches=mismatches, first=first,
                          libm_mismatches=libm_mismatches, libm_max_ulps=libm_max_ulps,
                          angle_bound=float(angle_bound))


class TargetLibm:
    """The target's ``sin`` and ``cos`` as Python functions, one probe exchange per new argument.

    For replaying the Python reference controller with the target's
    library in place of the host's (``tests/test_pil_swingup.py``): if
    the replay equals the target's output to the bit, the library's
    rounding is the only difference. A context manager (the probe's
    emulator runs while it is open); answers are cached per argument.

    Parameters
    ----------
    spec : ControllerSpec
    target : str or Target
    real : {"float", "double"}
    build_dir : str or os.PathLike, optional
    """

    def __init__(self, spec, target, real, build_dir=None):
        self.real = real
        self._session = Session(build_ops_firmware(spec, target, real, build_dir), build_dir)
        self._cache = {}
        self.calls = 0

    def __enter__(self):
        return self

    def __exit__(self, *exc_info):
        self._session.close(check=exc_info[0] is None)

    def _both(self, x):
        x = float(x)
        if x not in self._cache:
            bits, _ = self._session.run_operations([[x, 1.0]])
            values = bits.view(_DTYPES[self.real][0])[0]
            self._cache[x] = (float(values[4]), float(values[5]))
            self.calls += 1
        return self._cache[x]

    def sin(self, x):
        """The target's ``sin(x)``."""
        return self._both(x)[0]

    def cos(self, x):
        """The target's ``cos(x)``."""
        return self._both(x)[1]
