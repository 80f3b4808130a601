"""The chaser's equations of motion as the controllers' own model.

The feed-forwards need two linear maps of the planned joint acceleration θ̈
at one configuration of the free-floating chaser (satellite + TRR arm, no
gravity), both from one mass matrix M and bias term C of

    M [ẇ; a; θ̈] + C = [τ_W; 0; τ_j]       (w = w_WS_W, a the CoM's acceleration)

* the joint torques that give θ̈ while the attitude actuator applies a known
  torque τ_W (the satellite then turns and translates as it must):
  τ_j = M̃ θ̈ + b;
* the attitude torque that keeps the satellite from turning (ẇ = 0; it still
  translates freely, the arm's force moves it) less the torque the same
  ensemble would need with the arm at rest relative to it: the arm's
  reaction to cancel, τ_comp,W = A θ̈ + c.

The model is a plant of its own, built once: with ``model_error`` every mass
and inertia of it is scaled by (1 + model_error), so that a study can ask what
a feed-forward from a wrong model does. Its context is a scratch pad written
whole at every call (a cache, never state of record).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant

from saros_drake.model import make_chaser_plant

# Generalized forces of a torque on the satellite: the free joint's w rows.
_TORQUE_ROWS = np.eye(6)[:, :3]


@dataclass(frozen=True)
class ArmLoadMaps:
    """At one configuration (N·m; torques on the satellite in W):

    τ_j = joint_inertia @ θ̈ + joint_bias + joint_per_torque_W @ τ_W and
    τ_comp,W = reaction_inertia @ θ̈ + reaction_bias.

    A part that :meth:`ArmDynamics.load_maps` was not asked for is None."""

    joint_inertia: np.ndarray | None
    joint_bias: np.ndarray | None
    joint_per_torque_W: np.ndarray | None
    reaction_inertia: np.ndarray | None
    reaction_bias: np.ndarray | None

    def joint_torques(self, theta_ddot, torque_W) -> np.ndarray:
        if self.joint_inertia is None:
            raise ValueError("joint_torques: these maps were computed with joints=False")
        return (
            self.joint_inertia.dot(theta_ddot)
            + self.joint_bias
            + self.joint_per_torque_W.dot(torque_W)
        )

    def reaction_torque_W(self, theta_ddot) -> np.ndarray:
        if self.reaction_inertia is None:
            raise ValueError("reaction_torque_W: these maps were computed with reaction=False")
        return self.reaction_inertia.dot(theta_ddot) + self.reaction_bias


class ArmDynamics:
    """:class:`ArmLoadMaps` of the chaser at a configuration."""

    def __init__(self, model_error: float = 0.0):
        plant, chaser = make_chaser_plant()
        self._plant: MultibodyPlant = plant
        self._context = plant.CreateDefaultContext()
        scale = 1.0 + float(model_error)
        for body in chaser.bodies:
            body.SetMass(self._context, scale * body.default_mass())
        satellite = chaser.satellite
        # The layout the slices below assume: the free joint first, [w; v]
        # and [quaternion; p], then the three joints.
        assert satellite.floating_velocities_start_in_v() == 0
        assert satellite.floating_positions_start() == 0
        assert [joint.velocity_start() for joint in chaser.joints] == [6, 7, 8]
        assert [joint.position_start() for joint in chaser.joints] == [7, 8, 9]

    def load_maps(
        self,
        X_WS: RigidTransform,
        w_WS_W: np.ndarray,
        theta: np.ndarray,
        theta_dot: np.ndarray,
        *,
        joints: bool = True,
        reaction: bool = True,
    ) -> ArmLoadMaps:
        """The maps at satellite pose ``X_WS``, rate ``w_WS_W`` (rad/s, W),
        joint angles and rates (rad, rad/s). The CoM velocity does not enter
        (no gravity, no external force: Galilean invariance).

        ``joints`` and ``reaction`` choose the parts computed (one left out
        is None): the servo's feed-forward needs only the first, the
        attitude compensation only the second, and this runs at the
        generator's samples (the reaction alone costs a second bias term;
        BUILD_NOTES, "Speed")."""
        plant, context = self._plant, self._context
        plant.SetPositions(
            context,
            np.concatenate([X_WS.rotation().ToQuaternion().wxyz(), X_WS.translation(), theta]),
        )
        plant.SetVelocities(context, np.concatenate([w_WS_W, np.zeros(3), theta_dot]))
        M = plant.CalcMassMatrix(context)
        C = plant.CalcBiasTerm(context)
        # Rows and columns of [w; v] (the base) and θ (the arm).
        w, v, base, arm = slice(0, 3), slice(3, 6), slice(0, 6), slice(6, 9)
        joint_inertia = joint_bias = joint_per_torque_W = None
        reaction_inertia = reaction_bias = None
        if joints:
            # Base rows: M_bb v̇_b + M_bθ θ̈ + C_b = [τ_W; 0] give v̇_b from θ̈
            # and τ_W; the joint rows then give τ_j.
            M_tb = M[arm, base]
            rhs = np.empty((6, 7))
            rhs[:, :3] = M[base, arm]
            rhs[:, 3] = C[base]
            rhs[:, 4:] = _TORQUE_ROWS
            solve = M_tb.dot(np.linalg.solve(M[base, base], rhs))
            joint_inertia = M[arm, arm] - solve[:, :3]
            joint_bias = C[arm] - solve[:, 3]
            joint_per_torque_W = solve[:, 4:]
        if reaction:
            # The rigid ensemble's own gyroscopic term: the arm at rest
            # relative to the satellite. What is left of C is the arm's motion.
            plant.SetVelocities(context, np.concatenate([w_WS_W, np.zeros(6)]))
            C_arm = C - plant.CalcBiasTerm(context)
            # The reaction to cancel: ẇ = 0, the CoM free (a from its rows).
            rhs = np.empty((3, 4))
            rhs[:, :3] = M[v, arm]
            rhs[:, 3] = C_arm[v]
            # The CoM rows' block is the total mass times the identity
            # (every body moves with the base's translation).
            rows = M[w, v].dot(rhs / M[3, 3])
            reaction_inertia = M[w, arm] - rows[:, :3]
            reaction_bias = C_arm[w] - rows[:, 3]
        return ArmLoadMaps(
            joint_inertia, joint_bias, joint_per_torque_W, reaction_inertia, reaction_bias
        )
