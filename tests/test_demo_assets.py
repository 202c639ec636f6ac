"""The embedded demo data (assets/demo) and the script that makes it.

The expensive check, re-running ``assets/make_demo.py`` (about 20 s), runs once per
session; everything else reads the committed files.

Image tolerance: other Pillow versions may anti-alias polygon edges and blur a
little differently, so a regenerated image may differ from the committed one in a
few edge pixels. We require a mean absolute difference below 0.25 grey levels and
at most 0.2 % of the values off by more than 2 levels; any real change of a
drawing (a mouth a pixel wider, another colour) breaks that by far.
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "assets" / "demo"
SCRIPT = ROOT / "assets" / "make_demo.py"
LABELS = ["A", "I", "U", "E", "O", "N"]


def load_script():
    spec = importlib.util.spec_from_file_location("make_demo", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules["make_demo"] = module  # dataclasses need the module registered
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def md():
    return load_script()


def read_json(path: Path) -> dict:
    return json.loads(path.read_text())


def image(path: Path) -> np.ndarray:
    with Image.open(path) as im:
        assert im.mode == "RGB", f"{path}: mode {im.mode}"
        return np.asarray(im)


def assert_json_close(a, b, where: str) -> None:
    """Same structure; numbers equal within 1e-6; everything else equal."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and sorted(a) == sorted(b), where
        for key in a:
            assert_json_close(a[key], b[key], f"{where}.{key}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), where
        if a and all(isinstance(v, (int, float)) for v in a):
            np.testing.assert_allclose(a, b, atol=1e-6, rtol=0, err_msg=where)
        else:
            for i, (x, y) in enumerate(zip(a, b, strict=True)):
                assert_json_close(x, y, f"{where}[{i}]")
    elif isinstance(a, (int, float)) and not isinstance(a, bool):
        assert b == pytest.approx(a, abs=1e-6), where
    else:
        assert a == b, where


def test_script_reproduces_the_committed_files(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    run = subprocess.run(
        [sys.executable, str(SCRIPT), str(out)], capture_output=True, text=True, timeout=300
    )
    assert run.returncode == 0, run.stderr
    made = sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())
    committed = sorted(
        p.relative_to(DEMO).as_posix()
        for p in DEMO.rglob("*")
        if p.is_file() and p.name != "README.md"
    )
    assert made == committed
    assert not [name for name in made if "partial" in name]  # no temporary leftovers
    for name in made:
        new, old = out / name, DEMO / name
        if name.endswith(".json"):
            assert_json_close(read_json(old), read_json(new), name)
        else:
            a, b = image(old).astype(int), image(new).astype(int)
            assert a.shape == b.shape, name
            diff = np.abs(a - b)
            assert diff.mean() < 0.25, f"{name}: mean abs diff {diff.mean():.3f}"
            assert (diff > 2).mean() < 0.002, f"{name}: {(diff > 2).mean():.4%} values off by > 2"


def test_demo_folder_is_small() -> None:
    total = sum(p.stat().st_size for p in DEMO.rglob("*") if p.is_file())
    assert total < 6_000_000, f"assets/demo holds {total / 1e6:.1f} MB"


@pytest.mark.parametrize(("face", "n"), [("face_a", 32), ("face_b", 52)])
def test_base_sets(face: str, n: int) -> None:
    data = read_json(DEMO / face / "baseset.json")
    assert data["format"] == "lipgl-baseset" and data["version"] == 1
    assert data["image_size"] == [512, 512]
    assert [b["label"] for b in data["bases"]] == LABELS
    assert len(data["point_names"]) == n == len(set(data["point_names"]))
    for base in data["bases"]:
        pts = np.asarray(base["points"])
        assert pts.shape == (n, 2), base["label"]
        assert (pts > 0).all() and (pts < 512).all(), base["label"]
        img = image(DEMO / face / base["image"])
        assert img.shape == (512, 512, 3)


@pytest.mark.parametrize(("face", "n"), [("face_a", 32), ("face_b", 52)])
def test_base_sets_load_with_lipgl(face: str, n: int) -> None:
    from lipgl.model.baseset import BaseSet

    bs = BaseSet.load(DEMO / face)
    assert (bs.m, bs.n, bs.width, bs.height) == (6, n, 512, 512)
    assert tuple(bs.labels) == tuple(LABELS)


def test_track_and_truth() -> None:
    from lipgl.model.track import Track

    track = Track.load(DEMO / "konnichiwa.track.json")
    raw = read_json(DEMO / "konnichiwa.track.json")
    assert raw["image_size"] == [512, 512]
    assert track.p == 10 and track.fps == 25.0
    assert 45 <= track.T <= 55  # about 2 s
    assert len(set(track.indices.tolist())) == 10 and track.indices.max() < 32
    truth = read_json(DEMO / "konnichiwa.truth.json")
    assert truth["format"] == "lipgl-shapes" and truth["version"] == 1 and truth["fps"] == 25
    shapes = np.asarray(truth["shapes"])
    assert shapes.shape == (track.T, 32, 2)
    assert len(truth["visemes"]) == track.T
    # The tracked points are the truth's, rounded to 1/100 px.
    np.testing.assert_allclose(track.points, shapes[:, track.indices], atol=0.005 + 1e-9)
    frames = sorted((DEMO / "konnichiwa_truth").glob("*.png"))
    assert [p.name for p in frames] == [f"{i:04d}.png" for i in range(track.T)]
    # Starts and ends with the closed mouth N; says O N I I A in between.
    visemes = truth["visemes"]
    assert visemes[0] == visemes[-1] == "N"
    order = [v for i, v in enumerate(visemes) if i == 0 or v != visemes[i - 1]]
    assert [v for v in order if v in "ONIA"] == ["N", "O", "N", "I", "A", "N"]
    # Motion is smooth: no point jumps more than a few pixels between frames, and
    # the speed changes gradually (eased in and out at every viseme).
    assert np.abs(np.diff(shapes, axis=0)).max() < 12.0
    assert np.abs(np.diff(shapes, n=2, axis=0)).max() < 6.0


def truth_shapes() -> np.ndarray:
    return np.asarray(read_json(DEMO / "konnichiwa.truth.json")["shapes"])


def test_shape_model_recovers_the_truth_from_ten_points() -> None:
    from lipgl.model.baseset import BaseSet
    from lipgl.model.shape import ShapeModel
    from lipgl.model.track import Track

    bs = BaseSet.load(DEMO / "face_a")
    track = Track.load(DEMO / "konnichiwa.track.json")
    truth = truth_shapes()
    model = ShapeModel.from_baseset(bs, k=5, method="joint")
    # Every truth shape lies in the model, so the unsmoothed fit is exact up to
    # the track's rounding to 1/100 px.
    exact = model.reconstruct(model.fit_track(track, smooth=0))
    rms = np.sqrt(((exact - truth) ** 2).sum(-1).mean())
    assert rms < 0.05, f"unsmoothed fit: RMS {rms:.3f} px"
    # The acceptance figure, with fit_track's default temporal smoothing.
    smooth = model.reconstruct(model.fit_track(track))
    rms = np.sqrt(((smooth - truth) ** 2).sum(-1).mean())
    assert rms < 1.5, f"RMS {rms:.3f} px over all 32 points"


def test_truth_shapes_are_affine_combinations_of_the_bases() -> None:
    # Plain least squares, independent of lipgl.model.shape: weights summing to one.
    bases = np.asarray([b["points"] for b in read_json(DEMO / "face_a/baseset.json")["bases"]])
    m = len(bases)
    design = np.vstack([bases.reshape(m, -1).T, 1e3 * np.ones((1, m))])
    for f, shape in enumerate(truth_shapes()):
        target = np.concatenate([shape.ravel(), [1e3]])
        w, *_ = np.linalg.lstsq(design, target, rcond=None)
        residual = np.abs(design @ w - target).max()
        assert residual < 1e-3, f"frame {f}: residual {residual:.4f} px"


def test_points_are_affine_in_the_mouth_parameters(md) -> None:
    rng = np.random.default_rng(3)
    for fn in (md.points_a, md.points_b):
        for _ in range(5):
            p, q = rng.normal(size=5) * [10, 3, 8, 0.5, 2], rng.normal(size=5) * [10, 3, 8, 0.5, 2]
            t = rng.uniform(-0.5, 1.5)
            np.testing.assert_allclose(fn(t * p + (1 - t) * q), t * fn(p) + (1 - t) * fn(q))


def test_committed_points_match_the_script(md) -> None:
    for face, fn, folder in (
        (md.FACE_A, md.points_a, "face_a"),
        (md.FACE_B, md.points_b, "face_b"),
    ):
        data = read_json(DEMO / folder / "baseset.json")
        for base in data["bases"]:
            np.testing.assert_allclose(base["points"], fn(face.visemes[base["label"]]), atol=1e-4)


def lip_like(pixel: np.ndarray, skin: np.ndarray) -> bool:
    """Reddish and clearly another colour than the face's skin: lips, not skin or teeth."""
    r, g, _ = (int(v) for v in pixel)
    return r > g + 40 and np.linalg.norm(pixel.astype(float) - skin) > 30


@pytest.mark.parametrize("face", ["face_a", "face_b"])
def test_drawn_mouth_follows_the_points(face: str) -> None:
    data = read_json(DEMO / face / "baseset.json")
    for base in data["bases"]:
        img = image(DEMO / face / base["image"])
        pts = np.asarray(base["points"])
        label = base["label"]

        def at(xy, img=img):
            return img[int(xy[1]), int(xy[0])]

        skin = at(pts[0] - [25, 0])  # the cheek beside the mouth corner

        # Middle of the upper and lower lip (between outer and inner contour): lip red.
        assert lip_like(at((pts[3] + pts[14]) / 2), skin), f"{face} {label}: upper lip"
        assert lip_like(at(pts[18] + 0.6 * (pts[9] - pts[18])), skin), f"{face} {label}: lower lip"
        # Well outside the outer contour, above the upper lip: skin, not lip.
        assert not lip_like(at(pts[3] - [0, 8]), skin), f"{face} {label}: above the lip"
        gap = pts[18, 1] - pts[14, 1]
        if label == "N":
            assert gap < 0.5  # closed: the inner contours meet
        if label in ("A", "O", "E"):
            # Open: between the inner lips lies the dark mouth or the teeth.
            centre = at((pts[14] + pts[18]) / 2).astype(int)
            assert not lip_like(centre, skin), f"{face} {label}: mouth centre is lip-coloured"
            assert gap > 10, f"{face} {label}: opening {gap:.1f} px"


@pytest.mark.parametrize("face", ["face_a", "face_b"])
def test_bases_differ_only_below_the_eyes(face: str) -> None:
    imgs = {label: image(DEMO / face / f"{label}.png").astype(int) for label in LABELS}
    for label in LABELS[:-1]:
        diff = np.abs(imgs[label] - imgs["N"])
        assert diff[:200].max() == 0, f"{face} {label}: the upper face moved"
        assert diff[300:].mean() > 1.0, f"{face} {label}: the mouth barely changed"
    # The vowels are clearly different mouths from one another, too.
    mouths = {k: v[320:460, 176:336] for k, v in imgs.items()}
    for i, a in enumerate(LABELS):
        for b in LABELS[i + 1 :]:
            assert np.abs(mouths[a] - mouths[b]).mean() > 2.0, f"{face}: {a} vs {b}"


def test_the_two_faces_are_different_people() -> None:
    a = image(DEMO / "face_a" / "N.png").astype(int)
    b = image(DEMO / "face_b" / "N.png").astype(int)
    assert np.abs(a - b).mean() > 20
    # Skin tones differ: compare the cheeks.
    cheek_a, cheek_b = a[280:300, 170:190].mean((0, 1)), b[280:300, 170:190].mean((0, 1))
    assert np.abs(cheek_a - cheek_b).sum() > 60


def test_truth_frames_match_the_truth_shapes(md) -> None:
    # The first frames are the closed mouth: identical to base N; the frame nearest
    # A's key is base A's drawing within the smooth in-between.
    frames = DEMO / "konnichiwa_truth"
    base_n = image(DEMO / "face_a" / "N.png").astype(int)
    assert np.abs(image(frames / "0000.png").astype(int) - base_n).max() == 0
    base_a = image(DEMO / "face_a" / "A.png").astype(int)
    key_a = next(f for f, _, v, p in md.KEYS if v == "A" and p == md.FACE_A.visemes["A"])
    assert np.abs(image(frames / f"{key_a:04d}.png").astype(int) - base_a).max() == 0
