"""EPOS 2.0 facility emulator: the other end of the HIL link, as a separate process.

    saros epos-mock                      # on 127.0.0.1:25000, answers to its peer
    saros epos-mock --listen 127.0.0.1:0 --rate 100 --drop 10 --duration 5

It receives CHASER_STATE datagrams (``saros_drake.hil.wire``, version 2) on
one UDP socket, moves an emulated robot towards the commanded chaser pose
within speed and acceleration limits, and sends TARGET_STATE datagrams back
from the same socket at a fixed rate, optionally with injected network
faults. It stands in for DLR's facility when the HIL link is tested, so
everything it does is counted exactly and logged. Standard library and numpy
only (no pydrake): it starts in a fraction of a second.

One module a job, each describing its part:

* ``options``: ``MockOptions`` (what a run is told) and the target script;
* ``robot``: the emulated robot, its limits and its grid;
* ``faults``: the network faults on the target states;
* ``statistics``: what is counted and printed at exit;
* ``emulator``: the loop (``run_mock``), the target states and the log;
* ``cli``: the command line (``main``), the run folder, signals, exit codes.

Addresses and time
------------------
``--listen HOST:PORT`` is bound (port 0 picks a free one; the startup line on
stderr names it). The *peer* is the sender address of the first valid
CHASER_STATE; afterwards every datagram from another address is rejected as
``foreign``. Target states go to ``--reply HOST:PORT``, or, by default, to the
peer (none are sent before it is known). All times are ``time.monotonic()``
(CLOCK_MONOTONIC, shared by every process on a Linux host). The emulator's
own time is ``t = monotonic − start_time``; ``start_time`` is printed with the
statistics. The loop is a ``select`` on the non-blocking socket with a
timeout of at most 1 ms: it never busy-spins.

With ``--key-file FILE`` (the shared secret ``saros hil --key-file`` has),
every datagram is signed and checked as ``saros_drake.hil.auth`` describes:
the peer is then the first sender of a *signed*, fresh chaser state.

Stopping
--------
SIGINT, SIGTERM, ``--duration`` or the ``stop_event`` of ``run_mock`` end the
loop within about 1 ms; the log is flushed and closed, the statistics are
printed and ``main`` returns 0.
"""

from saros_drake.hil.epos_mock.cli import build_parser, main, options_from_args
from saros_drake.hil.epos_mock.emulator import LOG_COLUMNS, run_mock
from saros_drake.hil.epos_mock.faults import FAULT_KINDS
from saros_drake.hil.epos_mock.options import MockOptions, TargetScript
from saros_drake.hil.epos_mock.robot import STEP, EmulatedRobot
from saros_drake.hil.epos_mock.statistics import MOCK_REJECTION_KINDS, MockStatistics

__all__ = [
    "FAULT_KINDS",
    "LOG_COLUMNS",
    "MOCK_REJECTION_KINDS",
    "STEP",
    "EmulatedRobot",
    "MockOptions",
    "MockStatistics",
    "TargetScript",
    "build_parser",
    "main",
    "options_from_args",
    "run_mock",
]
