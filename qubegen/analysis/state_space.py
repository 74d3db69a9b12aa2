"""State-space matrices checked and made float: the one door of every analysis and design.

Numeric only, so that designing a gain (which needs the controllability
matrix) does not import SymPy, whose import alone takes 0.3-0.6 s of every
``qubegen montecarlo``, ``simulate`` or ``codegen``. An exact SymPy matrix
(``LinearModel.exact_matrices()``) is still accepted: it can only exist once
SymPy is imported, so looking it up in ``sys.modules`` is enough.
"""
import sys

import numpy as np

from qubegen.errors import QubegenError

__all__ = ["validate_state_space"]


def _real_finite_2d(name, value, vector_shape=None):
    """Return ``value`` as a 2-D float array or raise naming ``name``.

    A 1-D ``value`` is reshaped to ``vector_shape`` (for example ``(-1, 1)``)
    when that is given.
    """
    sympy = sys.modules.get("sympy")  # a SymPy matrix exists only once SymPy is imported
    if sympy is not None and isinstance(value, sympy.MatrixBase):
        # an exact matrix (for example LinearModel.exact_matrices()): rational entries only
        bad = [entry for entry in value if not entry.is_Rational]
        if bad:
            raise QubegenError(f"{name}: expected a matrix of rational numbers, got {bad[0]}")
        value = [[float(entry) for entry in row] for row in value.tolist()]
    try:
        array = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise QubegenError(f"{name}: expected a real numeric array, got {exc}") from None
    if array.dtype.kind not in "biuf":
        raise QubegenError(
            f"{name}: expected a real numeric array, got dtype {array.dtype}")
    if array.ndim == 1 and vector_shape is not None:
        array = array.reshape(vector_shape)
    if array.ndim != 2:
        raise QubegenError(f"{name}: expected a 2-D array, got {array.ndim}-D "
                           f"with shape {array.shape}")
    array = array.astype(float)
    if not np.all(np.isfinite(array)):
        bad = tuple(int(k) for k in np.argwhere(~np.isfinite(array))[0])
        raise QubegenError(
            f"{name}: expected finite entries, got {array[bad]} at index {bad}")
    return array


def validate_state_space(A, B=None, C=None):
    """Check (A, B, C) and return them as 2-D float arrays.

    Parameters
    ----------
    A : array_like or sympy.Matrix of rationals, shape (n, n)
        System matrix, n >= 1.
    B : array_like, shape (n, m), optional
        Input matrix, m >= 1.  A 1-D array of length n is taken as the single
        column b of the paper's SIMO form (1).  None skips the check.
    C : array_like, shape (l, n), optional
        Output matrix, l >= 1.  A 1-D array of length n is one output row.
        None skips the check.

    Returns
    -------
    A, B, C : numpy.ndarray or None
        Float copies with shapes (n, n), (n, m), (l, n); None where None was
        passed.

    Raises
    ------
    QubegenError
        If an argument is not a real finite numeric array of the right shape;
        the message names the argument, the expected and the actual shape.
    """
    A = _real_finite_2d("A", A)
    n = A.shape[0]
    if n < 1 or A.shape != (n, n):
        raise QubegenError(f"A: expected a square (n, n) array with n >= 1, "
                           f"got shape {A.shape}")
    if B is not None:
        B = _real_finite_2d("B", B, vector_shape=(-1, 1))
        if B.shape[0] != n or B.shape[1] < 1:
            raise QubegenError(f"B: expected shape ({n}, m) with m >= 1, got {B.shape}")
    if C is not None:
        C = _real_finite_2d("C", C, vector_shape=(1, -1))
        if C.shape[1] != n or C.shape[0] < 1:
            raise QubegenError(f"C: expected shape (l, {n}) with l >= 1, got {C.shape}")
    return A, B, C
