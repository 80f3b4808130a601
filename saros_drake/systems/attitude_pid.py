"""The satellite's attitude PID (Eq. 2.27) as a discrete-time LeafSystem.

The report's law c(t) = Kp er + KI ∫er dt + KD d(er)/dt becomes, at the
samples t_k = k·T of the controller (T = ``AttitudeControlConfig.period``),
the difference equation

    e_k        = log(R_SC)        R_SC = R_WSᵀ R_WC, the rotation vector in S
    u_k        = kp∘e_k + ki∘I_k − kd∘w_WS_S + feedforward_torque_S
    torque_S_k = sat(u_k)         per axis, at ±torque_limit
    I_k+1      = clamp(I_k + T e_k on the unsaturated axes with
                       |e_k| <= integral_band, ±integral_limit)

with the derivative acting on the measured rate (no derivative kick on a
command step) and conditional integration as the anti-windup: the integral
only trims what is left near the command (inside ``integral_band``), so a
large maneuver, or the arm's disturbance during one, does not wind it up. The error is
the rotation vector of the rotation from the measured attitude S to the
commanded one C: it is well defined for any pair of attitudes (robust near
0 and near π) and equals the per-axis difference of the 1-2-3 angles of
chaser-spec.md to first order for small angles about the identity.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import BasicVector, LeafSystem

from saros_drake.config import AttitudeControlConfig
from saros_drake.kinematics import rotation_from_attitude_angles


def rotation_vector(R_AB: RotationMatrix) -> np.ndarray:
    """The rotation vector (axis · angle, angle in [0, π]) of R_AB (rad).

    The axis is the same in A and in B. Computed through the quaternion
    (Eigen's AngleAxis), so it is accurate near 0 (no arccos of a number
    close to 1) and near π (where the axis sign is arbitrary at exactly π).
    """
    angle_axis = R_AB.ToAngleAxis()
    return angle_axis.angle() * angle_axis.axis()


class AttitudePid(LeafSystem):
    """The attitude PID of the satellite, sampled every ``config.period``.

    Input ports:

    - ``X_WS`` (abstract RigidTransform): the satellite pose in W.
    - ``w_WS_S`` (3, rad/s): the satellite angular velocity in W, expressed
      in S.
    - ``attitude_command`` (3, rad): the commanded attitude C as the 1-2-3
      angles (roll, pitch, yaw) of R_WC, chaser-spec.md (not Drake's
      RollPitchYaw).
    - ``enable`` (1): > 0.5 switches the satellite control (propulsion) on.
    - ``feedforward_torque_S`` (3, N·m, in S): optional; when it is not
      connected it counts as zero. It is added before the saturation.

    Output ports, all computed from the discrete state alone (they change only
    at the samples, so the continuous integrator never calls back into
    Python for them):

    - ``torque_S`` (3, N·m, in S): the commanded actuator torque on the
      satellite, |torque_S[i]| ≤ torque_limit[i].
    - ``spatial_force`` (abstract list of one ExternallyAppliedSpatialForce):
      for the plant's applied spatial force input: a pure torque
      F_Bq_W = (torque_W, 0) on the satellite body at its origin, which is
      the satellite's centre of mass (p_BoBq_B = 0). The attitude actuators
      never put a net force on the ensemble.
    - ``integral`` (3, rad·s): the integral of the error I, for monitoring.

    Discrete state (one group of 10, updated every ``config.period`` from
    t = 0):

    - [0:3] ``integral`` I (rad·s), per axis of S, within ±integral_limit;
    - [3] ``enabled``: the enable (0 or 1) seen at the last sample, so that
      a rising edge resets I to zero;
    - [4:7] ``torque_S`` (N·m, in S): the torque of the last sample;
    - [7:10] ``torque_W`` = R_WS(t_k) torque_S (N·m, in W).

    The torque is held constant *in W* between samples (a zero-order hold of
    one period, 1/16 s by default): torque_W is what the plant receives.
    During one hold the satellite turns by |w_WS| T: 1.3 mrad at 0.02 rad/s
    (the peak rate of a 10° step with the default gains), 2 mrad at the
    0.033 rad/s of a combined 10°/-5°/15° maneuver, so the torque seen in S
    drifts from torque_S by at most that fraction (0.2 %) before the next
    sample.

    When ``enable`` ≤ 0.5 the torque is exactly zero and I stays zero. On the
    sample where enable rises, I is reset to zero before it is used.
    """

    #: Slices of the discrete state vector.
    INTEGRAL = slice(0, 3)
    ENABLED = 3
    TORQUE_S = slice(4, 7)
    TORQUE_W = slice(7, 10)
    STATE_SIZE = 10

    def __init__(self, config: AttitudeControlConfig, satellite_body_index: BodyIndex):
        super().__init__()
        # Copies: the config is never written, and later edits to it do not
        # reach a built system.
        self._period = float(config.period)
        self._kp = np.array(config.kp, dtype=float)
        self._ki = np.array(config.ki, dtype=float)
        self._kd = np.array(config.kd, dtype=float)
        self._torque_limit = np.array(config.torque_limit, dtype=float)
        self._integral_limit = np.array(config.integral_limit, dtype=float)
        self._integral_band = np.array(config.integral_band, dtype=float)
        for name in ("kp", "ki", "kd", "torque_limit", "integral_limit", "integral_band"):
            if getattr(self, f"_{name}").shape != (3,):
                values = getattr(config, name)
                raise ValueError(f"AttitudeControlConfig.{name} needs 3 values, got {values}")
        if not self._period > 0.0:
            raise ValueError(f"AttitudeControlConfig.period must be > 0 s, got {config.period!r}")
        self._body_index = BodyIndex(int(satellite_body_index))

        self._X_WS = self.DeclareAbstractInputPort("X_WS", AbstractValue.Make(RigidTransform()))
        self._w_WS_S = self.DeclareVectorInputPort("w_WS_S", 3)
        self._command = self.DeclareVectorInputPort("attitude_command", 3)
        self._enable = self.DeclareVectorInputPort("enable", 1)
        self._feedforward = self.DeclareVectorInputPort("feedforward_torque_S", 3)

        self.DeclareDiscreteState(BasicVector(np.zeros(self.STATE_SIZE)))
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=self._period, offset_sec=0.0, update=self._update
        )

        state_only = {self.xd_ticket()}
        self.DeclareVectorOutputPort(
            "torque_S", 3, self._calc_torque_S, prerequisites_of_calc=state_only
        )
        self.DeclareAbstractOutputPort(
            "spatial_force",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc_spatial_force,
            prerequisites_of_calc=state_only,
        )
        self.DeclareVectorOutputPort(
            "integral", 3, self._calc_integral, prerequisites_of_calc=state_only
        )

    @property
    def period(self) -> float:
        """The sample period (s)."""
        return self._period

    def attitude_error(self, X_WS: RigidTransform, attitude_command) -> np.ndarray:
        """e = log(R_WSᵀ R_WC), the rotation vector from S to C in S (rad)."""
        R_WC = RotationMatrix(rotation_from_attitude_angles(attitude_command))
        return rotation_vector(X_WS.rotation().InvertAndCompose(R_WC))

    def _update(self, context, discrete_state):
        x = discrete_state.get_mutable_value()
        if not self._enable.Eval(context)[0] > 0.5:
            x[:] = 0.0
            return
        integral = np.zeros(3) if x[self.ENABLED] < 0.5 else x[self.INTEGRAL].copy()
        X_WS = self._X_WS.Eval(context)
        error = self.attitude_error(X_WS, self._command.Eval(context))
        demand = self._kp * error + self._ki * integral - self._kd * self._w_WS_S.Eval(context)
        if self._feedforward.HasValue(context):
            demand = demand + self._feedforward.Eval(context)
        torque_S = np.clip(demand, -self._torque_limit, self._torque_limit)
        # Conditional integration: an axis saturated in the direction of its
        # error does not integrate (anti-windup).
        winding = (
            ((demand > self._torque_limit) & (error > 0.0))
            | ((demand < -self._torque_limit) & (error < 0.0))
            | (np.abs(error) > self._integral_band)
        )
        integral = np.where(winding, integral, integral + self._period * error)
        x[self.INTEGRAL] = np.clip(integral, -self._integral_limit, self._integral_limit)
        x[self.ENABLED] = 1.0
        x[self.TORQUE_S] = torque_S
        x[self.TORQUE_W] = X_WS.rotation().multiply(torque_S)

    def _calc_torque_S(self, context, output):
        output.SetFromVector(context.get_discrete_state_vector().value()[self.TORQUE_S])

    def _calc_integral(self, context, output):
        output.SetFromVector(context.get_discrete_state_vector().value()[self.INTEGRAL])

    def _calc_spatial_force(self, context, output):
        torque_W = context.get_discrete_state_vector().value()[self.TORQUE_W]
        force = ExternallyAppliedSpatialForce()
        force.body_index = self._body_index
        force.p_BoBq_B = np.zeros(3)
        force.F_Bq_W = SpatialForce(tau=torque_W, f=np.zeros(3))
        output.set_value([force])
