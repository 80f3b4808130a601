"""A run's dispersions: seeded draws, and what they do to the plant.

Mass properties go into the plant's parameters in the run's Context
(``Saros.set_mass_properties``), the initial attitude and rate into its
state: one built diagram serves every run. The controllers keep the nominal
model (what the flight software knows), so a dispersed run is a plant that
differs from its controllers' model. A dispersion of any other config field
is an override of the run's config.
"""

import dataclasses
import functools

import numpy as np
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.tree import RotationalInertia, SpatialInertia

from saros_drake.study.spec import BODIES, Dispersion, StudySpec


@functools.cache
def nominal_mass_properties() -> tuple[SpatialInertia, ...]:
    """The model's spatial inertias M_BBo_B of satellite, link0, link1, link2."""
    from saros_drake.model import make_chaser_plant

    plant, chaser = make_chaser_plant()
    return tuple(body.default_spatial_inertia() for body in chaser.bodies)


def run_rng(seed: int, run_id: int) -> np.random.Generator:
    """Run ``run_id``'s random stream: a function of the study's seed and
    the run alone, whichever worker runs it and in whatever order."""
    return np.random.default_rng(np.random.SeedSequence([seed, run_id]))


def draw(spec: StudySpec, run_id: int) -> dict[str, np.ndarray]:
    """Every dispersion's draw for run ``run_id``: label -> values (its size)."""
    rng = run_rng(spec.seed, run_id)
    draws = {}
    for dispersion in spec.dispersions:
        if dispersion.distribution == "uniform":
            values = rng.uniform(dispersion.low, dispersion.high, dispersion.size)
        else:
            # Clipped, so that the bounds checked at load are the draws' own.
            low, high = dispersion.bounds
            values = np.clip(rng.normal(0.0, dispersion.sigma, dispersion.size), low, high)
        draws[dispersion.label] = values
    return draws


def perturbed_inertia(M_BBo_B: SpatialInertia, x: np.ndarray) -> SpatialInertia:
    """``M_BBo_B`` with each principal moment about the CoM times 1 + x_i
    (the principal axes and the CoM kept).

    Raises:
        ValueError: when the result is not a physical inertia (a moment <= 0
            or one larger than the sum of the other two).
    """
    p_BoBcm_B = M_BBo_B.get_com()
    I_Bcm_B = M_BBo_B.Shift(p_BoBcm_B).CalcRotationalInertia().CopyToFullMatrix3()
    moments, axes = np.linalg.eigh(I_Bcm_B)
    moments = moments * (1.0 + np.asarray(x, dtype=float))
    if not np.all(moments > 0.0):
        raise ValueError(f"principal moments {moments.tolist()} kg·m² are not all positive")
    total = moments.sum()
    if np.any(moments > total - moments):
        raise ValueError(
            f"principal moments {moments.tolist()} kg·m² break the triangle inequality"
        )
    I_B = (axes * moments) @ axes.T
    I_Bcm_B = RotationalInertia(I_B[0, 0], I_B[1, 1], I_B[2, 2], I_B[0, 1], I_B[0, 2], I_B[1, 2])
    return SpatialInertia.MakeFromCentralInertia(M_BBo_B.get_mass(), p_BoBcm_B, I_Bcm_B)


def dispersed_mass_properties(
    spec: StudySpec, draws: dict[str, np.ndarray]
) -> list[SpatialInertia] | None:
    """The bodies' spatial inertias with the draws applied, or None when the
    study disperses none of them."""
    body_dispersions = [d for d in spec.dispersions if d.kind != "field"]
    if not body_dispersions:
        return None
    masses = list(nominal_mass_properties())
    # In a fixed order per body (inertia, then mass, then CoM), whatever
    # order the file lists them in: each keeps what the others do not touch.
    for kind in ("inertia", "mass", "com"):
        for dispersion in body_dispersions:
            if dispersion.kind != kind:
                continue
            index = BODIES.index(dispersion.target)
            M = masses[index]
            x = draws[dispersion.label]
            p_BoBcm_B = M.get_com()
            I_Bcm = M.Shift(p_BoBcm_B).CalcRotationalInertia()
            if kind == "inertia":
                M = perturbed_inertia(M, x)
            elif kind == "mass":
                M = SpatialInertia.MakeFromCentralInertia(
                    M.get_mass() * (1.0 + float(x[0])), p_BoBcm_B, I_Bcm
                )
            else:
                M = SpatialInertia.MakeFromCentralInertia(M.get_mass(), p_BoBcm_B + x, I_Bcm)
            masses[index] = M
    return masses


def field_value(dispersion: Dispersion, base_value, x: np.ndarray):
    """A field dispersion's value: the base's plus (or times 1 +) the draw."""
    values = np.atleast_1d(np.asarray(base_value, dtype=float))
    values = values * (1.0 + x) if dispersion.relative else values + x
    return values.tolist() if isinstance(base_value, list) else float(values[0])


def context_preparation(spec: StudySpec, saros, draws: dict[str, np.ndarray], config):
    """``prepare(root_context)`` for ``scenarios.simulate``: the draws that go
    into the Context (mass properties, initial attitude and rate), or None."""
    masses = dispersed_mass_properties(spec, draws)
    initial = {
        d.target: field_value(d, _initial_value(config, d.target), draws[d.label])
        for d in spec.dispersions
        if d.kind == "field" and d.in_context
    }
    if masses is None and not initial:
        return None

    def prepare(root_context) -> None:
        plant, chaser = saros.plant, saros.chaser
        plant_context = plant.GetMyMutableContextFromRoot(root_context)
        instances = [chaser.model_instance]
        v_WCcm = plant.CalcCenterOfMassTranslationalVelocityInWorld(plant_context, instances)
        if masses is not None:
            saros.set_mass_properties(root_context, masses)
        if initial:
            from saros_drake.diagram import set_initial_state

            state = config.initial_state
            attitude = initial.get("initial_state.attitude", list(state.attitude))
            rate = initial.get("initial_state.angular_velocity_S", list(state.angular_velocity_S))
            dispersed = dataclasses.replace(
                state, attitude=list(attitude), angular_velocity_S=list(rate)
            )
            set_initial_state(plant, chaser, dispersed, plant_context)
        # The ensemble's CoM starts as it does in the nominal run (at rest in
        # the shipped scenarios): a turning satellite or a moved CoM must not
        # add linear momentum, which no external force would explain.
        shift = v_WCcm - plant.CalcCenterOfMassTranslationalVelocityInWorld(
            plant_context, instances
        )
        V_WS = plant.EvalBodySpatialVelocityInWorld(plant_context, chaser.satellite)
        plant.SetFreeBodySpatialVelocity(
            plant_context,
            chaser.satellite,
            SpatialVelocity(w=V_WS.rotational(), v=V_WS.translational() + shift),
        )

    return prepare


def _initial_value(config, path: str):
    section, name = path.split(".")
    return list(getattr(getattr(config, section), name))
