"""A Renderer belongs to the thread that made it; one dropped without close() frees itself."""

import gc
import threading

import numpy as np
import pytest

from lipgl.errors import RenderError, VideoError
from lipgl.gl.renderer import Renderer
from lipgl.testing import tiny_baseset
from lipgl.video import write_video


@pytest.fixture(scope="module")
def bases():
    return tiny_baseset()


def _in_thread(fn):
    """Run ``fn`` in a new thread; return what it returned or raised."""
    box = {}

    def run():
        try:
            box["value"] = fn()
        except BaseException as exc:  # handed back to the test
            box["error"] = exc

    worker = threading.Thread(target=run, name="worker")
    worker.start()
    worker.join()
    return box


def test_renderer_used_from_another_thread_is_refused(bases):
    weights = np.eye(bases.m)[0]
    with Renderer(bases) as renderer:
        box = _in_thread(lambda: renderer.render(bases.points[0], weights))
        assert isinstance(box.get("error"), RenderError)
        message = str(box["error"])
        assert "'MainThread'" in message and "'worker'" in message
        # the owner still renders correctly afterwards
        frame = renderer.render(bases.points[0], weights)
        assert np.abs(frame.astype(int) - bases.images[0].astype(int)).max() <= 1


def test_renderer_made_and_used_in_a_worker_thread_works(bases):
    weights = np.eye(bases.m)[1]
    with Renderer(bases) as renderer:
        expected = renderer.render(bases.points[1], weights)

    def own():
        with Renderer(bases) as mine:
            return mine.render(bases.points[1], weights)

    box = _in_thread(own)
    assert "error" not in box
    assert np.array_equal(box["value"], expected)


def test_close_from_another_thread_is_allowed(bases):
    renderer = Renderer(bases)
    box = _in_thread(renderer.close)
    assert "error" not in box and renderer.closed


def test_close_from_another_thread_mid_render_ends_in_closed(bases):
    # Before, the GL objects were freed under a draw in progress, and the owner got
    # "the GL draw failed: AttributeError: 'InvalidObject' ...". Now close() waits for
    # the frame; every frame is whole or refused as closed.
    weights = np.eye(bases.m)[0]
    for attempt in range(20):
        renderer = Renderer(bases, size=(640, 480))
        expected = renderer.render(bases.points[0], weights)
        closer = threading.Timer(0.002 * (attempt % 5), renderer.close)
        closer.start()
        with pytest.raises(RenderError) as info:
            for _ in range(10_000):
                frame = renderer.render(bases.points[0], weights)
                assert np.array_equal(frame, expected)
        closer.join()
        assert str(info.value) == (
            "this Renderer is closed; create a new one to render more frames"
        )


def test_write_video_fed_from_a_foreign_thread_fails_loudly(bases, tmp_path):
    # Frames rendered by a Renderer of the main thread, taken in a worker: the
    # video must not be written from garbage, and the error must say why.
    out = tmp_path / "x.mp4"
    weights = np.eye(bases.m)[0]
    with Renderer(bases) as renderer:
        frames = (renderer.render(bases.points[0], weights) for _ in range(3))
        box = _in_thread(lambda: write_video(out, frames, fps=25))
    assert isinstance(box.get("error"), RenderError | VideoError)
    assert "thread" in str(box["error"])
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def _rss_mib() -> float:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS in /proc/self/status")


def test_unclosed_renderers_free_their_memory(bases):
    for _ in range(10):  # warm up the driver's own caches
        Renderer(bases)
    gc.collect()
    before = _rss_mib()
    for _ in range(200):
        Renderer(bases)  # dropped at once, never closed
    gc.collect()
    grown = _rss_mib() - before
    assert grown < 50, f"200 un-closed Renderers kept {grown:.1f} MiB"
