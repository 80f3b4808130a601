"""SIGINT and SIGTERM during ``saros run simulation5`` (real subprocesses of
the installed command), and a run its drive aborts: every way a run stops
early still leaves a consistent set of files and a documented exit code."""

import re
import signal
import subprocess
import sys
import time
import weakref
from pathlib import Path

import numpy as np
import pytest

from saros_drake.cli_common import Interruption
from saros_drake.outputs.protocol import protocol_markdown
from saros_drake.scenarios import ABORTED, execute_scenario, resolve_scenario

SAROS = Path(sys.executable).with_name("saros")
DURATION = 320.0  # simulation5's
#: Longer than any stage of a run on a busy 2-core machine (a whole run
#: takes about 5 s here).
DEADLINE = 120.0
_RUN_LINE = re.compile(
    r"\*\*Run:\*\* (\w+)(?: at t = ([0-9.e+]+) s of ([0-9.e+]+) s)?, "
    r"([0-9.e+]+) s simulated in ([0-9.e+]+) s of wall time \(([0-9.e+]+)× real time\)"
)


class Run:
    """``saros run simulation5 --out OUT`` in the background, its output in
    files so that the test can watch it without blocking on a pipe."""

    def __init__(self, tmp_path: Path):
        self.out = tmp_path / "run"
        self._stdout = tmp_path / "stdout.txt"
        self._stderr = tmp_path / "stderr.txt"
        with self._stdout.open("w") as stdout, self._stderr.open("w") as stderr:
            self.process = subprocess.Popen(
                [str(SAROS), "run", "simulation5", "--out", str(self.out)],
                cwd=tmp_path,
                stdout=stdout,
                stderr=stderr,
            )

    def wait_for(self, ready, what: str) -> None:
        deadline = time.monotonic() + DEADLINE
        while not ready():
            if self.process.poll() is not None:
                pytest.fail(f"saros ended (exit {self.process.returncode}) before {what}")
            if time.monotonic() > deadline:
                pytest.fail(f"no {what} within {DEADLINE} s")
            time.sleep(0.005)

    def wait_for_output(self, text: str) -> None:
        self.wait_for(lambda: text in self._stdout.read_text(), repr(text))

    def send(self, signum: int) -> None:
        self.process.send_signal(signum)

    def finish(self) -> tuple[int, str, str]:
        try:
            code = self.process.wait(timeout=DEADLINE)
        except subprocess.TimeoutExpired:
            self.process.kill()
            pytest.fail(f"saros still running {DEADLINE} s after the signal")
        return code, self._stdout.read_text(), self._stderr.read_text()


@pytest.fixture
def run(tmp_path):
    started = Run(tmp_path)
    yield started
    if started.process.poll() is None:
        started.process.kill()
        started.process.wait()


def _handles_sigterm(pid: int) -> bool:
    """Whether the process catches SIGTERM: Python does not by default, so
    then the command's own handlers are in place."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("SigCgt:"):
            return bool(int(line.split()[1], 16) & (1 << (signal.SIGTERM - 1)))
    return False


def _consistent_files(out: Path) -> str:
    """The protocol's text, once it is checked that the folder holds exactly
    the files the protocol lists (and nothing half-written)."""
    protocol = (out / "protocol.md").read_text()
    section = protocol.split("## Files\n")[1].split("\n## ")[0]
    listed = set(re.findall(r"\]\(([^)]+)\)", section))
    assert {path.name for path in out.iterdir()} == listed | {"protocol.md"}
    return protocol


def _assert_interrupted(code, stdout, stderr, out: Path, name: str) -> float:
    """The checks every interrupted run passes; returns the time it reached."""
    assert code == 128 + getattr(signal, name), stdout + stderr
    assert "Traceback" not in stderr
    protocol = _consistent_files(out)
    status, reached, duration, simulated, wall, factor = _RUN_LINE.search(protocol).groups()
    assert status == "INTERRUPTED" and float(duration) == DURATION
    reached = float(reached)
    assert 0.0 < reached < DURATION and float(simulated) == reached
    # The true real-time factor: of what was simulated, not of 320 s (the
    # wall time is printed to 0.01 s, the factor to 3 digits, and each
    # rounding goes either way: 82 s in 0.4255 s prints as 0.43 s and 193,
    # above 82 / 0.425).
    wall = float(wall)
    low, high = reached / (wall + 0.005), reached / max(wall - 0.005, 1e-3)
    assert low * 0.99 <= float(factor) <= high * 1.01
    assert f"interrupted ({name})" in protocol and "[x] FATAL" in protocol
    assert "| not evaluated |" in protocol and "**FAIL**" not in protocol
    # The log goes up to where the run stopped.
    assert np.load(out / "log.npz")["time"][-1] == pytest.approx(reached)
    assert f"INTERRUPTED: outputs in {out}/" in stdout
    return reached


def test_sigint_while_the_diagram_is_built_stops_after_the_first_second(run):
    # "running" is printed just before the diagram is built: the signal
    # comes before any simulated time has passed, and the run stops after
    # the first second (the first poll) with its files.
    run.wait_for_output("running simulation5")
    run.send(signal.SIGINT)
    reached = _assert_interrupted(*run.finish(), run.out, "SIGINT")
    assert reached < 30.0


@pytest.mark.parametrize("name", ["SIGINT", "SIGTERM"])
def test_a_signal_while_simulating_stops_there_with_every_file(run, name):
    run.wait_for_output("running simulation5")
    time.sleep(0.5)  # about a third into the simulation here
    run.send(getattr(signal, name))
    _assert_interrupted(*run.finish(), run.out, name)


def test_sigint_before_the_run_starts_writes_nothing(run):
    run.wait_for(lambda: _handles_sigterm(run.process.pid), "signal handlers")
    run.send(signal.SIGINT)
    code, stdout, stderr = run.finish()
    assert code == 130 and "Traceback" not in stderr
    assert stderr.strip().splitlines()[-1] == (
        "saros run: SIGINT before the run started: nothing written"
    )
    assert not run.out.exists()


def test_sigint_while_writing_leaves_the_complete_run(run):
    # log.csv is the first file in place; the figures and the replay follow.
    run.wait_for(lambda: (run.out / "log.csv").exists(), "log.csv")
    run.send(signal.SIGINT)
    code, stdout, stderr = run.finish()
    assert code == 130 and "Traceback" not in stderr
    protocol = _consistent_files(run.out)
    assert _RUN_LINE.search(protocol).group(1) == "COMPLETED"
    assert "[x] Pass" in protocol and "replay.html" in protocol
    assert "SIGINT came after the simulation's end: the run is complete" in stdout


def test_a_second_sigint_stops_at_once(run):
    run.wait_for(lambda: (run.out / "log.csv").exists(), "log.csv")
    run.send(signal.SIGINT)
    time.sleep(0.2)
    run.send(signal.SIGINT)
    code, stdout, stderr = run.finish()
    assert code == 130 and "Traceback" not in stderr
    last_line = stderr.strip().splitlines()[-1]
    assert last_line.startswith("saros run: stopped at once by a second SIGINT: no protocol.md")
    names = {path.name for path in run.out.iterdir()}
    assert "protocol.md" not in names
    assert not [name for name in names if name.startswith(".")]  # no temporary left
    # What is there is whole.
    assert np.load(run.out / "log.npz")["time"][-1] == DURATION


def test_a_run_its_drive_aborts_is_aborted_and_judged_as_far_as_it_got():
    def drive(simulator, scenario, duration):
        simulator.AdvanceTo(25.0)
        return "aborted: the test's policy"

    result, _ = execute_scenario(resolve_scenario("simulation5"), drive=drive)
    assert result.stopped == ABORTED and result.sim_time == 25.0 and not result.passed
    assert result.error == "simulation stopped at t = 25 s of 320 s: aborted: the test's policy"
    judged = {c.name: c for c in result.criteria}
    # Test 1's window (0 to 20 s) was reached; Test 2's (to 100 s) was not.
    assert judged["Test 1: attitude unchanged"].evaluated
    assert judged["Test 1: attitude unchanged"].passed
    assert not judged["Test 2: command reached"].evaluated
    protocol = protocol_markdown(result, {})
    status, reached, duration, simulated, wall, factor = _RUN_LINE.search(protocol).groups()
    assert (status, float(reached), float(duration)) == ("ABORTED", 25.0, DURATION)
    assert float(factor) == pytest.approx(25.0 / result.wall_time, rel=0.01)
    assert "SEVERE" not in protocol.split("**Error Classification:**")[0]


def test_a_second_signal_in_a_finaliser_still_stops_at_once(capsys):
    """Python runs a signal handler wherever the main thread is. In a weakref
    callback (matplotlib's transforms have them; a second Ctrl-C while a run
    wrote its figures landed there) the handler's KeyboardInterrupt cannot
    propagate: Python printed it with a traceback and dropped it. It is
    raised in the code that runs next instead, and nothing is printed."""

    class Thing:
        pass

    def callback(_):
        signal.raise_signal(signal.SIGINT)  # the second signal, in here

    def handlers():
        return {signum: signal.getsignal(signum) for signum in Interruption.SIGNALS}

    # What was there before, not Python's default: a process started in the
    # background of a script inherits SIGINT ignored, and Python keeps that.
    before = handlers()
    with pytest.raises(KeyboardInterrupt), Interruption() as interruption:
        signal.raise_signal(signal.SIGINT)  # the first: only recorded
        assert interruption.reason() == "SIGINT"
        thing = Thing()
        reference = weakref.ref(thing, callback)
        del thing  # the callback runs here
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline:
            time.sleep(0.01)
    assert reference() is None
    assert "Traceback" not in capsys.readouterr().err
    assert handlers() == before
