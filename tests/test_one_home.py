"""One home for each decision (#22): read from the code, so a second home fails a test.

- The texture-weight rule and the Renderer's draw calls are reached from the
  synthesis loop only (``lipgl.synth``), save for the callers named with their reason.
- No synthesis default (``method``, ``power``, ``smooth``, ``k``) is written as a
  literal anywhere but ``lipgl/settings.py``.
- The signatures docs/architecture.md gives for the drivers and the Synthesizer are
  the code's.
- ``Synthesizer.frames(track)`` draws what ``lipgl render`` draws: the one decision of
  ``track_driver``.
"""

from __future__ import annotations

import ast
import inspect
import re
from pathlib import Path

import numpy as np
import pytest

from lipgl.drive.choose import track_driver, transfer_driver
from lipgl.drive.keyframe import KeyframeDriver
from lipgl.drive.mouth import MouthDriver
from lipgl.drive.track import TrackDriver
from lipgl.drive.transfer import TransferDriver
from lipgl.model.track import Track
from lipgl.settings import DEFAULTS, Settings
from lipgl.synth import Synthesizer, motion_steps
from lipgl.testing import LIP_INDICES, tiny_baseset

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "lipgl"

#: The texture-weight rule and the Renderer's draw calls.
LOOP_CALLS = {"texture_weights", "frame_weights", "blend_weights", "render", "render_region"}
#: Where they may be called, as "module:function" (the enclosing def, classes dotted).
LOOP_CALLERS = {
    "lipgl.synth:motion_steps",  # THE loop's weights
    "lipgl.synth:_RegionDraw.__call__",  # THE loop's draw, region="auto"
    "lipgl.model.blend:frame_weights",  # the rule itself: the paper's or a Blend's
    "lipgl.model.blend:blend_weights",
    "lipgl.gl.renderer:Renderer.render",  # the Renderer's own (render_region draws by it)
    "lipgl.gl.renderer:Renderer.render_region",
    # the dub draws the mouth region placed in each footage frame, with the shapes and
    # weights of motion_steps (the loop's non-drawing half)
    "lipgl.dub.run:_generate",
    # a baseline is another method than lipgl's, drawn on lipgl's shape and weights
    "lipgl.eval.baselines:nearest_warped",
}


def _module(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _calls(tree: ast.Module):
    """(enclosing "Class.function", called name, line) of every call in ``tree``."""
    out = []

    def visit(node, where):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                visit(child, [*where, child.name])
                continue
            if isinstance(child, ast.Call):
                f = child.func
                name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", None)
                out.append((".".join(where), name, child.lineno))
            visit(child, where)

    visit(tree, [])
    return out


def test_the_weights_and_the_draw_calls_have_one_loop():
    seen, strays = set(), []
    for path in sorted(PACKAGE.rglob("*.py")):
        module = _module(path)
        for where, name, line in _calls(ast.parse(path.read_text(encoding="utf-8"))):
            if name in LOOP_CALLS:
                caller = f"{module}:{where}"
                seen.add(caller)
                if caller not in LOOP_CALLERS:
                    strays.append(
                        f"{path.relative_to(ROOT)}:{line} {where or '<module>'} -> {name}"
                    )
    assert not strays, "a second loop weighs or draws frames:\n" + "\n".join(strays)
    assert LOOP_CALLERS <= seen, f"named callers that no longer call: {LOOP_CALLERS - seen}"
    # and the Synthesizer's own loop draws with the renderer it holds
    source = inspect.getsource(Synthesizer.render_steps)
    assert "renderer.render" in source and "motion_steps(" in source


def test_the_loop_finder_finds_a_second_loop():
    tree = ast.parse(
        "def f(m, c):\n    return m.texture_weights(c)\nclass A:\n    def g(s): s.r.render(1, 2)\n"
    )
    assert [(w, n) for w, n, _ in _calls(tree) if n in LOOP_CALLS] == [
        ("f", "texture_weights"),
        ("A.g", "render"),
    ]


#: Parameters whose defaults are the synthesis settings (``Settings``' fields). ``align``
#: is left out: in the model and TrackDriver it is another switch (the similarity fit of
#: a hand-marked track), not the stable-point alignment of ``Settings.align``.
SETTING_PARAMETERS = {"method", "power", "smooth", "k"}


def _literal_defaults(tree: ast.Module):
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            args = node.args
            positional = args.posonlyargs + args.args
            with_default = positional[len(positional) - len(args.defaults) :]
            pairs = list(zip(with_default, args.defaults, strict=True))
            kw = zip(args.kwonlyargs, args.kw_defaults, strict=True)
            pairs += [(a, d) for a, d in kw if d is not None]
            for arg, default in pairs:
                literal = isinstance(default, ast.Constant) and default.value is not None
                if arg.arg in SETTING_PARAMETERS and literal:
                    yield node.lineno, f"{node.name}({arg.arg}={default.value!r})"
        if isinstance(node, ast.Call):
            for kw in node.keywords:
                literal = isinstance(kw.value, ast.Constant) and kw.value.value is not None
                if kw.arg in SETTING_PARAMETERS and literal:
                    yield node.lineno, f"a call with {kw.arg}={kw.value.value!r}"


def test_no_synthesis_default_is_written_outside_settings():
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path == PACKAGE / "settings.py":
            continue
        for line, what in _literal_defaults(ast.parse(path.read_text(encoding="utf-8"))):
            found.append(f"{path.relative_to(ROOT)}:{line} {what}")
    assert not found, "write these as lipgl.settings' values:\n" + "\n".join(found)


def test_the_literal_finder_finds_literals():
    tree = ast.parse("def f(a, method='paper', k=None, *, power=1.0): g(smooth=0.5, k=n)")
    assert [w for _, w in _literal_defaults(tree)] == [
        "f(method='paper')",
        "f(power=1.0)",
        "a call with smooth=0.5",
    ]


#: The code block of docs/architecture.md's drivers section: name -> its callable.
DOCUMENTED = {
    "TrackDriver": TrackDriver,
    "MouthDriver": MouthDriver,
    "TransferDriver": TransferDriver,
    "KeyframeDriver": KeyframeDriver,
    "track_driver": track_driver,
    "transfer_driver": transfer_driver,
    "Synthesizer": Synthesizer,
    "motion_steps": motion_steps,
}


def _documented_signatures() -> dict[str, list[str]]:
    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    section = text[text.index("## Drivers (`lipgl/drive/`)") :]
    block = section[section.index("```python") : section.index("```\n", 10)]
    found = {}
    for line in block.splitlines():
        init = re.match(r"^\s+def __init__\(self, (.*)\)$", line)
        if init:
            found["Synthesizer"] = [p.strip() for p in init.group(1).split(",")]
            continue
        call = re.match(r"^(\w+)\((.*)\)$", line)
        if call and call.group(1) in DOCUMENTED:
            found[call.group(1)] = [p.strip() for p in call.group(2).split(",")]
    return found


def test_the_architecture_page_gives_the_codes_signatures():
    documented = _documented_signatures()
    assert set(documented) == set(DOCUMENTED)
    for name, params in documented.items():
        target = DOCUMENTED[name]
        real = inspect.signature(target.__init__ if inspect.isclass(target) else target)
        names = [p for p in real.parameters if p != "self"]
        assert params == names, f"docs/architecture.md gives {name}({', '.join(params)})"


# --------------------------------------------------------------------------- behaviour


@pytest.fixture(scope="module")
def face():
    return tiny_baseset(m=6, size=(64, 64), seed=0)


def test_frames_of_a_track_are_track_drivers_frames(face):
    """Synthesizer.frames(track) and lipgl render draw the same: track_driver decides."""
    shapes = 0.6 * face.points + 0.4 * face.points[::-1]
    track = Track.from_shapes(shapes, LIP_INDICES, fps=25.0)
    for settings in (DEFAULTS, Settings(method="paper", smooth=0.0, k=3)):
        _, drive, mode = track_driver(track, face, settings=settings)
        assert mode is None and isinstance(drive, TrackDriver)
        assert (drive.method, drive.smooth, drive.k) == (
            settings.method,
            settings.smooth,
            settings.k,
        )
        with Synthesizer(face, settings=settings) as synth:
            via_track = list(synth.frames(track))
            via_driver = list(synth.frames(drive))
        assert all(np.array_equal(a, b) for a, b in zip(via_track, via_driver, strict=True))


def test_the_synthesizer_takes_no_fit_options(face):
    params = set(inspect.signature(Synthesizer.__init__).parameters) - {"self"}
    assert params == {"baseset", "settings", "size", "backend", "region"}
    with pytest.raises(TypeError):
        Synthesizer(face, method="joint")  # the fit is the drivers' (Settings, TrackDriver)


def test_resampling_keeps_the_time_and_the_frames_at_their_times(face):
    from lipgl.drive.base import Motion, Resampled
    from lipgl.model.shape import ShapeModel

    model = ShapeModel.from_baseset(face, method="joint")
    motion = Motion(model, model.base_coeffs, 25.0)  # 6 frames: 0.24 s
    double = motion.resampled(50.0)
    assert (double.T, double.fps) == (12, 50.0)
    np.testing.assert_allclose(double.coeffs[::2], motion.coeffs)  # frame 2i is at i / 25 s
    np.testing.assert_allclose(double.coeffs[1], 0.5 * (motion.coeffs[0] + motion.coeffs[1]))
    np.testing.assert_allclose(double.coeffs[-1], motion.coeffs[-1])  # held past the last
    assert motion.resampled(12.5).T == 3 and motion.resampled(25.0) is motion
    assert Resampled(motion, 50.0).motion(face).T == 12


def test_render_fps_samples_the_motion_over_the_tracks_time(tmp_path):
    """--fps means what it means for speech: the same seconds, more or fewer frames."""
    import json

    from lipgl.cli.main import main
    from lipgl.demo import demo_dir
    from lipgl.video import probe

    data = json.loads((demo_dir() / "konnichiwa.track.json").read_text())
    data["frames"] = data["frames"][:6]  # 0.24 s at 25 fps
    (tmp_path / "t.track.json").write_text(json.dumps(data))
    for fps, frames in ((25, 6), (50, 12), (12.5, 3)):
        out = tmp_path / f"{fps}.mp4"
        argv = ["render", str(demo_dir() / "face_a"), str(tmp_path / "t.track.json"), "-q"]
        assert main([*argv, "-o", str(out), "--fps", str(fps), "--preset", "ultrafast"]) == 0
        info = probe(out)
        assert (info["frames"], info["fps"]) == (frames, fps)
