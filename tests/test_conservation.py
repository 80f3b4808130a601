"""Free-floating chaser, no external force: CoM and momentum are conserved.

The TRR arm tracks smooth sinusoidal joint references for 120 s under a PD law
(joint torques only, internal to the ensemble), starting from a tumbling,
drifting satellite: w_WS = (0.01, -0.005, 0.008) rad/s, v_WS = (0.02, -0.01,
0.005) m/s. Then the ensemble momentum h_W (angular about W's origin and about
the moving ensemble CoM, and linear) stays at its initial value and the CoM
moves uniformly, p_com(t) = p_com(0) + t L(0)/m. Every 0.5 s the test takes

- CoM drift: max |p_com(t) - p_com(0) - t L(0)/m| (m),
- dH/H: max |H(t) - H(0)| / |H(0)|, about the CoM and about W's origin
  (the larger of the two is shown),
- dL/L: max |L(t) - L(0)| / |L(0)|,

and asserts bounds a few times above what was measured. Kinetic energy is not
conserved while the joint torques do work, so it is checked only on a coast
(zero torque, joints spinning freely). Peak joint torque is 22.5 N·m, below the
100 N·m effort limits. Measured on drake 1.51.1 (py3.11) and 1.58 (py3.12),
identical to the digits shown; wall time is one 120 s run on a 2-core machine:

| run (RK3 max step, acc.) | CoM (m) | dH/H    | dL/L    | wall  | bounds            |
|--------------------------|---------|---------|---------|-------|-------------------|
| RK3 1 ms, 1e-6           | 2.7e-11 | 1.3e-10 | 8.7e-11 | 3.6 s | -                 |
| RK3 10 ms, 1e-6          | 1.3e-07 | 5.4e-08 | 1.8e-07 | 0.6 s | -                 |
| RK3 1/64 s, 1e-6         | 1.8e-07 | 7.2e-08 | 2.7e-07 | 0.6 s | 1e-6 5e-7 1e-6    |
| RK3 1/64 s, 1e-8         | 1.9e-09 | 7.5e-10 | 2.8e-09 | 2.5 s | 1e-8 5e-9 1e-8    |
| discrete 1 ms            | 9.0e-04 | 3.2e-03 | 2.5e-03 | 1.7 s | 3e-3 1e-2 1e-2    |
| discrete 10 ms           | 9.0e-03 | 3.2e-02 | 2.6e-02 | 0.2 s | -                 |
| coast, RK3 1/64 s, 1e-6  | 1.1e-11 | 6.5e-11 | 1.1e-11 | 0.2 s | 1e-10 3e-10 1e-10 |

The coast's kinetic energy changes by 2.6e-11 relative (bound 1e-10). The
discrete plant's drift is first order in its step (x10 from 1 ms to 10 ms): it
is its integration scheme, not a coupling error. Two negative controls, on the
continuous 1/64 s, 1e-6 settings, must break the bounds by at least 1e3: the
joint-1 torque applied to link0 with its reaction on the satellite cancelled
(measured dH/H 1.4, CoM and L untouched), and a 0.01 N leak on the satellite
(CoM 0.124 m = F t^2 / 2m, dL/L 0.19, dH/H 0.038).
"""

import time

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.math import SpatialForce, SpatialVelocity
from pydrake.multibody.plant import ExternallyAppliedSpatialForce, MultibodyPlant
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import (
    Adder,
    ConstantValueSource,
    ConstantVectorSource,
    MatrixGain,
    Multiplexer,
    Sine,
)

from saros_drake.model import add_chaser

T_END = 120.0
SAMPLE = 0.5
# q_ref(t) = OFFSET + AMPLITUDE sin(OMEGA t + PHASE), per joint.
AMPLITUDE = np.array([0.8, 0.5, 0.7])
OFFSET = np.array([0.0, 0.4, 1.0])
OMEGA = 2 * np.pi / np.array([12.0, 9.0, 7.0])
PHASE = np.array([0.0, 0.5, 1.0])
KP = np.full(3, 200.0)  # N·m/rad
KD = np.full(3, 60.0)  # N·m·s/rad
W0 = np.array([0.01, -0.005, 0.008])  # rad/s, satellite in W
V0 = np.array([0.02, -0.01, 0.005])  # m/s
COAST_RATES = np.array([0.05, -0.04, 0.06])  # rad/s

# Bounds: (CoM drift m, dH/H, dL/L[, dK/K]).
BOUNDS_RK3_64HZ = {1e-6: (1e-6, 5e-7, 1e-6), 1e-8: (1e-8, 5e-9, 1e-8)}
BOUNDS_DISCRETE_1MS = (3e-3, 1e-2, 1e-2)
BOUNDS_COAST = (1e-10, 3e-10, 1e-10, 1e-10)
NEGATIVE_MARGIN = 1e3


class _CancelJoint1Reaction(LeafSystem):
    """Negative control: puts +tau1 about A's z on the satellite, so that the
    joint-1 torque acts on link0 with no reaction (a broken coupling)."""

    def __init__(self, plant, satellite):
        super().__init__()
        self._index = satellite.index()
        self._poses = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()])
        )
        self._tau = self.DeclareVectorInputPort("tau", 3)
        self.DeclareAbstractOutputPort(
            "forces",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc,
        )

    def _calc(self, context, output):
        R_WS = self._poses.Eval(context)[self._index].rotation()
        force = ExternallyAppliedSpatialForce()
        force.body_index = self._index
        force.p_BoBq_B = np.zeros(3)
        tau1 = self._tau.Eval(context)[0]
        force.F_Bq_W = SpatialForce(R_WS @ np.array([0.0, 0.0, tau1]), np.zeros(3))
        output.set_value([force])


def _build(time_step, *, actuated=True, negative=None):
    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(time_step))
    handles = add_chaser(plant)
    plant.Finalize()
    # Joint state [q1 q2 q3 v1 v2 v3] out of the plant state [q; v].
    select = np.zeros((6, plant.num_multibody_states()))
    for i, joint in enumerate(handles.joints):
        select[i, joint.position_start()] = 1.0
        select[3 + i, plant.num_positions() + joint.velocity_start()] = 1.0
    if actuated:
        sine = builder.AddSystem(Sine(AMPLITUDE, OMEGA, PHASE))
        reference = builder.AddSystem(Multiplexer([3, 3]))
        builder.Connect(sine.get_output_port(0), reference.get_input_port(0))
        builder.Connect(sine.get_output_port(1), reference.get_input_port(1))
        offset = builder.AddSystem(ConstantVectorSource(np.r_[OFFSET, np.zeros(3)]))
        minus_state = builder.AddSystem(MatrixGain(-select))
        builder.Connect(plant.get_state_output_port(), minus_state.get_input_port())
        error = builder.AddSystem(Adder(3, 6))
        builder.Connect(reference.get_output_port(), error.get_input_port(0))
        builder.Connect(offset.get_output_port(), error.get_input_port(1))
        builder.Connect(minus_state.get_output_port(), error.get_input_port(2))
        pd = builder.AddSystem(MatrixGain(np.hstack([np.diag(KP), np.diag(KD)])))
        builder.Connect(error.get_output_port(), pd.get_input_port())
        torque = pd.get_output_port()
    else:
        torque = builder.AddSystem(ConstantVectorSource(np.zeros(3))).get_output_port()
    builder.Connect(torque, plant.get_actuation_input_port())
    if negative == "no_joint1_reaction":
        cancel = builder.AddSystem(_CancelJoint1Reaction(plant, handles.satellite))
        builder.Connect(plant.get_body_poses_output_port(), cancel.get_input_port(0))
        builder.Connect(torque, cancel.get_input_port(1))
        builder.Connect(cancel.get_output_port(), plant.get_applied_spatial_force_input_port())
    elif negative == "thruster_leak":
        leak = ExternallyAppliedSpatialForce()
        leak.body_index = handles.satellite.index()
        leak.p_BoBq_B = np.zeros(3)
        leak.F_Bq_W = SpatialForce(np.zeros(3), np.array([0.01, 0.0, 0.0]))
        source = builder.AddSystem(ConstantValueSource(AbstractValue.Make([leak])))
        builder.Connect(source.get_output_port(), plant.get_applied_spatial_force_input_port())
    elif negative is not None:
        raise ValueError(negative)
    return builder.Build(), plant, handles


def _drifts(time_step, *, max_step=None, accuracy=None, actuated=True, negative=None):
    diagram, plant, handles = _build(time_step, actuated=actuated, negative=negative)
    context = diagram.CreateDefaultContext()
    pc = plant.GetMyMutableContextFromRoot(context)
    X_WS = RigidTransform(RollPitchYaw(0.1, -0.2, 0.3), [0.5, -0.3, 0.2])
    plant.SetFreeBodyPose(pc, handles.satellite, X_WS)
    plant.SetFreeBodySpatialVelocity(
        context=pc, body=handles.satellite, V_JpJc=SpatialVelocity(W0, V0)
    )
    q0 = OFFSET + AMPLITUDE * np.sin(PHASE)
    v0 = AMPLITUDE * OMEGA * np.cos(PHASE) if actuated else COAST_RATES
    for joint, q, v in zip(handles.joints, q0, v0, strict=True):
        joint.set_angle(pc, q)
        joint.set_angular_rate(pc, v)
    simulator = Simulator(diagram, context)
    if time_step == 0.0:
        ApplySimulatorConfig(
            SimulatorConfig(
                integration_scheme="runge_kutta3",
                max_step_size=max_step,
                accuracy=accuracy,
                use_error_control=True,
            ),
            simulator,
        )
    simulator.Initialize()

    def measure():
        p = plant.CalcCenterOfMassPositionInWorld(pc)
        h_o = plant.CalcSpatialMomentumInWorldAboutPoint(pc, np.zeros(3))
        h_c = plant.CalcSpatialMomentumInWorldAboutPoint(pc, p)
        ke = plant.CalcKineticEnergy(pc)
        return p, h_o.rotational(), h_c.rotational(), h_o.translational(), ke

    mass = plant.CalcTotalMass(pc)
    p0, ho0, hc0, l0, k0 = measure()
    com = dho = dhc = dl = dk = 0.0
    start = time.perf_counter()
    for k in range(1, round(T_END / SAMPLE) + 1):
        t = k * SAMPLE
        simulator.AdvanceTo(t)
        p, ho, hc, lin, ke = measure()
        com = max(com, np.linalg.norm(p - p0 - t * l0 / mass))
        dho = max(dho, np.linalg.norm(ho - ho0))
        dhc = max(dhc, np.linalg.norm(hc - hc0))
        dl = max(dl, np.linalg.norm(lin - l0))
        dk = max(dk, abs(ke - k0))
    wall = time.perf_counter() - start
    dh = max(dho / np.linalg.norm(ho0), dhc / np.linalg.norm(hc0))
    return com, dh, dl / np.linalg.norm(l0), dk / k0, wall


def _report(label, com, dh, dl, dk, wall, *, energy=False):
    # Kinetic energy is reported only where it is conserved (the coast).
    energy_text = f", dK/K {dk:.2e}" if energy else ""
    print(
        f"\n{label}: CoM {com:.2e} m, dH/H {dh:.2e}, dL/L {dl:.2e}{energy_text}, wall {wall:.2f} s"
    )


@pytest.mark.parametrize("accuracy", sorted(BOUNDS_RK3_64HZ))
def test_continuous_rk3_at_64_hz_conserves_com_and_momentum(accuracy):
    com, dh, dl, dk, wall = _drifts(0.0, max_step=1 / 64, accuracy=accuracy)
    _report(f"continuous RK3 h<=1/64 s acc {accuracy:g}", com, dh, dl, dk, wall)
    bound_com, bound_h, bound_l = BOUNDS_RK3_64HZ[accuracy]
    assert com < bound_com
    assert dh < bound_h
    assert dl < bound_l


def test_discrete_1ms_conserves_com_and_momentum():
    com, dh, dl, dk, wall = _drifts(1e-3)
    _report("discrete 1 ms", com, dh, dl, dk, wall)
    bound_com, bound_h, bound_l = BOUNDS_DISCRETE_1MS
    assert com < bound_com
    assert dh < bound_h
    assert dl < bound_l


def test_coast_conserves_energy_too():
    com, dh, dl, dk, wall = _drifts(0.0, max_step=1 / 64, accuracy=1e-6, actuated=False)
    _report("coast, continuous RK3 h<=1/64 s acc 1e-6", com, dh, dl, dk, wall, energy=True)
    bound_com, bound_h, bound_l, bound_k = BOUNDS_COAST
    assert com < bound_com
    assert dh < bound_h
    assert dl < bound_l
    assert dk < bound_k


def test_negative_control_joint_torque_without_reaction_breaks_angular_momentum():
    com, dh, dl, dk, wall = _drifts(
        0.0, max_step=1 / 64, accuracy=1e-6, negative="no_joint1_reaction"
    )
    _report("NEGATIVE: joint-1 torque without reaction", com, dh, dl, dk, wall)
    loosest = max(BOUNDS_RK3_64HZ[1e-6][1], BOUNDS_DISCRETE_1MS[1])
    assert dh > NEGATIVE_MARGIN * BOUNDS_RK3_64HZ[1e-6][1]
    assert dh > 10 * loosest
    # A pure torque leaves the CoM motion alone.
    assert com < BOUNDS_RK3_64HZ[1e-6][0]
    assert dl < BOUNDS_RK3_64HZ[1e-6][2]


def test_negative_control_thruster_leak_breaks_linear_momentum_and_com():
    com, dh, dl, dk, wall = _drifts(0.0, max_step=1 / 64, accuracy=1e-6, negative="thruster_leak")
    _report("NEGATIVE: 0.01 N leak on the satellite", com, dh, dl, dk, wall)
    # 0.01 N on 580 kg for 120 s: the CoM leaves uniform motion by (F/m) t^2 / 2.
    assert com == pytest.approx(0.5 * 0.01 / 580.0 * T_END**2, rel=1e-6)
    assert com > NEGATIVE_MARGIN * BOUNDS_RK3_64HZ[1e-6][0]
    assert dl > NEGATIVE_MARGIN * BOUNDS_RK3_64HZ[1e-6][2]
    assert com > 10 * BOUNDS_DISCRETE_1MS[0]
    assert dl > 10 * BOUNDS_DISCRETE_1MS[2]
