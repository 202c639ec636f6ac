"""The GIL-free read-back (ctypes glReadPixels): found through libGL or through
eglGetProcAddress, checked against moderngl's read, and refused when it differs."""

from __future__ import annotations

import numpy as np
import pytest

from lipgl.gl import readback
from lipgl.gl.context import current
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
        with current(r.ctx, r.backend):  # leave GL_PACK_ALIGNMENT at 4: the fast read
            r.fbo.read(components=3, alignment=4)  # must set its own (odd widths)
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


def _distorted(transform):
    """The real (glPixelStorei, glReadPixels), the read's bytes then changed by ``transform``."""
    import ctypes

    store, read = readback._gl_read_functions_or_none()

    def bad_read(x, y, w, h, fmt, kind, address):
        read(x, y, w, h, fmt, kind, address)
        buffer = (ctypes.c_ubyte * (w * h * 3)).from_address(address)
        frame = np.ctypeslib.as_array(buffer).reshape(h, w, 3)
        frame[...] = transform(frame.copy())

    return store, bad_read


@pytest.mark.parametrize(
    "transform",
    [
        lambda f: f[::-1],  # rows bottom-up (GL's origin)
        lambda f: f[:, :, ::-1],  # BGR
        lambda f: np.roll(f, 1, axis=1),  # one column off
        lambda f: np.roll(f, 1, axis=0),  # one row off
        lambda f: f[:, ::-1],  # mirrored
    ],
)
def test_the_self_test_refuses_a_reader_with_the_wrong_origin_stride_or_channels(
    transform, monkeypatch
):
    funcs = _distorted(transform)
    monkeypatch.setattr(readback, "_gl_read_functions_or_none", lambda: funcs)
    for size in ((32, 32), (63, 37)):
        with Renderer(tiny_baseset(3, size)) as r:
            assert r._readback is None, size


def test_the_fast_read_sets_its_own_pack_alignment():
    """moderngl's last read may have left GL_PACK_ALIGNMENT at 4: rows of an odd width
    (63 x 3 bytes) must still come back unpadded."""
    bs = tiny_baseset(3, (63, 37))
    weights = np.array([0.2, 0.5, 0.3])
    with Renderer(bs) as r:
        assert r._readback is not None
        slow_reader, r._readback = r._readback, None
        want = r.render(bs.points[1], weights)
        r._readback = slow_reader
        with current(r.ctx, r.backend):
            r.fbo.read(components=3, alignment=4)  # leaves the pack alignment at 4
        assert np.array_equal(r.render(bs.points[1], weights), want)


def test_a_library_that_fails_to_load_means_moderngl_reads(fresh_lookup, monkeypatch):
    def refuse(name, *args, **kwargs):
        raise OSError(f"{name}: cannot open shared object file")

    monkeypatch.setattr(readback.ctypes, "CDLL", refuse)
    assert readback._gl_read_functions_or_none() is None
    assert readback._gl_read_functions is False  # remembered
