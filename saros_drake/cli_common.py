"""What the ``saros`` commands that run a scenario share (``saros run`` in
saros_drake.cli, ``saros hil`` in saros_drake.cli_hil): exit codes, the
progress bar, a clean stop on SIGINT/SIGTERM, the run folder, and the
verdict and criteria lines they print."""

import functools
import os
import signal
import sys
import threading
import time
from pathlib import Path

EXIT_OK = 0
EXIT_CRITERIA_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_ABORTED = 3
#: A command stopped by a signal exits with this plus the signal's number.
EXIT_SIGNAL_BASE = 128
EXIT_CODES = (
    "Exit codes: 0 every criterion passed; 1 a criterion failed or the simulation stopped "
    "on an error; 2 bad input (nothing run, no folder made); 3 the run was aborted "
    "(saros hil: deadline misses); 130 stopped by SIGINT (Ctrl-C), 143 by SIGTERM: the run "
    "stops after its current simulated second and still writes its files, marked "
    "INTERRUPTED (a second signal stops at once)."
)


class ProgressBar:
    """Simulated time against the scenario's duration, on a terminal only.

    Quiet when ``stream`` is not a terminal, and until the run has taken
    ``delay`` seconds of wall time (short runs print nothing).
    """

    def __init__(self, stream=sys.stderr, *, delay: float = 2.0, width: int = 40):
        self._stream = stream
        self._enabled = hasattr(stream, "isatty") and stream.isatty()
        self._delay = delay
        self._width = width
        self._start = time.monotonic()
        self._line_open = False  # a bar drawn, its line not ended

    def __call__(self, sim_time: float, duration: float) -> None:
        if not self._enabled:
            return
        elapsed = time.monotonic() - self._start
        if elapsed < self._delay and sim_time < duration:
            return
        if not self._line_open and sim_time >= duration:
            return  # finished before the delay: stay quiet
        filled = int(self._width * sim_time / duration)
        bar = "#" * filled + "." * (self._width - filled)
        self._stream.write(
            f"\r[{bar}] {sim_time:7.1f} / {duration:g} s simulated, {elapsed:5.1f} s"
        )
        self._line_open = sim_time < duration
        if sim_time >= duration:
            self._stream.write("\n")
        self._stream.flush()

    def close(self) -> None:
        """Ends the bar's line if a run stopped before its end left it open."""
        if self._line_open:
            self._stream.write("\n")
            self._stream.flush()
            self._line_open = False


class Interruption:
    """SIGINT and SIGTERM while a command runs, from ``with`` to its end.

    The first signal is only recorded (a handler does nothing else): the
    run polls :meth:`reason` after every simulated second, stops there and
    still writes its files. A second one raises KeyboardInterrupt, to stop
    at once. The handlers that were there before are restored at the end.

    Python runs a handler wherever the main thread is, also inside a
    finaliser or a weakref callback (matplotlib's transforms have them),
    where an exception cannot propagate: Python prints it with its
    traceback and drops it, and the second signal would be lost. While the
    ``with`` lasts, ``sys.unraisablehook`` catches such a KeyboardInterrupt
    and sends the signal again from a helper thread, so that it is raised
    in the code that runs next.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self.signum: int | None = None
        self._previous = {}
        self._in_hook = False
        self._resent: threading.Timer | None = None

    def __enter__(self) -> "Interruption":
        for signum in self.SIGNALS:
            self._previous[signum] = signal.signal(signum, self._record)
        self._previous_hook = sys.unraisablehook
        sys.unraisablehook = self._unraisable
        return self

    def __exit__(self, *exc_info) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        sys.unraisablehook = self._previous_hook
        if self._resent is not None:
            self._resent.cancel()  # the command ends anyway: not after it

    def _unraisable(self, unraisable) -> None:
        self._in_hook = True
        try:
            if isinstance(unraisable.exc_value, KeyboardInterrupt) and self.signum is not None:
                self._resend()
            else:
                self._previous_hook(unraisable)
        finally:
            self._in_hook = False

    def _resend(self) -> None:
        """The signal again in 10 ms, from a helper thread: by then the
        finaliser (and this hook) will have returned."""
        self._resent = threading.Timer(0.01, os.kill, args=(os.getpid(), self.signum))
        self._resent.daemon = True
        self._resent.start()

    def _record(self, signum, frame) -> None:
        if self.signum is None:
            self.signum = signum
        elif self._in_hook:
            self._resend()  # raised in the hook, it would be dropped too
        else:
            raise KeyboardInterrupt

    def reason(self) -> str:
        """The signal's name ("SIGINT"), or "" while none came."""
        return signal.Signals(self.signum).name if self.signum is not None else ""

    @property
    def exit_code(self) -> int:
        return EXIT_SIGNAL_BASE + self.signum


def stopped_by_signals(handler):
    """A command that SIGINT and SIGTERM stop cleanly: ``handler(args,
    interruption)`` polls the :class:`Interruption` and returns an exit code;
    a second signal ends it with one line and 128 + the first's number."""

    @functools.wraps(handler)
    def command(args) -> int:
        with Interruption() as interruption:
            try:
                return handler(args, interruption)
            except KeyboardInterrupt:
                print(
                    f"saros {args.command}: stopped at once by a second {interruption.reason()}: "
                    "no protocol.md (a file already in the run's folder is whole)",
                    file=sys.stderr,
                )
                return interruption.exit_code

    return command


def exit_code_of(result, interruption: Interruption | None = None) -> int:
    """The exit code of a run that wrote its files: 128 + the signal's
    number if one came, even once the simulation had ended (a shell then
    stops its script, as for a killed process); 3 for an aborted run; 0 or 1
    by the criteria."""
    from saros_drake.scenarios import ABORTED

    if interruption is not None and interruption.signum is not None:
        return interruption.exit_code
    if result.stopped == ABORTED:
        return EXIT_ABORTED
    return EXIT_OK if result.passed else EXIT_CRITERIA_FAILED


FORCE_HELP = (
    "let --out be a folder that holds an earlier run: its files are removed first "
    "(a folder holding anything else is refused)"
)

#: ``saros run`` and ``saros hil`` take the same overrides.
SET_HELP = (
    "override a field of the scenario by its dotted path, VALUE in YAML "
    "(repeatable): --set attitude_control.kp=[50,50,50] --set "
    "scenario.criteria[0].threshold=2e-3; 'saros show' lists every field"
)


def print_judgement(result) -> None:
    """A FATAL line if the run stopped early, then every criterion, with its
    units as the protocol states them."""
    from saros_drake.outputs.protocol import measured_text, quantity

    if result.error:
        print(f"FATAL: {result.error}")
    for criterion in result.criteria:
        if not criterion.evaluated:
            print(f"  -    {criterion.name}: not evaluated (its window was not reached)")
            continue
        status = "pass" if criterion.passed else "FAIL"
        print(
            f"  {status:4} {criterion.name}: {measured_text(criterion)} "
            f"{criterion.comparison} {quantity(criterion.threshold, criterion)}"
        )


def run_dir(args, scenario_name: str) -> Path | None:
    """The new folder of ``saros run`` or ``saros hil`` (``--out``, ``--force``),
    or None after one line on stderr saying why it cannot take the run."""
    from saros_drake.outputs.run_files import RunDirError, create_run_dir

    try:
        return create_run_dir(Path(args.out) if args.out else None, scenario_name, force=args.force)
    except RunDirError as error:
        where = f"--out {args.out!r}" if args.out else "run folder"
        print(f"saros {args.command}: error: {where}: {error}", file=sys.stderr)
        return None


def verdict(result) -> str:
    """PASS or FAIL, or why the run stopped early (INTERRUPTED, ABORTED, ERROR)."""
    return result.stopped or ("PASS" if result.passed else "FAIL")
