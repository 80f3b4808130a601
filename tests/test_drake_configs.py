"""Drake's config structs as the scenario holds them: the whole
MultibodyPlantConfig builds the plant (AddMultibodyPlant), the
VisualizationConfig draws a run given a Meshcat (ApplyVisualizationConfig)
and nothing else; and the run folders' names, from a module without pydrake."""

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams
from pydrake.multibody.plant import (
    AddMultibodyPlantSceneGraph,
    DiscreteContactApproximation,
    MultibodyPlantConfig,
)
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

import saros_drake.diagram
from saros_drake.config import (
    ConfigError,
    SarosConfig,
    apply_overrides,
    load_config,
)
from saros_drake.diagram import add_saros, make_saros_diagram
from saros_drake.outputs.replay import make_replay_diagram
from saros_drake.outputs.run_files import RunDirError, create_run_dir
from saros_drake.run_dirs import new_run_dir
from saros_drake.scenarios import resolve_scenario, run_scenario
from saros_drake.schema import scenario_template
from saros_drake.visualization import start_meshcat

#: The cooperative reach: the robot starts at 2 s, so 8 s holds a move.
MOVING = "test6_cooperative"
SHORT = 8.0


@pytest.fixture(scope="module")
def meshcat():
    return start_meshcat()


def _log_bytes(result) -> dict[str, bytes]:
    return {name: np.asarray(values, float).tobytes() for name, values in result.log.items()}


def _time_step_only(plant_config, builder):
    """How the plant was built before: from ``time_step`` alone."""
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=plant_config.time_step)
    plant.set_name("plant")
    return plant, scene_graph


def _is_discrete(plant) -> bool:
    """Whether the (finalized) plant's state is discrete, as its context says."""
    context = plant.CreateDefaultContext()
    return context.num_continuous_states() == 0 and context.num_discrete_state_groups() == 1


def _with_time_step(time_step: float) -> SarosConfig:
    return apply_overrides(resolve_scenario(MOVING), [f"plant.time_step={time_step}"])


# -- the plant ---------------------------------------------------------------


@pytest.mark.parametrize("time_step", [0.0, 1e-3])
def test_the_plant_is_the_one_its_config_describes(time_step):
    saros = add_saros(DiagramBuilder(), _with_time_step(time_step))
    assert saros.plant.time_step() == time_step
    assert _is_discrete(saros.plant) == (time_step > 0.0)
    assert saros.plant.get_name() == "plant"


def test_fields_that_are_not_keys_reach_the_plant_too():
    """The whole struct is applied, not only its time_step: a config built
    in code may set Drake's other fields (the default approximation is
    lagged on both Drakes)."""
    config = SarosConfig(
        plant=MultibodyPlantConfig(time_step=1e-3, discrete_contact_approximation="sap")
    )
    saros = add_saros(DiagramBuilder(), config)
    assert saros.plant.get_discrete_contact_approximation() == DiscreteContactApproximation.kSap
    default = add_saros(DiagramBuilder(), _with_time_step(1e-3))
    assert default.plant.get_discrete_contact_approximation() != DiscreteContactApproximation.kSap


@pytest.mark.parametrize("time_step", [0.0, 1e-3])
def test_a_run_logs_the_same_bits_as_with_the_plant_built_from_time_step_alone(
    time_step, monkeypatch
):
    config = _with_time_step(time_step)
    now = _log_bytes(run_scenario(config, duration=SHORT))
    monkeypatch.setattr(saros_drake.diagram, "AddMultibodyPlant", _time_step_only)
    before = _log_bytes(run_scenario(config, duration=SHORT))
    assert now == before
    # The comparison can fail: a continuous and a discrete plant differ.
    other = _log_bytes(run_scenario(_with_time_step(1e-3 - time_step), duration=SHORT))
    assert other["plant_state"] != now["plant_state"]


def test_the_replay_builds_its_plant_from_the_config_too(meshcat):
    assert not _is_discrete(make_replay_diagram(_with_time_step(0.0), meshcat).plant)
    replay = make_replay_diagram(_with_time_step(1e-3), meshcat)
    assert replay.plant.time_step() == 1e-3 and _is_discrete(replay.plant)


def test_the_hil_diagram_builds_its_plant_from_the_config_too():
    from saros_drake.hil.diagram import HilLink, make_hil_diagram
    from saros_drake.hil.publisher import LinkFlags
    from saros_drake.hil.sockets import UdpReceiver, UdpSender

    sender = UdpSender(("127.0.0.1", 9))
    link = HilLink(sender, UdpReceiver(sock=sender.socket), LinkFlags(), peer=sender.address)
    try:
        _, hil = make_hil_diagram(_with_time_step(1e-3), link)
    finally:
        link.close()
    assert hil.plant.time_step() == 1e-3 and _is_discrete(hil.plant)


# -- the live view -----------------------------------------------------------


def _kinds(diagram) -> dict[str, str]:
    """System name -> its class's name, for every system of ``diagram``."""
    return {system.get_name(): type(system).__name__ for system in diagram.GetSystems()}


def _publishes_in_one_second(config: SarosConfig, meshcat) -> int:
    """How many publish events a second of ``config``'s diagram holds (the
    arm at rest, the attitude held)."""
    diagram, saros = make_saros_diagram(config, meshcat)
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    inputs = {
        "attitude_command": np.zeros(3),
        "target_position_W": saros.handle_position_W,
        "satellite_control_enable": [1.0],
        "robot_enable": [0.0],
    }
    for name, value in inputs.items():
        diagram.GetInputPort(name).FixValue(context, value)
    simulator.AdvanceTo(1.0)
    return simulator.get_num_publishes()


def test_without_a_meshcat_there_is_no_visualizer():
    kinds = _kinds(make_saros_diagram(SarosConfig())[0])
    assert [name for name in kinds if "visualizer" in name or "lcm" in name.lower()] == []
    assert "MeshcatVisualizer" not in kinds.values()
    assert _publishes_in_one_second(SarosConfig(), None) == 0


def test_with_a_meshcat_the_visualization_config_draws_into_it(meshcat):
    diagram, saros = make_saros_diagram(SarosConfig(), meshcat)
    kinds = _kinds(diagram)
    assert kinds["meshcat_visualizer(illustration)"] == "MeshcatVisualizer"
    assert "meshcat_visualizer(inertia)" in kinds  # publish_inertia: true
    # At t = 0 and every 1/32 s after it.
    assert _publishes_in_one_second(SarosConfig(), meshcat) == 33
    # The models have no collision geometry: no proximity or contact view;
    # the LCM bus is null: no LCM publishers (Meldis) either.
    assert not any("proximity" in name or "contact" in name for name in kinds)
    assert not {"DrakeVisualizer", "LcmPublisherSystem"} & set(kinds.values())
    # Drake 1.58's mouse spring is off: the plant's spatial force input stays free.
    assert "meshcat_mouse_spring" not in kinds
    plant_input = saros.plant.get_applied_spatial_force_input_port()
    assert not plant_input.HasValue(
        saros.plant.GetMyContextFromRoot(diagram.CreateDefaultContext())
    )


def test_the_visualization_keys_reach_drake(meshcat):
    config = apply_overrides(
        SarosConfig(),
        ["visualization.publish_period=0.0625", "visualization.publish_inertia=false"],
    )
    kinds = _kinds(make_saros_diagram(config, meshcat)[0])
    assert "meshcat_visualizer(illustration)" in kinds
    assert "meshcat_visualizer(inertia)" not in kinds
    assert _publishes_in_one_second(config, meshcat) == 17


def _meshcat_visualizer_only(config, builder, *, lcm_buses, plant, scene_graph, meshcat):
    """How a Meshcat was drawn into before: one MeshcatVisualizer at 32 Hz."""
    MeshcatVisualizer.AddToBuilder(
        builder, scene_graph, meshcat, MeshcatVisualizerParams(publish_period=1.0 / 32.0)
    )


def test_a_live_run_logs_the_same_bits_as_with_the_meshcat_visualizer_before(meshcat, monkeypatch):
    config = resolve_scenario(MOVING)
    now = _log_bytes(run_scenario(config, duration=SHORT, meshcat=meshcat))
    monkeypatch.setattr(saros_drake.diagram, "ApplyVisualizationConfig", _meshcat_visualizer_only)
    before = _log_bytes(run_scenario(config, duration=SHORT, meshcat=meshcat))
    assert now == before


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("0", "visualization.publish_period must be > 0 s, got 0.0"),
        ("-1.0", "visualization.publish_period must be > 0 s, got -1.0"),
        ("1e-7", "visualization.publish_period = 1e-07 s is below 1e-05 s"),
        (".nan", "visualization.publish_period must be finite, got nan"),
        ("fast", "visualization.publish_period must be a number, got 'fast'"),
    ],
)
def test_a_bad_publish_period_is_one_line_naming_the_field(text, message, tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(f"visualization:\n  publish_period: {text}\n")
    with pytest.raises(ConfigError) as refused:
        load_config(path)
    assert "\n" not in str(refused.value)
    assert str(refused.value).startswith(f"{path}: {message}")
    with pytest.raises(ConfigError, match=re.escape("visualization.publish_period")):
        apply_overrides(SarosConfig(), [f"visualization.publish_period={text}"])


def test_drakes_other_visualization_fields_are_not_keys(tmp_path):
    path = tmp_path / "lcm.yaml"
    path.write_text("visualization:\n  lcm_bus: other\n")
    with pytest.raises(ConfigError, match="visualization.lcm_bus is a field of Drake's"):
        load_config(path)


def test_saros_show_prints_the_visualization_section_with_its_comments():
    lines = scenario_template(resolve_scenario("test1"), "test1").splitlines()
    start = lines.index("visualization:")
    assert lines[start - 1].startswith("# The live view (Drake's VisualizationConfig")
    section = lines[start + 1 : lines.index("", start)]
    keys = [line.split(":")[0].strip() for line in section if not line.lstrip().startswith("#")]
    assert keys == [
        "publish_period",
        "publish_illustration",
        "publish_inertia",
        "delete_on_initialization_event",
        "enable_alpha_sliders",
    ]
    assert "  publish_period: 0.03125" in section
    # A section after it has its own summary, not the comment of the one before.
    after = lines.index("attitude_control:")
    assert lines[after - 1] == "# The satellite's attitude PID (Eq. 2.27) and its actuators."


# -- run folders ---------------------------------------------------------------


def test_run_folders_are_named_by_one_module_that_needs_no_pydrake(tmp_path):
    """The EPOS host has no pydrake: the module, and the emulator's command
    line that uses it, import with pydrake made unimportable."""
    code = (
        "import sys\n"
        "class Blocked:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'pydrake' or name.startswith('pydrake.'):\n"
        "            raise ImportError('pydrake is blocked')\n"
        "sys.meta_path.insert(0, Blocked())\n"
        "from pathlib import Path\n"
        "import saros_drake.hil.epos_mock.cli\n"
        "from saros_drake.run_dirs import new_run_dir\n"
        "print(new_run_dir('x', Path(sys.argv[1])).name)\n"
        "print(new_run_dir('x', Path(sys.argv[1])).name)\n"
        "assert not [m for m in sys.modules if m.startswith('pydrake')]\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path / "runs")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr
    first, second = done.stdout.split()
    assert re.fullmatch(r"x-\d{8}-\d{6}", first)
    # The same second (almost always) gets a suffix; a new second a new stamp.
    assert second == f"{first}-2" or re.fullmatch(r"x-\d{8}-\d{6}", second) and second > first
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == sorted([first, second])


def test_saros_runs_folder_comes_from_the_same_helper(tmp_path):
    made = create_run_dir(None, "test1", root=tmp_path)
    assert made.parent == tmp_path and re.fullmatch(r"test1-\d{8}-\d{6}(-\d+)?", made.name)
    again = new_run_dir("test1", tmp_path)
    assert again != made and again.name.startswith(made.name[: len("test1-YYYYmmdd")])


def test_a_root_that_cannot_hold_folders_is_one_line_naming_it(tmp_path):
    (tmp_path / "file").write_text("not a folder\n")
    root = tmp_path / "file" / "runs"
    with pytest.raises(RunDirError) as refused:
        create_run_dir(None, "test1", root=root)
    assert str(refused.value).startswith(f"cannot create '{root / 'test1-'}")
    assert str(refused.value).endswith("(Not a directory)")
    with pytest.raises(OSError):
        new_run_dir("epos-mock", Path(root))
