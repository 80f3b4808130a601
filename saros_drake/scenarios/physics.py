"""The checks every run makes of its own physics, recomputed from its log
with a model of the chaser of their own."""

import functools

import numpy as np

from saros_drake.chain import JointChain
from saros_drake.model import make_chaser_plant

#: The checks every run makes of its own physics (see :func:`physics_checks`).
PHYSICS_CHECKS = ("momentum_balance_residual", "com_drift", "robot_torque_consistency")
#: Below this momentum (N·m·s: the bare satellite turning at 3 mrad/s) a run
#: hardly moves, and the momentum balance is judged as an absolute residual
#: in units of it: test3 holds still with 7e-6 N·m·s of integration noise in
#: its bodies, of which 8e-9 N·m·s is unbalanced.
MOMENTUM_FLOOR = 1.0


@functools.cache
def _chaser_model():
    """A plant of the chaser alone, independent of the run's (the target is
    welded to W and holds no momentum), its handles and its chain; built
    once, none has state."""
    plant, chaser = make_chaser_plant()
    return plant, chaser, JointChain(plant, chaser)


def build_model() -> None:
    """Builds the checks' model of the chaser now, once per process. The
    runner calls it when it builds a scenario's diagram, so that parsing
    the model (≈ 0.08 s here, 11 % of the instructions of a process's first
    Test 6 run) is counted with the build, not in that run's wall time."""
    _chaser_model()


def _spatial_inertias(M_BBo_B: list | None) -> list:
    """The bodies' spatial inertias: ``M_BBo_B``, or by default the model's."""
    if M_BBo_B is None:
        _, chaser, _ = _chaser_model()
        return [body.default_spatial_inertia() for body in chaser.bodies]
    return M_BBo_B


def angular_momenta(states: np.ndarray, M_BBo_B: list | None = None) -> np.ndarray:
    """Each body's angular momentum about W's origin, in W (N·m·s; N ×
    bodies × 3, in ``chaser.bodies`` order, the satellite first), at each
    row of ``states`` (the plant's state [q; v]), from the chaser model's
    own frames and the bodies' spatial inertias ``M_BBo_B`` (about Bo, in B;
    by default the model's):

        h_B = R_WB I_Bcm R_WBᵀ w_WB + m_B p_WBcm × v_WBcm.

    Vectorised over the rows (saros_drake.chain): the plant's own spatial
    momentum, a pydrake call per row, cost 1.5-2 % of Simulation 5's run."""
    _, _, chain = _chaser_model()
    X_WB = chain.body_poses(states[:, chain.position_rows])
    return _body_momenta(chain, X_WB, states, _spatial_inertias(M_BBo_B))


def _body_momenta(chain: JointChain, X_WB: np.ndarray, states: np.ndarray, M_BBo_B: list):
    """:func:`angular_momenta` from the bodies' poses ``X_WB`` of ``states``
    (``chain.body_poses``), which the caller may need too."""
    masses = np.array([M.get_mass() for M in M_BBo_B])
    p_BoBcm_B = np.array([M.get_com() for M in M_BBo_B])
    I_BBcm_B = np.array(
        [M.Shift(M.get_com()).CalcRotationalInertia().CopyToFullMatrix3() for M in M_BBo_B]
    )
    w_WB_W, v_WBo_W = chain.body_velocities(X_WB, states[:, chain.velocity_rows])
    R_WB = X_WB[..., :3]
    p_BoBcm_W = (R_WB @ p_BoBcm_B[:, :, None])[..., 0]
    v_WBcm_W = v_WBo_W + np.cross(w_WB_W, p_BoBcm_W)
    I_BBcm_W = R_WB @ I_BBcm_B @ R_WB.transpose(0, 1, 3, 2)
    return (I_BBcm_W @ w_WB_W[..., None])[..., 0] + masses[:, None] * np.cross(
        X_WB[..., 3] + p_BoBcm_W, v_WBcm_W
    )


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
    """What a run's log says of its own physics, recomputed with a model of
    the chaser of its own (:func:`angular_momenta`) from the logged
    ``plant_state``.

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
    _, _, chain = _chaser_model()
    M_BBo_B = _spatial_inertias(M_BBo_B)
    states = log["plant_state"]
    X_WB = chain.body_poses(states[:, chain.position_rows])
    h_B_W = _body_momenta(chain, X_WB, states, M_BBo_B)
    h_W, h_S_W = h_B_W.sum(axis=1), h_B_W[:, 0]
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
    M_SSo_S = M_BBo_B[0]
    I_SScm_S = M_SSo_S.Shift(M_SSo_S.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
    R_SW = X_WB[:, 0, :, :3].transpose(0, 2, 1)  # the satellite is body 0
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
