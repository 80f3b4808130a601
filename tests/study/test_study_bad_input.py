"""Bad study files and options: exit code 2 and one line naming the field
and the value, before any run starts (through the installed command)."""

import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from study_helpers import study_command

SAROS = Path(sys.executable).with_name("saros")

GOOD = {
    "name": "bad",
    "scenario": "test6",
    "duration": 5.0,
    "mode": "monte_carlo",
    "runs": 2,
    "objectives": [{"kind": "peak_attitude_error"}],
}

# (what, change to the good study, words the one line must hold)
CASES = [
    (
        "unknown design path",
        {"design": [{"path": "attitude_control.kq", "values": [1]}]},
        ["design[0].path", "kq", "known keys"],
    ),
    (
        "unknown section",
        {"design": [{"path": "nosuch.field", "values": [1]}]},
        ["design[0].path", "nosuch"],
    ),
    (
        "bad design value",
        {"design": [{"path": "simulator.accuracy", "values": [-1.0]}]},
        ["simulator.accuracy", "-1"],
    ),
    (
        "invalid inertia",
        {"dispersions": [{"inertia": "link1", "uniform": [-0.2, 0.2]}]},
        ["dispersions[0]", "link1", "triangle inequality"],
    ),
    (
        "negative mass",
        {"dispersions": [{"mass": "satellite", "uniform": [-1.5, 0.0]}]},
        ["dispersions[0]", "not positive"],
    ),
    (
        "unknown body",
        {"dispersions": [{"mass": "arm", "uniform": [-0.1, 0.1]}]},
        ["dispersions[0].mass", "'arm'", "satellite"],
    ),
    (
        "unknown signal",
        {"objectives": [{"signal": "attitude_errr", "metric": "max_abs"}]},
        ["objectives[0].signal", "attitude_errr"],
    ),
    ("unknown kind", {"objectives": [{"kind": "fuel"}]}, ["objectives[0].kind", "fuel"]),
    ("negative runs", {"runs": -3}, ["runs", "-3"]),
    ("runs as text", {"runs": "many"}, ["runs", "many"]),
    ("unknown mode", {"mode": "random"}, ["mode", "random"]),
    ("unknown key", {"dispersion": []}, ["dispersion", "unknown key"]),
    ("unknown scenario", {"scenario": "test99"}, ["scenario", "test99"]),
    (
        "window beyond the run",
        {"objectives": [{"kind": "actuator_energy", "end": 50.0}]},
        ["objectives[0]", "window", "50"],
    ),
    (
        "range outside optimize",
        {"design": [{"path": "attitude_control.kp", "low": 1, "high": 2}]},
        ["design[0]", "optimize"],
    ),
    ("no objectives", {"objectives": []}, ["objectives"]),
]


@pytest.mark.parametrize(("what", "change", "words"), CASES, ids=[c[0] for c in CASES])
def test_bad_study_file(tmp_path, what, change, words):
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump({**GOOD, **change}, sort_keys=False))
    start = time.monotonic()
    done = subprocess.run(
        [str(SAROS), "study", str(path), "--out", str(tmp_path / "out"), "--workers", "1"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    elapsed = time.monotonic() - start
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert "Traceback" not in done.stderr
    for word in words:
        assert word in lines[0], lines[0]
    assert not (tmp_path / "out").exists()  # nothing ran, nothing written
    assert elapsed < 30


OPTION_CASES = [
    (["--scheduler", "tcp://127.0.0.1:9"], ["--scheduler", "tcp://127.0.0.1:9", "cannot reach"]),
    (["--scheduler", "localhost"], ["--scheduler", "localhost"]),
    (["--workers", "0"], ["--workers", "0"]),
    (["--workers", "x"], ["--workers", "x"]),
    (["--rerun", "-1"], ["--rerun", "-1"]),
    (["--rerun", "99"], ["--rerun 99", "0..1"]),
    (["--out", "/proc/x"], ["--out", "/proc/x"]),
]


@pytest.mark.parametrize(
    ("options", "words"), OPTION_CASES, ids=[" ".join(c[0]) for c in OPTION_CASES]
)
def test_bad_study_option(tmp_path, options, words):
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump(GOOD, sort_keys=False))
    done = subprocess.run(
        [str(SAROS), "study", str(path), *options],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=tmp_path,
    )
    assert done.returncode == 2, (done.stdout, done.stderr)
    assert "Traceback" not in done.stderr
    error_lines = [line for line in done.stderr.splitlines() if "error" in line]
    assert len(error_lines) == 1, done.stderr
    for word in words:
        assert word in error_lines[0], error_lines[0]


@pytest.mark.parametrize("value", ["0", "-1", "x", "1e9", ""])
def test_bench_study_runs_is_checked(value):
    done = subprocess.run(
        [str(SAROS), "bench", "study", "--runs", value], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1 and "--runs" in done.stderr, done.stderr


def test_an_out_folder_of_another_study_is_refused(tmp_path):
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump({**GOOD, "runs": 1}, sort_keys=False))
    out = tmp_path / "out"
    first = subprocess.run(
        study_command(path, out, "--workers", "1"),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert first.returncode == 0, first.stderr
    path.write_text(yaml.safe_dump({**GOOD, "runs": 1, "seed": 5}, sort_keys=False))
    again = subprocess.run(
        [str(SAROS), "study", str(path), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert again.returncode == 2
    assert "holds another study" in again.stderr and "--force" in again.stderr
