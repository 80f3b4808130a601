"""The shipped scenarios (the YAML files beside this module) and how a
name, a path or a config becomes a validated config."""

import copy
from pathlib import Path

from saros_drake.config import ConfigError, SarosConfig, load_config, validate_config

SCENARIO_DIR = Path(__file__).resolve().parent


def list_scenarios() -> list[str]:
    """The names of the shipped scenarios, in test-plan order."""
    names = [path.stem for path in SCENARIO_DIR.glob("*.yaml")]
    return sorted(names, key=lambda name: (not name.startswith("test"), name))


def resolve_scenario(scenario: "str | Path | SarosConfig") -> SarosConfig:
    """A shipped name, a YAML path or a config object, as a validated copy.

    Raises:
        ConfigError: for an unknown name or a bad file, naming it.
    """
    if isinstance(scenario, SarosConfig):
        return validate_config(
            copy.deepcopy(scenario), source=f"scenario {scenario.scenario.name!r}"
        )
    text = str(scenario)
    shipped = SCENARIO_DIR / f"{text}.yaml"
    if shipped.is_file():
        return load_config(shipped)
    path = Path(text)
    if path.suffix in (".yaml", ".yml") or path.exists():
        return load_config(path)
    raise ConfigError(
        f"unknown scenario {text!r}: not a shipped scenario ({', '.join(list_scenarios())}) "
        "and not a YAML file"
    )
