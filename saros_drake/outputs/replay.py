"""An offline replay of a scenario run: one self-contained Meshcat HTML file.

:func:`write_replay` turns a :class:`~saros_drake.scenarios.ScenarioResult`
into an HTML page that plays the whole run as a Meshcat animation in a
browser, with no Meshcat server and no network. Data flows one way: the page
is built from the result's log only; nothing is simulated again.

How: a visualization-only diagram (a MultibodyPlant and SceneGraph holding the
chaser and the welded target, parsed exactly as :func:`saros_drake.diagram.add_saros`
does, and a MeshcatVisualizer) is set to each logged plant state in turn and
published into a Meshcat recording; the recording is then embedded by
``Meshcat.StaticHtml()``.

What the page shows (Meshcat paths, all under ``/saros``):

- ``/saros/illustration/chaser/<body>``: the chaser's bodies (``satellite``,
  ``link0``, ``link1``, ``link2``), animated; a triad marks the
  ``end_effector`` frame.
- ``/saros/illustration/target/target_body``: the welded target satellite,
  with a triad at its ``handle`` frame.
- ``/saros/end_effector_path/whole_run``: the end effector's path over the
  whole run (thin, faint).
- ``/saros/end_effector_path/travelled/<k>``: the path travelled so far, in
  chunks of :data:`PATH_CHUNK_DURATION` s that appear when the animation
  reaches a chunk's end.
- ``/saros/target_point``: the commanded target point p_WT (a red sphere),
  stepping to a new point when an event changes the target.

The grid is hidden (there is no ground in orbit); the camera looks at the box
around the satellite, end-effector and target positions.

What ``StaticHtml()`` embeds (the same in Drake 1.51 and 1.58): the whole
meshcat.js viewer bundle inline (about 2.2 MB, three.js included), then every
scene-tree command (objects, transforms, properties, the camera target and
the ``set_animation`` command holding every recorded keyframe) as a base64
msgpack ``data:`` URL that the page decodes itself. The page never calls
``connect()``: the bundle holds a websocket client (defaulting to
``ws://${location.host}``) but nothing starts it, and nothing refers to the
server's ``http://localhost:<port>``. The only external address in the bundle
(a CDN for WebXR controller models) is used only in VR sessions.

The default frame rate, :data:`DEFAULT_FRAME_RATE` = 16 keyframes per
simulated second: the shipped scenarios log at 8 Hz, so every sample becomes
a keyframe (the viewer interpolates in between, linearly and by slerp).
Simulation 5 (320 s, 2561 keyframes) gives a 4.5 MB page written in about
0.2 s; the same run logged at 64 Hz is subsampled to 5121 keyframes, 6.2 MB
in about 0.2 s (16.4 MB and 0.6 s at 64 frames/s). The page is about 2.8 MB
of fixed cost (viewer, models, the path chunks) plus about 0.67 kB per
keyframe, so at 16 frames/s a run of some 25 simulated minutes stays under
20 MB. 16 is a power of two, so keyframe times k/16 s are exact in binary and
never slip into the neighbouring frame (Meshcat puts a time t into frame
floor(t * fps)).
"""

from __future__ import annotations

import gc
import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.geometry import (
    Meshcat,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    Rgba,
    SceneGraph,
    Sphere,
)
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.visualization import AddFrameTriadIllustration

from saros_drake.config import SarosConfig
from saros_drake.diagram import add_chaser_and_target
from saros_drake.model import ChaserHandles, TargetHandles
from saros_drake.visualization import start_meshcat

#: Frames per simulated second of the recording (see the module docstring).
DEFAULT_FRAME_RATE = 16.0
#: Every Meshcat path this module writes lies under this one.
MESHCAT_ROOT = "/saros"
ILLUSTRATION_PREFIX = f"{MESHCAT_ROOT}/illustration"
END_EFFECTOR_PATH = f"{MESHCAT_ROOT}/end_effector_path"
TARGET_POINT_PATH = f"{MESHCAT_ROOT}/target_point"
#: Simulated seconds per chunk of the growing end-effector path: the path
#: shown lags the arm by at most this much (320 chunks for Simulation 5).
PATH_CHUNK_DURATION = 1.0
TARGET_POINT_RADIUS = 0.06  # m

_PATH_RGBA = Rgba(0.95, 0.55, 0.05, 1.0)
_WHOLE_RUN_RGBA = Rgba(0.95, 0.55, 0.05, 0.35)
_TARGET_RGBA = Rgba(0.9, 0.1, 0.1, 0.9)


@dataclass(frozen=True)
class ReplayDiagram:
    """The visualization-only diagram :func:`make_replay_diagram` built."""

    diagram: Diagram
    plant: MultibodyPlant
    scene_graph: SceneGraph
    visualizer: MeshcatVisualizer
    chaser: ChaserHandles
    target: TargetHandles


def _add_replay_plant(builder: DiagramBuilder, config: SarosConfig):
    """The chaser and the welded target, as :func:`~saros_drake.diagram.add_saros`
    adds them (same parse, same order, so the same state layout)."""
    plant, scene_graph, chaser, target = add_chaser_and_target(builder, config)
    plant.Finalize()
    return plant, scene_graph, chaser, target


def _add_visualizer(builder, scene_graph, chaser, target, meshcat) -> MeshcatVisualizer:
    AddFrameTriadIllustration(
        scene_graph=scene_graph, frame=target.handle, length=0.25, radius=0.008
    )
    AddFrameTriadIllustration(
        scene_graph=scene_graph, frame=chaser.end_effector, length=0.25, radius=0.008
    )
    params = MeshcatVisualizerParams()
    params.prefix = ILLUSTRATION_PREFIX
    # Nothing is simulated: frames are published by hand with ForcedPublish.
    params.delete_on_initialization_event = False
    return MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, params)


def make_replay_diagram(config: SarosConfig, meshcat: Meshcat) -> ReplayDiagram:
    """A diagram of a MultibodyPlant (chaser and target, as in a run of
    ``config``), its SceneGraph and a MeshcatVisualizer drawing into
    ``meshcat`` under :data:`ILLUSTRATION_PREFIX`. It has no inputs and no
    dynamics of interest: set the plant's positions, then ForcedPublish."""
    builder = DiagramBuilder()
    return _finish_replay_diagram(builder, *_add_replay_plant(builder, config), meshcat)


def _finish_replay_diagram(
    builder: DiagramBuilder,
    plant: MultibodyPlant,
    scene_graph: SceneGraph,
    chaser: ChaserHandles,
    target: TargetHandles,
    meshcat: Meshcat,
) -> ReplayDiagram:
    visualizer = _add_visualizer(builder, scene_graph, chaser, target, meshcat)
    diagram = builder.Build()
    diagram.set_name("saros_replay")
    return ReplayDiagram(diagram, plant, scene_graph, visualizer, chaser, target)


def _checked_frame_rate(frame_rate) -> float:
    rate = float(frame_rate) if isinstance(frame_rate, numbers.Real) else math.nan
    if isinstance(frame_rate, bool) or not (math.isfinite(rate) and rate > 0.0):
        raise ValueError(f"frame_rate must be a finite number > 0, got {frame_rate!r}")
    return rate


def replay_sample_indices(time: np.ndarray, frame_rate: float) -> np.ndarray:
    """The log rows that become keyframes at ``frame_rate`` frames per second.

    Meshcat puts a keyframe at time t (from the first sample) into frame
    floor(t * frame_rate); this keeps the first sample of each frame, except
    in the last frame, which gets the last sample, so the replay ends on the
    final state. A log no denser than ``frame_rate`` keeps every sample; a
    denser one of duration T keeps floor(T * frame_rate) + 1.
    """
    rate = _checked_frame_rate(frame_rate)
    time = np.asarray(time, dtype=float)
    if time.ndim != 1 or time.size == 0:
        raise ValueError(f"time must be a non-empty 1-D array, got shape {time.shape}")
    frames = np.floor((time - time[0]) * rate).astype(np.int64)
    keep = np.flatnonzero(np.diff(frames, prepend=frames[0] - 1) != 0)
    keep[-1] = time.size - 1
    return keep


def _log_array(log: Mapping, name: str, rows: int | None, width: int | str | None) -> np.ndarray:
    """``log[name]`` as floats, checked: (rows,) for ``width`` None, else
    (rows, width); a string ``width`` names a width checked later (any)."""
    if name not in log:
        raise ValueError(
            f"result.log has no {name!r} signal (it has: {', '.join(sorted(log)) or 'nothing'})"
        )
    values = np.asarray(log[name], dtype=float)
    if width is None:
        expected = "(N,)"
        good = values.ndim == 1 and (rows is None or values.shape[0] == rows)
    else:
        expected = f"(N, {width})"
        good = (
            values.ndim == 2
            and values.shape[0] == rows
            and (isinstance(width, str) or values.shape[1] == width)
        )
    if not good:
        raise ValueError(
            f"result.log[{name!r}] has shape {values.shape}, expected {expected}"
            + (f" with N = {rows} (the length of 'time')" if rows is not None else "")
        )
    if not np.all(np.isfinite(values)):
        raise ValueError(f"result.log[{name!r}] holds non-finite values")
    return values


def _checked_log(result) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
    """time, plant_state and the optional end-effector and target signals."""
    log = getattr(result, "log", None)
    if not isinstance(log, Mapping):
        raise ValueError(f"result.log must be a dict of logged signals, got {type(log).__name__}")
    if not log:
        raise ValueError("result.log is empty: there is nothing to replay")
    time = _log_array(log, "time", None, None)
    if time.size == 0:
        raise ValueError("result.log['time'] has no samples: there is nothing to replay")
    if np.any(np.diff(time) < 0.0):
        raise ValueError("result.log['time'] must be non-decreasing")
    # Any width here; it is checked against the plant (nq + nv) once built.
    plant_state = _log_array(log, "plant_state", time.size, "nq + nv")
    optional = [
        _log_array(log, name, time.size, 3) if name in log else None
        for name in ("end_effector_position_W", "target_position_W")
    ]
    return time, plant_state, *optional


def _path_chunks(time: np.ndarray, chunk_duration: float) -> list[tuple[int, int]]:
    """(first, last) sample rows of consecutive chunks; neighbours share a
    sample so that the drawn pieces join."""
    bins = np.floor((time - time[0]) / chunk_duration).astype(np.int64)
    starts = np.flatnonzero(np.diff(bins, prepend=bins[0] - 1) != 0)
    chunks = []
    for first, following in zip(starts, [*starts[1:], time.size - 1], strict=True):
        last = max(following, first)
        chunks.append((int(first), int(last)))
    if len(chunks) > 1 and chunks[-1][0] == chunks[-1][1]:
        chunks.pop()  # a single point, already the end of the previous chunk
    return chunks


def _set_camera(meshcat: Meshcat, points: np.ndarray) -> None:
    low, high = points.min(axis=0), points.max(axis=0)
    centre = 0.5 * (low + high)
    extent = max(4.0, float(np.linalg.norm(high - low)))
    direction = np.array([-0.45, -0.8, 0.4])
    direction /= np.linalg.norm(direction)
    meshcat.SetCameraPose(centre + 1.6 * extent * direction, centre)


def write_replay(
    result, path: Path, *, meshcat: Meshcat | None = None, frame_rate: float = DEFAULT_FRAME_RATE
) -> Path:
    """Writes an offline HTML replay of a scenario run; returns ``path``.

    Args:
        result: a :class:`~saros_drake.scenarios.ScenarioResult` (its
            ``config`` and ``log``; ``log`` needs ``time`` and
            ``plant_state``, and draws ``end_effector_position_W`` and
            ``target_position_W`` when they are there).
        path: the HTML file to write (its directory is created).
        meshcat: draw into this Meshcat (it is cleared first: every path,
            the recording and any added controls; the replay stays in it
            afterwards). By default a new one on localhost.
        frame_rate: keyframes per simulated second (> 0); a denser log is
            subsampled (see :func:`replay_sample_indices`); the last sample
            is always kept.

    Raises:
        ValueError: for a log without samples, without ``plant_state``, or
            with a state that does not fit the chaser plant, naming it; for a
            bad ``frame_rate``.
    """
    rate = _checked_frame_rate(frame_rate)
    time, plant_state, p_WE, p_WT = _checked_log(result)
    config = getattr(result, "config", None)
    if not isinstance(config, SarosConfig):
        raise ValueError(f"result.config must be a SarosConfig, got {type(config).__name__}")
    html = _replay_html(config, time, plant_state, p_WE, p_WT, rate, meshcat)
    # Drake's Meshcat must be destroyed on the thread that made it (its
    # destructor aborts the process elsewhere), and the replay diagram holds
    # ours in reference cycles: left to the collector, it could be destroyed
    # in whichever thread collects next (a Dask client's, an emulator's).
    # Collected here, on this thread, now that nothing else refers to it.
    gc.collect()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(html, encoding="utf-8")
    return path


def _replay_html(config, time, plant_state, p_WE, p_WT, rate, meshcat) -> str:
    """The replay page of a checked log, drawn into ``meshcat`` (None: a
    new one of its own)."""
    # The plant first: a log that does not fit it fails before any Meshcat
    # is touched.
    builder = DiagramBuilder()
    plant, scene_graph, chaser, target = _add_replay_plant(builder, config)
    num_positions = plant.num_positions()
    num_states = num_positions + plant.num_velocities()
    if plant_state.shape[1] != num_states:
        raise ValueError(
            f"result.log['plant_state'] has {plant_state.shape[1]} columns, but the chaser "
            f"plant's state [q; v] has {num_states} ({', '.join(plant.GetStateNames())})"
        )
    if meshcat is None:
        meshcat = start_meshcat()
    else:
        meshcat.Delete()
        meshcat.Delete(MESHCAT_ROOT)
        meshcat.DeleteRecording()
        meshcat.DeleteAddedControls()
    replay = _finish_replay_diagram(builder, plant, scene_graph, chaser, target, meshcat)
    diagram, visualizer = replay.diagram, replay.visualizer

    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    visualizer_context = visualizer.GetMyContextFromRoot(context)
    quaternion = slice(
        chaser.satellite.floating_positions_start(),
        chaser.satellite.floating_positions_start() + 4,
    )

    def publish(row: int) -> None:
        q = plant_state[row, :num_positions].copy()
        q[quaternion] /= np.linalg.norm(q[quaternion])
        plant.SetPositions(plant_context, q)
        context.SetTime(time[row])
        visualizer.ForcedPublish(visualizer_context)

    # The keyframes; the lines use the same rows, so the page's size grows
    # with the number of frames, not with the log's density.
    rows = replay_sample_indices(time, rate)
    frame_times = time[rows]

    # The scene the page shows before the animation starts: the first sample,
    # the whole end-effector path faint, the travelled chunks hidden.
    meshcat.SetProperty("/Grid", "visible", False)  # no ground in orbit
    publish(0)
    chunks = []
    if p_WE is not None:
        path_points = np.ascontiguousarray(p_WE[rows])
        meshcat.SetLine(f"{END_EFFECTOR_PATH}/whole_run", path_points.T, 1.0, _WHOLE_RUN_RGBA)
        chunks = _path_chunks(frame_times, PATH_CHUNK_DURATION)
        for index, (first, last) in enumerate(chunks):
            chunk_path = f"{END_EFFECTOR_PATH}/travelled/{index:04d}"
            meshcat.SetLine(chunk_path, path_points[first : last + 1].T, 3.0, _PATH_RGBA)
            meshcat.SetProperty(chunk_path, "visible", False)
    if p_WT is not None:
        meshcat.SetObject(TARGET_POINT_PATH, Sphere(TARGET_POINT_RADIUS), _TARGET_RGBA)
        meshcat.SetTransform(TARGET_POINT_PATH, RigidTransform(p_WT[0]))
    points = [plant_state[:, quaternion.stop : quaternion.stop + 3]]
    points += [p for p in (p_WE, p_WT) if p is not None]
    _set_camera(meshcat, np.vstack(points))

    # Recorded keyframes only: the live scene keeps the first sample.
    meshcat.StartRecording(frames_per_second=rate, set_visualizations_while_recording=False)
    recording = meshcat.get_mutable_recording()
    recording.set_start_time(float(time[0]))
    for row in rows:
        publish(int(row))
    for index, (_, last) in enumerate(chunks):
        chunk_path = f"{END_EFFECTOR_PATH}/travelled/{index:04d}"
        meshcat.SetProperty(chunk_path, "visible", False, frame_times[0])
        meshcat.SetProperty(chunk_path, "visible", True, frame_times[last])
    if p_WT is not None:
        # A step at each change of target: the old point up to the keyframe
        # before the change, the new one from the change on.
        targets = p_WT[rows]
        changes = np.flatnonzero(np.any(np.diff(targets, axis=0) != 0.0, axis=1)) + 1
        keys = sorted({0, len(rows) - 1, *changes, *(changes - 1)})
        for key in keys:
            meshcat.SetTransform(TARGET_POINT_PATH, RigidTransform(targets[key]), frame_times[key])
    meshcat.StopRecording()
    recording.set_autoplay(True)
    recording.set_clamp_when_finished(True)
    meshcat.PublishRecording()

    return meshcat.StaticHtml()
