"""The type checks of the configuration tree: a scenario's YAML data
(:func:`check_yaml_types`) and a config built in code (:func:`check_object_types`) against the
types the sections declare, every number finite, with errors naming the field.
"""

import difflib
import math
import numbers
import types
import typing

import numpy as np

from saros_drake.config.tree import (
    MOVED_KEYS,
    ConfigError,
    angle_fields,
    refuse_drake_field,
    section_fields,
)
from saros_drake.kinematics import finite_number, one_line, short_repr


def _angle_list(value, where: str, source: str):
    """A file's value of an angle field in rad: ``{deg: [...]}`` converted
    (math.radians, so that ``{deg: [10]}`` is exactly math.radians(10)),
    anything else returned as it is, for the type check."""
    if not isinstance(value, dict):
        return value
    if list(value) != ["deg"]:
        raise ConfigError(
            f"{source}: {where} must be a list in rad or {{deg: [...]}} in degrees, "
            f"got {short_repr(value)}"
        )
    degrees = value["deg"]
    if not isinstance(degrees, list):
        raise ConfigError(f"{source}: {where}.deg must be a list, got {short_repr(degrees)}")
    radians = []
    for index, item in enumerate(degrees):
        _check_leaf(item, float, f"{where}.deg[{index}]", source)
        radians.append(math.radians(item))
    return radians


def _check_leaf(value, schema, where: str, source: str):
    """Raises ConfigError unless ``value`` is of the leaf type ``schema``,
    by the same rules for YAML data and configs built in code: numpy
    scalars are numbers, bools are not, numbers are finite."""
    if schema is float:
        try:
            finite_number(value, f"{source}: {where}")
        except ValueError as error:  # ArgumentTypeError is one too
            raise ConfigError(str(error)) from None
        return
    if schema is int:
        problem = "must be an integer"
        wrong = isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Integral)
    elif schema is bool:
        problem = "must be true or false"
        wrong = not isinstance(value, bool | np.bool_)
    elif schema is str:
        problem = "must be a string"
        wrong = not isinstance(value, str)
    else:
        return
    if wrong:
        raise ConfigError(f"{source}: {where} {problem}, got {short_repr(value)}")


def optional_inner(schema):
    """``X`` for an annotation ``X | None``, else None."""
    if typing.get_origin(schema) in (typing.Union, types.UnionType):
        (inner,) = [argument for argument in typing.get_args(schema) if argument is not type(None)]
        return inner
    return None


def check_yaml_types(raw, schema, where: str, source: str):
    """Names the first field whose YAML value has the wrong type, and
    writes each angle field given in degrees into ``raw`` in rad.

    yaml_load_typed rejects such values too, but without naming the field.
    """
    label = where or "the document"
    hints = section_fields(schema)
    if hints is not None:
        if not isinstance(raw, dict):
            raise ConfigError(f"{source}: {label} must be a mapping, got {short_repr(raw)}")
        angles = angle_fields(schema)
        for key, value in raw.items():
            path = f"{where}.{key}" if where else str(key)
            if path in MOVED_KEYS:
                raise ConfigError(f"{source}: {path} is now {MOVED_KEYS[path]}")
            if key not in hints:
                refuse_drake_field(schema, key, path, source)
                close = difflib.get_close_matches(str(key), hints, n=1)
                hint = f"did you mean {close[0]}?" if close else f"known keys: {', '.join(hints)}"
                raise ConfigError(
                    f"{source}: unknown key {f'{where}.' if where else ''}"
                    f"{one_line(str(key), 60)} "
                    f"({hint})"
                )
            if key in angles:
                value = raw[key] = _angle_list(value, path, source)
            check_yaml_types(value, hints[key], path, source)
        return
    inner = optional_inner(schema)
    if inner is not None:
        if raw is not None:
            check_yaml_types(raw, inner, where, source)
    elif typing.get_origin(schema) is list:
        if not isinstance(raw, list):
            raise ConfigError(f"{source}: {label} must be a list, got {short_repr(raw)}")
        for index, item in enumerate(raw):
            check_yaml_types(item, typing.get_args(schema)[0], f"{where}[{index}]", source)
    else:
        _check_leaf(raw, schema, label, source)


def check_object_types(value, schema, where: str, source: str):
    """Checks a config object against its declared types and every number
    for finiteness: a config built in code gets the checks a file's YAML
    gets from check_yaml_types (a tuple or a 1-D array may stand for a list)."""
    hints = section_fields(schema)
    if hints is not None:
        if not isinstance(value, schema):
            raise ConfigError(
                f"{source}: {where} must be a {schema.__name__}, got {short_repr(value)}"
            )
        for name, hint in hints.items():
            path = f"{where}.{name}" if where else name
            check_object_types(getattr(value, name), hint, path, source)
        return
    inner = optional_inner(schema)
    if inner is not None:
        if value is not None:
            check_object_types(value, inner, where, source)
    elif typing.get_origin(schema) is list:
        if not (
            isinstance(value, list | tuple) or (isinstance(value, np.ndarray) and value.ndim == 1)
        ):
            raise ConfigError(f"{source}: {where} must be a list, got {short_repr(value)}")
        for index, item in enumerate(value):
            check_object_types(item, typing.get_args(schema)[0], f"{where}[{index}]", source)
    else:
        _check_leaf(value, schema, where, source)
