"""The parsed chaser model against chaser-spec.md and Eq. 2.4-2.6, 2.15-2.16."""

import math
import subprocess
import sys

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import RevoluteJoint

from saros_drake.inertia import box_inertia, parallel_axis
from saros_drake.kinematics import forward_kinematics, rotation_from_attitude_angles
from saros_drake.model import add_target, make_chaser_plant, models_dir
from saros_drake.outputs.model_picture import chaser_summary, draw_chaser

rng = np.random.default_rng(7)

# chaser-spec.md, Table 2.1: name -> (mass, CoM in body frame, principal inertia)
SPEC = {
    "satellite": (500.0, [0, 0, 0], [1000 / 3] * 3),
    "link0": (40.0, [0, 0, 0.25], [4.1666667, 4.1666667, 6.6666667]),
    "link1": (20.0, [0.5, 0, 0], [0.0333333, 1.6833333, 1.6833333]),
    "link2": (20.0, [0.5, 0, 0], [0.0333333, 1.6833333, 1.6833333]),
}


@pytest.fixture(scope="module")
def chaser():
    plant, handles = make_chaser_plant()
    return plant, handles, plant.CreateDefaultContext()


def test_masses_and_inertias_match_the_spec(chaser):
    plant, handles, context = chaser
    for body in handles.bodies:
        mass, com, inertia = SPEC[body.name()]
        M = body.default_spatial_inertia()
        assert M.get_mass() == pytest.approx(mass, rel=1e-9)
        np.testing.assert_allclose(M.get_com(), com, atol=1e-12)
        I_Bcm = M.Shift(M.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
        np.testing.assert_allclose(I_Bcm, np.diag(inertia), rtol=1e-6, atol=1e-12)
    assert plant.CalcTotalMass(context) == pytest.approx(580.0, rel=1e-12)


def test_inertias_equal_equation_2_16():
    np.testing.assert_allclose(np.diag(box_inertia(500, 2, 2, 2)), [1000 / 3] * 3)
    # link1: 1 m along x, 0.1 x 0.1 across.
    np.testing.assert_allclose(
        np.diag(box_inertia(20, 1, 0.1, 0.1)), [20 * 0.02 / 12, 20 * 1.01 / 12, 20 * 1.01 / 12]
    )
    # link0: 0.5 m along its torsion axis: the length-axis moment is Izz.
    np.testing.assert_allclose(np.diag(box_inertia(40, 0.5, 1, 1)), [80 / 12, 50 / 12, 50 / 12])
    with pytest.raises(ValueError, match="width"):
        box_inertia(1, 1, math.nan, 1)
    with pytest.raises(ValueError, match="mass"):
        box_inertia(-1, 1, 1, 1)


def test_parallel_axis_equation_2_15_against_drake(chaser):
    plant, handles, context = chaser
    for body in handles.links:
        M = body.default_spatial_inertia()
        I_Bcm = M.Shift(M.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
        p_BoBcm = M.get_com()
        I_Bo = parallel_axis(I_Bcm, M.get_mass(), p_BoBcm)
        np.testing.assert_allclose(I_Bo, M.CalcRotationalInertia().CopyToFullMatrix3(), atol=1e-12)
    with pytest.raises(ValueError, match="p_AC"):
        parallel_axis(np.eye(3), 1.0, [0, math.nan, 0])


def test_ensemble_centre_of_mass_at_zero(chaser):
    plant, handles, context = chaser
    np.testing.assert_allclose(
        plant.CalcCenterOfMassPositionInWorld(context), [0.068966, 0.0, 0.189655], atol=5e-7
    )
    summary = chaser_summary()
    np.testing.assert_allclose(summary.com_W, [40 / 580, 0.0, 110 / 580], atol=1e-12)
    # The ensemble inertia about its CoM, by hand with Steiner (Eq. 2.15).
    masses = [500, 40, 20, 20]
    coms = np.array([[0, 0, 0], [0, 0, 1.25], [0.5, 0, 1.5], [1.5, 0, 1.5]])
    inertias = [np.diag(SPEC[n][2]) for n in ("satellite", "link0", "link1", "link2")]
    com = np.average(coms, axis=0, weights=masses)
    expected = sum(
        parallel_axis(I_cm, m, c - com) for I_cm, m, c in zip(inertias, masses, coms, strict=True)
    )
    np.testing.assert_allclose(summary.inertia_about_com_S, expected, rtol=1e-6)
    assert summary.workspace_radii == (0.0, 2.0)


def test_names_frames_and_free_floating_base(chaser):
    plant, handles, context = chaser
    assert plant.GetModelInstanceName(handles.model_instance) == "chaser"
    assert [b.name() for b in handles.bodies] == ["satellite", "link0", "link1", "link2"]
    assert [j.name() for j in handles.joints] == ["joint1", "joint2", "joint3"]
    assert all(isinstance(j, RevoluteJoint) for j in handles.joints)
    assert [a.joint().name() for a in handles.actuators] == ["joint1", "joint2", "joint3"]
    assert handles.satellite.is_floating_base_body()
    assert plant.num_positions() == 10 and plant.num_velocities() == 9
    np.testing.assert_allclose(plant.gravity_field().gravity_vector(), [0, 0, 0])
    X_SA = handles.arm_base.CalcPoseInBodyFrame(context)
    np.testing.assert_allclose(X_SA.GetAsMatrix4(), RigidTransform([0, 0, 1]).GetAsMatrix4())
    np.testing.assert_allclose(handles.joints[0].revolute_axis(), [0, 0, 1])
    np.testing.assert_allclose(handles.joints[1].revolute_axis(), [0, -1, 0])
    np.testing.assert_allclose(handles.joints[2].revolute_axis(), [0, -1, 0])


def test_forward_kinematics_equals_the_plant_at_random_configurations():
    plant, handles = make_chaser_plant()
    context = plant.CreateDefaultContext()
    for _ in range(200):
        theta = rng.uniform(-math.pi, math.pi, 3)
        R_WS = rotation_from_attitude_angles(rng.uniform(-1, 1, 3))
        X_WS = RigidTransform(RotationMatrix(R_WS), rng.uniform(-3, 3, 3))
        plant.SetFreeBodyPose(context, handles.satellite, X_WS)
        for joint, angle in zip(handles.joints, theta, strict=True):
            joint.set_angle(context, angle)
        X_AE = plant.CalcRelativeTransform(context, handles.arm_base, handles.end_effector)
        np.testing.assert_allclose(X_AE.translation(), forward_kinematics(theta), atol=1e-12)
        # E's axes are parallel to link2's.
        X_L2E = handles.end_effector.CalcPoseInBodyFrame(context)
        np.testing.assert_allclose(X_L2E.rotation().matrix(), np.eye(3), atol=1e-15)


def test_target_model_has_a_handle_frame():
    plant = MultibodyPlant(0.0)
    target = add_target(plant, RigidTransform([4.0, 0.0, 1.5]))
    plant.Finalize()
    context = plant.CreateDefaultContext()
    p_WH = target.handle.CalcPoseInWorld(context).translation()
    np.testing.assert_allclose(p_WH, [4.0 - 1.2, 0.0, 1.5])


def test_picture_is_written(tmp_path):
    import matplotlib.image

    path = draw_chaser(tmp_path / "chaser.png")
    image = matplotlib.image.imread(path)
    assert image.shape[0] > 400 and image.shape[1] > 800
    # Many distinct colours: the model's own (gold bus, blue face, orange links).
    colours = np.unique((image[..., :3] * 255).astype(np.uint8).reshape(-1, 3), axis=0)
    assert len(colours) > 200


def test_models_ship_inside_the_wheel(tmp_path):
    """The wheel carries the models: unpacked elsewhere, it parses the chaser."""
    import zipfile

    wheel_dir = tmp_path / "wheel"
    built = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(wheel_dir),
            str(models_dir().parent),
        ],
        capture_output=True,
        text=True,
    )
    assert built.returncode == 0, built.stderr
    (wheel,) = wheel_dir.glob("saros_drake-*.whl")
    unpacked = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(unpacked)
    for model in ("package.xml", "chaser.sdf", "target.sdf"):
        assert (unpacked / "saros_drake" / "models" / model).is_file()
    # From another directory, with the unpacked wheel first on the path.
    probe = (
        "import saros_drake, saros_drake.model as m;"
        "p, h = m.make_chaser_plant();"
        "print(saros_drake.__file__); print(m.models_dir()); print(p.num_bodies())"
    )
    run = subprocess.run(
        [sys.executable, "-c", probe],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        env={"PYTHONPATH": str(unpacked), "PATH": "/usr/bin:/bin"},
    )
    assert run.returncode == 0, run.stderr
    module_file, found_dir, num_bodies = run.stdout.split()
    assert module_file.startswith(str(unpacked))
    assert found_dir == str(unpacked / "saros_drake" / "models")
    assert int(num_bodies) == 5  # world + satellite + three links
