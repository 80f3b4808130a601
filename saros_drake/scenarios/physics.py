"""The checks every run makes of its own physics, recomputed from its log
with a plant of the chaser of their own."""

import functools

import numpy as np

from saros_drake.model import make_chaser_plant

#: The checks every run makes of its own physics (see :func:`physics_checks`).
PHYSICS_CHECKS = ("momentum_balance_residual", "com_drift", "robot_torque_consistency")
#: Below this momentum (N·m·s: the bare satellite turning at 3 mrad/s) a run
#: hardly moves, and the momentum balance is judged as an absolute residual
#: in units of it: test3 holds still with 7e-6 N·m·s of integration noise in
#: its bodies, of which 8e-9 N·m·s is unbalanced.
MOMENTUM_FLOOR = 1.0


@functools.cache
def _chaser_plant():
    """A plant of the chaser alone, independent of the run's (the target is
    welded to W and holds no momentum); built once, it has no state."""
    return make_chaser_plant()


def held_torque_integral(times: np.ndarray, torque: np.ndarray) -> np.ndarray:
    """∫_0^t τ dt (N·m·s) at each of ``times`` (s, in order, the first at 0)
    of a torque held between samples, where row j of ``torque`` is the torque
    applied from ``times[j-1]`` to ``times[j]``; row 0 weighs nothing.

    That is what every sample of the attitude torque holds, also one at
    exactly a controller tick t_k: it shows the torque of [t_k - T, t_k),
    not the one the tick computes, because Drake's Simulator dispatches the
    publish events of t_k at the end of the step that reaches t_k and the
    discrete updates of t_k at the start of the next step. Measured: with a
    log at T/2 the sample at t_k equals the one at t_k - T/2, and the sample
    at t = 0 holds the initial zero although the control is on from t = 0.
    """
    impulse = np.zeros(np.shape(torque))
    impulse[1:] = np.cumsum(torque[1:] * np.diff(times)[:, None], axis=0)
    return impulse


def applied_torque_record(log: dict[str, np.ndarray], ticks) -> tuple[np.ndarray, np.ndarray]:
    """Every sample of the applied attitude torque, in time order: the
    controller ticks (``ticks``, a VectorLog) and the log's own samples
    (which add the hold from the last tick to the end of the run)."""
    times = np.concatenate([ticks.sample_times(), log["time"]])
    order = np.argsort(times, kind="stable")
    return times[order], np.concatenate([ticks.data().T, log["actuator_torque_W"]])[order]


def physics_checks(
    log: dict[str, np.ndarray],
    torque_times: np.ndarray,
    torque_W: np.ndarray,
    *,
    M_BBo_B: list | None = None,
) -> dict[str, np.ndarray]:
    """What a run's log says of its own physics, recomputed with an
    independent plant of the chaser from the logged ``plant_state``.

    Args:
        log: a run's log (``time``, ``plant_state``, ``ensemble_com_W``,
            ``satellite_angular_velocity``, ``satellite_angular_acceleration_W``,
            ``actuator_torque_W``, ``robot_torque_on_satellite``).
        torque_times, torque_W: the attitude torque as applied, in W, held
            between samples as :func:`held_torque_integral` takes it; its
            times must include every log time and every controller tick.
        M_BBo_B: the spatial inertias of the run's bodies (satellite, link0,
            link1, link2; ``Saros.mass_properties``), when they are not the
            model's defaults (a study's dispersions).

    Returns:
        ``angular_momentum_W``: h, the chaser's angular momentum about W's
        origin, in W (N·m·s); ``actuator_impulse_W``: ∫_0^t τ_act,W dt
        (N·m·s); and the checks of :data:`PHYSICS_CHECKS`:

        - ``momentum_balance_residual``: |h - h(0) - ∫τ_act,W dt| relative to
          the momentum the satellite and the arm carry, max over the run of
          |h_S| + |h - h_S| (h_S the satellite body's, about the same point;
          this is |h| when they turn together and twice |h_S| in the phantom
          limb test, where h stays 0), or :data:`MOMENTUM_FLOOR` if larger.
          The attitude torque is the only external load: dh/dt = τ_act,W.
        - ``com_drift``: ‖p_WCcm(t) - p_WCcm(0)‖ (m).
        - ``robot_torque_consistency``: the satellite's Euler equation about
          its CoM, I_S α_S + ω_S × I_S ω_S - τ_act,S - τ_robot,S (N·m, in S).
    """
    plant, chaser = _chaser_plant()
    satellite = chaser.satellite
    context = plant.CreateDefaultContext()
    if M_BBo_B is not None:
        for body, M in zip(chaser.bodies, M_BBo_B, strict=True):
            body.SetSpatialInertiaInBodyFrame(context, M)
    states = log["plant_state"]
    count = len(states)
    h_W, R_WS = np.empty((count, 3)), np.empty((count, 3, 3))
    for k, state in enumerate(states):
        plant.SetPositionsAndVelocities(context, state)
        h_W[k] = plant.CalcSpatialMomentumInWorldAboutPoint(
            context, [chaser.model_instance], np.zeros(3)
        ).rotational()
        R_WS[k] = plant.EvalBodyPoseInWorld(context, satellite).rotation().matrix()

    M_SSo_S = satellite.CalcSpatialInertiaInBodyFrame(context)
    p_SoScm_S = M_SSo_S.get_com()
    I_SScm_S = M_SSo_S.Shift(p_SoScm_S).CalcRotationalInertia().CopyToFullMatrix3()
    q_start = satellite.floating_positions_start() + 4  # after [qw qx qy qz]
    v_start = plant.num_positions() + satellite.floating_velocities_start_in_v()
    p_WSo = states[:, q_start : q_start + 3]
    w_WS_W, v_WSo_W = states[:, v_start : v_start + 3], states[:, v_start + 3 : v_start + 6]
    p_SoScm_W = R_WS @ p_SoScm_S
    h_S_W = (R_WS @ I_SScm_S @ R_WS.transpose(0, 2, 1) @ w_WS_W[:, :, None])[:, :, 0]
    h_S_W += M_SSo_S.get_mass() * np.cross(p_WSo + p_SoScm_W, v_WSo_W + np.cross(w_WS_W, p_SoScm_W))
    carried = np.linalg.norm(h_S_W, axis=1) + np.linalg.norm(h_W - h_S_W, axis=1)
    scale = max(float(carried.max(initial=0.0)), MOMENTUM_FLOOR)

    impulse_W = held_torque_integral(torque_times, torque_W)
    impulse_W = impulse_W[np.searchsorted(torque_times, log["time"])]
    residual = np.linalg.norm(h_W - h_W[0] - impulse_W, axis=1) / scale

    com = log["ensemble_com_W"]
    # α, the arm's load and τ_act,W of one sample come from the same context
    # (before a tick's update). The logged actuator_torque is not τ_act,S
    # there: it is τ_act,W in S at the tick, and the satellite has turned
    # since (3.4e-3 N·m apart in Simulation 5).
    R_SW = R_WS.transpose(0, 2, 1)
    alpha_WS_S = (R_SW @ log["satellite_angular_acceleration_W"][:, :, None])[:, :, 0]
    tau_act_S = (R_SW @ log["actuator_torque_W"][:, :, None])[:, :, 0]
    w_WS_S = log["satellite_angular_velocity"]
    euler = (
        alpha_WS_S @ I_SScm_S.T
        + np.cross(w_WS_S, w_WS_S @ I_SScm_S.T)
        - tau_act_S
        - log["robot_torque_on_satellite"]
    )
    return {
        "angular_momentum_W": h_W,
        "actuator_impulse_W": impulse_W,
        "momentum_balance_residual": residual,
        "com_drift": np.linalg.norm(com - com[0], axis=1),
        "robot_torque_consistency": euler,
    }
