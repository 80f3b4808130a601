"""The chaser and target models: where they live and how a plant gets them.

``models/`` (SDFormat files and the ``package.xml`` of package ``saros``) sits
at the top of the repository and is copied into the wheel as
``saros_drake/models``; :func:`models_dir` finds whichever is there, so an
editable install and a wheel behave the same.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    Body,
    Frame,
    JointActuator,
    ModelInstanceIndex,
    RevoluteJoint,
)

PACKAGE_NAME = "saros"
CHASER_URL = f"package://{PACKAGE_NAME}/chaser.sdf"
TARGET_URL = f"package://{PACKAGE_NAME}/target.sdf"

#: Names fixed by chaser-spec.md; tests outside this repository use them.
CHASER_MODEL_NAME = "chaser"
BODY_NAMES = ("satellite", "link0", "link1", "link2")
JOINT_NAMES = ("joint1", "joint2", "joint3")
ARM_BASE_FRAME = "arm_base"
END_EFFECTOR_FRAME = "end_effector"
TARGET_MODEL_NAME = "target"
HANDLE_FRAME = "handle"


def models_dir() -> Path:
    """The directory holding ``package.xml``, ``chaser.sdf`` and ``target.sdf``."""
    here = Path(__file__).resolve().parent
    for candidate in (here / "models", here.parent / "models"):
        if (candidate / "package.xml").is_file():
            return candidate
    raise FileNotFoundError(
        f"saros models not found next to {here} (looked for models/package.xml "
        "inside the package and at the repository top); reinstall saros-drake"
    )


def configure_parser(parser: Parser) -> Parser:
    """Adds the ``saros`` package to ``parser``'s package map; returns it."""
    package_map = parser.package_map()
    if not package_map.Contains(PACKAGE_NAME):
        package_map.AddPackageXml(str(models_dir() / "package.xml"))
    return parser


@dataclass(frozen=True)
class ChaserHandles:
    """Handles to the chaser's parts in one MultibodyPlant."""

    model_instance: ModelInstanceIndex
    satellite: Body
    links: tuple[Body, Body, Body]
    joints: tuple[RevoluteJoint, RevoluteJoint, RevoluteJoint]
    actuators: tuple[JointActuator, JointActuator, JointActuator]
    arm_base: Frame
    end_effector: Frame

    @property
    def bodies(self) -> tuple[Body, ...]:
        """satellite, link0, link1, link2."""
        return (self.satellite, *self.links)


@dataclass(frozen=True)
class TargetHandles:
    """Handles to the target satellite in one MultibodyPlant."""

    model_instance: ModelInstanceIndex
    body: Body
    handle: Frame


def add_chaser(plant: MultibodyPlant, *, zero_gravity: bool = True) -> ChaserHandles:
    """Parses the chaser into ``plant`` (not yet finalized) and returns handles.

    The satellite is left without a joint to the world, so that Finalize()
    makes it free-floating. With ``zero_gravity`` (the default: orbital free
    fall) the plant's gravity is set to zero.
    """
    if plant.is_finalized():
        raise ValueError("add_chaser needs a MultibodyPlant that is not finalized yet")
    parser = configure_parser(Parser(plant))
    (instance,) = parser.AddModels(url=CHASER_URL)
    if zero_gravity:
        plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    bodies = [plant.GetBodyByName(name, instance) for name in BODY_NAMES]
    joints = tuple(plant.GetJointByName(name, instance) for name in JOINT_NAMES)
    actuators = tuple(plant.GetJointActuatorByName(name, instance) for name in JOINT_NAMES)
    return ChaserHandles(
        model_instance=instance,
        satellite=bodies[0],
        links=tuple(bodies[1:]),
        joints=joints,
        actuators=actuators,
        arm_base=plant.GetFrameByName(ARM_BASE_FRAME, instance),
        end_effector=plant.GetFrameByName(END_EFFECTOR_FRAME, instance),
    )


def add_target(plant: MultibodyPlant, X_WT: RigidTransform) -> TargetHandles:
    """Parses the target satellite into ``plant``, welded to W at ``X_WT``.

    ``X_WT`` is the pose of the target body frame; the berthing point is its
    ``handle`` frame.
    """
    parser = configure_parser(Parser(plant))
    (instance,) = parser.AddModels(url=TARGET_URL)
    body = plant.GetBodyByName("target_body", instance)
    plant.WeldFrames(plant.world_frame(), body.body_frame(), X_WT)
    return TargetHandles(
        model_instance=instance,
        body=body,
        handle=plant.GetFrameByName(HANDLE_FRAME, instance),
    )


def make_chaser_plant(time_step: float = 0.0) -> tuple[MultibodyPlant, ChaserHandles]:
    """A finalized plant holding only the chaser (no SceneGraph).

    Args:
        time_step: 0 for a continuous-time plant, else the discrete step (s).
    """
    if not (time_step >= 0.0):
        raise ValueError(f"time_step must be >= 0 s, got {time_step!r}")
    plant = MultibodyPlant(time_step=time_step)
    handles = add_chaser(plant)
    plant.Finalize()
    return plant, handles
