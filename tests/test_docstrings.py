"""The examples in lipgl's docstrings run and print what they say (doctest).

Every module of the package whose source holds a ``>>>`` example is run here, so a
new example is tested the day it is written, under the README's plain ``pytest``
(no ``--doctest-modules`` flag to remember). The examples draw with a real GL
context (llvmpipe here) and write real files into temporary folders, as a user's
would; none may be marked ``+SKIP``.
"""

from __future__ import annotations

import doctest
import importlib

import pytest
from test_architecture import _modules, _path

MODULES = [m for m in _modules() if ">>>" in _path(m).read_text(encoding="utf-8")]
#: modules whose examples are still marked +SKIP, with the reason: each is a debt
STILL_SKIPPED: dict[str, str] = {}


def test_the_examples_are_found():
    assert {"lipgl.geometry", "lipgl.synth", "lipgl.video.write"} <= set(MODULES)
    assert set(STILL_SKIPPED) <= set(MODULES), "STILL_SKIPPED names a module with no example"


@pytest.mark.parametrize("module", MODULES)
def test_docstring_examples_run(module):
    tests = doctest.DocTestFinder().find(importlib.import_module(module))
    examples = [(test.name, example) for test in tests for example in test.examples]
    assert examples, f"{module} holds '>>>' but doctest finds no example in it"
    skipped = [name for name, example in examples if example.options.get(doctest.SKIP)]
    if module in STILL_SKIPPED:
        assert skipped, f"{module}'s examples run now: take it out of STILL_SKIPPED"
    else:
        assert not skipped, f"examples marked +SKIP in {sorted(set(skipped))}: make them run"
    report: list[str] = []
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    for test in tests:
        runner.run(test, out=report.append)
    assert runner.failures == 0, "".join(report)
