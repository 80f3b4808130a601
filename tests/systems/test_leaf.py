"""Every Python LeafSystem of the project answers Drake's time-derivative
call without pydrake's failed-override path (saros_drake/systems/leaf.py
says what that path costs under nanobind)."""

import importlib
import inspect
import pkgutil

import numpy as np
import pytest
from pydrake.systems.framework import LeafSystem

import saros_drake
from saros_drake.scenarios import build_scenario_diagram, resolve_scenario
from saros_drake.systems.leaf import DiscreteLeafSystem


def _project_leaf_systems():
    classes = set()
    for module_info in pkgutil.walk_packages(saros_drake.__path__, "saros_drake."):
        if module_info.name.endswith("__main__"):
            continue  # a command, which runs when imported
        module = importlib.import_module(module_info.name)
        for _, cls in inspect.getmembers(module, inspect.isclass):
            if issubclass(cls, LeafSystem) and cls.__module__.startswith("saros_drake."):
                classes.add(cls)
    return classes


def test_every_python_leaf_system_of_the_project_is_a_discrete_leaf_system():
    classes = _project_leaf_systems()
    # The controllers, the monitor and the HIL link's systems at least.
    names = {cls.__name__ for cls in classes}
    assert {"AttitudePid", "JointTrajectoryGenerator", "ChaserMonitor"} <= names
    assert {"EposPublisher", "EposReceiver", "SafetySupervisor"} <= names
    assert not [cls for cls in classes if not issubclass(cls, DiscreteLeafSystem)]


def test_the_derivative_lookup_finds_a_method_on_either_binding():
    # pybind11 (drake 1.51) binds it on LeafSystem; under nanobind (drake
    # 1.58) the base defines it, so the trampoline's lookup never fails.
    assert callable(getattr(DiscreteLeafSystem, "DoCalcTimeDerivatives", None))
    defined_here = "DoCalcTimeDerivatives" in vars(DiscreteLeafSystem)
    assert defined_here == (not hasattr(LeafSystem, "DoCalcTimeDerivatives"))


def test_a_scenario_diagrams_derivatives_are_the_plants_and_the_servos_alone():
    scenario = build_scenario_diagram(resolve_scenario("test6"))
    diagram = scenario.diagram
    context = diagram.CreateDefaultContext()
    scenario.saros.set_initial_state(context)
    python_systems = [
        system for system in diagram.GetSystems() if isinstance(system, DiscreteLeafSystem)
    ]
    assert len(python_systems) == 3
    assert all(system.num_continuous_states() == 0 for system in python_systems)
    derivatives = diagram.AllocateTimeDerivatives()
    diagram.CalcTimeDerivatives(context, derivatives)
    plant = scenario.saros.plant
    plant_derivatives = plant.AllocateTimeDerivatives()
    plant.CalcTimeDerivatives(plant.GetMyContextFromRoot(context), plant_derivatives)
    # The plant's states come first (it is the first system added), then the
    # C++ reference's and the servo's integral: nothing of the Python systems.
    plant_size = plant.num_continuous_states()
    assert derivatives.size() == plant_size + sum(
        system.num_continuous_states()
        for system in diagram.GetSystems()
        if system.get_name() in ("joint_reference", "joint_servo")
    )
    np.testing.assert_array_equal(
        derivatives.CopyToVector()[:plant_size], plant_derivatives.CopyToVector()
    )


def test_a_discrete_leaf_system_refuses_continuous_state():
    class Integrating(DiscreteLeafSystem):
        def __init__(self):
            super().__init__()
            self.DeclareContinuousState(1)

    with pytest.raises(TypeError, match="Integrating is a DiscreteLeafSystem"):
        Integrating()
