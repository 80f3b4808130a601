"""Real time at rate 1.0: our own pacing against a monotonic clock, and the
deadline monitor.

Why not Drake's ``target_realtime_rate``: the Simulator paces only between
its steps, and after a stall it catches up flat out, handling every periodic
publish event it passed: a 200 ms stall then puts ~50 datagrams on the wire
within a few milliseconds — a burst of poses to a robot. This loop instead:

1. advances the simulation to the next cycle's time t_k = k / rate
   (computed from the integer k, never by adding periods, so 4 ms, which is
   not exact in binary, cannot drift),
2. sleeps, then spins for the last ``spin`` seconds, until the cycle's wall
   deadline t0 + t_k less the time the publish event takes to reach its
   sendto (a running estimate, at most 1 ms),
3. triggers the publisher's forced publish: one datagram with the pose at
   t_k, on the wire at the deadline. Its lateness is the sender's clock
   right after sendto less the deadline.

A cycle found more than one period late is missed: the loop counts it and
the slots that passed, jumps k to the next slot still ahead of the wall
clock (the simulation catches up in one ``AdvanceTo``, which sends nothing)
and sends there, at that slot's deadline. So there is at most one datagram
per slot, and what is sent is always current. A guard skips any slot whose
datagram would be the seventh within 20 ms (a loop the OS descheduled can
bunch sends up even at one per slot).
"""

import collections
import contextlib
import dataclasses
import gc
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from saros_drake.hil.wire import Status


@dataclass
class CycleRecord:
    """Per-cycle timing, one entry per datagram sent (arrays grow as lists)."""

    cycle: list[int] = field(default_factory=list)
    sim_time: list[float] = field(default_factory=list)
    deadline: list[float] = field(default_factory=list)
    sent: list[float] = field(default_factory=list)
    missed_before: list[int] = field(default_factory=list)

    def as_arrays(self) -> dict[str, np.ndarray]:
        """cycle, sim_time (s), deadline and sent (s since the start, wall),
        lateness (s), missed_before (cycles skipped just before this one)."""
        sent = np.asarray(self.sent)
        deadline = np.asarray(self.deadline)
        return {
            "cycle": np.asarray(self.cycle, dtype=np.int64),
            "sim_time": np.asarray(self.sim_time),
            "deadline": deadline,
            "sent": sent,
            "lateness": sent - deadline,
            "missed_before": np.asarray(self.missed_before, dtype=np.int64),
        }


@dataclass(frozen=True)
class TimingSummary:
    """A real-time run's timing, for the printout and the protocol."""

    period: float
    cycles_sent: int
    cycles_missed: int
    sim_time: float
    wall_time: float
    lateness_p50: float
    lateness_p99: float
    lateness_max: float
    late_cycles: int
    aborted: bool
    abort_reason: str
    #: What the OS allowed the loop (and the sender process), in words.
    realtime: str = ""
    #: Of the cycles missed, those the sender process dropped (handed over
    #: too late, or the burst guard); the rest the loop skipped itself.
    sender_dropped: int = 0
    #: The loop's own work per cycle computed (s): advancing the simulation
    #: (a catch-up included) and the publish, not the waits. When it nears
    #: the period, the host cannot keep up, however the loop paces.
    compute_p50: float = math.nan
    compute_p99: float = math.nan

    @property
    def realtime_factor(self) -> float:
        return self.sim_time / self.wall_time if self.wall_time > 0 else math.nan

    @property
    def missed_fraction(self) -> float:
        total = self.cycles_sent + self.cycles_missed
        return self.cycles_missed / total if total else 0.0

    def lines(self) -> list[str]:
        return (
            [
                f"real-time factor {self.realtime_factor:.4f} ({self.sim_time:.3f} s simulated in "
                f"{self.wall_time:.3f} s)",
                f"cycles sent {self.cycles_sent} at {1.0 / self.period:g} Hz, missed (skipped) "
                f"{self.cycles_missed} ({self.missed_fraction:.3%})"
                + (f", {self.sender_dropped} by the sender" if self.sender_dropped else ""),
                f"lateness p50 {self.lateness_p50 * 1e3:.3f} ms, "
                f"p99 {self.lateness_p99 * 1e3:.3f} ms, max {self.lateness_max * 1e3:.3f} ms; "
                f"later than the limit: {self.late_cycles}",
                f"compute per cycle p50 {self.compute_p50 * 1e3:.3f} ms, "
                f"p99 {self.compute_p99 * 1e3:.3f} ms, of the {self.period * 1e3:g} ms period",
            ]
            + ([f"real-time scheduling: {self.realtime}"] if self.realtime else [])
            + ([f"ABORTED: {self.abort_reason}"] if self.aborted else [])
        )


class DeadlineMonitor:
    """Records every cycle's lateness and applies the miss policy.

    A cycle counts as a miss when it is later than ``lateness_limit`` or
    when cycles were skipped before it. With ``policy="abort"`` the run stops
    after ``abort_after`` consecutive misses (KUKA RSI drops the connection
    after a run of late replies); with ``"warn"`` it only counts them.
    """

    def __init__(self, period: float, lateness_limit: float, policy: str, abort_after: int):
        self.period = period
        self.lateness_limit = lateness_limit
        self.policy = policy
        self.abort_after = abort_after
        self.record = CycleRecord()
        self.consecutive_misses = 0
        self.late_cycles = 0
        self.missed_cycles = 0
        self.abort_reason = ""
        self.compute: list[float] = []  # s, per cycle computed (see TimingSummary)

    def observe(self, cycle: int, sim_time: float, deadline: float, sent: float, missed: int):
        self.record.cycle.append(cycle)
        self.record.sim_time.append(sim_time)
        self.record.deadline.append(deadline)
        self.record.sent.append(sent)
        self.record.missed_before.append(missed)
        self.missed_cycles += missed
        late = sent - deadline > self.lateness_limit
        self.late_cycles += late
        if late or missed:
            self.consecutive_misses += max(1, missed)
        else:
            self.consecutive_misses = 0
        if self.policy == "abort" and self.consecutive_misses >= self.abort_after:
            self.abort_reason = (
                f"{self.consecutive_misses} consecutive deadline misses at cycle {cycle} "
                f"(limit {self.abort_after})"
            )

    def stall_aborts(self, cycle: int, slots: int, carried: int) -> bool:
        """Under the abort policy, whether a stall that let ``slots`` slots
        pass unsent from ``cycle`` on, after ``carried`` consecutive misses,
        already reaches the limit. The run then stops there, its last word
        the state of ``cycle``, instead of catching up first: KUKA RSI has
        dropped the connection by then, and the datagram after a catch-up
        would be a jump of the arm's state by ``slots`` periods (a stall of
        1.6 s on a busy host once sent one 2.7 s ahead before aborting).
        The loop counts the slots as missed; this records the reason."""
        if self.policy != "abort" or carried + slots < self.abort_after:
            return False
        self.consecutive_misses = carried + slots
        self.abort_reason = (
            f"{self.consecutive_misses} consecutive deadline misses at cycle {cycle} "
            f"(limit {self.abort_after}), a stall of {slots * self.period:.3f} s: "
            "stopped there, not caught up"
        )
        return True

    def computed(self, seconds: float) -> None:
        """Records the loop's work on one cycle (``TimingSummary.compute_p50``)."""
        self.compute.append(seconds)

    def unsent(self, count: int) -> None:
        """Counts ``count`` slots at the end of a run that went without their
        datagram and that no later cycle's ``missed`` reports (a run's last
        slots, skipped or dropped): with them, the cycles sent and missed
        add up to the slots the run reached."""
        self.missed_cycles += count

    @property
    def should_abort(self) -> bool:
        return bool(self.abort_reason)

    def summary(self, sim_time: float, wall_time: float) -> TimingSummary:
        lateness = self.record.as_arrays()["lateness"]
        if len(lateness) == 0:
            lateness = np.array([math.nan])
        compute = np.asarray(self.compute) if self.compute else np.array([math.nan])
        return TimingSummary(
            period=self.period,
            cycles_sent=len(self.record.cycle),
            cycles_missed=self.missed_cycles,
            sim_time=sim_time,
            wall_time=wall_time,
            lateness_p50=float(np.percentile(lateness, 50)),
            lateness_p99=float(np.percentile(lateness, 99)),
            lateness_max=float(np.max(lateness)),
            late_cycles=self.late_cycles,
            aborted=self.should_abort,
            abort_reason=self.abort_reason,
            compute_p50=float(np.percentile(compute, 50)),
            compute_p99=float(np.percentile(compute, 99)),
        )


def wait_until(
    deadline: float, *, clock=time.monotonic, sleep=time.sleep, spin: float = 0.0005
) -> float:
    """Sleeps, then spins for the last ``spin`` seconds, until ``deadline``;
    returns the clock then. The OS wakes a sleeper up to ~0.1 ms late, so
    the spin is what makes p99 lateness well under a millisecond."""
    now = clock()
    remaining = deadline - now - spin
    if remaining > 0:
        sleep(remaining)
    now = clock()
    while now < deadline:
        now = clock()
    return now


# Bounds and smoothing of the estimate of a publish's time to its sendto.
_MAX_LEAD = 0.001
_LEAD_SMOOTHING = 0.2


def run_paced(
    advance: Callable[[float], None],
    publish: Callable[[], None],
    duration: float,
    monitor: DeadlineMonitor,
    *,
    sent_at: Callable[[], float] | None = None,
    link_flags=None,
    clock=time.monotonic,
    sleep=time.sleep,
    stall: Callable[[int], None] | None = None,
    stop: Callable[[], str] | None = None,
    priority: int = 0,
) -> TimingSummary:
    """Runs cycles k = 0, 1, ... until t_k = k·period passes ``duration``,
    or until ``stop()`` returns a reason (a signal's name): the facility is
    then told as for an abort (a last datagram flagged ABORTING).

    Args:
        advance: advances the simulation to a time (``simulator.AdvanceTo``).
        publish: sends the current state (the publisher's ForcedPublish).
        monitor: records the timing and decides when to abort.
        sent_at: the sender's clock right after its last sendto (default:
            the clock when ``publish`` returns).
        link_flags: a LinkFlags whose DEADLINE_MISSED bit is set in the
            datagram that follows a miss.
        stall: called at every cycle before waiting (tests inject stalls).
        stop: polled after every send; "" to go on.
        clock, sleep: the monotonic clock and the sleep (tests inject fakes).
        priority: SCHED_FIFO priority asked for the loop's thread while it
            runs (0: none asked; see ``realtime_scheduling``).
    """
    with _quiet_heap(), realtime_scheduling(priority) as granted:
        summary = _run_cycles(
            advance, publish, duration, monitor, sent_at, link_flags, clock, sleep, stall, stop
        )
    return dataclasses.replace(summary, realtime=granted)


@contextlib.contextmanager
def _quiet_heap():
    """The cyclic garbage collector pauses for milliseconds at
    unpredictable times; the loop's own objects are freed by reference
    counting, so it is switched off for the run (and the heap frozen so that
    a collection after the run does not walk it all)."""
    gc.collect()
    gc.freeze()
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()
        gc.unfreeze()


@contextlib.contextmanager
def realtime_scheduling(priority: int):
    """SCHED_FIFO at ``priority`` for the calling thread while the block
    runs (0: nothing asked), the previous policy restored after; yields
    what the OS said, in words (a refusal is said, not raised)."""
    if priority <= 0:
        yield ""
        return
    try:
        previous = (os.sched_getscheduler(0), os.sched_getparam(0))
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError) as error:
        reason = getattr(error, "strerror", None) or str(error)
        yield f"simulation: SCHED_FIFO refused ({reason})"
        return
    try:
        yield f"simulation: SCHED_FIFO {priority}"
    finally:
        with contextlib.suppress(OSError):
            os.sched_setscheduler(0, previous[0], previous[1])


#: The burst guard: never more than this many datagrams ...
BURST_LIMIT = 6
#: ... within this many seconds (EPOS's 250 Hz is 5 per 20 ms).
BURST_WINDOW = 0.020


def _run_cycles(
    advance, publish, duration, monitor, sent_at, link_flags, clock, sleep, stall, stop
):
    period = monitor.period
    recent = collections.deque(maxlen=BURST_LIMIT)  # the last sends' times
    last_cycle = math.floor(duration / period + 1e-9)
    advance(0.0)  # the clock starts with the first cycle ready to send
    start = clock()
    cycle = 0
    missed = 0
    lead = 0.0

    def say_aborting():
        # Tell the facility before going quiet: one last datagram, flagged.
        if link_flags is not None:
            link_flags.flags = Status.ABORTING
        publish()

    while cycle <= last_cycle:
        sim_time = cycle * period
        began = clock()
        if cycle > 0:
            advance(sim_time)
        compute = clock() - began
        if stall is not None:
            stall(cycle)
        deadline = start + sim_time
        now = wait_until(deadline - lead, clock=clock, sleep=sleep)
        while now - deadline > period and cycle < last_cycle:
            # More than a period late: this slot and those that passed are
            # skipped. Catch up to the next slot still ahead of the clock
            # (again, if catching up took that long) and send there, on time.
            passed = math.floor((now - start) / period) + 1  # slots up to now's
            slots = min(passed, last_cycle + 1) - cycle
            if monitor.stall_aborts(cycle, slots, monitor.consecutive_misses + missed):
                missed += slots
                break
            skip_to = min(passed, last_cycle)
            missed += skip_to - cycle
            cycle = skip_to
            sim_time = cycle * period
            began = clock()
            advance(sim_time)
            now = clock()
            compute += now - began
            deadline = start + sim_time
        if monitor.should_abort:
            # Stopped at a stall (DeadlineMonitor.stall_aborts): the last
            # word is this cycle's state; its slot and those passed are
            # counted as missed.
            say_aborting()
            break
        if missed:
            now = wait_until(deadline - lead, clock=clock, sleep=sleep)
        if len(recent) == BURST_LIMIT and now - recent[0] < BURST_WINDOW:
            # A descheduled loop can bunch sends up even at one per slot:
            # this slot is skipped rather than make a burst.
            monitor.computed(compute)
            missed += 1
            cycle += 1
            continue
        if link_flags is not None:
            link_flags.flags = Status.DEADLINE_MISSED if missed else Status(0)
        publish()
        monitor.computed(compute + clock() - now)
        sent = sent_at() if sent_at is not None else clock()
        if not math.isfinite(sent):
            sent = clock()
        recent.append(sent)
        took = sent - now
        lead = min(_MAX_LEAD, max(0.0, (1 - _LEAD_SMOOTHING) * lead + _LEAD_SMOOTHING * took))
        monitor.observe(cycle, sim_time, deadline - start, sent - start, missed)
        missed = 0
        if monitor.should_abort or (stop is not None and stop()):
            say_aborting()
            break
        cycle += 1
    # A last slot skipped by the burst guard has no later cycle to report it.
    monitor.unsent(missed)
    wall_time = clock() - start
    return monitor.summary(sim_time=min(cycle, last_cycle) * period, wall_time=wall_time)


def run_ahead(
    advance: Callable[[float], None],
    publish: Callable[[], None],
    duration: float,
    monitor: DeadlineMonitor,
    sender,
    *,
    ahead: int = 1,
    link_flags=None,
    clock=time.monotonic,
    sleep=time.sleep,
    stall: Callable[[int], None] | None = None,
    stop: Callable[[], str] | None = None,
    priority: int = 0,
) -> TimingSummary:
    """The cycles of :func:`run_paced`, sent by a sender process
    (``saros_drake.hil.sender.ProcessSender``): what must be punctual, the
    datagram on the wire at t0 + t_k, is the sender's; this loop only has to
    hand the datagram of cycle k over before that.

    For cycle k it advances the simulation to t_k and hands the datagram
    over with its deadline; then it sleeps until it is time to compute
    cycle k + 1: ``ahead`` periods earlier than the inline loop would (which
    computes cycle k + 1 after sending cycle k). Each period ahead is one
    period of the loop's delay (a target state read in the receiver's
    update reaches the wire that much later) and one period more that the
    simulation may take over a cycle (a stall of the simulation's core, a
    catch-up) without a miss; 0 keeps the inline loop's delay.

    A cycle the loop reaches more than one period after its deadline is
    skipped with the slots that passed, as in :func:`run_paced`; the sender
    process skips (and counts) the datagram of a slot it could not send in
    time, and the next datagram after a skipped slot carries
    DEADLINE_MISSED. The monitor sees every cycle sent (from the sender's
    reports, a cycle or two after the fact), so an abort, or ``stop()``,
    comes that much later: the last datagram, flagged ABORTING, is sent at
    once and supersedes those not yet sent.

    Args: as :func:`run_paced`; ``sender`` the ProcessSender the
        publisher sends through (started here, stopped at the end).
    """
    granted = sender.start()
    try:
        with _quiet_heap(), realtime_scheduling(priority) as ours:
            summary = _run_ahead(
                advance,
                publish,
                duration,
                monitor,
                sender,
                ahead,
                link_flags,
                clock,
                sleep,
                stall,
                stop,
            )
    finally:
        sender.stop()
    granted = "; ".join(text for text in (ours, f"sender process: {granted}") if text)
    return dataclasses.replace(summary, realtime=granted, sender_dropped=sender.dropped)


def _run_ahead(
    advance, publish, duration, monitor, sender, ahead, link_flags, clock, sleep, stall, stop
):
    period = monitor.period
    last_cycle = math.floor(duration / period + 1e-9)
    advance(0.0)
    # The first deadlines leave time to compute the first cycles ahead.
    start = clock() + (ahead + 1) * period
    last_sent = -1

    def observe_sent():
        nonlocal last_sent
        sender.collect()
        for cycle_sent, at in sender.take_sent():
            sim = cycle_sent * period
            monitor.observe(cycle_sent, sim, sim, at - start, cycle_sent - last_sent - 1)
            last_sent = cycle_sent

    cycle = 0
    stopped = False
    while cycle <= last_cycle:
        sim_time = cycle * period
        began = clock()
        if cycle > 0:
            advance(sim_time)
        compute = clock() - began
        if stall is not None:
            stall(cycle)
        now = clock()
        # The reports run a cycle or two behind: the misses before this slot
        # are known only when every slot before it was reported.
        known = monitor.consecutive_misses if last_sent == cycle - 1 else 0
        first = cycle
        while now - (start + sim_time) > period and cycle < last_cycle:
            # Too late for its slot (a stall): skip to the next slot still
            # ahead of the clock (again, if catching up took that long).
            passed = math.floor((now - start) / period) + 1  # slots up to now's
            carried = known + cycle - first  # and those skipped just now
            if monitor.stall_aborts(cycle, min(passed, last_cycle + 1) - cycle, carried):
                reached = min(passed - 1, last_cycle)
                break
            cycle = min(passed, last_cycle)
            sim_time = cycle * period
            advance(sim_time)
            caught_up = clock()
            compute += caught_up - now
            now = caught_up
        if monitor.should_abort:
            # Stopped at a stall (DeadlineMonitor.stall_aborts): the last
            # word below is this cycle's state.
            stopped = True
            break
        reached = cycle  # the last slot the run reached (sent or missed)
        if link_flags is not None:
            link_flags.flags = Status(0)  # the sender sets DEADLINE_MISSED
        sender.plan(cycle, start + sim_time)
        publish()
        monitor.computed(compute + clock() - now)
        observe_sent()
        if monitor.should_abort or (stop is not None and stop()):
            stopped = True
            break
        cycle += 1
        # Cycle k + 1 is computed from the deadline of cycle k - ahead on.
        wait_until(start + (cycle - 1 - ahead) * period, clock=clock, sleep=sleep, spin=0.0)
    if stopped:
        # Tell the facility before going quiet: one last datagram, flagged.
        if link_flags is not None:
            link_flags.flags = Status.ABORTING
        sender.plan_final()
        publish()
    sender.wait_reports(clock() + (ahead + 2) * period + 1.0)
    observe_sent()
    # The slots after the last one sent, up to the last one handed over (or
    # passed in a stall the run stopped at), that the sender dropped or the
    # final word superseded.
    monitor.unsent(max(reached, min(cycle, last_cycle)) - last_sent)
    wall_time = clock() - start
    return monitor.summary(sim_time=min(cycle, last_cycle) * period, wall_time=wall_time)
