"""A study file: what to vary, what to disperse, what to measure, and how
many runs; read and checked whole before any run starts.

A study file is YAML with these keys (``saros show-study`` prints an
example; docs/studies.md says every key)::

    name: test6_monte_carlo       # the study's name (default: the file's)
    scenario: test6               # base: a shipped name or a scenario file
    duration: 30.0                # optional: every run ends here (s)
    set: ["attitude_control.cooperative=true"]   # fixed overrides, as --set
    mode: monte_carlo             # grid | monte_carlo | optimize
    runs: 24                      # runs per design point (grid: default 1)
    seed: 1                       # the study's seed (default 0)
    design:                       # config fields by path
      - {path: attitude_control.cooperative, values: [false, true]}
      - {path: joint_trajectory.max_velocity, low: 0.05, high: 0.2}   # optimize
      - {path: attitude_control.kp, values: [0.5, 1, 2], relative: true}
    dispersions:                  # seeded draws per run
      - {mass: satellite, uniform: [-0.05, 0.05]}    # relative
      - {inertia: link1, normal: 0.05}                # relative, per principal moment
      - {com: satellite, uniform: [-0.01, 0.01]}      # m, per axis
      - {field: initial_state.angular_velocity_S, normal: 1.0e-3}    # additive
    objectives:
      - {kind: peak_attitude_error, start: 2.0}
      - {kind: actuator_energy}
      - {kind: reach_time, bound: 1.0e-3}
    trials: 30                    # optimize: trials in all
    population: 10                # optimize: NSGA-II's population
    storage: null                 # optimize: an Optuna RDB URL (default: SQLite in --out)
"""

import dataclasses
import functools
import hashlib
import itertools
import json
import math
from pathlib import Path

import numpy as np

from saros_drake.config import (
    METRICS,
    ConfigError,
    SarosConfig,
    apply_overrides,
    config_data,
    load_yaml_data,
    yaml_flow,
)
from saros_drake.kinematics import short_repr
from saros_drake.signals import LOG_SIGNALS, RENAMED_SIGNALS, SIGNALS

MODES = ("grid", "monte_carlo", "optimize")
#: The chaser's bodies a mass property dispersion may name.
BODIES = ("satellite", "link0", "link1", "link2")
#: Mass property dispersions (key -> what it draws), applied to the plant's
#: parameters in the Context of one built diagram.
BODY_DISPERSIONS = {
    "mass": "the body's mass times 1 + x (its inertia about its CoM kept)",
    "inertia": "each principal moment about the CoM times 1 + x_i (axes kept)",
    "com": "the CoM moved by x (m, 3 components in the body frame; inertia about it kept)",
}
#: Config fields a dispersion writes into the Context (the plant's initial
#: state): the diagram is built once for every run. Any other field is an
#: override of the run's config, and its diagram is built for the run.
CONTEXT_FIELDS = ("initial_state.attitude", "initial_state.angular_velocity_S")
#: Objectives by kind: what each measures, in which unit.
OBJECTIVE_KINDS = {
    "peak_attitude_error": (
        "max over the window of |attitude_angles - attitude_command| (rad)",
        "rad",
    ),
    "actuator_energy": (
        "∫ |τ_act|² dt over the window, the torque as applied (N²·m²·s)",
        "N²·m²·s",
    ),
    "actuator_impulse": ("∫ |τ_act| dt over the window, the torque as applied (N·m·s)", "N·m·s"),
    "reach_time": (
        "the time from which distance_error stays below `bound` to the run's end "
        "(s; the run's end if it never does)",
        "s",
    ),
    "final_distance_error": ("distance_error at the run's end (m)", "m"),
    "peak_robot_torque": ("max over the window of |robot_torque_on_satellite| (N·m)", "N·m"),
    "signal": ("`metric` of a logged `signal` over the window, as a criterion measures it", ""),
}
_TOP_KEYS = (
    "name",
    "scenario",
    "duration",
    "set",
    "mode",
    "runs",
    "seed",
    "design",
    "dispersions",
    "objectives",
    "trials",
    "population",
    "storage",
)
#: At most this many runs in a study: a typo (runs: 1e9) is refused at once.
MAX_RUNS = 10_000_000


@dataclasses.dataclass(frozen=True)
class DesignVariable:
    """A config field varied by the study."""

    path: str
    #: grid / monte_carlo: every value; optimize: categorical choices.
    values: tuple = ()
    #: optimize: a range instead of values.
    low: float | None = None
    high: float | None = None
    log: bool = False
    integer: bool = False
    #: The value multiplies the base config's (a number or each component).
    relative: bool = False


@dataclasses.dataclass(frozen=True)
class Dispersion:
    """One seeded draw per run (see BODY_DISPERSIONS, CONTEXT_FIELDS)."""

    #: "mass", "inertia", "com" or "field".
    kind: str
    #: the body (mass, inertia, com) or the config path (field).
    target: str
    #: "uniform" (low, high) or "normal" (sigma; clipped at ``clip`` sigmas).
    distribution: str
    low: float = 0.0
    high: float = 0.0
    sigma: float = 0.0
    clip: float = 3.0
    #: Components drawn (1 for a mass, 3 for inertia and com, the field's).
    size: int = 1
    #: field: the draw multiplies the base value instead of adding to it.
    relative: bool = False

    @property
    def bounds(self) -> tuple[float, float]:
        """The smallest and largest value a draw can take."""
        if self.distribution == "uniform":
            return self.low, self.high
        return -self.clip * self.sigma, self.clip * self.sigma

    @property
    def label(self) -> str:
        return f"{self.kind}.{self.target}" if self.kind != "field" else self.target

    def columns(self) -> list[str]:
        """The results table's columns of its draws."""
        if self.size == 1:
            return [self.label]
        return [f"{self.label}[{i}]" for i in range(self.size)]

    @property
    def in_context(self) -> bool:
        """Whether it is applied to one built diagram's Context."""
        return self.kind != "field" or self.target in CONTEXT_FIELDS


@dataclasses.dataclass(frozen=True)
class Objective:
    """A number computed from a run's log, minimized by ``optimize``."""

    name: str
    kind: str
    start: float = 0.0
    end: float | None = None
    bound: float = 1.0e-3
    #: kind "signal": what a criterion would measure.
    signal: str = ""
    metric: str = "max_abs"
    reference: str = ""
    components: tuple[int, ...] = ()


@dataclasses.dataclass(frozen=True)
class StudySpec:
    """A checked study: plain data, the same on every worker."""

    name: str
    #: The base scenario's name or file, as the study file says it.
    scenario: str
    #: The base config (shortened, fixed overrides applied) as YAML data:
    #: what every run starts from, without reading any file on a worker.
    base: dict
    mode: str
    runs: int
    seed: int
    design: tuple[DesignVariable, ...]
    dispersions: tuple[Dispersion, ...]
    objectives: tuple[Objective, ...]
    duration: float | None = None
    overrides: tuple[str, ...] = ()
    trials: int = 0
    population: int = 0
    storage: str | None = None
    #: The study file (for the reproduce commands in study.md).
    source: str = ""

    @functools.cached_property
    def fingerprint(self) -> str:
        """A hash of everything that decides the runs' results: a study
        folder belongs to one study."""
        data = dataclasses.asdict(self)
        data.pop("source")
        data.pop("storage")
        text = json.dumps(data, sort_keys=True, default=repr)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def base_config(self) -> SarosConfig:
        """The base config as a SarosConfig (validated)."""
        return apply_overrides(_config_of(self.base), [])

    def grid_points(self) -> list[dict]:
        """grid / monte_carlo: every combination of the design values, in
        order (the last variable varies fastest); one empty point without."""
        if not self.design:
            return [{}]
        names = [variable.path for variable in self.design]
        return [
            dict(zip(names, combination, strict=True))
            for combination in itertools.product(*(variable.values for variable in self.design))
        ]

    @property
    def total_runs(self) -> int:
        if self.mode == "optimize":
            return self.trials
        return len(self.grid_points()) * self.runs

    def design_overrides(self, values: dict) -> list[str]:
        """``--set`` texts that give a run's config its design ``values``."""
        base = self.base
        overrides = []
        for variable in self.design:
            value = _plain(values[variable.path])
            current = config_value(base, variable.path)
            if variable.relative:
                value = (
                    [float(value) * float(item) for item in current]
                    if isinstance(current, list)
                    else float(value) * float(current)
                )
            elif isinstance(current, list) and not isinstance(value, list):
                value = [value] * len(current)  # a number for every component
            overrides.append(f"{variable.path}={yaml_flow(value)}")
        return overrides


def _config_of(data: dict) -> SarosConfig:
    # apply_overrides takes a config; a default one, then the data as one
    # mapping per section (it checks the result as a file is checked).
    return apply_overrides(
        SarosConfig(), [f"{key}={yaml_flow(value)}" for key, value in data.items()], "study"
    )


def _plain(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, tuple | list):
        return [_plain(item) for item in value]
    return value


def config_value(data: dict, path: str):
    """The value at a dotted config ``path`` (``criteria[0].threshold``) of a
    config's YAML data (``config_data``); KeyError, IndexError or TypeError
    when there is none."""
    node = data
    for step in path.split("."):
        key, _, rest = step.partition("[")
        node = node[key]
        for index in rest.replace("]", "[").split("["):
            if index:
                node = node[int(index)]
    return node


def load_study(path: str | Path) -> StudySpec:
    """Reads and checks a study file: every field path, value, range,
    dispersion and objective, and the base scenario with each of them,
    before any run starts.

    Raises:
        ConfigError: one line naming the file, the key and the value.
    """
    path = Path(path)
    source = str(path)
    data = load_yaml_data(path, source)
    return study_from_data(data, source=source, directory=path.parent)


def study_from_data(data, *, source: str = "study", directory: Path | None = None) -> StudySpec:
    """A StudySpec from a study file's YAML data (see :func:`load_study`)."""
    from saros_drake.scenarios import checked_config, resolve_scenario

    def fail(where: str, message: str):
        raise ConfigError(f"{source}: {where}: {message}")

    if not isinstance(data, dict):
        raise ConfigError(f"{source}: a study file is a mapping of keys, got {short_repr(data)}")
    for key in data:
        if key not in _TOP_KEYS:
            fail(str(key), f"unknown key (known: {', '.join(_TOP_KEYS)})")
    mode = data.get("mode", "monte_carlo")
    if mode not in MODES:
        fail("mode", f"{short_repr(mode)} is not one of {', '.join(MODES)}")
    scenario = data.get("scenario")
    if not isinstance(scenario, str) or not scenario:
        fail("scenario", f"a shipped scenario name or a scenario file, got {short_repr(scenario)}")
    name = data.get("name", Path(source).stem if source.endswith((".yaml", ".yml")) else "study")
    if not isinstance(name, str) or not name or not name.replace("-", "_").isidentifier():
        fail("name", f"letters, digits, _ and - only, got {short_repr(name)}")

    located = scenario
    if directory is not None and scenario.endswith((".yaml", ".yml")):
        candidate = Path(scenario)
        if not candidate.is_absolute() and (directory / candidate).exists():
            located = str(directory / candidate)
    try:
        config = resolve_scenario(located)
    except ConfigError as error:
        fail("scenario", str(error))
    overrides = data.get("set", []) or []
    if not isinstance(overrides, list) or not all(isinstance(item, str) for item in overrides):
        fail("set", f"a list of PATH=VALUE texts, got {short_repr(overrides)}")
    duration = data.get("duration")
    if duration is not None:
        duration = _number(duration, "duration", source, positive=True)
    try:
        config = apply_overrides(config, overrides, f"{source}: set")
        config = checked_config(config, duration)
        # A study's runs go as fast as they can, whatever the base paces at.
        config.simulator.target_realtime_rate = 0.0
    except ConfigError as error:
        raise ConfigError(str(error)) from None
    base = config_data(config)

    seed = _integer(data.get("seed", 0), "seed", source, low=0)
    default_runs = 1 if mode == "grid" else None
    runs = data.get("runs", default_runs)
    if mode == "optimize":
        runs = 1 if runs is None else _integer(runs, "runs", source, low=1)
    elif runs is None:
        fail("runs", "a monte_carlo study says how many runs it makes (runs: N, N >= 1)")
    else:
        runs = _integer(runs, "runs", source, low=1, high=MAX_RUNS)

    design = tuple(
        _design_variable(item, f"design[{i}]", mode, config, source)
        for i, item in enumerate(_list(data.get("design", []), "design", source))
    )
    paths = [variable.path for variable in design]
    for path in set(paths):
        if paths.count(path) > 1:
            fail("design", f"{path} is named twice")
    dispersions = tuple(
        _dispersion(item, f"dispersions[{i}]", config, source)
        for i, item in enumerate(_list(data.get("dispersions", []), "dispersions", source))
    )
    labels = [d.label for d in dispersions]
    for label in set(labels):
        if labels.count(label) > 1:
            fail("dispersions", f"{label} is dispersed twice")
    for dispersion in dispersions:
        if dispersion.kind == "field" and dispersion.target in paths:
            fail("dispersions", f"{dispersion.target} is a design variable too")
    objectives = tuple(
        _objective(item, f"objectives[{i}]", config, source)
        for i, item in enumerate(_list(data.get("objectives", []), "objectives", source))
    )
    if not objectives:
        fail("objectives", "a study measures at least one objective (see saros show-study)")
    names = [objective.name for objective in objectives]
    for objective_name in set(names):
        if names.count(objective_name) > 1:
            fail("objectives", f"two objectives are named {objective_name!r}")

    trials = population = 0
    storage = data.get("storage")
    if mode == "optimize":
        if not design:
            fail("design", "an optimize study needs at least one design variable")
        trials = _integer(data.get("trials", 0), "trials", source, low=1, high=MAX_RUNS)
        population = _integer(data.get("population", 10), "population", source, low=2)
        if len(objectives) < 1:
            fail("objectives", "optimize needs an objective")
        if storage is not None and (not isinstance(storage, str) or "://" not in storage):
            fail("storage", f"an RDB URL such as sqlite:///study.db, got {short_repr(storage)}")
    else:
        for key in ("trials", "population", "storage"):
            if data.get(key) is not None:
                fail(key, f"only an optimize study has it (mode is {mode})")
        if mode == "grid" and not design:
            fail("design", "a grid study needs at least one design variable with values")
        total = math.prod(len(variable.values) for variable in design) * runs
        if total > MAX_RUNS:
            fail("runs", f"{total} runs in all, more than {MAX_RUNS}")

    spec = StudySpec(
        name=name,
        scenario=scenario,
        base=base,
        mode=mode,
        runs=runs,
        seed=seed,
        design=design,
        dispersions=dispersions,
        objectives=objectives,
        duration=duration,
        overrides=tuple(overrides),
        trials=trials,
        population=population,
        storage=storage,
        source=source,
    )
    _check_design_values(spec, source)
    return spec


def _list(value, where: str, source: str) -> list:
    if value is None:
        return []
    if not isinstance(value, list):
        raise ConfigError(f"{source}: {where}: a list, got {short_repr(value)}")
    return value


def _mapping(item, where: str, source: str, keys: tuple[str, ...]) -> dict:
    if not isinstance(item, dict):
        raise ConfigError(f"{source}: {where}: a mapping, got {short_repr(item)}")
    for key in item:
        if key not in keys:
            raise ConfigError(f"{source}: {where}.{key}: unknown key (known: {', '.join(keys)})")
    return item


def _number(value, where: str, source: str, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ConfigError(f"{source}: {where}: a number, got {short_repr(value)}")
    value = float(value)
    if not math.isfinite(value) or (positive and value <= 0.0):
        bound = "a finite number > 0" if positive else "a finite number"
        raise ConfigError(f"{source}: {where}: {bound}, got {short_repr(value)}")
    return value


def _integer(value, where: str, source: str, *, low: int, high: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ConfigError(f"{source}: {where}: a whole number >= {low}, got {short_repr(value)}")
    value = int(value)
    if value < low or (high is not None and value > high):
        limit = f">= {low}" if high is None else f"from {low} to {high}"
        raise ConfigError(f"{source}: {where}: a whole number {limit}, got {value}")
    return value


def _check_path(path, where: str, config: SarosConfig, source: str):
    """The base config's value at ``path``, or ConfigError naming it (the
    message of ``--set`` for an unknown key)."""
    if not isinstance(path, str) or not path:
        raise ConfigError(f"{source}: {where}: a config field's path, got {short_repr(path)}")
    try:
        return config_value(config_data(config), path)
    except (KeyError, IndexError, TypeError, ValueError):
        pass
    try:
        apply_overrides(config, [f"{path}=0"], f"{source}: {where}")
    except ConfigError as error:
        raise ConfigError(str(error)) from None
    raise ConfigError(f"{source}: {where}: {path} is not a config field")


def _design_variable(item, where: str, mode: str, config: SarosConfig, source: str):
    item = _mapping(
        item, where, source, ("path", "values", "low", "high", "log", "integer", "relative")
    )
    path = item.get("path")
    current = _check_path(path, f"{where}.path", config, source)
    relative = item.get("relative", False)
    log = item.get("log", False)
    integer = item.get("integer", False)
    for key, flag in (("relative", relative), ("log", log), ("integer", integer)):
        if not isinstance(flag, bool):
            raise ConfigError(f"{source}: {where}.{key}: true or false, got {short_repr(flag)}")
    if relative and not _numeric(current):
        raise ConfigError(
            f"{source}: {where}.relative: {path} is {short_repr(current)}, not a number to scale"
        )
    has_values = "values" in item
    has_range = "low" in item or "high" in item
    if has_values == has_range:
        need = "values: [...]" if mode != "optimize" else "values: [...] or low and high"
        raise ConfigError(f"{source}: {where}: give {need} (not both)")
    if has_range and mode != "optimize":
        raise ConfigError(
            f"{source}: {where}: a range (low, high) is searched by mode: optimize; "
            f"a {mode} study lists values"
        )
    if has_values:
        values = item["values"]
        if not isinstance(values, list) or not values:
            raise ConfigError(
                f"{source}: {where}.values: a non-empty list, got {short_repr(values)}"
            )
        return DesignVariable(path=path, values=tuple(_plain(values)), relative=relative)
    low = _number(item.get("low"), f"{where}.low", source)
    high = _number(item.get("high"), f"{where}.high", source)
    if not low < high:
        raise ConfigError(f"{source}: {where}: low ({low:g}) must be below high ({high:g})")
    if log and low <= 0.0:
        raise ConfigError(f"{source}: {where}.low: a log range starts above 0, got {low:g}")
    if not _numeric(current):
        raise ConfigError(
            f"{source}: {where}: {path} is {short_repr(current)}, not a number to search"
        )
    return DesignVariable(
        path=path, low=low, high=high, log=log, integer=integer, relative=relative
    )


def _numeric(value) -> bool:
    if isinstance(value, list):
        return bool(value) and all(_numeric(item) for item in value)
    return isinstance(value, int | float) and not isinstance(value, bool)


def _check_design_values(spec: StudySpec, source: str) -> None:
    """Every design value (each grid value, a range's ends) makes a valid
    config, checked alone against the base: before any run, not in one."""
    base = spec.base_config()
    for variable in spec.design:
        samples = variable.values or (variable.low, variable.high)
        for value in samples:
            single = dataclasses.replace(spec, design=(variable,))
            try:
                apply_overrides(
                    base,
                    single.design_overrides({variable.path: value}),
                    f"{source}: design {variable.path} = {yaml_flow(_plain(value))}:",
                )
            except ConfigError as error:
                raise ConfigError(str(error)) from None


def _dispersion(item, where: str, config: SarosConfig, source: str) -> Dispersion:
    kinds = (*BODY_DISPERSIONS, "field")
    item = _mapping(item, where, source, (*kinds, "uniform", "normal", "clip", "relative"))
    named = [kind for kind in kinds if kind in item]
    if len(named) != 1:
        raise ConfigError(
            f"{source}: {where}: name one of {', '.join(kinds)} "
            f"(mass: satellite, field: initial_state.attitude, ...)"
        )
    kind = named[0]
    target = item[kind]
    relative = item.get("relative", False)
    if not isinstance(relative, bool):
        raise ConfigError(f"{source}: {where}.relative: true or false, got {short_repr(relative)}")
    if kind == "field":
        current = _check_path(target, f"{where}.field", config, source)
        if not _numeric(current):
            raise ConfigError(
                f"{source}: {where}.field: {target} is {short_repr(current)}, "
                "not a number to disperse"
            )
        size = len(current) if isinstance(current, list) else 1
    else:
        if relative:
            raise ConfigError(f"{source}: {where}.relative: a {kind} dispersion is what it is")
        if target not in BODIES:
            raise ConfigError(
                f"{source}: {where}.{kind}: {short_repr(target)} is not a body of the chaser "
                f"({', '.join(BODIES)})"
            )
        size = 1 if kind == "mass" else 3
    distributions = [key for key in ("uniform", "normal") if key in item]
    if len(distributions) != 1:
        raise ConfigError(f"{source}: {where}: give uniform: [low, high] or normal: sigma")
    distribution = distributions[0]
    clip = _number(item.get("clip", 3.0), f"{where}.clip", source, positive=True)
    if distribution == "uniform":
        bounds = item["uniform"]
        if not isinstance(bounds, list) or len(bounds) != 2:
            raise ConfigError(f"{source}: {where}.uniform: [low, high], got {short_repr(bounds)}")
        low = _number(bounds[0], f"{where}.uniform[0]", source)
        high = _number(bounds[1], f"{where}.uniform[1]", source)
        if not low <= high:
            raise ConfigError(f"{source}: {where}.uniform: low {low:g} is above high {high:g}")
        dispersion = Dispersion(
            kind, target, "uniform", low=low, high=high, size=size, relative=relative, clip=clip
        )
    else:
        sigma = _number(item["normal"], f"{where}.normal", source)
        if sigma < 0.0:
            raise ConfigError(f"{source}: {where}.normal: a sigma >= 0, got {sigma:g}")
        dispersion = Dispersion(
            kind, target, "normal", sigma=sigma, clip=clip, size=size, relative=relative
        )
    _check_dispersion_bounds(dispersion, where, config, source)
    return dispersion


def _check_dispersion_bounds(
    dispersion: Dispersion, where: str, config: SarosConfig, source: str
) -> None:
    """Every draw the dispersion can make keeps the plant physical (a mass
    > 0, an inertia positive definite that satisfies the triangle
    inequality) or the config valid: checked at its bounds' extremes, where
    these conditions are tightest."""
    from saros_drake.study.dispersions import nominal_mass_properties, perturbed_inertia

    low, high = dispersion.bounds
    if dispersion.kind == "mass" and 1.0 + low <= 0.0:
        raise ConfigError(
            f"{source}: {where}: a mass times 1 + ({low:g}) is not positive: "
            "the draws must stay above -1"
        )
    if dispersion.kind == "inertia":
        M = nominal_mass_properties()[BODIES.index(dispersion.target)]
        for corner in itertools.product((low, high), repeat=3):
            try:
                perturbed_inertia(M, np.array(corner))
            except ValueError as error:
                raise ConfigError(
                    f"{source}: {where}: the draw {list(corner)} makes {dispersion.target}'s "
                    f"inertia invalid ({error}); narrow the dispersion"
                ) from None
    if dispersion.kind == "field":
        current = config_value(config_data(config), dispersion.target)
        for extreme in (low, high):
            values = np.atleast_1d(np.asarray(current, dtype=float))
            values = values * (1.0 + extreme) if dispersion.relative else values + extreme
            value = values.tolist() if isinstance(current, list) else float(values[0])
            try:
                apply_overrides(
                    config,
                    [f"{dispersion.target}={yaml_flow(value)}"],
                    f"{source}: {where} at its extreme {extreme:g}:",
                )
            except ConfigError as error:
                raise ConfigError(str(error)) from None


def _objective(item, where: str, config: SarosConfig, source: str) -> Objective:
    item = _mapping(
        item,
        where,
        source,
        ("name", "kind", "start", "end", "bound", "signal", "metric", "reference", "components"),
    )
    kind = item.get("kind", "signal" if "signal" in item else None)
    if kind not in OBJECTIVE_KINDS:
        raise ConfigError(
            f"{source}: {where}.kind: {short_repr(kind)} is not one of {', '.join(OBJECTIVE_KINDS)}"
        )
    name = item.get("name", item.get("signal", kind) if kind == "signal" else kind)
    if not isinstance(name, str) or not name.isidentifier():
        raise ConfigError(
            f"{source}: {where}.name: a column name (letters, digits, _), got {short_repr(name)}"
        )
    duration = config.scenario.duration
    start = _number(item.get("start", 0.0), f"{where}.start", source)
    end = item.get("end")
    if end is not None:
        end = _number(end, f"{where}.end", source)
    window_end = duration if end is None else end
    if not 0.0 <= start <= window_end <= duration:
        raise ConfigError(
            f"{source}: {where}: the window [{start:g}, {window_end:g}] s "
            f"must lie in the run's [0, {duration:g}] s"
        )
    bound = _number(item.get("bound", 1.0e-3), f"{where}.bound", source, positive=True)
    signal = item.get("signal", "")
    metric = item.get("metric", "max_abs")
    reference = item.get("reference", "")
    components = item.get("components", [])
    if kind != "signal":
        for key in ("signal", "metric", "reference", "components"):
            if key in item:
                raise ConfigError(
                    f"{source}: {where}.{key}: only a kind: signal objective has it ({kind} "
                    "measures its own signal)"
                )
    else:
        for field_name, value in (("signal", signal), ("reference", reference)):
            if isinstance(value, str) and value in RENAMED_SIGNALS:
                raise ConfigError(
                    f"{source}: {where}.{field_name}: {value} is now {RENAMED_SIGNALS[value]}"
                )
            if (value or field_name == "signal") and value not in LOG_SIGNALS:
                raise ConfigError(
                    f"{source}: {where}.{field_name}: {short_repr(value)} is not a logged signal "
                    f"(one of {', '.join(LOG_SIGNALS)})"
                )
        if metric not in METRICS:
            raise ConfigError(
                f"{source}: {where}.metric: {short_repr(metric)} is not one of {', '.join(METRICS)}"
            )
        if not isinstance(components, list) or not all(
            isinstance(c, int) and not isinstance(c, bool) for c in components
        ):
            raise ConfigError(
                f"{source}: {where}.components: a list of component indices, got "
                f"{short_repr(components)}"
            )
        width = SIGNALS[signal].size
        for component in components:
            if not 0 <= component < width:
                raise ConfigError(
                    f"{source}: {where}.components: {component} is not a component of {signal} "
                    f"(0..{width - 1})"
                )
    return Objective(
        name=name,
        kind=kind,
        start=start,
        end=end,
        bound=bound,
        signal=signal,
        metric=metric,
        reference=reference,
        components=tuple(components),
    )
