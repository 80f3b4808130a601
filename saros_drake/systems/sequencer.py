"""Plays a scenario's timeline of events into the diagram's inputs."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from saros_drake.config import Event


class ScenarioSequencer(LeafSystem):
    """Piecewise-constant commands from a timeline of events.

    Each event sets some of the four commands at its time; the others keep
    their value. At an event's own time the new value already holds (the
    controllers sampling at that instant see it).

    Output ports:
        satellite_control_enable: vector(1), 1.0 = attitude control on.
        attitude_command: vector(3), 1-2-3 angles of the commanded attitude
            (rad).
        robot_enable: vector(1), 1.0 = robot on.
        target_position_W: vector(3), target point p_WT (m, in W).

    No state: the outputs are a pure function of the context's time, so the
    system is deterministic and restarts with the context.
    """

    def __init__(self, events: list[Event], *, initial_attitude_command, initial_target_W):
        super().__init__()
        times = [0.0]
        rows = [np.concatenate([[0.0], initial_attitude_command, [0.0], initial_target_W])]
        for event in events:
            row = rows[-1].copy()
            if event.satellite_control is not None:
                row[0] = 1.0 if event.satellite_control else 0.0
            if event.attitude_command is not None:
                row[1:4] = event.attitude_command
            if event.robot is not None:
                row[4] = 1.0 if event.robot else 0.0
            if event.target_position_W is not None:
                row[5:8] = event.target_position_W
            if event.time == times[-1]:
                rows[-1] = row
            else:
                times.append(event.time)
                rows.append(row)
        self._times = np.array(times)
        self._rows = np.array(rows)
        for name, columns in (
            ("satellite_control_enable", slice(0, 1)),
            ("attitude_command", slice(1, 4)),
            ("robot_enable", slice(4, 5)),
            ("target_position_W", slice(5, 8)),
        ):
            self.DeclareVectorOutputPort(
                name,
                columns.stop - columns.start,
                lambda context, output, columns=columns: output.SetFromVector(
                    self._row(context.get_time())[columns]
                ),
                prerequisites_of_calc={self.time_ticket()},
            )

    def _row(self, time: float) -> np.ndarray:
        return self._rows[np.searchsorted(self._times, time, side="right") - 1]

    @property
    def switch_times(self) -> np.ndarray:
        """The times (s) at which some command changes."""
        return self._times[1:].copy()
