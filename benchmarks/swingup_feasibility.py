"""Can the pendulums the swing-up law fails on be swung up at all? Optimal control says.

For the runs of ``benchmarks/bench_swingup.py`` that fail (same draw, same
C batch), and a few that succeed as a control, solve with CasADi + IPOPT
the swing-up of the true (perturbed) ``quanser`` model from hanging at rest:
``|V| <= V_cap``, ``|theta| <= theta_max``, voltage held over ``dt`` (ZOH),
multiple shooting with one RK4 step per interval, ``N`` intervals.

Per set and cap, in order:

1. *upright at rest by 9 s* (sufficient for a catch): maximize the height
   ``-cos alpha(T)`` at ``T = 9 s`` with ``|alpha_dot(T)|, |theta_dot(T)|
   <= 0.5 rad/s``, from several warm starts (the law's own simulated pump, a
   voltage bang-bang at the pendulum's frequency with arm centring).
   Feasible ("rest") if the arrival lies within 3 degrees of upright. (A
   looser arrival, ``|theta_dot| <= 10 rad/s`` anywhere in the arm range,
   was tried first and is not catchable: the arm arrives at its limit at
   full speed and the LQR loses it.)
2. *earliest rest*: if feasible, ``T`` free (``0.5 ms <= dt <= 15 ms``),
   minimize ``T`` under the same arrival; the time found bounds the minimum
   from above.
3. if not feasible, the necessary condition: maximize the height at ``T``
   with any rates. Printed as the closest approach and ``E/E_up``; above 17
   degrees the pendulum cannot even enter the catch window.
4. the trajectory is re-integrated with SciPy's ``solve_ivp`` (DOP853,
   rtol 1e-10) under the same held voltages, so a "feasible" is checked by
   an integrator other than the OCP's RK4; the reported arrival angle is the
   re-integrated one.

An infeasible answer from IPOPT is no proof (local optima); the script
prints, beside it, the best height reached with any arrival rate (as
``E/E_up`` of the arm-frame pendulum energy at ``T``) so the margin is seen.

Run from the repository root:
``python benchmarks/swingup_feasibility.py [--seed S] [--limit N] [--controls K]
[--caps 10,11,12] [--theta-max 1.5] [--params NAME] [--damping range|quanser|paper|own]``.
"""
import argparse
import math
import sys
import time

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from qubegen.controller.from_design import spec_from_design
from qubegen.design.gain import design
from qubegen.model.linear import linear_model
from qubegen.model.nonlinear import parametric_dynamics
from qubegen.model.params import PARAMETER_NAMES, load_parameters, shipped_sets
from qubegen.sim import sil
from qubegen.sim.simulate import HANGING, SimOptions

sys.path.insert(0, "benchmarks")
from bench_swingup import parameter_sets  # noqa: E402  (the benchmark's own draw)

WINDOW = math.radians(17.0)     # the supervisor's catch window
RATE_ALPHA = 0.5                # rad/s, pendulum rate at rest upright
RATE_THETA = 0.5                # rad/s, arm rate at rest upright
REST = math.radians(3.0)        # upright at rest: within this of upright
SLACK = 2.0                     # re-integrated arrival: within SLACK times REST and the rates
N = 600                         # shooting intervals
T_FIXED = 9.0                   # s, horizon of step 1
DT_MAX = 0.015                  # s, longest interval of step 2
DT_MIN = 0.0005                 # s, shortest interval of step 2 (T >= 0.3 s)
COL = {name: i for i, name in enumerate(PARAMETER_NAMES)}


def physics(p):
    """``J``, ``mgl`` of a parameter row (pendulum about its pivot)."""
    J = p[COL["Jp"]] + p[COL["mp"]] * p[COL["Lp"]] ** 2 / 4.0
    return J, p[COL["mp"]] * p[COL["g"]] * p[COL["Lp"]] / 2.0


def energy_fraction(p, alpha, alpha_dot):
    """Arm-frame pendulum energy over ``E_up = 2 mgl``."""
    J, mgl = physics(p)
    return (mgl * (1.0 - np.cos(alpha)) + 0.5 * J * alpha_dot ** 2) / (2.0 * mgl)


def build_solver():
    """One NLP for every set and cap: decision ``[dt, X (4 x N+1), U (N)]``, parameters
    ``[p (14), w_height, w_time, w_energy]``; caps and rates are bounds."""
    f = parametric_dynamics("quanser")
    dt = ca.SX.sym("dt")
    X = ca.SX.sym("X", 4, N + 1)
    U = ca.SX.sym("U", 1, N)
    P = ca.SX.sym("P", len(PARAMETER_NAMES) + 3)
    p, w_h, w_t, w_e = P[:len(PARAMETER_NAMES)], P[-3], P[-2], P[-1]
    x, u = ca.SX.sym("x", 4), ca.SX.sym("u")
    k1 = f(x, u, p)
    k2 = f(x + dt / 2 * k1, u, p)
    k3 = f(x + dt / 2 * k2, u, p)
    k4 = f(x + dt * k3, u, p)
    step = ca.Function("rk4", [x, u, dt, p], [x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    xn = step.map(N)(X[:, :-1], U, dt, p)
    gaps = ca.reshape(X[:, 1:] - xn, -1, 1)
    J = p[COL["Jp"]] + p[COL["mp"]] * p[COL["Lp"]] ** 2 / 4.0
    mgl = p[COL["mp"]] * p[COL["g"]] * p[COL["Lp"]] / 2.0
    end = X[:, -1]
    e_end = (mgl * (1 - ca.cos(end[1])) + 0.5 * J * end[3] ** 2) / (2 * mgl)
    obj = w_h * ca.cos(end[1]) + w_t * N * dt - w_e * e_end + 1e-6 * ca.sumsqr(U) / N
    g = ca.vertcat(gaps, ca.cos(end[1]))
    w = ca.vertcat(dt, ca.reshape(X, -1, 1), ca.reshape(U, -1, 1))
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.max_iter": 1500,
            "ipopt.tol": 1e-8, "ipopt.acceptable_tol": 1e-6}
    return ca.nlpsol("swingup", "ipopt", {"x": w, "f": obj, "g": g, "p": P}, opts)


def bounds(v_cap, theta_max, dt_range, arrival):
    """``lbx, ubx, lbg, ubg``; ``arrival``: constrain the catch window and rates at ``T``."""
    lo_x = np.tile([-theta_max, -np.inf, -np.inf, -np.inf], (N + 1, 1))
    hi_x = np.tile([theta_max, np.inf, np.inf, np.inf], (N + 1, 1))
    lo_x[0], hi_x[0] = HANGING, HANGING
    if arrival:
        lo_x[-1, 2:], hi_x[-1, 2:] = (-RATE_THETA, -RATE_ALPHA), (RATE_THETA, RATE_ALPHA)
    lbx = np.concatenate([[dt_range[0]], lo_x.ravel(), np.full(N, -v_cap)])
    ubx = np.concatenate([[dt_range[1]], hi_x.ravel(), np.full(N, v_cap)])
    lbg = np.zeros(4 * N + 1)
    ubg = np.zeros(4 * N + 1)
    lbg[-1] = -1.0
    ubg[-1] = -math.cos(REST) if arrival == "rest" else 1.0
    return lbx, ubx, lbg, ubg


def simulate_held(p, u, dt, x0=HANGING):
    """States at the interval ends under voltages ``u`` held ``dt`` each (SciPy DOP853)."""
    f = parametric_dynamics("quanser")
    pd = ca.DM(p)
    xs = [np.array(x0, dtype=float)]
    for uk in u:
        sol = solve_ivp(lambda t, x: np.array(f(x, uk, pd)).ravel(), (0.0, dt), xs[-1],
                        method="DOP853", rtol=1e-10, atol=1e-12)
        xs.append(sol.y[:, -1])
    return np.array(xs)


def bang_bang_guess(p, v_cap, theta_max, dt):
    """Voltage relay on the pendulum's rate sign with arm centring (a pump warm start)."""
    f = parametric_dynamics("quanser")
    pd = ca.DM(p)
    x = np.zeros(4)
    xs, us = [x], []
    for _ in range(N):
        c = math.cos(x[1])
        v = v_cap * (1.0 if x[3] * c >= 0.0 else -1.0) if abs(x[3]) > 1e-6 else v_cap
        v -= 8.0 * x[0] / theta_max * v_cap / 10.0 + 0.5 * x[2]
        v = max(-v_cap, min(v_cap, v))
        for _sub in range(5):  # RK4 substeps (a guess only)
            h = dt / 5
            k1 = np.array(f(x, v, pd)).ravel()
            k2 = np.array(f(x + h / 2 * k1, v, pd)).ravel()
            k3 = np.array(f(x + h / 2 * k2, v, pd)).ravel()
            k4 = np.array(f(x + h * k3, v, pd)).ravel()
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        xs.append(x)
        us.append(v)
    return np.array(xs), np.array(us)


def law_guess(run, dt):
    """The law's 10 s run resampled on the grid ``k dt`` (a warm start): states and mean voltages."""
    x, u = run.x, run.u
    idx = np.minimum(np.round(np.arange(N + 1) * dt / run.options.Ts).astype(int), len(x) - 1)
    per = int(round(dt / run.options.Ts))
    us = np.array([u[k * per:(k + 1) * per].mean() for k in range(N)])
    return x[idx], us


class Feasibility:
    """The NLP, built once, solved for one parameter row at a time."""

    def __init__(self, theta_max):
        self.solver = build_solver()
        self.theta_max = theta_max

    def solve(self, p, guess, v_cap, weights, dt_range, arrival):
        """One IPOPT solve; returns ``(dt, X (N+1, 4), U (N,), status)``."""
        dt0, xs, us = guess
        xs = np.array(xs, dtype=float)
        xs[:, 0] = np.clip(xs[:, 0], -self.theta_max, self.theta_max)
        x0 = np.concatenate([[dt0], xs.ravel(), np.clip(us, -v_cap, v_cap)])
        lbx, ubx, lbg, ubg = bounds(v_cap, self.theta_max, dt_range, arrival)
        x0 = np.clip(x0, lbx, ubx)
        sol = self.solver(x0=x0, p=np.concatenate([p, weights]), lbx=lbx, ubx=ubx,
                          lbg=lbg, ubg=ubg)
        w = np.array(sol["x"]).ravel()
        status = self.solver.stats()["return_status"]
        return w[0], w[1:1 + 4 * (N + 1)].reshape(N + 1, 4), w[1 + 4 * (N + 1):], status

    def best_arrival(self, p, guesses, v_cap, rates):
        """Step 1 over every warm start: the re-integrated arrival closest to upright."""
        best = None
        for guess in guesses:
            dt, X, U, status = self.solve(p, guess, v_cap, (1.0, 0.0, 0.0),
                                          (T_FIXED / N, T_FIXED / N), "rates" if rates else None)
            xr = simulate_held(p, U, dt)
            e = abs(wrap(xr[-1, 1] - math.pi))
            ok = status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
            rate_ok = abs(xr[-1, 3]) <= RATE_ALPHA * SLACK and abs(xr[-1, 2]) <= RATE_THETA * SLACK
            cand = (e if (rate_ok or not rates) else math.pi, dt, X, U, xr, status if ok else status)
            if best is None or cand[0] < best[0]:
                best = cand
            if best[0] <= (SLACK * REST if rates else WINDOW):  # feasible: no need for more warm starts
                break
        return best

    def earliest(self, p, dt, X, U, v_cap):
        """Step 2: ``T`` free, the same catchable arrival; ``(T, arrival angle)`` re-integrated."""
        dt2, X2, U2, status = self.solve(p, (dt, X, U), v_cap, (0.0, 1.0, 0.0),
                                         (DT_MIN, DT_MAX), "rest")
        xr = simulate_held(p, U2, dt2)
        e = abs(wrap(xr[-1, 1] - math.pi))
        rate_ok = abs(xr[-1, 3]) <= RATE_ALPHA * SLACK and abs(xr[-1, 2]) <= RATE_THETA * SLACK
        if status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level") or e > SLACK * REST \
                or not rate_ok:
            return N * dt, status
        return N * dt2, status


def wrap(a):
    """Angle to (-pi, pi]."""
    return math.atan2(math.sin(a), math.cos(a))


def batch_outcome(seed, runs, name="qube_servo2", damping="range"):
    """The benchmark's sets, its success mask and the single-run simulator of the law.

    ``name`` is the shipped set the law is derived from and the draws vary;
    ``damping`` is bench_swingup's (``range``, ``quanser``, ``paper``) or
    ``own``, the set's own damping +-10 % as every other parameter.
    """
    params = load_parameters(name)
    lin = linear_model(params, "quanser", "upright")
    spec = spec_from_design(design(lin.A, lin.B, "lqr"), params, "quanser")
    options = SimOptions(x0=HANGING, step_size=0.0, seed=seed)
    if damping == "own":
        sets = sil.perturbed_parameter_sets(params, runs, spread=0.1, seed=seed)
    else:
        sets = parameter_sets(params, runs, seed=seed, damping=damping)
    batch = sil.simulate_batch("quanser", spec, options, sets)
    final = np.abs(np.remainder(batch.x_final[:, 1], 2.0 * math.pi) - math.pi)
    ok = (np.isfinite(batch.catch_time) & (np.degrees(final) <= 3.0) & (batch.fault == 0)
          & (batch.max_abs_theta <= spec.supervisor.arm_limit))
    one = sil.build_sil_parametric("quanser", spec, options.Ts, options.substep)
    return params, sets, ok, lambda row: one.run(options, params=row)


def closest_deg(x):
    """Smallest ``|wrap(alpha - pi)|`` of a trajectory, degrees."""
    return math.degrees(np.min(np.abs(np.remainder(x[:, 1], 2 * math.pi) - math.pi)))


def analyse(problem, p, law_run, caps):
    """Per cap: ``(feasible, T_found or None, closest angle deg, E/E_up best)``."""
    dt = T_FIXED / N
    results = []
    guesses = [(dt, *law_guess(law_run, dt))]
    for v_cap in caps:
        guesses.append((dt, *bang_bang_guess(p, v_cap, problem.theta_max, dt)))
        e, dt1, X, U, xr, status = problem.best_arrival(p, guesses, v_cap, rates=True)
        if e <= SLACK * REST:
            T, _ = problem.earliest(p, dt1, X, U, v_cap)
            results.append((True, T, math.degrees(e), energy_fraction(p, xr[-1, 1], xr[-1, 3])))
            guesses.insert(0, (dt1, X, U))  # a lower cap's answer warm-starts the next cap
            continue
        e2, _, X2, U2, xr2, _ = problem.best_arrival(p, guesses, v_cap, rates=False)
        results.append((False, None, math.degrees(e2), energy_fraction(p, xr2[-1, 1], xr2[-1, 3])))
        guesses.insert(0, (dt, X2, U2))
    return results


def cell(result):
    """``rest T<=..s`` or ``no 25.0deg E=0.93`` (closest approach at any rate)."""
    feasible, T, angle, frac = result
    if feasible:
        return f"rest T<={T:4.2f}s"
    return f"no {angle:4.1f}deg E={frac:4.2f}"


def main():
    """Pick the runs, solve, print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000, help="pendulums drawn (default 1000)")
    parser.add_argument("--seed", type=int, default=0, help="the benchmark's seed (default 0)")
    parser.add_argument("--limit", type=int, default=0,
                        help="solve only the first LIMIT failing runs (default: all)")
    parser.add_argument("--controls", type=int, default=3, help="successful runs as controls")
    parser.add_argument("--caps", default="10,11,12", help="voltage caps, V (default 10,11,12)")
    parser.add_argument("--theta-max", type=float, default=1.5, help="|theta| bound, rad")
    parser.add_argument("--params", default="qube_servo2", choices=shipped_sets(),
                        help="the shipped set the law is derived from and the draws vary")
    parser.add_argument("--damping", default="range", choices=("range", "quanser", "paper", "own"),
                        help="bench_swingup's damping draw, or own: the set's +-10 %%")
    args = parser.parse_args()
    try:
        caps = [float(c) for c in args.caps.split(",")]
    except ValueError:
        parser.error(f"--caps: expected numbers separated by commas, got {args.caps!r}")
    if args.runs < 1 or args.seed < 0 or args.limit < 0 or args.controls < 0 \
            or not all(c > 0 for c in caps) or not args.theta_max > 0:
        parser.error("expected --runs >= 1, --seed, --limit, --controls >= 0, caps and "
                     "--theta-max > 0")
    params, sets, ok, law = batch_outcome(args.seed, args.runs, args.params, args.damping)
    failing = np.flatnonzero(~ok)
    chosen = list(np.flatnonzero(ok)[:args.controls])
    chosen += list(failing[:args.limit] if args.limit else failing)
    nominal = params.kt / params.Rm
    problem = Feasibility(args.theta_max)
    print(f"{args.params}, damping {args.damping}, "
          f"seed {args.seed}: {len(failing)} of {args.runs} runs fail; |theta| <= "
          f"{args.theta_max} rad, window {math.degrees(WINDOW):.0f} deg, rest: within {math.degrees(REST):.0f} deg, |alpha_dot| <= "
          f"{RATE_ALPHA} rad/s, |theta_dot| <= {RATE_THETA} rad/s, T <= {T_FIXED} s, N = {N}")
    print(f"{'run':>4} {'Dp':>8} {'Dr':>8} {'kt/Rm':>6} {'law':>12} "
          + " ".join(f"{f'{c:g} V':>18}" for c in caps))
    for i in chosen:
        start = time.perf_counter()
        p = sets[i]
        run = law(p)
        law_cell = "caught" if ok[i] else f"fail {closest_deg(run.x):4.1f}deg"
        results = analyse(problem, p, run, caps)
        print(f"{i:4d} {p[COL['Dp']]:8.2e} {p[COL['Dr']]:8.2e} "
              f"{p[COL['kt']] / p[COL['Rm']] / nominal:6.3f} {law_cell:>12} "
              + " ".join(f"{cell(r):>18}" for r in results)
              + f"  ({time.perf_counter() - start:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
