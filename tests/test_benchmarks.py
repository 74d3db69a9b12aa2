"""The benchmark scripts run and print their tables (not timed: smoke test only).

Timings are read by people from ``make bench``; this test only keeps the
scripts working as the API they call changes.
"""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("script, args, expected", [
    ("bench_simulate.py", ["--repeat", "1"],
     ["qubegen simulate (noise, quantization off)", "python-control, plant F called the "
      "ordinary way", "split of qubegen's per-step cost", "0.00e+00"]),
    ("bench_controller.py", ["--repeat", "1", "--runs", "4"],
     ["qube_ctrl_step in a C loop, double", "whole loop in C (qubegen.sim.sil)",
      "python-control interconnect + input_output_response", "batch of 4 runs",
      "max |dx| vs Python ref 0.0e+00"]),
    ("bench_robust.py", ["--runs", "8", "--no-dask"],
     ["this process (workers=1)", "robustness_report"]),
    ("bench_swingup.py", ["--runs", "8"], ["whole controller from hanging", "QuanserComponents"]),
    ("tune_swingup.py", ["--check", "--seeds", "0", "--runs", "8"],
     ['"score": ', '"range/0": [', '"shipped missed": ']),
    ("bench_pil.py", ["--closed-loop", "1", "--probe-pairs", "0"], ["qubegen PIL"]),
    ("bench_tune.py", ["--quick"], ["gradient (SLSQP, surrogate)", "paper's weights (31)"]),
    ("bench_identify.py", ["--repeat", "1"], ["IPOPT iterations", "NRMSE held out"]),
    ("bench_pipeline.py", ["--repeat", "1"],
     ["python -m derive <tmpdir>", "qubegen all (defaults, warm)",
      "files byte-identical to generated/: yes"]),
])
def test_benchmark_script_prints_its_table(script, args, expected):
    done = subprocess.run([sys.executable, str(ROOT / "benchmarks" / script), *args],
                          cwd=ROOT, capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stderr
    for text in expected:
        assert text in done.stdout


@pytest.mark.parametrize("ratios, message", [
    ('{"w_keep": 2}', "ratios.w_keep: expected a number in [0, 1], got 2.0"),
    ('{"band": 0}', "ratios.band: expected a number > 0, got 0.0"),
    ('{"nope": 1}', "unknown fields ['nope']"),
    ("[1, 2]", "expected a JSON object, got '[1, 2]'"),
    ("{w_keep: 1}", "expected a JSON object, got '{w_keep: 1}'"),
])
def test_the_tuner_refuses_bad_ratios_in_one_line(ratios, message):
    done = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "tune_swingup.py"), "--check",
                           "--ratios", ratios], cwd=ROOT, capture_output=True, text=True,
                          timeout=120, check=False)
    assert done.returncode == 2
    assert done.stderr.startswith("tune_swingup: --ratios: ") and message in done.stderr
    assert done.stderr.count("\n") == 1 and done.stdout == ""
