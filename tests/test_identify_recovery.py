"""Identification, tested honestly: a "true" pendulum far from the prior, logged as hardware would.

The truth differs from the shipped prior by the issue's large factors: the
arm inertia 4 times (mr Lr^2/3 instead of /12), a tenth of the damping on
both joints, and Coulomb friction on both (0.1 V of breakaway on the arm).
Its logs are the three experiments played with the toolchain's simulator:
RK4 at 0.25 ms, encoder quantization (2048 counts/rev), the held noise of
Section 5.1, and one sample of delay between the logged and the applied
voltage. The fit uses RK4 at the log's 1 ms and does not know the delay.
"""
import math
import warnings
import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from qubegen.controller.from_design import spec_from_design
from qubegen.controller.reference import ReferenceController
from qubegen.design.gain import design
from qubegen.identify.experiments import KINDS, experiment
from qubegen.identify.run import identify
from qubegen.identify.synthetic import synthetic_log
from qubegen.model.linear import linear_model
from qubegen.model.nonlinear import dynamics_function
from qubegen.model.params import PARAMETER_NAMES, load_parameters
from qubegen.sim.closed_loop import plant_for
from qubegen.sim.simulate import SimOptions, simulate

ROOT = Path(__file__).resolve().parent.parent
PRIOR = load_parameters()
TRUTH = PRIOR.replace(Jr=4 * PRIOR.Jr, Dr=PRIOR.Dr / 10, Dp=PRIOR.Dp / 10, Cr=5e-4, Cp=2e-5)
RELEASE = 0.5


def _signal(path):
    with open(path, newline="") as handle:
        return np.array([float(row[1]) for row in list(csv.reader(handle))[1:]])


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    folder = tmp_path_factory.mktemp("identify")
    logs = []
    for i, kind in enumerate(KINDS):
        experiment(kind, PRIOR, folder / f"{kind}.csv", release=RELEASE)
        x0 = (0.0, RELEASE, 0.0, 0.0) if kind == "free-swing" else (0.0, 0.0, 0.0, 0.0)
        synthetic_log(folder / f"log_{kind}.csv", TRUTH, _signal(folder / f"{kind}.csv"),
                      x0=x0, delay=1, seed=10 + i)
        logs.append(folder / f"log_{kind}.csv")
    experiment("multisine", PRIOR, folder / "other.csv", seed=7)
    synthetic_log(folder / "held_out.csv", TRUTH, _signal(folder / "other.csv"), delay=1, seed=20)
    result = identify(logs, PRIOR, folder / "identified.toml", validation=[folder / "held_out.csv"],
                      figure=folder / "validation.png")
    return result, folder


def test_identifiable_quantities_come_back_within_two_sigma_and_a_few_percent(scenario):
    result, _ = scenario
    fitted = {f.name: f for f in result.fitted}
    assert set(fitted) == {"Jp", "Dp", "Cp", "Jr", "Dr", "Cr", "kt"}
    for name, f in fitted.items():
        true = getattr(TRUTH, name)
        assert abs(f.value - true) <= 2.0 * f.std, (name, f.value, true, f.std)
        assert abs(f.value / true - 1.0) <= 0.03, (name, f.value, true)
        assert 0.0 < f.std < 0.01 * abs(true)
    # far from the prior where the truth is
    assert fitted["Jr"].value / PRIOR.Jr > 3.9 and fitted["Dp"].value / PRIOR.Dp < 0.11


def test_what_cannot_be_told_apart_is_fixed_with_the_reason(scenario):
    result, _ = scenario
    fixed = {name: (value, reason) for name, value, reason in result.fixed}
    assert fixed["Rm"][0] == PRIOR.Rm and "together with kt" in fixed["Rm"][1]
    assert fixed["km"][0] == PRIOR.km and "together with Dr" in fixed["km"][1]
    for name in ("mr", "Lr", "mp", "Lp", "g"):
        assert fixed[name][1] == "measured or known: not a candidate"


def test_the_delay_is_found(scenario):
    result, _ = scenario
    assert result.delay == 1 and min(result.delay_costs, key=result.delay_costs.get) == 1


def test_the_identified_model_predicts_a_held_out_log_far_better_than_the_prior(scenario):
    result, _ = scenario
    identified, prior = result.validation["identified"], result.validation["prior"]
    for channel in ("theta", "alpha"):
        assert identified[channel] < 0.05
        assert prior[channel] > 0.3
        assert prior[channel] > 10 * identified[channel]
    assert max(result.nrmse_fit.values()) < 0.05


def test_the_parameter_file_loads_and_says_where_it_came_from(scenario):
    result, folder = scenario
    path = folder / "identified.toml"
    params = load_parameters(path)
    for f in result.fitted:
        assert getattr(params, f.name) == f.value
    assert params.Rm == PRIOR.Rm and params.g == PRIOR.g
    text = path.read_text()
    for needle in ("log_free-swing.csv", "standard error", "NRMSE on the samples fitted",
                   "NRMSE on the held-out samples", "correlations", "input delay: 1 sample",
                   "fixed: Rm"):
        assert needle in text, needle
    linear_model(params)
    dynamics_function(params)
    done = subprocess.run([sys.executable, "-m", "qubegen", "model", "--params", str(path),
                           "--json"], cwd=ROOT, capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["params"]["Cr"] == params.Cr


def test_the_report_and_the_figure(scenario):
    result, folder = scenario
    assert (folder / "validation.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    data = json.loads(json.dumps(result.to_json()))
    assert data["delay_samples"] == 1 and len(data["fitted"]) == 7
    text = result.to_text()
    assert "identified" in text and "+-2 sigma" in text and "held-out" in text
    assert result.iterations > 0 and result.status.startswith("Solve")


def test_round_trip_simulate_then_identify(tmp_path):
    """A balanced run of `simulate` (its CSV: t_s, theta_rad, ...) is a log; it gives back its plant."""
    truth = PRIOR.replace(Cr=3e-4)
    lin = linear_model(truth)
    spec = spec_from_design(design(lin.A, lin.B, "lqr", Q=(15, 4, 0.5, 0.2), R=1), truth,
                            "quanser")
    run = simulate(plant_for(truth, "quanser"), ReferenceController(spec), SimOptions())
    run.to_csv(tmp_path / "run.csv")
    result = identify([tmp_path / "run.csv"], PRIOR, tmp_path / "run.toml", holdout=0.0)
    assert result.delay == 0
    for f in result.fitted:
        true = getattr(truth, f.name)
        if true:
            assert abs(f.value / true - 1.0) < 0.005, (f.name, f.value, true)
        else:
            assert abs(f.value) < 0.01 * 5e-5, (f.name, f.value)
    assert {"Jr", "Cr", "Jp"} <= {f.name for f in result.fitted}
    identified = load_parameters(tmp_path / "run.toml")
    assert tuple(identified.as_dict())[:12] == PARAMETER_NAMES[:12]


def test_a_balancing_held_out_log_is_not_scored(tmp_path):
    """Upright, the open-loop model is unstable: a free-run prediction of a balance log diverges.

    The diverging prediction is checked first on its own (the linear model about
    upright has an unstable pole, so an error of one encoder count grows past
    the whole signal within the held-out second), then identify is seen to
    leave the held-out part unscored with a note instead of printing a number.
    """
    lin = linear_model(PRIOR)
    growth = max(np.linalg.eigvals(lin.A).real)
    assert growth > 0 and math.exp(growth * 1.0) * 2 * math.pi / 2048 > 0.1  # rad, one second
    spec = spec_from_design(design(lin.A, lin.B, "lqr", Q=(15, 4, 0.5, 0.2), R=1), PRIOR,
                            "quanser")
    run = simulate(plant_for(PRIOR, "quanser"), ReferenceController(spec), SimOptions(duration=5.0))
    run.to_csv(tmp_path / "run.csv")
    result = identify([tmp_path / "run.csv"], PRIOR, tmp_path / "run.toml", holdout=0.2,
                      figure=tmp_path / "v.png")
    assert result.validation is None and result.figure_path is None
    assert any("balancing run" in note and "not scored" in note for note in result.notes)
    assert "NRMSE on the held-out samples" not in result.to_text()
    assert not (tmp_path / "v.png").exists()


def test_a_held_out_part_too_short_to_score_is_not_scored(tmp_path):
    """A 0.4 s log's last fifth, 0.08 s, is shorter than the 0.3 s window its initial state is
    fitted on: before, its NRMSE was printed as inf beside numpy's "Mean of empty slice"."""
    spec = spec_from_design(design(linear_model(PRIOR).A, linear_model(PRIOR).B, "lqr"), PRIOR,
                            "quanser")
    run = simulate(plant_for(PRIOR, "quanser"), ReferenceController(spec),
                   SimOptions(duration=0.4, x0=(0.0, 0.3, 0.0, 0.0), step_size=0.0))
    run.to_csv(tmp_path / "short.csv")
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # no empty slice is averaged
        result = identify([tmp_path / "short.csv"], PRIOR, tmp_path / "short.toml", holdout=0.2)
    assert result.validation is None
    assert any("no longer than the 0.3 s its initial state is fitted on" in note
               for note in result.notes)
