"""The command line under a hostile user: Ctrl-C, a closed pipe, stdout as the CSV, exit codes.

Each case runs the real ``python -m qubegen`` in a subprocess, as a shell
would, and checks what the shell sees: the exit code and the lines on
stderr (never a traceback).
"""
import csv
import io
import os
import signal
import subprocess
import sys
import time

import pytest

from qubegen.model.params import load_parameters
from qubegen.pipeline import papers_pendulum

QUBEGEN = [sys.executable, "-m", "qubegen"]


def run(*args, **kwargs):
    return subprocess.run([*QUBEGEN, *args], capture_output=True, text=True, timeout=300,
                          **kwargs)


def test_ctrl_c_is_one_line_and_exit_130():
    proc = subprocess.Popen([*QUBEGEN, "simulate", "--duration", "3600", "--no-noise"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(3.0)  # well inside the hour-long run
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert err == "qubegen: interrupted\n"


def test_a_closed_pipe_ends_quietly():
    proc = subprocess.Popen([*QUBEGEN, "paper"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    first = proc.stdout.readline()
    proc.stdout.close()  # what `| head -1` does
    err = proc.stderr.read().decode()
    proc.wait(timeout=120)
    assert first.startswith(b"id ")
    assert "Traceback" not in err and err == ""
    assert proc.returncode in (0, 141)  # 0 if it finished before noticing


def test_simulate_exit_code_gates_on_the_requirements():
    assert run("simulate", "--duration", "3").returncode == 0
    failing = run("simulate", "--duration", "3", "--K", "-10,40,-2,3")
    assert failing.returncode == 1, failing.stdout
    assert "FAIL" in failing.stdout and failing.stderr == ""
    assert "exit code 1 when a requirement" in run("simulate", "--help").stdout


def test_csv_to_standard_output_is_only_csv():
    proc = run("simulate", "--csv", "-")
    assert proc.returncode == 0
    rows = list(csv.reader(io.StringIO(proc.stdout)))
    assert rows[0][0] == "t_s" and len(rows) == 1 + 10001
    assert "wrote -" in proc.stderr and "requirement" in proc.stderr


def test_csv_through_dev_stdout_keeps_the_summary_apart(tmp_path):
    target = tmp_path / "run.csv"
    with open(target, "w") as handle:
        proc = subprocess.run([*QUBEGEN, "simulate", "--csv", "/dev/stdout"],
                              stdout=handle, stderr=subprocess.PIPE, text=True, timeout=300)
    assert proc.returncode == 0
    rows = list(csv.reader(target.read_text().splitlines()))
    assert rows[0][0] == "t_s" and len(rows) == 10002


@pytest.mark.skipif(os.geteuid() != 0, reason="mknod needs root")
def test_csv_onto_a_device_node_leaves_it_a_device(tmp_path):
    import stat
    node = tmp_path / "null"
    os.mknod(node, stat.S_IFCHR | 0o666, os.makedev(1, 3))
    assert run("simulate", "--csv", str(node)).returncode == 0
    assert stat.S_ISCHR(os.stat(node).st_mode)


def test_codegen_and_all_take_json(tmp_path):
    import json
    data = json.loads(run("codegen", "--out", str(tmp_path / "c"), "--json").stdout)
    assert data["real"] == "double" and len(data["files"]) == 2
    proc = run("all", "--out", str(tmp_path / "o"), "--no-derive-check", "--json")
    data = json.loads(proc.stdout)
    assert proc.returncode == 0 and data["ok"] is True
    assert "[13/13] report" in proc.stderr  # the progress goes to stderr


def test_the_paper_overlays_are_for_the_papers_pendulum_only():
    assert papers_pendulum(load_parameters("qube_servo2"))
    assert papers_pendulum(load_parameters("paper"))
    assert not papers_pendulum(load_parameters("long_pendulum"))


def test_version_and_help_speak_to_the_user():
    import qubegen
    version = run("--version")
    assert version.returncode == 0 and version.stdout == f"qubegen {qubegen.__version__}\n"
    text = run("--help").stdout
    assert "rotary inverted pendulum" in text and ":func:" not in text
