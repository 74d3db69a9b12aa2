"""The sampled-data balance loop as it runs, linearized at upright and broken at the plant input.

What :func:`qubegen.sim.simulate.simulate` (and the C loop of
:mod:`qubegen.sim.sil`) does at each sample ``t_k = k Ts``: it samples both
angles, ``y_k = [theta(t_k), alpha(t_k)]``; the controller computes ``u_k``
from ``y_k`` (and its filter state, which holds ``y_{k-1}`` and
``v_{k-1}``); and ``u_k`` is held by the zero-order hold over
``[t_k, t_{k+1})``. So ``u_k`` depends on ``y_k`` through a direct
feedthrough, and there is **no sample of computational delay** in the loop;
the ZOH's own lag (about half a sample at low frequency) is part of the
sampled plant ``P(z)``. A real unit that applies ``u_k`` one sample late is
modelled by ``input_delay=1`` (``input_delay`` samples of pure delay at the
plant input), which the simulator does not have.

The loop, for the upright linearization ``x' = A x + B u`` (``x = [theta,
alpha - pi, theta_dot, alpha_dot]``):

* plant: ``x_{k+1} = A_d x_k + B_d w_k`` with ``(A_d, B_d)`` the ZOH sampling
  of ``(A, B)`` at ``Ts`` (:func:`qubegen.design.dlqr.zoh_discretize`);
* velocity filters (:func:`qubegen.controller.reference.filter_coefficients`):
  ``v_k = a v_{k-1} + b (y_k - y_{k-1})`` on each angle, realised with the
  state ``s_k = v_k - b y_k``, ``s_{k+1} = a s_k + b (a - 1) y_k``, so
  ``v_k = s_k + b y_k`` (one state per angle: the minimal realisation);
* integral action (``spec.K_i``, ``--method lqi``): the controller's
  integrator ``z_{k+1} = z_k + Ts theta_k`` (forward Euler on the measured
  arm angle, :mod:`qubegen.controller.reference` step 7), one more state;
* control: ``u_k = -K f_k`` with the features ``f_k = [theta_k - theta_r,
  alpha_k - pi, v_theta_k, v_alpha_k] = M xi_k`` (the reference and the wrap
  do not enter a small-signal loop), and with integral action the fifth
  feature ``z_k`` with the fifth gain ``K_i``: ``u_k = -K f_k - K_i z_k``;
  ``xi = [x, s, z, delay line]``.

So with integral action ``L(z)`` gains ``K_i Ts / (z - 1)`` (``z`` here the
transform variable) acting on the sampled ``theta``, a second pole at
``z = 1`` beside the arm's. The integrator's anti-windup (it stops while the output
saturates) and its clamp are inactive in a small-signal loop, and the
reference's feed into ``z`` (``spec.integral_feed``) is on the reference
path only: neither is in the loop.

Breaking the loop at the plant input (``w`` in, ``u`` out), the return ratio
is ``L(z) = K M (z I - A_0)^{-1} B_0`` with ``A_0`` the open loop, and the
closed loop is ``A_cl = A_0 - B_0 K M``. Every frequency response here is
computed from the resolvent of the *stable* ``A_cl`` (the open loop has the
arm's pole at ``z = 1`` and the pendulum's outside the unit circle):
``g(z) = M (z I - A_cl)^{-1} B_0`` (one entry per gain) gives
``T = K g = L / (1 + L)`` and ``L = T / (1 - T)``.
"""
from dataclasses import dataclass

import numpy as np

from qubegen.controller.reference import filter_coefficients
from qubegen.controller.spec import ControllerSpec
from qubegen.design.dlqr import zoh_discretize
from qubegen.errors import QubegenError
from qubegen.model.linear import LinearModel, linear_model

#: Names of the four state gains, in the order of ``K``.
GAIN_NAMES = ("K_theta", "K_alpha", "K_theta_dot", "K_alpha_dot")
#: Name of the integrator's gain, the loop's fifth gain with integral action.
INTEGRAL_GAIN_NAME = "K_i"
#: Largest extra plant-input delay, in samples, a loop is built with.
MAX_INPUT_DELAY = 1000

_NX = 4


@dataclass(frozen=True, eq=False)
class SampledLoop:
    """The linear sampled-data loop of the module docstring (read-only arrays).

    Attributes
    ----------
    A0 : numpy.ndarray, shape (n, n)
        Open loop (plant, filter states, delay line) with the plant input ``w`` open.
    B0 : numpy.ndarray, shape (n, 1)
        Where ``w`` enters.
    M : numpy.ndarray, shape (m, n)
        The features ``f = M xi`` the gain multiplies (``u = -K f``); ``m``
        is 4, or 5 with integral action (the fifth feature is ``z``).
    K : numpy.ndarray, shape (m,)
        The controller's gain: ``K``, then ``K_i`` with integral action.
    Ts : float
        Sample time in seconds.
    filter : tuple of float
        ``(a, b)`` of the velocity filters.
    input_delay : int
        Extra samples of delay at the plant input (0: as the simulator runs).
    description : str
        One line: model, filter and timing, for reports.
    plant : tuple of numpy.ndarray
        ``(A, B)`` of the continuous plant, for delays that are not whole
        samples (:meth:`closed_loop_with_delay`).
    """

    A0: np.ndarray
    B0: np.ndarray
    M: np.ndarray
    K: np.ndarray
    Ts: float
    filter: tuple
    input_delay: int
    description: str
    plant: tuple = ()

    def __post_init__(self):
        for array in (self.A0, self.B0, self.M, self.K, *self.plant):
            array.setflags(write=False)

    @property
    def order(self):
        """Number of states of the loop."""
        return self.A0.shape[0]

    @property
    def integral(self):
        """True if the loop has the controller's integrator (a fifth gain ``K_i``)."""
        return self.K.size == _NX + 1

    @property
    def gain_names(self):
        """The names of the entries of ``K``: :data:`GAIN_NAMES`, then ``K_i`` with integral action."""
        return GAIN_NAMES + ((INTEGRAL_GAIN_NAME,) if self.integral else ())

    @property
    def core_order(self):
        """States before the delay line: plant, filters and, with integral action, ``z``."""
        return _NX + 2 + int(self.integral)

    def closed_loop(self, K=None, gain=1.0):
        """``A_0 - gain B_0 K M``: the closed loop with the gain ``K`` (default the loop's) times ``gain``.

        ``K`` has the loop's entries (``K_i`` last with integral action).
        ``gain`` may be complex (a constant complex factor in the loop, as
        the disk margin's ``F``); the matrix is then complex.
        """
        K = self.K if K is None else np.asarray(K, dtype=float).reshape(self.K.size)
        return self.A0 - gain * (self.B0 @ (K @ self.M)[None, :])

    def feature_response(self, theta):
        """``g(e^{j theta}) = M (e^{j theta} I - A_cl)^{-1} B_0`` at normalised frequencies.

        Parameters
        ----------
        theta : array_like
            ``omega Ts`` in rad (0 to pi).

        Returns
        -------
        numpy.ndarray, complex, shape (len(theta), m)
            One column per entry of ``K``; column ``i`` times ``K[i]`` is the loop broken at gain ``i``
            with the rest closed: ``1 + delta K[i] g_i = 0`` where scaling
            ``K[i]`` by ``1 + delta`` puts a closed-loop pole on the unit circle.
        """
        theta = np.atleast_1d(np.asarray(theta, dtype=float))
        z = np.exp(1j * theta)
        a_cl = self.closed_loop()
        n = self.order
        # one batched solve for all frequencies: (z I - A_cl) X = B_0
        systems = z[:, None, None] * np.eye(n)[None] - a_cl[None]
        rhs = np.broadcast_to(self.B0.astype(complex), (theta.size, n, 1))
        resolvent_b = np.linalg.solve(systems, rhs)[..., 0]
        return resolvent_b @ self.M.T

    def complementary(self, theta):
        """``T(e^{j theta}) = L / (1 + L)`` at the plant input (complex array)."""
        return self.feature_response(theta) @ self.K

    def loop_gain(self, theta):
        """The return ratio ``L(e^{j theta}) = T / (1 - T)`` (complex array; infinite at theta = 0)."""
        t = self.complementary(theta)
        with np.errstate(divide="ignore", invalid="ignore"):
            return t / (1.0 - t)

    def closed_loop_with_delay(self, delay):
        """The closed loop with ``delay`` seconds of extra, continuous delay at the plant input.

        Exact for the sampled-data loop, a delay that is not a whole number
        of samples included: with the total delay ``(m + f) Ts`` (``0 <= f < 1``,
        ``input_delay`` samples counted in) the held input reaches the plant
        as ``w_{k-m-1}`` over the first ``f Ts`` of each period and as
        ``w_{k-m}`` over the rest, so
        ``x_{k+1} = A_d x_k + B_1 w_{k-m-1} + B_2 w_{k-m}`` with
        ``B_1 = e^{A (1-f) Ts} G(f Ts)``, ``B_2 = G((1-f) Ts)`` and
        ``G(t) = int_0^t e^{A s} B ds``.

        Parameters
        ----------
        delay : float
            Seconds, ``>= 0``.

        Returns
        -------
        numpy.ndarray
            The closed-loop matrix (its eigenvalues decide stability).
        """
        A, B = self.plant
        total = self.input_delay + float(delay) / self.Ts
        m = int(np.floor(total))
        f = total - m
        # two matrix exponentials, not four: e^{A Ts} = e^{A (1-f) Ts} e^{A f Ts}
        late_phi, b_2 = zoh_discretize(A, B, (1.0 - f) * self.Ts)
        if f > 0.0:
            early_phi, early = zoh_discretize(A, B, f * self.Ts)
            a_d, b_1 = late_phi @ early_phi, late_phi @ early
        else:
            a_d, b_1 = late_phi, np.zeros((_NX, 1))
        core = self.core_order                                  # plant, filters, z
        n = core + m + 1
        a_cl = np.zeros((n, n))
        a_cl[:core, :core] = self.A0[:core, :core]
        a_cl[:_NX, :_NX] = a_d
        gain_row = np.zeros(n)
        gain_row[:core] = -(self.K @ self.M[:, :core])          # w_k = -K f_k
        line = core                                             # e_j = w_{k-j}, j = 1 .. m+1
        a_cl[line] = gain_row
        for j in range(1, m + 1):
            a_cl[line + j, line + j - 1] = 1.0
        a_cl[:_NX, line + m] += b_1[:, 0]
        a_cl[:_NX] += np.outer(b_2[:, 0], gain_row if m == 0 else np.eye(n)[line + m - 1])
        return a_cl

    def state_space(self):
        """``(A, B, C, D)`` of ``L(z)``, for python-control's ``ss(A, B, C, D, Ts)``."""
        return (np.array(self.A0), np.array(self.B0), (self.K @ self.M)[None, :],
                np.zeros((1, 1)))


def is_stable(matrix):
    """True if every eigenvalue of a discrete closed-loop matrix is strictly inside the unit circle."""
    return bool(np.max(np.abs(np.linalg.eigvals(matrix))) < 1.0)


def spectral_radius(matrix):
    """Largest ``|eigenvalue|`` of ``matrix``."""
    return float(np.max(np.abs(np.linalg.eigvals(matrix))))


def sampled_loop(lin, spec, input_delay=0):
    """The loop of the module docstring for a linear model and a controller.

    Parameters
    ----------
    lin : qubegen.model.linear.LinearModel
        Linearized at ``"upright"``.
    spec : qubegen.controller.spec.ControllerSpec
        Gain, ``Ts``, filter cut-off and discretization; with ``K_i``, the
        loop has the integrator and ``K_i`` as its fifth gain.
    input_delay : int
        Extra samples of delay between the controller and the plant (default 0,
        as :func:`qubegen.sim.simulate.simulate` runs).

    Returns
    -------
    SampledLoop

    Raises
    ------
    QubegenError
        For a model not at upright, a spec that is not a ControllerSpec, or a
        bad ``input_delay``.
    """
    if not isinstance(lin, LinearModel) or lin.at != "upright":
        raise QubegenError("lin: expected a LinearModel linearized at 'upright'")
    if not isinstance(spec, ControllerSpec):
        raise QubegenError(f"spec: expected a ControllerSpec, got {type(spec).__name__}")
    if isinstance(input_delay, bool) or not isinstance(input_delay, (int, np.integer)) \
            or not 0 <= input_delay <= MAX_INPUT_DELAY:
        raise QubegenError(f"input_delay: expected an integer 0 .. {MAX_INPUT_DELAY} samples, "
                           f"got {input_delay!r}")
    d = int(input_delay)
    integral = spec.K_i is not None
    a_d, b_d = zoh_discretize(lin.A, lin.B, spec.Ts)
    a, b = filter_coefficients(spec)
    C = np.asarray(lin.C, dtype=float)
    core = _NX + 2 + int(integral)                  # plant, filters, integrator
    n = core + d
    A0 = np.zeros((n, n))
    B0 = np.zeros((n, 1))
    A0[:_NX, :_NX] = a_d
    A0[_NX:_NX + 2, :_NX] = b * (a - 1.0) * C     # s_{k+1} = a s_k + b (a - 1) y_k
    A0[_NX:_NX + 2, _NX:_NX + 2] = a * np.eye(2)
    if integral:                                    # z_{k+1} = z_k + Ts theta_k
        A0[_NX + 2, :_NX] = spec.Ts * C[0]
        A0[_NX + 2, _NX + 2] = 1.0
    if d == 0:
        B0[:_NX] = b_d
    else:
        # delay line: e1 <- w, e_j <- e_{j-1}; the plant is driven by e_d = w_{k-d}
        B0[core, 0] = 1.0
        for j in range(1, d):
            A0[core + j, core + j - 1] = 1.0
        A0[:_NX, core + d - 1] = b_d[:, 0]
    M = np.zeros((_NX + int(integral), n))
    M[0:2, :_NX] = C                                # theta, alpha - pi
    M[2:4, :_NX] = b * C                            # v = s + b y
    M[2:4, _NX:_NX + 2] = np.eye(2)
    if integral:
        M[4, _NX + 2] = 1.0                         # z, times K_i
    return SampledLoop(A0=A0, B0=B0, M=M, K=np.array(spec.K + ((spec.K_i,) if integral else ()),
                                                     dtype=float),
                       Ts=spec.Ts, filter=(a, b), input_delay=d,
                       description=_description(lin, spec, d),
                       plant=(np.array(lin.A, dtype=float), np.array(lin.B, dtype=float)))


def _description(lin, spec, d):
    """The loop's one line for reports: model, sampling, filters, integrator, timing."""
    timing = ("u_k from y_k, held over [t_k, t_k+1) (no computational delay)" if d == 0 else
              f"u_k from y_k, applied {d} sample{'s' if d > 1 else ''} late")
    integrator = ("" if spec.K_i is None else
                  ", forward-Euler integrator of theta (K_i Ts / (z - 1))")
    return (f"'{lin.variant}' upright linearization, ZOH at Ts = {spec.Ts:g} s, "
            f"{spec.discretization} velocity filters (omega_f = {spec.omega_f:g} rad/s)"
            f"{integrator}, {timing}")


def loop_for(params, variant, spec, input_delay=0):
    """:func:`sampled_loop` for a parameter set and model variant (linearized at upright)."""
    return sampled_loop(linear_model(params, variant, "upright"), spec, input_delay)
