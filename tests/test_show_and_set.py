"""`saros show` and `saros run --set` as a user types them (the installed
command, in a subprocess): the template of every shipped scenario loads back
as that scenario and runs; overrides change the run and are refused, before
it starts, with one line naming the field; `saros list` and `saros show` end
quietly when their reader stops early."""

import copy
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from saros_drake.config import (
    ConfigError,
    SarosConfig,
    angle_fields,
    apply_overrides,
    config_data,
    load_config,
    section_fields,
)
from saros_drake.diagram import make_saros_diagram, make_simulator, simulator_config
from saros_drake.scenarios import SCENARIO_DIR, list_scenarios, resolve_scenario
from saros_drake.schema import field_docs, sections

SAROS = Path(sys.executable).with_name("saros")
MESSAGE_LIMIT = 300  # characters of a one-line error


def _saros(*args, cwd=None, **kwargs) -> subprocess.CompletedProcess:
    if not SAROS.is_file():
        pytest.fail(f"{SAROS} is missing: pip install -e '.[test]' installs the saros command")
    return subprocess.run(
        [str(SAROS), *map(str, args)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=cwd,
        **kwargs,
    )


def _assert_one_line_error(process, *fragments):
    assert process.returncode == 2, (process.stdout, process.stderr)
    assert "Traceback" not in process.stderr
    lines = process.stderr.strip().splitlines()
    assert len(lines) == 1, process.stderr
    assert len(lines[0]) <= MESSAGE_LIMIT + len("saros run: error: ")
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])
    assert "running" not in process.stdout


# -- saros show ---------------------------------------------------------------


@pytest.mark.parametrize("name", list_scenarios())
def test_the_template_of_every_shipped_scenario_loads_back_as_it(name, tmp_path):
    shown = _saros("show", name)
    assert shown.returncode == 0, shown.stderr
    path = tmp_path / "shown.yaml"
    path.write_text(shown.stdout)
    assert load_config(path) == resolve_scenario(name)


def test_the_template_has_every_field_with_its_comment():
    text = _saros("show", "simulation5").stdout
    data = yaml.safe_load(text)
    for path, cls in sections():
        if path.endswith("[i]"):
            continue  # items carry the fields they set; their keys are in a comment
        node = data
        for key in path.split("."):
            node = node[key]
        assert list(node) == list(section_fields(cls)), path
    lines = text.splitlines()
    for path, cls in sections():
        for key, doc in field_docs(cls).items():
            assert doc, f"{cls.__name__}.{key} has no #: comment"
            # The comment's first words, on a comment line of the template.
            words = " ".join(doc.split()[:4])
            assert any(line.lstrip().startswith("#") and words in line for line in lines), (
                path,
                key,
            )


def test_a_template_of_a_file_is_the_file_with_every_field(tmp_path):
    scenario = tmp_path / "mine.yaml"
    scenario.write_text(
        "scenario: {name: mine, duration: 5.0}\nattitude_control: {kp: [1, 2, 3]}\n"
    )
    shown = _saros("show", scenario)
    assert shown.returncode == 0, shown.stderr
    assert shown.stdout.startswith(f"# {scenario}:")
    assert "  kp: [1.0, 2.0, 3.0]\n" in shown.stdout
    assert "  kd: [280.0, 280.0, 280.0]\n" in shown.stdout
    (tmp_path / "again.yaml").write_text(shown.stdout)
    assert load_config(tmp_path / "again.yaml") == load_config(scenario)


def test_a_saved_template_runs(tmp_path):
    saved = tmp_path / "test6.yaml"
    saved.write_text(_saros("show", "test6").stdout)
    run = _saros("run", saved, "--duration", 1, "--no-replay", "--out", tmp_path / "out")
    assert run.returncode in (0, 1), run.stderr
    assert "running test6" in run.stdout
    assert (tmp_path / "out" / "protocol.md").is_file()


def test_show_refuses_an_unknown_scenario_in_one_line():
    shown = _saros("show", "simulation9")
    assert shown.returncode == 2
    assert shown.stdout == ""
    assert shown.stderr.count("\n") == 1 and "unknown scenario 'simulation9'" in shown.stderr


# -- a reader that stops early ------------------------------------------------


@pytest.mark.parametrize("command", [["list"], ["show", "simulation5"]])
@pytest.mark.parametrize("unbuffered", [True, False])
def test_a_reader_that_stops_early_leaves_no_traceback(command, unbuffered):
    env = {key: value for key, value in os.environ.items() if key != "PYTHONUNBUFFERED"}
    if unbuffered:
        env["PYTHONUNBUFFERED"] = "1"
    # The read end is closed before the command writes a line: every write
    # (or, buffered, the flush at the end) meets a closed pipe.
    process = subprocess.Popen(
        [str(SAROS), *command], stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env
    )
    process.stdout.close()
    stderr = process.stderr.read().decode()
    assert process.wait(timeout=60) == 0, stderr
    assert "Traceback" not in stderr and "BrokenPipeError" not in stderr, stderr


def test_saros_list_through_head_in_a_shell():
    shell = subprocess.run(
        f"'{SAROS}' list | head -1; echo \"status ${{PIPESTATUS[0]}}\"",
        shell=True,
        executable="/bin/bash",
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert shell.stdout.splitlines()[0].startswith("test1 ")
    assert shell.stdout.splitlines()[-1] == "status 0"
    assert "Traceback" not in shell.stderr


# -- saros run --set ------------------------------------------------------------


def test_overrides_change_the_run(tmp_path):
    out = tmp_path / "out"
    run = _saros(
        "run",
        "test6",
        "--duration",
        6,
        "--no-replay",
        "--out",
        out,
        "--set",
        "joint_trajectory.max_acceleration=[0.02,0.02,0.02]",
        "--set",
        "attitude_control.kp=[50,50,50]",
    )
    assert run.returncode in (0, 1), run.stderr
    # The robot starts at 2 s: ruckig's plan reaches the lowered limit, not
    # the scenario's 0.05 rad/s².
    desired = np.load(out / "log.npz")["desired_joint_accelerations"]
    assert 0.015 < np.max(np.abs(desired)) <= 0.02 * (1 + 1e-9)


# Each: the override, and what its one-line error must name.
BAD_OVERRIDES = {
    "unknown key": (
        "attitude_control.kpp=[1,2,3]",
        ["--set attitude_control.kpp", "did you mean kp?", "known keys: period, kp, ki"],
    ),
    "unknown section": (
        "nope.kp=1",
        ["--set nope.kp", "known keys: simulator, plant, visualization, attitude_control"],
    ),
    "a key that moved": (
        "plant.max_step_size=0.1",
        ["--set plant.max_step_size", "plant.max_step_size is now simulator.max_step_size"],
    ),
    "a Drake field that is not a key": (
        "simulator.start_time=1",
        ["--set simulator.start_time", "field of Drake's SimulatorConfig", "accuracy"],
    ),
    "degrees of the wrong size": (
        "initial_state.attitude={deg: [10, -5]}",
        ["--set", "initial_state.attitude needs 3 values"],
    ),
    "wrong type": ("attitude_control.kp=[1,x,3]", ["attitude_control.kp[1] must be a number"]),
    "wrong size": ("attitude_control.kp=[50,50]", ["attitude_control.kp needs 3 values"]),
    "not a bool": ("attitude_control.cooperative=2", ["attitude_control.cooperative", "true"]),
    "not finite": ("scenario.duration=.inf", ["scenario.duration must be finite"]),
    "bad yaml": ("attitude_control.kp=[1,2", ["--set attitude_control.kp: not valid YAML"]),
    "no value": ("attitude_control.kp", ["expected PATH=VALUE"]),
    "a value, not a section": ("simulator.accuracy.x=1", ["simulator.accuracy is a value"]),
    "a list, not an item": ("scenario.events.time=1", ["name an item by its index"]),
    "index out of range": (
        "scenario.criteria[99].threshold=1",
        ["scenario.criteria has", "so no [99]"],
    ),
    "a limit the others refuse": (
        "joint_trajectory.max_position=[1,1,-1]",
        ["joint_trajectory.min_position[2] = 0.0 must be below max_position[2] = -1.0"],
    ),
    "unknown criterion signal": (
        "scenario.criteria[0].signal=distanse_error",
        ["scenario.criteria[0].signal = 'distanse_error' is not a logged signal"],
    ),
}


@pytest.mark.parametrize("case", BAD_OVERRIDES)
def test_a_bad_override_is_refused_before_the_run(case, tmp_path):
    override, fragments = BAD_OVERRIDES[case]
    out = tmp_path / "out"
    run = _saros("run", "test6", "--set", override, "--out", out)
    _assert_one_line_error(run, *fragments)
    assert not out.exists()


def test_an_unknown_criterion_signal_in_a_file_is_refused_before_running(tmp_path):
    text = (SCENARIO_DIR / "test6.yaml").read_text()
    scenario = tmp_path / "typo.yaml"
    scenario.write_text(text.replace("signal: distance_error", "signal: distanse_error"))
    run = _saros("run", scenario, "--out", tmp_path / "out")
    _assert_one_line_error(run, "scenario.criteria[0].signal = 'distanse_error'")
    assert not (tmp_path / "out").exists()


def test_apply_overrides_returns_a_new_config_and_leaves_its_input():
    config = resolve_scenario("test6")
    before = copy.deepcopy(config)
    changed = apply_overrides(
        config,
        [
            "attitude_control={kp: [1, 2, 3], cooperative: true}",
            "scenario.criteria[0].threshold=2e-3",
            'scenario.name="1e3"',
        ],
    )
    assert config == before == resolve_scenario("test6")
    assert changed.attitude_control.kp == [1.0, 2.0, 3.0]
    assert changed.attitude_control.cooperative is True
    # A mapping sets the keys it names; the section's others are the scenario's.
    assert changed.attitude_control.kd == config.attitude_control.kd
    assert changed.scenario.criteria[0].threshold == 2e-3
    assert changed.scenario.name == "1e3"  # quoted: text, not a number
    assert apply_overrides(config, []) == config
    with pytest.raises(ConfigError, match="--set: scenario.name must be a string, got 1000.0"):
        apply_overrides(config, ["scenario.name=1e3"])
    assert isinstance(changed, SarosConfig)


# -- angles in degrees, Drake's config structs -----------------------------------


def _angle_paths():
    """Every angle field's path (list items as [0]) and its section."""
    for path, cls in sections():
        for name in sorted(angle_fields(cls)):
            yield f"{path}.{name}".replace("[i]", "[0]"), cls, name


def test_every_angle_field_reads_degrees_bit_for_bit(tmp_path):
    paths = list(_angle_paths())
    assert {path for path, _, _ in paths} >= {
        "initial_state.attitude",
        "initial_state.joint_positions",
        "target.attitude",
        "scenario.events[0].attitude_command",
        "joint_trajectory.min_position",
        "joint_trajectory.max_position",
        "attitude_control.integral_band",
        "hil.attitude_FW",
    }
    for path, _, _ in paths:
        # Within the joint limits and the other bounds whatever the field.
        degrees = [-10, -5, -15.5] if path.endswith("min_position") else [10, 5, 15.5]
        config = apply_overrides(resolve_scenario("test2"), [f"{path}={{deg: {degrees}}}"])
        node = config_data(config)
        for key in path.replace("[0]", ".0").split("."):
            node = node[int(key)] if key.isdigit() else node[key]
        assert [value.hex() for value in node] == [math.radians(d).hex() for d in degrees], path


def test_a_scenario_file_in_degrees_is_the_scenario_in_rad(tmp_path):
    text = (SCENARIO_DIR / "test6.yaml").read_text()
    assert "attitude_command: {deg: [10, -5, 15]}" in text
    in_rad = tmp_path / "rad.yaml"
    in_rad.write_text(
        text.replace(
            "{deg: [10, -5, 15]}", "[0.17453292519943295, -0.08726646259971647, 0.2617993877991494]"
        )
    )
    assert load_config(in_rad) == resolve_scenario("test6")


def test_show_prints_angles_in_degrees_where_they_read_back_exactly():
    text = _saros("show", "test6").stdout
    assert "  attitude: {deg: [10, -5, 15]}" in text  # initial_state
    assert "attitude_command: {deg: [10, -5, 15]}" in text
    assert "  min_position: {deg: [-180, -30, 0]}" in text
    # 0.0087 rad is no short number of degrees: it stays in rad.
    assert "  integral_band: [0.0087, 0.0087, 0.0087]" in text
    assert "0.17453292519943295" not in text


def test_show_prints_the_drake_sections_with_their_keys():
    data = yaml.safe_load(_saros("show", "test1").stdout)
    assert data["simulator"] == {
        "integration_scheme": "runge_kutta3",
        "max_step_size": 0.125,
        "accuracy": 3e-6,
        "use_error_control": True,
        "target_realtime_rate": 0.0,
    }
    assert data["plant"] == {"time_step": 0.0}


def test_the_simulator_section_is_what_the_simulator_gets():
    config = apply_overrides(
        SarosConfig(),
        [
            "simulator={integration_scheme: runge_kutta5, accuracy: 1e-5, max_step_size: 0.0625}",
            "simulator.target_realtime_rate=0.5",
        ],
    )
    diagram, saros = make_saros_diagram(config)
    simulator = make_simulator(diagram, saros)
    integrator = simulator.get_integrator()
    assert simulator_config(config).integration_scheme == "runge_kutta5"
    assert integrator.get_target_accuracy() == 1e-5
    assert integrator.get_maximum_step_size() == 0.0625
    assert simulator.get_target_realtime_rate() == 0.5
    # A run's --realtime-rate paces that run; 0 keeps the scenario's.
    assert simulator_config(config, 2.0).target_realtime_rate == 2.0
    assert simulator_config(config).target_realtime_rate == 0.5
    assert config.simulator.target_realtime_rate == 0.5  # a copy was changed
    fixed = apply_overrides(config, ["simulator.use_error_control=false"])
    assert make_simulator(*make_saros_diagram(fixed)).get_integrator().get_fixed_step_mode()
