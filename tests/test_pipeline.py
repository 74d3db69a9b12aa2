"""`qubegen all` end to end: the example pendulum, failing designs, a reused folder, bad input.

The checks of the advice are independent of the advice code: a suggested
change is run again through `qubegen simulate` (exit code 0 means every
requirement passes there).
"""
import json
import re
import subprocess
import sys

import pytest

from qubegen.cli import main
from qubegen.report.outputs import MANIFEST_NAME

HEAVY = """[parameters]
mr = 0.095
Lr = 0.085
Dr = 0.0015
mp = 0.25
Lp = 0.6
Dp = 0.0005
Rm = 8.4
kt = 0.042
km = 0.042
g = 9.81
"""
#: The hostile tester's 1 kg, 1 m pendulum on the QUBE's motor.
ONE_METRE = HEAVY.replace("mp = 0.25", "mp = 1.0").replace("Lp = 0.6", "Lp = 1.0")
FILES = ("report.md", "fig3.png", "fig4.png", "trajectory.csv", "c/qube_controller.h",
         "c/qube_controller.c")


def test_all_on_the_example_pendulum(tmp_path, capsys):
    code = main(["all", "--params", "long_pendulum", "--out", str(tmp_path), "--no-derive-check"])
    out = capsys.readouterr().out
    # the balance design meets every requirement, and the swing-up law, its constants
    # derived from this set, swings the 24 cm pendulum up and balances it (exit 0)
    assert code == 0, out
    assert re.search(r"swing-up from hanging\s+\d+\.\d+ s  ok +caught at \d", out)
    assert "closed loop (lqr)" in out and "deg: PASS" in out
    assert not [line for line in out.splitlines() if " FAIL " in line]
    for name in FILES:
        assert (tmp_path / name).stat().st_size > 0, name
    report = (tmp_path / "report.md").read_text()
    assert "long_pendulum" in report
    assert "## About the paper, not your pendulum" in report
    assert "| Lp | 0.24 | m |" in report  # the parameter table has units
    assert "[13/13] report" in out and "result                 OK" in out
    lines = [line for line in out.splitlines() if line.startswith(("[", " ["))]
    assert len({line.index("]") for line in lines}) == 1  # the counters are aligned


def test_failing_requirements_are_reported_with_advice(tmp_path, capsys):
    params = tmp_path / "heavy.toml"
    params.write_text(HEAVY)
    code = main(["all", "--params", str(params), "--out", str(tmp_path / "out"),
                 "--no-derive-check"])
    out = capsys.readouterr().out
    assert code == 1
    assert re.search(r"simulate\s+\d+\.\d+ s  FAIL ", out)  # never "ok" beside a failure
    assert "acker: pendulum_deviation FAIL" in out and "Traceback" not in out
    assert "acker: advice:" in out
    assert "**FAIL**" in (tmp_path / "out" / "report.md").read_text()


def test_advice_names_only_a_change_that_passes(tmp_path, capsys):
    params = tmp_path / "heavy.toml"
    params.write_text(HEAVY)
    main(["all", "--params", str(params), "--out", str(tmp_path / "out"), "--no-derive-check",
          "--json"])
    data = json.loads(capsys.readouterr().out)
    suggested = [a["flags"] for a in data["advice"].values() if a["flags"] is not None]
    for flags in suggested:
        proc = subprocess.run([sys.executable, "-m", "qubegen", "simulate", "--params",
                               str(params), *flags.split()], capture_output=True, text=True)
        assert proc.returncode == 0, (flags, proc.stdout)
    swingup = data["swingup"]  # far too heavy: no cap up to 15 V is seen to bring it up
    assert swingup["success"] is False
    assert swingup["advice"] == ("none of the swing-up caps 11, 12, 13, 14, 15 V brings the "
                                 "nominal pendulum up (simulated)")


def test_a_failed_swingup_is_advised_a_cap_that_was_seen_to_work(tmp_path, capsys,
                                                                 weak_long_pendulum):
    # 10 V does not bring it up, 11 V does
    params = weak_long_pendulum
    assert main(["all", "--params", str(params), "--out", str(tmp_path / "out"),
                 "--no-derive-check", "--json"]) == 1
    advice = json.loads(capsys.readouterr().out)["swingup"]["advice"]
    assert advice.startswith("--swingup-v-max 11 brings the nominal pendulum up (simulated")
    assert f"Advice: {advice}." in (tmp_path / "out" / "report.md").read_text()
    proc = subprocess.run([sys.executable, "-m", "qubegen", "simulate", "--params", str(params),
                           "--start", "hanging", "--swingup-v-max", "11"], capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stdout


def test_advice_on_a_hopeless_pendulum_says_so(tmp_path, capsys):
    params = tmp_path / "one_metre.toml"
    params.write_text(ONE_METRE)
    code = main(["all", "--params", str(params), "--out", str(tmp_path / "out"),
                 "--no-derive-check", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 1
    advice = data["advice"]["lqr"]
    if advice["flags"] is None:
        assert "`qubegen tune`" in advice["text"] and "found no design" in advice["text"]
    else:  # a suggestion must really pass
        proc = subprocess.run([sys.executable, "-m", "qubegen", "simulate", "--params",
                               str(params), *advice["flags"].split()], capture_output=True)
        assert proc.returncode == 0


def test_a_failing_weighted_design_is_advised_tuned_weights_that_pass(tmp_path, capsys):
    code = main(["all", "--R", "0.01", "--out", str(tmp_path), "--no-derive-check", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 1
    assert not data["runs"]["lqr (--R 0.01)"]["requirements"]["voltage"]["pass"]
    advice = data["advice"]["lqr (--R 0.01)"]
    assert advice["flags"] and advice["flags"].startswith("--Q ") and " --R " in advice["flags"]
    assert f"use `{advice['flags']}`" in advice["text"] and "qubegen tune" in advice["text"]
    # independent of the advice code: the flags, pasted into `qubegen simulate`, pass there
    proc = subprocess.run([sys.executable, "-m", "qubegen", "simulate", *advice["flags"].split()],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout
    assert f"advice: use `{advice['flags']}`" in (tmp_path / "report.md").read_text()


def test_the_report_has_the_robustness_section_and_a_warm_run_reads_it_from_the_cache(tmp_path):
    from qubegen.pipeline import run_all
    from qubegen.robust.brief import robustness_brief
    first = run_all(out_dir=tmp_path / "a", progress=lambda line: None, derive="off")
    again = run_all(out_dir=tmp_path / "b", progress=lambda line: None, derive="off")
    stages = [next(s for s in run.stages if s.name == "robustness") for run in (first, again)]
    assert stages[0].ok and stages[1].ok and again.robustness.cached
    assert stages[1].note.endswith("(cached)")
    report = (tmp_path / "b" / "report.md").read_text()
    margins = again.robustness.margins
    assert "## Robustness of lqr" in report
    assert f"| phase margin | {margins.phase_margin_deg:.4g} deg" in report
    assert "Monte Carlo: 200 pendulums" in report and "| settling time (s) |" in report
    for name in ("loop_gain.png", "disk_margin.png", "montecarlo.png"):
        data = (tmp_path / "b" / name).read_bytes()
        assert data.startswith(b"\x89PNG") and data == (tmp_path / "a" / name).read_bytes()
        assert f"]({name})" in report
    # what the cache gave is what computing it afresh gives
    fresh = robustness_brief(again.params, again.variant, again.specs["lqr"],
                             cache_dir=tmp_path / "cache")
    assert not fresh.cached and fresh.margins == margins
    assert fresh.figures == again.robustness.figures
    assert fresh.monte_carlo.metrics.tobytes() == again.robustness.monte_carlo.metrics.tobytes()



@pytest.mark.parametrize("damage", [b"\x80\xfc", b"\x80\x04\x8c\x02\xff\xfe.", None])
def test_a_damaged_cache_entry_is_computed_again(tmp_path, damage):
    """Bad pickle bytes raise ValueError, UnicodeDecodeError ...: never a crash, a recomputation."""
    from qubegen.model.params import load_parameters
    from qubegen.robust.brief import robustness_brief
    from qubegen.controller.from_design import spec_from_design
    from qubegen.design.gain import design
    from qubegen.model.linear import linear_model
    params = load_parameters()
    lin = linear_model(params, "quanser", "upright")
    spec = spec_from_design(design(lin.A, lin.B, "lqr"), params, "quanser")
    first = robustness_brief(params, "quanser", spec, cache_dir=tmp_path)
    (entry,) = tmp_path.glob("*.pickle")
    entry.write_bytes(entry.read_bytes()[:100] if damage is None else damage)  # None: truncated
    again = robustness_brief(params, "quanser", spec, cache_dir=tmp_path)
    assert not again.cached and again.margins == first.margins
    assert robustness_brief(params, "quanser", spec, cache_dir=tmp_path).cached  # rewritten

def test_a_reused_folder_keeps_only_the_last_run(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["all", "--out", str(out), "--no-derive-check"]) == 0
    (out / "mine.txt").write_text("the user's own file")
    first_c = (out / "c" / "qube_controller.c").read_text()
    # a design that fails outright: no controller may be left from the first run
    code = main(["all", "--out", str(out), "--no-derive-check", "--K", "1,1,1,1"])
    capsys.readouterr()
    assert code == 2
    assert not (out / "c" / "qube_controller.c").exists(), "a stale controller was left"
    assert (out / "mine.txt").read_text() == "the user's own file"
    assert (out / "report.md").exists() and first_c
    listed = (out / MANIFEST_NAME).read_text().split()
    assert "report.md" in listed and "c/qube_controller.c" not in listed


def test_all_takes_the_design_flags(tmp_path, capsys):
    code = main(["all", "--out", str(tmp_path), "--no-derive-check", "--R", "4", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0
    assert data["design"] == "lqr (--R 4)" and list(data["K"]) == ["lqr (--R 4)"]
    header = (tmp_path / "c" / "qube_controller.h").read_text()
    assert "R = 4" in header or "4.0" in header


def test_missing_parameter_file(tmp_path, capsys):
    code = main(["all", "--params", str(tmp_path / "nope.toml"), "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "not found" in err


def test_compiler_missing_is_one_clear_last_line(tmp_path, capsys, monkeypatch):
    import qubegen.codegen.build
    monkeypatch.setattr(qubegen.codegen.build, "DEFAULT_BUILD_DIR", tmp_path / "build")
    monkeypatch.setenv("CC", "/nonexistent/gcc")
    code = main(["codegen", "--out", str(tmp_path / "c"), "--build", "--R", "7"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "C compiler not found" in err
    # a pendulum of its own, so no cached build of its controller exists
    params = tmp_path / "unique.toml"
    params.write_text(HEAVY.replace("mp = 0.25", "mp = 0.2468").replace("Lp = 0.6", "Lp = 0.2"))
    code = main(["all", "--out", str(tmp_path / "all"), "--no-derive-check", "--params", str(params)])
    captured = capsys.readouterr()
    assert code == 2 and captured.err.count("\n") == 1
    assert captured.err.startswith("qubegen: error: build: C compiler not found")
    assert "build did not run" in captured.out
    assert "skipped: skipped" not in captured.out


def test_undetectable_weights_are_one_line(capsys):
    code = main(["design", "--Q", "0,1,1,1"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "detectable" in err


def test_codegen_refuses_an_unstable_gain(tmp_path, capsys):
    code = main(["codegen", "--method", "acker", "--poles", "1,2,3,4", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2 and "unstable" in err and "--allow-unstable" in err
    assert not (tmp_path / "qube_controller.c").exists()
    assert main(["codegen", "--method", "acker", "--poles", "1,2,3,4", "--out", str(tmp_path),
                 "--allow-unstable"]) == 0


def test_design_request_flags_read_back_to_the_same_request():
    """Advice prints a request as flags; pasted back they must give the design it simulated."""
    from qubegen.controller.request import DesignRequest
    poles = tuple(0.8 * complex(p) for p in (-5, -8.8 + 5j, -8.8 - 5j, -10))
    for request in (DesignRequest(method="acker", poles=poles),
                    DesignRequest(Q=(1.23456789, 4.0, 0.5, 0.2), R=1 / 3),
                    DesignRequest(method="dlqr", R=2.0 ** -40)):
        words = request.flags().split()
        flags = dict(zip(words[::2], words[1::2]))
        again = DesignRequest.from_flags(flags.get("--method", "lqr"), flags.get("--Q"),
                                         flags.get("--R"), flags.get("--poles"))
        assert again == request, request.flags()
