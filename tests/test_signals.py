"""The signal registry against what the code produces: the ports the built
diagram exports, the log a run writes (npz and CSV), what each figure reads,
the plant's state names; the documents printed from it are current; old
signal names are refused with their new name."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.framework import PortDataType

import saros_drake.diagram
from saros_drake import ConfigError, SarosConfig, make_saros_diagram
from saros_drake.outputs import figures
from saros_drake.outputs.log_files import read_csv, write_log
from saros_drake.scenarios import check_criteria_signals, resolve_scenario, run_scenario
from saros_drake.signals import (
    COLUMN_SUFFIXES,
    COMPARISON,
    LOG_SIGNALS,
    RENAMED_SIGNALS,
    SIGNALS,
    figure_inputs,
    port_names,
    port_table,
    readme_table,
)
from saros_drake.study.spec import study_from_data
from saros_drake.systems.sequencer import ScenarioSequencer

ROOT = Path(__file__).resolve().parent.parent
SAROS = Path(sys.executable).with_name("saros")
README_START = "<!-- signals table: printed by `python -m saros_drake.signals readme`;"
README_END = "<!-- end of the signals table -->"


@pytest.fixture(scope="module")
def built():
    return make_saros_diagram(SarosConfig())


@pytest.fixture(scope="module")
def short_run():
    # test2 turns the satellite with the robot off: 6 s reach its first turn.
    return run_scenario("test2", duration=6.0)


def _ports(system, kind: str) -> dict[str, int | None]:
    count = system.num_input_ports() if kind == "input" else system.num_output_ports()
    get = system.get_input_port if kind == "input" else system.get_output_port
    ports = {}
    for index in range(count):
        port = get(index)
        abstract = port.get_data_type() == PortDataType.kAbstractValued
        ports[port.get_name()] = None if abstract else port.size()
    return ports


@pytest.mark.parametrize("kind", ["input", "output"])
def test_the_diagram_exports_exactly_the_registry_ports(built, kind):
    diagram, _ = built
    registry = {name: SIGNALS[name].size for name in port_names(kind)}
    assert _ports(diagram, kind) == registry


def test_the_diagram_docstring_shows_the_registry_tables():
    doc = saros_drake.diagram.__doc__
    for kind in ("input", "output"):
        assert port_table(kind) in doc, (
            f"saros_drake/diagram.py's {kind} table is stale: paste "
            "`python -m saros_drake.signals ports`"
        )


def test_the_sequencer_plays_the_registry_inputs():
    sequencer = ScenarioSequencer(
        [], initial_attitude_command=[0, 0, 0], initial_target_W=[0, 0, 0]
    )
    logged_inputs = {n: SIGNALS[n].size for n in port_names("input") if SIGNALS[n].logged}
    assert _ports(sequencer, "output") == logged_inputs


def test_the_plant_state_columns_are_the_plants_state_names(built):
    _, saros = built
    names = saros.plant.GetStateNames(add_model_instance_prefix=False)
    assert SIGNALS["plant_state"].columns == tuple(f"state_{name}" for name in names)


def test_a_run_logs_exactly_the_registry_signals(short_run, tmp_path):
    log = short_run.log
    assert set(log) == set(LOG_SIGNALS)
    samples = len(log["time"])
    for name in LOG_SIGNALS:
        size = SIGNALS[name].size
        expected = (samples,) if size == 1 else (samples, size)
        assert np.shape(log[name]) == expected, name
    csv_path, npz_path = write_log(log, tmp_path)
    columns = read_csv(csv_path)
    assert list(columns) == [c for name in LOG_SIGNALS for c in SIGNALS[name].columns]
    # Each signal's columns hold its components, in order.
    for name in LOG_SIGNALS:
        table = np.column_stack([columns[c] for c in SIGNALS[name].columns])
        np.testing.assert_array_equal(table, np.reshape(log[name], (samples, -1)), name)
    with np.load(npz_path) as arrays:
        assert sorted(arrays.files) == sorted(LOG_SIGNALS)


def test_every_column_is_named_once_with_its_unit():
    seen = set()
    for signal in SIGNALS.values():
        if not signal.logged:
            assert signal.port, f"{signal.name} is neither logged nor a port"
            continue
        assert len(signal.columns) == signal.size, signal.name
        suffix = COLUMN_SUFFIXES.get(signal.unit)
        for column in signal.columns:
            assert column not in seen, column
            seen.add(column)
            if suffix:
                assert column.endswith(suffix), (signal.name, column, signal.unit)
            else:  # unitless: no unit-like ending either
                assert not column.endswith(tuple(COLUMN_SUFFIXES.values())), column
    assert not seen & set(RENAMED_SIGNALS)


def test_each_figure_draws_from_the_signals_the_registry_gives_it(short_run):
    named = {kind for signal in SIGNALS.values() for kind in signal.figures}
    assert named == {*figures.FIGURE_FILES, COMPARISON}
    for kind, draw in figures._DRAW.items():
        inputs = figure_inputs([kind])
        log = {name: short_run.log[name] for name in ("time", *inputs)}
        draw(figures._Plotter(short_run, figures._checked_log(log, inputs))).clear()
    inputs = figure_inputs([COMPARISON])
    log = {name: short_run.log[name] for name in ("time", *inputs)}
    figures.attitude_error_comparison(log, "a", log, "b").clear()


def test_the_readme_table_is_the_printed_one():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert README_START in readme and README_END in readme
    table = readme.split(README_START)[1].split("-->\n", 1)[1].split(README_END)[0]
    assert table == readme_table(), "README's Signals table is stale: paste its command's output"
    printed = subprocess.run(
        [sys.executable, "-m", "saros_drake.signals", "readme"],
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    )
    assert printed.stdout == table


def test_the_registry_needs_no_drake():
    code = (
        "import sys, saros_drake.signals; print(any(m.startswith('pydrake') for m in sys.modules))"
    )
    printed = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60
    )
    assert printed.stdout.strip() == "False"


@pytest.mark.parametrize(("old", "new"), RENAMED_SIGNALS.items())
@pytest.mark.parametrize("field_name", ["signal", "reference"])
def test_a_criterion_naming_an_old_signal_gets_its_new_name(old, new, field_name):
    config = resolve_scenario("test2")
    setattr(config.scenario.criteria[0], field_name, old)
    with pytest.raises(ConfigError) as raised:
        check_criteria_signals(config)
    assert str(raised.value) == (
        f"scenario 'test2': scenario.criteria[0].{field_name}: {old} is now {new}"
    )


def test_saros_run_refuses_an_old_signal_name_in_one_line():
    done = subprocess.run(
        [str(SAROS), "run", "test2", "--set", "scenario.criteria[2].signal=robot_on"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert (
        len(lines) == 1 and "scenario.criteria[2].signal: robot_on is now robot_enable" in lines[0]
    )
    assert "running" not in done.stdout


@pytest.mark.parametrize(("old", "new"), RENAMED_SIGNALS.items())
def test_a_study_objective_naming_an_old_signal_gets_its_new_name(old, new):
    study = {
        "name": "renamed",
        "scenario": "test2",
        "mode": "monte_carlo",
        "runs": 2,
        "objectives": [{"signal": old, "metric": "max_abs"}],
    }
    with pytest.raises(ConfigError, match=rf"^study: objectives\[0\]\.signal: {old} is now {new}$"):
        study_from_data(study)
