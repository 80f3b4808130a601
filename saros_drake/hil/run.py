"""A scenario in real time against the EPOS facility (or its emulator)."""

import csv
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from saros_drake.config import SarosConfig, config_data
from saros_drake.hil.diagram import HilLink, add_hil_saros
from saros_drake.hil.publisher import COUNT_NAMES
from saros_drake.hil.realtime import DeadlineMonitor, TimingSummary, run_ahead, run_paced
from saros_drake.hil.receiver import REJECTION_KINDS, ReceiverState, peer_text
from saros_drake.hil.record import ACCEPTED, RECORD_FILE, LinkRecord
from saros_drake.hil.sender import SIMULATION_PRIORITY, ProcessSender
from saros_drake.hil.sockets import SendCounters
from saros_drake.scenarios import (
    ScenarioDiagram,
    ScenarioResult,
    check_criteria_signals,
    execute_scenario,
    resolve_scenario,
    shortened,
)


@dataclass(frozen=True)
class DelaySummary:
    """The round trips a run measured (s): chaser state sent to the target
    state that says it was applied, less the facility's hold in between."""

    samples: int
    p50: float
    p99: float
    max: float

    @classmethod
    def of(cls, round_trips: np.ndarray) -> "DelaySummary":
        if len(round_trips) == 0:
            return cls(0, math.nan, math.nan, math.nan)
        return cls(
            len(round_trips),
            float(np.percentile(round_trips, 50)),
            float(np.percentile(round_trips, 99)),
            float(np.max(round_trips)),
        )

    def text(self) -> str:
        if not self.samples:
            return "none measured (no target state echoed an applied chaser state)"
        return (
            f"p50 {self.p50 * 1e3:.3f} ms, p99 {self.p99 * 1e3:.3f} ms, "
            f"max {self.max * 1e3:.3f} ms ({self.samples} samples)"
        )


@dataclass
class HilResult:
    """A HIL run: the scenario result, its timing, and the link's counts."""

    result: ScenarioResult
    timing: TimingSummary
    cycles: dict[str, np.ndarray]
    sent: SendCounters
    receiver: ReceiverState
    envelope_clamps: np.ndarray
    #: Every datagram in and out (None for a link opened without one).
    record: LinkRecord | None = None
    #: What ``saros replay`` needs besides the record: the resolved peer
    #: and the receive socket's address.
    peer: tuple[str, int | None] = ("", None)
    local_address: tuple[str, int] = ("", 0)
    delay: DelaySummary = field(default_factory=lambda: DelaySummary.of(np.zeros(0)))
    #: Why the real-time drive ended the run ("" when it did not): an abort,
    #: or a run that never closed the loop.
    drive_error: str = ""
    #: The facility's target as the arm got it, every log period: "time"
    #: (s) and "target_position_W" (m, in W; predicted with
    #: hil.target_prediction).
    target_log: dict[str, np.ndarray] = field(default_factory=dict)

    def summary_lines(self) -> list[str]:
        rejected = {k: v for k, v in self.receiver.rejected.items() if v}
        clamps = dict(zip(COUNT_NAMES, self.envelope_clamps.astype(int).tolist(), strict=True))
        return [
            *self.timing.lines(),
            f"datagrams sent {self.sent.sent}, send errors {self.sent.error_count}"
            + (f" {self.sent.errors}" if self.sent.errors else ""),
            f"target states accepted {self.receiver.accepted}, lost {self.receiver.lost}, "
            f"resynchronized {self.receiver.resynchronized}, rejected "
            f"{sum(self.receiver.rejected.values())} {rejected if rejected else ''}".rstrip(),
            f"round-trip delay {self.delay.text()}",
            f"envelope clamps (cycles): {clamps}",
        ]


def hil_config(
    scenario: "str | Path | SarosConfig",
    *,
    duration: float | None = None,
    **link_fields: str | None,
) -> SarosConfig:
    """The validated config of a HIL run: ``scenario`` with the link fields
    given (``epos_address``, ``listen_address``, ``peer``, ``interface``,
    ``key_file``; None: the scenario's) and ``duration`` (s) overridden.

    Raises:
        ConfigError: naming the field.
    """
    config = resolve_scenario(scenario)  # a copy of its own
    for name, value in link_fields.items():
        if value is not None:
            setattr(config.hil, name, value)
    if duration is not None:
        config = shortened(config, duration)
    # saros hil paces itself, to the facility's cycle: Drake's pacing on top
    # would only make advances late.
    config.simulator.target_realtime_rate = 0.0
    config = resolve_scenario(config)  # validates the overrides
    check_criteria_signals(config)
    return config


def run_hil(
    scenario: "str | Path | SarosConfig",
    *,
    epos: str | None = None,
    listen: str | None = None,
    peer: str | None = None,
    duration: float | None = None,
    link: HilLink | None = None,
    stall: Callable[[int], None] | None = None,
    meshcat=None,
    stop: Callable[[], str] | None = None,
) -> HilResult:
    """Runs ``scenario`` at real-time rate 1.0 with the EPOS link.

    A run in which no target state from the facility was ever accepted ran
    open loop: it stops with an error (so it does not pass), and says so.

    Args:
        scenario: a shipped name, a YAML path or a config.
        epos, listen, peer: override ``hil.epos_address``,
            ``hil.listen_address``, ``hil.peer``.
        duration: override the scenario's duration (s).
        link: the link to use (tests and the command line open their own);
            opened from the config and closed at the end otherwise.
        stall: called every cycle (tests inject stalls of the loop).
        meshcat: draw the run live in this Meshcat (and record it there).
        stop: polled every cycle; a reason (a signal's name) ends the run
            there, INTERRUPTED, its files still written.

    Raises:
        ConfigError: for bad input, before anything is sent.
    """
    config = hil_config(
        scenario, duration=duration, epos_address=epos, listen_address=listen, peer=peer
    )
    own_link = link is None
    if own_link:
        link = HilLink.open(config)
    hil = config.hil
    monitor = DeadlineMonitor(
        1.0 / hil.rate, hil.lateness_limit, hil.miss_policy, hil.abort_after_misses
    )
    captured = {}

    def drive(simulator, scenario_diagram: ScenarioDiagram, run_duration: float) -> str:
        hil_saros = scenario_diagram.saros
        root = simulator.get_context()
        publisher_context = hil_saros.publisher.GetMyContextFromRoot(root)
        publish = functools.partial(hil_saros.publisher.ForcedPublish, publisher_context)
        if isinstance(link.sender, ProcessSender):
            summary = run_ahead(
                simulator.AdvanceTo,
                publish,
                run_duration,
                monitor,
                link.sender,
                ahead=hil.compute_ahead,
                link_flags=link.flags,
                stall=stall,
                stop=stop,
                priority=SIMULATION_PRIORITY,
            )
        else:
            summary = run_paced(
                simulator.AdvanceTo,
                publish,
                run_duration,
                monitor,
                sent_at=lambda: link.sender.last_sent_at,
                link_flags=link.flags,
                stall=stall,
                stop=stop,
                priority=SIMULATION_PRIORITY,
            )
        receiver = hil_saros.receiver.receiver_state(hil_saros.receiver.GetMyContextFromRoot(root))
        link.alerts.report(receiver.alerts)  # those of the last alert period
        captured["timing"] = summary
        captured["receiver"] = receiver
        captured["clamps"] = (
            hil_saros.publisher.GetOutputPort("clamp_counts").Eval(publisher_context).copy()
        )
        captured["target_log"] = facility_target_log(hil_saros, root)
        captured["drive_error"] = ""
        if summary.aborted:
            captured["drive_error"] = f"aborted: {summary.abort_reason}"
        elif receiver.accepted == 0:
            captured["drive_error"] = (
                f"it ran open loop: no target state from the facility ({peer_text(link.peer)}) "
                "was ever accepted"
            )
        return captured["drive_error"]

    try:
        result, _ = execute_scenario(
            config,
            drive=drive,
            add=functools.partial(add_hil_saros, link=link),
            meshcat=meshcat,
            stop=stop,
        )
    finally:
        if own_link:
            link.close()
    record = link.record
    return HilResult(
        result=result,
        timing=captured["timing"],
        cycles=monitor.record.as_arrays(),
        sent=link.sender.counters,
        receiver=captured["receiver"],
        envelope_clamps=captured["clamps"],
        record=record,
        peer=link.peer,
        local_address=tuple(link.receiver.address[:2]),
        delay=DelaySummary.of(round_trips(record)[1] if record is not None else np.zeros(0)),
        drive_error=captured.get("drive_error", ""),
        target_log=captured.get("target_log", {}),
    )


def facility_target_log(hil_saros, root_context) -> dict[str, np.ndarray]:
    """The HIL diagram's log of the target the arm got (``HilSaros.target_logger``)."""
    data = hil_saros.target_logger.FindLog(root_context)
    return {"time": data.sample_times().copy(), "target_position_W": data.data().T.copy()}


def round_trips(record: LinkRecord) -> tuple[np.ndarray, np.ndarray]:
    """(simulated time consumed, round trip) of every accepted target state
    that measured one (s), in the order they were read."""
    n = record.n_in
    verdict, round_trip = record.in_verdict[:n], record.in_round_trip[:n]
    measured = (verdict == ACCEPTED) & np.isfinite(round_trip)
    return record.in_sim[:n][measured], round_trip[measured]


def cycle_round_trips(hil: HilResult) -> np.ndarray:
    """Per sent cycle, the newest round trip measured at or before its
    simulated time (NaN before the first)."""
    sim_times = hil.cycles["sim_time"]
    if hil.record is None:
        return np.full(len(sim_times), np.nan)
    consumed, values = round_trips(hil.record)
    index = np.searchsorted(consumed, sim_times, side="right") - 1
    return np.where(index >= 0, values[np.maximum(index, 0)] if len(values) else np.nan, np.nan)


def write_hil_files(hil: HilResult, out_dir: Path) -> dict[str, Path]:
    """``timing.csv`` and ``link_record.npz`` (what ``saros replay`` reads)
    in ``out_dir``; label -> path."""
    out_dir = Path(out_dir)
    files = {"timing": write_timing_csv(hil, out_dir / "timing.csv")}
    if hil.record is not None:
        files["link_record"] = write_link_record(hil, out_dir / RECORD_FILE)
    return files


def write_link_record(hil: HilResult, path: Path) -> Path:
    """The record of every datagram, with what a replay needs to rebuild
    the run: the config, the peer, the receive address and the cycles."""
    config = hil.result.config
    host, port = hil.peer
    cycles = hil.cycles
    return hil.record.save(
        path,
        config_yaml=yaml.safe_dump(config_data(config), sort_keys=False),
        scenario=config.scenario.name,
        peer_host=host,
        peer_port=-1 if port is None else port,
        local_host=hil.local_address[0],
        local_port=hil.local_address[1],
        cycle=cycles["cycle"],
        cycle_sim_time=cycles["sim_time"],
        cycle_missed_before=cycles["missed_before"],
        aborted=hil.timing.aborted,
        drive_error=hil.drive_error,
        final_time=hil.result.sim_time,
        started_at=hil.result.started_at.isoformat(),
    )


def write_timing_csv(hil: HilResult, path: Path) -> Path:
    """The per-cycle timing: cycle, sim time, deadline, sent, lateness (s,
    wall clock from the run's start), cycles skipped before it, and the
    newest round-trip delay measured by then (s; empty before the first)."""
    cycles = hil.cycles
    delays = cycle_round_trips(hil)
    with Path(path).open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(
            [
                "cycle",
                "sim_time_s",
                "deadline_s",
                "sent_s",
                "lateness_s",
                "missed_before",
                "round_trip_s",
            ]
        )
        for row in zip(
            cycles["cycle"],
            cycles["sim_time"],
            cycles["deadline"],
            cycles["sent"],
            cycles["lateness"],
            cycles["missed_before"],
            delays,
            strict=True,
        ):
            writer.writerow(
                [
                    int(row[0]),
                    repr(float(row[1])),
                    repr(float(row[2])),
                    repr(float(row[3])),
                    repr(float(row[4])),
                    int(row[5]),
                    repr(float(row[6])) if math.isfinite(row[6]) else "",
                ]
            )
    return Path(path)


def timing_markdown(hil: HilResult) -> str:
    """The protocol's section on real-time behaviour and the link."""
    timing = hil.timing
    lines = [
        "| quantity | value |",
        "|---|---|",
        f"| real-time factor | {timing.realtime_factor:.4f} |",
        f"| cycles sent ({1 / timing.period:g} Hz) | {timing.cycles_sent} |",
        f"| cycles missed (skipped, not sent) | {timing.cycles_missed} "
        f"({timing.missed_fraction:.3%}) |",
        f"| lateness p50 / p99 / max | {timing.lateness_p50 * 1e3:.3f} / "
        f"{timing.lateness_p99 * 1e3:.3f} / {timing.lateness_max * 1e3:.3f} ms |",
        f"| cycles later than the limit | {timing.late_cycles} |",
        f"| compute per cycle p50 / p99 (simulation and publish, of the "
        f"{timing.period * 1e3:g} ms period) | {timing.compute_p50 * 1e3:.3f} / "
        f"{timing.compute_p99 * 1e3:.3f} ms |",
        f"| datagrams sent / send errors | {hil.sent.sent} / {hil.sent.error_count} |",
        f"| target states accepted / lost | {hil.receiver.accepted} / {hil.receiver.lost} |",
        f"| sequence jumps accepted (resynchronized) | {hil.receiver.resynchronized} |",
        "| round-trip delay p50 / p99 / max (chaser state sent to its application "
        "confirmed, less the facility's hold) | "
        + (
            f"{hil.delay.p50 * 1e3:.3f} / {hil.delay.p99 * 1e3:.3f} / {hil.delay.max * 1e3:.3f} ms "
            f"({hil.delay.samples} samples) |"
            if hil.delay.samples
            else "none measured (no target state echoed an applied chaser state) |"
        ),
        "| target prediction (hil.target_prediction) | "
        + (
            "on: the target extrapolated by its velocity over the time since it was read "
            "plus the smoothed round trip |"
            if hil.result.config.hil.target_prediction
            else "off |"
        ),
    ]
    if hil.record is not None:
        unrecorded = hil.record.out_unrecorded + hil.record.in_unrecorded
        lines.append(
            f"| link record ({RECORD_FILE}, for saros replay) | {hil.record.n_out} datagrams out, "
            f"{hil.record.n_in} in"
            + (f", {unrecorded} NOT recorded (the record was full)" if unrecorded else "")
            + " |"
        )
    for kind in REJECTION_KINDS:
        if hil.receiver.rejected[kind]:
            lines.append(f"| rejected: {kind} | {hil.receiver.rejected[kind]} |")
    if timing.aborted:
        lines.append(f"| ABORTED | {timing.abort_reason} |")
    text = "\n".join(lines) + "\n\nPer-cycle timing and round trips: timing.csv."
    if hil.receiver.alerts:
        # What was printed during the run, so the protocol says it too.
        alerts = "\n".join(f"- {alert}" for alert in hil.receiver.alerts)
        text += f"\n\nAlerts during the run (also printed when they happened):\n\n{alerts}"
    return text
