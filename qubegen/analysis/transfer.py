"""The transfer-function matrix of a state-space model, computed exactly.

For ``x' = A x + B u``, ``y = C x`` the transfer-function matrix is the
paper's eq (13),

.. math:: G(s) = C (sI - A)^{-1} B .

Every float entry of A, B and C is turned into the rational number it
represents exactly in binary (``sympy.Rational(float(x))``; 41.6 becomes
5854679515581645/140737488355328), so nothing is rounded: G(s) is the exact
transfer matrix of the double-precision matrices.  Each element is then
reduced by the exact polynomial gcd over QQ, so a factor cancels exactly when
it is common in the data, for example the pole at ``s = 0`` that the alpha
output of the pendulum never sees because theta does not enter the dynamics.
Numerically *near* but not exact cancellations (a pole and a zero 1e-12
apart) are deliberately kept; they are a property of the data, not of
rounding in this computation.

The numerators come from the matrix determinant lemma,
``det(sI - A + b_j c_i) = det(sI - A) (1 + c_i (sI - A)^{-1} b_j)``, so

.. math:: c_i (sI - A)^{-1} b_j = \\frac{\\det(sI - A + b_j c_i) - \\det(sI - A)}{\\det(sI - A)},

which needs only exact characteristic polynomials over QQ
(``DomainMatrix.charpoly``).
"""
from dataclasses import dataclass

import numpy as np
import sympy
from sympy import QQ
from sympy.polys.matrices import DomainMatrix

from qubegen.analysis.state_space import validate_state_space
from qubegen.errors import QubegenError

__all__ = [
    "TransferElement",
    "TransferMatrix",
    "transfer_polynomials",
    "transfer_matrix_exact",
    "polynomials_to_matrix",
    "transfer_matrix",
    "reduce_fraction",
    "poly_coefficients",
    "poly_roots",
]

#: The Laplace variable used when the caller does not pass one.
LAPLACE_S = sympy.Symbol("s")


def _exact(matrix, given):
    """``given`` exactly, as a QQ DomainMatrix of the shape of ``matrix``.

    A sympy matrix of rationals is taken as it is; anything else by the
    exact binary value of each float entry of ``matrix`` (its validated
    float form), so float residue is kept, not rounded away.
    """
    if isinstance(given, sympy.MatrixBase):
        entries = [sympy.Rational(entry) for entry in given]
        rows = [entries[i * matrix.shape[1]:(i + 1) * matrix.shape[1]]
                for i in range(matrix.shape[0])]
    else:
        rows = [[sympy.Rational(float(x)) for x in row] for row in matrix]
    return DomainMatrix([[QQ.from_sympy(x) for x in row] for row in rows], matrix.shape, QQ)


def transfer_polynomials(A, B, C, s=LAPLACE_S):
    """Exact reduced numerator and denominator of every element of G(s).

    Parameters
    ----------
    A, B, C : array_like or sympy.Matrix
        The state-space matrices, see :func:`validate_state_space`. Floats
        are taken at their exact binary value; a sympy matrix of rationals
        (:meth:`qubegen.model.linear.LinearModel.exact_matrices`) as it is, so an
        exactly cancelling coefficient comes out as exactly 0.
    s : sympy.Symbol, optional
        The Laplace variable of the returned polynomials.

    Returns
    -------
    tuple of tuple of (sympy.Poly, sympy.Poly)
        ``result[i][j] = (num, den)`` over QQ for output i and input j, with
        common factors cancelled and ``den`` monic; a zero element is
        ``(0, 1)``.
    """
    if not isinstance(s, sympy.Symbol):
        raise QubegenError(f"s: expected a sympy.Symbol, got {type(s).__name__}")
    A_f, B_f, C_f = validate_state_space(A, B, C)
    A_q, B_q, C_q = _exact(A_f, A), _exact(B_f, B), _exact(C_f, C)
    A, B, C = A_f, B_f, C_f
    char_a = sympy.Poly(A_q.charpoly(), s, domain=QQ)
    result = []
    for i in range(C.shape[0]):
        row = []
        for j in range(B.shape[1]):
            bordered = A_q - B_q[:, j] * C_q[i, :]
            num = sympy.Poly(bordered.charpoly(), s, domain=QQ) - char_a
            row.append(reduce_fraction(num, char_a))
        result.append(tuple(row))
    return tuple(result)


def reduce_fraction(num, den):
    """Cancel the exact gcd of ``num / den`` and make the denominator monic.

    Parameters
    ----------
    num, den : sympy.Poly
        Polynomials over QQ in the same variable, ``den`` nonzero.

    Returns
    -------
    (sympy.Poly, sympy.Poly)
        The reduced pair; ``(0, 1)`` when ``num`` is zero.
    """
    if num.is_zero:
        return num, sympy.Poly(1, den.gens[0], domain=QQ)
    common = num.gcd(den)
    num, den = num.exquo(common), den.exquo(common)
    lead = den.LC()
    return num.quo_ground(lead), den.quo_ground(lead)


def transfer_matrix_exact(A, B, C, s=LAPLACE_S):
    """The exact transfer-function matrix G(s) = C (sI - A)^{-1} B, eq (13).

    Parameters
    ----------
    A, B, C : array_like
        The state-space matrices, see :func:`validate_state_space`.
    s : sympy.Symbol, optional
        The Laplace variable.

    Returns
    -------
    sympy.Matrix, shape (l, m)
        Element (i, j) is ``num / den`` with exact rational coefficients,
        reduced, denominator monic (see :func:`transfer_polynomials`).
    """
    return polynomials_to_matrix(transfer_polynomials(A, B, C, s))


def polynomials_to_matrix(polys):
    """A sympy Matrix of ``num / den`` from nested (num, den) Poly pairs.

    Parameters
    ----------
    polys : tuple of tuple of (sympy.Poly, sympy.Poly)
        As returned by :func:`transfer_polynomials`.

    Returns
    -------
    sympy.Matrix
    """
    return sympy.Matrix([[num.as_expr() / den.as_expr() for num, den in row]
                         for row in polys])


def poly_coefficients(poly):
    """Float coefficients of a polynomial over QQ, highest power first.

    Parameters
    ----------
    poly : sympy.Poly
        A univariate polynomial with rational coefficients.

    Returns
    -------
    tuple of float
        Each coefficient correctly rounded to double; ``(0.0,)`` for zero.

    Raises
    ------
    QubegenError
        If a coefficient is beyond the double range.
    """
    try:
        return tuple(float(c) for c in poly.all_coeffs())
    except OverflowError:
        raise QubegenError(
            f"polynomial {poly.as_expr()}: expected coefficients within the "
            f"double range, got one beyond it") from None


def poly_roots(poly):
    """Roots of a polynomial over QQ, repeated by multiplicity, sorted.

    The polynomial is first split exactly into square-free factors
    (``Poly.sqf_list``) so that repeated roots, such as a double integrator's
    ``s**2``, are found accurately; each factor's roots are the eigenvalues of
    its companion matrix (:func:`numpy.roots`).

    Parameters
    ----------
    poly : sympy.Poly
        A nonzero univariate polynomial with rational coefficients.

    Returns
    -------
    tuple of complex
        Sorted by real part, then imaginary part (:func:`numpy.sort_complex`).
    """
    roots = []
    for factor, multiplicity in poly.sqf_list()[1]:
        roots.extend(np.roots(poly_coefficients(factor)).tolist() * multiplicity)
    return tuple(complex(r) for r in np.sort_complex(np.array(roots, dtype=complex)))


@dataclass(frozen=True)
class TransferElement:
    """One reduced element num(s)/den(s) of G(s), in floats.

    Attributes
    ----------
    num : tuple of float
        Numerator coefficients, highest power first.
    den : tuple of float
        Monic denominator coefficients, highest power first.
    zeros : tuple of complex
        Roots of the numerator (empty for a zero or constant numerator).
    poles : tuple of complex
        Roots of the denominator, in rad/s.
    """

    num: tuple
    den: tuple
    zeros: tuple
    poles: tuple


@dataclass(frozen=True)
class TransferMatrix:
    """The transfer-function matrix G(s) = C (sI - A)^{-1} B in floats.

    Attributes
    ----------
    elements : tuple of tuple of TransferElement
        ``elements[i][j]`` is the transfer function from input j to output i.
    """

    elements: tuple

    @property
    def shape(self):
        """(l, m): the number of outputs and of inputs."""
        return (len(self.elements), len(self.elements[0]))


def transfer_matrix(A, B, C):
    """The transfer-function matrix of (A, B, C), exact then rounded to floats.

    Parameters
    ----------
    A, B, C : array_like
        The state-space matrices, see :func:`validate_state_space`.

    Returns
    -------
    TransferMatrix
        Reduced elements with monic denominators and their zeros and poles.
    """
    elements = []
    for row in transfer_polynomials(A, B, C):
        elements.append(tuple(
            TransferElement(
                num=poly_coefficients(num),
                den=poly_coefficients(den),
                zeros=() if num.is_zero else poly_roots(num),
                poles=poly_roots(den))
            for num, den in row))
    return TransferMatrix(elements=tuple(elements))
