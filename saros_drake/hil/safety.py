"""The safety reaction when the facility's data goes stale."""

import numpy as np
from pydrake.systems.framework import BasicVector

from saros_drake.hil.wire import Status
from saros_drake.systems.leaf import DiscreteLeafSystem


class SafetySupervisor(DiscreteLeafSystem):
    """Between the commands and the SAROS diagram: holds when data is stale.

    While ``stale`` is set: the robot is switched off (the trajectory
    generator then brings the arm to rest within its limits), the attitude
    control is switched on and commanded to the attitude measured when the
    data went stale. When valid data returns, the commands pass through
    again (the generator re-targets from rest, without a jump).

    Input ports:
        stale: vector(1), > 0.5 when the facility data is stale.
        attitude_angles: vector(3), the measured 1-2-3 angles (rad).
        attitude_command, satellite_control_enable, robot_enable: the
            requested commands (3, 1, 1).

    Output ports: attitude_command (3), satellite_control_enable (1),
    robot_enable (1): what the SAROS diagram gets; status (1):
    Status.SAFETY_HOLD while holding.

    Discrete state: [holding (1), held attitude (3)], sampled every
    ``period`` (the link's cycle).
    """

    def __init__(self, period: float):
        super().__init__()
        self._stale = self.DeclareVectorInputPort("stale", 1)
        self._measured = self.DeclareVectorInputPort("attitude_angles", 3)
        self._command = self.DeclareVectorInputPort("attitude_command", 3)
        self._control = self.DeclareVectorInputPort("satellite_control_enable", 1)
        self._robot = self.DeclareVectorInputPort("robot_enable", 1)
        self.DeclareDiscreteState(BasicVector(np.zeros(4)))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort("attitude_command", 3, self._calc_command)
        self.DeclareVectorOutputPort("satellite_control_enable", 1, self._calc_control)
        self.DeclareVectorOutputPort("robot_enable", 1, self._calc_robot)
        self.DeclareVectorOutputPort(
            "status",
            1,
            lambda c, o: o.SetAtIndex(0, float(Status.SAFETY_HOLD) if self._holding(c) else 0.0),
            {self.xd_ticket()},
        )

    @staticmethod
    def _holding(context) -> bool:
        return context.get_discrete_state_vector().GetAtIndex(0) > 0.5

    def _update(self, context, discrete_state):
        x = discrete_state.get_mutable_vector()
        stale = self._stale.Eval(context)[0] > 0.5
        if stale and not self._holding(context):
            x.SetFromVector(np.concatenate([[1.0], self._measured.Eval(context)]))
        elif not stale:
            x.SetAtIndex(0, 0.0)

    def _calc_command(self, context, output):
        if self._holding(context):
            output.SetFromVector(context.get_discrete_state_vector().value()[1:4])
        else:
            output.SetFromVector(self._command.Eval(context))

    def _calc_control(self, context, output):
        output.SetAtIndex(0, 1.0 if self._holding(context) else self._control.Eval(context)[0])

    def _calc_robot(self, context, output):
        output.SetAtIndex(0, 0.0 if self._holding(context) else self._robot.Eval(context)[0])
