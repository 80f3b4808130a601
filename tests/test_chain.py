"""The chaser's poses and velocities for a log's rows at once
(saros_drake.chain) against the plant's own, row by row."""

import numpy as np

from saros_drake.chain import JointChain
from saros_drake.model import make_chaser_plant

rng = np.random.default_rng(20261224)


def _random_states(plant, count):
    """States of every kind: any attitude (an integrated quaternion, not of
    unit norm), any joint angle, rates and velocities."""
    states = np.empty((count, plant.num_multibody_states()))
    quaternions = rng.normal(size=(count, 4))
    quaternions /= np.linalg.norm(quaternions, axis=1)[:, None]
    states[:, :4] = quaternions * (1.0 + rng.uniform(-1e-6, 1e-6, size=(count, 1)))
    states[:, 4:7] = rng.uniform(-5.0, 5.0, size=(count, 3))
    states[:, 7:10] = rng.uniform(-np.pi, np.pi, size=(count, 3))
    states[:, 10:] = rng.uniform(-0.5, 0.5, size=(count, plant.num_velocities()))
    return states


def test_poses_and_velocities_equal_the_plants():
    plant, chaser = make_chaser_plant()
    context = plant.CreateDefaultContext()
    chain = JointChain(plant, chaser)
    states = _random_states(plant, 30)
    X_WB = chain.body_poses(states[:, chain.position_rows])
    w_WB, v_WBo = chain.body_velocities(X_WB, states[:, chain.velocity_rows])
    assert X_WB.shape == (30, 4, 3, 4) and w_WB.shape == v_WBo.shape == (30, 4, 3)
    for k, state in enumerate(states):
        plant.SetPositionsAndVelocities(context, state)
        for b, body in enumerate(chaser.bodies):
            pose = plant.EvalBodyPoseInWorld(context, body).GetAsMatrix34()
            V_WB = plant.EvalBodySpatialVelocityInWorld(context, body)
            np.testing.assert_allclose(X_WB[k, b], pose, atol=1e-14, rtol=0)
            np.testing.assert_allclose(w_WB[k, b], V_WB.rotational(), atol=1e-14, rtol=0)
            np.testing.assert_allclose(v_WBo[k, b], V_WB.translational(), atol=1e-13, rtol=0)


def test_each_joint_moves_its_own_link():
    """Negative control: a chain with joint 2's angle taken from joint 3's
    row puts link1 elsewhere (the test above would see a swapped row)."""
    plant, chaser = make_chaser_plant()
    chain = JointChain(plant, chaser)
    states = _random_states(plant, 5)
    positions = states[:, chain.position_rows]
    swapped = positions.copy()
    swapped[:, [8, 9]] = swapped[:, [9, 8]]
    moved = np.abs(chain.body_poses(swapped) - chain.body_poses(positions)).max(axis=(0, 2, 3))
    assert moved[0] == moved[1] == 0.0  # the satellite and link0 do not depend on them
    assert moved[2] > 1e-2 and moved[3] > 1e-2
