"""A scenario in real time against the EPOS facility (or its emulator)."""

import csv
import functools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from saros_drake.config import SarosConfig
from saros_drake.hil.diagram import HilLink, add_hil_saros
from saros_drake.hil.publisher import COUNT_NAMES
from saros_drake.hil.realtime import DeadlineMonitor, TimingSummary, run_paced
from saros_drake.hil.receiver import REJECTION_KINDS, ReceiverState, peer_text
from saros_drake.hil.sockets import SendCounters
from saros_drake.scenarios import (
    ScenarioDiagram,
    ScenarioResult,
    check_criteria_signals,
    execute_scenario,
    resolve_scenario,
    shortened,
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
        summary = run_paced(
            simulator.AdvanceTo,
            functools.partial(hil_saros.publisher.ForcedPublish, publisher_context),
            run_duration,
            monitor,
            sent_at=lambda: link.sender.last_sent_at,
            link_flags=link.flags,
            stall=stall,
        )
        receiver = hil_saros.receiver.receiver_state(hil_saros.receiver.GetMyContextFromRoot(root))
        link.alerts.report(receiver.alerts)  # those of the last alert period
        captured["timing"] = summary
        captured["receiver"] = receiver
        captured["clamps"] = (
            hil_saros.publisher.GetOutputPort("clamp_counts").Eval(publisher_context).copy()
        )
        if summary.aborted:
            return f"aborted: {summary.abort_reason}"
        if receiver.accepted == 0:
            return (
                f"it ran open loop: no target state from the facility ({peer_text(link.peer)}) "
                "was ever accepted"
            )
        return ""

    try:
        result, _ = execute_scenario(
            config, drive=drive, add=functools.partial(add_hil_saros, link=link), meshcat=meshcat
        )
    finally:
        if own_link:
            link.close()
    return HilResult(
        result=result,
        timing=captured["timing"],
        cycles=monitor.record.as_arrays(),
        sent=link.sender.counters,
        receiver=captured["receiver"],
        envelope_clamps=captured["clamps"],
    )


def write_timing_csv(hil: HilResult, path: Path) -> Path:
    """The per-cycle timing: cycle, sim time, deadline, sent, lateness (s,
    wall clock from the run's start), cycles skipped before it."""
    cycles = hil.cycles
    with Path(path).open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(
            ["cycle", "sim_time_s", "deadline_s", "sent_s", "lateness_s", "missed_before"]
        )
        for row in zip(
            cycles["cycle"],
            cycles["sim_time"],
            cycles["deadline"],
            cycles["sent"],
            cycles["lateness"],
            cycles["missed_before"],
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
        f"| datagrams sent / send errors | {hil.sent.sent} / {hil.sent.error_count} |",
        f"| target states accepted / lost | {hil.receiver.accepted} / {hil.receiver.lost} |",
        f"| sequence jumps accepted (resynchronized) | {hil.receiver.resynchronized} |",
    ]
    for kind in REJECTION_KINDS:
        if hil.receiver.rejected[kind]:
            lines.append(f"| rejected: {kind} | {hil.receiver.rejected[kind]} |")
    if timing.aborted:
        lines.append(f"| ABORTED | {timing.abort_reason} |")
    text = "\n".join(lines) + "\n\nPer-cycle timing: timing.csv."
    if hil.receiver.alerts:
        # What was printed during the run, so the protocol says it too.
        alerts = "\n".join(f"- {alert}" for alert in hil.receiver.alerts)
        text += f"\n\nAlerts during the run (also printed when they happened):\n\n{alerts}"
    return text
