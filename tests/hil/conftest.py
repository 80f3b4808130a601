"""What the HIL tests share: the installed ``saros`` command.

The emulator and the command-line runs are started the way the README
documents them, through the ``saros`` entry point of this interpreter's
environment, so that a broken entry point fails here.
"""

import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

#: The entry point ``pip install`` put next to this interpreter.
SAROS = Path(sys.executable).with_name("saros")


def saros_command() -> list[str]:
    if not SAROS.is_file():
        pytest.fail(f"{SAROS} is missing: pip install -e '.[test]' installs the saros command")
    return [str(SAROS)]


@pytest.fixture(scope="session")
def saros() -> list[str]:
    """The command line of the installed ``saros`` command."""
    return saros_command()


class EposMock:
    """``saros epos-mock --listen 127.0.0.1:0`` as a subprocess: it binds a
    free port itself and names it on its first line of stderr (no port race),
    and answers to whoever sends it chaser states."""

    def __init__(self, log: Path, *extra: str):
        self.log = log
        self.process = subprocess.Popen(
            [*saros_command(), "epos-mock", "--listen", "127.0.0.1:0", "--log", str(log), *extra],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        line = self.process.stderr.readline()
        match = re.search(r"listening on 127\.0\.0\.1:(\d+)", line)
        if match is None:
            self.kill()
            pytest.fail(f"saros epos-mock did not start: {line}{self.process.stderr.read()}")
        self.port = int(match.group(1))

    @property
    def epos(self) -> str:
        return f"127.0.0.1:{self.port}"

    def stop(self, *, interrupt: bool = True) -> dict[str, str]:
        """Its statistics, after SIGINT (or, with ``interrupt=False``, after
        it stopped by itself at its --duration: a SIGINT then could land
        while it exits)."""
        if interrupt and self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
        out, err = self.process.communicate(timeout=20)
        assert self.process.returncode == 0, err
        return dict(line.split(": ", 1) for line in out.splitlines() if ": " in line)

    def kill(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait(timeout=10)
        for stream in (self.process.stdout, self.process.stderr):
            stream.close()


@pytest.fixture
def epos_mock(tmp_path):
    """Starts emulators (``epos_mock(*options)``); each is killed at the end
    if it did not stop."""
    started = []

    def start(*extra: str) -> EposMock:
        mock = EposMock(tmp_path / f"epos_mock_{len(started)}.csv", *extra)
        started.append(mock)
        return mock

    yield start
    for mock in started:
        mock.kill()
