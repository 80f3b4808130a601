"""What the report plots, computed from the plant's own outputs."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import LeafSystem, ValueProducer

from saros_drake.kinematics import attitude_angles_unchecked
from saros_drake.model import ChaserHandles

#: The vector outputs: name -> size, in the order of the cached signal vector.
MONITOR_SIGNALS = {
    "attitude_angles": 3,
    "satellite_angular_velocity": 3,
    "robot_force_on_satellite": 3,
    "robot_torque_on_satellite": 3,
    "ensemble_com_W": 3,
    "ensemble_inertia_S": 9,
    "end_effector_position_W": 3,
    "distance_error": 1,
}
# The first two signals (attitude angles, rate) are what controllers sample.
_SATELLITE_STATE_SIZE = 6


class ChaserMonitor(LeafSystem):
    """Derives the chaser's monitored signals from the plant's output ports.

    Input ports:
        body_poses: abstract list of RigidTransform X_WB indexed by BodyIndex
            (the plant's ``body_poses`` output).
        body_spatial_velocities: abstract list of SpatialVelocity V_WB_W
            (the plant's ``body_spatial_velocities`` output).
        reaction_forces: abstract list of SpatialForce F_CJc_Jc indexed by
            JointIndex (the plant's ``reaction_forces`` output). Drake's joint
            reaction includes the actuator torque along the joint axis.
        target_position_W: vector(3), the target point p_WT (m).

    Output ports:
        chaser_pose: abstract RigidTransform X_WS, the satellite pose in W.
        attitude_angles: vector(3), 1-2-3 angles of R_WS (rad), chaser-spec.
        satellite_angular_velocity: vector(3), w_WS_S (rad/s, in S).
        robot_force_on_satellite: vector(3), the force the arm exerts on the
            satellite through joint1, in S (N).
        robot_torque_on_satellite: vector(3), the torque of that load about
            the satellite CoM, in S (N·m).
        ensemble_com_W: vector(3), the ensemble CoM p_WCcm (m, in W).
        ensemble_inertia_S: vector(9), the ensemble inertia about its CoM,
            expressed in S, row-major 3×3 (kg·m²).
        end_effector_position_W: vector(3), p_WE (m).
        distance_error: vector(1), |p_WE - p_WT| (m).

    No state. All vector outputs come from one cache entry computed once per
    change of the inputs, and only when someone asks (the logger, a
    controller's sample), never at integrator stages.
    """

    def __init__(self, plant: MultibodyPlant, chaser: ChaserHandles):
        super().__init__()
        # Mass properties of the finalized plant's bodies, copied once.
        self._bodies = [int(body.index()) for body in chaser.bodies]
        self._satellite = int(chaser.satellite.index())
        inertias = [body.default_spatial_inertia() for body in chaser.bodies]
        self._masses = np.array([M.get_mass() for M in inertias])
        self._total_mass = float(self._masses.sum())
        self._p_BBcm = np.array([M.get_com() for M in inertias])
        self._I_Bcm_B = np.array(
            [M.Shift(M.get_com()).CalcRotationalInertia().CopyToFullMatrix3() for M in inertias]
        )
        joint1 = chaser.joints[0]
        self._joint1 = int(joint1.index())
        self._link0 = int(joint1.child_body().index())
        self._X_L0Jc = joint1.frame_on_child().GetFixedPoseInBodyFrame()
        self._link2 = int(chaser.end_effector.body().index())
        self._p_L2E = chaser.end_effector.GetFixedPoseInBodyFrame().translation()

        self.body_poses_input = self.DeclareAbstractInputPort(
            "body_poses", plant.get_body_poses_output_port().Allocate()
        )
        self.body_spatial_velocities_input = self.DeclareAbstractInputPort(
            "body_spatial_velocities", plant.get_body_spatial_velocities_output_port().Allocate()
        )
        self.reaction_forces_input = self.DeclareAbstractInputPort(
            "reaction_forces", plant.get_reaction_forces_output_port().Allocate()
        )
        self.target_input = self.DeclareVectorInputPort("target_position_W", 3)

        # Two cache entries: what the controllers sample every period (the
        # satellite's attitude and rate, cheap) and what only the logger
        # asks for (the arm's load needs the plant's forward dynamics).
        self._satellite_state = self.DeclareCacheEntry(
            "satellite attitude angles and rate",
            ValueProducer(
                allocate=lambda: AbstractValue.Make(np.zeros(_SATELLITE_STATE_SIZE)),
                calc=self._calc_satellite_state,
            ),
            prerequisites_of_calc={
                self.input_port_ticket(self.body_poses_input.get_index()),
                self.input_port_ticket(self.body_spatial_velocities_input.get_index()),
            },
        )
        self._signals = self.DeclareCacheEntry(
            "monitored signals",
            ValueProducer(
                allocate=lambda: AbstractValue.Make(
                    np.zeros(sum(MONITOR_SIGNALS.values()) - _SATELLITE_STATE_SIZE)
                ),
                calc=self._calc_signals,
            ),
        )
        self.DeclareAbstractOutputPort(
            "chaser_pose",
            lambda: AbstractValue.Make(RigidTransform()),
            lambda context, output: output.set_value(
                self.body_poses_input.Eval(context)[self._satellite]
            ),
            prerequisites_of_calc={self.input_port_ticket(self.body_poses_input.get_index())},
        )
        start = 0
        for name, width in MONITOR_SIGNALS.items():
            if start < _SATELLITE_STATE_SIZE:
                entry, rows = self._satellite_state, slice(start, start + width)
            else:
                offset = start - _SATELLITE_STATE_SIZE
                entry, rows = self._signals, slice(offset, offset + width)
            self.DeclareVectorOutputPort(
                name,
                width,
                lambda context, output, entry=entry, rows=rows: output.SetFromVector(
                    entry.Eval(context)[rows]
                ),
                prerequisites_of_calc={entry.ticket()},
            )
            start += width
        #: Every signal above in one vector (for a single logger), in the
        #: order of MONITOR_SIGNALS.
        self.DeclareVectorOutputPort(
            "signals",
            start,
            lambda context, output: output.SetFromVector(
                np.concatenate([self._satellite_state.Eval(context), self._signals.Eval(context)])
            ),
            prerequisites_of_calc={self._satellite_state.ticket(), self._signals.ticket()},
        )

    def _calc_satellite_state(self, context, value):
        R_WS = self.body_poses_input.Eval(context)[self._satellite].rotation().matrix()
        w_WS_W = self.body_spatial_velocities_input.Eval(context)[self._satellite].rotational()
        value.set_value(np.concatenate([attitude_angles_unchecked(R_WS), R_WS.T @ w_WS_W]))

    def _calc_signals(self, context, value):
        """The logged signals after the first six (attitude, rate)."""
        poses = self.body_poses_input.Eval(context)
        X_WS = poses[self._satellite]
        R_WS = X_WS.rotation().matrix()
        p_WS = X_WS.translation()

        # The arm's load on the satellite. Drake gives the reaction on the
        # child link0 at Jc (= A, the joint1 origin); the satellite feels the
        # opposite at the same point (Newton's third law).
        F_L0Jc_Jc = self.reaction_forces_input.Eval(context)[self._joint1]
        X_WJc = poses[self._link0] @ self._X_L0Jc
        R_SJc = R_WS.T @ X_WJc.rotation().matrix()
        f_S = -(R_SJc @ F_L0Jc_Jc.translational())
        tau_Jc_S = -(R_SJc @ F_L0Jc_Jc.rotational())
        r = R_WS.T @ (X_WJc.translation() - p_WS)  # p_SJc_S
        tau_S = tau_Jc_S + np.array(
            [
                r[1] * f_S[2] - r[2] * f_S[1],
                r[2] * f_S[0] - r[0] * f_S[2],
                r[0] * f_S[1] - r[1] * f_S[0],
            ]
        )

        # Ensemble CoM in W and inertia about it in S (Eq. 2.15 per body).
        R_WB = np.array([poses[i].rotation().matrix() for i in self._bodies])
        p_WBo = np.array([poses[i].translation() for i in self._bodies])
        p_WBcm = p_WBo + (R_WB @ self._p_BBcm[:, :, None])[:, :, 0]
        p_WCcm = self._masses @ p_WBcm / self._total_mass
        R_SB = R_WS.T @ R_WB
        d_S = (p_WBcm - p_WCcm) @ R_WS  # rows: R_WSᵀ (p_WBcm - p_WCcm)
        rotated = R_SB @ self._I_Bcm_B @ R_SB.transpose(0, 2, 1)
        d2 = (d_S * d_S).sum(axis=1)
        steiner = self._masses[:, None, None] * (
            d2[:, None, None] * np.eye(3) - d_S[:, :, None] * d_S[:, None, :]
        )
        inertia_S = (rotated + steiner).sum(axis=0)

        p_WE = poses[self._link2] @ self._p_L2E
        p_WT = self.target_input.Eval(context)
        distance = np.sqrt(((p_WE - p_WT) ** 2).sum())

        value.set_value(
            np.concatenate(
                [
                    f_S,
                    tau_S,
                    p_WCcm,
                    inertia_S.reshape(9),
                    p_WE,
                    [distance],
                ]
            )
        )
