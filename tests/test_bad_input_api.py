"""Bad input at the public numpy API and at ``validate_config`` (issue 13).

Every public function of ``saros_drake.kinematics``, ``saros_drake.inertia``
and ``saros_drake.newton_euler`` and every field of ``SarosConfig`` gets the
same kinds of wrong value (NaN, ±Inf, wrong shapes, wrong types, None, zero,
negative, huge, tiny). Each case must raise the documented exception, with
a one-line message that names the argument or field, within a second; what
is valid (numpy scalars, huge angles, far targets) must come back finite.

The ``*_unchecked`` functions are left out: they are the hot paths that
skip validation by contract, for callers that checked their inputs.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import re
import time
import typing

import numpy as np
import pytest

from saros_drake import inertia, kinematics, newton_euler
from saros_drake.config import (
    ConfigError,
    Criterion,
    Event,
    SarosConfig,
    validate_config,
)
from saros_drake.kinematics import ArmGeometry
from saros_drake.newton_euler import ArmInertia

# A hang guard, not a speed target (those live in `saros bench`): a
# rejection that waits for a run, a socket or a huge allocation takes far
# longer than this on however busy a machine.
HANG_LIMIT = 30.0  # s, for any one bad input to be rejected
MESSAGE_LIMIT = 300  # characters of a message, whatever the input

# Each wrong value for an argument that takes three numbers, with the
# exception it must raise: a wrong kind of thing is a TypeError, a wrong
# shape or a non-finite number a ValueError.
BAD_VECTORS = {
    "nan": ([0.0, math.nan, 0.0], ValueError),
    "inf": ([0.0, 0.0, math.inf], ValueError),
    "-inf": ([-math.inf, 0.0, 0.0], ValueError),
    "two": ([0.0, 0.0], ValueError),
    "four": ([0.0, 0.0, 0.0, 0.0], ValueError),
    "column": ([[0.0], [0.0], [0.0]], ValueError),
    "scalar": (1.0, ValueError),
    "empty": ([], ValueError),
    "text": ("abc", TypeError),
    "strings": (["a", "b", "c"], TypeError),
    "digit strings": (["1", "2", "3"], TypeError),
    "bools": ([True, False, True], TypeError),
    "one bool": ([0.0, True, 0.0], TypeError),
    "numpy bools": (np.array([True, False, True]), TypeError),
    "none": (None, TypeError),
    "none entry": ([0.0, None, 0.0], TypeError),
    "complex": ([1j, 0.0, 0.0], TypeError),
    "dict": ({"x": 1.0}, TypeError),
}

# ... for an argument that takes a 3×3 matrix.
BAD_MATRICES = {
    "nan": (np.diag([1.0, math.nan, 1.0]), ValueError),
    "inf": (np.diag([1.0, 1.0, math.inf]), ValueError),
    "2x2": (np.eye(2), ValueError),
    "3x4": (np.eye(3, 4), ValueError),
    "vector": ([1.0, 1.0, 1.0], ValueError),
    "scalar": (1.0, ValueError),
    "ragged": ([[1.0, 0.0, 0.0], [0.0, 1.0], [0.0, 0.0, 1.0]], ValueError),
    "text": ("eye", TypeError),
    "strings": ([["1", "0", "0"], ["0", "1", "0"], ["0", "0", "1"]], TypeError),
    "bools": (np.eye(3, dtype=bool), TypeError),
    "none": (None, TypeError),
    "complex": (np.eye(3) * 1j, TypeError),
}

# ... for a matrix that must be a rotation.
BAD_ROTATIONS = {
    **BAD_MATRICES,
    "scaled": (np.diag([1.0, 1.0, 1.1]), ValueError),
    "reflection": (np.diag([1.0, 1.0, -1.0]), ValueError),
    "zero": (np.zeros((3, 3)), ValueError),
}

# ... for a matrix that must be a rigid body's inertia.
BAD_INERTIAS = {
    **BAD_MATRICES,
    "zero": (np.zeros((3, 3)), ValueError),
    "negative": (-np.eye(3), ValueError),
    "indefinite": (np.diag([1.0, 1.0, -1.0]), ValueError),
    "singular": (np.diag([0.0, 1.0, 1.0]), ValueError),
    "asymmetric": ([[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], ValueError),
    "triangle": (np.diag([1.0, 1.0, 3.0]), ValueError),
}

# ... for an argument that takes one positive number.
BAD_POSITIVES = {
    "nan": (math.nan, ValueError),
    "inf": (math.inf, ValueError),
    "-inf": (-math.inf, ValueError),
    "zero": (0.0, ValueError),
    "int zero": (0, ValueError),
    "negative": (-1.0, ValueError),
    "numpy zero": (np.float32(0.0), ValueError),
    "numpy negative": (np.int64(-2), ValueError),
    "numpy nan": (np.float32(math.nan), ValueError),
    "bool": (True, TypeError),
    "numpy bool": (np.bool_(True), TypeError),
    "text": ("1.0", TypeError),
    "none": (None, TypeError),
    "list": ([1.0], TypeError),
    "array": (np.array([1.0]), TypeError),
    "complex": (1j, TypeError),
}

# ... for an argument that takes one finite number.
BAD_NUMBERS = {
    key: value
    for key, value in BAD_POSITIVES.items()
    if key not in ("zero", "int zero", "negative", "numpy zero", "numpy negative")
}

# Objects where an ArmGeometry or an ArmInertia is expected.
BAD_OBJECTS = {
    "none": None,
    "dict": {"a1": 0.5, "a2": 1.0, "a3": 1.0},
    "tuple": (0.5, 1.0, 1.0),
    "text": "default",
}


def _dynamics(**kwargs):
    arguments = dict(theta=[0.1, 0.2, 0.3], theta_dot=[0.0, 0.0, 0.0], theta_ddot=[0.0] * 3)
    arguments.update(kwargs)
    return newton_euler.arm_inverse_dynamics(**arguments)


def _coms(index, value):
    coms = [(0.0, 0.0, 0.25), (0.5, 0.0, 0.0), (0.5, 0.0, 0.0)]
    coms[index] = value
    return ArmInertia(coms=tuple(coms))


def _inertias(index, value):
    inertias = list(ArmInertia().inertias)
    inertias[index] = value
    return ArmInertia(inertias=tuple(inertias))


def _masses(index, value):
    masses = [40.0, 20.0, 20.0]
    masses[index] = value
    return ArmInertia(masses=tuple(masses))


def _pose(R=None, p=(0.0, 0.0, 0.0)):
    X = np.eye(4)
    if R is not None:
        X[:3, :3] = R
    X[:3, 3] = p
    return X


# (the argument's name as the message must give it, a call of the function
# with that argument set to the value): every vector argument ...
VECTOR_ARGUMENTS = {
    "forward_kinematics": ("theta", lambda v: kinematics.forward_kinematics(v)),
    "closest_reachable_point": ("p_AT", lambda v: kinematics.closest_reachable_point(v)),
    "inverse_kinematics": ("p_AT", lambda v: kinematics.inverse_kinematics(v)),
    "rotation_from_attitude_angles": (
        "angles",
        lambda v: kinematics.rotation_from_attitude_angles(v),
    ),
    "target_in_arm_frame": ("p_WT", lambda v: kinematics.target_in_arm_frame(np.eye(4), v)),
    "as_finite_vector": ("w_probe", lambda v: kinematics.as_finite_vector(v, "w_probe")),
    "parallel_axis": ("p_AC", lambda v: inertia.parallel_axis(np.eye(3), 1.0, v)),
    **{
        f"arm_inverse_dynamics {name}": (name, lambda v, name=name: _dynamics(**{name: v}))
        for name in ("theta", "theta_dot", "theta_ddot", "w_WS_S", "alpha_WS_S", "a_WSo_S")
    },
    **{
        f"ArmInertia coms[{index}]": (
            f"ArmInertia.coms[{index}]",
            lambda v, index=index: _coms(index, v),
        )
        for index in range(3)
    },
}

# ... every matrix argument, with its table of bad values ...
MATRIX_ARGUMENTS = {
    "as_rotation_matrix": (
        "R_probe",
        lambda v: kinematics.as_rotation_matrix(v, "R_probe"),
        BAD_ROTATIONS,
    ),
    "attitude_angles": ("R_WS", lambda v: kinematics.attitude_angles(v), BAD_ROTATIONS),
    "target_in_arm_frame X_WS rotation": (
        "X_WS",
        lambda v: kinematics.target_in_arm_frame(_pose(v), [1.0, 0.0, 0.0]),
        {key: value for key, value in BAD_ROTATIONS.items() if key in ("nan", "scaled")},
    ),
    "as_inertia_matrix": (
        "I_probe",
        lambda v: inertia.as_inertia_matrix(v, "I_probe"),
        BAD_INERTIAS,
    ),
    "parallel_axis I_C": ("I_C", lambda v: inertia.parallel_axis(v, 1.0, [0, 0, 0]), BAD_INERTIAS),
    **{
        f"ArmInertia inertias[{index}]": (
            f"ArmInertia.inertias[{index}]",
            lambda v, index=index: _inertias(index, v),
            BAD_INERTIAS,
        )
        for index in range(3)
    },
}

# ... every argument that takes one positive number ...
POSITIVE_ARGUMENTS = {
    "positive_number": ("probe", lambda v: inertia.positive_number(v, "probe")),
    **{
        f"ArmGeometry {name}": (
            f"ArmGeometry.{name}",
            lambda v, name=name: ArmGeometry(**{name: v}),
        )
        for name in ("a1", "a2", "a3")
    },
    **{
        f"box_inertia {name}": (
            name,
            lambda v, name=name: inertia.box_inertia(
                **{"mass": 1.0, "length": 1.0, "width": 1.0, "height": 1.0, name: v}
            ),
        )
        for name in ("mass", "length", "width", "height")
    },
    "parallel_axis mass": ("mass", lambda v: inertia.parallel_axis(np.eye(3), v, [0, 0, 0])),
    **{
        f"ArmInertia masses[{index}]": (
            f"ArmInertia.masses[{index}]",
            lambda v, index=index: _masses(index, v),
        )
        for index in range(3)
    },
}

# ... and every argument that takes one finite number.
NUMBER_ARGUMENTS = {
    "inverse_kinematics theta1_on_axis": (
        "theta1_on_axis",
        lambda v: kinematics.inverse_kinematics([0.0, 0.0, 2.0], theta1_on_axis=v),
    ),
    "finite_number": ("probe", lambda v: kinematics.finite_number(v, "probe")),
}

# Arguments that take an object of the package's own types.
OBJECT_ARGUMENTS = {
    "forward_kinematics geometry": (
        "geometry",
        lambda v: kinematics.forward_kinematics([0, 0, 0], v),
    ),
    "closest_reachable_point geometry": (
        "geometry",
        lambda v: kinematics.closest_reachable_point([1, 0, 0], v),
    ),
    "inverse_kinematics geometry": (
        "geometry",
        lambda v: kinematics.inverse_kinematics([1, 0, 0], v),
    ),
    "arm_inverse_dynamics geometry": ("geometry", lambda v: _dynamics(geometry=v)),
    "arm_inverse_dynamics inertia": ("inertia", lambda v: _dynamics(inertia=v)),
}

# Inputs of the right type and shape whose result would overflow or
# underflow: the call must raise rather than return Inf, NaN or zeros.
OUT_OF_RANGE = {
    "theta_dot 1e200": ("theta_dot", lambda: _dynamics(theta_dot=[1e200, 0.0, 0.0])),
    "theta_ddot 1e308": ("theta_ddot", lambda: _dynamics(theta_ddot=[0.0, 1e308, 1e308])),
    "w_WS_S 1e200": ("w_WS_S", lambda: _dynamics(w_WS_S=[1e200, 1e200, 0.0])),
    "alpha_WS_S 1e308": ("alpha_WS_S", lambda: _dynamics(alpha_WS_S=[1e308, 0.0, 1e308])),
    "a_WSo_S 1e308": ("a_WSo_S", lambda: _dynamics(a_WSo_S=[1e308, 1e308, 1e308])),
    "huge masses": (
        "inertia",
        lambda: _dynamics(inertia=ArmInertia(masses=(1e308, 1e308, 1e308)), theta_ddot=[1, 1, 1]),
    ),
    "huge box": ("length", lambda: inertia.box_inertia(1e300, 1e200, 1.0, 1.0)),
    "huge box sides": ("width", lambda: inertia.box_inertia(1.0, 1.0, 1e200, 1e200)),
    "tiny box": ("length", lambda: inertia.box_inertia(1.0, 1e-200, 1e-200, 1e-200)),
    "tiny box mass": ("mass", lambda: inertia.box_inertia(1e-320, 1.0, 1.0, 1.0)),
    "far p_AC": ("p_AC", lambda: inertia.parallel_axis(np.eye(3), 1.0, [1e200, 0.0, 0.0])),
    "opposite p_WT": (
        "p_WT",
        lambda: kinematics.target_in_arm_frame(_pose(p=(-1e308, 0.0, 0.0)), [1e308, 0.0, 0.0]),
    ),
    "huge arm": ("ArmGeometry.a2", lambda: ArmGeometry(a2=1e200)),
    "tiny arm": ("ArmGeometry.a3", lambda: ArmGeometry(a3=1e-200)),
}

# The containers of ArmInertia and as_finite_vector's size: (name, call,
# exception).
CONTAINERS = {
    "as_finite_vector size 0": (
        "size",
        lambda: kinematics.as_finite_vector([], "v", 0),
        ValueError,
    ),
    "as_finite_vector size bool": (
        "size",
        lambda: kinematics.as_finite_vector([1], "v", True),
        TypeError,
    ),
    "ArmInertia masses none": ("ArmInertia.masses", lambda: ArmInertia(masses=None), TypeError),
    "ArmInertia masses two": (
        "ArmInertia.masses",
        lambda: ArmInertia(masses=(1.0, 1.0)),
        ValueError,
    ),
    "ArmInertia coms text": ("ArmInertia.coms", lambda: ArmInertia(coms="abc"), TypeError),
    "ArmInertia inertias none": (
        "ArmInertia.inertias",
        lambda: ArmInertia(inertias=None),
        TypeError,
    ),
}


def _cases():
    for label, (name, call) in VECTOR_ARGUMENTS.items():
        for kind, (value, error) in BAD_VECTORS.items():
            yield f"{label}-{kind}", name, lambda call=call, value=value: call(value), error
    for label, (name, call, table) in MATRIX_ARGUMENTS.items():
        for kind, (value, error) in table.items():
            yield f"{label}-{kind}", name, lambda call=call, value=value: call(value), error
    for label, (name, call) in POSITIVE_ARGUMENTS.items():
        for kind, (value, error) in BAD_POSITIVES.items():
            yield f"{label}-{kind}", name, lambda call=call, value=value: call(value), error
    for label, (name, call) in NUMBER_ARGUMENTS.items():
        for kind, (value, error) in BAD_NUMBERS.items():
            yield f"{label}-{kind}", name, lambda call=call, value=value: call(value), error
    for label, (name, call) in OBJECT_ARGUMENTS.items():
        for kind, value in BAD_OBJECTS.items():
            yield f"{label}-{kind}", name, lambda call=call, value=value: call(value), TypeError
    for label, (name, call) in OUT_OF_RANGE.items():
        yield label, name, call, ValueError
    for label, (name, call, error) in CONTAINERS.items():
        yield label, name, call, error


API_CASES = list(_cases())


def assert_rejected(call, error, name):
    """``call()`` raises ``error`` within HANG_LIMIT with a one-line message
    that names ``name`` (as a whole word)."""
    start = time.perf_counter()
    with pytest.raises(error) as raised:
        call()
    elapsed = time.perf_counter() - start
    message = str(raised.value)
    assert re.search(rf"(?<![\w.]){re.escape(name)}(?![\w])", message), message
    assert "\n" not in message, message
    assert len(message) <= MESSAGE_LIMIT, f"{len(message)} characters: {message}"
    assert elapsed < HANG_LIMIT, f"{elapsed:.2f} s"
    return message


@pytest.mark.parametrize(
    "name, call, error", [case[1:] for case in API_CASES], ids=[case[0] for case in API_CASES]
)
def test_bad_api_input_is_rejected_by_name(name, call, error):
    assert_rejected(call, error, name)


def test_a_type_error_is_also_a_value_error():
    # Wrong types were ValueErrors before; callers that catch ValueError
    # keep working (as numpy's AxisError is both ValueError and IndexError).
    with pytest.raises(ValueError, match="theta"):
        kinematics.forward_kinematics("abc")
    with pytest.raises(ValueError, match="geometry"):
        kinematics.forward_kinematics([0, 0, 0], None)


# Valid input at the edges: numpy scalars and arrays, huge angles, far
# targets; (call, what it must equal, or None: only finite).
ACCEPTED = {
    "ArmGeometry numpy scalars": (
        lambda: ArmGeometry(a1=np.float32(0.5), a2=np.int64(1), a3=np.float64(1.0)),
        ArmGeometry(0.5, 1.0, 1.0),
    ),
    "positive_number np.int64": (lambda: inertia.positive_number(np.int64(3), "x"), 3.0),
    "positive_number np.float32": (lambda: inertia.positive_number(np.float32(0.5), "x"), 0.5),
    "box_inertia numpy scalars": (
        lambda: inertia.box_inertia(np.int64(20), np.float32(1.0), np.float32(0.5), 0.25),
        inertia.box_inertia(20.0, 1.0, 0.5, 0.25),
    ),
    "box_inertia tiny but normal": (lambda: inertia.box_inertia(1e-100, 1e-100, 1.0, 1.0), None),
    "box_inertia huge but finite": (lambda: inertia.box_inertia(1e100, 1e100, 1.0, 1.0), None),
    "ArmInertia numpy masses": (
        lambda: ArmInertia(masses=(np.int64(40), np.float32(20.0), 20.0)).masses,
        (40.0, 20.0, 20.0),
    ),
    "parallel_axis int64 array": (
        lambda: inertia.parallel_axis(np.eye(3, dtype=np.int64), np.int64(2), np.array([1, 0, 0])),
        np.diag([1.0, 3.0, 3.0]),
    ),
    "forward_kinematics int64 array": (
        lambda: kinematics.forward_kinematics(np.zeros(3, dtype=np.int64)),
        [2.0, 0.0, 0.5],
    ),
    "forward_kinematics float32 list": (
        lambda: kinematics.forward_kinematics([np.float32(0.0)] * 3),
        [2.0, 0.0, 0.5],
    ),
    "forward_kinematics huge angles": (
        lambda: kinematics.forward_kinematics([1e300, -1e300, 1e300]),
        None,
    ),
    "closest point of a far target": (
        lambda: kinematics.closest_reachable_point([1e300, 0.0, 0.5]),
        [2.0, 0.0, 0.5],
    ),
    "closest point of the farthest target": (
        lambda: kinematics.closest_reachable_point([1.7e308, 0.0, -1.7e308]),
        [2.0 / math.sqrt(2.0), 0.0, 0.5 - 2.0 / math.sqrt(2.0)],
    ),
    "closest point of a tiny target": (
        lambda: kinematics.closest_reachable_point([1e-300, 0.0, 0.5]),
        [1e-300, 0.0, 0.5],
    ),
    "inverse_kinematics far target": (
        lambda: kinematics.inverse_kinematics([0.0, 1e300, 0.5]).theta,
        [math.pi / 2, 0.0, 0.0],
    ),
    "inverse_kinematics float32 hint": (
        lambda: kinematics.inverse_kinematics([0, 0, 2], theta1_on_axis=np.float32(0.5)).theta[0],
        0.5,
    ),
    "inverse_kinematics small arm": (
        lambda: (
            kinematics.inverse_kinematics(
                [1e-90, 0.0, 1e-90], ArmGeometry(1e-90, 1e-90, 1e-90)
            ).theta
        ),
        None,
    ),
    "attitude angles of an int identity": (
        lambda: kinematics.attitude_angles(np.eye(3, dtype=np.int64)),
        [0.0, 0.0, 0.0],
    ),
    "arm_inverse_dynamics float32": (
        lambda: (
            _dynamics(
                theta=np.zeros(3, dtype=np.float32), w_WS_S=[np.float32(0.1)] * 3
            ).torque_on_satellite_S
        ),
        None,
    ),
    "arm_inverse_dynamics huge angles": (
        lambda: _dynamics(theta=[1e300, 1e300, 1e300]).joint_torques,
        [0.0, 0.0, 0.0],
    ),
    "arm_inverse_dynamics tiny rates": (
        lambda: _dynamics(theta_dot=[1e-300, 1e-300, 1e-300]).joint_torques,
        [0.0, 0.0, 0.0],
    ),
}


@pytest.mark.parametrize("call, expected", list(ACCEPTED.values()), ids=list(ACCEPTED))
def test_valid_edge_input_gives_a_finite_result(call, expected):
    result = call()
    if isinstance(result, ArmGeometry):
        assert result == expected
        assert all(type(getattr(result, name)) is float for name in ("a1", "a2", "a3"))
        return
    array = np.asarray(result, dtype=float)
    assert np.all(np.isfinite(array)), result
    if expected is not None:
        np.testing.assert_allclose(array, expected, rtol=1e-12, atol=1e-12)


# --- SarosConfig through validate_config -------------------------------------


def _base_config() -> SarosConfig:
    """The default config with one event and one criterion, so that their
    fields are there to spoil."""
    config = SarosConfig()
    config.scenario.events = [
        Event(time=1.0, attitude_command=[0.0, 0.0, 0.0], target_position_W=[2.0, 0.0, 1.5])
    ]
    config.scenario.criteria = [
        Criterion(name="c", signal="attitude_angles", threshold=1.0, components=[0], end=2.0)
    ]
    return config


BASE_CONFIG = _base_config()

# Wrong values for a field of each declared type; all are ConfigErrors.
BAD_FIELD_VALUES = {
    float: {
        "nan": math.nan,
        "inf": math.inf,
        "-inf": -math.inf,
        "numpy nan": np.float32(math.nan),
        "bool": True,
        "text": "1.0",
        "none": None,
        "list": [1.0],
    },
    int: {"float": 1.5, "bool": True, "text": "1", "none": None, "nan": math.nan},
    bool: {"int": 1, "text": "true", "none": None, "float": 0.0},
    str: {"int": 1, "none": None, "list": ["a"], "bytes": b"x"},
    list: {
        "text": "abc",
        "strings": ["a", "b", "c"],
        "bools": [True, False, True],
        "numpy bools": np.array([True, False, True]),
        "none entry": [0.0, None, 0.0],
        "nan entry": [0.0, math.nan, 0.0],
        "inf entry": [0.0, 0.0, math.inf],
        "none": None,
        "scalar": 1.0,
        "dict": {"x": 1.0},
    },
}


def _fields(value, where=""):
    """(YAML path, schema type, whether None is allowed) of every leaf
    field of a config object."""
    hints = typing.get_type_hints(type(value))
    for item in dataclasses.fields(value):
        path = f"{where}.{item.name}" if where else item.name
        schema = hints[item.name]
        optional = typing.get_origin(schema) in (typing.Union, type(int | None))
        if optional:
            (schema,) = [a for a in typing.get_args(schema) if a is not type(None)]
        child = getattr(value, item.name)
        if dataclasses.is_dataclass(schema):
            yield from _fields(child, path)
        elif typing.get_origin(schema) is list and dataclasses.is_dataclass(
            typing.get_args(schema)[0]
        ):
            for index, entry in enumerate(child):
                yield from _fields(entry, f"{path}[{index}]")
        else:
            yield path, schema, optional


def _set(config, path, value):
    """Sets the field at a YAML path (``scenario.events[0].time``)."""
    *parents, last = re.findall(r"[a-zA-Z_]\w*|\[\d+\]", path)
    target = config
    for part in parents:
        target = target[int(part[1:-1])] if part.startswith("[") else getattr(target, part)
    setattr(target, last, value)


def _first_bad_entry(value, entry_type):
    """The index of the first entry of a list that is not a finite number
    of ``entry_type`` (int entries are floats too; bools are neither), or
    None."""
    if not isinstance(value, list | np.ndarray):
        return None
    allowed = int if entry_type is int else float | int
    for index, entry in enumerate(value):
        if isinstance(entry, bool | np.bool_) or not isinstance(entry, allowed):
            return index
        if not math.isfinite(entry):
            return index
    return None


def _field_cases():
    for path, schema, optional in _fields(BASE_CONFIG):
        kind = typing.get_origin(schema) or schema
        # A type no table covers (a field added since) is left to its own tests.
        for label, value in BAD_FIELD_VALUES.get(kind, {}).items():
            if value is None and optional:
                continue  # None is what an optional field holds when unset
            # An entry's own path when one entry is wrong, else the field's.
            index = _first_bad_entry(value, typing.get_args(schema)[0]) if kind is list else None
            yield f"{path}-{label}", path, value, path if index is None else f"{path}[{index}]"
    yield (
        "components-float",
        "scenario.criteria[0].components",
        [0.5],
        ("scenario.criteria[0].components[0]"),
    )


FIELD_CASES = list(_field_cases())

# Values of the right type that no run can have: (path, value, the name
# the message must give when it is not the path itself).
PHYSICAL_CASES = {
    "plant.time_step negative": ("plant.time_step", -1.0),
    "plant.time_step tiny": ("plant.time_step", 1e-9),
    "simulator.integration_scheme bogus": ("simulator.integration_scheme", "bogus"),
    "simulator.integration_scheme empty": ("simulator.integration_scheme", ""),
    "simulator.max_step_size zero": ("simulator.max_step_size", 0.0),
    "simulator.max_step_size negative": ("simulator.max_step_size", -0.1),
    "simulator.max_step_size 1e-9": ("simulator.max_step_size", 1e-9),
    "simulator.max_step_size 1e-6": ("simulator.max_step_size", 1e-6),
    "simulator.accuracy zero": ("simulator.accuracy", 0.0),
    "simulator.accuracy one": ("simulator.accuracy", 1.0),
    "simulator.accuracy negative": ("simulator.accuracy", -1e-5),
    "simulator.accuracy below rounding": ("simulator.accuracy", 1e-308),
    "simulator.target_realtime_rate negative": ("simulator.target_realtime_rate", -1.0),
    "simulator.start_time set": ("simulator.start_time", 1.0),
    "initial_state.attitude degrees of size 2": (
        "initial_state.attitude",
        {"deg": [10, 5]},
        "initial_state.attitude",
    ),
    "attitude_control.period zero": ("attitude_control.period", 0.0),
    "attitude_control.period 1e-7": ("attitude_control.period", 1e-7),
    "attitude_control.kp negative": (
        "attitude_control.kp",
        [45.0, -1.0, 45.0],
        "attitude_control.kp[1]",
    ),
    "attitude_control.kp short": ("attitude_control.kp", [45.0, 45.0]),
    "attitude_control.torque_limit zero": (
        "attitude_control.torque_limit",
        [20.0, 20.0, 0.0],
        "attitude_control.torque_limit[2]",
    ),
    "attitude_control.feedforward_sampling bogus": (
        "attitude_control.feedforward_sampling",
        "sometimes",
    ),
    "attitude_control.feedforward_torque_budget zero": (
        "attitude_control.feedforward_torque_budget",
        0.0,
    ),
    "attitude_control.feedforward_torque_budget above one": (
        "attitude_control.feedforward_torque_budget",
        1.5,
    ),
    "attitude_control.feedforward_model_error -1": (
        "attitude_control.feedforward_model_error",
        -1.0,
    ),
    "joint_trajectory.period 1e-6": ("joint_trajectory.period", 1e-6),
    "joint_trajectory.period negative": ("joint_trajectory.period", -0.125),
    "joint_trajectory.max_velocity zero": (
        "joint_trajectory.max_velocity",
        [0.1, 0.0, 0.1],
        "joint_trajectory.max_velocity[1]",
    ),
    "joint_trajectory.max_jerk negative": (
        "joint_trajectory.max_jerk",
        [-0.1, 0.1, 0.1],
        "joint_trajectory.max_jerk[0]",
    ),
    "joint_trajectory.min_position above max": (
        "joint_trajectory.min_position",
        [-1.0, 4.0, 0.0],
        "joint_trajectory.min_position[1]",
    ),
    "joint_servo.kd negative": ("joint_servo.kd", [240.0, -150.0, 20.0], "joint_servo.kd[1]"),
    "joint_servo.torque_limit zero": (
        "joint_servo.torque_limit",
        [0.0, 100.0, 100.0],
        "joint_servo.torque_limit[0]",
    ),
    "initial_state.joint_positions outside the limits": (
        "initial_state.joint_positions",
        [0.0, -1.0, 0.0],
        "initial_state.joint_positions[1]",
    ),
    "initial_state.attitude four": ("initial_state.attitude", [0.0, 0.0, 0.0, 0.0]),
    "target.position_W two": ("target.position_W", [3.0, 0.0]),
    "scenario.duration zero": ("scenario.duration", 0.0),
    "scenario.duration negative": ("scenario.duration", -60.0),
    "scenario.duration too many log rows": ("scenario.duration", 1e9),
    "scenario.log_period zero": ("scenario.log_period", 0.0),
    "scenario.log_period 1e-6": ("scenario.log_period", 1e-6),
    "scenario.events[0].time after the end": ("scenario.events[0].time", 61.0),
    "scenario.events[0].time negative": ("scenario.events[0].time", -1.0),
    "scenario.events[0].attitude_command two": ("scenario.events[0].attitude_command", [0, 0]),
    "scenario.criteria[0].name empty": ("scenario.criteria[0].name", ""),
    "scenario.criteria[0].metric bogus": ("scenario.criteria[0].metric", "median"),
    "scenario.criteria[0].comparison bogus": ("scenario.criteria[0].comparison", "<"),
    "scenario.criteria[0].start after the end": ("scenario.criteria[0].start", 61.0),
    "scenario.criteria[0].end before start": ("scenario.criteria[0].end", -1.0),
    "scenario.criteria[0].components negative": (
        "scenario.criteria[0].components",
        [-1],
        "scenario.criteria[0].components[0]",
    ),
    "scenario.events not a list": ("scenario.events", "soon"),
    "scenario.events[0] a dict": ("scenario.events[0]", {"time": 1.0}),
    "scenario.criteria[0] none": ("scenario.criteria[0]", None),
    "plant none": ("plant", None),
    "plant a dict": ("plant", {"time_step": 0.0}),
    "simulator a dict": ("simulator", {"accuracy": 1e-5}),
    "attitude_control a MultibodyPlantConfig": ("attitude_control", SarosConfig().plant),
    "plant a SimulatorConfig": ("plant", SarosConfig().simulator),
}
PHYSICAL_CASES_LIST = [
    (label, case[0], case[1], case[2] if len(case) > 2 else case[0])
    for label, case in PHYSICAL_CASES.items()
]

CONFIG_CASES = FIELD_CASES + PHYSICAL_CASES_LIST


def _spoiled(path, value):
    config = copy.deepcopy(BASE_CONFIG)
    if path.endswith("]") and path.count(".") == 1:  # a whole list entry
        list_path, index = path[:-1].split("[")
        entries = list(_get(config, list_path))
        entries[int(index)] = value
        _set(config, list_path, entries)
    else:
        _set(config, path, value)
    return config


def _get(config, path):
    target = config
    for part in path.split("."):
        target = getattr(target, part)
    return target


@pytest.mark.parametrize(
    "path, value, name", [case[1:] for case in CONFIG_CASES], ids=[case[0] for case in CONFIG_CASES]
)
def test_bad_config_field_is_rejected_by_name(path, value, name):
    config = _spoiled(path, value)
    message = assert_rejected(lambda: validate_config(config, source="probe"), ConfigError, name)
    assert message.startswith("probe: "), message


def test_the_base_config_is_valid():
    validate_config(copy.deepcopy(BASE_CONFIG))


@pytest.mark.parametrize(
    "value", [None, {"plant": {}}, "simulation5", SarosConfig().plant], ids=repr
)
def test_a_config_that_is_not_a_saros_config_is_a_type_error(value):
    assert_rejected(lambda: validate_config(value), TypeError, "config")


def test_validate_config_source_must_be_text():
    assert_rejected(lambda: validate_config(SarosConfig(), source=None), TypeError, "source")


def test_the_integration_scheme_is_named_with_drakes_list():
    config = copy.deepcopy(BASE_CONFIG)
    config.simulator.integration_scheme = "bogus"
    message = assert_rejected(
        lambda: validate_config(config), ConfigError, "simulator.integration_scheme"
    )
    assert "'bogus'" in message and "runge_kutta3" in message, message


def test_a_tiny_period_says_why():
    config = copy.deepcopy(BASE_CONFIG)
    config.attitude_control.period = 1e-7
    message = assert_rejected(
        lambda: validate_config(config), ConfigError, "attitude_control.period"
    )
    assert "1e-05" in message and "per simulated second" in message, message


def test_numpy_scalars_in_a_config_are_accepted():
    config = copy.deepcopy(BASE_CONFIG)
    config.simulator.max_step_size = np.float32(0.125)
    config.simulator.accuracy = np.float64(1e-5)
    config.attitude_control.period = np.float32(0.125)
    config.attitude_control.kp = [np.float32(45.0), np.int64(45), 45.0]
    config.attitude_control.cooperative = np.bool_(False)
    config.joint_trajectory.max_velocity = np.array([0.1, 0.1, 0.1])
    config.initial_state.attitude = (0.0, np.float32(0.0), 0)
    config.scenario.duration = np.int64(60)
    config.scenario.criteria[0].components = [np.int64(0)]
    config.hil.abort_after_misses = np.int64(25)
    assert validate_config(config) is config


def test_a_run_shorter_than_one_log_period_is_refused_naming_both():
    config = SarosConfig()
    config.scenario.duration = 0.1
    with pytest.raises(ConfigError, match=r"scenario\.duration = 0\.1 s .*scenario\.log_period"):
        validate_config(config)
    config.scenario.duration = 0.125  # one period: two samples
    validate_config(config)
