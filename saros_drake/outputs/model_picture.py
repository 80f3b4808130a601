"""The chaser's model summary and a Meshcat-free picture of it (matplotlib)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only: no display on CI machines.
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402
from pydrake.geometry import Box, Cylinder, Role, Sphere  # noqa: E402
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph  # noqa: E402
from pydrake.systems.framework import DiagramBuilder  # noqa: E402

from saros_drake.kinematics import ArmGeometry, as_finite_vector  # noqa: E402
from saros_drake.model import add_chaser, make_chaser_plant  # noqa: E402


@dataclass(frozen=True)
class ChaserSummary:
    """Mass properties of the chaser at one arm configuration.

    Attributes:
        body_masses: body name -> mass (kg).
        total_mass: kg.
        theta: the joint angles (rad) the rest is computed at.
        com_W: ensemble centre of mass in W (m), satellite at the origin and
            aligned with W.
        inertia_about_com_S: the ensemble inertia about its CoM, in S (kg·m²).
        workspace_radii: inner and outer radius (m) of the reachable shell
            around the shoulder.
    """

    body_masses: dict[str, float]
    total_mass: float
    theta: np.ndarray
    com_W: np.ndarray
    inertia_about_com_S: np.ndarray
    workspace_radii: tuple[float, float]


def chaser_summary(theta=(0.0, 0.0, 0.0)) -> ChaserSummary:
    """Computes :class:`ChaserSummary` from the parsed model (not from the spec)."""
    theta = as_finite_vector(theta, "theta")
    plant, handles = make_chaser_plant()
    context = plant.CreateDefaultContext()
    for joint, angle in zip(handles.joints, theta, strict=True):
        joint.set_angle(context, angle)
    com_W = plant.CalcCenterOfMassPositionInWorld(context)
    frame_S = handles.satellite.body_frame()
    M_SScm_S = plant.CalcSpatialInertia(context, frame_S, [body.index() for body in handles.bodies])
    p_SScm = M_SScm_S.get_com()
    inertia = M_SScm_S.Shift(p_SScm).CalcRotationalInertia().CopyToFullMatrix3()
    geometry = ArmGeometry()
    return ChaserSummary(
        body_masses={body.name(): body.default_mass() for body in handles.bodies},
        total_mass=plant.CalcTotalMass(context),
        theta=theta,
        com_W=com_W,
        inertia_about_com_S=inertia,
        workspace_radii=(geometry.inner_radius, geometry.outer_radius),
    )


def format_summary(summary: ChaserSummary) -> str:
    """A plain-text table of ``summary`` for the terminal."""
    lines = ["SAROS chaser model"]
    for name, mass in summary.body_masses.items():
        lines.append(f"  {name:<10} {mass:8.3f} kg")
    lines.append(f"  {'total':<10} {summary.total_mass:8.3f} kg")
    theta = ", ".join(f"{angle:g}" for angle in summary.theta)
    com = ", ".join(f"{x:.6f}" for x in summary.com_W)
    lines.append(f"  ensemble CoM in W at theta = ({theta}) rad: ({com}) m")
    lines.append("  ensemble inertia about its CoM, in S (kg m^2):")
    for row in summary.inertia_about_com_S:
        lines.append("    [" + "  ".join(f"{x:10.4f}" for x in row) + "]")
    inner, outer = summary.workspace_radii
    lines.append(f"  workspace: shell around the shoulder, radii {inner:g} m to {outer:g} m")
    return "\n".join(lines)


def _box_faces(size, X):
    half = np.asarray(size) / 2.0
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
    corners = (X.rotation().matrix() @ corners.T).T + X.translation()
    quads = [(0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5)]
    return [corners[list(q)] for q in quads]


def _cylinder_faces(radius, length, X, sides=16):
    angles = np.linspace(0.0, 2.0 * np.pi, sides, endpoint=False)
    ring = np.stack([radius * np.cos(angles), radius * np.sin(angles)], axis=1)
    bottom = np.column_stack([ring, np.full(sides, -length / 2)])
    top = np.column_stack([ring, np.full(sides, length / 2)])
    R, p = X.rotation().matrix(), X.translation()
    bottom, top = (R @ bottom.T).T + p, (R @ top.T).T + p
    faces = [
        np.array([bottom[i], bottom[(i + 1) % sides], top[(i + 1) % sides], top[i]])
        for i in range(sides)
    ]
    return faces + [bottom, top]


def draw_chaser(path: Path, theta=(0.0, 0.0, 0.0)) -> Path:
    """Writes a PNG of the chaser's visual geometry at joint angles ``theta``.

    The picture is drawn from the model's own illustration geometry (boxes,
    cylinders, spheres and their colours), seen from two directions.
    """
    theta = as_finite_vector(theta, "theta")
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    handles = add_chaser(plant)
    plant.Finalize()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyContextFromRoot(context)
    for joint, angle in zip(handles.joints, theta, strict=True):
        joint.set_angle(plant_context, angle)
    scene_context = scene_graph.GetMyContextFromRoot(context)
    query = scene_graph.get_query_output_port().Eval(scene_context)
    inspector = query.inspector()

    faces, colours, spheres = [], [], []
    for geometry_id in inspector.GetAllGeometryIds(Role.kIllustration):
        X_WG = query.GetPoseInWorld(geometry_id)
        shape = inspector.GetShape(geometry_id)
        properties = inspector.GetIllustrationProperties(geometry_id)
        if properties.HasProperty("phong", "diffuse"):
            rgba = properties.GetProperty("phong", "diffuse")
            colour = (rgba.r(), rgba.g(), rgba.b(), 0.95)
        else:
            colour = (0.6, 0.6, 0.6, 1.0)
        if isinstance(shape, Box):
            new = _box_faces([shape.width(), shape.depth(), shape.height()], X_WG)
        elif isinstance(shape, Cylinder):
            new = _cylinder_faces(shape.radius(), shape.length(), X_WG)
        elif isinstance(shape, Sphere):
            spheres.append((X_WG.translation(), shape.radius(), colour))
            continue
        else:
            continue
        faces.extend(new)
        colours.extend([colour] * len(new))

    figure = plt.figure(figsize=(12, 6), dpi=110)
    views = (("isometric view", 25, -60), ("side view (x-z plane of W)", 0, -90))
    for index, (title, elevation, azimuth) in enumerate(views, start=1):
        axes = figure.add_subplot(1, 2, index, projection="3d")
        axes.add_collection3d(
            Poly3DCollection(faces, facecolors=colours, edgecolors=(0, 0, 0, 0.25), linewidths=0.3)
        )
        for p, radius, colour in spheres:
            axes.scatter(*p, s=(radius * 400) ** 2 / 10, color=colour[:3], depthshade=False)
        axes.set_xlim(-4, 4)
        axes.set_ylim(-4, 4)
        axes.set_zlim(-2.5, 3.5)
        axes.set_box_aspect((8, 8, 6))
        axes.view_init(elev=elevation, azim=azimuth)
        axes.set_xlabel("x_W (m)")
        axes.set_ylabel("y_W (m)")
        axes.set_zlabel("z_W (m)")
        axes.set_title(title)
    angles = ", ".join(f"{a:g}" for a in theta)
    figure.suptitle(f"SAROS chaser at theta = ({angles}) rad; arm on the +z face (blue)")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path)
    plt.close(figure)
    return path
