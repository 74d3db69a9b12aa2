"""The swing-up law of qubegen.controller.swingup against independent references.

The energy and the pendulum's momentum against the generated Lagrangian
energy (generated/qube_eom.py), the servo's feedback linearisation against the
generated state derivative, the pump sensitivity against a finite difference
of the energy rate, the kick from rest, the modes, and one closed loop from
hanging at rest through the simulator.
"""
import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest

from qubegen.controller import modes
from qubegen.controller import swingup as su
from qubegen.controller.law_ratios import LawRatios
from qubegen.controller.from_design import (balance_only, spec_from_design, supervisor_for,
                                            with_supervisor)
from qubegen.controller.reference import wrap_angle
from qubegen.design.gain import PAPER_Q_DIAGONAL, PAPER_R, design
from qubegen.errors import ParameterError
from qubegen.model import eom
from qubegen.model.linear import linear_model
from qubegen.model.nonlinear import dynamics_function
from qubegen.model.params import load_parameters
from qubegen.sim.simulate import SimOptions, simulate

P = load_parameters("qube_servo2")
SPEC = su.swingup_spec(P)
RNG = np.random.default_rng(11)


def total_energy(x):
    return eom.function("quanser", "energy")(x, P, math.sin, math.cos)[0]


def state_derivative(x, u):
    return eom.function("quanser", "state_derivative")(x, u, P, math.sin, math.cos)


def test_spec_is_floats_derived_from_the_parameters():
    assert all(isinstance(v, float) for v in dataclasses.astuple(SPEC))
    J = P.Jp + P.mp * P.Lp ** 2 / 4
    assert SPEC.E_up == pytest.approx(P.mp * P.g * P.Lp, rel=1e-15)
    assert SPEC.w0_sq == pytest.approx(P.mp * P.g * P.Lp / 2 / J, rel=1e-15)
    assert 0.0 < SPEC.V_max <= 10.0 and SPEC.W_max > SPEC.W > 0.0
    assert su.swingup_spec(P, v_max=6.0).V_max == 6.0
    with pytest.raises(ParameterError, match="v_max"):
        su.swingup_spec(P, v_max=0.0)
    with pytest.raises(ParameterError, match="params"):
        su.swingup_spec(SimpleNamespace(**P.as_dict()))


def test_swing_energy_is_the_lagrangian_energy_above_hanging_with_the_arm_at_rest():
    rest = total_energy([0.0, 0.0, 0.0, 0.0])
    for _ in range(20):
        theta, alpha, alpha_dot = RNG.uniform(-2, 2), RNG.uniform(-7, 7), RNG.uniform(-30, 30)
        x = [theta, alpha, 0.0, alpha_dot]
        w = su.pendulum_rate(SPEC, alpha, 0.0, alpha_dot)
        assert w == alpha_dot
        assert su.swing_energy(SPEC, alpha, alpha_dot, w) == pytest.approx(
            total_energy(x) - rest, rel=1e-12, abs=1e-15)
    upright = total_energy([0.0, math.pi, 0.0, 0.0]) - rest
    assert su.swing_energy(SPEC, math.pi, 0.0, 0.0) == pytest.approx(upright, rel=1e-14)
    assert upright == pytest.approx(SPEC.E_up, rel=1e-14)


def test_pendulum_rate_is_the_momentum_of_the_lagrangian_over_J():
    J = P.Jp + P.mp * P.Lp ** 2 / 4
    h = 1e-5
    for _ in range(20):
        x = RNG.uniform([-2, -7, -20, -30], [2, 7, 20, 30])
        up, dn = x.copy(), x.copy()
        up[3] += h
        dn[3] -= h
        p_alpha = (total_energy(up) - total_energy(dn)) / (2 * h)   # dT/d(alpha_dot)
        assert su.pendulum_rate(SPEC, x[1], x[2], x[3]) == pytest.approx(p_alpha / J, rel=1e-7)


def test_the_servo_voltage_gives_the_commanded_arm_acceleration():
    for _ in range(30):
        x = RNG.uniform([-2, -7, -20, -30], [2, 7, 20, 30])
        accel = RNG.uniform(-300, 300)
        V = su.arm_voltage(SPEC, x[1], x[2], x[3], accel)
        assert state_derivative(x, V)[2] == pytest.approx(accel, rel=1e-9, abs=1e-9)


def test_pump_sensitivity_is_the_derivative_of_the_energy_rate_by_the_arm_speed():
    # with lam = 1 the energy is p^2 / 2J + mgl (1 - cos): hold p (so w) and
    # vary the arm speed; dE/dt from the generated dynamics, by central difference
    spec = dataclasses.replace(SPEC, lam=1.0, t_lead=0.0, half_lead_sq=0.0,
                               dp_pump=P.Dp * SPEC.kappa)

    def energy_rate(alpha, w, theta_dot):
        alpha_dot = w - spec.kappa * math.cos(alpha) * theta_dot
        x = [0.0, alpha, theta_dot, alpha_dot]
        xd = state_derivative(x, 0.0)
        h = 1e-6
        xn = [x[i] + h * xd[i] for i in range(4)]
        xp = [x[i] - h * xd[i] for i in range(4)]
        e = lambda z: su.swing_energy(spec, z[1], z[3], su.pendulum_rate(spec, z[1], z[2], z[3]))
        return (e(xn) - e(xp)) / (2 * h)

    for _ in range(15):
        alpha, w = RNG.uniform(-3, 3), RNG.uniform(-20, 20)
        d = 1e-3
        slope = (energy_rate(alpha, w, d) - energy_rate(alpha, w, -d)) / (2 * d)
        B = su.pump_sensitivity(spec, alpha, w, w)   # alpha_dot = w at theta_dot = 0
        # the arm row's own forcing (Dr, back-EMF) also moves the arm at u = 0 but
        # not the momentum; B is d(dE/dt)/d(theta_dot) at fixed p
        assert B == pytest.approx(slope, rel=2e-4, abs=1e-7)


def test_kick_from_rest_is_deterministic_and_nonzero():
    V = su.swingup_voltage(SPEC, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert V > 1.0
    assert su.arm_speed_reference(SPEC, 0.0, 0.0, 0.0, 0.0, 1.0) == SPEC.W
    assert su.swingup_voltage(SPEC, 0.0, 0.0, 0.0, 0.0, 0.0) == V


def test_voltage_is_capped_and_the_braking_curve_turns_the_arm_back():
    for _ in range(200):
        x = RNG.uniform([-3, -7, -30, -40], [3, 7, 30, 40])
        assert abs(su.swingup_voltage(SPEC, *x, RNG.uniform(0, 5000))) <= SPEC.V_max
    # the pendulum nearly at rest on the side that makes the relay push outwards: inside
    # the braking curve the reference is the relay less the centring; near the soft limit
    # it is the curve k_soft (theta_soft - |theta|), which stops the arm at theta_soft
    # (an arm moving at r covers r / k_soft more: it stops there, exponentially)
    for sign in (1.0, -1.0):
        alpha = -0.05 * sign
        inside = su.arm_speed_reference(SPEC, 0.0, alpha, 0.0, 0.0, 1.0)
        assert inside * sign == SPEC.W
        for theta in (SPEC.theta_soft - 0.3, SPEC.theta_soft, SPEC.theta_soft + 0.1):
            r = su.arm_speed_reference(SPEC, sign * theta, alpha, 0.0, 0.0, 1.0)
            relay = SPEC.W - SPEC.k_center * theta
            assert r * sign == pytest.approx(min(relay, SPEC.k_soft * (SPEC.theta_soft - theta)),
                                             rel=1e-12, abs=1e-12)
        assert su.arm_speed_reference(SPEC, sign * (SPEC.theta_soft + 0.1), alpha, 0.0, 0.0,
                                      1.0) * sign < 0.0
    # whatever the pendulum does, the reference never points out beyond the curve
    for _ in range(500):
        theta, alpha = RNG.uniform(-2.5, 2.5), RNG.uniform(-7, 7)
        theta_dot, alpha_dot = RNG.uniform(-20, 20), RNG.uniform(-30, 30)
        r = su.arm_speed_reference(SPEC, theta, alpha, theta_dot, alpha_dot, RNG.uniform(0.2, 1))
        assert r <= max(SPEC.k_soft * (SPEC.theta_soft - theta), -SPEC.W_max) + 1e-12
        assert r >= min(-SPEC.k_soft * (SPEC.theta_soft + theta), SPEC.W_max) - 1e-12


def test_pump_is_slowed_above_horizontal_by_k_up():
    # the same state but the energy gain and the relay saturated: above horizontal the
    # reference is scaled by 1 + k_up cos(alpha), below it is not
    assert 0.0 < SPEC.k_up < 1.0
    for alpha in (2.2, 2.6, 0.5, 1.2):
        spec0 = dataclasses.replace(SPEC, k_up=0.0, k_center=0.0)
        spec1 = dataclasses.replace(SPEC, k_center=0.0)
        r0 = su.arm_speed_reference(spec0, 0.0, alpha, 0.0, 1.0, 1.0)
        r1 = su.arm_speed_reference(spec1, 0.0, alpha, 0.0, 1.0, 1.0)
        scale = 1.0 + SPEC.k_up * math.cos(alpha) if math.cos(alpha) < 0.0 else 1.0
        assert r1 == pytest.approx(r0 * scale, rel=1e-12)
        assert abs(r0) > 0.1 * SPEC.W


def test_the_swing_count_saturates_and_the_relaxation_and_growth_follow_it():
    # the supervisor's modes and their hysteresis are tested in test_supervisor.py
    enter, leave = math.degrees(SPEC.catch_enter), math.degrees(SPEC.catch_exit)
    assert 10.0 <= enter <= 20.0 < leave <= 30.0  # inside the paper's 20 degrees, hysteresis
    assert modes.next_swing_count(SPEC, 17.0) == 18.0
    assert modes.next_swing_count(SPEC, SPEC.n_max - 1.0) == SPEC.n_max
    assert modes.next_swing_count(SPEC, SPEC.n_max) == SPEC.n_max
    assert su.relax_factor(SPEC, SPEC.n_relax) == SPEC.r_min
    assert su.relax_factor(SPEC, 0.0) == 1.0
    # the margin's growth: none until n_relax, linear over n_grow, then held
    assert su.margin_growth(SPEC, 0.0) == su.margin_growth(SPEC, SPEC.n_relax) == 1.0
    assert su.margin_growth(SPEC, SPEC.n_relax + SPEC.n_grow / 2.0) == 1.0 + SPEC.margin_grow / 2.0
    assert su.margin_growth(SPEC, SPEC.n_max) == su.margin_growth(SPEC, 1e9) == 1.0 + 0.6
    assert SPEC.n_max == SPEC.n_relax + 2000.0  # 2 s at 1 kHz


SWING_UP, BALANCE = "swing-up", "balance"


def _next_mode(mode, alpha):
    """The law's proposed windows with hysteresis, without the supervisor's gate and faults."""
    e = abs(wrap_angle(alpha - math.pi))
    if mode == SWING_UP and e <= SPEC.catch_enter:
        return BALANCE
    if mode == BALANCE and e > SPEC.catch_exit:
        return SWING_UP
    return mode


class _Combined:
    """Swing-up + LQR balance, the reference controller's Tustin filters (as the study)."""

    def __init__(self):
        lin = linear_model(P, "quanser", "upright")
        self.K = tuple(float(k) for k in design(lin.A, lin.B, "lqr", Q=PAPER_Q_DIAGONAL,
                                                 R=PAPER_R).K)
        self.V_max = 15.0                      # the balance law's cap (the paper's)
        wt = 50.0 * 1e-3                       # omega_f Ts of the velocity filters
        self.a, self.b = (2 - wt) / (2 + wt), 2 * 50.0 / (2 + wt)
        self.reset()

    def reset(self):
        self.prev = None
        self.td = self.ad = 0.0
        self.mode, self.n, self.status, self.k, self.catch_k = SWING_UP, 0.0, 0, 0, -1

    def step(self, theta, alpha, theta_ref):
        if self.prev is not None:
            self.td = self.a * self.td + self.b * (theta - self.prev[0])
            self.ad = self.a * self.ad + self.b * (alpha - self.prev[1])
        self.prev = (theta, alpha)
        mode = _next_mode(self.mode, alpha)
        if mode != self.mode and mode == SWING_UP:
            self.n = 0.0
        self.mode = mode
        self.k += 1
        if mode == BALANCE:
            if self.catch_k < 0:
                self.catch_k = self.k - 1
            K = self.K
            u = -(K[0] * (theta - theta_ref) + K[1] * wrap_angle(alpha - math.pi)
                  + K[2] * self.td + K[3] * self.ad)
            self.status = 1
            return max(-self.V_max, min(self.V_max, u))
        u = su.swingup_voltage(SPEC, theta, alpha, self.td, self.ad, self.n)
        self.n = modes.next_swing_count(SPEC, self.n)
        self.status = 16
        return u


def _run(duration, noise=True, params=P):
    ctrl = _Combined()
    opts = SimOptions(duration=duration, x0=(0.0, 0.0, 0.0, 0.0), step_time=0.0, step_size=0.0,
                      noise=noise, quantize=True, seed=3)
    return ctrl, simulate(dynamics_function(params, "quanser"), ctrl, opts, integrator="interpreted")


def test_the_kick_starts_the_pendulum_hanging_motionless():
    _, res = _run(0.3, noise=False)
    assert np.max(np.abs(res.x[:, 1])) > math.radians(5.0)
    assert np.max(np.abs(res.u)) <= SPEC.V_max


@pytest.mark.parametrize("damping", [(P.Dr, P.Dp), (1e-3, 5e-5)], ids=["paper", "quanser"])
def test_closed_loop_from_hanging_catches_and_balances(damping):
    plant = P.replace(Dr=damping[0], Dp=damping[1])
    ctrl, res = _run(6.0, params=plant)
    # the paper's damping, the heaviest of the study, is caught after 4.0 s (median of 50
    # noise seeds), once the centring has relaxed; Quanser's in under 1 s
    assert 0 <= ctrl.catch_k <= 5000, "reached the catch window within 5 s"
    assert ctrl.mode == BALANCE
    assert abs(wrap_angle(res.x[-1, 1] - math.pi)) < math.radians(3.0)
    assert np.max(np.abs(res.x[:, 0])) < su.ARM_LIMIT
    swing = (res.flags & 16) != 0
    assert np.max(np.abs(res.u[swing])) <= SPEC.V_max


def test_the_margin_pays_the_damping_loss_of_a_free_swing_to_the_top():
    """L = 2 Dp / (J w0): the energy a damped pendulum (arm held) loses from the bottom
    to its turning point near upright, over E_up, against an ODE solution (SciPy)."""
    from scipy.integrate import solve_ivp

    light = P.replace(Dp=5e-5)
    no_damping = su.swingup_spec(light.replace(Dp=0.0))
    spec = su.swingup_spec(light)
    loss = 2.0 * (spec.margin_half - no_damping.margin_half) / LawRatios().margin
    J, mgl = spec.J, spec.mgl
    a_dot0 = 2.0 * math.sqrt(spec.w0_sq)  # E_up at the bottom

    def f(t, x):
        return [x[1], (-mgl * math.sin(x[0]) - light.Dp * x[1]) / J]

    def turning(t, x):
        return x[1]
    turning.terminal = True
    sol = solve_ivp(f, (0.0, 5.0), [0.0, a_dot0], events=turning, rtol=1e-10, atol=1e-12)
    alpha_peak = sol.y_events[0][0][0]
    lost = spec.E_up - mgl * (1.0 - math.cos(alpha_peak))
    assert lost / spec.E_up == pytest.approx(loss, rel=0.1)  # first order in Dp


def test_the_pump_scales_with_the_pendulum_and_k_up_with_its_geometry():
    """W / w0 (the arm's swing) is the same for every set; k_up grows with Lp / (2 Lr).

    The same ratios for all three (the 24 cm pendulum's own heavy ones are tested apart).
    """
    sets = {name: su.swingup_spec(load_parameters(name), ratios=LawRatios())
            for name in ("qube_servo2", "qube_servo3", "long_pendulum")}
    ratios = [s.W / math.sqrt(s.w0_sq) for s in sets.values()]
    assert max(ratios) == pytest.approx(min(ratios), rel=1e-12)
    for name, spec in sets.items():  # c_s / m_c is Lp / (2 Lr) for a rod
        params = load_parameters(name)
        assert spec.c_s / spec.m_c == pytest.approx(params.Lp / (2 * params.Lr), rel=1e-12)
    assert 0.0 < sets["qube_servo3"].k_up < sets["qube_servo2"].k_up < 0.5  # Lp 12.9 vs 13 cm
    assert sets["long_pendulum"].k_up == 1.0  # 24 cm on the same arm: no pumping near upright
    # a lightly damped set asks for less margin than a heavily damped one
    assert sets["qube_servo3"].margin_half < sets["qube_servo2"].margin_half


def test_the_design_ratios_scale_the_constants_and_bad_ones_are_one_line_errors():
    ratios = LawRatios()
    doubled = su.swingup_spec(P, ratios=dataclasses.replace(ratios, w=2.0 * ratios.w))
    w0 = math.sqrt(P.mp * P.g * P.Lp / 2.0 / (P.Jp + P.mp * P.Lp ** 2 / 4.0))
    assert doubled.W == pytest.approx(2.0 * ratios.w * w0, rel=1e-15)
    assert su.swingup_spec(P).W == pytest.approx(ratios.w * w0, rel=1e-15)
    with pytest.raises(ParameterError, match=r"^ratios\.band: expected a finite number, got nan$"):
        LawRatios(band=math.nan)
    with pytest.raises(ParameterError, match=r"^ratios\.t_relax: expected a number > 0, got 0\.0$"):
        LawRatios(t_relax=0)
    with pytest.raises(ParameterError, match=r"^ratios\.w_keep: expected a number in \[0, 1\]"):
        LawRatios(w_keep=1.5)
    # integers are numbers: converted, so the derived spec is all floats
    assert su.swingup_spec(P, ratios=LawRatios(w_keep=1, lam=1)).W_keep == 1.0
    # and the ratios reach the whole controller's spec
    keep = LawRatios(w_keep=0.5)
    assert supervisor_for(P, ratios=keep).swingup.W_keep == 0.5
    lin = linear_model(P, "quanser", "upright")
    whole = spec_from_design(design(lin.A, lin.B, "lqr"), P, "quanser")
    assert with_supervisor(balance_only(whole), P, ratios=keep).supervisor.swingup.W_keep == 0.5
    with pytest.raises(ParameterError, match=r"^ratios: expected LawRatios or None, got dict$"):
        su.swingup_spec(P, ratios={"w": 1.0})


def test_the_cut_slows_the_pump_to_w_keep_plus_its_share_of_the_scale():
    # hanging at rest (the kick, r = +W) at the arm's centre: r is the pump's speed itself
    kicked = [su.arm_speed_reference(SPEC, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, scale)
              for scale in (1.0, 0.7, 0.05)]
    assert kicked[0] == SPEC.W
    assert kicked[1] == pytest.approx(SPEC.W * (SPEC.W_keep + 0.7 * (1.0 - SPEC.W_keep)),
                                      rel=1e-15)
    assert kicked[2] == pytest.approx(SPEC.W * 0.335, rel=1e-15)  # W_keep = 0.3 at the floor


def test_the_cut_slows_the_pump_in_its_energy_branch_too():
    # rising at 60 degrees, far below the target energy and with |B| far beyond B0: the
    # energy gain and the relay both saturate, so r is the pump's speed (no centring at 0)
    alpha, alpha_dot = math.radians(60.0), 3.0
    w = su.pendulum_rate(SPEC, alpha, 0.0, alpha_dot)
    assert su.swing_energy(SPEC, alpha, alpha_dot, w) < 0.5 * SPEC.E_up
    assert abs(su.pump_sensitivity(SPEC, alpha, alpha_dot, w) * SPEC.inv_B0) > 1.0
    full, floor = (su.arm_speed_reference(SPEC, 0.0, alpha, 0.0, alpha_dot, 1.0, 1.0, scale)
                   for scale in (1.0, 0.05))
    assert abs(full) == SPEC.W
    assert floor == pytest.approx(full * 0.335, rel=1e-15)  # W_keep + (1 - W_keep) 0.05


def test_every_law_constant_is_documented_for_the_header():
    # each SwingUpSpec field becomes a QUBE_LAW_* macro whose comment is its doc
    names = {item.name for item in dataclasses.fields(su.SwingUpSpec)}
    assert names == set(modes.LAW_FIELD_DOCS)
    assert all(doc and doc != name for name, doc in modes.LAW_FIELD_DOCS.items())


def test_a_pendulum_heavy_for_its_motor_gets_the_heavy_ratios():
    # the regime follows the motor's stall torque over the gravity torque at 90 degrees,
    # computed here by hand from the shipped files: 0.05 / 0.0471 for the 24 cm pendulum
    from qubegen.controller.law_ratios import HEAVY_RATIOS, HEAVY_TORQUE_RATIO, torque_ratio
    long, servo2 = load_parameters("long_pendulum"), load_parameters("qube_servo2")
    assert torque_ratio(long, 10.0) == pytest.approx(
        (0.042 * 10.0 / 8.4) / (0.040 * 9.81 * 0.24 / 2.0), rel=1e-15)
    assert torque_ratio(long, 10.0) < HEAVY_TORQUE_RATIO
    assert su.swingup_spec(long) == su.swingup_spec(long, ratios=HEAVY_RATIOS)
    w0 = math.sqrt(su.swingup_spec(long).w0_sq)
    assert su.swingup_spec(long).W == pytest.approx(1.3 * w0, rel=1e-15)
    # the QUBE-Servo 2 and 3 keep the tuned ratios, to the bit (generated/ is unchanged)
    for name in ("qube_servo2", "qube_servo3"):
        p = load_parameters(name)
        assert su.swingup_spec(p) == su.swingup_spec(p, ratios=LawRatios())
    assert torque_ratio(servo2, 10.0) > 3.0
    # given ratios win over the regime
    assert su.swingup_spec(long, ratios=LawRatios()).W == pytest.approx(0.808 * w0, rel=1e-15)


def test_the_prediction_lead_keeps_the_10_v_reversal_time_below_10_v():
    # by hand from the shipped file: the filter lag, the reversal of the pump's arm speed
    # W = 0.808 w0 at the stall torque of max(V_max, 10 V), and the tuned extra (tuned ratios
    # throughout: below 6.1 V the QUBE-Servo 2 is a heavy pendulum for its motor)
    def lead_by_hand(volts):
        J = P.Jp + P.mp * P.Lp ** 2 / 4.0
        w0 = math.sqrt(P.mp * P.g * P.Lp / 2.0 / J)
        J_a = P.Jr + P.mp * P.Lr ** 2
        return 1.0 / 50.0 + 0.808 * w0 * J_a / (P.kt * volts / P.Rm) - 0.00083
    for cap in (4.0, 8.0, 10.0):
        assert su.swingup_spec(P, v_max=cap, ratios=LawRatios()).t_lead == pytest.approx(lead_by_hand(10.0), rel=1e-13)
    for cap in (12.0, 15.0):
        assert su.swingup_spec(P, v_max=cap, ratios=LawRatios()).t_lead == pytest.approx(lead_by_hand(cap), rel=1e-13)
