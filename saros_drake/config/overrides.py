"""``--set PATH=VALUE`` overrides: a config's copy with keys set by their
dotted paths, checked as a scenario file is.
"""

import difflib
import re
import typing

from saros_drake.config.tree import (
    MOVED_KEYS,
    ConfigError,
    SarosConfig,
    config_data,
    refuse_drake_field,
    section_fields,
)
from saros_drake.config.typecheck import optional_inner
from saros_drake.config.validation import validate_config
from saros_drake.config.yaml_file import _config_from_data, _parse_yaml
from saros_drake.kinematics import instance_of, short_repr

#: One step of an override's path: a key, then list indices (``criteria[0]``).
_PATH_STEP = re.compile(r"(?P<key>[A-Za-z_][A-Za-z0-9_]*)(?P<indices>(?:\[[0-9]+\])*)")


def apply_overrides(
    config: SarosConfig, overrides: list[str], source: str = "--set"
) -> SarosConfig:
    """A validated copy of ``config`` with each ``"PATH=VALUE"`` of
    ``overrides`` applied in order; ``config`` is not changed.

    PATH is a field's dotted path, a list item named by its index
    (``scenario.criteria[0].threshold``). VALUE is YAML flow, read as a
    scenario file's values are: ``true``, ``0.1``, ``[1, 2, 3]``, ``"text"``;
    a mapping given to a section sets the keys it names, as that many
    overrides would. The result is checked as a scenario file is, once all
    are applied (so limits that must move together can).

    Raises:
        ConfigError: naming ``source`` and the path: a text that is not
            PATH=VALUE, an unknown key (with the known keys at that level),
            an index out of range, bad YAML, or what a scenario file with
            that value would be refused for.
        ArgumentTypeError: when ``config`` is not a SarosConfig or an
            override not a string.
    """
    validate_config(config)
    instance_of(source, str, "source")
    data = config_data(config)
    for override in overrides:
        instance_of(override, str, "override")
        path, equals, text = override.partition("=")
        path = path.strip()
        if not equals or not path:
            raise ConfigError(
                f"{source} {short_repr(override)}: expected PATH=VALUE, for example "
                "attitude_control.kp=[50,50,50]"
            )
        _set_path(data, path, _parse_yaml(text, f"{source} {path}"), source)
    return _config_from_data(data, source)


def _set_path(data: dict, path: str, value, source: str) -> None:
    """Puts ``value`` at ``path`` of the scenario data ``data``, naming what
    does not exist; a mapping for a section sets its keys one by one."""
    node, schema, where = data, SarosConfig, ""
    parent, slot = None, None
    for step in path.split("."):
        match = _PATH_STEP.fullmatch(step)
        if match is None:
            raise ConfigError(
                f"{source} {short_repr(path)}: not a dotted path of keys (such as "
                "joint_trajectory.max_velocity or scenario.criteria[0].threshold)"
            )
        if typing.get_origin(schema) is list:
            raise ConfigError(
                f"{source} {path}: {where} is a list: name an item by its index, {where}[0]"
            )
        hints = section_fields(schema)
        if hints is None:
            raise ConfigError(f"{source} {path}: {where} is a value, not a section with keys")
        key = match["key"]
        moved = MOVED_KEYS.get(f"{where}.{key}" if where else key)
        if moved is not None:
            raise ConfigError(f"{source} {path}: {where}.{key} is now {moved}")
        if key not in hints:
            refuse_drake_field(schema, key, where and f"{where}.{key}" or key, f"{source} {path}")
            close = difflib.get_close_matches(key, hints, n=1)
            hint = f"did you mean {close[0]}? " if close else ""
            raise ConfigError(
                f"{source} {path}: {where or 'a scenario'} has no key {key} "
                f"({hint}known keys: {', '.join(hints)})"
            )
        where = f"{where}.{key}" if where else key
        parent, slot, node, schema = node, key, node[key], hints[key]
        for index in map(int, re.findall(r"[0-9]+", match["indices"])):
            schema = optional_inner(schema) or schema
            if typing.get_origin(schema) is not list or node is None:
                raise ConfigError(f"{source} {path}: {where} is {short_repr(node)}, not a list")
            if index >= len(node):
                raise ConfigError(
                    f"{source} {path}: {where} has {len(node)} items, so no [{index}]"
                )
            where = f"{where}[{index}]"
            parent, slot, node, schema = node, index, node[index], typing.get_args(schema)[0]
    if section_fields(schema) is not None and isinstance(value, dict) and isinstance(node, dict):
        for key, item in value.items():
            _set_path(data, f"{path}.{key}", item, source)
        return
    parent[slot] = value
