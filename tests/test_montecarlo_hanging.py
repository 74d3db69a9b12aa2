"""Monte Carlo from hanging (the whole controller) on the C batch: the split, the statistics, the CLI.

The statistics are recomputed here with numpy from a batch run directly
with qubegen.sim.sil.simulate_batch on the same rows (caught, within 3
degrees of upright at the end, no fault, the arm within its limit); the
splits (one process, a pool, a dask LocalCluster) are compared to the bit.
Runs are 6 s and the spread wide, so that some runs fail and the counts mean
something.
"""
import json
from pathlib import Path
import math

import numpy as np
import pytest

from qubegen.cli import main
from qubegen.controller.from_design import balance_only, spec_from_design
from qubegen.design.gain import design
from qubegen.errors import QubegenError
from qubegen.model.linear import linear_model
from qubegen.model.params import load_parameters
from qubegen.robust.montecarlo import monte_carlo
from qubegen.robust.montecarlo_hanging import format_monte_carlo_hanging
from qubegen.sim.batch import perturbed_parameter_sets
from qubegen.sim.sil import simulate_batch
from qubegen.sim.simulate import HANGING, SimOptions

VARIANT = "quanser"
RUNS = 14          # not a multiple of the chunking
SPREAD = 0.3
SEED = 3


@pytest.fixture(scope="module")
def setup():
    params = load_parameters()
    lin = linear_model(params, VARIANT)
    spec = spec_from_design(design(lin.A, lin.B, "lqr"), params, VARIANT)
    options = SimOptions(x0=HANGING, step_size=0.0, duration=6.0, seed=SEED)
    return params, spec, options


@pytest.fixture(scope="module")
def serial(setup):
    params, spec, options = setup
    return monte_carlo(params, VARIANT, spec, RUNS, SPREAD, SEED, workers=1, start="hanging",
                       options=options)


def same(a, b):
    ja, jb = a.to_json(), b.to_json()
    ja.pop("split")
    jb.pop("split")
    return ja == jb and all(
        np.array_equal(getattr(a.batch, name), getattr(b.batch, name), equal_nan=True)
        for name in ("params", "x_final", "max_abs_voltage", "catch_time", "fault",
                     "max_abs_theta"))


def test_one_worker_and_two_processes_give_the_same_results(setup, serial):
    params, spec, options = setup
    pooled = monte_carlo(params, VARIANT, spec, RUNS, SPREAD, SEED, workers=2, start="hanging",
                         options=options)
    assert serial.backend == "serial" and pooled.backend == "processes"
    assert serial.chunks == (RUNS,) and sum(pooled.chunks) == RUNS and len(pooled.chunks) > 2
    assert same(serial, pooled)


def test_a_dask_local_cluster_gives_the_same_results(setup, serial):
    distributed = pytest.importorskip("dask.distributed")
    params, spec, options = setup
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        on_dask = monte_carlo(params, VARIANT, spec, RUNS, SPREAD, SEED, start="hanging",
                              scheduler=cluster.scheduler_address, options=options)
    assert on_dask.backend == "dask" and sum(on_dask.chunks) == RUNS
    assert same(serial, on_dask)


def test_statistics_match_numpy_on_the_batch(setup, serial):
    params, spec, options = setup
    rows = perturbed_parameter_sets(params, RUNS, spread=SPREAD, seed=SEED)
    batch = simulate_batch(VARIANT, spec, options, rows)
    assert np.array_equal(serial.batch.params, rows)
    final_deg = np.degrees(np.abs(np.angle(np.exp(1j * (batch.x_final[:, 1] - math.pi)))))
    caught = ~np.isnan(batch.catch_time)
    success = (caught & (final_deg <= 3.0) & (batch.fault == 0)
               & (batch.max_abs_theta <= spec.supervisor.arm_limit))
    s = serial.to_json()
    assert s["successes"] == int(success.sum()) and s["runs"] == RUNS
    assert 0 < s["successes"] < RUNS            # the spread is wide enough to fail some
    assert s["caught"] == int(caught.sum())
    times = np.sort(batch.catch_time[caught])
    assert s["catch_time_s"]["max"] == times[-1]
    assert s["catch_time_s"]["median"] == pytest.approx(np.median(times), rel=1e-12)
    assert s["peak_voltage"] == batch.max_abs_voltage.max()
    assert s["peak_theta"] == batch.max_abs_theta.max()
    assert s["faults"] == int(np.count_nonzero(batch.fault))
    assert sum(s["faults_by_kind"].values()) >= s["faults"]
    assert np.allclose(serial.final_deviation_deg, final_deg, rtol=0, atol=1e-9)


def test_a_balance_only_controller_is_refused(setup):
    params, spec, options = setup
    with pytest.raises(QubegenError, match="whole controller"):
        monte_carlo(params, VARIANT, balance_only(spec), 4, 0.1, 0, start="hanging",
                    options=options)


def test_json_keys_and_text(serial):
    data = json.loads(json.dumps(serial.to_json(), allow_nan=False))
    assert {"success_rate", "successes", "caught", "catch_time_s", "peak_voltage",
            "peak_theta", "faults", "faults_by_kind", "arm_limit_rad", "balanced_deg",
            "swingup_v_max", "split"} <= set(data)
    assert set(data["catch_time_s"]) == {"median", "p90", "max"}
    assert data["start"] == "hanging" and data["runs"] == RUNS
    text = format_monte_carlo_hanging(serial)
    assert "success (caught" in text and "catch time median" in text


def test_the_command_line(capsys):
    code = main(["montecarlo", "--start", "hanging", "--runs", "4", "--spread", "0.05",
                 "--workers", "1", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert data["start"] == "hanging" and data["runs"] == 4
    assert code == (0 if data["success_rate"] == 1.0 else 1)
    assert data["swingup_v_max"] == 10.0  # the default cap, reported


def test_the_command_line_reports_the_swingup_cap_it_ran(capsys):
    # an owner comparing runs at several caps must be able to tell them apart from the output
    args = ["montecarlo", "--start", "hanging", "--runs", "2", "--spread", "0.0", "--workers",
            "1", "--swingup-v-max", "7.5"]
    main(args)
    assert "swing-up cap 7.5 V" in capsys.readouterr().out
    main(args + ["--json"])
    assert json.loads(capsys.readouterr().out)["swingup_v_max"] == 7.5


def test_no_catch_prints_no_catch_times(capsys, tmp_path):
    # a pendulum the law cannot bring up: the text says 0 caught, not "median nan s"
    heavy = (Path(__file__).resolve().parent.parent / "qubegen" / "data" / "qube_servo2.toml"
             ).read_text().replace("mp = 0.024 ", "mp = 0.25 ").replace("Lp = 0.13 ", "Lp = 0.6 ")
    assert "mp = 0.25 " in heavy and "Lp = 0.6 " in heavy
    path = tmp_path / "heavy.toml"
    path.write_text(heavy)
    assert main(["montecarlo", "--params", str(path), "--start", "hanging", "--runs", "2",
                 "--workers", "1"]) == 1
    out = capsys.readouterr().out
    assert "  caught: 0 runs\n" in out and "nan" not in out
