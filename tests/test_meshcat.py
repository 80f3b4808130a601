"""`saros run --meshcat`: one Meshcat server, paced at real time, kept until
Enter; batch runs say nothing about Meshcat. Through the installed command."""

import logging
import os
import pty
import queue
import re
import subprocess
import sys
import threading
import urllib.request
from pathlib import Path

import nbformat
import pytest
from pydrake.geometry import Meshcat, MeshcatParams

from saros_drake.visualization import LISTENING_MESSAGE, MeshcatLink, start_meshcat

SAROS = Path(sys.executable).with_name("saros")
NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("0*.ipynb"))
#: Half a second of Test 1: short, and still a whole run with a replay.
SHORT = ["run", "test1", "--duration", "0.5"]
#: Only a guard against a hung command, never a measure of speed.
TIMEOUT = 180.0
URL = re.compile(r"http://localhost:(\d+)")


def _listening_ports(pid: int) -> set[int]:
    """The TCP ports process ``pid`` listens on (Linux /proc)."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    ports = set()
    for table in ("tcp", "tcp6"):
        with open(f"/proc/{pid}/net/{table}") as lines:
            next(lines)
            for line in lines:
                fields = line.split()
                if fields[3] == "0A" and fields[9] in inodes:  # 0A: LISTEN
                    ports.add(int(fields[1].rsplit(":", 1)[1], 16))
    return ports


def _meshcat_lines(output: str, tmp_path: Path) -> list[str]:
    """The lines that speak of Meshcat (the test's own folder, whose name
    may say "meshcat", left out)."""
    output = output.replace(str(tmp_path), "TMP")
    return [line for line in output.splitlines() if "meshcat" in line.lower()]


def test_start_meshcat_drops_only_drakes_listening_line(caplog):
    caplog.set_level(logging.INFO, logger="drake")
    quiet = start_meshcat()
    assert not [r for r in caplog.records if r.getMessage().startswith(LISTENING_MESSAGE)]
    # The negative control: Drake's own constructor still says it, so the
    # capture above would have seen the line.
    loud = Meshcat(MeshcatParams(host="localhost"))
    said = [r.getMessage() for r in caplog.records if r.getMessage().startswith(LISTENING_MESSAGE)]
    assert said == [f"{LISTENING_MESSAGE} at {loud.web_url()}"]
    assert quiet.port() != loud.port()
    assert logging.getLogger("drake").filters == []


def test_a_batch_run_says_nothing_about_meshcat(tmp_path):
    out = tmp_path / "out"
    done = subprocess.run(
        [str(SAROS), *SHORT, "--out", str(out)],
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
    )
    assert done.returncode in (0, 1), done.stderr
    # The replay was written through a Meshcat of its own, silently.
    assert (out / "replay.html").stat().st_size > 1_000_000
    assert _meshcat_lines(done.stdout + done.stderr, tmp_path) == []


def test_meshcat_without_a_terminal_names_the_recording(tmp_path):
    out = tmp_path / "out"
    done = subprocess.run(
        [str(SAROS), *SHORT, "--meshcat", "--realtime-rate", "0", "--out", str(out)],
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
    )
    assert done.returncode in (0, 1), done.stderr
    assert LISTENING_MESSAGE not in done.stderr
    lines = done.stdout.splitlines()
    assert len([line for line in lines if URL.search(line)]) == 1
    assert "(not paced)" in lines[0]
    assert lines[-1].endswith(f"the recording is in {out / 'replay.html'}")


def test_meshcat_serves_one_server_paced_and_kept_until_enter(tmp_path):
    out = tmp_path / "out"
    terminal, stdin = pty.openpty()
    process = subprocess.Popen(
        [str(SAROS), *SHORT, "--meshcat", "--out", str(out)],
        stdin=stdin,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    os.close(stdin)
    lines: queue.Queue = queue.Queue()

    def read() -> None:
        for line in process.stdout:
            lines.put(line)
        lines.put(None)  # the end of its output

    threading.Thread(target=read, daemon=True).start()
    seen = []
    try:
        while not (seen and "press Enter" in seen[-1]):
            try:
                line = lines.get(timeout=TIMEOUT)
            except queue.Empty:
                line = None
            assert line is not None, "no prompt:\n" + "".join(seen)
            seen.append(line)
        text = "".join(seen)
        urls = {match.group(0) for match in URL.finditer(text)}
        assert len(urls) == 1, text
        (url,) = urls
        port = int(URL.search(url).group(1))
        # While it waits: one server, the run's, and it holds the replay
        # (the page it serves at /download is replay.html, byte for byte).
        assert _listening_ports(process.pid) == {port}
        with urllib.request.urlopen(f"{url}/download", timeout=60) as page:
            assert page.read() == (out / "replay.html").read_bytes()
        # Paced at real time by default (a busy machine only makes it slower).
        factor = float(re.search(r"\(([0-9.e+-]+)x real time\)", text).group(1))
        # Paced: about 1x (Drake's pacing lets a step end a little ahead of
        # the wall clock: 1.002x measured on drake 1.58); unpaced it was 56x.
        assert factor <= 1.1, text
        assert "(paced at 1x real time)" in text
        os.write(terminal, b"\n")
        assert process.wait(timeout=TIMEOUT) in (0, 1), text
        rest = "".join(iter(lambda: lines.get(timeout=TIMEOUT) or "", ""))
    finally:
        os.close(terminal)
        if process.poll() is None:
            process.kill()
            process.wait()
    assert LISTENING_MESSAGE not in text + rest
    assert len(_meshcat_lines(text, tmp_path)) == 2  # the URL line and the prompt


def test_help_states_the_meshcat_default():
    done = subprocess.run(
        [str(SAROS), "run", "--help"], capture_output=True, text=True, timeout=TIMEOUT
    )
    help_text = " ".join(done.stdout.split())
    assert "paced at real time unless --realtime-rate" in help_text
    assert "stays up until Enter" in help_text


def test_the_link_is_the_url():
    link = MeshcatLink("http://localhost:7003")
    assert link._repr_html_() == (
        'Meshcat: <a href="http://localhost:7003" target="_blank">http://localhost:7003</a>'
    )
    assert repr(link) == "Meshcat: http://localhost:7003"
    assert MeshcatLink('http://x/"a"&b')._repr_html_().count("&quot;a&quot;&amp;b") == 2


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.name)
def test_each_notebook_shows_its_meshcat_as_a_link(path):
    """The cell that starts a notebook's Meshcat prints its URL and ends in
    the link (tests/test_notebooks.py executes them)."""
    cells = [cell.source for cell in nbformat.read(path, as_version=4).cells]
    starts = [source for source in cells if "= start_meshcat()" in source]
    assert len(starts) == 1, path.name
    lines = starts[0].splitlines()
    assert "print(meshcat.web_url())" in lines
    assert lines[-1].startswith("meshcat_link(meshcat)")
