"""`qubegen design` and `qubegen simulate` through the CLI entry point."""
import json
from pathlib import Path

import numpy as np
import pytest

from qubegen.cli import main
from qubegen.design.gain import PAPER_POLES
from qubegen.model.linear import linear_model
from qubegen.model.params import load_parameters


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_design_json_lqr_matches_scipy(capsys):
    import scipy.linalg
    code, out, _ = run(capsys, "design", "--json")
    data = json.loads(out)
    assert code == 0 and set(data) >= {"method", "variant", "K", "closed_loop_poles", "Q", "R"}
    lin = linear_model(load_parameters())
    Q = np.diag([15, 4, 0.5, 0.2])
    P = scipy.linalg.solve_continuous_are(lin.A, lin.B, Q, np.eye(1))
    np.testing.assert_allclose(data["K"], (lin.B.T @ P).ravel(), rtol=1e-9)


def test_design_acker_negative_poles_without_equals(capsys):
    code, out, _ = run(capsys, "design", "--method", "acker", "--poles", "-5,-8.8+5j,-8.8-5j,-10", "--json")
    data = json.loads(out)
    assert code == 0
    key = lambda z: (z.real, z.imag)
    got = sorted((complex(*z) for z in data["closed_loop_poles"]), key=key)
    np.testing.assert_allclose(got, sorted(PAPER_POLES, key=key), atol=1e-8)
    assert sorted((complex(*z) for z in data["poles"]), key=key) == sorted(PAPER_POLES, key=key)


@pytest.mark.parametrize("argv, words", [
    (["design", "--method", "acker", "--poles", "-5,-6"], "4 poles"),
    (["design", "--method", "acker", "--poles", "-5,-8+1j,-8+2j,-1"], "conjugate"),
    (["design", "--Q", "1,2,3"], "Q"),
    (["design", "--R", "-1"], "R"),
    (["design", "--method", "acker", "--Q", "1,1,1,1"], "--Q"),
    (["simulate", "--K", "1,2", "--duration", "1"], "K"),
    (["simulate", "--duration", "-1"], "duration"),
])
def test_bad_design_input_is_one_line(capsys, argv, words):
    code, _, err = run(capsys, *argv)
    assert code == 2 and err.count("\n") == 1 and words in err


def test_simulate_json_paper_section_5_1(capsys, tmp_path):
    code, out, _ = run(capsys, "simulate", "--variant", "paper", "--json",
                       "--csv", str(tmp_path / "t.csv"), "--plot", str(tmp_path))
    data = json.loads(out)
    assert code == 0
    assert set(data["metrics"]) == {"rise_time", "settling_time", "overshoot_percent",
                                    "steady_state_error", "max_voltage", "max_alpha_deviation_deg",
                                    "undefined_because"}
    # the numbers themselves are checked against Section 5.1 in test_section51.py
    assert all(r["pass"] for r in data["requirements"].values())
    assert (tmp_path / "fig3.png").stat().st_size > 0 and (tmp_path / "t.csv").exists()


def test_codegen_renders_the_committed_default_controller(capsys, tmp_path):
    """`make controller` output is reproducible: re-rendering gives generated/ byte for byte."""
    from pathlib import Path
    code, out, _ = run(capsys, "codegen", "--out", str(tmp_path))
    assert code == 0
    generated = Path(__file__).resolve().parent.parent / "generated"
    for name in ("qube_controller.h", "qube_controller.c"):
        assert (tmp_path / name).read_bytes() == (generated / name).read_bytes()


def test_codegen_float_and_given_K(capsys, tmp_path):
    code, _, _ = run(capsys, "codegen", "--float", "--K", "-3.873,51.2299,-2.265,4.3458",
                     "--out", str(tmp_path))
    header = (tmp_path / "qube_controller.h").read_text()
    assert code == 0 and "typedef float qube_real_t;" in header and "51.2299" in header


def test_paper_json(capsys):
    code, out, _ = run(capsys, "paper", "--json")
    data = json.loads(out)
    assert code == 0 and len(data["rows"]) > 90
    assert {"id", "quantity", "paper", "ours", "match", "note"} <= set(data["rows"][0])
    by_id = {r["id"]: r for r in data["rows"]}
    assert by_id["eq32.K[3]"]["match"] and not by_id["eq30.K[0]"]["match"]


def test_design_dlqr_json_matches_scipy_qz(capsys):
    import scipy.linalg
    from qubegen.design.gain import zoh_discretize
    code, out, _ = run(capsys, "design", "--method", "dlqr", "--json")
    data = json.loads(out)
    assert code == 0 and data["method"] == "dlqr"
    lin = linear_model(load_parameters())
    Ad, Bd = zoh_discretize(lin.A, lin.B, 1e-3)
    P = scipy.linalg.solve_discrete_are(Ad, Bd, np.diag([15, 4, 0.5, 0.2]), np.eye(1))
    K = np.linalg.solve(np.eye(1) + Bd.T @ P @ Bd, Bd.T @ P @ Ad).ravel()
    np.testing.assert_allclose(data["K"], K, rtol=1e-9)
    assert all(abs(complex(*z)) < 1 for z in data["closed_loop_poles"])  # z-plane


@pytest.mark.parametrize("method", ["acker", "dlqr"])
def test_simulate_uses_the_method_it_is_given(capsys, method):
    _, design_out, _ = run(capsys, "design", "--method", method, "--json")
    code, out, _ = run(capsys, "simulate", "--method", method, "--duration", "3", "--json")
    assert code == 0
    np.testing.assert_allclose(json.loads(out)["K"], json.loads(design_out)["K"], rtol=1e-11)


def test_simulate_linear_and_seed_flags(capsys):
    from qubegen.controller.reference import ReferenceController
    from qubegen.sim.simulate import SimOptions, simulate
    from qubegen.controller.from_design import spec_from_design
    from qubegen.sim.closed_loop import plant_for
    from qubegen.design.gain import design
    from qubegen.sim.metrics import step_metrics
    code, out, _ = run(capsys, "simulate", "--linear", "--seed", "7", "--duration", "3",
                       "--json")
    data = json.loads(out)
    assert code == 0 and data["linear"] is True
    # the same run by hand on the linear plant x' = A (x - x_eq) + B u
    params = load_parameters()
    lin = linear_model(params)
    spec = spec_from_design(design(lin.A, lin.B, "lqr"), params, lin.variant)
    by_hand = simulate(plant_for(params, "quanser", lin), ReferenceController(spec),
                       SimOptions(duration=3.0, seed=7))
    expected = step_metrics(by_hand).to_dict()
    assert data["metrics"].pop("undefined_because") is expected.pop("undefined_because") is None
    assert data["metrics"] == pytest.approx(expected, rel=1e-12)
    _, other_seed, _ = run(capsys, "simulate", "--linear", "--seed", "8", "--duration", "3",
                           "--json")
    assert json.loads(other_seed)["metrics"] != data["metrics"]
    _, nonlinear, _ = run(capsys, "simulate", "--seed", "7", "--duration", "3", "--json")
    assert json.loads(nonlinear)["linear"] is False
    assert json.loads(nonlinear)["metrics"] != data["metrics"]


def test_a_heavy_pendulum_needs_a_higher_swingup_cap(capsys, tmp_path, weak_long_pendulum):
    # its law at the default 10 V cannot bring it up; derived for 13 V it can
    path = weak_long_pendulum
    assert main(["simulate", "--params", str(path), "--start", "hanging", "--json"]) == 1
    at_10 = json.loads(capsys.readouterr().out)
    assert main(["simulate", "--params", str(path), "--start", "hanging", "--json",
                 "--swingup-v-max", "13"]) == 0
    at_13 = json.loads(capsys.readouterr().out)
    assert at_10["swingup"]["success"] is False and at_13["swingup"]["success"] is True
    assert (at_10["swingup_v_max"], at_13["swingup_v_max"]) == (10.0, 13.0)
    assert main(["simulate", "--params", str(path), "--start", "hanging",
                 "--swingup-v-max", "13"]) == 0
    assert "swing-up cap 13 V" in capsys.readouterr().out
    assert main(["codegen", "--params", str(path), "--swingup-v-max", "13", "--out",
                 str(tmp_path / "c")]) == 0
    header = (tmp_path / "c" / "qube_controller.h").read_text()
    assert "#define QUBE_SWINGUP_V_MAX (13.0)" in header
    assert "swing-up check (nominal weak_long, " in capsys.readouterr().out
    # at the default cap codegen still writes the controller, and warns on stderr with the way out
    assert main(["codegen", "--params", str(path), "--out", str(tmp_path / "c10")]) == 0
    out, err = capsys.readouterr()
    assert "swing-up check" not in out and (tmp_path / "c10" / "qube_controller.c").is_file()
    assert err.startswith("warning: swing-up check (nominal weak_long, ") and err.count("\n") == 1
    assert "swing-up cap 10 V): never caught; " in err
    assert "--swingup-v-max 11 brings the nominal pendulum up (simulated: caught at " in err
    # the advice holds: simulate with the advised cap succeeds
    assert main(["simulate", "--params", str(path), "--start", "hanging", "--swingup-v-max",
                 "11"]) == 0


def test_codegen_checks_the_swingup_on_the_nominal_pendulum(capsys, tmp_path):
    # codegen's check runs the Python reference; the C batch (an independent implementation of
    # controller and plant, the controller bit-exact by design, the plant's arithmetic not)
    # must see the same catch, to the sample, with the same noise seed
    from qubegen.controller.from_design import spec_from_design
    from qubegen.design.gain import design
    from qubegen.model.params import PARAMETER_NAMES
    from qubegen.sim.sil import simulate_batch
    from qubegen.sim.simulate import HANGING, SimOptions
    assert main(["codegen", "--params", "qube_servo3", "--out", str(tmp_path / "c"),
                 "--json"]) == 0
    check = json.loads(capsys.readouterr().out)["swingup_check"]
    params = load_parameters("qube_servo3")
    lin = linear_model(params, "quanser", "upright")
    spec = spec_from_design(design(lin.A, lin.B, "lqr"), params, "quanser")
    batch = simulate_batch("quanser", spec, SimOptions(x0=HANGING, step_size=0.0, seed=0),
                           np.array([[getattr(params, n) for n in PARAMETER_NAMES]]))
    assert check["success"] is True and check["swingup_v_max"] == 10.0
    assert check["catch_time"] == float(batch.catch_time[0])
    assert check["max_abs_theta"] == pytest.approx(float(batch.max_abs_theta[0]), rel=1e-12)
    assert main(["codegen", "--balance-only", "--out", str(tmp_path / "b"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["swingup_check"] is None


def test_a_failed_swingup_says_which_criterion_failed_and_which_fault(capsys):
    # an arm blocked from the start: the stall fault must latch at QUBE_STALL_TIME (3 s, the
    # issue's figure) +- 1 sample, and the result must name it rather than list every criterion
    code, out, _ = run(capsys, "simulate", "--start", "hanging", "--block-arm", "0", "--json")
    check = json.loads(out)["swingup"]
    assert code == 1 and check["faults"] == ["stall"] and check["catch_time"] is None
    assert abs(check["fault_time"] - 3.0) <= 1e-3 + 1e-12
    code, text, _ = run(capsys, "simulate", "--start", "hanging", "--block-arm", "0")
    verdict = text.splitlines()[-1]
    assert verdict.startswith("  result: FAIL (never caught; ended ")
    assert f"stall fault latched at {check['fault_time']:.4g} s)" in verdict
    assert "no fault" not in verdict


def test_simulate_from_hanging_plots_the_swingup(capsys, tmp_path):
    # the figure codegen's warning points to: theta, alpha, V and the mode, as PNG
    code, out, _ = run(capsys, "simulate", "--start", "hanging", "--plot", str(tmp_path / "f"))
    figure = tmp_path / "f" / "swingup.png"
    assert code == 0 and f"wrote {figure}" in out
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_diverging_run_from_hanging_says_so_not_nan(capsys, tmp_path):
    # a 1 mOhm motor (a unit slip): the 1 kHz loop's plant blows up within milliseconds;
    # the verdict must name the divergence the simulator reports, not an arm at nan rad
    text = (Path(__file__).resolve().parent.parent / "qubegen" / "data"
            / "qube_servo2.toml").read_text()
    path = tmp_path / "ohm.toml"
    path.write_text(text.replace("Rm = 8.4 ", "Rm = 0.001 "))
    assert "Rm = 0.001 " in path.read_text()
    code, out, _ = run(capsys, "simulate", "--params", str(path), "--start", "hanging", "--json")
    data = json.loads(out)
    assert code == 1 and data["diverged_at"] is not None
    assert data["swingup"]["diverged_at"] == data["diverged_at"]
    code, text, _ = run(capsys, "simulate", "--params", str(path), "--start", "hanging")
    assert text.splitlines()[-1] == (f"  result: FAIL (the simulation diverged at t = "
                                     f"{data['diverged_at']:.4g} s (check the parameters' units))")
