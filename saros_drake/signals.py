"""Every signal of the SAROS diagram and of a run's log, declared once.

A :class:`Signal` gives a name its size, unit, frame, meaning, CSV columns,
the diagram port it is (if any) and the figures that draw it. From
:data:`SIGNALS` come the log's CSV columns (``outputs/log_files.py``), the
names a criterion or a study objective may judge (:data:`LOG_SIGNALS`), the
figures' inputs (``outputs/figures.py``), the port tables of
``saros_drake/diagram.py``'s docstring and the README's Signals table; the
tests check the diagram's exported ports and a run's log against it, both
ways. ``python -m saros_drake.signals readme`` prints the README's table,
``python -m saros_drake.signals ports`` the docstring's.

No pydrake here: the command line reads these names without building Drake.
"""

import sys
import textwrap
from dataclasses import dataclass

_XYZ = ("x", "y", "z")
_JOINTS = ("joint1", "joint2", "joint3")

#: The unit each CSV column name ends with (a unit not listed, such as "-",
#: adds nothing to the name).
COLUMN_SUFFIXES = {
    "s": "_s",
    "rad": "_rad",
    "rad/s": "_rad_per_s",
    "rad/s²": "_rad_per_s2",
    "m": "_m",
    "N": "_N",
    "N·m": "_Nm",
    "N·m·s": "_Nms",
    "kg·m²": "_kgm2",
}

#: Signal names a log once had and their name now (old -> new): the
#: triggers were logged as ``*_on`` while the diagram's inputs, which they
#: are, are ``*_enable``.
RENAMED_SIGNALS = {
    "satellite_control_on": "satellite_control_enable",
    "robot_on": "robot_enable",
}

#: The attitude error comparison of two runs (``figures.COMPARISON_FILE``),
#: drawn besides the figure kinds of ``figures.FIGURE_FILES``.
COMPARISON = "attitude_error_comparison"


@dataclass(frozen=True)
class Signal:
    #: Its name: the diagram's exported port, the log.npz key, what criteria name.
    name: str
    #: Components (1: a scalar, logged as an (N,) array); None: abstract.
    size: int | None
    #: The unit of every component, as printed ("-": none).
    unit: str
    #: The frame its components are expressed in (monogram notation), or None.
    frame: str | None
    #: What it is, one sentence for the tables.
    description: str
    #: Its log.csv columns, in order; empty: not logged.
    columns: tuple[str, ...] = ()
    #: "input" or "output" of ``add_saros`` / ``make_saros_diagram``; None:
    #: not a port (the log's time, the signals derived after the run).
    port: str | None = None
    #: The figure kinds (``figures.FIGURE_FILES``, or :data:`COMPARISON`) that read it.
    figures: tuple[str, ...] = ()

    @property
    def logged(self) -> bool:
        return bool(self.columns)


def _xyz(prefix: str, unit: str) -> tuple[str, ...]:
    return tuple(f"{prefix}_{axis}{COLUMN_SUFFIXES.get(unit, '')}" for axis in _XYZ)


def _joint(quantity: str, unit: str) -> tuple[str, ...]:
    return tuple(f"{joint}_{quantity}{COLUMN_SUFFIXES.get(unit, '')}" for joint in _JOINTS)


#: The plant's state names (MultibodyPlant.GetStateNames without prefixes).
STATE_NAMES = (
    *(f"satellite_{name}" for name in ("qw", "qx", "qy", "qz", "x", "y", "z")),
    *(f"{joint}_q" for joint in _JOINTS),
    *(f"satellite_{name}" for name in ("wx", "wy", "wz", "vx", "vy", "vz")),
    *(f"{joint}_w" for joint in _JOINTS),
)

_ATTITUDE_FIGURES = ("roll", "pitch", "yaw", COMPARISON)
_TORQUE_FIGURES = ("robot_torque_on_satellite", "robot_torque_on_satellite_3d")

# In log.csv's column order (the logged ones); the two ports that are not
# logged sit beside their neighbours.
_TABLE = (
    Signal("time", 1, "s", None, "simulated time", ("time_s",)),
    Signal("chaser_pose", None, "-", "W", "RigidTransform X_WS (abstract)", port="output"),
    Signal(
        "attitude_angles",
        3,
        "rad",
        None,
        "1-2-3 angles (roll, pitch, yaw) of R_WS",
        ("roll_rad", "pitch_rad", "yaw_rad"),
        "output",
        _ATTITUDE_FIGURES,
    ),
    Signal(
        "attitude_command",
        3,
        "rad",
        None,
        "commanded attitude, 1-2-3 angles of R_WC",
        ("roll_command_rad", "pitch_command_rad", "yaw_command_rad"),
        "input",
        _ATTITUDE_FIGURES,
    ),
    Signal(
        "attitude_feedforward_torque",
        3,
        "N·m",
        "S",
        "added to the PID torque before saturation; zero when unconnected",
        port="input",
    ),
    Signal(
        "satellite_angular_velocity",
        3,
        "rad/s",
        "S",
        "w_WS_S, the satellite's angular velocity",
        _xyz("w_WS_S", "rad/s"),
        "output",
    ),
    Signal(
        "actuator_torque",
        3,
        "N·m",
        "S",
        "attitude actuator torque",
        _xyz("actuator_torque", "N·m"),
        "output",
        ("actuator_torque",),
    ),
    Signal(
        "actuator_torque_W",
        3,
        "N·m",
        "W",
        "the same torque as applied, held in W between controller samples",
        _xyz("actuator_torque_W", "N·m"),
        "output",
    ),
    Signal(
        "satellite_angular_acceleration_W",
        3,
        "rad/s²",
        "W",
        "α_WS_W, the satellite's angular acceleration",
        _xyz("alpha_WS_W", "rad/s²"),
        "output",
    ),
    Signal(
        "robot_torque_on_satellite",
        3,
        "N·m",
        "S",
        "the arm's torque on the satellite about its CoM, through joint1",
        _xyz("robot_torque_on_satellite", "N·m"),
        "output",
        _TORQUE_FIGURES,
    ),
    Signal(
        "robot_force_on_satellite",
        3,
        "N",
        "S",
        "the arm's force on the satellite, through joint1",
        _xyz("robot_force_on_satellite", "N"),
        "output",
    ),
    Signal(
        "joint_positions",
        3,
        "rad",
        None,
        "measured θ",
        _joint("position", "rad"),
        "output",
        ("joint_positions",),
    ),
    Signal(
        "joint_velocities",
        3,
        "rad/s",
        None,
        "measured θ̇",
        _joint("velocity", "rad/s"),
        "output",
        ("joint_velocities",),
    ),
    Signal(
        "joint_accelerations",
        3,
        "rad/s²",
        None,
        "measured θ̈",
        _joint("acceleration", "rad/s²"),
        "output",
        ("joint_accelerations",),
    ),
    Signal(
        "desired_joint_positions",
        3,
        "rad",
        None,
        "the servo's reference θ_d: ruckig's plan at the current time",
        _joint("desired_position", "rad"),
        "output",
        ("joint_positions",),
    ),
    Signal(
        "desired_joint_velocities",
        3,
        "rad/s",
        None,
        "its θ̇_d",
        _joint("desired_velocity", "rad/s"),
        "output",
        ("joint_velocities",),
    ),
    Signal(
        "desired_joint_accelerations",
        3,
        "rad/s²",
        None,
        "its θ̈_d",
        _joint("desired_acceleration", "rad/s²"),
        "output",
        ("joint_accelerations",),
    ),
    Signal(
        "joint_torques",
        3,
        "N·m",
        None,
        "servo torque applied at the joints, along each joint's axis on its child link",
        _joint("torque", "N·m"),
        "output",
    ),
    Signal(
        "joint_feedforward_torques",
        3,
        "N·m",
        None,
        "the model's part of it, before the limit",
        _joint("feedforward_torque", "N·m"),
        "output",
    ),
    Signal(
        "compensation_torque_W",
        3,
        "N·m",
        "W",
        "cooperative control: the predicted arm reaction the actuator cancels this period",
        _xyz("compensation_torque_W", "N·m"),
        "output",
    ),
    Signal(
        "trajectory_time_scale",
        1,
        "-",
        None,
        "ruckig's limits scaled by s (v), s² (a), s³ (j) for the current move (1: as configured)",
        ("trajectory_time_scale",),
        "output",
    ),
    Signal(
        "end_effector_position_W",
        3,
        "m",
        "W",
        "p_WE, the end effector",
        _xyz("end_effector", "m"),
        "output",
    ),
    Signal(
        "target_position_W",
        3,
        "m",
        "W",
        "p_WT, the target point",
        _xyz("target", "m"),
        "input",
    ),
    Signal(
        "distance_error",
        1,
        "m",
        None,
        "|p_WE - p_WT|",
        ("distance_error_m",),
        "output",
        ("distance_error",),
    ),
    Signal(
        "reach_error",
        1,
        "m",
        None,
        "the end effector's distance to the workspace point closest to the target",
        ("reach_error_m",),
        figures=("distance_error",),
    ),
    Signal(
        "target_reachable",
        1,
        "-",
        None,
        "1 when the last target was reachable",
        ("target_reachable",),
        "output",
        ("distance_error",),
    ),
    Signal(
        "ensemble_com_W",
        3,
        "m",
        "W",
        "the ensemble's CoM",
        _xyz("ensemble_com", "m"),
        "output",
        ("ensemble_com_3d",),
    ),
    Signal(
        "ensemble_inertia_S",
        9,
        "kg·m²",
        "S",
        "the ensemble's inertia about its CoM, row-major",
        tuple(f"ensemble_inertia_{a}{b}_kgm2" for a in _XYZ for b in _XYZ),
        "output",
        ("ensemble_inertia",),
    ),
    Signal(
        "satellite_position_W",
        3,
        "m",
        "W",
        "p_WS, the satellite's CoM",
        _xyz("satellite", "m"),
        "output",
    ),
    Signal(
        "satellite_control_enable",
        1,
        "-",
        None,
        "> 0.5: attitude control (propulsion) on; logged as 0 or 1",
        ("satellite_control_enable",),
        "input",
        ("triggers",),
    ),
    Signal(
        "robot_enable",
        1,
        "-",
        None,
        "> 0.5: robot (trajectory generator) on; logged as 0 or 1",
        ("robot_enable",),
        "input",
        ("triggers",),
    ),
    Signal(
        "joint_velocity_limit_ratio",
        3,
        "-",
        None,
        "|θ̇|/v_max",
        _joint("velocity_limit_ratio", "-"),
    ),
    Signal(
        "joint_acceleration_limit_ratio",
        3,
        "-",
        None,
        "|θ̈|/a_max",
        _joint("acceleration_limit_ratio", "-"),
    ),
    Signal(
        "ruckig_velocity_limit_ratio",
        3,
        "-",
        None,
        "|θ̇_d|/v_max",
        _joint("ruckig_velocity_limit_ratio", "-"),
    ),
    Signal(
        "ruckig_acceleration_limit_ratio",
        3,
        "-",
        None,
        "|θ̈_d|/a_max",
        _joint("ruckig_acceleration_limit_ratio", "-"),
    ),
    Signal(
        "ruckig_jerk_limit_ratio",
        3,
        "-",
        None,
        "|Δθ̈_d/Δt|/j_max",
        _joint("ruckig_jerk_limit_ratio", "-"),
    ),
    Signal(
        "joint_position_error",
        3,
        "rad",
        None,
        "θ - θ_d",
        _joint("position_error", "rad"),
    ),
    Signal(
        "joint_velocity_error",
        3,
        "rad/s",
        None,
        "θ̇ - θ̇_d",
        _joint("velocity_error", "rad/s"),
    ),
    Signal(
        "angular_momentum_W",
        3,
        "N·m·s",
        "W",
        "h, the chaser's angular momentum about W's origin",
        _xyz("angular_momentum_W", "N·m·s"),
    ),
    Signal(
        "actuator_impulse_W",
        3,
        "N·m·s",
        "W",
        "∫τ_act,W dt",
        _xyz("actuator_impulse_W", "N·m·s"),
    ),
    Signal(
        "momentum_balance_residual",
        1,
        "-",
        None,
        "|h - h(0) - ∫τ dt|, relative to the momentum the bodies carry",
        ("momentum_balance_residual",),
    ),
    Signal(
        "com_drift",
        1,
        "m",
        None,
        "‖p_WCcm(t) - p_WCcm(0)‖, how far the ensemble's CoM moved",
        ("com_drift_m",),
    ),
    Signal(
        "robot_torque_consistency",
        3,
        "N·m",
        "S",
        "residual of the satellite's Euler equation about its CoM",
        _xyz("robot_torque_consistency", "N·m"),
    ),
    Signal(
        "plant_state",
        19,
        "SI",
        None,
        "the plant's state [q; v] in Drake's order: quaternion, m, rad; rad/s, m/s",
        tuple(f"state_{name}" for name in STATE_NAMES),
        "output",
    ),
)

#: Signal name -> :class:`Signal`.
SIGNALS: dict[str, Signal] = {signal.name: signal for signal in _TABLE}
#: Every signal of a run's log, in log.csv's order: the names criteria may use.
LOG_SIGNALS = tuple(name for name, signal in SIGNALS.items() if signal.logged)


def port_names(kind: str) -> tuple[str, ...]:
    """The registry's exported ``kind`` ("input" or "output") ports."""
    return tuple(name for name, signal in SIGNALS.items() if signal.port == kind)


def figure_inputs(kinds) -> dict[str, int]:
    """The logged signals the figures of ``kinds`` read: name -> size."""
    kinds = set(kinds)
    return {
        name: signal.size for name, signal in SIGNALS.items() if kinds.intersection(signal.figures)
    }


def compact_columns(columns) -> str:
    """The column names in short: ``joint1_x_rad, joint2_x_rad, joint3_x_rad``
    is ``joint{1,2,3}_x_rad``, ``a_x_N, a_y_N, a_z_N`` is ``a_{x,y,z}_N``;
    names that differ in more than one word are written in groups that do not."""
    groups = [[columns[0]]]
    for column in columns[1:]:
        if _one_word_apart([*groups[-1], column]):
            groups[-1].append(column)
        else:
            groups.append([column])
    return ", ".join(_braced(group) for group in groups)


def _split(columns) -> tuple[int, int, list[list[str]]]:
    """(words all names start with, words all end with, each name's words)."""
    words = [column.split("_") for column in columns]
    head = 0
    while all(len(w) > head + 1 and w[head] == words[0][head] for w in words):
        head += 1
    tail = 0
    while all(len(w) > head + tail + 1 and w[-1 - tail] == words[0][-1 - tail] for w in words):
        tail += 1
    return head, tail, words


def _one_word_apart(columns) -> bool:
    head, tail, words = _split(columns)
    return all(len(w) == head + tail + 1 for w in words)


def _braced(columns) -> str:
    if len(columns) == 1:
        return columns[0]
    head, tail, words = _split(columns)
    middles = [w[head] for w in words]
    stem = middles[0]  # a start the differing words share: joint{1,2,3}
    while not all(middle.startswith(stem) for middle in middles):
        stem = stem[:-1]
    if any(middle == stem for middle in middles):
        stem = ""
    prefix = "".join(f"{word}_" for word in words[0][:head])
    suffix = "".join(f"_{word}" for word in words[0][head + 1 :])
    varying = ",".join(middle[len(stem) :] for middle in middles)
    return f"{prefix}{stem}{{{varying}}}{suffix}"


def _meaning(signal: Signal) -> str:
    frame = f", in {signal.frame}" if signal.frame and signal.size else ""
    unit = "" if signal.unit == "-" else f" ({signal.unit}{frame})"
    return f"{signal.description}{unit}" if unit else signal.description


def port_table(kind: str) -> str:
    """The reStructuredText table of the ``kind`` ports, as diagram.py's
    docstring shows it."""
    name_width, size_width, text_width = 40, 4, 41
    rule = f"{'=' * name_width}  {'=' * size_width}  {'=' * text_width}"
    lines = [rule, f"{kind:<{name_width}}  {'size':<{size_width}}  meaning", rule]
    for name in port_names(kind):
        signal = SIGNALS[name]
        size = "-" if signal.size is None else str(signal.size)
        text = textwrap.wrap(_meaning(signal), 88 - name_width - size_width - 4)
        lines.append(f"{'``' + name + '``':<{name_width}}  {size:<{size_width}}  {text[0]}")
        lines += [f"{'':<{name_width + size_width + 4}}{more}" for more in text[1:]]
    lines.append(rule)
    return "\n".join(lines)


def readme_table() -> str:
    """The README's Signals table (Markdown)."""
    lines = [
        "| signal | size | unit | frame | port | log.csv columns | meaning |",
        "|---|---|---|---|---|---|---|",
    ]
    for signal in SIGNALS.values():
        columns = f"`{compact_columns(signal.columns)}`" if signal.columns else "not logged"
        size = "abstract" if signal.size is None else str(signal.size)
        description = signal.description.replace("|", "\\|")  # not a cell's end
        lines.append(
            f"| `{signal.name}` | {size} | {signal.unit} | {signal.frame or ''} | "
            f"{signal.port or ''} | {columns} | {description} |"
        )
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    what = sys.argv[1:] or ["readme"]
    if what == ["readme"]:
        sys.stdout.write(readme_table())
    elif what == ["ports"]:
        sys.stdout.write(f"{port_table('input')}\n\n{port_table('output')}\n")
    else:
        sys.exit("usage: python -m saros_drake.signals [readme|ports]")
