"""Malformed scenario files (issue 13): each is refused by ``load_config``
and by ``saros run FILE`` with one short line naming the problem, without
hanging, a traceback, a memory spike or a run folder.

The corpus is generated here, in tmp_path: some of its files are megabytes
or expand to gigabytes, which do not belong in the repository.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from saros_drake.config import ConfigError, load_config

SAROS = Path(sys.executable).parent / "saros"
# Hang guards, not speed targets (those live in `saros bench`): a file
# that expands unchecked (the bomb below is 9**9 entries) takes minutes and
# gigabytes, so a refusal that takes longer than this is no refusal, on
# however busy a machine.
LOAD_HANG_LIMIT = 30.0  # s, for load_config to refuse a file
COMMAND_HANG_LIMIT = 60.0  # s, for the command, most of it importing Drake
MEMORY_LIMIT_KB = 500 * 1024  # peak resident memory of the command
MESSAGE_LIMIT = 300  # characters, whatever the file holds


def _bomb() -> str:
    """A 'billion laughs' in attitude_control.kp: nine levels of nine
    aliases each, 9**9 = 387 million numbers once expanded, in 1 KB."""
    lines = ["_laughs:", "  - &l0 [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]"]
    for level in range(1, 9):
        lines.append(f"  - &l{level} [{', '.join([f'*l{level - 1}'] * 9)}]")
    lines += ["attitude_control:", "  kp: *l8"]
    return "\n".join(lines) + "\n"


def _merge_bomb() -> str:
    """The same growth through merge keys: each mapping merges the last
    one twice over under new keys."""
    lines = ["_maps:", "  - &m0 {a: 1, b: 1}"]
    for level in range(1, 30):
        lines.append(f"  - &m{level} {{x: *m{level - 1}, y: *m{level - 1}}}")
    lines += ["scenario:", "  <<: *m29"]
    return "\n".join(lines) + "\n"


# name: (file name, bytes of the file, fragments the one-line message must
# hold). The fragments name the problem (and where it is, when it is in
# the file).
CORPUS = {
    "latin-1": (
        "latin1.yaml",
        "scenario:\n  name: caf\xe9\n".encode("latin-1"),
        ["latin1.yaml", "UTF-8", "line 2"],
    ),
    "utf-16": (
        "utf16.yaml",
        "scenario:\n  name: test\n".encode("utf-16"),
        ["utf16.yaml", "UTF-8", "UTF-16"],
    ),
    "utf-16 without a byte-order mark": (
        "utf16le.yaml",
        "scenario:\n  name: test\n".encode("utf-16-le"),
        ["utf16le.yaml", "UTF-8"],
    ),
    "binary": ("binary.yaml", bytes(range(256)) * 4, ["binary.yaml", "UTF-8"]),
    "5000-deep flow sequences": (
        "deep.yaml",
        ("scenario:\n  name: " + "[" * 5000 + "]" * 5000 + "\n").encode(),
        ["deep.yaml", "nest", "line 2"],
    ),
    "5000-deep flow mappings": (
        "deep_maps.yaml",
        ("plant: " + "{a: " * 5000 + "1" + "}" * 5000 + "\n").encode(),
        ["deep_maps.yaml", "nest"],
    ),
    "a YAML bomb in kp": ("bomb.yaml", _bomb().encode(), ["bomb.yaml", "alias"]),
    "a merge-key bomb": ("merge_bomb.yaml", _merge_bomb().encode(), ["merge_bomb.yaml", "alias"]),
    "a recursive alias": (
        "recursive.yaml",
        b"attitude_control:\n  kp: &kp [1.0, *kp, 1.0]\n",
        ["recursive.yaml", "alias", "kp"],
    ),
    "an undefined alias": (
        "undefined.yaml",
        b"attitude_control:\n  kp: *nowhere\n",
        ["undefined.yaml", "alias", "line 2"],
    ),
    "a 2 MB file": (
        "big.yaml",
        ("scenario:\n  description: '" + "x" * (2 * 1024 * 1024) + "'\n").encode(),
        ["big.yaml", "MB"],
    ),
    "duplicate keys": (
        "duplicate.yaml",
        b"scenario:\n  duration: 2.0\n  name: dup\n  duration: 1.0e6\n",
        ["duplicate.yaml", "duplicate key", "duration", "line 4", "line 2"],
    ),
    "duplicate sections": (
        "duplicate_sections.yaml",
        b"simulator:\n  accuracy: 1.0e-6\nscenario:\n  name: x\nsimulator:\n  accuracy: 1.0e-3\n",
        ["duplicate_sections.yaml", "duplicate key", "simulator", "line 5", "line 1"],
    ),
    "a duplicate key in a flow mapping": (
        "duplicate_flow.yaml",
        b"scenario:\n  events:\n    - {time: 1.0, robot: true, time: 2.0}\n",
        ["duplicate_flow.yaml", "duplicate key", "time", "line 3"],
    ),
    "a long unknown key": (
        "long_key.yaml",
        ("scenario:\n  " + "k" * 1000 + ": 1\n").encode(),  # YAML keys stop at 1024
        ["long_key.yaml", "unknown key", "scenario.kkk"],
    ),
    "a long bad value": (
        "long_value.yaml",
        ("simulator:\n  integration_scheme: " + "x" * 100_000 + "\n").encode(),
        ["long_value.yaml", "simulator.integration_scheme", "xxx"],
    ),
    "a long list of strings for a vector": (
        "long_list.yaml",
        ("attitude_control:\n  kp: [" + ", ".join(["abc"] * 20_000) + "]\n").encode(),
        ["long_list.yaml", "attitude_control.kp[0]"],
    ),
    "a list for a document": ("list.yaml", b"- 1\n- 2\n", ["list.yaml", "mapping"]),
    "a scalar for a section": ("scalar.yaml", b"plant: 3\n", ["scalar.yaml", "plant", "mapping"]),
    "bad YAML": ("syntax.yaml", b"scenario: [\n", ["syntax.yaml", "YAML"]),
    "a tab indent": ("tab.yaml", b"scenario:\n\tname: x\n", ["tab.yaml", "YAML", "line 2"]),
    "a tiny log period": (
        "log_period.yaml",
        b"scenario:\n  log_period: 1.0e-6\n",
        ["log_period.yaml", "scenario.log_period", "1e-06"],
    ),
    "a bogus integration scheme": (
        "scheme.yaml",
        b"simulator:\n  integration_scheme: bogus\n",
        ["scheme.yaml", "simulator.integration_scheme", "bogus"],
    ),
    "a key that moved to simulator": (
        "moved.yaml",
        b"plant:\n  accuracy: 1.0e-6\n",
        ["moved.yaml", "plant.accuracy is now simulator.accuracy"],
    ),
    "a Drake field that is not a scenario key": (
        "drake_field.yaml",
        b"plant:\n  penetration_allowance: 1.0e-3\n",
        ["drake_field.yaml", "plant.penetration_allowance", "MultibodyPlantConfig", "time_step"],
    ),
    "a scalar for a Drake section": (
        "scalar_simulator.yaml",
        b"simulator: 3\n",
        ["scalar_simulator.yaml", "simulator", "mapping"],
    ),
    "degrees given as a scalar": (
        "deg_scalar.yaml",
        b"initial_state:\n  attitude: {deg: 10}\n",
        ["deg_scalar.yaml", "initial_state.attitude.deg must be a list", "10"],
    ),
    "degrees in another unit": (
        "grad.yaml",
        b"target:\n  attitude: {grad: [1, 2, 3]}\n",
        ["grad.yaml", "target.attitude must be a list in rad or {deg: [...]}", "grad"],
    ),
    "a degree that is text": (
        "deg_text.yaml",
        b"scenario:\n  events:\n    - {time: 1.0, attitude_command: {deg: [10, ten, 0]}}\n",
        ["deg_text.yaml", "scenario.events[0].attitude_command.deg[1] must be a number", "ten"],
    ),
    "a degree that is not finite": (
        "deg_inf.yaml",
        b"joint_trajectory:\n  max_position: {deg: [180, .inf, 180]}\n",
        ["deg_inf.yaml", "joint_trajectory.max_position.deg[1]", "finite"],
    ),
    "degrees outside the joint limits": (
        "deg_limits.yaml",
        b"initial_state:\n  joint_positions: {deg: [0, -40, 0]}\n",
        ["deg_limits.yaml", "initial_state.joint_positions[1]", "outside the joint limits"],
    ),
    "a bool for a number": (
        "bool.yaml",
        b"attitude_control:\n  kp: [45.0, true, 45.0]\n",
        ["bool.yaml", "attitude_control.kp[1]", "True"],
    ),
}


@pytest.fixture
def corpus_file(tmp_path, request):
    name, data, fragments = CORPUS[request.param]
    path = tmp_path / name
    path.write_bytes(data)
    return path, fragments


def _assert_message(message: str, fragments):
    assert "\n" not in message.strip(), message
    assert len(message) <= MESSAGE_LIMIT, f"{len(message)} characters: {message[:500]}"
    for fragment in fragments:
        assert fragment in message, message


def _assert_refused_by_load_config(path: Path, fragments):
    start = time.perf_counter()
    with pytest.raises(ConfigError) as raised:
        load_config(path)
    elapsed = time.perf_counter() - start
    _assert_message(str(raised.value), fragments)
    assert elapsed < LOAD_HANG_LIMIT, f"{elapsed:.2f} s"


# Runs a command and writes its peak resident memory (KB) to a file. A
# child's maxrss counts the memory of the process it was forked from until
# it execs, so the command is forked from this small launcher, not from
# pytest (which holds Drake and the test's data).
_LAUNCHER = """
import os, sys
pid = os.fork()
if pid == 0:
    os.execv(sys.argv[2], sys.argv[2:])
_, status, usage = os.wait4(pid, 0)
with open(sys.argv[1], "w") as file:
    file.write(str(usage.ru_maxrss))
sys.exit(os.waitstatus_to_exitcode(status))
"""


def _saros(args, cwd: Path) -> tuple[int, str, int]:
    """Runs the installed ``saros`` command in ``cwd``: (exit code, stderr,
    peak resident memory in KB); killed after the hang limit."""
    memory_path = cwd.parent / "maxrss.txt"
    process = subprocess.Popen(
        [sys.executable, "-c", _LAUNCHER, str(memory_path), str(SAROS), *args],
        cwd=cwd,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,  # its own process group, to kill it whole
    )
    try:
        _, stderr = process.communicate(timeout=COMMAND_HANG_LIMIT)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.communicate()
        pytest.fail(f"saros {' '.join(args)} still running after {COMMAND_HANG_LIMIT} s")
    err = stderr.decode(errors="replace")
    return process.returncode, err, int(memory_path.read_text())


def _assert_refused_by_the_command(path: Path, fragments, tmp_path: Path):
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    code, err, memory = _saros(["run", str(path)], cwd)
    assert code == 2, err
    assert "Traceback" not in err, err
    assert err.startswith("saros run: error: "), err
    assert err.endswith("\n") and err.count("\n") == 1, err
    _assert_message(err.removeprefix("saros run: error: ").rstrip("\n"), fragments)
    assert memory < MEMORY_LIMIT_KB, f"{memory / 1024:.0f} MB"
    leftovers = sorted(p.name for p in cwd.iterdir())
    assert leftovers == [], f"left behind: {leftovers}"


@pytest.mark.parametrize("corpus_file", list(CORPUS), indirect=True)
def test_load_config_refuses(corpus_file):
    _assert_refused_by_load_config(*corpus_file)


@pytest.mark.parametrize("corpus_file", list(CORPUS), indirect=True)
def test_saros_run_refuses(corpus_file, tmp_path):
    _assert_refused_by_the_command(*corpus_file, tmp_path)


# Paths that are not a readable scenario file, with what the message says.
@pytest.mark.parametrize(
    "make, fragments",
    [
        (lambda p: p.mkdir(), ["x.yaml", "is a directory"]),
        (lambda p: None, ["x.yaml", "no such scenario file"]),
        (lambda p: os.mkfifo(p), ["x.yaml", "not a regular file"]),
    ],
    ids=["directory", "missing", "fifo"],
)
def test_a_path_that_is_not_a_file(tmp_path, make, fragments):
    path = tmp_path / "x.yaml"
    make(path)
    _assert_refused_by_load_config(path, fragments)
    _assert_refused_by_the_command(path, fragments, tmp_path)


def test_the_path_must_be_a_path():
    with pytest.raises(TypeError, match="path"):
        load_config(None)


# YAML 1.2 floats: what a user types as a number is one, in every field.
@pytest.mark.parametrize(
    "text, expected",
    [
        ("1.0e3", 1000.0),
        ("1e3", 1000.0),
        ("1E3", 1000.0),
        ("+1.5e2", 150.0),
        ("2.5e+1", 25.0),
        ("6.0e1", 60.0),
        ("100", 100.0),
        ("1000.", 1000.0),
    ],
)
def test_yaml_1_2_floats_are_numbers(tmp_path, text, expected):
    path = tmp_path / "floats.yaml"
    path.write_text(
        f"scenario:\n  duration: {text}\n  log_period: 1.25e-1\n"
        f"attitude_control:\n  kp: [{text}, 4.5e1, 45]\n"
    )
    config = load_config(path)
    assert config.scenario.duration == expected
    assert config.scenario.log_period == 0.125
    assert config.attitude_control.kp == [expected, 45.0, 45.0]


def test_a_float_key_is_still_a_string_where_a_string_is_expected(tmp_path):
    # "1e3" is a number now, so a string field must say so rather than take
    # it silently; quoted, it is the string.
    path = tmp_path / "note.yaml"
    path.write_text("scenario:\n  name: 1e3\n")
    with pytest.raises(ConfigError, match="scenario.name"):
        load_config(path)
    path.write_text("scenario:\n  name: '1e3'\n")
    assert load_config(path).scenario.name == "1e3"


def test_aliases_within_bounds_are_accepted(tmp_path):
    # Drake's own idiom: an anchor under a private key, used twice.
    path = tmp_path / "alias.yaml"
    path.write_text(
        "_gains: &gains [45.0, 45.0, 45.0]\n"
        "_servo: &servo {kp: [180.0, 100.0, 20.0], feedforward: true}\n"
        "attitude_control:\n  kp: *gains\n  ki: [0.1, 0.1, 0.1]\n"
        "joint_servo:\n  <<: *servo\n  kd: [240.0, 150.0, 20.0]\n"
    )
    config = load_config(path)
    assert config.attitude_control.kp == [45.0, 45.0, 45.0]
    assert config.joint_servo.kp == [180.0, 100.0, 20.0]


def test_a_utf8_file_with_a_byte_order_mark_is_read(tmp_path):
    path = tmp_path / "bom.yaml"
    path.write_bytes("scenario:\n  name: café\n".encode("utf-8-sig"))
    assert load_config(path).scenario.name == "café"


def test_an_accepted_file_runs_through_the_command(tmp_path):
    """The 1.0e3 that YAML 1.1 read as a string: the command takes the file
    (shortened to 1 s to keep the test quick)."""
    path = tmp_path / "float.yaml"
    path.write_text("scenario:\n  name: floats\n  duration: 1.0e3\n  log_period: 1.25e-1\n")
    assert load_config(path).scenario.duration == 1000.0
    out = tmp_path / "out"
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    code, err, _ = _saros(
        ["run", str(path), "--duration", "1", "--out", str(out), "--no-replay"], cwd
    )
    assert code == 0, err
    assert (out / "protocol.md").is_file()
