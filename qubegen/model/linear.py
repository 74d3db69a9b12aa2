"""Numeric linear models: A, B, C for a parameter set, variant and equilibrium.

Sign convention: at upright the state is ``x = [theta, alpha - pi,
theta_dot, alpha_dot]`` (rad, rad/s), at the hanging equilibrium
``x = [theta, alpha, theta_dot, alpha_dot]``; u = V_m (V); the outputs are
the two measured angles, ``y = C x``. The positive direction of alpha makes
both rows of B at upright positive (eq (24)); see ``derive/lagrange.py``.

A model is returned only if it is right to rounding: where a step of A or B
overflows, underflows or divides by zero (a mass-matrix determinant of 0,
for example), the result must match an evaluation without exponent limits,
or the parameters are refused with one line that names the quantity and the
keys behind it.
"""
from dataclasses import dataclass
from functools import lru_cache
import math
import sys
from types import SimpleNamespace

import mpmath
import numpy as np

from qubegen.model import eom
from qubegen.errors import ModelError
from qubegen.model.params import PARAMETER_NAMES, load_parameters

STATE_NAMES = {"upright": ("theta", "alpha - pi", "theta_dot", "alpha_dot"),
               "down": ("theta", "alpha", "theta_dot", "alpha_dot")}
ALPHA_EQ = {"upright": math.pi, "down": 0.0}
OUTPUT_NAMES = ("theta", "alpha")
#: The normal doubles, in decades: beyond them a value is inf, or subnormal
#: (a few digits) or 0.
LOG10_MAX = math.log10(sys.float_info.max)
LOG10_MIN = math.log10(sys.float_info.min)
#: How far a result may be from the reference: rounding in some 30 operations
#: with terms of one sign is below 1e-14.
REFERENCE_RTOL = 1e-12
DETERMINANT = "the mass-matrix determinant"
UNITS_HINT = "check the units of the masses, lengths and inertias (kg, m, kg m^2)"


@dataclass(frozen=True)
class LinearModel:
    """``x_dot = A x + B u``, ``y = C x`` about an equilibrium.

    Attributes
    ----------
    A : numpy.ndarray, (4, 4)
    B : numpy.ndarray, (4, 1), rad/(V s^2) in the acceleration rows
    C : numpy.ndarray, (2, 4)
    variant, at : str
        The model variant and the equilibrium (``"upright"``/``"down"``).
    alpha_eq : float
        alpha at the equilibrium (rad).
    state : tuple of str
        State names.
    params : qubegen.model.params.Parameters
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    variant: str
    at: str
    alpha_eq: float
    state: tuple
    params: object

    def exact_matrices(self):
        """A, B, C as sympy matrices of rationals, from the symbolic model.

        The generated expressions (:mod:`qubegen.model.eom`) evaluated in exact
        arithmetic at the exact binary value of each parameter: the float
        ``A`` and ``B`` agree with these to rounding. Relations the physics makes exact
        stay exact (for example the theta_dot column of ``A`` is a multiple
        of ``B``, so a coefficient of G(s) is exactly 0, where the rounded
        floats leave a 1e-14 residue).
        """
        import sympy  # here: importing it costs 0.25 s, and only exact arithmetic needs it
        exact = SimpleNamespace(**{name: sympy.Rational(value) for name, value
                                   in zip(PARAMETER_NAMES, self.params.values())})
        A = sympy.Matrix(eom.function(self.variant, f"{self.at}_A")(exact))
        B = sympy.Matrix(eom.function(self.variant, f"{self.at}_B")(exact))
        if B.shape == (1, 4):
            B = B.T
        return A, B, sympy.Matrix(self.C.astype(int).tolist())

    @property
    def eigenvalues(self):
        """Eigenvalues of A (open-loop poles, 1/s), sorted by real then imaginary part."""
        return np.array(sorted(np.linalg.eigvals(self.A), key=lambda z: (z.real, z.imag)))


def linear_model(params, variant="quanser", at="upright"):
    """The linear model of ``variant`` about ``at``, evaluated for ``params``.

    Parameters
    ----------
    params : qubegen.model.params.Parameters
    variant : {"quanser", "rigid", "paper"}
    at : {"upright", "down"}
        ``paper`` (eq (23)) exists at upright only.
    """
    eom.check_variant(variant)
    if at not in eom.EQUILIBRIA:
        raise ModelError(f"at: expected one of {eom.EQUILIBRIA}, got {at!r}")
    if variant == "paper" and at != "upright":
        raise ModelError("at: the 'paper' variant (eq (23)) is linearized at upright only, got 'down'")
    A = _checked_matrix(params, variant, at, "A")
    B = _checked_matrix(params, variant, at, "B")
    C = np.hstack([np.eye(2), np.zeros((2, 2))])
    return LinearModel(A, B, C, variant, at, ALPHA_EQ[at], STATE_NAMES[at], params)


def _checked_matrix(params, variant, at, which):
    """``A`` or ``B`` in double precision, refused unless it is right to rounding."""
    fn = eom.function(variant, f"{at}_{which}")
    value = _computed(fn, params)
    if value is None:
        raise ModelError(_diagnosis(params, variant, at, which))
    return value


def _computed(fn, params):
    """``fn(params)`` as a float array, or None where double precision gets it wrong.

    Python floats turn to inf or 0 silently, so the same generated code runs
    once more on numpy scalars, which raise under ``np.errstate``; where they
    do, the result stands only if it matches a reference without exponent
    limits (an underflow lost against a larger term is harmless).
    """
    try:
        value = np.array(fn(params), dtype=float)
    except (ZeroDivisionError, OverflowError):
        return None
    try:
        with np.errstate(all="raise"):
            fn(_scalars(params, np.float64))
    except FloatingPointError:
        return value if not _wrong_entries(value, _reference(fn, params)) else None
    return value


def _scalars(params, kind):
    return SimpleNamespace(**{n: kind(v) for n, v in zip(PARAMETER_NAMES, params.values())})


def _reference(fn, params):
    """``fn(params)`` in mpmath, whose exponent range has no limit."""
    with mpmath.workprec(64):
        return np.array(fn(_scalars(params, mpmath.mpf)), dtype=object)


def _wrong_entries(value, reference):
    """Indices where ``value`` is not ``reference`` to rounding, or not a normal double."""
    wrong = []
    for index, exact in np.ndenumerate(reference):
        size = abs(exact)
        if size == 0:
            ok = value[index] == 0.0
        else:
            ok = (sys.float_info.min <= size <= sys.float_info.max
                  and abs(value[index] - exact) <= REFERENCE_RTOL * size)
        if not ok:
            wrong.append(tuple(int(i) for i in index))
    return wrong


def _diagnosis(params, variant, at, which):
    """The one-line refusal: which quantity leaves the double range, and from which keys."""
    fn = eom.function(variant, f"{at}_{which}")
    with np.errstate(all="ignore"):  # inf and nan mark the wrong entries here
        value = np.array(fn(_scalars(params, np.float64)), dtype=float)
    wrong = set(_wrong_entries(value, _reference(fn, params)))
    entries = [entry for entry in _entries(variant, at, which) if entry[0] in wrong]
    values = dict(zip(PARAMETER_NAMES, params.values()))
    found = _first_finding(values, entries, which)
    if found is None:  # a partial product inside the generated code
        keys = sorted(set().union(*(_keys(entry) for entry in entries)))
        culprits = [key for key in keys if _computed(fn, params.replace(**{key: _default(key)}))
                    is not None]
        found = (False, f"an intermediate result of {which} overflows or underflows",
                 f"from {_shown(values, culprits)}" if culprits else
                 f"{which} depends on {_shown(values, keys)}")
    singular, what, detail = found
    head = (f"parameters give a singular linear model ({variant}, {at})" if singular else
            f"the linear model ({variant}, {at}) cannot be computed in double precision")
    return f"{params.source}: {head}: {what} ({detail}); {UNITS_HINT}"


@lru_cache(maxsize=None)
def _default(key):
    """A parameter's value in the default set: the yardstick for which key is to blame."""
    return getattr(load_parameters(), key)


def _first_finding(values, entries, which):
    """(singular, what, detail) of the first quantity out of the double range, or None.

    The generated A and B are rational in the parameters with terms of one
    sign, so magnitudes are summed in decades, where nothing overflows.
    """
    for index, numerator, denominators in entries:
        for poly, label, _ in denominators:
            found = _poly_finding(values, poly, label, reciprocal=True)
            if found:
                return found
        found = _poly_finding(values, numerator, f"the numerator of {which}{list(index)}")
        if found:
            return found
        ratio = _log10(values, numerator[0]) - sum(
            power * _log10(values, poly[0]) for poly, _, power in denominators)
        if _verdict(ratio):
            keys = sorted(_keys((index, numerator, denominators)))
            return (False, f"{which}{list(index)} = {_magnitude(ratio)} {_verdict(ratio)}",
                    f"it depends on {_shown(values, keys)}")
    return None


def _poly_finding(values, poly, label, reciprocal=False):
    """The polynomial (or its reciprocal), or a power in it, out of the double range."""
    terms, text = poly
    total = _log10(values, terms)
    verdict = _verdict(total) or (reciprocal and _verdict(-total)
                                  and "has a reciprocal that underflows")
    if verdict and label == text:  # a parameter alone, such as Rm
        return (False, f"1/{label} = {_magnitude(-total)} {_verdict(-total) or verdict}",
                _shown(values, [label]))
    if verdict:
        largest = max(terms, key=lambda term: _term_log10(values, term))
        names = [name for name, _ in largest[1]]
        singular = label == DETERMINANT and total < LOG10_MIN
        quantity = label if label == text else f"{label} {text}"
        return (singular, f"{quantity} = {_magnitude(total)} "
                          f"{'underflows to 0' if singular else verdict}",
                f"largest term {_term_text(largest)}: {_shown(values, names)}")
    for _, powers in terms:
        for name, exponent in powers:
            size = exponent * math.log10(values[name]) if values[name] > 0.0 else -math.inf
            if _verdict(size):  # a power alone, or an input value that is subnormal
                power = _term_text((1.0, ((name, exponent),)))
                return (False, f"{power} = {_magnitude(size)} in {label} {_verdict(size)}",
                        _shown(values, [name]))
    return None


def _verdict(log10_size):
    """"overflows" or "underflows" where a magnitude (in decades) is not a normal double."""
    if log10_size > LOG10_MAX:
        return "overflows"
    if -math.inf < log10_size < LOG10_MIN:  # -inf is an exact zero, which is fine
        return "underflows"
    return ""


def _term_log10(values, term):
    coefficient, powers = term
    if any(values[name] == 0.0 for name, _ in powers):
        return -math.inf
    return math.log10(abs(coefficient)) + sum(e * math.log10(values[name])
                                              for name, e in powers)


def _log10(values, terms):
    """log10 of the sum of the terms' magnitudes (-inf for none)."""
    logs = [_term_log10(values, term) for term in terms]
    top = max(logs, default=-math.inf)
    if top == -math.inf:
        return top
    return top + math.log10(sum(10.0 ** (x - top) for x in logs))


def _magnitude(log10_size):
    """A magnitude given in decades, as ``4.6e-622``."""
    if log10_size == -math.inf:
        return "0"
    exponent = math.floor(log10_size)
    mantissa = round(10.0 ** (log10_size - exponent), 1)
    if mantissa >= 10.0:
        mantissa, exponent = mantissa / 10.0, exponent + 1
    return f"{mantissa:g}e{exponent:+d}"


def _shown(values, names):
    return ", ".join(f"{name} = {values[name]!r}" for name in names)


def _keys(entry):
    _, numerator, denominators = entry
    polys = [numerator] + [poly for poly, _, _ in denominators]
    return {name for terms, _ in polys for _, powers in terms for name, _ in powers}


def _term_text(term):
    coefficient, powers = term
    factors = [f"{name}^{e}" if e > 1 else name for name, e in powers]
    return " ".join(([f"{coefficient:g}"] if coefficient != 1.0 else []) + factors)


@lru_cache(maxsize=None)
def _entries(variant, at, which):
    """The non-constant entries of A or B as ``(index, numerator, denominators)``.

    Each polynomial is ``(terms, text)``, a term ``(coefficient, ((name,
    power), ...))``; each denominator factor comes with its label and power.
    Computed once per model with SymPy, only when a parameter set is refused.
    """
    import sympy  # here: only a refused parameter set needs it
    symbols = {name: sympy.Symbol(name, positive=True) for name in PARAMETER_NAMES}
    matrix = np.array(eom.function(variant, f"{at}_{which}")(SimpleNamespace(**symbols)),
                      dtype=object)
    entries = []
    for index, entry in np.ndenumerate(matrix):
        entry = sympy.sympify(entry)
        if entry.is_number:
            continue
        numerator, denominator = sympy.fraction(sympy.together(entry))
        denominators = tuple(
            (_poly(factor), DETERMINANT if factor.is_Add else str(factor), power)
            for factor, power in sympy.factor_list(denominator)[1])
        entries.append((tuple(int(i) for i in index), _poly(numerator), denominators))
    return tuple(entries)


def _poly(expr):
    """A SymPy polynomial as ``(terms, text)`` (see :func:`_entries`)."""
    import sympy  # as in _entries
    terms = []
    for term in sympy.Add.make_args(sympy.expand(expr)):
        coefficient, rest = term.as_coeff_Mul()
        powers = tuple(sorted((str(s), int(e)) for s, e in rest.as_powers_dict().items()))
        terms.append((float(coefficient), powers))
    text = " + ".join(_term_text(term) for term in terms).replace("+ -", "- ")
    return tuple(terms), text
