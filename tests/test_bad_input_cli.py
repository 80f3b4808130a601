"""Bad input on the command lines of ``saros run``, ``list``, ``show``,
``model``, ``bench`` (not ``bench hil``), ``replay`` and ``epos-mock``
(issue 13), through the installed ``saros`` command, each case in its own
process: NaN, ±Inf, negative, zero, huge and tiny numbers, words where
numbers go, empty and 50,000-character values, a file where a folder goes
and the reverse, missing paths, /proc, ``--set`` with bad paths and values,
unknown scenarios, an earlier run's folder without ``--force``, ports in
use, bad fault specifications.

Each must exit 2 with exactly one line on stderr naming the option (and the
value, when it is short enough to quote), no traceback, nothing written
into the folder it ran in or into an earlier run's folder, and finish: its
own work (CPU time) within :data:`CPU_WITHIN`, and within :data:`WALL_WITHIN`
of wall time however busy the machine (no hang).
The rule for stderr: one line, full stop. ``saros``'s parsers print
argparse's own errors without the usage lines (``cli_args.Parser``: the
error and ``(see saros run --help)`` on one line), so no line is exempt.

The table runs in one module fixture, a few processes at a time (most cases
are refused while the command line is parsed, before pydrake is imported:
0.05-0.2 s; those the scenario decides on import pydrake: about 1 s).
"""

import concurrent.futures
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

SAROS = Path(sys.executable).with_name("saros")
#: A value longer than any message may quote.
HUGE = "x" * 50_000
#: Longest stderr line accepted (cli_args.MESSAGE_LIMIT is 300; a
#: message made by a command itself may be a few characters more).
LINE_LIMIT = 400
#: s of CPU time (user + system) of the command: its own work, whatever
#: else the machine runs. Measured 0.05-0.15 s for a refusal while parsing,
#: 0.3-0.5 s with matplotlib or numpy (--format, --dpi, epos-mock), about
#: 1 s for one that loads the scenario (pydrake imported).
CPU_WITHIN = 5.0
#: s of wall time: no case may hang (a load of 11 on 2 cores took 25 s).
WALL_WITHIN = 60.0
#: Processes at a time.
WORKERS = 4

# Placeholders, made for each case in its own folder: @FILE a file (not a
# scenario, not a key), @DIR an empty folder, @MISSING a path that does not
# exist, @RUN the folder of an earlier run, @KEY a key file of 5 bytes (too
# short), @BUSY a UDP port bound by this test.


def _case(argv, *named):
    """A row: the command line after ``saros`` and the texts its one line
    must hold (the option's name; the value if short)."""
    return (list(argv), named)


def _option_cases(command, option, values, *context, named=None, quoted=True):
    """``saros COMMAND CONTEXT... OPTION=VALUE`` for each value (the ``=``
    form, so that a value may start with '-' or be empty); the line must
    quote a short value unless not ``quoted``."""
    rows = []
    for value in values:
        quoted = (value,) if quoted and value and len(value) < 40 and "/" not in value else ()
        rows.append(_case([command, *context, f"{option}={value}"], named or option, *quoted))
    return rows


NUMBERS = ["nan", "inf", "-inf", "-1", "abc", "", HUGE]

NO_REPLAY = ["--no-replay"]  # every run case is refused before it starts
CASES = [
    # saros run
    *_option_cases("run", "--duration", [*NUMBERS, "0", "1e400"], "test1"),
    *_option_cases("run", "--realtime-rate", [*NUMBERS, "1e-308", "1e-6"], "test1"),
    *_option_cases("run", "--dpi", ["nan", "0", "abc"], "test1"),
    _case(["run", "test1", "--dpi=1e308"], "--dpi", "1e+308"),
    *_option_cases("run", "--format", ["jpg", "png;svg", HUGE], "test1"),
    _case(["run", "test1", "--format=png,,pdf"], "--format", "''"),
    *_option_cases("run", "--out", ["", HUGE, "@FILE", "@FILE/below", "/dev/null"], "test1"),
    _case(["run", "test1", *NO_REPLAY, "--out=/proc/saros-x"], "--out", "/proc/saros-x"),
    _case(["run", "test1", *NO_REPLAY, "--out=@RUN"], "--out", "--force"),
    _case(["run", "test1", *NO_REPLAY, "--set=nosuch.field=1"], "--set", "nosuch"),
    _case(
        ["run", "test1", *NO_REPLAY, "--set=simulator.accuracy=nan"], "--set", "simulator.accuracy"
    ),
    _case(
        ["run", "test1", *NO_REPLAY, "--set=simulator.accuracy=1e9"], "--set", "simulator.accuracy"
    ),
    _case(["run", "test1", *NO_REPLAY, "--set=x"], "--set", "'x'"),
    _case(
        ["run", "test1", *NO_REPLAY, "--set=scenario.duration=1e400"], "--set", "scenario.duration"
    ),
    _case(["run", "test1", *NO_REPLAY, "--set=attitude_control.kp=[1,2]"], "--set", "kp"),
    _case(["run", "test1", *NO_REPLAY, "--set=attitude_control.kp=[[[["], "--set", "kp"),
    _case(["run", "test1", *NO_REPLAY, f"--set=attitude_control.kp={HUGE}"], "--set", "kp"),
    _case(
        ["run", "test1", *NO_REPLAY, "--set=scenario.criteria[99].threshold=1"],
        "--set",
        "criteria[99]",
    ),
    _case(["run", "nosuch"], "'nosuch'"),
    _case(["run", "--", ""], "scenario", "''"),
    _case(["run", "--", HUGE], "scenario", "too long"),
    _case(["run", "@DIR"], "@DIR"),
    _case(["run", "@FILE"], "@FILE"),
    _case(["run", "/dev/null"], "/dev/null"),
    _case(["run", "test1", "--bogus"], "--bogus"),
    _case(["run", "test1", "test2"], "test2"),
    _case(["head"], "'head'"),  # no such command: 'saros head' is 'saros run head'
    # saros list
    _case(["list", "extra"], "extra"),
    _case(["list", "--bogus"], "--bogus"),
    # saros show
    _case(["show"], "scenario"),
    _case(["show", "nosuch"], "'nosuch'"),
    _case(["show", "--", ""], "scenario", "''"),
    _case(["show", "--", HUGE], "scenario", "too long"),
    _case(["show", "@DIR"], "@DIR"),
    _case(["show", "@FILE"], "@FILE"),
    # saros model
    *_option_cases("model", "--out", ["", HUGE, "@FILE", "@FILE/below", "/dev/null"]),
    _case(["model", "--out=/proc/saros-x"], "--out", "/proc/saros-x"),
    # saros bench (bench hil is tests/hil's)
    *_option_cases(
        "bench", "--repeats", ["nan", "abc", "", HUGE, "1.5", "1e308", "1000000000"], "test1"
    ),
    # >= 1 is bench_scenarios' own check (its message, tested in test_cli.py)
    _case(["bench", "test1", "--repeats=0"], "repeats", "got 0"),
    _case(["bench", "test1", "--repeats=-1"], "repeats", "got -1"),
    *_option_cases("bench", "--duration", [*NUMBERS, "0"], "test1"),
    _case(["bench", "nosuch"], "'nosuch'"),
    _case(["bench", "--", ""], "scenarios", "''"),
    _case(["bench", "--", HUGE], "scenarios", "too long"),
    _case(["bench", "@DIR"], "@DIR"),
    _case(["bench", "--prediction", "test1"], "--prediction", "test1"),
    _case(["bench", "hil", "--yardstick"], "--yardstick", "'hil'"),
    _case(["bench", "study", "--yardstick"], "--yardstick", "'study'"),
    _case(["bench", "--bogus"], "--bogus"),
    # saros replay: the option comes first, so it is judged before RUN_DIR
    _case(["replay"], "RUN_DIR"),
    _case(["replay", "@MISSING"], "@MISSING", "link_record"),
    _case(["replay", "@FILE"], "@FILE", "link_record"),
    _case(["replay", "--", ""], "RUN_DIR", "''"),
    _case(["replay", "--", HUGE], "RUN_DIR"),
    _case(["replay", "@DIR"], "@DIR", "link_record"),
    _case(["replay", "@RUN"], "@RUN", "link_record"),
    *[
        _case(["replay", f"--out={value}", "@MISSING"], "--out", *named)
        for value, named in [
            ("", ("''",)),
            (HUGE, ()),
            ("@FILE", ("@FILE",)),
            ("@FILE/below", ("@FILE/below",)),
            ("/dev/null", ("/dev/null",)),
        ]
    ],
    *[
        _case(["replay", f"--key-file={value}", "@MISSING"], "--key-file", *named)
        for value, named in [
            ("", ("''",)),
            (HUGE, ()),
            ("@MISSING", ("@MISSING",)),
            ("@DIR", ("@DIR",)),
            ("@KEY", ("@KEY", "32")),
            ("/dev/null", ("/dev/null",)),
            ("/proc/saros-x", ("/proc/saros-x",)),
        ]
    ],
    _case(["replay", "--bogus", "@RUN"], "--bogus"),
    # saros epos-mock: rates, speeds, durations, fault specifications
    *[
        row
        for option in (
            "--rate",
            "--max-speed",
            "--max-acceleration",
            "--max-angular-speed",
            "--latency",
            "--duration",
            "--silent-after",
        )
        for row in _option_cases("epos-mock", option, ["nan", "inf", "-1", "abc", "", HUGE])
    ],
    *_option_cases("epos-mock", "--rate", ["0", "1e308", "1e-308x"]),
    *_option_cases("epos-mock", "--latency", ["1e308", "11"]),
    *_option_cases("epos-mock", "--silent-for", ["nan", "0", "-1"], "--silent-after=1"),
    _case(["epos-mock", "--silent-for=1"], "--silent-for", "--silent-after"),
    *_option_cases("epos-mock", "--drop", ["0", "-1", "1.5", "nan", "abc", "1e308"]),
    *_option_cases("epos-mock", "--duplicate", ["0", "nan"]),
    *_option_cases("epos-mock", "--reorder", ["-1", "abc"]),
    *_option_cases("epos-mock", "--corrupt", ["0", "1e-308"]),
    *_option_cases(
        "epos-mock", "--delay", ["3", "3:nan", "3:-1", "1:1e308", "0:0.1", "abc:1", "1:1:1", ""]
    ),
    *_option_cases(
        "epos-mock",
        "--move",
        ["1:0,0,0", "nan:0,0,0:1", "0:0,nan,0:1", "0:0,0,0:0", "-1:0,0,0:1", ""],
    ),
    _case(["epos-mock", "--move=0:1e308,0,0:2"], "--move", "beyond"),
    _case(["epos-mock", "--target=0,0,999", "--move=0:0,0,1:2"], "--move", "beyond"),
    *_option_cases("epos-mock", "--target", ["1,2", "1,2,3,4", "nan,0,0", "1e308,0,0", "", HUGE]),
    *_option_cases(
        "epos-mock",
        "--listen",
        ["", "abc", "127.0.0.1:99999", "127.0.0.1:-1", ":1", "127.0.0.1:x", HUGE],
    ),
    _case(["epos-mock", "--listen=127.0.0.1:@BUSY"], "--listen", "127.0.0.1:"),
    _case(["epos-mock", "--listen=no-such-host.invalid:1"], "--listen", "no-such-host.invalid"),
    *_option_cases("epos-mock", "--reply", ["127.0.0.1:0", "nan", "", HUGE]),
    *_option_cases("epos-mock", "--key-file", ["", "@MISSING", "@DIR", "@KEY", "/dev/null", HUGE]),
    *_option_cases("epos-mock", "--target-script", ["@MISSING", "@DIR", "@FILE", ""]),
    *_option_cases("epos-mock", "--log", ["@DIR", "@FILE/below", "/proc/saros-x/log.csv"]),
    _case(
        ["epos-mock", "--target-script=@FILE", "--target=1,2,3"], "--target"
    ),  # mutually exclusive
    _case(["epos-mock", "--bogus"], "--bogus"),
    _case(["epos-mock", "extra"], "extra"),
]


def _ids(rows):
    ids = []
    for argv, _ in rows:
        text = " ".join(argv).replace(HUGE, "HUGE")
        ids.append(text if text not in ids else f"{text} #{len(ids)}")
    return ids


def _prepare(folder: Path, busy_port: int) -> dict[str, str]:
    """The case's own files and folders, and the placeholders' values."""
    folder.mkdir()
    (folder / "cwd").mkdir()
    (folder / "FILE").write_text("time,x\nnot a scenario, nor a key file's 32 bytes\n")
    (folder / "DIR").mkdir()
    (folder / "KEY").write_text("short")
    run = folder / "RUN"
    run.mkdir()
    for name in ("log.csv", "protocol.md", "roll.png"):  # as an earlier run left them
        (run / name).write_text(f"earlier run's {name}\n")
    return {
        "@FILE": str(folder / "FILE"),
        "@DIR": str(folder / "DIR"),
        "@MISSING": str(folder / "MISSING"),
        "@RUN": str(run),
        "@KEY": str(folder / "KEY"),
        "@BUSY": str(busy_port),
    }


def _substitute(text: str, values: dict[str, str]) -> str:
    for name, value in values.items():
        text = text.replace(name, value)
    return text


def _run(index: int, argv: list[str], root: Path, busy_port: int) -> dict:
    """The case's outcome: exit code, output, wall and CPU time (os.wait4's
    resource usage of that one process), what it left in its folders."""
    folder = root / f"case{index}"
    values = _prepare(folder, busy_port)
    argv = [_substitute(arg, values) for arg in argv]
    cwd = folder / "cwd"
    start = time.monotonic()
    with open(folder / "stdout", "wb") as out, open(folder / "stderr", "wb") as err:
        process = subprocess.Popen(
            [str(SAROS), *argv], cwd=cwd, stdin=subprocess.DEVNULL, stdout=out, stderr=err
        )
    while True:
        pid, status, usage = os.wait4(process.pid, os.WNOHANG)
        if pid:
            code = os.waitstatus_to_exitcode(status)
            break
        if time.monotonic() - start > WALL_WITHIN:
            process.kill()
            _, _, usage = os.wait4(process.pid, 0)
            code = f"still running after {WALL_WITHIN:g} s"
            break
        time.sleep(0.005)
    process.returncode = -1  # reaped here: Popen must not wait for it again
    wall = time.monotonic() - start
    return {
        "code": code,
        "stdout": (folder / "stdout").read_bytes().decode(errors="replace"),
        "stderr": (folder / "stderr").read_bytes().decode(errors="replace"),
        "wall": wall,
        "cpu": usage.ru_utime + usage.ru_stime,
        "values": values,
        "left_in_cwd": sorted(path.name for path in cwd.iterdir()),
        "run_intact": sorted(path.name for path in Path(values["@RUN"]).iterdir()),
    }


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory):
    if not SAROS.is_file():
        pytest.fail(f"{SAROS} is missing: pip install -e '.[test]' installs the saros command")
    root = tmp_path_factory.mktemp("bad-cli")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
        busy.bind(("127.0.0.1", 0))
        port = busy.getsockname()[1]
        with concurrent.futures.ThreadPoolExecutor(WORKERS) as pool:
            futures = [
                pool.submit(_run, index, argv, root, port) for index, (argv, _) in enumerate(CASES)
            ]
            return [future.result() for future in futures]


@pytest.mark.parametrize("index", range(len(CASES)), ids=_ids(CASES))
def test_bad_input_exits_2_with_one_line_naming_it(index, outcomes):
    _, named = CASES[index]
    outcome = outcomes[index]
    stderr = outcome["stderr"]
    context = (
        f"exit {outcome['code']}, stderr {stderr[:2000]!r}, stdout {outcome['stdout'][:500]!r}"
    )
    assert "Traceback" not in stderr, context
    assert outcome["code"] == 2, context
    lines = stderr.splitlines()
    assert len(lines) == 1, context
    (line,) = lines
    assert line.startswith("saros "), context  # said by the command, named
    assert len(line) <= LINE_LIMIT, context
    for text in named:
        assert _substitute(text, outcome["values"]) in line, context
    assert outcome["cpu"] < CPU_WITHIN, context
    assert outcome["wall"] < WALL_WITHIN, context
    assert outcome["left_in_cwd"] == [], context  # no runs/, chaser.png or log
    assert outcome["run_intact"] == ["log.csv", "protocol.md", "roll.png"], context


def test_the_table_covers_every_option_of_its_commands():
    """Every option in ``saros COMMAND --help`` of these commands has a row."""
    from saros_drake.cli import build_parser
    from saros_drake.hil.epos_mock import build_parser as mock_parser

    commands = build_parser()._subparsers._group_actions[0].choices
    parsers = {name: commands[name] for name in ("run", "show", "model", "bench", "replay")}
    parsers["epos-mock"] = mock_parser()
    tried = {(argv[0], arg.split("=")[0]) for argv, _ in CASES for arg in argv[1:]}
    # Flags without a value: nothing to get wrong but combinations, as
    # --prediction without hil (a row) and --force (the RUN rows' absence).
    flags = {"--help", "--force", "--meshcat", "--no-replay", "--no-profile", "--quiet"}
    # Tested by their owners: bench hil's (tests/hil) and bench study's (tests/study).
    elsewhere = {("bench", "--soak"), ("bench", "--runs")}
    missing = [
        (name, option)
        for name, parser in parsers.items()
        for action in parser._actions
        for option in action.option_strings
        if option.startswith("--")
        and option not in flags
        and (name, option) not in tried | elsewhere
    ]
    assert missing == []


def test_a_refusal_while_parsing_does_not_import_pydrake():
    """The fast path the table relies on: a bad number is refused before
    the scenario machinery (pydrake) is imported."""
    code = (
        "import sys\n"
        "from saros_drake.cli import main\n"
        "try:\n"
        "    main(['run', 'test1', '--duration', 'nan'])\n"
        "except SystemExit as exited:\n"
        "    assert exited.code == 2, exited.code\n"
        "assert 'pydrake' not in sys.modules and 'matplotlib' not in sys.modules\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert "--duration: must be a finite number > 0 s, got 'nan'" in done.stderr
