"""Fuzzing the loader: every mutation of a valid case file gives a valid Case or a one-line
InputError naming the file and the field path, never another exception. The mutations start
from every bundled case (crashfit/data/cases) and every documented example, and draw from a hostile
vocabulary: unit exponents that overflow, subnormals, huge integers, deep nesting."""

import copy
import datetime
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from crashfit.case import Prior, loads_case
from crashfit.case.bundled import bundled_cases_dir
from crashfit.case.geometry import impact_pose
from crashfit.case.loader import case_from_mapping
from crashfit.errors import InputError

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = sorted((ROOT / "docs" / "examples").glob("*.toml")) + sorted(
    bundled_cases_dir().glob("*.toml"))
TEXTS = [path.read_text() for path in EXAMPLES]
BASES = [tomllib.loads(text) for text in TEXTS]

BAD_VALUES = [
    -1, 0, -0.0, 1, -1e308, 1e308, 10 ** 30, -(10 ** 30), 2 ** 70, math.nan, math.inf, -math.inf,
    "30 mph", "12 in", "3500 lb", "95 deg", "1 rad/s", "623 N/cm", "20 degC", "abc", "", " ",
    "1e400 m", "nan m", "-5 kg", "5 m**99", True, False, [], {}, [1, 2], [math.nan, 1], ["a"],
    {"uniform": [5, 1]}, {"uniform": [0, 1]}, {"uniform": ["0 mph", "60 kg"]},
    {"normal": [0, 0]}, {"normal": [0, -1]}, {"normal": [1, 2, 3]}, {"normal": 5},
    {"truncnormal": [0, 1, 5, 1]}, {"truncnormal": [0, 1, 100, 101]},
    {"truncnormal": [0, 1, -math.inf, math.inf]}, {"lognormal": [-1, 1]},
    {"lognormal": [1, 0]}, {"lognormal": ["2 m", 0.1]}, {"beta": [1, 1]},
    {"uniform": [0, 1], "normal": [0, 1]}, {"zz_typo": 1}, "LF", ["LF", "XX"],
    {"LF": 0.5}, {"LF": 2}, {"QQ": 1}, datetime.date(2020, 1, 1), datetime.time(12, 30),
    {"lognormal": [1, 1e308]}, {"uniform": [0, 1e308]}, {"normal": [1e308, 1e308]},
    {"loguniform": [0, 40]}, {"loguniform": [-1, 40]}, {"loguniform": [40, 0.5]},
    {"loguniform": [0.5, 0.5]}, {"loguniform": [0.5]}, {"loguniform": [0.5, math.inf]},
    {"loguniform": ["1.8 km/h", "144 km/h"]}, {"loguniform": ["1 mph", "2 kg"]},
    {"loguniform": [0.5, 40]}, {"loguniform": [5e-324, 1e308]},
]


def _nested(depth: int, leaf, as_dict: bool):
    for _ in range(depth):
        leaf = {"a": leaf} if as_dict else [leaf]
    return leaf


#: values that broke the exit-code contract before (overflowing unit exponents, subnormals,
#: huge integers, deep nesting, hidden characters)
HOSTILE_VALUES = [
    "1 km**400", "1 t**400", "1 m**-400", "1 N/km**400", "5 m**400/s**400", "1 km**400/km**400",
    "1 " + "m*" * 200 + "m", 1e-316, -1e-316, 5e-324, 2.2250738585072014e-308, "1e-316 m",
    {"uniform": [1e-316, 5e-324]}, {"lognormal": [1e-316, 0.1]},
    {"loguniform": [1e-316, 1e-300]}, {"uniform": ["0 m", "1 km**400"]},
    10 ** 400, -(10 ** 400), 10 ** 4000, "9" * 400, "9" * 5000 + " kg",
    _nested(60, 1, as_dict=False), _nested(60, 1, as_dict=True), _nested(200, [], as_dict=False),
    "4.5 \u202em", "\u202e30 mph", "30 mph\x00", "30\nmph",
]
BAD_VALUES = BAD_VALUES + HOSTILE_VALUES


def _paths(node, prefix=()):
    """Every path into the nested dicts and lists of a parsed case file."""
    yield prefix
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _paths(value, prefix + (key,))
    elif isinstance(node, list):
        for index, value in enumerate(node):
            yield from _paths(value, prefix + (index,))


def _get(node, path):
    for part in path:
        node = node[part]
    return node


@st.composite
def mutated(draw):
    which = draw(st.integers(0, len(BASES) - 1))
    data = copy.deepcopy(BASES[which])
    paths = [p for p in _paths(data) if p]
    n_mutations = draw(st.integers(1, 3))
    typo_key = None
    for _ in range(n_mutations):
        paths = [p for p in _paths(data) if p]
        path = draw(st.sampled_from(paths))
        parent = _get(data, path[:-1])
        key = path[-1]
        operation = draw(st.sampled_from(["delete", "replace", "replace", "unknown_key",
                                          "stringify", "scale"]))
        if operation == "delete":
            del parent[key]
        elif operation == "replace":
            parent[key] = copy.deepcopy(draw(st.sampled_from(BAD_VALUES)))
        elif operation == "unknown_key":
            table = _get(data, path) if isinstance(_get(data, path), dict) else parent
            if isinstance(table, dict):
                table["zz_typo"] = draw(st.sampled_from([1, "x", {"a": 1}]))
                typo_key = "zz_typo" if n_mutations == 1 else None
        elif operation == "stringify":
            parent[key] = str(parent[key])
        else:
            value = parent[key]
            if isinstance(value, int | float) and not isinstance(value, bool):
                parent[key] = value * draw(st.sampled_from([-1, 0, 1e-9, 1e9, 1e300]))
    return data, typo_key


def _check_case(case):
    for name, value in case.inputs.items():
        if isinstance(value, Prior):
            lo, hi = value.support
            assert lo < hi
            assert math.isfinite(value.median), name
        else:
            assert isinstance(value, float) and math.isfinite(value), name
    for evidence in case.evidence:
        assert len(evidence.sd) == (1 if evidence.kind == "crush_energy" else len(evidence.value))
        if evidence.kind in ("rest_pose", "rest_obstacle"):  # partial: NaN value and sd
            assert any(math.isfinite(v) for v in evidence.value)
            assert [math.isfinite(v) for v in evidence.value] == \
                [math.isfinite(sd) for sd in evidence.sd]
            assert all(sd > 0 for sd in evidence.sd if math.isfinite(sd))
            continue
        assert all(math.isfinite(v) for v in evidence.value)
        assert all(math.isfinite(sd) and sd > 0 for sd in evidence.sd)
    values = {name: (v.median if isinstance(v, Prior) else v) for name, v in case.inputs.items()}
    pose = impact_pose(case, values)
    for array in pose:
        assert np.all(np.isfinite(array))


def _check_error(message, typo_key):
    assert "\n" not in message
    assert message.startswith("case.toml: ")
    field_path = message[len("case.toml: "):].split(": ", 1)
    assert len(field_path) == 2 and field_path[0].strip() and field_path[1].strip(), message
    if typo_key is not None:
        assert typo_key in message, message


def _run(data, typo_key):
    try:
        case = case_from_mapping(data, "", "case.toml")
    except InputError as exc:
        _check_error(str(exc), typo_key)
    else:
        assert typo_key is None, "an unknown key was accepted"
        _check_case(case)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated())
def test_mutated_case_files(sample):
    _run(*sample)


@pytest.mark.slow
@settings(max_examples=5000, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated())
def test_mutated_case_files_long(sample):
    _run(*sample)


@settings(max_examples=150, deadline=None)
@given(st.integers(0, len(TEXTS) - 1), st.data())
def test_mutated_text(which, data):
    """Line-level damage to the text: deleted, duplicated or garbled lines."""
    lines = TEXTS[which].splitlines()
    index = data.draw(st.integers(0, len(lines) - 1))
    operation = data.draw(st.sampled_from(["delete", "duplicate", "garble", "truncate",
                                           "hostile"]))
    if operation == "delete":
        del lines[index]
    elif operation == "hostile":
        lines.insert(index, data.draw(st.sampled_from(HOSTILE_LINES)))
    elif operation == "duplicate":
        lines.insert(index, lines[index])
    elif operation == "garble":
        lines[index] = data.draw(st.text(max_size=20))
    else:
        lines[index] = lines[index][: len(lines[index]) // 2]
    text = "\n".join(lines)
    try:
        case = loads_case(text, path="case.toml")
    except InputError as exc:
        message = str(exc)
        assert "\n" not in message and message.startswith("case.toml: ")
    else:
        _check_case(case)


#: hostile lines for the text fuzz: deep nesting, long dotted keys, huge numbers
HOSTILE_LINES = [
    "x = " + "[" * 500 + "]" * 500,
    "x = " + "{a = " * 500 + "1" + "}" * 500,
    ".".join(["a"] * 5000) + " = 1",
    "[" + ".".join(["t"] * 3000) + "]",
    "mass = " + "9" * 5000,
    "mass = " + "9" * 400,
    'length = "1 km**400"',
    "stiffness_b = 1e-316",
    'x = "' + "\\" * 1000 + '"',
]


def test_hostile_lines_in_every_base_give_one_line_errors():
    for text in TEXTS:
        for hostile in HOSTILE_LINES:
            for where in (0, len(text.splitlines()) // 2):
                lines = text.splitlines()
                lines.insert(where, hostile)
                try:
                    case = loads_case("\n".join(lines), path="case.toml")
                except InputError as exc:
                    message = str(exc)
                    assert "\n" not in message and message.startswith("case.toml: ")
                else:
                    _check_case(case)


def test_unmutated_bases_are_valid():
    for data in BASES:
        _check_case(case_from_mapping(copy.deepcopy(data), "", "case.toml"))
