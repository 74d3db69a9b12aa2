"""Monte Carlo on the C batch engine: reproducible from the seed whatever the split.

The statistics are checked against numpy on a batch run directly with
qubegen.sim.sil.simulate_batch; the splits (one process, a process pool, a
dask LocalCluster) against each other, to the bit. Runs are short (3 s) to
keep the suite fast; the 10,000-run timing is benchmarks/bench_robust.py.
"""
import json
import math

import numpy as np
import pytest

from qubegen.controller.from_design import spec_from_design
from qubegen.design.gain import design
from qubegen.errors import QubegenError
from qubegen.model.linear import linear_model
from qubegen.model.params import load_parameters
from qubegen.robust.montecarlo import (METRICS, REQUIREMENTS, format_monte_carlo, monte_carlo,
                                       split_rows, summarise)
from qubegen.sim.batch import perturbed_parameter_sets
from qubegen.sim.metrics import check_requirements
from qubegen.sim.sil import simulate_batch
from qubegen.sim.simulate import SimOptions

VARIANT = "quanser"
RUNS = 26          # not a multiple of the chunking, so the last chunk is short
SPREAD = 0.3       # wide enough that some pendulums miss a requirement
SEED = 7


@pytest.fixture(scope="module")
def setup():
    params = load_parameters()
    lin = linear_model(params, VARIANT)
    spec = spec_from_design(design(lin.A, lin.B, "lqr"), params, VARIANT)
    options = SimOptions(duration=3.0, seed=SEED)
    return params, spec, options


@pytest.fixture(scope="module")
def serial(setup):
    params, spec, options = setup
    return monte_carlo(params, VARIANT, spec, RUNS, SPREAD, SEED, workers=1, options=options)


def same(a, b):
    """Equal results, to the bit, apart from how they were split."""
    ja, jb = a.to_json(), b.to_json()
    ja.pop("split")
    jb.pop("split")
    return (ja == jb and a.metrics.tobytes() == b.metrics.tobytes()
            and np.array_equal(a.requirements, b.requirements)
            and np.array_equal(a.param_sets, b.param_sets))


def test_one_worker_and_two_processes_give_the_same_results(setup, serial):
    params, spec, options = setup
    pooled = monte_carlo(params, VARIANT, spec, RUNS, SPREAD, SEED, workers=2, options=options)
    assert serial.backend == "serial" and pooled.backend == "processes"
    assert serial.chunks == (RUNS,) and sum(pooled.chunks) == RUNS and len(pooled.chunks) > 2
    assert same(serial, pooled)


def test_a_dask_local_cluster_gives_the_same_results(setup, serial):
    distributed = pytest.importorskip("dask.distributed")
    params, spec, options = setup
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        on_dask = monte_carlo(params, VARIANT, spec, RUNS, SPREAD, SEED,
                              scheduler=cluster.scheduler_address, options=options)
        with distributed.Client(cluster) as client:   # an existing client is used as it is
            three = monte_carlo(params, VARIANT, spec, RUNS, SPREAD, SEED, workers=3,
                                scheduler=client, options=options)
    assert on_dask.backend == "dask" and sum(on_dask.chunks) == sum(three.chunks) == RUNS
    assert same(serial, on_dask) and same(serial, three)


def test_statistics_match_numpy_on_the_batch(setup, serial):
    params, spec, options = setup
    rows = perturbed_parameter_sets(params, RUNS, spread=SPREAD, seed=SEED)
    batch = simulate_batch(VARIANT, spec, options, rows, metrics=True)
    assert np.array_equal(serial.param_sets, rows)
    passed = [all(c["pass"] for c in check_requirements(m).values()) for m in batch.metrics]
    assert serial.success_rate == pytest.approx(np.mean(passed), abs=0)
    assert serial.balanced_rate == np.mean([not m.undefined_because for m in batch.metrics])
    assert 0.0 < serial.success_rate < 1.0    # the spread is wide enough to fail some
    for summary in serial.summaries:
        values = np.array([getattr(m, summary.name) for m in batch.metrics], dtype=float)
        values = values[np.isfinite(values)]
        assert summary.defined == values.size
        assert summary.median == np.percentile(values, 50)
        assert summary.p5 == np.percentile(values, 5)
        assert summary.p95 == np.percentile(values, 95)
        key = np.abs(values) if summary.name == "steady_state_error" else values
        assert summary.worst == values[np.argmax(key)]
    for j, name in enumerate(REQUIREMENTS):
        expected = [check_requirements(m)[name]["pass"] for m in batch.metrics]
        assert serial.requirements[:, j].tolist() == expected


def test_the_seed_decides_the_pendulums(setup, serial):
    params, spec, options = setup
    other = monte_carlo(params, VARIANT, spec, RUNS, SPREAD, SEED + 1, workers=1,
                        options=options)
    assert not np.array_equal(other.param_sets, serial.param_sets)


def test_json_and_text(serial):
    data = json.loads(json.dumps(serial.to_json(), allow_nan=False))
    assert set(data["metrics"]) == {name for name, _, _ in METRICS}
    assert data["runs"] == RUNS and data["seed"] == SEED
    text = format_monte_carlo(serial)
    assert "success (every requirement met)" in text and "settling time" in text


def test_summaries_of_undefined_values():
    metrics = np.full((5, len(METRICS)), math.nan)
    metrics[:3, 0] = [3.0, 1.0, 2.0]
    metrics[:, 3] = [0.1, -0.5, 0.2, 0.0, 0.3]
    out = summarise(metrics)
    assert out[0].defined == 3 and out[0].median == 2.0 and out[0].worst == 3.0
    assert out[0].worst_run == 0
    assert out[1].defined == 0 and math.isnan(out[1].median) and out[1].worst_run == -1
    assert out[3].worst == -0.5 and out[3].worst_run == 1


def test_split_rows_covers_every_row_once():
    for n, parts in ((1, 2), (26, 2), (10_000, 2), (7, 3), (100, 8)):
        chunks = split_rows(n, parts)
        assert len(chunks) <= parts and chunks[0][0] == 0 and chunks[-1][1] == n
        assert all(a[1] == b[0] for a, b in zip(chunks, chunks[1:]))
        assert all((b - a) % 4 == 0 for a, b in chunks[:-1])


def test_an_unknown_start_is_refused(setup):
    params, spec, _ = setup
    with pytest.raises(QubegenError, match="start"):
        monte_carlo(params, VARIANT, spec, 4, 0.1, 0, start="sideways")


@pytest.mark.parametrize("change, match", [
    ({"runs": 0}, "runs"), ({"workers": 0}, "workers"), ({"seed": -1}, "seed"),
    ({"spread": 1.5}, "spread"), ({"scheduler": "tcp://127.0.0.1:1"}, "scheduler"),
])
def test_bad_arguments_are_one_line_errors(setup, change, match, monkeypatch):
    monkeypatch.setattr("qubegen.robust.montecarlo.CONNECT_TIMEOUT", 1.0)
    params, spec, _ = setup
    arguments = {"runs": 4, "spread": 0.1, "seed": 0, "workers": 1,
                 "options": SimOptions(duration=2.0)}
    arguments.update(change)
    with pytest.raises(QubegenError, match=match):
        monte_carlo(params, VARIANT, spec, **arguments)


def test_histograms_have_deterministic_bytes(serial, tmp_path):
    pytest.importorskip("matplotlib")
    from qubegen.robust.figures import plot_monte_carlo
    first = plot_monte_carlo(serial, tmp_path / "a.png").read_bytes()
    second = plot_monte_carlo(serial, tmp_path / "b.png").read_bytes()
    assert first == second and first.startswith(b"\x89PNG")
