"""The chaser's bodies' poses and velocities from its state, for a log's
rows at once.

A run's log holds thousands of plant states; what the monitor and the
physics checks need of each (the bodies' poses X_WB and spatial velocities)
would cost a pydrake call or a converted list per row, more than the
arithmetic. This is that arithmetic, vectorised over the rows: the
satellite's pose from its quaternion and position, each link's from its
parent's through its revolute joint, with the joint's frames and axis as
the given plant defines them (the plant's own poses and velocities agree
to 1e-14; tests/test_chain.py).
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant

from saros_drake.kinematics import rotations_from_quaternions
from saros_drake.model import ChaserHandles


class JointChain:
    """The bodies of ``chaser`` (in ``chaser.bodies`` order: the satellite,
    then each joint's child) in ``plant``.

    Attributes:
        position_rows: the rows of the plant's state [q; v] that
            :meth:`body_poses` takes: the satellite's [qw qx qy qz], p_WS,
            then the joint angles.
        velocity_rows: the rows :meth:`body_velocities` takes: w_WS_W,
            v_WS_W, then the joint rates.
    """

    def __init__(self, plant: MultibodyPlant, chaser: ChaserHandles):
        satellite = chaser.satellite
        q_start = satellite.floating_positions_start()
        v_start = plant.num_positions() + satellite.floating_velocities_start_in_v()
        self.position_rows = np.array(
            [*range(q_start, q_start + 7), *(joint.position_start() for joint in chaser.joints)]
        )
        self.velocity_rows = np.array(
            [
                *range(v_start, v_start + 6),
                *(plant.num_positions() + joint.velocity_start() for joint in chaser.joints),
            ]
        )
        order = [int(body.index()) for body in chaser.bodies]
        assert order[0] == int(satellite.index())
        # About a unit axis a, R_FM(θ) = a aᵀ + cos θ (E - a aᵀ) + sin θ [a]×
        # (Rodrigues), so X_PB(θ) = X_PF X_FM(θ) X_MB is the same combination
        # of three constant 4×4 matrices. Per link: its parent's row, those
        # three, p_PFo and the axis in P (for the velocities: a revolute
        # joint keeps Mo at Fo).
        self._links = []
        for joint in chaser.joints:
            assert joint.type_name() == "revolute", joint.name()
            child = order.index(int(joint.child_body().index()))
            assert child == len(self._links) + 1, "joints in the order of their child bodies"
            X_PF = joint.frame_on_parent().GetFixedPoseInBodyFrame()
            X_MB = joint.frame_on_child().GetFixedPoseInBodyFrame().inverse().GetAsMatrix4()
            x, y, z = a = np.asarray(joint.revolute_axis(), dtype=float)
            terms = np.zeros((3, 4, 4))
            terms[0, :3, :3] = np.outer(a, a)
            terms[0, 3, 3] = 1.0
            terms[1, :3, :3] = np.eye(3) - np.outer(a, a)
            terms[2, :3, :3] = [[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]]
            parent = order.index(int(joint.parent_body().index()))
            self._links.append(
                (
                    parent,
                    X_PF.GetAsMatrix4() @ terms @ X_MB,
                    X_PF.translation(),
                    X_PF.rotation().matrix() @ a,
                )
            )

    @property
    def num_bodies(self) -> int:
        return len(self._links) + 1

    def body_poses(self, positions: np.ndarray) -> np.ndarray:
        """X_WB (N × bodies × 3 × 4, [R | p]) of ``positions`` (N × the
        :attr:`position_rows` of the state)."""
        count = len(positions)
        X_WB = np.zeros((count, self.num_bodies, 4, 4))
        X_WB[:, 0, 3, 3] = 1.0
        X_WB[:, 0, :3, :3] = rotations_from_quaternions(positions[:, :4])
        X_WB[:, 0, :3, 3] = positions[:, 4:7]
        for link, (parent, (constant, cosine, sine), _, _) in enumerate(self._links, start=1):
            theta = positions[:, 6 + link, None, None]
            X_WB[:, link] = X_WB[:, parent] @ (
                constant + np.cos(theta) * cosine + np.sin(theta) * sine
            )
        return X_WB[:, :, :3, :]

    def body_velocities(
        self, X_WB: np.ndarray, velocities: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(w_WB_W, v_WBo_W), each N × bodies × 3, the bodies' angular
        velocities and their origins' velocities in W, from their poses
        (:meth:`body_poses`) and ``velocities`` (N × the
        :attr:`velocity_rows` of the state)."""
        count = len(velocities)
        w_WB = np.empty((count, self.num_bodies, 3))
        v_WBo = np.empty((count, self.num_bodies, 3))
        w_WB[:, 0], v_WBo[:, 0] = velocities[:, 0:3], velocities[:, 3:6]
        p_WBo = X_WB[..., 3]
        for link, (parent, _, p_PFo, axis_P) in enumerate(self._links, start=1):
            R_WP = X_WB[:, parent, :, :3]
            p_PoFo_W = R_WP @ p_PFo
            w_WB[:, link] = w_WB[:, parent] + (R_WP @ axis_P) * velocities[:, 5 + link, None]
            v_WFo = v_WBo[:, parent] + np.cross(w_WB[:, parent], p_PoFo_W)
            p_FoBo_W = p_WBo[:, link] - p_WBo[:, parent] - p_PoFo_W
            v_WBo[:, link] = v_WFo + np.cross(w_WB[:, link], p_FoBo_W)
        return w_WB, v_WBo
