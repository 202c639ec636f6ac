"""The GIL-free read-back (ctypes glReadPixels): found through libGL or through
eglGetProcAddress, checked against moderngl's read, and refused when it differs."""

from __future__ import annotations

import numpy as np
import pytest

from lipgl.gl import readback
from lipgl.gl.readback import GilFreeReadback
from lipgl.gl.renderer import Renderer
from lipgl.testing import tiny_baseset


@pytest.fixture
def fresh_lookup(monkeypatch):
    """Forget the functions found so far (the lookup runs once per process)."""
    monkeypatch.setattr(readback, "_gl_read_functions", None)


def _frames_both_ways(size, out_size=None):
    bs = tiny_baseset(4, size)
    shape = bs.points[1] * 0.5 + bs.points[2] * 0.5
    weights = np.array([0.1, 0.4, 0.3, 0.2])
    with Renderer(bs, size=out_size) as r:
        assert r._readback is not None, "the GIL-free read-back failed its self-test"
        fast = r.render(shape, weights)
        saved, r._readback = r._readback, None
        slow = r.render(shape, weights)
        r._readback = saved
    return fast, slow


@pytest.mark.parametrize("through", ["libGL", "eglGetProcAddress"])
def test_both_lookups_find_functions_that_read_what_moderngl_reads(
    through, fresh_lookup, monkeypatch
):
    # Each lookup alone: the other hidden, so a broken one cannot pass as the other.
    if through == "eglGetProcAddress":  # a machine with no libGL, only libEGL
        monkeypatch.setattr(readback, "find_library", lambda name: None)
    else:
        monkeypatch.setattr(readback, "egl_library", lambda: None)
    funcs = readback._gl_read_functions_or_none()
    assert funcs is not None and len(funcs) == 2 and all(callable(f) for f in funcs)
    assert readback._gl_read_functions_or_none() is funcs  # looked up once
    for size, out_size in (((64, 64), None), ((63, 37), None), ((64, 48), (45, 33))):
        fast, slow = _frames_both_ways(size, out_size)
        want = out_size or size
        assert fast.shape == slow.shape == (want[1], want[0], 3)
        assert np.array_equal(fast, slow), (through, size)


def test_no_library_means_moderngl_reads(fresh_lookup, monkeypatch):
    monkeypatch.setattr(readback, "find_library", lambda name: None)
    monkeypatch.setattr(readback, "egl_library", lambda: None)
    assert readback._gl_read_functions_or_none() is None
    assert readback._gl_read_functions is False  # remembered: not looked up again
    with Renderer(tiny_baseset(3, (32, 32))) as r:
        assert r._readback is None


def test_a_reader_that_reads_other_bytes_is_not_used(monkeypatch):
    def store(name, value):
        pass

    def read_nothing(x, y, w, h, fmt, kind, address):
        pass  # leaves the buffer as it was: zeros, not the test frame

    monkeypatch.setattr(readback, "_gl_read_functions_or_none", lambda: (store, read_nothing))
    with Renderer(tiny_baseset(3, (32, 32))) as r:
        assert r._readback is None
        assert GilFreeReadback.create(r.fbo, r.size) is None
