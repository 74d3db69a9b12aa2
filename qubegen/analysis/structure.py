"""Controllability, observability, poles and zeros of a state-space model.

Paper Section 2.1 (eqs 2 and 3) and Section 3: the realization (A, B, C) is
minimal when the controllability matrix [B AB ... A^{n-1} B] and the
observability matrix [C; CA; ...; CA^{n-1}] both have rank n.

Ranks are numerical: the number of singular values above
``rtol * sigma_max``, with ``rtol = max(rows, cols) * eps`` by default (the
tolerance of :func:`numpy.linalg.matrix_rank`, eps the double machine
epsilon).  The tolerance is relative so that the rank does not depend on the
overall scale (the units) of the matrix, whose entries grow with the powers
of A.
"""
from dataclasses import dataclass
import math

import numpy as np

from qubegen.errors import QubegenError
from qubegen.analysis.state_space import validate_state_space

__all__ = [
    "Analysis",
    "controllability_matrix",
    "observability_matrix",
    "numerical_rank",
    "analyze",
    "analysis_report",
]


def controllability_matrix(A, B):
    """The controllability matrix [B, AB, ..., A^{n-1} B] of eq (2).

    Parameters
    ----------
    A : array_like, shape (n, n)
        System matrix.
    B : array_like, shape (n, m)
        Input matrix (a 1-D array of length n is one column).

    Returns
    -------
    numpy.ndarray, shape (n, n m)
    """
    A, B, _ = validate_state_space(A, B=B)
    blocks = [B]
    for _ in range(A.shape[0] - 1):
        blocks.append(A @ blocks[-1])
    return np.hstack(blocks)


def observability_matrix(A, C):
    """The observability matrix [C; CA; ...; CA^{n-1}] of eq (3).

    Parameters
    ----------
    A : array_like, shape (n, n)
        System matrix.
    C : array_like, shape (l, n)
        Output matrix (a 1-D array of length n is one row).

    Returns
    -------
    numpy.ndarray, shape (l n, n)
    """
    A, _, C = validate_state_space(A, C=C)
    blocks = [C]
    for _ in range(A.shape[0] - 1):
        blocks.append(blocks[-1] @ A)
    return np.vstack(blocks)


def numerical_rank(M, rtol=None):
    """The number of singular values of M above ``rtol * sigma_max``.

    Parameters
    ----------
    M : numpy.ndarray, 2-D
        A finite real matrix.
    rtol : float, optional
        Relative tolerance; default ``max(M.shape) * numpy.finfo(float).eps``.

    Returns
    -------
    int

    Raises
    ------
    QubegenError
        If ``rtol`` is not a finite number in [0, 1).
    """
    if rtol is None:
        rtol = max(M.shape) * np.finfo(float).eps
    elif not (isinstance(rtol, (int, float)) and math.isfinite(rtol) and 0 <= rtol < 1):
        raise QubegenError(f"rtol: expected a finite number in [0, 1), got {rtol!r}")
    sigma = np.linalg.svd(M, compute_uv=False)
    if sigma.size == 0 or sigma[0] == 0.0:
        return 0
    return int(np.count_nonzero(sigma > rtol * sigma[0]))


@dataclass(frozen=True)
class Analysis:
    """Structural facts about a realization (A, B, C).

    Attributes
    ----------
    n : int
        Number of states.
    ctrb_rank : int
        Numerical rank of the controllability matrix, eq (2).
    obsv_rank : int
        Numerical rank of the observability matrix, eq (3).
    minimal : bool
        ``ctrb_rank == obsv_rank == n``: controllable and observable.
    poles : tuple of complex
        Eigenvalues of A in rad/s, sorted by real then imaginary part.
    """

    n: int
    ctrb_rank: int
    obsv_rank: int
    minimal: bool
    poles: tuple


def analyze(A, B, C, rtol=None):
    """Controllability, observability and poles of (A, B, C).

    Parameters
    ----------
    A, B, C : array_like
        The state-space matrices (see
        :func:`qubegen.analysis.state_space.validate_state_space`).
    rtol : float, optional
        Relative rank tolerance, see :func:`numerical_rank`.

    Returns
    -------
    Analysis
    """
    A, B, C = validate_state_space(A, B, C)
    n = A.shape[0]
    with np.errstate(over="ignore", invalid="ignore"):  # overflow is reported below
        ctrb, obsv = controllability_matrix(A, B), observability_matrix(A, C)
    if not (np.all(np.isfinite(ctrb)) and np.all(np.isfinite(obsv))):
        raise QubegenError("A: expected entries small enough that A^(n-1) B and "
                           "C A^(n-1) stay finite, got an overflow")
    ctrb_rank = numerical_rank(ctrb, rtol)
    obsv_rank = numerical_rank(obsv, rtol)
    poles = tuple(complex(p) for p in np.sort_complex(np.linalg.eigvals(A)))
    return Analysis(n=n, ctrb_rank=ctrb_rank, obsv_rank=obsv_rank,
                    minimal=ctrb_rank == n and obsv_rank == n, poles=poles)


def _pairs(values):
    """Complex numbers as JSON-ready [re, im] lists."""
    return [[z.real, z.imag] for z in values]


def analysis_report(A, B, C, output_names=("theta", "alpha"), rtol=None):
    """The JSON-ready analysis that ``qubegen analyze --json`` prints.

    Parameters
    ----------
    A, B, C : array_like or sympy.Matrix of rationals
        A single-input realization: B has one column (the paper's SIMO form).
        Ranks and poles use floats; G(s) and the Smith-McMillan form use the
        exact values (see :func:`qubegen.analysis.transfer.transfer_polynomials`).
    output_names : tuple or list of str, optional
        One name per row of C, used as the ``output`` of each transfer
        function.
    rtol : float, optional
        Relative rank tolerance, see :func:`numerical_rank`.

    Returns
    -------
    dict
        ``ctrb_rank``, ``obsv_rank``, ``minimal``; ``transfer_functions``, a
        list of ``{"output", "num", "den"}`` (reduced, monic denominator);
        ``smith_mcmillan`` with ``diagonal`` (``[num, den]`` pairs),
        ``pole_polynomial`` and ``zero_polynomial``; ``poles`` (eigenvalues of
        A) and ``transmission_zeros`` (roots of the zero polynomial), each as
        ``[re, im]`` pairs.  Polynomials are float coefficient lists, highest
        power first.

    Raises
    ------
    QubegenError
        If the matrices are invalid, B has more than one column, or
        ``output_names`` does not name each output once.
    """
    # SymPy only here: the ranks and poles above are numeric, and every gain design
    # needs them without paying SymPy's import.
    from qubegen.analysis.smith_mcmillan import smith_mcmillan_form
    from qubegen.analysis.transfer import (LAPLACE_S, poly_coefficients,
                                           polynomials_to_matrix, transfer_polynomials)

    A_f, B_f, C_f = validate_state_space(A, B, C)
    if B_f.shape[1] != 1:
        raise QubegenError(f"B: expected a single input column (n, 1), got {B_f.shape}")
    if (not isinstance(output_names, (list, tuple)) or len(output_names) != C_f.shape[0]
            or not all(isinstance(name, str) for name in output_names)):
        raise QubegenError(f"output_names: expected {C_f.shape[0]} strings (one per "
                           f"row of C), got {output_names!r}")
    facts = analyze(A_f, B_f, C_f, rtol)
    polys = transfer_polynomials(A, B, C, LAPLACE_S)  # exact where A, B, C are
    form = smith_mcmillan_form(polynomials_to_matrix(polys), LAPLACE_S)
    return {
        "ctrb_rank": facts.ctrb_rank,
        "obsv_rank": facts.obsv_rank,
        "minimal": facts.minimal,
        "transfer_functions": [
            {"output": name, "num": list(poly_coefficients(num)),
             "den": list(poly_coefficients(den))}
            for name, ((num, den),) in zip(output_names, polys)],
        "smith_mcmillan": {
            "diagonal": [[list(eps), list(psi)] for eps, psi in form.diagonal_coefficients],
            "pole_polynomial": list(form.pole_coefficients),
            "zero_polynomial": list(form.zero_coefficients),
        },
        "poles": _pairs(facts.poles),
        "transmission_zeros": _pairs(form.transmission_zeros),
    }

