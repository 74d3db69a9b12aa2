"""Errors a user meets end with one line on stderr and exit code 2."""
import argparse
import math

from hypothesis import given, settings, strategies as st
import pytest

from qubegen.cli import main
from qubegen.commands import spec_from_args
from qubegen.controller.request import SWINGUP_CAP_MIN
from qubegen.controller.spec import swingup_cap
from qubegen.errors import QubegenError
from qubegen.model.linear import linear_model
from qubegen.model.params import load_parameters


@pytest.fixture
def afile(tmp_path):
    path = tmp_path / "afile"
    path.write_text("x")
    return path


@pytest.mark.parametrize("argv, words", [
    (["simulate", "--duration", "1.5", "--csv", "{tmp}"], "cannot write here"),
    (["all", "--out", "{afile}"], "--out: expected a folder"),
    (["simulate", "--duration", "1e9"], "argument --duration: expected a number in (0, 3600] s, "
     "got '1e9'"),
    (["simulate", "--duration", "0.5"], "--duration: expected a run of more than 1 s plus two "
     "samples"),
    (["simulate", "--duration", "-inf"], "argument --duration: expected a number in (0, 3600] s, "
     "got '-inf'"),
    (["simulate", "--duration", "0.0015"], "argument --duration: expected a whole number of 1 ms "
     "samples in s, got '0.0015'"),
    (["simulate", "--step", "nan"], "argument --step: expected a number in [-3.14159, 3.14159] "
     "rad, got 'nan'"),
    (["simulate", "--step", "1e-300"], "--step: expected |step| >= one encoder count"),
    (["simulate", "--seed", "-1"], "argument --seed: expected an integer >= 0, got '-1'"),
    (["simulate", "--arm-torque", "1e300"], "--arm-torque: expected a torque within +-0.075 N m "
     "(the motor's stall torque at 15 V"),
    (["simulate", "--coulomb-arm", "-1e-3"], "argument --coulomb-arm: expected a finite number "
     ">= 0 N m, got '-1e-3'"),
    (["simulate", "--push", "2,1e300"], "--push: expected T,DALPHA with T >= 0 s and |DALPHA| "
     "<= 100 rad/s, got '2,1e300'"),
    (["simulate", "--csv", ""], "argument --csv: expected a file name or '-', got ''"),
    (["montecarlo", "--spread", "1"], "argument --spread: expected a number in [0, 1), got '1'"),
    (["montecarlo", "--runs", "-5"], "argument --runs: expected an integer >= 1, got '-5'"),
    (["montecarlo", "--plot", "{tmp}"], "--plot: expected a file name, got '{tmp}', which is a "
     "folder"),
    (["tune", "--plot", "{afile}/f.png"], "--plot: expected a file name, got '{afile}/f.png', "
     "below '{afile}', which is not a folder"),
    (["experiment", "multisine", "--out", "{tmp}/m.csv", "--seed", "-1"],
     "argument --seed: expected an integer >= 0, got '-1'"),
    (["pil", "--closed-loop", "-inf"], "argument --closed-loop: expected a number in [0, 3600] s, "
     "got '-inf'"),
    (["all", "--out", ""], "argument --out: expected a folder, got ''"),
    (["robustness", "--K", "0,43.6303,-2.1275,3.16027"], "--K 0.0,43.6303,-2.1275,3.16027: "
     "loop: expected a stable closed loop"),
    (["codegen", "--K", "1,43.6303,-2.1275,3.16027", "--out", "{tmp}/c"],
     "--K 1.0,43.6303,-2.1275,3.16027: expected a stable closed loop A - BK"),
    (["design", "--R", "0"], "--R 0 on "),
    (["simulate", "--K", "1,2,3"], "--K: expected 4 gains k1,k2,k3,k4 (V/rad, V s/rad), got 3"),
    (["model", "--params", ""], "--params"),
    (["model", "--params", "{tmp}"], "is a directory"),
    (["design", "--poles", "-1,-2,-3,-4"], "--poles"),
    (["design", "--method", "acker", "--poles", "-1,-2,x,-4"], "poles"),
    (["simulate", "--bogus"], "unrecognized arguments: --bogus"),
    (["codegen", "--swingup-v-max", "20", "--out", "{tmp}/c"],
     "--swingup-v-max: expected a voltage in [1, 15] V (at most V_max"),
    (["simulate", "--start", "hanging", "--swingup-v-max", "nan"], "got 'nan'"),
    (["montecarlo", "--runs", "2", "--swingup-v-max", "0"], "--swingup-v-max: expected"),
    (["simulate", "--start", "hanging", "--swingup-v-max", "-inf"], "got '-inf'"),
    (["codegen", "--swingup-v-max", "-5e-1", "--out", "{tmp}/c"], "got -0.5"),
    (["codegen", "--balance-only", "--swingup-v-max", "12", "--out", "{tmp}/c"],
     "--swingup-v-max: the balance-only controller has no swing-up"),
    (["codegen", "--out", "{afile}"], "--out: expected a folder, got '{afile}', which is not a "
     "folder"),
    (["codegen", "--out", ""], "--out: expected a folder, got ''"),
    (["codegen", "--out", "{tmp}/dangling"], "--out: expected a folder, got '{tmp}/dangling', a "
     "dangling symbolic link"),
    (["simulate", "--plot", "{afile}"], "--plot: expected a folder, got '{afile}'"),
    (["simulate", "--start", "hanging", "--plot", "{afile}"], "--plot: expected a folder"),
    (["simulate", "--start", "hanging", "--end-stops", "-5"],
     "argument --end-stops: expected a number in (0, 180] deg, got '-5'"),
    (["simulate", "--start", "hanging", "--block-arm", "-1"],
     "argument --block-arm: expected a finite number >= 0 s, got '-1'"),
    # a fault at or after the run's last sample would silently never act
    (["simulate", "--start", "hanging", "--encoder-loss", "20"], "--encoder-loss: expected a "
     "time up to the run's last sample at 9.999 s (--duration 10), got 20.0"),
    (["simulate", "--start", "hanging", "--encoder-loss", "9.9991"], "got 9.9991"),
    (["simulate", "--duration", "5", "--push", "5,1"], "--push: expected a time up to the run's "
     "last sample at 4.999 s"),
    # a model linearized about upright cannot start from hanging
    (["simulate", "--start", "hanging", "--variant", "paper"], "expected a nonlinear variant"),
    (["simulate", "--start", "hanging", "--linear"], "--start hanging: expected the nonlinear "
     "plant, got --linear"),
])
def test_one_line_exit_2(argv, words, tmp_path, afile, capsys):
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere" / "x")
    argv = [a.format(tmp=tmp_path, afile=afile) for a in argv]
    words = words.format(tmp=tmp_path, afile=afile)
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and words in err and "Traceback" not in err
    assert not err.startswith("qubegen: error: qubegen")
    assert not (tmp_path / "c").exists()  # a refused codegen writes no folder


def test_csv_into_a_new_folder_is_created(tmp_path, capsys):
    assert main(["simulate", "--csv", str(tmp_path / "new" / "t.csv")]) == 0
    assert (tmp_path / "new" / "t.csv").exists()
    # so is an experiment's (its early check leaves making the folder to qubegen.fileio)
    assert main(["experiment", "free-swing", "--out", str(tmp_path / "new2" / "e.csv")]) == 0
    assert (tmp_path / "new2" / "e.csv").exists()


def test_parameters_that_make_the_model_singular_are_one_line(tmp_path, capsys):
    # each value passes its own check, but Jr Jp and mp^2 ... underflow to a
    # zero determinant of the mass matrix
    text = ("[parameters]\nmr = 0.095\nLr = 0.085\nDr = 0.0015\nmp = 1e-300\nLp = 0.129\n"
            "Dp = 0.0005\nRm = 8.4\nkt = 0.042\nkm = 0.042\ng = 9.81\nJr = 1e-320\n"
            "Jp = 1e-320\n")
    path = tmp_path / "tiny.toml"
    path.write_text(text)
    for command in ("model", "design", "analyze"):
        assert main([command, "--params", str(path)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "singular linear model" in err and str(path) in err


def test_a_gain_that_overflows_the_closed_loop_is_one_line(tmp_path, capsys):
    code = main(["codegen", "--K", "1e308,1,1,1", "--allow-unstable", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert "A - BK overflows" in err and "1e+308" in err
    assert not list(tmp_path.iterdir())


PARAMS = load_parameters()
LIN = linear_model(PARAMS, "quanser", "upright")


@settings(max_examples=40, deadline=None)
@given(st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                 st.floats(min_value=SWINGUP_CAP_MIN, max_value=15.0)))
def test_any_swingup_cap_is_taken_exactly_or_refused_in_one_line(cap):
    args = argparse.Namespace(method="lqr", Q=None, R=None, poles=None, K=None,
                              swingup_v_max=cap, balance_only=False)
    if SWINGUP_CAP_MIN <= cap <= 15.0:
        spec = spec_from_args(args, PARAMS, LIN)
        assert swingup_cap(spec) == cap == spec.supervisor.swingup.V_max
        assert all(math.isfinite(getattr(spec.supervisor.swingup, name))
                   for name in ("t_lead", "half_lead_sq", "inv_B0", "inv_band"))
    else:
        with pytest.raises(QubegenError, match=r"^--swingup-v-max: expected a voltage in "
                                               r"\[1, 15\] V") as error:
            spec_from_args(args, PARAMS, LIN)
        assert "\n" not in str(error.value) and repr(cap) in str(error.value)


def test_the_swingup_cap_keeps_the_supervisor_and_refuses_a_balance_only_spec():
    from dataclasses import replace
    from qubegen.controller.from_design import balance_only
    from qubegen.controller.request import with_swingup_cap
    from qubegen.controller.swingup import swingup_spec
    args = argparse.Namespace(method="lqr", Q=None, R=None, poles=None, K=None,
                              swingup_v_max=None, balance_only=False)
    whole = spec_from_args(args, PARAMS, LIN)
    custom = replace(whole, supervisor=replace(whole.supervisor, arm_limit=1.8, stall_time=2.0))
    capped = with_swingup_cap(custom, PARAMS, 12.0)
    assert (capped.supervisor.arm_limit, capped.supervisor.stall_time) == (1.8, 2.0)
    assert capped.supervisor.swingup == swingup_spec(PARAMS, v_max=12.0)  # the law for 12 V
    assert with_swingup_cap(whole, PARAMS, 10.0) == whole  # the default cap changes nothing
    with pytest.raises(QubegenError, match=r"^--swingup-v-max: the balance-only controller"):
        with_swingup_cap(balance_only(whole), PARAMS, 12.0)
    with pytest.raises(QubegenError, match=r"got '12'$"):
        with_swingup_cap(whole, PARAMS, "12")
