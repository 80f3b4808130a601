"""The base of this project's Python LeafSystems: none has continuous state.

Drake's Diagram asks every subsystem for its time derivatives at every
integrator stage, those without continuous state too. For a Python
LeafSystem that call goes through pydrake's trampoline, which looks up a
Python override of ``DoCalcTimeDerivatives`` first. Under pybind11 (drake
1.51) ``LeafSystem`` binds that name and a failed lookup is cached: the
call costs ≈ 0.15 µs. Under nanobind (drake 1.58) ``LeafSystem`` has no such
attribute, every lookup raises and catches an exception, and each Python
LeafSystem costs ≈ 2.2 µs per stage, ≈ 6.8 µs per RK3 step. Measured on a
toy diagram (an integrator and three Python LeafSystems without state or
connections): 21.5 µs a step against 1.2 without them. With the no-op
override below it costs 3.9 µs. Simulation 5 takes 6,180 steps with three
such systems in the loop.

So where ``LeafSystem`` lacks the attribute, this base defines it as what
the C++ default does for a system without continuous state: nothing.
Where ``LeafSystem`` has it (pybind11), the base defines nothing, because
there a Python override would cost a Python call per stage (8.0 µs a step
instead of 2.5 on the toy).
"""

from pydrake.systems.framework import LeafSystem


class DiscreteLeafSystem(LeafSystem):
    """A Python LeafSystem that declares no continuous state (its state, if
    any, is discrete or abstract)."""

    def DeclareContinuousState(self, *args, **kwargs):
        # The override below writes no derivatives: a continuous state here
        # would silently stand still under nanobind and move under pybind11.
        raise TypeError(
            f"{type(self).__name__} is a DiscreteLeafSystem: it cannot declare "
            "continuous state (derive from LeafSystem for that)"
        )

    if not hasattr(LeafSystem, "DoCalcTimeDerivatives"):

        def DoCalcTimeDerivatives(self, context, derivatives):
            """No continuous state: no derivatives to write."""
