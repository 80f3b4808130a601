"""The offline Meshcat replay: self-contained, and its keyframes are the log's."""

import base64
import dataclasses
import functools
import json
import re
import shutil
import struct
import subprocess

import numpy as np
import pytest
from pydrake.geometry import Rgba, Sphere
from pydrake.math import RigidTransform

from saros_drake import make_saros_diagram, run_scenario
from saros_drake.outputs.replay import (
    DEFAULT_FRAME_RATE,
    END_EFFECTOR_PATH,
    ILLUSTRATION_PREFIX,
    TARGET_POINT_PATH,
    make_replay_diagram,
    replay_sample_indices,
    write_replay,
)
from saros_drake.scenarios import resolve_scenario
from saros_drake.visualization import start_meshcat

DURATION = 10.0  # s of test6, enough for the arm to move
BODY_PATHS = [
    f"{ILLUSTRATION_PREFIX}/chaser/{name}" for name in ("satellite", "link0", "link1", "link2")
]


# --- A minimal msgpack reader: StaticHtml() embeds each Meshcat command as a
# base64 msgpack data: URL, and msgpack is not a dependency of the project.


def _unpack(data: bytes, i: int = 0):
    b = data[i]
    i += 1
    if b <= 0x7F:
        return b, i
    if b >= 0xE0:
        return b - 0x100, i
    if 0x80 <= b <= 0x8F:
        return _unpack_map(data, i, b & 0x0F)
    if 0x90 <= b <= 0x9F:
        return _unpack_array(data, i, b & 0x0F)
    if 0xA0 <= b <= 0xBF:
        n = b & 0x1F
        return data[i : i + n].decode(), i + n
    if b in (0xC0, 0xC2, 0xC3):
        return {0xC0: None, 0xC2: False, 0xC3: True}[b], i
    if b in (0xC4, 0xC5, 0xC6, 0xD9, 0xDA, 0xDB):  # bin, str
        width = 1 << ((b - 0xC4) if b < 0xD9 else (b - 0xD9))
        n = int.from_bytes(data[i : i + width], "big")
        i += width
        raw = bytes(data[i : i + n])
        return (raw if b < 0xD9 else raw.decode()), i + n
    if b in (0xC7, 0xC8, 0xC9):  # ext 8/16/32: typed arrays
        width = 1 << (b - 0xC7)
        n = int.from_bytes(data[i : i + width], "big")
        i += width
        return ("ext", data[i], bytes(data[i + 1 : i + 1 + n])), i + 1 + n
    if 0xD4 <= b <= 0xD8:  # fixext
        n = 1 << (b - 0xD4)
        return ("ext", data[i], bytes(data[i + 1 : i + 1 + n])), i + 1 + n
    if b == 0xCA:
        return struct.unpack(">f", data[i : i + 4])[0], i + 4
    if b == 0xCB:
        return struct.unpack(">d", data[i : i + 8])[0], i + 8
    if 0xCC <= b <= 0xD3:  # uint, int
        width = 1 << ((b - 0xCC) % 4)
        value = int.from_bytes(data[i : i + width], "big", signed=b >= 0xD0)
        return value, i + width
    if b in (0xDC, 0xDD, 0xDE, 0xDF):
        width = 2 if b in (0xDC, 0xDE) else 4
        n = int.from_bytes(data[i : i + width], "big")
        reader = _unpack_array if b in (0xDC, 0xDD) else _unpack_map
        return reader(data, i + width, n)
    raise ValueError(f"msgpack type byte {b:#x} at {i - 1}")


def _unpack_array(data, i, n):
    out = []
    for _ in range(n):
        value, i = _unpack(data, i)
        out.append(value)
    return out, i


def _unpack_map(data, i, n):
    out = {}
    for _ in range(n):
        key, i = _unpack(data, i)
        out[key], i = _unpack(data, i)
    return out, i


def _commands(html: str) -> list[dict]:
    blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([^"]*)"\)', html)
    commands = []
    for blob in blobs:
        data = base64.b64decode(blob)
        command, end = _unpack(data)
        assert end == len(data)
        commands.append(command)
    return commands


def _animation(commands) -> dict[str, dict[str, list[dict]]]:
    """path -> track name -> keys, from the one set_animation command."""
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    return {
        a["path"]: {track["name"]: track["keys"] for track in a["clip"]["tracks"]}
        for a in animation["animations"]
    }


def _line_vertices(commands, path: str) -> np.ndarray:
    (command,) = [c for c in commands if c["type"] == "set_object" and c["path"] == path]
    (geometry,) = command["object"]["geometries"]
    _, _, raw = geometry["data"]["attributes"]["position"]["array"]
    return np.frombuffer(raw, dtype="<f4").reshape(-1, 3)


def _rotation_from_xyzw(q) -> np.ndarray:
    x, y, z, w = np.asarray(q) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


# --- Runs (each a fraction of a second) and one Meshcat for the module.


def _short_config(log_period: float | None = None):
    config = resolve_scenario("test6")
    config.scenario.duration = DURATION
    if log_period is not None:
        config.scenario.log_period = log_period
    return config


@functools.cache
def _short_run():
    return run_scenario(_short_config())


@functools.cache
def _dense_run():
    return run_scenario(_short_config(log_period=1.0 / 64.0))


@pytest.fixture(scope="module")
def meshcat():
    return start_meshcat()


@pytest.fixture(scope="module")
def replay(tmp_path_factory):
    """The short run written with a Meshcat of write_replay's own."""
    result = _short_run()
    path = write_replay(result, tmp_path_factory.mktemp("replay") / "sub" / "test6.html")
    html = path.read_text(encoding="utf-8")
    return result, path, html, _commands(html)


def test_the_replay_plant_has_the_logged_state_layout(meshcat):
    config = _short_config()
    replay_plant = make_replay_diagram(config, meshcat).plant
    _, saros = make_saros_diagram(config)
    assert replay_plant.GetStateNames() == saros.plant.GetStateNames()
    assert replay_plant.GetPositionNames()[:7] == [
        f"chaser_satellite_{name}" for name in ("qw", "qx", "qy", "qz", "x", "y", "z")
    ]
    assert len(replay_plant.GetStateNames()) == _short_run().log["plant_state"].shape[1] == 19


def test_replay_file_is_self_contained(replay):
    _, path, html, commands = replay
    assert path.is_file() and path.name == "test6.html"
    # The viewer bundle alone is about 2.2 MB; the keyframes come on top.
    assert path.stat().st_size > 2_000_000
    # Nothing the page needs comes from a live server: no websocket or http
    # URL to this machine, no external script, and connect() is never called.
    lowered = html.lower()
    for forbidden in (
        "ws://localhost",
        "wss://localhost",
        "ws://127.",
        "http://localhost",
        "http://127.",
        "https://localhost",
    ):
        assert forbidden not in lowered, forbidden
    assert re.search(r"localhost:\d", lowered) is None
    assert re.search(r"<script[^>]*\ssrc\s*=", lowered) is None
    (page_script,) = [block for block in html.split("</script>") if "new MeshCat.Viewer(" in block]
    assert "connect(" not in page_script and "new WebSocket(" not in page_script
    # Every command of the scene, the animation included, is embedded.
    types = {command["type"] for command in commands}
    assert {"set_object", "set_transform", "set_property", "set_animation"} <= types
    paths = {command.get("path", "") for command in commands}
    for body in BODY_PATHS:
        assert any(p.startswith(body + "/") for p in paths), body
    assert any(p.startswith(f"{ILLUSTRATION_PREFIX}/target/target_body/") for p in paths)
    assert TARGET_POINT_PATH in paths and f"{END_EFFECTOR_PATH}/whole_run" in paths


def test_keyframes_are_the_logged_states(replay):
    result, _, _, commands = replay
    log = result.log
    animation = _animation(commands)
    (options,) = [c["options"] for c in commands if c["type"] == "set_animation"]
    assert options["play"] is True
    # The log (8 Hz) is sparser than the default 16 frames/s: every sample is
    # a keyframe, at frame floor(16 t); the last one at 16 * 10 s = 160.
    frames = np.floor(log["time"] * DEFAULT_FRAME_RATE).astype(int)
    assert len(log["time"]) == 81
    for body in BODY_PATHS:
        keys = animation[body]
        assert [k["time"] for k in keys[".position"]] == frames.tolist()
        assert [k["time"] for k in keys[".quaternion"]] == frames.tolist()
        assert keys[".position"][-1]["time"] == DURATION * DEFAULT_FRAME_RATE
    # The satellite's keyframes are the logged pose ([qw qx qy qz x y z]; three.js
    # quaternions are [x y z w]).
    q_log = log["plant_state"][:, :4]
    satellite = animation[f"{ILLUSTRATION_PREFIX}/chaser/satellite"]
    positions = np.array([k["value"] for k in satellite[".position"]])
    quaternions = np.array([k["value"] for k in satellite[".quaternion"]])
    np.testing.assert_allclose(positions, log["plant_state"][:, 4:7], atol=1e-12)
    q_xyzw = np.column_stack([q_log[:, 1:], q_log[:, :1]]) / np.linalg.norm(q_log, axis=1)[:, None]
    signs = np.sign(np.sum(quaternions * q_xyzw, axis=1))[:, None]
    np.testing.assert_allclose(quaternions, signs * q_xyzw, atol=1e-12)
    # link2's keyframes put its far end (the end effector, 1 m along its x
    # axis) where the monitor logged p_WE, over the whole run.
    link2 = animation[f"{ILLUSTRATION_PREFIX}/chaser/link2"]
    p_WE = np.array(
        [
            np.asarray(p["value"]) + _rotation_from_xyzw(q["value"])[:, 0]
            for p, q in zip(link2[".position"], link2[".quaternion"], strict=True)
        ]
    )
    np.testing.assert_allclose(p_WE, log["end_effector_position_W"], atol=1e-9)
    # The arm moved: the replay is not a still picture.
    assert np.ptp(log["end_effector_position_W"], axis=0).max() > 0.1


def test_end_effector_path_and_target_point(replay):
    result, _, _, commands = replay
    log = result.log
    whole_run = _line_vertices(commands, f"{END_EFFECTOR_PATH}/whole_run")
    np.testing.assert_allclose(whole_run, log["end_effector_position_W"], atol=1e-6)
    # The travelled path grows in 1 s chunks: hidden at frame 0, shown from
    # the frame of the chunk's last sample.
    animation = _animation(commands)
    chunks = sorted(p for p in animation if p.startswith(f"{END_EFFECTOR_PATH}/travelled/"))
    assert len(chunks) == DURATION
    for index, chunk in enumerate(chunks):
        visible = animation[chunk][".visible"]
        assert [(k["time"], k["value"]) for k in visible] == [
            (0, False),
            (16 * (index + 1), True),
        ]
        vertices = _line_vertices(commands, chunk)
        np.testing.assert_allclose(
            vertices[0], log["end_effector_position_W"][8 * index], atol=1e-6
        )
        np.testing.assert_allclose(
            vertices[-1], log["end_effector_position_W"][8 * (index + 1)], atol=1e-6
        )
    # test6 keeps one target, the handle: a still marker at the logged point.
    target = animation[TARGET_POINT_PATH][".position"]
    assert [k["time"] for k in target] == [0, DURATION * DEFAULT_FRAME_RATE]
    for key in target:
        np.testing.assert_allclose(key["value"], log["target_position_W"][0])


# The page's own three.js plays its own clips: the meshcat bundle is loaded in
# node with a do-nothing DOM (no WebGL is needed for the animation mixer), the
# set_animation command decoded with the bundle's msgpack, and each clip bound
# as meshcat's animator binds it (fresh uuid, the command's loop options).
_PLAYER_JS = r"""
const fs = require("fs");
const html = fs.readFileSync(process.argv[2], "utf8");
const open = '<script type="text/javascript">';
const start = html.indexOf(open) + open.length;
const bundle = html.slice(start, html.indexOf("</script>", start));
function stub() {
  return new Proxy(function () {}, {
    get: (t, k) => (k === Symbol.toPrimitive ? () => 0 : stub()),
    set: () => true, apply: () => stub(), construct: () => stub(),
  });
}
const props = (o) => new Proxy(o, { get: (t, k) => (k in t ? t[k] : stub()) });
globalThis.self = globalThis; globalThis.window = globalThis;
globalThis.location = { href: "file:///replay.html", protocol: "file:", host: "" };
globalThis.document = props({ baseURI: "file:///replay.html", URL: "file:///replay.html" });
globalThis.navigator = props({ userAgent: "node", platform: "linux", vendor: "", language: "en" });
const scope = new Proxy({}, {
  has: (t, k) => typeof k === "string" && !["module", "exports", "define"].includes(k),
  get: (t, k) => (k === Symbol.unscopables ? undefined
                  : k in globalThis ? globalThis[k] : (globalThis[k] = stub())),
  set: (t, k, v) => { globalThis[k] = v; return true; },
});
const mod = { exports: {} };
try {
  new Function("scope", "module", "exports", "with (scope) {" + bundle + "\n}")(
    scope, mod, mod.exports);
} catch (e) { console.log(JSON.stringify({ load_error: String(e) })); process.exit(0); }
const { THREE, msgpack } = mod.exports;
let anim;
for (const m of html.matchAll(/fetch\("data:application\/octet-binary;base64,([^"]*)"\)/g)) {
  const command = msgpack.decode(Buffer.from(m[1], "base64"));
  if (command.type === "set_animation") anim = command;
}
const out = [];
for (const t of process.argv.slice(3).map(Number)) {
  const mixer = new THREE.AnimationMixer();
  const objects = {};
  for (const a of anim.animations) {
    objects[a.path] = new THREE.Object3D();
    const clip = THREE.AnimationClip.parse(a.clip);
    clip.uuid = THREE.MathUtils.generateUUID();
    const action = mixer.clipAction(clip, objects[a.path]);
    action.clampWhenFinished = anim.options.clampWhenFinished;
    action.setLoop(anim.options.loopMode, anim.options.repetitions);
    action.play();
  }
  mixer.update(t);
  const pose = (p) => [...objects[p].position.toArray(), ...objects[p].quaternion.toArray()];
  const chunks = Object.keys(objects).filter((p) => p.includes("/travelled/"));
  out.push({ t, poses: Object.fromEntries(Object.keys(objects).filter((p) => !chunks.includes(p))
                                               .map((p) => [p, pose(p)])),
             chunks_shown: chunks.filter((p) => objects[p].visible).length });
}
console.log(JSON.stringify(out));
"""


@pytest.mark.skipif(shutil.which("node") is None, reason="needs node to run the page's JavaScript")
def test_the_page_plays_the_run_in_its_own_three_js(replay, tmp_path):
    result, path, _, _ = replay
    log = result.log
    player = tmp_path / "player.js"
    player.write_text(_PLAYER_JS)
    times = [0.0, 0.5, 2.5, 4.0, 6.25, 9.875, 10.0, 25.0]
    completed = subprocess.run(
        ["node", str(player), str(path), *map(str, times)],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    played = json.loads(completed.stdout.strip().splitlines()[-1])
    if isinstance(played, dict):
        pytest.skip(f"the meshcat bundle does not load without a browser: {played['load_error']}")
    for t, frame in zip(times, played, strict=True):
        # Past the end the animation holds the last state (clampWhenFinished).
        row = min(np.searchsorted(log["time"], t), len(log["time"]) - 1)
        satellite = np.array(frame["poses"][f"{ILLUSTRATION_PREFIX}/chaser/satellite"])
        np.testing.assert_allclose(satellite[:3], log["plant_state"][row, 4:7], atol=1e-6)
        link2 = np.array(frame["poses"][f"{ILLUSTRATION_PREFIX}/chaser/link2"])
        p_WE = link2[:3] + _rotation_from_xyzw(link2[3:])[:, 0]
        np.testing.assert_allclose(p_WE, log["end_effector_position_W"][row], atol=1e-5)
        target = np.array(frame["poses"][TARGET_POINT_PATH])
        np.testing.assert_allclose(target[:3], log["target_position_W"][row], atol=1e-6)
        # One more 1 s chunk of the travelled path shows each simulated second.
        assert frame["chunks_shown"] == min(int(t), DURATION), t


def test_target_point_steps_when_the_target_changes(tmp_path, meshcat):
    result = _short_run()
    log = {name: values.copy() for name, values in result.log.items()}
    moved = log["time"] >= 5.0
    log["target_position_W"][moved] = [2.2, 1.6, 2.6]
    html = write_replay(
        dataclasses.replace(result, log=log), tmp_path / "moved.html", meshcat=meshcat
    ).read_text()
    keys = _animation(_commands(html))[TARGET_POINT_PATH][".position"]
    # Old point up to the keyframe before the change (4.875 s: frame 78),
    # the new one from 5 s (frame 80) to the end.
    assert [(k["time"], k["value"]) for k in keys] == [
        (0, [1.8, 0.0, 1.5]),
        (78, [1.8, 0.0, 1.5]),
        (80, [2.2, 1.6, 2.6]),
        (160, [2.2, 1.6, 2.6]),
    ]


def test_sample_indices():
    dense = np.arange(641) / 64.0  # 10 s at 64 Hz
    rows = replay_sample_indices(dense, 16.0)
    assert len(rows) == 10 * 16 + 1
    np.testing.assert_array_equal(rows, np.arange(0, 641, 4))
    # 10 s at 5 frames/s: 51 frames, the last one holds the last sample.
    rows = replay_sample_indices(dense, 5.0)
    assert len(rows) == 51 and rows[-1] == 640
    frames = np.floor(dense[rows] * 5.0)
    np.testing.assert_array_equal(frames, np.arange(51))
    # A log sparser than the frame rate keeps every sample.
    sparse = 3.0 + np.arange(11) * 0.3
    np.testing.assert_array_equal(replay_sample_indices(sparse, 16.0), np.arange(11))
    # A last sample inside the last frame replaces that frame's first one.
    np.testing.assert_array_equal(replay_sample_indices([0.0, 0.5, 1.0, 1.25], 1.0), [0, 3])


@pytest.mark.parametrize("frame_rate", [16.0, 5.0])
def test_dense_log_is_subsampled(tmp_path, meshcat, frame_rate):
    result = _dense_run()
    assert len(result.log["time"]) == 641
    # A Meshcat passed in is cleared first.
    meshcat.SetObject("/saros/left_over", Sphere(0.1), Rgba(1, 0, 1, 1))
    meshcat.SetObject("/drake/left_over", Sphere(0.1), Rgba(1, 0, 1, 1))
    meshcat.StartRecording(frames_per_second=64.0)
    meshcat.SetTransform("/saros/left_over", RigidTransform([0, 0, 1.0]), 100.0)
    meshcat.StopRecording()
    html = write_replay(
        result, tmp_path / "dense.html", meshcat=meshcat, frame_rate=frame_rate
    ).read_text()
    assert "left_over" not in html and meshcat.web_url() not in html
    assert not meshcat.HasPath("/saros/left_over") and not meshcat.HasPath("/drake/left_over")
    commands = _commands(html)
    (animation_command,) = [c for c in commands if c["type"] == "set_animation"]
    assert {a["clip"]["fps"] for a in animation_command["animations"]} == {frame_rate}
    keys = _animation(commands)[f"{ILLUSTRATION_PREFIX}/chaser/satellite"][".position"]
    expected_frames = int(frame_rate * DURATION) + 1
    assert [k["time"] for k in keys] == list(range(expected_frames))
    # The last keyframe is the last logged state.
    np.testing.assert_allclose(keys[-1]["value"], result.log["plant_state"][-1, 4:7], atol=1e-12)
    # The path is drawn from the keyframe rows only.
    assert len(_line_vertices(commands, f"{END_EFFECTOR_PATH}/whole_run")) == expected_frames


def _with_log(log):
    return dataclasses.replace(_short_run(), log=log)


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda log: {}, "empty"),
        (lambda log: {k: v for k, v in log.items() if k != "plant_state"}, "'plant_state'"),
        (lambda log: {k: v for k, v in log.items() if k != "time"}, "'time'"),
        (
            lambda log: {**log, "time": log["time"][:0], "plant_state": log["plant_state"][:0]},
            "no samples",
        ),
        (lambda log: {**log, "plant_state": log["plant_state"][:, :13]}, "plant_state.*19"),
        (lambda log: {**log, "plant_state": log["plant_state"][:-1]}, "plant_state"),
        (lambda log: {**log, "plant_state": log["plant_state"][:, 0]}, r"plant_state.*nq \+ nv"),
        (lambda log: {**log, "plant_state": log["plant_state"] * np.nan}, "plant_state.*finite"),
        (lambda log: {**log, "time": log["time"][::-1].copy()}, "non-decreasing"),
        (
            lambda log: {**log, "end_effector_position_W": log["end_effector_position_W"][:, :2]},
            "end_effector_position_W",
        ),
    ],
)
def test_bad_log_raises_naming_it(tmp_path, change, message):
    with pytest.raises(ValueError, match=message):
        write_replay(_with_log(change(_short_run().log)), tmp_path / "bad.html")
    assert not (tmp_path / "bad.html").exists()


@pytest.mark.parametrize("frame_rate", [0.0, -16.0, float("nan"), float("inf"), "16", None])
def test_bad_frame_rate_raises(tmp_path, frame_rate):
    with pytest.raises(ValueError, match="frame_rate"):
        write_replay(_short_run(), tmp_path / "bad.html", frame_rate=frame_rate)
