"""What the report plots, computed from the plant's own outputs."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.framework import (
    BasicVector,
    NumericParameterIndex,
    ValueProducer,
)

from saros_drake.chain import JointChain
from saros_drake.kinematics import (
    attitude_angles_of_rotations,
    attitude_angles_unchecked,
    rotations_from_quaternions,
)
from saros_drake.model import ChaserHandles
from saros_drake.signals import SIGNALS
from saros_drake.systems.leaf import DiscreteLeafSystem

#: What the controllers sample every period: name -> size (the registry's).
SATELLITE_SIGNALS = {
    name: SIGNALS[name].size for name in ("attitude_angles", "satellite_angular_velocity")
}
#: What the plots and criteria need besides, in the column order of
#: :meth:`ChaserMonitor.derived_signals`: name -> size (the registry's).
MONITOR_DERIVED_SIGNALS = {
    name: SIGNALS[name].size
    for name in (
        "robot_force_on_satellite",
        "robot_torque_on_satellite",
        "ensemble_com_W",
        "ensemble_inertia_S",
        "end_effector_position_W",
        "distance_error",
    )
}
#: What a log derives from the monitor's ``inputs_record`` after the run:
#: name -> size, in the column order of :meth:`ChaserMonitor.satellite_signals`
#: and then :meth:`ChaserMonitor.derived_signals`.
RECORDED_SIGNALS = {**SATELLITE_SIGNALS, **MONITOR_DERIVED_SIGNALS}


class ChaserMonitor(DiscreteLeafSystem):
    """Derives the chaser's monitored signals from the plant's output ports.

    Input ports:
        body_poses: abstract list of RigidTransform X_WB indexed by BodyIndex
            (the plant's ``body_poses`` output), for ``chaser_pose``.
        plant_state: vector, the plant's state [q; v] (its ``state`` output).
        reaction_forces: abstract list of SpatialForce F_CJc_Jc indexed by
            JointIndex (the plant's ``reaction_forces`` output). Drake's joint
            reaction includes the actuator torque along the joint axis.
        target_position_W: vector(3), the target point p_WT (m).

    Output ports:
        chaser_pose: abstract RigidTransform X_WS, the satellite pose in W.
        attitude_angles: vector(3), 1-2-3 angles of R_WS (rad), chaser-spec.
        satellite_angular_velocity: vector(3), w_WS_S (rad/s, in S).
        robot_force_on_satellite: vector(3), the force the arm exerts on the
            satellite through joint1, in S (N).
        robot_torque_on_satellite: vector(3), the torque of that load about
            the satellite CoM, in S (N·m).
        ensemble_com_W: vector(3), the ensemble CoM p_WCcm (m, in W).
        ensemble_inertia_S: vector(9), the ensemble inertia about its CoM,
            expressed in S, row-major 3×3 (kg·m²).
        end_effector_position_W: vector(3), p_WE (m).
        distance_error: vector(1), |p_WE - p_WT| (m).
        inputs_record: vector(:attr:`record_size`), what the signals
            above are computed from: the chaser's positions in the plant's
            state (the satellite's quaternion [w x y z] and p_WS, the joint
            angles), w_WS_W, the joint-1 reaction F_L0Jc_Jc as (torque,
            force), and p_WT. A logger records this (one Python call, no
            arithmetic) and :meth:`satellite_signals` and
            :meth:`derived_signals` turn a whole log of it into the signals
            at once: the latter with the same code the ports use, the bodies'
            poses from the plant's joint frames and axes, vectorised over the
            rows (pydrake's pose list, converted at every sample, cost more
            than the rest of the record).

    No state. The outputs come from the ports' own caches and one cache
    entry (the derived signals), each computed once per change of what it
    depends on and only when someone asks (a logger, a controller's
    sample), never at integrator stages.
    """

    def __init__(self, plant: MultibodyPlant, chaser: ChaserHandles):
        super().__init__()
        # The bodies' mass properties are a numeric parameter (the plant's
        # defaults unless set_mass_properties says otherwise), so that a study
        # disperses them in the Context of one built diagram, the plant's and
        # this system's alike.
        self._bodies = [int(body.index()) for body in chaser.bodies]
        self._satellite = int(chaser.satellite.index())
        default = mass_properties_vector([body.default_spatial_inertia() for body in chaser.bodies])
        self._mass_parameter = self.DeclareNumericParameter(BasicVector(default))
        self._default_mass_properties = default
        self._default_mass_model = _MassModel(default)
        joint1 = chaser.joints[0]
        self._joint1 = int(joint1.index())
        self._chain = JointChain(plant, chaser)
        X_L0Jc = joint1.frame_on_child().GetFixedPoseInBodyFrame()
        self._R_L0Jc = X_L0Jc.rotation().matrix()
        self._p_L0Jc = X_L0Jc.translation()
        self._p_L2E_h = np.append(chaser.end_effector.GetFixedPoseInBodyFrame().translation(), 1.0)
        # Rows of the satellite, link0 and link2 among self._bodies.
        self._satellite_row = self._bodies.index(self._satellite)
        self._link0_row = self._bodies.index(int(joint1.child_body().index()))
        self._link2_row = self._bodies.index(int(chaser.end_effector.body().index()))
        # The record's rows of the plant's state: the positions, then w_WS_W.
        self._w_rows = self._chain.velocity_rows[:3]
        self._num_positions = len(self._chain.position_rows)
        self._state_rows = np.concatenate([self._chain.position_rows, self._w_rows])

        self.body_poses_input = self.DeclareAbstractInputPort(
            "body_poses", plant.get_body_poses_output_port().Allocate()
        )
        self.plant_state_input = self.DeclareVectorInputPort(
            "plant_state", plant.num_multibody_states()
        )
        self.reaction_forces_input = self.DeclareAbstractInputPort(
            "reaction_forces", plant.get_reaction_forces_output_port().Allocate()
        )
        self.target_input = self.DeclareVectorInputPort("target_position_W", 3)

        def ticket(port):
            return self.input_port_ticket(port.get_index())

        # The satellite's pose, which the controllers and the ports below
        # read from this port's own cache.
        poses = {ticket(self.body_poses_input)}
        self._pose = self.DeclareAbstractOutputPort(
            "chaser_pose",
            lambda: AbstractValue.Make(RigidTransform()),
            lambda context, output: output.set_value(
                self.body_poses_input.Eval(context)[self._satellite]
            ),
            prerequisites_of_calc=poses,
        )
        # The record is an output port's own cache (a logger's one Python
        # call a sample); the derived signals evaluate that port.
        record_inputs = {
            ticket(self.plant_state_input),
            ticket(self.reaction_forces_input),
            ticket(self.target_input),
        }
        self._record = self.DeclareVectorOutputPort(
            "inputs_record",
            self.record_size,
            self._calc_record,
            prerequisites_of_calc=record_inputs,
        )
        self._derived = self.DeclareCacheEntry(
            "derived signals",
            ValueProducer(
                allocate=lambda: AbstractValue.Make(
                    np.zeros(sum(MONITOR_DERIVED_SIGNALS.values()))
                ),
                calc=lambda context, value: value.set_value(
                    self.derived_signals(
                        self._record.Eval(context)[None, :], self.mass_properties(context)
                    )[0]
                ),
            ),
            prerequisites_of_calc={
                *record_inputs,
                self.numeric_parameter_ticket(NumericParameterIndex(self._mass_parameter)),
            },
        )
        # The satellite's attitude and rate, what the controllers sample
        # every period (the rate), apart from what only a logger asks for
        # (the arm's load needs the plant's forward dynamics).
        self.DeclareVectorOutputPort(
            "attitude_angles",
            SATELLITE_SIGNALS["attitude_angles"],
            self._calc_attitude_angles,
            prerequisites_of_calc=poses,
        )
        self.DeclareVectorOutputPort(
            "satellite_angular_velocity",
            SATELLITE_SIGNALS["satellite_angular_velocity"],
            self._calc_satellite_rate,
            prerequisites_of_calc={*poses, ticket(self.plant_state_input)},
        )
        start = 0
        for name, width in MONITOR_DERIVED_SIGNALS.items():
            self.DeclareVectorOutputPort(
                name,
                width,
                lambda context, output, rows=slice(start, start + width): output.SetFromVector(
                    self._derived.Eval(context)[rows]
                ),
                prerequisites_of_calc={self._derived.ticket()},
            )
            start += width

    @property
    def record_size(self) -> int:
        """The size of ``inputs_record``: the chaser's positions, 3, 6, 3."""
        return len(self._state_rows) + 9

    def _calc_attitude_angles(self, context, output):
        output.SetFromVector(
            attitude_angles_unchecked(self._pose.Eval(context).rotation().matrix())
        )

    def _calc_satellite_rate(self, context, output):
        R_WS = self._pose.Eval(context).rotation().matrix()
        output.SetFromVector(R_WS.T.dot(self.plant_state_input.Eval(context)[self._w_rows]))

    def _calc_record(self, context, output):
        F_L0Jc_Jc = self.reaction_forces_input.Eval(context)[self._joint1]
        output.SetFromVector(
            np.concatenate(
                [
                    self.plant_state_input.Eval(context)[self._state_rows],
                    F_L0Jc_Jc.rotational(),
                    F_L0Jc_Jc.translational(),
                    self.target_input.Eval(context),
                ]
            )
        )

    def mass_properties(self, context) -> np.ndarray:
        """The bodies' mass properties this system's ``context`` holds (see
        :func:`mass_properties_vector`)."""
        return context.get_numeric_parameter(self._mass_parameter).value()

    def set_mass_properties(self, context, M_BBo_B: list[SpatialInertia]) -> None:
        """Sets the mass properties of the chaser's bodies (satellite, link0,
        link1, link2; each about its body origin, in its body frame) in this
        system's ``context``: the plant's context must be given the same
        (``Saros.set_mass_properties`` does both)."""
        context.get_mutable_numeric_parameter(self._mass_parameter).SetFromVector(
            mass_properties_vector(M_BBo_B)
        )

    def satellite_signals(self, records: np.ndarray) -> np.ndarray:
        """The first two signals, one row per row of ``records`` (N ×
        record_size): N × 6 columns in the order of :data:`SATELLITE_SIGNALS`,
        the values the ports give (to 1e-15) for a whole log at once."""
        positions = self._num_positions
        R_WS = rotations_from_quaternions(records[:, :4])
        w_WS_W = records[:, positions : positions + 3]
        w_WS_S = (R_WS.transpose(0, 2, 1) @ w_WS_W[:, :, None])[:, :, 0]
        return np.concatenate([attitude_angles_of_rotations(R_WS), w_WS_S], axis=1)

    def derived_signals(
        self, records: np.ndarray, mass_properties: np.ndarray | None = None
    ) -> np.ndarray:
        """The signals after the first two, one row per row of ``records``
        (N × record_size, rows of ``inputs_record``): N × 22 columns in the
        order of :data:`MONITOR_DERIVED_SIGNALS`. Vectorised over the rows: the ports
        call it with one row, a log's post-processing with all of them.
        ``mass_properties``: the bodies' (:meth:`mass_properties` of the
        run's context); by default the plant's defaults."""
        if mass_properties is None or np.array_equal(
            mass_properties, self._default_mass_properties
        ):
            model = self._default_mass_model
        else:
            model = _MassModel(mass_properties)
        count = len(records)
        X_WB = self._chain.body_poses(records[:, : self._num_positions])
        tau_Jc, f_Jc = records[:, -9:-6], records[:, -6:-3]
        p_WT = records[:, -3:]
        R_WS = X_WB[:, self._satellite_row, :, :3]
        p_WS = X_WB[:, self._satellite_row, :, 3]
        R_SW = R_WS.transpose(0, 2, 1)

        # The arm's load on the satellite. Drake gives the reaction on the
        # child link0 at Jc (= A, the joint1 origin); the satellite feels the
        # opposite at the same point (Newton's third law).
        X_WL0 = X_WB[:, self._link0_row]
        R_SL0 = R_SW @ X_WL0[:, :, :3]
        R_SJc = R_SL0 @ self._R_L0Jc
        f_S = -(R_SJc @ f_Jc[:, :, None])[:, :, 0]
        tau_Jc_S = -(R_SJc @ tau_Jc[:, :, None])[:, :, 0]
        p_SJc_S = (R_SW @ (X_WL0[:, :, 3] - p_WS)[:, :, None])[:, :, 0] + R_SL0 @ self._p_L0Jc
        # About the satellite's CoM (its body origin unless a study moved it).
        p_SJc_S = p_SJc_S - model.p_BBcm_h[self._satellite_row, :3, 0]
        tau_S = tau_Jc_S + np.cross(p_SJc_S, f_S)

        # Ensemble CoM in W and inertia about it in S (Eq. 2.15 per body):
        # I_C = Σ_b R_SB I_b R_SBᵀ + Σ_b m_b (|d_b|² E - d_b d_bᵀ), d_b the
        # body CoM from the ensemble CoM, in S.
        p_WBcm = (X_WB @ model.p_BBcm_h)[:, :, :, 0]
        p_WCcm = model.mass_fractions @ p_WBcm
        d_S = (p_WBcm - p_WCcm[:, None, :]) @ R_WS  # rows: R_WSᵀ (p_WBcm - p_WCcm)
        # Principal axes of every body in S, side by side: count × 3 × 3B.
        axes_S = R_SW[:, None] @ X_WB[:, :, :, :3] @ model.principal_axes_B
        axes_S = axes_S.transpose(0, 2, 1, 3).reshape(count, 3, -1)
        inertia_S = (axes_S * model.principal_moments) @ axes_S.transpose(0, 2, 1)
        weighted = d_S * model.masses[:, None]
        inertia_S -= weighted.transpose(0, 2, 1) @ d_S
        inertia_S += (weighted * d_S).sum(axis=(1, 2))[:, None, None] * np.eye(3)

        p_WE = X_WB[:, self._link2_row] @ self._p_L2E_h
        distance = np.sqrt(((p_WE - p_WT) ** 2).sum(axis=1))
        return np.concatenate(
            [f_S, tau_S, p_WCcm, inertia_S.reshape(count, 9), p_WE, distance[:, None]], axis=1
        )


#: Numbers per body in :func:`mass_properties_vector`.
MASS_PROPERTIES_PER_BODY = 10


def mass_properties_vector(M_BBo_B: list[SpatialInertia]) -> np.ndarray:
    """Bodies' spatial inertias (each about its origin Bo, in B) as one
    vector: per body m, p_BoBcm_B (3), and the inertia about Bcm in B as
    Ixx, Iyy, Izz, Ixy, Ixz, Iyz."""
    rows = []
    for M in M_BBo_B:
        p_BoBcm_B = M.get_com()
        I_BBcm_B = M.Shift(p_BoBcm_B).CalcRotationalInertia()
        rows.append([M.get_mass(), *p_BoBcm_B, *I_BBcm_B.get_moments(), *I_BBcm_B.get_products()])
    return np.array(rows, dtype=float).reshape(-1)


class _MassModel:
    """What :meth:`ChaserMonitor.derived_signals` needs of the bodies' mass
    properties (a :func:`mass_properties_vector`), computed once."""

    def __init__(self, vector: np.ndarray):
        rows = np.asarray(vector, dtype=float).reshape(-1, MASS_PROPERTIES_PER_BODY)
        self.masses = rows[:, 0].copy()
        self.mass_fractions = self.masses / self.masses.sum()
        # Body CoMs in homogeneous form [p_BBcm; 1], for X_WB (3×4) @ it.
        self.p_BBcm_h = np.concatenate([rows[:, 1:4], np.ones((len(rows), 1))], axis=1)[:, :, None]
        # Each body's inertia about its CoM as V_b diag(λ_b) V_bᵀ (principal
        # axes), so that the rotated inertias of all bodies add up in one
        # matrix product: Σ_b (R V_b) λ_b (R V_b)ᵀ.
        principal = [np.linalg.eigh(_inertia_matrix(row[4:])) for row in rows]
        self.principal_moments = np.array([moments for moments, _ in principal]).reshape(-1)
        self.principal_axes_B = np.array([axes for _, axes in principal])


def _inertia_matrix(moments_products: np.ndarray) -> np.ndarray:
    Ixx, Iyy, Izz, Ixy, Ixz, Iyz = moments_products
    return np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]])
