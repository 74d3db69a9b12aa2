"""Logs for identification: every bad log is one clear line; a simulated run is a valid log."""
import math

import numpy as np
import pytest

from qubegen.identify.logs import LogError, read_log, read_logs, trim_rest, write_log
from qubegen.errors import QubegenError
from qubegen.model.params import load_parameters
from qubegen.sim.closed_loop import plant_for
from qubegen.controller.reference import ReferenceController
from qubegen.controller.spec import ControllerSpec
from qubegen.sim.simulate import SimOptions, simulate


def _write(path, header, rows):
    path.write_text("\n".join([header] + [",".join(str(v) for v in row) for row in rows]) + "\n")
    return path


def _good_rows(n=50):
    return [(round(k * 1e-3, 9), 0.5, 0.001 * k, 0.002 * k) for k in range(n)]


def test_a_good_log_is_read(tmp_path):
    log = read_log(_write(tmp_path / "ok.csv", "t,V_m,theta,alpha", _good_rows()))
    assert len(log.t) == 50 and log.Ts == 1e-3 and log.saturated == 0 and not log.notes
    assert log.theta[3] == pytest.approx(0.003) and "50 samples" in log.describe()


def test_columns_in_any_order_and_extra_columns(tmp_path):
    rows = [(a, "x", d, b, c) for a, b, c, d in _good_rows()]
    log = read_log(_write(tmp_path / "order.csv", "t,note,alpha,V_m,theta", rows))
    assert log.alpha[10] == pytest.approx(0.02) and log.V[0] == 0.5


@pytest.mark.parametrize("header, message", [
    ("t,V,theta,alpha", r"row 1: no column 'V_m' \(or 'V_m_V'\); found 't', 'V', 'theta', 'alpha'"),
    ("t,V_m,theta,alfa", r"row 1: no column 'alpha'"),
    ("time,V_m,theta,alpha", r"row 1: no column 't'"),
    ("t,V_m,theta,theta_rad,alpha", r"row 1: column 'theta' appears 2 times"),
])
def test_a_wrong_column_name_is_named(tmp_path, header, message):
    rows = [row + (0.0,) * (header.count(",") - 3) for row in _good_rows()]
    with pytest.raises(LogError, match=message):
        read_log(_write(tmp_path / "cols.csv", header, rows))


def _with(rows, k, column, value):
    rows = [list(r) for r in rows]
    rows[k][column] = value
    return rows


@pytest.mark.parametrize("k, column, value, message", [
    (7, 3, "nan", r"row 9, column 'alpha': 'nan' is not finite"),
    (7, 2, "inf", r"row 9, column 'theta': 'inf' is not finite"),
    (12, 1, "", r"row 14, column 'V_m': empty \(a gap in the log\)"),
    (12, 1, "1.2.3", r"row 14, column 'V_m': '1.2.3' is not a number"),
    (20, 0, 0.005, r"row 22, column 't': 0.005 s does not increase \(after 0.019 s\)"),
    (20, 0, 0.019, r"row 22, column 't': 0.019 s does not increase"),
    # a corrupt cell: 1e300 rad one sample after 0.007 rad (half a turn per sample is 3,142 rad/s)
    (7, 2, 1e300, r"row 9, column 'theta': 1e\+300 rad, 1e\+300 rad from the sample before "
                  r"\(more than half a turn in one sample"),
    (30, 3, 0.058 + 3.2, r"row 32, column 'alpha': 3.258 rad, 3.2 rad from the sample before"),
])
def test_a_bad_cell_names_file_row_column_value(tmp_path, k, column, value, message):
    path = _write(tmp_path / "bad.csv", "t,V_m,theta,alpha", _with(_good_rows(), k, column, value))
    with pytest.raises(LogError, match=rf"^{path}: {message}"):
        read_log(path)


def test_a_half_turn_in_one_sample_is_still_an_encoder_reading(tmp_path):
    rows = _with(_good_rows(), 30, 3, 0.058 + 3.1)  # 3.1 rad from the sample before: < pi
    assert read_log(_write(tmp_path / "fast.csv", "t,V_m,theta,alpha", rows)).alpha[30] == 3.158


def test_a_gap_in_time_is_refused(tmp_path):
    rows = [r for i, r in enumerate(_good_rows()) if i not in (30, 31, 32)]
    with pytest.raises(LogError, match=r"row 32, column 't': 0.033 s is 4 samples after "
                                       r"0.029 s \(a gap; expected one sample of 0.001 s\)"):
        read_log(_write(tmp_path / "gap.csv", "t,V_m,theta,alpha", rows))


def test_another_sample_rate_is_refused(tmp_path):
    rows = [(round(k * 2e-3, 9), 0.0, 0.0, 0.0) for k in range(40)]
    with pytest.raises(LogError, match=r"sample time 0.002 s \(500 Hz\), expected 0.001 s "
                                       r"\(1000 Hz\)"):
        read_log(_write(tmp_path / "rate.csv", "t,V_m,theta,alpha", rows))
    assert read_log(tmp_path / "rate.csv", Ts=2e-3).Ts == 2e-3


def test_saturation_is_counted_and_beyond_the_rail_clipped(tmp_path):
    rows = _good_rows()
    rows = _with(_with(_with(rows, 5, 1, 15.0), 6, 1, -15.0), 7, 1, 22.0)
    log = read_log(_write(tmp_path / "sat.csv", "t,V_m,theta,alpha", rows))
    assert log.saturated == 3 and log.V[7] == 15.0
    assert log.notes == ("1 voltages beyond +-15 V clipped to the rail",)
    assert "3 samples at the rail" in log.describe()
    assert read_log(tmp_path / "sat.csv", V_rail=10.0).saturated == 3


def test_missing_empty_and_unreadable_files(tmp_path):
    with pytest.raises(LogError, match="log not found"):
        read_log(tmp_path / "none.csv")
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(LogError, match="empty file"):
        read_log(tmp_path / "empty.csv")
    (tmp_path / "bin.csv").write_bytes(b"t,V_m,theta,alpha\n\xff\xfe\n")
    with pytest.raises(LogError, match="not UTF-8"):
        read_log(tmp_path / "bin.csv")
    with pytest.raises(LogError, match="at least one log"):
        read_logs([])
    assert issubclass(LogError, QubegenError)


def test_a_simulated_run_is_a_valid_log(tmp_path):
    """``simulate --csv``'s spelling (t_s, theta_rad, ...); its last row has no voltage."""
    spec = ControllerSpec(K=(-3.873, 51.23, -2.265, 4.3458))
    result = simulate(plant_for(load_parameters(), "quanser"), ReferenceController(spec),
                      SimOptions(duration=0.5))
    path = tmp_path / "sim.csv"
    result.to_csv(path)
    log = read_log(path)
    assert len(log.t) == result.u.size
    np.testing.assert_array_equal(log.theta, result.x[:-1, 0])
    np.testing.assert_array_equal(log.V, result.u)
    assert "last row without a voltage dropped" in log.notes[0]


def test_resting_ends_are_cut(tmp_path):
    n = 3000
    t = np.arange(n) * 1e-3
    alpha = np.where(t < 0.5, 0.4, 0.4 * np.cos(2 * np.pi * (t - 0.5)) * np.exp(-(t - 0.5)))
    alpha[t > 2.0] = alpha[t <= 2.0][-1]
    write_log(tmp_path / "swing.csv", t, np.zeros(n), np.zeros(n), alpha)
    log = trim_rest(read_log(tmp_path / "swing.csv"))
    assert 0.45 < log.duration < 1.8 and log.t[0] == 0.0
    assert any("at rest cut" in note for note in log.notes)
    still = np.zeros(n)
    write_log(tmp_path / "still.csv", t, still, still, still)
    with pytest.raises(LogError, match="nothing moves"):
        trim_rest(read_log(tmp_path / "still.csv"))
    assert math.isclose(read_log(tmp_path / "swing.csv").duration, 3.0)
