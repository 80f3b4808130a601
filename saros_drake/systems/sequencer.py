"""Plays a scenario's timeline of events into the diagram's inputs."""

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Demultiplexer, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from saros_drake.config import Event, SarosConfig
from saros_drake.signals import SIGNALS

#: The commands, in the order of the timeline's rows: name -> size. Each is
#: an input of the SAROS diagram (saros_drake.signals), of that name.
COMMANDS = {
    name: SIGNALS[name].size
    for name in (
        "satellite_control_enable",
        "attitude_command",
        "robot_enable",
        "target_position_W",
    )
}


class ScenarioSequencer(Diagram):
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

    No state: the outputs are a zero-order hold of the timeline at the
    context's time (Drake's C++ TrajectorySource of a piecewise-constant
    PiecewisePolynomial, then a Demultiplexer), so the system is
    deterministic, restarts with the context and costs no Python call when
    the controllers sample it.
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
        # A zero-order hold needs a segment after the last switch; beyond its
        # end the polynomial holds its last value, so one second will do.
        timeline = PiecewisePolynomial.ZeroOrderHold(
            [*times, times[-1] + 1.0], np.array([*rows, rows[-1]]).T
        )
        builder = DiagramBuilder()
        source = builder.AddNamedSystem("timeline", TrajectorySource(timeline))
        split = builder.AddNamedSystem("commands", Demultiplexer(list(COMMANDS.values())))
        builder.Connect(source.get_output_port(), split.get_input_port())
        for index, name in enumerate(COMMANDS):
            builder.ExportOutput(split.get_output_port(index), name)
        builder.BuildInto(self)

    @property
    def switch_times(self) -> np.ndarray:
        """The times (s) at which some command changes."""
        return self._times[1:].copy()


def scenario_sequencer(config: SarosConfig, initial_target_W) -> ScenarioSequencer:
    """The sequencer of a validated ``config``'s scenario: its events, the
    initial attitude as the first attitude command and ``initial_target_W``
    (the handle, p_WH) as the first target."""
    return ScenarioSequencer(
        config.scenario.events,
        initial_attitude_command=config.initial_state.attitude,
        initial_target_W=initial_target_W,
    )
