"""A run's folder, through the installed ``saros`` command: always a new one
(an earlier run is replaced only with --force), an ``--out`` that cannot
take the run refused before it starts, and no folder for a rejected run."""

import os
import re
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from saros_drake.outputs.run_files import create_run_dir

SAROS = Path(sys.executable).with_name("saros")
#: A run of a few seconds: Test 1 shortened, without the replay.
SHORT_RUN = ["run", "test1", "--duration", "1", "--no-replay"]


def _saros(args, cwd: Path, prefix=()) -> subprocess.CompletedProcess:
    """The command's outcome; ``prefix`` runs it through another command
    (setpriv)."""
    return subprocess.run(
        [*prefix, str(SAROS), *args], cwd=cwd, capture_output=True, text=True, timeout=120
    )


def _old_run(folder: Path, names=("log.csv", "protocol.md", "roll.png")) -> None:
    """A folder as an earlier run left it, its files an hour old."""
    folder.mkdir()
    for name in names:
        (folder / name).write_text(f"earlier run's {name}\n")
        os.utime(folder / name, (time.time() - 3600,) * 2)


def _snapshot(folder: Path) -> dict[str, tuple[int, int]]:
    entries = {path.name: path.stat() for path in folder.iterdir()}
    entries["."] = folder.stat()
    return {name: (stat.st_mtime_ns, stat.st_size) for name, stat in entries.items()}


def _refused(done: subprocess.CompletedProcess, *fragments: str) -> None:
    assert done.returncode == 2, done.stdout + done.stderr
    assert "Traceback" not in done.stderr
    (line,) = done.stderr.strip().splitlines()
    for fragment in fragments:
        assert fragment in line, line
    assert "running" not in done.stdout


def _listed_files(protocol: Path) -> set[str]:
    section = protocol.read_text().split("## Files\n")[1].split("\n## ")[0]
    return set(re.findall(r"\]\(([^)]+)\)", section))


def test_an_earlier_run_is_refused_without_force_and_nothing_changes(tmp_path):
    out = tmp_path / "run"
    _old_run(out)
    before = _snapshot(out)
    done = _saros([*SHORT_RUN, "--out", str(out)], tmp_path)
    _refused(done, f"--out {str(out)!r}", "--force")
    assert _snapshot(out) == before


def test_force_replaces_the_earlier_run_with_the_new_one(tmp_path):
    out = tmp_path / "run"
    # A comparison figure and a timing.csv this run does not write: gone too.
    _old_run(out, ("log.csv", "protocol.md", "attitude_error_comparison.png", "timing.csv"))
    done = _saros([*SHORT_RUN, "--out", str(out), "--force"], tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    protocol = out / "protocol.md"
    assert "**Trajectory ID:** test1" in protocol.read_text()
    assert {path.name for path in out.iterdir()} == _listed_files(protocol) | {"protocol.md"}
    assert "earlier run" not in (out / "log.csv").read_text()[:200]


def test_force_refuses_a_folder_that_holds_more_than_a_run(tmp_path):
    out = tmp_path / "notes"
    _old_run(out, ("log.csv", "my notes.txt"))
    before = _snapshot(out)
    done = _saros([*SHORT_RUN, "--out", str(out), "--force"], tmp_path)
    _refused(done, "'my notes.txt'", "nothing removed")
    assert _snapshot(out) == before


#: Each kind of --out that cannot take a run, and what the refusal says.
UNWRITABLE = {
    "a file": "is a file, not a folder",
    "under a file": "cannot create it (Not a directory)",
    "not creatable": "cannot create it (No such file or directory)",
    "read-only": "cannot write into it (Permission denied)",
}


def _unwritable_out(kind: str, base: Path) -> tuple[Path, tuple[str, ...]]:
    """An --out that cannot take a run, and the prefix to run the command with."""
    if kind == "a file":
        (base / "file").write_text("not a folder\n")
        return base / "file", ()
    if kind == "under a file":
        (base / "file").write_text("not a folder\n")
        return base / "file" / "run", ()
    if kind == "not creatable":
        return Path("/proc/saros-test/run"), ()
    folder = base / "read-only"
    folder.mkdir()
    folder.chmod(0o555)
    if os.geteuid() != 0:
        return folder, ()
    # Root writes into any folder whatever its mode (CAP_DAC_OVERRIDE):
    # root's command runs without that capability.
    setpriv = shutil.which("setpriv")
    if setpriv is None:
        pytest.skip("root, and no setpriv to drop CAP_DAC_OVERRIDE with")
    return folder, (setpriv, "--bounding-set=-dac_override", "--inh-caps=-dac_override", "--")


@pytest.mark.parametrize("kind", UNWRITABLE)
def test_saros_run_refuses_an_out_it_cannot_write_before_it_starts(kind, tmp_path):
    out, prefix = _unwritable_out(kind, tmp_path)
    done = _saros([*SHORT_RUN, "--out", str(out)], tmp_path, prefix)
    _refused(done, f"--out {str(out)!r}: {UNWRITABLE[kind]}")


@pytest.mark.parametrize("kind", ["a file", "not creatable", "read-only"])
def test_saros_hil_refuses_an_out_it_cannot_write_before_sending(kind, tmp_path):
    out, prefix = _unwritable_out(kind, tmp_path)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sink:
        sink.bind(("127.0.0.1", 0))
        epos = f"127.0.0.1:{sink.getsockname()[1]}"
        done = _saros(
            ["hil", "test6", "--epos", epos, "--duration", "1", "--out", str(out)],
            tmp_path,
            prefix,
        )
        sink.setblocking(False)
        with pytest.raises(BlockingIOError):
            sink.recv(2048)  # nothing was sent
    _refused(done, f"--out {str(out)!r}: {UNWRITABLE[kind]}")


@pytest.mark.parametrize("out", [None, "explicit"])
def test_a_run_the_config_rejects_makes_no_folder(out, tmp_path):
    # 0.1 s is shorter than test1's log period: refused by validation.
    args = ["run", "test1", "--duration", "0.1"] + (["--out", out] if out else [])
    done = _saros(args, tmp_path)
    _refused(done, "scenario.duration")
    assert list(tmp_path.iterdir()) == []  # neither runs/ nor --out


def test_saros_model_refuses_an_out_it_cannot_write(tmp_path):
    done = _saros(["model", "--out", "/proc/saros-test"], tmp_path)
    _refused(done, "--out '/proc/saros-test'")


def test_default_folders_are_new_even_within_one_second(tmp_path):
    first = create_run_dir(None, "x", root=tmp_path / "runs")
    second = create_run_dir(None, "x", root=tmp_path / "runs")
    assert first != second and first.is_dir() and second.is_dir()
