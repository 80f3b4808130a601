"""The satellite's attitude PID (Eq. 2.27) as a discrete-time LeafSystem.

The report's law c(t) = Kp er + KI ∫er dt + KD d(er)/dt becomes, at the
samples t_k = k·T of the controller (T = ``AttitudeControlConfig.period``),
the difference equation

    e_k        = log(R_SC)        R_SC = R_WSᵀ R_WC, the rotation vector in S
    u_k        = kp∘e_k + ki∘I_k − kd∘w_WS_S + feedforward_torque_S
                 + compensation_torque_S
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
from pydrake.systems.framework import ValueProducer

from saros_drake.config import AttitudeControlConfig
from saros_drake.kinematics import rotation_from_attitude_angles
from saros_drake.systems.leaf import DiscreteLeafSystem

# Shared read-only values the callbacks write (copied into the state).
_ZEROS = np.zeros(3)
_ZEROS.flags.writeable = False
_ONE = np.ones(1)
_ONE.flags.writeable = False


def rotation_vector(R_AB: RotationMatrix) -> np.ndarray:
    """The rotation vector (axis · angle, angle in [0, π]) of R_AB (rad).

    The axis is the same in A and in B. Computed through the quaternion
    (Eigen's AngleAxis), so it is accurate near 0 (no arccos of a number
    close to 1) and near π (where the axis sign is arbitrary at exactly π).
    """
    angle_axis = R_AB.ToAngleAxis()
    return angle_axis.angle() * angle_axis.axis()


class AttitudePid(DiscreteLeafSystem):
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
    - ``compensation_torque_S`` (3, N·m, in S): optional, the same; for
      cooperative control the arm's predicted reaction to cancel over the
      period that starts at the sample (the joint trajectory generator's
      output of the same instant), apart from a user's feed-forward.

    Output ports, all computed from the discrete state alone (they change only
    at the samples, so the continuous integrator never calls back into
    Python for them; the three vector ports are Drake's state output ports):

    - ``torque_S`` (3, N·m, in S): the commanded actuator torque on the
      satellite, |torque_S[i]| ≤ torque_limit[i].
    - ``torque_W`` (3, N·m, in W): the same torque expressed in W, as held
      until the next sample. On a floating satellite whose body origin is its
      centre of mass these are the generalized forces of the free joint's
      rotational velocities (Drake's w_WS_W), which is how ``add_saros``
      applies it: through the plant's applied generalized force input, with
      no Python call per integrator stage.
    - ``spatial_force`` (abstract list of one ExternallyAppliedSpatialForce):
      the same torque for the plant's applied spatial force input: a pure
      torque F_Bq_W = (torque_W, 0) on the satellite body at its origin, which
      is the satellite's centre of mass (p_BoBq_B = 0). The attitude
      actuators never put a net force on the ensemble.
    - ``integral`` (3, rad·s): the integral of the error I, for monitoring.
    - ``feedback_torque_W`` (3, N·m, in W): at a sample, the torque the law
      itself will apply until the next one (saturated, without the
      compensation); computed from the inputs of that instant (zero when
      disabled). The joint feed-forward reads it.

    Discrete state, four groups (indices ``INTEGRAL``, ``ENABLED``,
    ``TORQUE_S``, ``TORQUE_W``), updated every ``config.period`` from t = 0:

    - ``integral`` I (3, rad·s), per axis of S, within ±integral_limit;
    - ``enabled`` (1): the enable (0 or 1) seen at the last sample, so that
      a rising edge resets I to zero;
    - ``torque_S`` (3, N·m, in S): the torque of the last sample;
    - ``torque_W`` = R_WS(t_k) torque_S (3, N·m, in W).

    The torque is held constant *in W* between samples (a zero-order hold of
    one period, 1/8 s by default): torque_W is what the plant receives.
    During one hold the satellite turns by |w_WS| T: 2.5 mrad at 0.02 rad/s
    (the peak rate of a 10° step with the default gains), 4 mrad at the
    0.033 rad/s of a combined 10°/-5°/15° maneuver, so the torque seen in S
    drifts from torque_S by at most that fraction (0.4 %) before the next
    sample.

    When ``enable`` ≤ 0.5 the torque is exactly zero and I stays zero. On the
    sample where enable rises, I is reset to zero before it is used.
    """

    #: Discrete state groups.
    INTEGRAL, ENABLED, TORQUE_S, TORQUE_W = range(4)
    #: Their sizes.
    GROUP_SIZES = (3, 1, 3, 3)

    def __init__(self, config: AttitudeControlConfig, satellite_body_index: BodyIndex):
        super().__init__()
        # Copies: the config is never written, and later edits to it do not
        # reach a built system.
        self._period = float(config.period)
        # Per-axis parameters as tuples of Python floats: the update works on
        # three numbers at a time, where numpy's per-call cost dominates.
        for name in ("kp", "ki", "kd", "torque_limit", "integral_limit", "integral_band"):
            values = getattr(config, name)
            array = np.array(values, dtype=float)
            if array.shape != (3,):
                raise ValueError(f"AttitudeControlConfig.{name} needs 3 values, got {values}")
            setattr(self, f"_{name}", tuple(array.tolist()))
        if not self._period > 0.0:
            raise ValueError(f"AttitudeControlConfig.period must be > 0 s, got {config.period!r}")
        self._body_index = BodyIndex(int(satellite_body_index))

        self._X_WS = self.DeclareAbstractInputPort("X_WS", AbstractValue.Make(RigidTransform()))
        self._w_WS_S = self.DeclareVectorInputPort("w_WS_S", 3)
        self._command = self.DeclareVectorInputPort("attitude_command", 3)
        self._enable = self.DeclareVectorInputPort("enable", 1)
        self._feedforward = self.DeclareVectorInputPort("feedforward_torque_S", 3)
        self._compensation = self.DeclareVectorInputPort("compensation_torque_S", 3)

        groups = [self.DeclareDiscreteState(size) for size in self.GROUP_SIZES]
        self._zero_groups = tuple(np.zeros(size) for size in self.GROUP_SIZES)
        for zeros in self._zero_groups:
            zeros.flags.writeable = False
        self._command_memo = None
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=self._period, offset_sec=0.0, update=self._update
        )
        # The law's own demand at this instant, without the compensation: the
        # update adds that, and the joint trajectory generator reads the
        # torque the law will apply over the coming period (its feed-forward
        # needs it) while the compensation it computes is not yet known.
        self._law = self.DeclareCacheEntry(
            "the law's demand at this sample (without the compensation)",
            ValueProducer(allocate=lambda: AbstractValue.Make(()), calc=self._calc_law),
            prerequisites_of_calc={
                self.input_port_ticket(port.get_index())
                for port in (
                    self._X_WS,
                    self._w_WS_S,
                    self._command,
                    self._enable,
                    self._feedforward,
                )
            }
            | {self.xd_ticket()},
        )

        self.DeclareStateOutputPort("torque_S", groups[self.TORQUE_S])
        self.DeclareStateOutputPort("torque_W", groups[self.TORQUE_W])
        self.DeclareAbstractOutputPort(
            "spatial_force",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc_spatial_force,
            prerequisites_of_calc={self.discrete_state_ticket(groups[self.TORQUE_W])},
        )
        self.DeclareStateOutputPort("integral", groups[self.INTEGRAL])
        self.DeclareVectorOutputPort(
            "feedback_torque_W",
            3,
            self._calc_feedback_torque_W,
            prerequisites_of_calc={self._law.ticket()},
        )

    @property
    def period(self) -> float:
        """The sample period (s)."""
        return self._period

    def attitude_error(self, X_WS: RigidTransform, attitude_command) -> np.ndarray:
        """e = log(R_WSᵀ R_WC), the rotation vector from S to C in S (rad)."""
        return rotation_vector(X_WS.rotation().InvertAndCompose(self._commanded(attitude_command)))

    def _commanded(self, attitude_command) -> RotationMatrix:
        """R_WC of the 1-2-3 angles ``attitude_command`` (rad). The command is
        piecewise constant, so the last one is remembered: a memo of a pure
        function (same angles, same matrix), not state."""
        key = tuple(np.asarray(attitude_command, dtype=float).tolist())
        memo = self._command_memo
        if memo is None or memo[0] != key:
            memo = self._command_memo = (key, RotationMatrix(rotation_from_attitude_angles(key)))
        return memo[1]

    def _calc_law(self, context, value):
        """(demand_S, error, integral, R_WS, R_WS · sat(demand_S)) of this
        sample, or () when disabled: the demand per axis without the
        compensation."""
        if not self._enable.Eval(context)[0] > 0.5:
            value.set_value(())
            return
        group = context.get_discrete_state().get_value
        if group(self.ENABLED)[0] > 0.5:
            integral = group(self.INTEGRAL).tolist()
        else:
            integral = [0.0, 0.0, 0.0]  # rising edge: reset
        X_WS = self._X_WS.Eval(context)
        error = self.attitude_error(X_WS, self._command.Eval(context)).tolist()
        rate = self._w_WS_S.Eval(context).tolist()
        if self._feedforward.HasValue(context):
            feedforward = self._feedforward.Eval(context).tolist()
        else:
            feedforward = (0.0, 0.0, 0.0)
        # Per axis, on Python floats (three numbers: cheaper than numpy).
        demand = [
            kp * e + ki * stored - kd * w + ff
            for kp, ki, kd, e, w, ff, stored in zip(
                self._kp, self._ki, self._kd, error, rate, feedforward, integral, strict=True
            )
        ]
        R_WS = X_WS.rotation().matrix()
        value.set_value((demand, error, integral, R_WS, R_WS.dot(self._saturated(demand))))

    def _calc_feedback_torque_W(self, context, output):
        law = self._law.Eval(context)
        output.SetFromVector(law[4] if law else _ZEROS)

    def _saturated(self, demand):
        return [
            min(max(u, -limit), limit) for u, limit in zip(demand, self._torque_limit, strict=True)
        ]

    def _update(self, context, discrete_state):
        law = self._law.Eval(context)
        set_value = discrete_state.set_value
        if not law:
            for group, zeros in enumerate(self._zero_groups):
                set_value(group, zeros)
            return
        demand, error, integral, R_WS, _ = law
        if self._compensation.HasValue(context):
            demand = [
                u + c
                for u, c in zip(demand, self._compensation.Eval(context).tolist(), strict=True)
            ]
        torque_S = self._saturated(demand)
        next_integral = []
        for u, e, stored, limit, band, bound in zip(
            demand,
            error,
            integral,
            self._torque_limit,
            self._integral_band,
            self._integral_limit,
            strict=True,
        ):
            # Conditional integration: an axis saturated in the direction of
            # its error does not integrate (anti-windup), nor one whose error
            # is outside the band.
            winding = (u > limit and e > 0.0) or (u < -limit and e < 0.0) or abs(e) > band
            stored = stored if winding else stored + self._period * e
            next_integral.append(min(max(stored, -bound), bound))
        set_value(self.INTEGRAL, next_integral)
        set_value(self.ENABLED, _ONE)
        set_value(self.TORQUE_S, torque_S)
        set_value(self.TORQUE_W, R_WS.dot(torque_S))

    def _calc_spatial_force(self, context, output):
        torque_W = context.get_discrete_state(self.TORQUE_W).get_value()
        force = ExternallyAppliedSpatialForce()
        force.body_index = self._body_index
        force.p_BoBq_B = np.zeros(3)
        force.F_Bq_W = SpatialForce(tau=torque_W, f=np.zeros(3))
        output.set_value([force])
