"""LQR with integral action (LQI): the arm error's integral as a fifth state.

The balance law ``u = -K (x - x_r)`` leaves a steady arm error under a
constant torque on the arm ``d`` (a disturbance, or Coulomb friction): at
rest ``K_theta e = d Rm / kt``. Integral action adds the state

.. math:: z = \\int (\\theta - \\theta_r) \\, dt \\quad \\text{(rad s)},

so that ``x_a = [theta - theta_r, alpha - pi, theta_dot, alpha_dot, z]``,
``x_a' = A_a x_a + B_a u`` with ``A_a = [[A, 0], [e_1^T, 0]]`` and
``B_a = [B; 0]`` (:func:`augment`), and the law
``u = -K (x - x_r) - K_i z``. A rest point with ``z`` constant has
``theta = theta_r`` exactly, whatever constant torque acts.

The gain is continuous LQR on the augmented model (:func:`lqi`, through
CasADi's Newton solve of :func:`qubegen.design.lqr.lqr`), like the default
``lqr`` method, with the weight ``Q_a = diag(Q, q_i)``. The controller
samples the integrator by forward Euler, ``z_{k+1} = z_k + Ts e_k``
(:mod:`qubegen.controller.reference`): at 1 kHz the integrator's pole
(about -0.8 1/s for the default :data:`LQI_Q_DIAGONAL`) and the balance
poles (down to -51 1/s) are 60 to 4,000 times slower than the sample rate,
so the continuous design and the sampled loop differ by O(Ts);
:func:`sampled_loop` gives the sampled loop's matrix (ZOH plant, forward
Euler integrator) to check that it is stable, which the design does.
Why continuous and not the discrete LQR of the sampled augmented model:
the velocity filters and the one-sample computation are outside both
models anyway, and the continuous gain keeps the method's four balance
gains next to the ``lqr`` method's with the same weights.

A reference step excites the integrator: at rest without a disturbance
``u = 0`` forces ``z = 0``, so the error's integral over the whole response
is 0, and an arm that arrives late (every real response does) must
overshoot to pay it back (16 % on the paper's pi/2 step with the default
weights). So the reference also feeds the integrator: each change ``dr``
of the arm reference adds ``c dr`` to ``z`` (:func:`integral_feed`, the
feed ``c`` in s), with ``c`` chosen so that the step's initial condition
``[-dr e_1, c dr]`` has no component along the slowest closed-loop mode (the
integrator's): ``w^T (-e_1 + c e_5) = 0`` for its left eigenvector ``w``.
The step then runs on the fast (LQR-like) poles alone: no overshoot on the
linear model, settled in 1.07 s. A disturbance still excites the slow mode,
which removes it. The feed is part of the reference path only, so it does
not change the loop's poles or margins.

Weights: ``--Q`` takes five entries with ``--method lqi``, the fifth ``q_i``
weighing ``z`` (1/(rad s)^2 against R's 1/V^2); four entries take the
default ``q_i``. The default, ``q_i = 10`` on the paper's (31)
(:data:`LQI_Q_DIAGONAL`), puts the integrator's pole near -0.8 1/s: a
constant torque's error decays with a time constant of about 1.2 s, and
the four balance poles move by less than 2 % from the ``lqr`` design's.
"""
import numpy as np

from qubegen.design.lqr import lqr
from qubegen.design.placement import as_finite_array, input_column, system_matrix
from qubegen.errors import DesignError

#: The default weight on ``z``, in 1/(rad s)^2 (R = 1 per V^2): see the module docstring.
LQI_Q_INTEGRAL = 10.0
#: The default augmented weight diagonal: the paper's (31), then ``q_i``.
LQI_Q_DIAGONAL = (15.0, 4.0, 0.5, 0.2, LQI_Q_INTEGRAL)


def augment(A, B):
    """The model with ``z' = theta - theta_r`` as a fifth state.

    Parameters
    ----------
    A : array_like, shape (n, n)
        The upright model; its first state is ``theta`` (rad).
    B : array_like, shape (n,) or (n, 1)

    Returns
    -------
    tuple of numpy.ndarray
        ``A_a`` (n + 1, n + 1) and ``B_a`` (n + 1, 1).
    """
    A = system_matrix(A)
    n = A.shape[0]
    b = input_column(B, n, name="B")
    A_a = np.zeros((n + 1, n + 1))
    A_a[:n, :n] = A
    A_a[n, 0] = 1.0
    B_a = np.zeros((n + 1, 1))
    B_a[:n, 0] = b
    return A_a, B_a


def lqi(A, B, Q, R):
    """Continuous LQR on the augmented model of :func:`augment`.

    Parameters
    ----------
    A, B : array_like
        The upright model (n states, one input).
    Q : array_like, shape (n + 1, n + 1)
        Weight on ``[x, z]``.
    R : array_like, shape (1, 1)

    Returns
    -------
    qubegen.design.riccati.LQRResult
        ``K`` of shape (1, n + 1): the balance gains, then ``K_i`` (V/(rad s));
        ``closed_loop_poles`` of ``A_a - B_a K``.

    Raises
    ------
    DesignError
        As :func:`qubegen.design.lqr.lqr` (for example a zero weight on ``z``:
        its mode at 0 is then not detectable).
    """
    A_a, B_a = augment(A, B)
    return lqr(A_a, B_a, Q, R)


def integral_feed(A_a, B_a, K_a):
    """The reference's feed ``c`` (s) into the integrator: the slowest mode left unexcited.

    Parameters
    ----------
    A_a, B_a : numpy.ndarray
        The augmented model of :func:`augment`.
    K_a : array_like, shape (1, n + 1)
        The augmented gain ``[K, K_i]``.

    Returns
    -------
    float
        ``c = Re(w_0 conj(w_n)) / |w_n|^2`` for the left eigenvector ``w`` of
        the closed-loop pole nearest 0: the exact solution of
        ``w^T (-e_1 + c e_n) = 0`` for a real pole, its least-squares
        solution for a complex one (large weights on ``z``).
    """
    import scipy.linalg  # here: importing it costs time, and only lqi needs it
    closed = A_a - B_a @ np.asarray(K_a, dtype=float).reshape(1, -1)
    values, left = scipy.linalg.eig(closed, left=True, right=False)
    w = left[:, int(np.argmin(np.abs(values)))].conj()  # eig gives w^H A = lambda w^H
    n = closed.shape[0] - 1
    return float((w[0] * np.conj(w[n])).real / abs(w[n]) ** 2)


def sampled_loop(A, B, K, K_i, Ts):
    """The sampled closed loop's matrix: ZOH plant, forward-Euler integrator.

    ``x_{k+1} = A_d x_k + B_d u_k``, ``z_{k+1} = z_k + Ts theta_k`` and
    ``u_k = -K x_k - K_i z_k`` (the controller's arithmetic without its
    velocity filters and saturation). A necessary check only: the design
    layer knows nothing of the controller's filters, so a gain that this
    loop accepts may still be too fast for them (``--Q 15,4,0.5,0.2,1e12``
    passes here, ``K_i = -1e6``, and falls in ``qubegen simulate``); the
    simulation and ``qubegen robustness`` run the loop with its filters.

    Parameters
    ----------
    A, B : array_like
        The continuous upright model (n states, one input).
    K : sequence of n float
    K_i : float
    Ts : float
        Sample time in seconds.

    Returns
    -------
    numpy.ndarray, shape (n + 1, n + 1)
    """
    from qubegen.design.dlqr import zoh_discretize  # dlqr imports lqr, as this module does
    Ad, Bd = zoh_discretize(A, B, Ts)
    n = Ad.shape[0]
    K = as_finite_array("K", K).reshape(1, n)
    loop = np.zeros((n + 1, n + 1))
    loop[:n, :n] = Ad - Bd @ K
    loop[:n, n] = -Bd[:, 0] * float(K_i)
    loop[n, 0] = Ts
    loop[n, n] = 1.0
    return loop


def check_sampled_loop(A, B, K, K_i, Ts):
    """Raise unless the sampled loop of :func:`sampled_loop` is stable (spectral radius < 1)."""
    radius = float(np.max(np.abs(np.linalg.eigvals(sampled_loop(A, B, K, K_i, Ts)))))
    if not radius < 1.0:
        raise DesignError(f"Q: expected weights whose LQI gain stabilises the loop sampled at "
                          f"Ts = {Ts!r} s, got spectral radius {radius:.6g} (weigh z less)")
    return radius
