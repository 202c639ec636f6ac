"""Smoke tests of the benchmark scripts: each runs in its tiny --quick mode.

No time is asserted (speed is measured by the scripts, not by tests); the tests
check that the scripts run as a user runs them (``python benchmarks/X.py``, a fresh
process), that their JSON has what the README and the report need, and that the
methods they compare draw the same picture.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
BENCH = ROOT / "benchmarks"

pytest.importorskip("cv2", reason="benchmarks need the bench extra: pip install '.[bench]'")
pytest.importorskip("skimage", reason="benchmarks need the bench extra: pip install '.[bench]'")

METHODS = {
    "lipgl",
    "floor_quad",
    "floor_numpy",
    "floor_cv2",
    "opencv_triangles",
    "opencv_triangles_tuned",
    "skimage_piecewise",
}
SUMMARY_KEYS = {"frames", "median_ms", "min_ms", "max_ms", "fps"}


def run_script(name: str, *args: str, cwd: Path = ROOT) -> str:
    proc = subprocess.run(
        [sys.executable, str(BENCH / name), *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=300,
    )
    assert proc.returncode == 0, f"{name} failed:\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout


@pytest.fixture(scope="module")
def results(tmp_path_factory) -> Path:
    """Run both scripts once in --quick mode; their JSON lands in one folder."""
    folder = tmp_path_factory.mktemp("results")
    # From another working directory: the scripts must not depend on the cwd.
    out = run_script("render.py", "--quick", "--json", str(folder / "render.json"), cwd=folder)
    assert "floor_quad" in out and "opencv_triangles" in out
    out = run_script("pipeline.py", "--quick", "--json", str(folder / "pipeline.json"), cwd=folder)
    assert "stream / serial" in out
    return folder


def test_render_json(results):
    data = json.loads((results / "render.json").read_text())
    assert data["benchmark"] == "render" and data["quick"] is True
    for key in ("cpu_model", "cpu_count", "GL_RENDERER", "GL_VERSION", "versions"):
        assert key in data["machine"], key
    assert data["machine"]["versions"]["numpy"] != "missing"
    (entry,) = data["sizes"]
    assert entry["size"] == [64, 64]
    assert set(entry["methods"]) == METHODS
    for name, summary in entry["methods"].items():
        assert set(summary) >= SUMMARY_KEYS, name
        assert summary["frames"] >= 1 and summary["median_ms"] > 0, name
    assert entry["methods"]["lipgl"]["frames"] == 2
    for key in (
        "lipgl_over_floor_quad",
        "opencv_over_lipgl",
        "opencv_tuned_over_lipgl",
        "skimage_over_lipgl",
    ):
        assert entry["ratios"][key] > 0, key


def test_render_methods_draw_the_same_picture(results):
    # The comparison is only fair if every method computes the same frame: the CPU
    # warps must match lipgl's output, and the GL floor must be the numpy sum.
    agreement = json.loads((results / "render.json").read_text())["sizes"][0]["agreement"]
    assert agreement["opencv_triangles_vs_lipgl_mean_abs"] < 1.0
    assert agreement["skimage_piecewise_vs_lipgl_mean_abs"] < 1.0
    assert agreement["floor_quad_vs_floor_numpy_max_abs"] <= 1
    assert agreement["floor_cv2_vs_floor_numpy_max_abs"] <= 1
    assert agreement["opencv_tuned_vs_opencv_max_abs"] <= 1


def test_pipeline_json(results):
    data = json.loads((results / "pipeline.json").read_text())
    assert data["benchmark"] == "pipeline" and data["quick"] is True
    rates = data["rates"]
    for key in ("render_fps", "encode_fps", "stream_fps", "serial_fps", "stream_long_fps"):
        assert rates[key] > 0, key
    serial = 1.0 / (1.0 / rates["render_fps"] + 1.0 / rates["encode_fps"])
    assert rates["serial_fps"] == pytest.approx(serial)
    assert rates["stream_over_serial"] == pytest.approx(rates["stream_fps"] / serial)
    mem = data["memory"]
    assert mem["stream_frames"] == 2 and mem["stream_long_frames"] == 6
    assert mem["stream_peak_rss_mb"] > 10 and mem["stream_long_peak_rss_mb"] > 10
    # Every configuration ran in its own process and wrote a complete video.
    for kind in ("encode", "stream", "stream_long"):
        for run in data["runs"][kind]:
            assert run["video_frames"] == run["frames"] and run["video_bytes"] > 0, kind


def test_report_rewrites_only_the_results_section(results, tmp_path):
    readme = tmp_path / "README.md"
    shutil.copy(BENCH / "README.md", readme)
    before = readme.read_text()
    run_script("report.py", "--readme", str(readme), "--results", str(results))
    after = readme.read_text()
    begin, end = "<!-- results: begin", "<!-- results: end -->"
    assert before.split(begin)[0] == after.split(begin)[0]
    assert before.split(end)[1] == after.split(end)[1]
    section = after.split(begin)[1].split(end)[0]
    render = json.loads((results / "render.json").read_text())
    lipgl_ms = render["sizes"][0]["methods"]["lipgl"]["median_ms"]
    assert "64x64" in section and "floor_quad" in section and "stream / serial" in section
    assert f"{lipgl_ms:.2f}" in section or f"{lipgl_ms:.1f}" in section
    # Running it again gives the same file (the section is replaced, not appended).
    run_script("report.py", "--readme", str(readme), "--results", str(results))
    assert readme.read_text() == after


def test_renderer_readback_without_gil_matches_moderngl():
    # The speed-up that lets write_video's encoder thread run while a frame is drawn
    # (ctypes glReadPixels, which releases the GIL) must return exactly the bytes of
    # moderngl's read_into, at even and odd sizes and at an output size of its own.
    import numpy as np

    sys.path.insert(0, str(BENCH))
    from synthetic import inverse_distance_weights, shape_sequence, synthetic_baseset

    from lipgl.gl.renderer import Renderer

    for size, out_size in (((64, 64), None), ((63, 37), None), ((64, 48), (45, 33))):
        bs = synthetic_baseset(size)
        shape = shape_sequence(np.asarray(bs.points), 5)[4]
        weights = inverse_distance_weights(shape, np.asarray(bs.points))
        with Renderer(bs, size=out_size) as r:
            # On Mesa's EGL (the test machine), the GIL-free path must be in use.
            assert r._readback is not None, "the GIL-free read-back failed its self-test"
            fast = r.render(shape, weights)
            saved, r._readback = r._readback, None
            slow = r.render(shape, weights)
            r._readback = saved
        assert fast.shape == slow.shape == ((out_size or size)[1], (out_size or size)[0], 3)
        assert np.array_equal(fast, slow), size


def test_batch_quick(tmp_path):
    # One process per clip against lipgl batch, local only (Ray's start-up would
    # be most of the test's time; tests/test_batch.py covers the Ray engine).
    out = run_script("batch.py", "--quick", "--no-ray", "--json", str(tmp_path / "b.json"))
    assert "one `lipgl render` process per clip" in out
    data = json.loads((tmp_path / "b.json").read_text())
    assert data["benchmark"] == "batch" and data["quick"] is True
    settings = data["settings"]
    assert {"per_process", "batch_jobs1", "batch_jobs2", "pinned_jobs1", "pinned_jobs2"} <= set(
        settings
    )
    for name, s in settings.items():
        assert s["clips"] == data["config"]["clips"] and s["rate"] > 0, name
    assert settings["pinned_jobs2"]["threads"] == 1 and settings["batch_jobs1"]["workers"] == 1
    assert data["targets"]["clips_10000_hours"] > 0
