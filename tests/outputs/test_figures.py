"""The chapter 3 figures: every kind is written, readable and not blank, from
a real (short) run, from constant and all-zero logs, and bad logs are refused;
the attitude error comparison of two runs draws both, with their data."""

import dataclasses
import re
import subprocess
import sys
import time
import warnings
from pathlib import Path

import matplotlib.image
import matplotlib.pyplot as plt
import numpy as np
import pytest

from saros_drake import ConfigError, run_scenario
from saros_drake.config import Event
from saros_drake.outputs.figures import (
    COMPARISON_FILE,
    DPI,
    DPI_RANGE,
    FIGURE_FILES,
    FORMATS,
    REPORT_FIGURES,
    _length_unit,
    _tag_rows,
    attitude_error_comparison,
    write_figures,
)
from saros_drake.outputs.run_files import write_run_files
from saros_drake.scenarios import resolve_scenario

README = Path(__file__).resolve().parents[2] / "README.md"


def _readme_figures() -> list[str]:
    """The .png files of the README's "What a run writes" table, in its
    order; ``..._3d.png`` stands for the name in front of it with ``_3d``."""
    section = README.read_text().split("## What a run writes\n")[1].split("\n## ")[0]
    names = []
    for row in section.splitlines():
        for name in re.findall(r"`([^`]+\.png)`", row.split("|")[1] if "|" in row else ""):
            if name.startswith("..."):
                name = names[-1].removesuffix(".png") + name.removeprefix("...")
            names.append(name)
    return names


#: The figures a run writes, kind -> file name (checked against the README
#: by the first test below).
DOCUMENTED = FIGURE_FILES
DURATION = 15.0  # s: test6's robot starts at 2 s, so the arm moves in the window.


@pytest.fixture(scope="module")
def short_run():
    config = resolve_scenario("test6")
    config.scenario.duration = DURATION
    # Two close extra events (a command that does not change) so the tags stagger.
    config.scenario.events.append(Event(time=2.2, note="close event A"))
    config.scenario.events.append(Event(time=9.0, robot=True, note="close event B"))
    return run_scenario(config)


@pytest.fixture(scope="module")
def written(short_run, tmp_path_factory):
    out_dir = tmp_path_factory.mktemp("figures")
    open_before = plt.get_fignums()
    start = time.perf_counter()
    paths = write_figures(short_run, out_dir)
    elapsed = time.perf_counter() - start
    return out_dir, paths, elapsed, open_before


def _assert_readable_picture(path, *, min_coloured=0.0):
    image = matplotlib.image.imread(path)
    height, width = image.shape[:2]
    assert width > 600 and height > 300, (path.name, image.shape)
    rgb = image[..., :3]
    levels = (rgb * 255).round().astype(np.int32)
    colours = np.unique(levels[..., 0] << 16 | levels[..., 1] << 8 | levels[..., 2])
    assert len(colours) >= 50, (path.name, len(colours))
    non_white = np.mean(np.any(rgb < 0.95, axis=-1))
    assert 0.02 < non_white < 0.9, (path.name, non_white)
    # The data are drawn in colour; text, axes and event markers are grey.
    coloured = np.mean(rgb.max(axis=-1) - rgb.min(axis=-1) > 0.2)
    assert coloured > min_coloured, (path.name, coloured)


def test_kinds_and_file_names_are_the_documented_ones(written):
    out_dir, paths, _, _ = written
    assert list(FIGURE_FILES.values()) == _readme_figures()
    assert all(name == f"{kind}.png" for kind, name in FIGURE_FILES.items())
    assert list(paths) == list(DOCUMENTED)
    for kind, path in paths.items():
        assert path == out_dir / DOCUMENTED[kind]
    assert sorted(p.name for p in out_dir.iterdir()) == sorted(DOCUMENTED.values())


def test_every_png_is_a_readable_nonblank_picture(written):
    _, paths, _, _ = written
    for path in paths.values():
        _assert_readable_picture(path, min_coloured=0.002)


def test_figures_leave_no_open_figures(written):
    _, _, elapsed, open_before = written
    # The time is a figure to read (pytest -s), not a threshold: those
    # live in `saros bench`, and this test must pass on a busy machine.
    print(f"\n{len(DOCUMENTED)} figures written in {elapsed:.2f} s")
    assert plt.get_fignums() == open_before


def test_report_figures_cover_chapter_3_and_figs_2_8_2_9():
    numbers = {number for references in REPORT_FIGURES.values() for number, _ in references}
    assert numbers == {"2.8", "2.9"} | {f"3.{i}" for i in range(1, 36)}
    assert set(REPORT_FIGURES) == set(DOCUMENTED)
    scenarios = {s for refs in REPORT_FIGURES.values() for _, s in refs} - {None}
    assert scenarios == {f"simulation{i}" for i in range(1, 6)}


@pytest.mark.parametrize("fill", ["first_row", "zeros"])
def test_constant_logs_draw_without_warnings(short_run, tmp_path, fill):
    """Constant signals (and an all-zero log: zero CoM drift, no positive
    distance for the log axis) give no singular-limit or log-scale warnings."""
    log = {}
    for name, values in short_run.log.items():
        values = np.asarray(values)
        if name != "time":
            values = np.broadcast_to(values[:1], values.shape).copy()
            if fill == "zeros":
                values[:] = 0.0
        log[name] = values
    constant = dataclasses.replace(short_run, log=log)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        paths = write_figures(constant, tmp_path)
    assert list(paths) == list(DOCUMENTED)
    for path in paths.values():
        _assert_readable_picture(path, min_coloured=0.0005)


@pytest.mark.parametrize("samples", [0, 1])
def test_short_logs_are_refused(short_run, tmp_path, samples):
    log = {name: np.asarray(values)[:samples] for name, values in short_run.log.items()}
    with pytest.raises(ValueError, match=rf"'time'\] has {samples} sample"):
        write_figures(dataclasses.replace(short_run, log=log), tmp_path)
    assert not list(tmp_path.iterdir())


def test_missing_or_misshapen_signals_are_named(short_run, tmp_path):
    log = dict(short_run.log)
    del log["ensemble_inertia_S"]
    with pytest.raises(ValueError, match="ensemble_inertia_S"):
        write_figures(dataclasses.replace(short_run, log=log), tmp_path)
    log = dict(short_run.log)
    log["joint_velocities"] = log["joint_velocities"][:-1]
    with pytest.raises(ValueError, match="joint_velocities"):
        write_figures(dataclasses.replace(short_run, log=log), tmp_path)


def test_close_event_tags_stagger_into_rows():
    assert _tag_rows([2.0, 2.2, 2.3, 9.0, 9.1], gap=0.5) == [0, 1, 2, 0, 1]
    assert _tag_rows([20.0, 80.0, 100.0], gap=8.0) == [0, 0, 0]
    # The short run's switches at 2.0 and 2.2 s are closer than 2.5 % of 15 s.
    assert _tag_rows([2.0, 2.2, 9.0], gap=0.025 * DURATION) == [0, 1, 0]


def test_com_scale_is_chosen_from_the_drift():
    assert _length_unit(2.3e-8) == (1e-9, "nm")
    assert _length_unit(4e-6) == (1e-6, "µm")
    assert _length_unit(5e-3) == (1e-3, "mm")
    assert _length_unit(0.0) == (1e-3, "mm")


def test_attitude_error_comparison_draws_both_runs_per_angle(short_run):
    """Two runs' attitude errors (angle - command, wrapped, mrad) on one plot:
    per angle, this run's curve and the other's, each with its own data."""
    config = resolve_scenario("test3")
    config.scenario.duration = 6.0
    other = run_scenario(config)
    figure = attitude_error_comparison(short_run.log, "test6", other.log, "test3")
    axes = figure.get_axes()
    assert len(axes) == 3
    for index, ax in enumerate(axes):
        lines = ax.get_lines()
        assert [line.get_label() for line in lines] == ["test6", "test3"]
        for line, log in zip(lines, (short_run.log, other.log), strict=True):
            error = log["attitude_angles"][:, index] - log["attitude_command"][:, index]
            np.testing.assert_array_equal(line.get_xdata(), log["time"])
            np.testing.assert_allclose(line.get_ydata(), 1e3 * error, rtol=0, atol=1e-12)
        assert lines[0].get_linestyle() != lines[1].get_linestyle()
    # test6's arm disturbs the attitude; test3 only holds it.
    disturbed, held = (np.abs(line.get_ydata()).max() for line in axes[0].get_lines())
    assert disturbed > 100 * held


def test_attitude_error_wraps_at_pi():
    time = np.array([0.0, 1.0])
    log = {
        "time": time,
        "attitude_angles": np.array([[3.1, 0.0, -3.1], [0.0, 0.0, 0.0]]),
        "attitude_command": np.array([[-3.1, 0.0, 3.1], [0.0, 0.0, 0.0]]),
    }
    figure = attitude_error_comparison(log, "a", log, "b")
    roll, _, yaw = (ax.get_lines()[0].get_ydata() for ax in figure.get_axes())
    np.testing.assert_allclose(
        [roll[0], yaw[0]], [1e3 * (6.2 - 2 * np.pi), 1e3 * (2 * np.pi - 6.2)]
    )


def test_a_run_compared_with_another_writes_the_comparison_figure(short_run, tmp_path):
    config = resolve_scenario("test6")
    config.scenario.duration = 4.0
    config.scenario.compare_with = "test3"
    result = run_scenario(config)
    files = write_run_files(result, tmp_path, replay=False)
    path = files["attitude_error_comparison"]
    assert path == tmp_path / COMPARISON_FILE
    _assert_readable_picture(path, min_coloured=0.002)
    assert f"({COMPARISON_FILE})" in files["protocol"].read_text()
    # In every format asked, as the other figures.
    vector = write_run_files(
        result, tmp_path / "svg", replay=False, figure_options={"formats": ("svg",)}
    )
    assert vector["attitude_error_comparison"] == tmp_path / "svg" / "attitude_error_comparison.svg"
    # A run that names none writes none.
    assert COMPARISON_FILE not in {
        p.name for p in write_run_files(short_run, tmp_path / "plain", replay=False).values()
    }


def test_a_bad_comparison_is_refused_before_the_run():
    config = resolve_scenario("test6")
    config.scenario.compare_with = "simulation9"
    with pytest.raises(ConfigError, match="scenario.compare_with: unknown scenario 'simulation9'"):
        run_scenario(config)


def test_figures_are_written_in_every_format_asked_at_the_dpi_asked(short_run, tmp_path):
    paths = write_figures(short_run, tmp_path, formats=("png", "svg", "pdf"), dpi=80)
    for kind, file_name in DOCUMENTED.items():
        png = tmp_path / file_name
        assert paths[kind] == png
        assert paths[f"{kind}.svg"] == png.with_suffix(".svg")
        assert paths[f"{kind}.pdf"] == png.with_suffix(".pdf")
        assert b"<svg" in png.with_suffix(".svg").read_bytes()[:1000]
        assert png.with_suffix(".pdf").read_bytes().startswith(b"%PDF")
    # roll is one 10 x 4.5 in panel.
    assert matplotlib.image.imread(paths["roll"]).shape[:2] == (360, 800)
    only_pdf = write_figures(short_run, tmp_path / "pdf", formats=["pdf"])
    assert list(only_pdf) == list(DOCUMENTED)
    assert {path.suffix for path in only_pdf.values()} == {".pdf"}


def test_the_default_resolution_is_good_enough_for_a_report_page(written):
    _, paths, _, _ = written
    assert DPI >= 150
    height, width = matplotlib.image.imread(paths["roll"]).shape[:2]
    assert (width, height) == (round(10.0 * DPI), round(4.5 * DPI))


@pytest.mark.parametrize(
    "options, message",
    [
        ({"formats": ("gif",)}, "format 'gif' is not one of png, svg, pdf"),
        ({"formats": ()}, "formats is empty"),
        ({"formats": ("png", "png")}, "format 'png' is named twice"),
        ({"formats": "png"}, "formats must be a list"),
        ({"dpi": 0}, "dpi must be within 30..600, got 0"),
        ({"dpi": 1e4}, "dpi must be within 30..600"),
        ({"dpi": float("nan")}, "dpi must be finite"),
        ({"dpi": "150"}, "dpi must be a number"),
    ],
)
def test_bad_formats_and_resolutions_are_named(short_run, tmp_path, options, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        write_figures(short_run, tmp_path, **options)
    assert not any(tmp_path.iterdir())


SAROS = Path(sys.executable).with_name("saros")


def _saros_run(*options, out):
    return subprocess.run(
        [str(SAROS), "run", "test6", "--duration", "1", "--no-replay", "--out", str(out), *options],
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_saros_run_writes_the_formats_and_resolution_asked(tmp_path):
    run = _saros_run("--format", "svg,pdf", out=tmp_path / "vector")
    assert run.returncode in (0, 1), run.stderr
    names = {path.name for path in (tmp_path / "vector").iterdir()}
    for file_name in DOCUMENTED.values():
        stem = Path(file_name).stem
        assert {f"{stem}.svg", f"{stem}.pdf"} <= names and file_name not in names
    assert "roll.svg" in run.stdout and "roll.pdf" in run.stdout

    run = _saros_run("--dpi", "100", out=tmp_path / "coarse")
    assert run.returncode in (0, 1), run.stderr
    assert matplotlib.image.imread(tmp_path / "coarse" / "roll.png").shape[:2] == (450, 1000)


@pytest.mark.parametrize(
    "option, value, message",
    [
        ("--format", "gif", "format 'gif' is not one of png, svg, pdf"),
        ("--format", "png,png", "format 'png' is named twice"),
        ("--format", "", "format '' is not one of"),
        ("--dpi", "x", "must be a number of dots per inch, got 'x'"),
        ("--dpi", "0", "dpi must be within 30..600"),
        ("--dpi", "1e4", "dpi must be within 30..600"),
        ("--dpi", "nan", "dpi must be finite"),
    ],
)
def test_saros_run_refuses_bad_figure_options_naming_them(tmp_path, option, value, message):
    run = _saros_run(option, value, out=tmp_path / "out")
    assert run.returncode == 2
    assert "Traceback" not in run.stderr and "running" not in run.stdout
    (line,) = run.stderr.strip().splitlines()
    assert line.startswith("saros run: error: ") and f"{option}: {message}" in line
    assert not (tmp_path / "out").exists()


def test_saros_run_help_gives_the_figures_own_defaults():
    text = " ".join(
        subprocess.run(
            [str(SAROS), "run", "--help"], capture_output=True, text=True, timeout=60
        ).stdout.split()
    )
    low, high = DPI_RANGE
    assert f"{low} to {high} (default {DPI})" in text
    assert f"of {', '.join(FORMATS)} (default: png)" in text
