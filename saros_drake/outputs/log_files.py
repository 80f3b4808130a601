"""A run's log as ``log.csv`` and ``log.npz``: the columns, documented here.

One CSV column per signal component, named with its unit; ``log.npz`` holds
the same signals as arrays under the signal names of ``ScenarioResult.log``
(``time`` (N,), scalars (N,), vectors (N, size)).

================================  ==================================================  =======
signal (npz key)                  CSV columns                                         unit
================================  ==================================================  =======
time                              time_s                                              s
attitude_angles                   roll_rad, pitch_rad, yaw_rad (1-2-3 of R_WS)        rad
attitude_command                  roll_command_rad, pitch_command_rad, ...            rad
satellite_angular_velocity        w_WS_S_{x,y,z}_rad_per_s                            rad/s
actuator_torque                   actuator_torque_{x,y,z}_Nm (in S)                   N·m
actuator_torque_W                 actuator_torque_W_{x,y,z}_Nm (as applied, in W)     N·m
satellite_angular_acceleration_W  alpha_WS_W_{x,y,z}_rad_per_s2                       rad/s²
robot_torque_on_satellite         robot_torque_on_satellite_{x,y,z}_Nm (S, about CoM) N·m
robot_force_on_satellite          robot_force_on_satellite_{x,y,z}_N (in S)           N
joint_positions                   joint{1,2,3}_position_rad                           rad
joint_velocities                  joint{1,2,3}_velocity_rad_per_s                     rad/s
joint_accelerations               joint{1,2,3}_acceleration_rad_per_s2                rad/s²
desired_joint_positions           joint{1,2,3}_desired_position_rad                   rad
desired_joint_velocities          joint{1,2,3}_desired_velocity_rad_per_s             rad/s
desired_joint_accelerations       joint{1,2,3}_desired_acceleration_rad_per_s2        rad/s²
joint_torques                     joint{1,2,3}_torque_Nm                              N·m
joint_feedforward_torques         joint{1,2,3}_feedforward_torque_Nm (model's part)   N·m
compensation_torque_W             compensation_torque_W_{x,y,z}_Nm (cooperative, W)   N·m
trajectory_time_scale             trajectory_time_scale (ruckig limits' retiming s)   -
end_effector_position_W           end_effector_{x,y,z}_m (in W)                       m
target_position_W                 target_{x,y,z}_m (in W)                             m
distance_error                    distance_error_m                                    m
reach_error                       reach_error_m (to the closest reachable point)      m
target_reachable                  target_reachable (1 = yes)                          -
ensemble_com_W                    ensemble_com_{x,y,z}_m (in W)                       m
ensemble_inertia_S                ensemble_inertia_{xx,xy,...,zz}_kgm2 (about CoM, S) kg·m²
satellite_position_W              satellite_{x,y,z}_m (CoM of the satellite, in W)    m
satellite_control_on              satellite_control_on (propulsion trigger, 0/1)      -
robot_on                          robot_on (robot trigger, 0/1)                       -
joint_velocity_limit_ratio        joint{1,2,3}_velocity_limit_ratio (|θ̇|/v_max)       -
joint_acceleration_limit_ratio    joint{1,2,3}_acceleration_limit_ratio (|θ̈|/a_max)   -
ruckig_velocity_limit_ratio       joint{1,2,3}_ruckig_velocity_limit_ratio            -
                                  (|θ̇_d|/v_max)
ruckig_acceleration_limit_ratio   joint{1,2,3}_ruckig_acceleration_limit_ratio        -
                                  (|θ̈_d|/a_max)
ruckig_jerk_limit_ratio           joint{1,2,3}_ruckig_jerk_limit_ratio                -
                                  (|Δθ̈_d/Δt|/j_max)
joint_position_error              joint{1,2,3}_position_error_rad (θ - θ_d)           rad
joint_velocity_error              joint{1,2,3}_velocity_error_rad_per_s (θ̇ - θ̇_d)     rad/s
angular_momentum_W                angular_momentum_W_{x,y,z}_Nms (the chaser's h      N·m·s
                                  about W's origin, in W)
actuator_impulse_W                actuator_impulse_W_{x,y,z}_Nms (∫τ_act,W dt)        N·m·s
momentum_balance_residual         momentum_balance_residual (|h - h(0) - ∫τ dt|,      -
                                  relative to the momentum the bodies carry)
com_drift                         com_drift_m (‖p_WCcm(t) - p_WCcm(0)‖)               m
robot_torque_consistency          robot_torque_consistency_{x,y,z}_Nm (residual of    N·m
                                  the satellite's Euler equation about its CoM, in S)
plant_state                       state_satellite_{qw,qx,qy,qz,x,y,z}, state_joint    Drake
                                  {1,2,3}_q, state_satellite_{wx,...,vz},             units
                                  state_joint{1,2,3}_w (the plant's [q; v])
================================  ==================================================  =======
"""

import csv
from pathlib import Path

import numpy as np

_XYZ = ("x", "y", "z")
_JOINTS = ("joint1", "joint2", "joint3")


def _joint(quantity: str, unit: str) -> list[str]:
    return [f"{joint}_{quantity}_{unit}" for joint in _JOINTS]


def _xyz(prefix: str, unit: str) -> list[str]:
    return [f"{prefix}_{axis}_{unit}" for axis in _XYZ]


#: The plant's state names (MultibodyPlant.GetStateNames without prefixes).
STATE_NAMES = (
    [f"satellite_{name}" for name in ("qw", "qx", "qy", "qz", "x", "y", "z")]
    + [f"{joint}_q" for joint in _JOINTS]
    + [f"satellite_{name}" for name in ("wx", "wy", "wz", "vx", "vy", "vz")]
    + [f"{joint}_w" for joint in _JOINTS]
)

#: Signal name -> its CSV column names, in the order written.
LOG_COLUMNS: dict[str, list[str]] = {
    "time": ["time_s"],
    "attitude_angles": ["roll_rad", "pitch_rad", "yaw_rad"],
    "attitude_command": ["roll_command_rad", "pitch_command_rad", "yaw_command_rad"],
    "satellite_angular_velocity": _xyz("w_WS_S", "rad_per_s"),
    "actuator_torque": _xyz("actuator_torque", "Nm"),
    "actuator_torque_W": _xyz("actuator_torque_W", "Nm"),
    "satellite_angular_acceleration_W": _xyz("alpha_WS_W", "rad_per_s2"),
    "robot_torque_on_satellite": _xyz("robot_torque_on_satellite", "Nm"),
    "robot_force_on_satellite": _xyz("robot_force_on_satellite", "N"),
    "joint_positions": _joint("position", "rad"),
    "joint_velocities": _joint("velocity", "rad_per_s"),
    "joint_accelerations": _joint("acceleration", "rad_per_s2"),
    "desired_joint_positions": _joint("desired_position", "rad"),
    "desired_joint_velocities": _joint("desired_velocity", "rad_per_s"),
    "desired_joint_accelerations": _joint("desired_acceleration", "rad_per_s2"),
    "joint_torques": _joint("torque", "Nm"),
    "joint_feedforward_torques": _joint("feedforward_torque", "Nm"),
    "compensation_torque_W": _xyz("compensation_torque_W", "Nm"),
    "trajectory_time_scale": ["trajectory_time_scale"],
    "end_effector_position_W": _xyz("end_effector", "m"),
    "target_position_W": _xyz("target", "m"),
    "distance_error": ["distance_error_m"],
    "reach_error": ["reach_error_m"],
    "target_reachable": ["target_reachable"],
    "ensemble_com_W": _xyz("ensemble_com", "m"),
    "ensemble_inertia_S": [f"ensemble_inertia_{a}{b}_kgm2" for a in _XYZ for b in _XYZ],
    "satellite_position_W": _xyz("satellite", "m"),
    "satellite_control_on": ["satellite_control_on"],
    "robot_on": ["robot_on"],
    "joint_velocity_limit_ratio": _joint("velocity_limit", "ratio"),
    "joint_acceleration_limit_ratio": _joint("acceleration_limit", "ratio"),
    "ruckig_velocity_limit_ratio": _joint("ruckig_velocity_limit", "ratio"),
    "ruckig_acceleration_limit_ratio": _joint("ruckig_acceleration_limit", "ratio"),
    "ruckig_jerk_limit_ratio": _joint("ruckig_jerk_limit", "ratio"),
    "joint_position_error": _joint("position_error", "rad"),
    "joint_velocity_error": _joint("velocity_error", "rad_per_s"),
    "angular_momentum_W": _xyz("angular_momentum_W", "Nms"),
    "actuator_impulse_W": _xyz("actuator_impulse_W", "Nms"),
    "momentum_balance_residual": ["momentum_balance_residual"],
    "com_drift": ["com_drift_m"],
    "robot_torque_consistency": _xyz("robot_torque_consistency", "Nm"),
    "plant_state": [f"state_{name}" for name in STATE_NAMES],
}


def log_table(log: dict[str, np.ndarray]) -> tuple[list[str], np.ndarray]:
    """The CSV header and an (N, columns) table of ``log``.

    Raises:
        ValueError: naming a signal that is missing or has the wrong width.
    """
    header, blocks = [], []
    samples = len(log["time"])
    for signal, columns in LOG_COLUMNS.items():
        if signal not in log:
            raise ValueError(f"log has no signal {signal!r}")
        block = np.asarray(log[signal], dtype=float).reshape(samples, -1)
        if block.shape[1] != len(columns):
            raise ValueError(
                f"log signal {signal!r} has {block.shape[1]} components, "
                f"the CSV documents {len(columns)}"
            )
        header += columns
        blocks.append(block)
    return header, np.hstack(blocks)


def write_log(log: dict[str, np.ndarray], out_dir: Path) -> tuple[Path, Path]:
    """Writes ``log.csv`` and ``log.npz`` into ``out_dir``; returns both paths."""
    out_dir = Path(out_dir)
    header, table = log_table(log)
    csv_path = out_dir / "log.csv"
    with csv_path.open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(header)
        # repr-exact floats: the CSV reads back to the same numbers.
        writer.writerows([repr(float(x)) for x in row] for row in table)
    npz_path = out_dir / "log.npz"
    np.savez_compressed(npz_path, **{signal: np.asarray(log[signal]) for signal in LOG_COLUMNS})
    return csv_path, npz_path


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """Reads a ``log.csv`` back into column name -> (N,) array."""
    with Path(path).open(newline="") as stream:
        reader = csv.reader(stream)
        header = next(reader)
        rows = np.array([[float(x) for x in row] for row in reader])
    return {name: rows[:, index] for index, name in enumerate(header)}
