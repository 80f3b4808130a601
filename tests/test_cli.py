"""`saros run`, `saros list`: the files a run writes, and the exit codes."""

import os
import re
import subprocess
import sys
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

from saros_drake.cli import main
from saros_drake.outputs.figures import FIGURE_FILES
from saros_drake.outputs.log_files import LOG_COLUMNS, read_csv
from saros_drake.scenarios import SCENARIO_DIR, list_scenarios, run_scenario

# The documented file names are checked in tests/outputs/test_figures.py.
FIGURES = tuple(FIGURE_FILES.values())


def _short_scenario(tmp_path, *, fail=False) -> Path:
    """test6 shortened to 12 s, optionally with a criterion that must fail."""
    text = (SCENARIO_DIR / "test6.yaml").read_text()
    text = text.replace("duration: 90.0", "duration: 12.0")
    if fail:
        # The arm cannot have arrived 12 s into the reach.
        text = text.replace("name: test6", "name: test6-short-failing")
    else:
        text = text.replace("name: test6", "name: test6-short")
        text = _drop_end_criteria(text)
    path = tmp_path / ("failing.yaml" if fail else "short.yaml")
    path.write_text(text)
    return path


def _drop_end_criteria(text: str) -> str:
    """Keeps only the criteria that hold from the start of a reach."""
    head, _, criteria = text.partition("  criteria:\n")
    keep = []
    for block in criteria.split("    - name: ")[1:]:
        if block.startswith(("ruckig", "ensemble CoM", "attitude held")):
            keep.append("    - name: " + block)
    return head + "  criteria:\n" + "".join(keep)


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    tmp_path = tmp_path_factory.mktemp("run")
    scenario = _short_scenario(tmp_path)
    out = tmp_path / "out"
    code = main(["run", str(scenario), "--out", str(out)])
    return code, out, run_scenario(scenario)


def test_a_run_writes_every_file(short_run):
    code, out, _ = short_run
    assert code == 0
    for name in ("log.csv", "log.npz", "replay.html", "protocol.md", *FIGURES):
        assert (out / name).is_file(), name
        assert (out / name).stat().st_size > 1000, name


def test_csv_equals_npz_and_the_run_scenario_log(short_run):
    _, out, result = short_run
    columns = read_csv(out / "log.csv")
    arrays = np.load(out / "log.npz")
    assert sorted(arrays.files) == sorted(LOG_COLUMNS)
    for signal, names in LOG_COLUMNS.items():
        expected = np.asarray(result.log[signal]).reshape(len(result.log["time"]), -1)
        np.testing.assert_array_equal(arrays[signal].reshape(expected.shape), expected)
        for index, name in enumerate(names):
            np.testing.assert_array_equal(columns[name], expected[:, index])
    assert "roll_rad" in columns and "robot_torque_on_satellite_x_Nm" in columns


@pytest.mark.parametrize("name", FIGURES)
def test_figures_are_real_pictures(short_run, name):
    _, out, _ = short_run
    image = matplotlib.image.imread(out / name)
    height, width = image.shape[:2]
    assert width >= 600 and height >= 300
    rgb = (image[..., :3] * 255).astype(np.uint8).reshape(-1, 3)
    assert len(np.unique(rgb, axis=0)) > 20
    assert np.mean(np.all(rgb > 250, axis=1)) < 0.98  # not blank white


def test_protocol_lists_every_criterion_with_its_measured_value(short_run):
    _, out, result = short_run
    text = (out / "protocol.md").read_text()
    assert "Trajectory ID:** test6-short" in text
    assert "log.csv" in text
    assert "[x] No Errors Detected" in text
    assert "[x] Pass" in text
    for criterion in result.criteria:
        row = next(line for line in text.splitlines() if line.startswith(f"| {criterion.name} |"))
        assert f"{criterion.measured:.6g}" in row
        assert f"{criterion.threshold:.6g}" in row
    for name in FIGURES:
        assert f"({name})" in text


def test_replay_is_self_contained(short_run):
    _, out, _ = short_run
    html = (out / "replay.html").read_text()
    # The viewer code has a websocket client, but no server address to reach
    # and no external script: the page plays from what it embeds.
    assert re.search(r"(localhost|127\.0\.0\.1):\d+", html) is None
    assert re.search(r"<script[^>]+src=", html) is None
    assert "set_animation" in html or "animation" in html
    assert len(html) > 1_000_000  # the viewer itself is ~2 MB


def test_failing_criterion_exits_1_and_the_protocol_says_so(tmp_path):
    scenario = _short_scenario(tmp_path, fail=True)
    out = tmp_path / "out"
    assert main(["run", str(scenario), "--out", str(out), "--no-replay"]) == 1
    text = (out / "protocol.md").read_text()
    assert "[x] Fail" in text and "[x] SEVERE" in text and "**FAIL**" in text
    assert not (out / "replay.html").exists()


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["run", "simulation9"], "unknown scenario 'simulation9'"),
        (["run", "--realtime-rate", "-1"], "--realtime-rate"),
        (["run", "--bogus"], "unrecognized arguments: --bogus"),
        (["frobnicate"], "frobnicate"),
        (["bench", "test1", "--repeats", "0"], "repeats must be a whole number >= 1, got 0"),
        (["bench", "hil", "--duration", "-1"], "--duration: must be a finite number > 0 s"),
        (["bench", "hil", "--duration", "nan"], "--duration: must be a finite number > 0 s"),
    ],
)
def test_bad_input_exits_2_with_one_line(argv, fragment, capsys):
    with pytest.raises(SystemExit) as exited:
        code = main(argv)
        raise SystemExit(code)
    assert exited.value.code == 2
    err = capsys.readouterr().err
    assert fragment in err
    assert len(err.strip().splitlines()) == 1


def test_malformed_file_exits_2(tmp_path, capsys):
    path = tmp_path / "broken.yaml"
    path.write_text("scenario:\n  duration: -3\n")
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "broken.yaml" in err and "scenario.duration" in err and "-3" in err


def test_bench_prints_speed_of_the_fastest_run(capsys):
    assert main(["bench", "test1", "--repeats", "2", "--no-profile"]) == 0
    line = capsys.readouterr().out.splitlines()[1]
    name, simulated, wall, speed, drift, unit = line.split()
    assert (name, simulated, unit) == ("test1", "20s", "m")
    # Everything is off in Test 1: nothing moves the ensemble CoM at all.
    assert float(drift) == 0.0
    assert float(speed.rstrip("x")) == pytest.approx(20.0 / float(wall.rstrip("s")), rel=0.05)


def test_bench_breakdown_accounts_for_the_whole_run():
    from saros_drake.bench import bench_scenarios

    (row,) = bench_scenarios(["test5"], repeats=1)
    shares = row["shares"]
    # Every Python system did some of the work, and together less than the
    # whole run (the rest is the plant, the integrator, Drake's C++).
    assert set(shares) == {
        "attitude PID",
        "ruckig trajectory",
        "monitors",
        "plant + integrator + C++",
    }
    assert all(0.0 < share < 1.0 for share in shares.values()), shares


def test_list_shows_every_scenario_with_duration(capsys):
    assert main(["list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == list_scenarios()
    assert "320 s" in next(line for line in lines if line.startswith("simulation5"))


def test_no_progress_bar_when_output_is_not_a_terminal(tmp_path):
    scenario = _short_scenario(tmp_path)
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "saros_drake.cli",
            "run",
            str(scenario),
            "--out",
            str(tmp_path / "out"),
            "--no-replay",
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr
    assert "\r" not in run.stdout + run.stderr
    assert "simulated" in run.stdout and "[###" not in run.stdout + run.stderr


def test_progress_bar_draws_on_a_terminal():
    from saros_drake.cli import ProgressBar

    class Terminal:
        def __init__(self):
            self.text = ""

        def isatty(self):
            return True

        def write(self, text):
            self.text += text

        def flush(self):
            pass

    terminal = Terminal()
    bar = ProgressBar(terminal, delay=0.0)
    bar(10.0, 40.0)
    bar(40.0, 40.0)
    assert "[##########" in terminal.text and "40 s simulated" in terminal.text
    assert terminal.text.endswith("\n")
