"""ScenarioSequencer: the timeline of a scenario's events as held commands."""

import numpy as np
import pytest

from saros_drake.config import Event
from saros_drake.systems.sequencer import ScenarioSequencer

EVENTS = [
    Event(time=0.0, satellite_control=False, robot=False),
    Event(time=20.0, satellite_control=True, attitude_command=[0.1, -0.2, 0.3]),
    Event(time=20.0, robot=True),  # same time: merged with the one before
    Event(time=50.0, target_position_W=[2.0, 1.0, 3.0]),
    Event(time=70.0, satellite_control=False),
]


def _commands(sequencer, context, time):
    context.SetTime(time)
    return {
        name: sequencer.GetOutputPort(name).Eval(context).copy()
        for name in (
            "satellite_control_enable",
            "attitude_command",
            "robot_enable",
            "target_position_W",
        )
    }


@pytest.fixture
def sequencer():
    return ScenarioSequencer(
        EVENTS, initial_attitude_command=[0.0, 0.0, 0.0], initial_target_W=[1.8, 0.0, 1.5]
    )


def test_commands_hold_between_events_and_change_at_them(sequencer):
    context = sequencer.CreateDefaultContext()
    expected = [
        # time: control, command, robot, target
        (0.0, 0.0, [0.0, 0.0, 0.0], 0.0, [1.8, 0.0, 1.5]),
        (19.999999, 0.0, [0.0, 0.0, 0.0], 0.0, [1.8, 0.0, 1.5]),
        # At an event's own time its values already hold.
        (20.0, 1.0, [0.1, -0.2, 0.3], 1.0, [1.8, 0.0, 1.5]),
        (49.9, 1.0, [0.1, -0.2, 0.3], 1.0, [1.8, 0.0, 1.5]),
        (50.0, 1.0, [0.1, -0.2, 0.3], 1.0, [2.0, 1.0, 3.0]),
        (70.0, 0.0, [0.1, -0.2, 0.3], 1.0, [2.0, 1.0, 3.0]),
        # Long after the last event: still its values.
        (1e4, 0.0, [0.1, -0.2, 0.3], 1.0, [2.0, 1.0, 3.0]),
    ]
    for time, control, command, robot, target in expected:
        values = _commands(sequencer, context, time)
        assert values["satellite_control_enable"].tolist() == [control], time
        assert values["attitude_command"].tolist() == command, time
        assert values["robot_enable"].tolist() == [robot], time
        assert values["target_position_W"].tolist() == target, time


def test_switch_times_and_no_state(sequencer):
    np.testing.assert_array_equal(sequencer.switch_times, [20.0, 50.0, 70.0])
    context = sequencer.CreateDefaultContext()
    assert context.num_total_states() == 0
    # Outputs depend on time alone: two contexts agree at every time.
    other = sequencer.CreateDefaultContext()
    for time in (3.0, 20.0, 64.0):
        a, b = _commands(sequencer, context, time), _commands(sequencer, other, time)
        assert all(np.array_equal(a[name], b[name]) for name in a)
