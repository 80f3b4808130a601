"""Bad input to `saros hil` and `saros epos-mock`, through the installed
command: every option, checked before anything is sent, rejected with exit
code 2 and one line naming the option and its value, without a traceback,
within a few seconds."""

import select
import socket
import subprocess
import time

import pytest

#: (command line after `saros`, what the one line must name). Values that
#: need the test's own sockets or files: BUSY (a UDP port bound here), SINK
#: (where a chaser state would land), SHORT_KEY, NO_DIR (a path under a file).
HIL_CASES = [
    (["hil", "no-such-scenario"], "no-such-scenario"),
    (["hil", "--epos", "nohostport"], "--epos"),
    (["hil", "--epos", "127.0.0.1:99999"], "--epos"),
    (["hil", "--epos", "127.0.0.1:x"], "--epos"),
    (["hil", "--epos", "127.0.0.1:0"], "--epos"),
    (["hil", "--epos", "no-such-host.invalid:25000"], "--epos"),
    (["hil", "--epos", "192.0.2.77:25000"], "--epos"),  # not reachable from loopback
    (["hil", "--epos"], "--epos"),
    (["hil", "--epos", "SINK", "--listen", "127.0.0.1:BUSY"], "--listen"),
    (["hil", "--epos", "SINK", "--listen", "no-such-host.invalid:1"], "--listen"),
    (["hil", "--epos", "SINK", "--listen", "127.0.0.1:70000"], "--listen"),
    (["hil", "--epos", "SINK", "--listen", "10.255.255.1:0"], "--listen"),  # not ours
    (["hil", "--epos", "SINK", "--peer", ":1"], "--peer"),
    (["hil", "--epos", "SINK", "--peer", "no-such-host.invalid"], "--peer"),
    (["hil", "--epos", "SINK", "--interface", "127.0.0.1:5"], "--interface"),
    (["hil", "--epos", "SINK", "--interface", "no-such-host.invalid"], "--interface"),
    (["hil", "--epos", "SINK", "--interface", "10.255.255.1"], "--interface"),
    (["hil", "--epos", "SINK", "--key-file", "missing-key"], "--key-file"),
    (["hil", "--epos", "SINK", "--key-file", "SHORT_KEY"], "--key-file"),
    (["hil", "--epos", "SINK", "--duration", "-1"], "--duration"),
    (["hil", "--epos", "SINK", "--duration", "nan"], "--duration"),
    (["hil", "--epos", "SINK", "--duration", "inf"], "--duration"),
    (["hil", "--epos", "SINK", "--duration", "0"], "--duration"),
    (["hil", "--epos", "SINK", "--duration", "soon"], "--duration"),
    (["hil", "--epos", "SINK", "--out", "NO_DIR"], "--out"),
    (["hil", "--epos", "SINK", "--set", "hil.miss_policy=never"], "hil.miss_policy"),
    (["hil", "--epos", "SINK", "--set", "hil.abort_after_misses=0"], "hil.abort_after_misses"),
    (["hil", "--epos", "SINK", "--set", "hil.no_such_key=1"], "no_such_key"),
    (["hil", "--epos", "SINK", "--set", "hil.rate"], "--set"),
    (["hil", "--epos", "SINK", "--bogus"], "--bogus"),
]
MOCK_CASES = [
    (["epos-mock", "--listen", "127.0.0.1:BUSY"], "--listen"),
    (["epos-mock", "--listen", "nohostport"], "--listen"),
    (["epos-mock", "--listen", "no-such-host.invalid:25000"], "--listen"),
    (["epos-mock", "--listen", "127.0.0.1:70000"], "--listen"),
    (["epos-mock", "--reply", "127.0.0.1:0"], "--reply"),
    (["epos-mock", "--reply", "127.0.0.1:x"], "--reply"),
    (["epos-mock", "--rate", "0"], "--rate"),
    (["epos-mock", "--rate", "-1"], "--rate"),
    (["epos-mock", "--rate", "nan"], "--rate"),
    (["epos-mock", "--rate", "1e6"], "--rate"),
    (["epos-mock", "--rate"], "--rate"),
    (["epos-mock", "--target", "1,2"], "--target"),
    (["epos-mock", "--target", "1,2,nan"], "--target"),
    (["epos-mock", "--target-script", "missing.csv"], "--target-script"),
    (["epos-mock", "--max-speed", "-1"], "--max-speed"),
    (["epos-mock", "--max-acceleration", "nan"], "--max-acceleration"),
    (["epos-mock", "--max-angular-speed", "0"], "--max-angular-speed"),
    (["epos-mock", "--latency", "-0.1"], "--latency"),
    (["epos-mock", "--latency", "nan"], "--latency"),
    (["epos-mock", "--duration", "-1"], "--duration"),
    (["epos-mock", "--duration", "nan"], "--duration"),
    (["epos-mock", "--duration", "0"], "--duration"),
    (["epos-mock", "--log", "NO_DIR"], "--log"),
    (["epos-mock", "--key-file", "missing-key"], "--key-file"),
    (["epos-mock", "--key-file", "SHORT_KEY"], "--key-file"),
    (["epos-mock", "--drop", "0"], "--drop"),
    (["epos-mock", "--duplicate", "x"], "--duplicate"),
    (["epos-mock", "--reorder", "1.5"], "--reorder"),
    (["epos-mock", "--corrupt", "-2"], "--corrupt"),
    (["epos-mock", "--delay", "3"], "--delay"),
    (["epos-mock", "--delay", "3:-1"], "--delay"),
    (["epos-mock", "--delay", "3:nan"], "--delay"),
    (["epos-mock", "--delay", "0:0.1"], "--delay"),
    (["epos-mock", "--silent-after", "-1"], "--silent-after"),
    (["epos-mock", "--silent-after", "nan"], "--silent-after"),
    (["epos-mock", "--silent-for", "1"], "--silent-for"),
    (["epos-mock", "--silent-after", "1", "--silent-for", "0"], "--silent-for"),
    (["epos-mock", "--move", "1:0,0.01"], "--move"),
    (["epos-mock", "--move", "-1:0,0.01,0:20"], "--move"),
    (["epos-mock", "--move", "1:0,nan,0:20"], "--move"),
    (["epos-mock", "--move", "1:0,0.01,0:0"], "--move"),
    (["epos-mock", "--bogus"], "--bogus"),
]
#: A bad option is found before the run's first datagram: the slowest case
#: imports pydrake and loads the scenario (5.8 s once with both cores
#: busy). A name lookup per send, the bug this guards against, would take
#: minutes: the bound is loose on purpose.
RETURN_WITHIN = 20.0  # s


@pytest.mark.parametrize(
    ("argv", "named"), HIL_CASES + MOCK_CASES, ids=[" ".join(a) for a, _ in HIL_CASES + MOCK_CASES]
)
def test_bad_input_exits_2_with_one_line_naming_it(argv, named, saros, tmp_path):
    with (
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sink,
    ):
        busy.bind(("127.0.0.1", 0))
        sink.bind(("127.0.0.1", 0))
        (tmp_path / "short-key").write_text("too short\n")
        (tmp_path / "a-file").write_text("")
        values = {
            "SINK": f"127.0.0.1:{sink.getsockname()[1]}",
            "SHORT_KEY": "short-key",
            "NO_DIR": "a-file/below",
        }
        argv = [values.get(a, a).replace("BUSY", str(busy.getsockname()[1])) for a in argv]
        start = time.monotonic()
        run = subprocess.run(
            [*saros, *argv], cwd=tmp_path, capture_output=True, text=True, timeout=30
        )
        took = time.monotonic() - start
        readable, _, _ = select.select([sink], [], [], 0.0)
    assert run.returncode == 2, run.stdout + run.stderr
    assert "Traceback" not in run.stderr, run.stderr
    assert run.stdout == ""
    lines = run.stderr.splitlines()
    assert len(lines) == 1, run.stderr
    assert lines[0].startswith(f"saros {argv[0]}: error: "), lines[0]
    assert named in lines[0], lines[0]
    assert took < RETURN_WITHIN, f"{took:.1f} s"
    assert not readable  # nothing was sent
    assert not (tmp_path / "epos_mock_log.csv").exists()  # nor written
    assert not (tmp_path / "runs").exists()  # no run folder made for a refused command


def test_every_option_has_a_case(saros):
    """The tables above cover every option the two commands document."""
    for command, cases in (("hil", HIL_CASES), ("epos-mock", MOCK_CASES)):
        usage = subprocess.run(
            [*saros, command, "--help"], capture_output=True, text=True, timeout=30
        ).stdout.split("\n\n")[0]
        options = {word.strip("[],") for word in usage.split() if word.startswith(("--", "[--"))}
        # Flags without a value cannot be bad by themselves.
        flags = {"--help", "--no-replay", "--quiet", "--force"}
        options = {o.split("=")[0] for o in options} - flags
        covered = {named for _, named in cases}
        assert options <= covered, sorted(options - covered)


def test_saros_epos_mock_help_through_the_entry_point(saros):
    run = subprocess.run(
        [*saros, "epos-mock", "--help"], capture_output=True, text=True, timeout=30
    )
    assert run.returncode == 0 and run.stderr == ""
    assert run.stdout.startswith("usage: saros epos-mock")
    for option in ("--listen", "--reply", "--rate", "--key-file", "--delay", "--silent-for"):
        assert option in run.stdout


def test_saros_replay_bad_input_exits_2_in_one_line(saros, tmp_path):
    (tmp_path / "not-a-run").mkdir()
    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / "link_record.npz").write_bytes(b"not a zip")
    for folder, named in (
        ("missing", "no link_record.npz"),
        ("not-a-run", "no link_record.npz"),
        ("broken", "cannot read the link record"),
    ):
        run = subprocess.run(
            [*saros, "replay", str(tmp_path / folder)], capture_output=True, text=True, timeout=60
        )
        assert run.returncode == 2, run.stdout + run.stderr
        assert "Traceback" not in run.stderr and run.stdout == ""
        (line,) = run.stderr.splitlines()
        assert line.startswith("saros replay: error: ") and named in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken", "not-a-run"]
