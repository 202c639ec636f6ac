"""Structure-aware fuzzing of baseset.json and *.track.json: load succeeds or raises a lipgl error.

Each example takes a valid file, replaces one to three places of its JSON tree
(a value, a list element, a key) by a hostile value — wrong type, deep nesting,
huge or tiny numbers, booleans, NaN, odd or long strings, NUL — and loads it.
Anything but success or a :class:`lipgl.LipglError` is a bug.

CI runs a few hundred examples; ``LIPGL_FUZZ_EXAMPLES=5000`` runs more.
"""

import copy
import json
import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lipgl.errors import LipglError
from lipgl.model.baseset import BaseSet
from lipgl.model.track import Track
from lipgl.testing import tiny_baseset

EXAMPLES = int(os.environ.get("LIPGL_FUZZ_EXAMPLES", "300"))

_NUMBERS = st.one_of(
    st.integers(min_value=-(2**70), max_value=2**70),
    st.sampled_from([0, 1, -1, 2**31, 2**63, -(2**63), 2**64, 10**19, 1e308, 1e-308, 5e-324]),
    st.floats(allow_nan=False, allow_infinity=False),
)
_STRINGS = st.one_of(
    st.text(max_size=12),
    st.sampled_from(["", "\x00", "a\x00b", "..", "../x.png", "/etc/passwd", "C:\\x", "x" * 300]),
    st.sampled_from(["NaN", "Infinity", "-Infinity", "1e999", "true", "null", "[]", "A.png"]),
)
_SCALARS = st.one_of(st.none(), st.booleans(), _NUMBERS, _STRINGS)
_VALUES = st.recursive(
    _SCALARS,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4), st.dictionaries(_STRINGS, inner, max_size=3)
    ),
    max_leaves=8,
)


def _places(node, path=()):
    """Every (container path, key) of a JSON tree."""
    out = []
    if isinstance(node, dict):
        for key, value in node.items():
            out.append((path, key))
            out.extend(_places(value, (*path, key)))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            out.append((path, i))
            out.extend(_places(value, (*path, i)))
    return out


@st.composite
def _mutated(draw, doc):
    doc = copy.deepcopy(doc)
    for _ in range(draw(st.integers(1, 3))):
        places = _places(doc)
        if not places:
            break
        path, key = draw(st.sampled_from(places))
        parent = doc
        for step in path:
            parent = parent[step]
        action = draw(st.sampled_from(["replace", "replace", "delete", "rename", "wrap"]))
        if action == "replace":
            parent[key] = draw(_VALUES)
        elif action == "wrap":
            parent[key] = [parent[key]]
        elif action == "delete":
            del parent[key]
        elif isinstance(parent, dict):
            parent[draw(_STRINGS)] = parent.pop(key)
        else:
            parent[key] = draw(_VALUES)
    return doc


def _dump(doc) -> str:
    # allow_nan: JSON files in the wild carry NaN and Infinity, which Python's json reads
    return json.dumps(doc, allow_nan=True)


@pytest.fixture(scope="module")
def baseset_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz-set")
    tiny_baseset(m=3, n=24, size=(24, 20)).save(folder)
    return folder


@pytest.fixture(scope="module")
def track_doc(tmp_path_factory):
    path = tmp_path_factory.mktemp("fuzz-track") / "t.track.json"
    bases = tiny_baseset(m=3, n=24, size=(24, 20))
    Track(bases.points[:, :4], [0, 1, 2, 3], 25.0, bases.size).save(path)
    return json.loads(path.read_text())


def _baseset_doc(folder):
    return json.loads((folder / "baseset.json").read_text())


@settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(data=st.data())
def test_fuzzed_baseset_json_loads_or_raises_a_lipgl_error(baseset_dir, data):
    doc = data.draw(_mutated(_baseset_doc(baseset_dir)))
    path = baseset_dir / "fuzzed.json"
    path.write_text(_dump(doc))
    try:
        BaseSet.load(path)
    except LipglError:
        pass


@settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(data=st.data())
def test_fuzzed_track_json_loads_or_raises_a_lipgl_error(tmp_path, track_doc, data):
    doc = data.draw(_mutated(track_doc))
    path = tmp_path / "fuzzed.track.json"
    path.write_text(_dump(doc))
    try:
        Track.load(path)
    except LipglError:
        pass
