"""A run's log: the signals logged from the diagram, and those derived from
them after the run (the monitor's, the joints' limit ratios and tracking
errors, the reach error, the physics checks'). Which signals these are is
declared in saros_drake.signals."""

from typing import TYPE_CHECKING

import numpy as np

from saros_drake.config import SarosConfig
from saros_drake.kinematics import ArmGeometry, p_SA
from saros_drake.signals import LOG_SIGNALS, SIGNALS
from saros_drake.systems.monitors import RECORDED_SIGNALS

if TYPE_CHECKING:
    from saros_drake.scenarios.runner import ScenarioDiagram

#: Logged diagram outputs: every exported vector output.
LOGGED_OUTPUTS = tuple(name for name in LOG_SIGNALS if SIGNALS[name].port == "output")
#: The logger's column block with the monitor's inputs record (not a signal).
MONITOR_RECORD = "monitor inputs record"
#: The logged diagram inputs: what the sequencer plays into them, logged
#: from its output ports, which carry the same names.
SEQUENCER_OUTPUTS = tuple(name for name in LOG_SIGNALS if SIGNALS[name].port == "input")


#: ruckig's reference against its own limits: signal -> the limit's name.
RUCKIG_LIMIT_RATIOS = {
    "ruckig_velocity_limit_ratio": "velocity",
    "ruckig_acceleration_limit_ratio": "acceleration",
    "ruckig_jerk_limit_ratio": "jerk",
}
#: Signals computed from the others after the run.
DERIVED_SIGNALS = tuple(
    name for name in LOG_SIGNALS if SIGNALS[name].port is None and name != "time"
)
#: Scalar signals logged from ports, which a logger records as (N, 1).
_SCALAR_PORTS = tuple(
    name for name in (*LOGGED_OUTPUTS, *SEQUENCER_OUTPUTS) if SIGNALS[name].size == 1
)


def collect_log(scenario: "ScenarioDiagram", root_context) -> dict[str, np.ndarray]:
    data = scenario.logger.FindLog(root_context)
    samples = data.data().T
    log = {"time": data.sample_times().copy()}
    for name, rows in scenario.columns.items():
        if name != MONITOR_RECORD:
            log[name] = samples[:, rows].copy()
    monitor = scenario.saros.monitor
    records = samples[:, scenario.columns[MONITOR_RECORD]]
    derived = np.concatenate(
        [
            monitor.satellite_signals(records),
            monitor.derived_signals(
                records, monitor.mass_properties(monitor.GetMyContextFromRoot(root_context))
            ),
        ],
        axis=1,
    )
    start = 0
    for name, width in RECORDED_SIGNALS.items():
        log[name] = derived[:, start : start + width]
        start += width
    for scalar in _SCALAR_PORTS:
        log[scalar] = log[scalar][:, 0]
    return log


def add_joint_signals(log: dict[str, np.ndarray], config: SarosConfig) -> None:
    """Adds how much of its ruckig limit each joint used, the plant's
    (|θ̇|/v_max, |θ̈|/a_max) and ruckig's reference's (|θ̇_d|/v_max,
    |θ̈_d|/a_max, |Δθ̈_d/Δt|/j_max; 1.0 = at the limit), and the tracking
    errors θ - θ_d, θ̇ - θ̇_d."""
    limits = config.joint_trajectory
    v_max, a_max = np.asarray(limits.max_velocity), np.asarray(limits.max_acceleration)
    log["joint_velocity_limit_ratio"] = np.abs(log["joint_velocities"]) / v_max
    log["joint_acceleration_limit_ratio"] = np.abs(log["joint_accelerations"]) / a_max
    log["ruckig_velocity_limit_ratio"] = np.abs(log["desired_joint_velocities"]) / v_max
    log["ruckig_acceleration_limit_ratio"] = np.abs(log["desired_joint_accelerations"]) / a_max
    # θ̈_d is the plan at the sample's time (the generator's polynomial
    # between its samples): its difference over any log interval is the
    # plan's mean jerk there.
    jerk = np.zeros_like(log["desired_joint_accelerations"])
    jerk[1:] = np.diff(log["desired_joint_accelerations"], axis=0) / np.diff(log["time"])[:, None]
    log["ruckig_jerk_limit_ratio"] = np.abs(jerk) / np.asarray(limits.max_jerk)
    log["joint_position_error"] = log["joint_positions"] - log["desired_joint_positions"]
    log["joint_velocity_error"] = log["joint_velocities"] - log["desired_joint_velocities"]


def add_reach(log: dict[str, np.ndarray]) -> None:
    """Adds ``reach_error``: the end effector's distance to the workspace
    point closest to the target, at the current satellite pose (0 when it is
    where inverse kinematics sends it). For the whole log at once: the
    rotations of Eq. 2.29 and the radial projection onto the workspace shell
    of ``kinematics.closest_reachable_point``, row by row in numpy."""
    geometry = ArmGeometry()
    p_WS = log["satellite_position_W"]
    theta = log["attitude_angles"]
    c1, c2, c3 = np.cos(theta).T
    s1, s2, s3 = np.sin(theta).T
    # R_WS row by row, as kinematics.rotation_from_attitude_angles writes it.
    R_WS = np.stack(
        [
            np.stack([c3 * c2, -s3 * c2, s2], axis=-1),
            np.stack([s3 * c1 + c3 * s2 * s1, c3 * c1 - s3 * s2 * s1, -c2 * s1], axis=-1),
            np.stack([s3 * s1 - c3 * s2 * c1, c3 * s1 + s3 * s2 * c1, c2 * c1], axis=-1),
        ],
        axis=1,
    )
    p_AT = np.einsum("nji,nj->ni", R_WS, log["target_position_W"] - p_WS) - p_SA
    shoulder = np.array([0.0, 0.0, geometry.a1])
    d = p_AT - shoulder
    distance = np.linalg.norm(d, axis=1)
    clamped = np.clip(distance, geometry.inner_radius, geometry.outer_radius)
    scale = np.divide(clamped, distance, out=np.ones_like(distance), where=distance > 0.0)
    closest_A = shoulder + d * scale[:, None]
    at_shoulder = distance == 0.0  # no unique closest point: the one along +x
    closest_A[at_shoulder] = np.array([1.0, 0.0, 0.0]) * clamped[at_shoulder, None] + shoulder
    closest_W = p_WS + np.einsum("nij,nj->ni", R_WS, p_SA + closest_A)
    log["reach_error"] = np.linalg.norm(log["end_effector_position_W"] - closest_W, axis=1)
