"""Structure-aware fuzzing of baseset.json and *.track.json: load succeeds or raises a lipgl error.

Each example takes a valid file, replaces one to three places of its JSON tree
(a value, a list element, a key) by a hostile value — wrong type, deep nesting,
huge or tiny numbers, booleans, NaN, odd or long strings, NUL — and loads it.
Anything but success or a :class:`lipgl.LipglError` is a bug.

CI runs a few hundred examples; ``LIPGL_FUZZ_EXAMPLES=5000`` runs more.
"""

import json
import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_fuzz_readers import mutated_tree

from lipgl.errors import LipglError
from lipgl.model.baseset import BaseSet
from lipgl.model.track import Track
from lipgl.testing import tiny_baseset

EXAMPLES = int(os.environ.get("LIPGL_FUZZ_EXAMPLES", "300"))

# One mutator for every JSON reader's fuzz (hostile numbers, values, keys, wrapping).
_mutated = mutated_tree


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
