"""Base-frame selection, alignment helpers and the evaluation on constructed data."""

import json
import math
import os
import resource
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from lipgl.cli.parse import parse_at, parse_points
from lipgl.errors import InputError
from lipgl.eval import baselines
from lipgl.eval.baselines import cross_dissolve, nearest_base, nearest_unwarped, nearest_warped
from lipgl.eval.report import format_table, to_json, write_json, write_sheet
from lipgl.eval.run import EvalResult, evaluate, methods
from lipgl.geometry import Similarity, warp_image
from lipgl.gl.renderer import Renderer
from lipgl.model.baseset import BaseSet
from lipgl.model.scheme import lip_motion, retarget_mouth
from lipgl.realface import landmarks as lm
from lipgl.realface.bases import (
    select_base_frames,
    select_bases,
    select_open_eyed,
)
from lipgl.settings import Settings
from lipgl.video import write_video


def _latent_clip(rng, n_frames=60):
    """Latent (opening a, widening b) per frame; frames 10, 20, 30, 40 are the extremes."""
    a = rng.uniform(0.2, 0.8, n_frames)
    b = rng.uniform(-0.5, 0.5, n_frames)
    a[10], b[10] = 0.0, 0.0  # the most closed mouth
    a[20], b[20] = 1.5, 0.0  # widest open
    a[30], b[30] = 0.5, 1.5  # widest
    a[40], b[40] = 0.5, -1.5  # narrowest
    return a, b


def test_select_picks_the_extremes_generic_points():
    rng = np.random.default_rng(0)
    a, b = _latent_clip(rng)
    angle = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    mean = np.stack([50 + 20 * np.cos(angle), 80 + 8 * np.sin(angle)], axis=1)
    p1 = np.stack([np.zeros(8), np.sign(np.sin(angle))], axis=1)  # opening: y away from centre
    p2 = np.stack([np.cos(angle), np.zeros(8)], axis=1)  # widening: x away from centre
    p1 *= 10 / np.linalg.norm(p1)
    p2 *= 10 / np.linalg.norm(p2)
    points = mean + a[:, None, None] * p1 + b[:, None, None] * p2
    points += rng.normal(0, 0.05, points.shape)
    chosen = select_base_frames(points, m=4)
    assert chosen[0] == 10  # seeded with the closed mouth
    assert sorted(chosen.tolist()) == [10, 20, 30, 40]
    # excluded frames are never picked
    chosen = select_base_frames(points, m=4, exclude=[30])
    assert 30 not in chosen.tolist() and chosen[0] == 10


def test_select_open_eyed_leaves_out_the_blinks():
    rng = np.random.default_rng(0)
    a, b = _latent_clip(rng)
    angle = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    mean = np.stack([50 + 20 * np.cos(angle), 80 + 8 * np.sin(angle)], axis=1)
    p1 = np.stack([np.zeros(8), np.sign(np.sin(angle))], axis=1) * 10 / np.sqrt(8)
    p2 = np.stack([np.cos(angle), np.zeros(8)], axis=1) * 10 / 2.0
    points = mean + a[:, None, None] * p1 + b[:, None, None] * p2
    openness = {i: 0.35 for i in range(len(points))}
    openness[20] = 0.06  # an extreme frame caught mid-blink
    openness[21] = None  # no face found by the eye measure: taken as open
    asked = []

    def measure(frames):
        asked.append(list(frames))
        return {f: openness[f] for f in frames}

    plain = select_base_frames(points, m=4)
    assert 20 in plain.tolist()
    chosen = select_open_eyed(points, 4, [], measure)
    assert 20 not in chosen.tolist() and len(set(chosen.tolist())) == 4
    assert len(asked[0]) == 25 and all(len(q) <= 4 for q in asked[1:])  # sample, then picks
    # with no open-eyed frames to spare, the blink stays rather than failing
    few = points[[10, 20, 30, 40]]
    kept = select_open_eyed(few, 4, [], lambda fr: {f: 0.06 if f == 1 else 0.35 for f in fr})
    assert sorted(kept.tolist()) == [0, 1, 2, 3]


def _scheme_mean():
    rng = np.random.default_rng(1)
    pts = rng.uniform(80, 220, (lm.SCHEME.n, 2))
    # put the lips around (150, 200) and the eyes/nose well above them
    for i, name in enumerate(lm.SCHEME.names):
        if i in lm.MOUTH:
            dx = -20 if "right" in name else 20 if "left" in name else rng.uniform(-15, 15)
            dy = -6 if "upper" in name else 6 if "lower" in name else 0
            pts[i] = [150 + dx, 200 + dy]
    for i in lm.STABLE:
        pts[i, 1] = rng.uniform(100, 150)
    return pts


def test_select_picks_the_extremes_under_head_motion():
    rng = np.random.default_rng(2)
    a, b = _latent_clip(rng)
    mean = _scheme_mean()
    p1 = np.zeros_like(mean)
    p2 = np.zeros_like(mean)
    for i, name in enumerate(lm.SCHEME.names):
        if i in lm.MOUTH:
            p1[i, 1] = -1 if "upper" in name else 1 if "lower" in name else 0
            p2[i, 0] = -1 if "right" in name else 1 if "left" in name else 0
    p1 *= 10 / np.linalg.norm(p1)
    p2 *= 10 / np.linalg.norm(p2)
    shapes = mean + a[:, None, None] * p1 + b[:, None, None] * p2
    # head motion far larger than the lip motion: rotation up to 8 deg, 10 % scale, 30 px shifts
    moved = np.empty_like(shapes)
    for t in range(len(shapes)):
        th = np.deg2rad(rng.uniform(-8, 8))
        s = rng.uniform(0.9, 1.1)
        rot = s * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
        moved[t] = shapes[t] @ rot.T + rng.uniform(-30, 30, 2)
    chosen = select_base_frames(moved, m=4)
    assert chosen[0] == 10
    assert sorted(chosen.tolist()) == [10, 20, 30, 40]


def test_select_base_frames_errors():
    pts = np.zeros((5, 4, 2))
    with pytest.raises(InputError, match="cannot pick 6 base frames from 5"):
        select_base_frames(pts, m=6)
    with pytest.raises(InputError, match=r"\(T, n, 2\)"):
        select_base_frames(np.zeros((5, 4)), m=2)


def test_parse_at():
    assert parse_at("A=1.04s, I=2.0s,N=3") == {"A": 1.04, "I": 2.0, "N": 3.0}
    with pytest.raises(InputError, match="LABEL=SECONDS"):
        parse_at("A:1.0")
    with pytest.raises(InputError, match="twice"):
        parse_at("A=1s,A=2s")


def test_parse_points():
    assert parse_points("MOUTH") == lm.MOUTH
    assert parse_points("outer_lip, 40,40") == (*lm.OUTER_LIP, 40)
    with pytest.raises(InputError, match="groups"):
        parse_points("LIPS")
    with pytest.raises(InputError, match="0..47"):
        parse_points("48")


def test_similarity_from_points_recovers_a_known_transform():
    rng = np.random.default_rng(3)
    src = rng.uniform(0, 100, (7, 2))
    th, s, t = 0.3, 1.2, np.array([5.0, -7.0])
    rot = s * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    dst = src @ rot.T + t
    sim = Similarity.from_points(src, dst)
    np.testing.assert_allclose(sim.matrix[:, :2], rot, atol=1e-12)
    np.testing.assert_allclose(sim.matrix[:, 2], t, atol=1e-10)
    np.testing.assert_allclose(sim(src), dst, atol=1e-10)


def test_warp_image_moves_content_with_the_points():
    img = np.zeros((40, 60, 3), np.uint8)
    img[10:14, 20:24] = 255  # a 4x4 square whose centre is at (22, 12) in lipgl pixels
    shift = Similarity(translation=(7.0, 3.0))
    out = warp_image(img, shift, (60, 40))
    ys, xs = np.nonzero(out[..., 0] > 127)
    assert (xs.mean() + 0.5, ys.mean() + 0.5) == pytest.approx((29.0, 15.0))
    # identity is exact
    assert np.array_equal(warp_image(img, Similarity.identity(), (60, 40)), img)
    # a scale about the origin maps the square's centre to twice its coordinates
    out = warp_image(img, Similarity(scale=2.0), (60, 40))
    ys, xs = np.nonzero(out[..., 0] > 127)
    assert (xs.mean() + 0.5, ys.mean() + 0.5) == pytest.approx((44.0, 24.0), abs=0.3)


# --- baselines and the evaluation, on a small synthetic base set --------------------------


def _synthetic_baseset():
    """Three 64x48 bases with the scheme's 48 points; base j is tinted j."""

    rng = np.random.default_rng(7)
    mean = np.column_stack([rng.uniform(8, 56, lm.SCHEME.n), rng.uniform(8, 40, lm.SCHEME.n)])
    points = np.stack([mean + rng.normal(0, 1.0, mean.shape) for _ in range(3)])
    images = np.stack([np.full((48, 64, 3), 60 * (j + 1), np.uint8) for j in range(3)])
    return BaseSet(images=images, points=points, labels=("A", "B", "C"))


def test_baselines_on_constructed_bases():
    bases = _synthetic_baseset()
    weights = np.array([0.2, 0.5, 0.3])
    assert nearest_base(weights) == 1
    assert np.array_equal(nearest_unwarped(bases, weights), bases.images[1])
    # flat images 60, 120, 180 blended 0.2/0.5/0.3 -> 12 + 60 + 54 = 126
    assert np.all(cross_dissolve(bases, weights) == 126)
    with pytest.raises(InputError, match="3 finite"):
        cross_dissolve(bases, np.array([0.5, 0.5]))


def test_nearest_warped_is_one_hot_render():
    bases = _synthetic_baseset()
    with Renderer(bases) as renderer:
        out = nearest_warped(renderer, bases.points[2], np.array([0.1, 0.2, 0.7]))
    # base C's own points with its own (flat) texture: the image comes back within a grey level
    assert np.abs(out.astype(int) - bases.images[2]).max() <= 1


def _fake_result():
    scores = {
        name: {
            "mouth_px": 1.0 + i,
            "mouth_iod": 0.01 * (1 + i),
            "face_px": 2.0,
            "face_iod": 0.02,
            "psnr_mouth": 30.0 - i,
            "psnr_frame": float("inf"),
            "ssim_mouth": 0.9,
            "ssim_frame": 0.95,
            "no_face": 0,
        }
        for i, name in enumerate(methods())
    }
    img = np.zeros((48, 64, 3), np.uint8)
    return EvalResult(
        video="clip.mp4",
        frames=(0, 1),
        skipped={"excluded": (2,), "no_face": ()},
        scores=scores,
        fitted={"mouth_px": 0.5, "mouth_iod": 0.005, "face_px": 1.0, "face_iod": 0.01},
        per_frame={name: {"mouth_px": [1.0, float("nan")]} for name in methods()},
        opening={"real": [1.0, 2.0]},
        settings={"k": None},
        sheet=((0, {name: img for name in ("real", *methods())}),),
    )


def test_table_json_and_sheet(tmp_path):
    result = _fake_result()
    table = format_table(result)
    for name in methods():
        assert name in table
    assert "lipgl fitted shape" in table and "30.00" in table
    assert "lipgl: no face re-detected on output frames 1" in table  # the NaN frame is named
    assert format_table(result, markdown=True).startswith("| method |")
    data = to_json(result)
    assert data["scores"]["lipgl"]["psnr_frame"] == "inf"
    assert data["per_frame"]["lipgl"]["mouth_px"] == [1.0, None]  # NaN -> null, valid JSON
    path = write_json(result, tmp_path / "out.json")
    assert json.loads(path.read_text())["video"] == "clip.mp4"
    sheet = write_sheet(result, tmp_path / "sheet.png", cell_height=40)
    with Image.open(sheet) as im:
        assert im.size[1] == 16 + 40  # title strip + one row
    assert [p.name for p in tmp_path.iterdir()] and not list(tmp_path.glob("*partial*"))


def test_eval_on_a_full_disk_writes_both_reports_or_neither(
    tmp_path, monkeypatch, file_size_limit, capsys
):
    # Before, the JSON was renamed into place and then the sheet failed: one output
    # of two, and a message naming a hidden temporary file.
    from dataclasses import replace

    from lipgl.cli import eval as cli_eval
    from lipgl.cli import main
    from lipgl.demo import demo_dir

    noise = np.random.default_rng(0).integers(0, 256, (48, 64, 3), dtype=np.uint8)
    fake = _fake_result()
    result = replace(fake, sheet=((0, dict.fromkeys(fake.sheet[0][1], noise)),))
    monkeypatch.setattr(cli_eval, "evaluate", lambda *args, **kwargs: result)
    video = tmp_path / "clip.mp4"
    video.write_bytes(b"not read: evaluate is a stand-in")

    def run(folder):
        folder.mkdir()
        argv = ["eval", str(demo_dir() / "face_a"), str(video), "--quiet"]
        return main([*argv, "--json", str(folder / "e.json"), "--sheet", str(folder / "s.png")])

    assert run(tmp_path / "free") == 0
    json_size = (tmp_path / "free" / "e.json").stat().st_size
    assert (tmp_path / "free" / "s.png").stat().st_size > json_size  # the sheet fills it
    capsys.readouterr()
    file_size_limit(json_size + 1)
    code = run(tmp_path / "full")
    file_size_limit(resource.RLIM_INFINITY)
    assert code == 1
    full = tmp_path / "full"
    assert capsys.readouterr().err.splitlines()[-1] == (
        f"lipgl eval: error: cannot write {str(full / 's.png')!r}: File too large"
    )
    assert list(full.iterdir()) == []


def test_retarget_mouth_moves_the_target_lips_like_the_driver():
    target = _scheme_mean()
    driver = np.stack([_scheme_mean(), _scheme_mean()])
    up = lm.SCHEME.index("lip_inner_lower_mid")
    driver[1, up, 1] += 4.0  # the driver opens its mouth by 4 px in frame 1
    out = retarget_mouth(driver, target, target)
    mouth = list(lm.MOUTH)
    np.testing.assert_allclose(out[0], target[mouth], atol=1e-9)
    moved = out[1] - target[mouth]
    assert moved[mouth.index(up), 1] == pytest.approx(4.0, abs=1e-6)


def _data_dir():
    env = os.environ.get("LIPGL_DATA")
    return Path(env) if env else Path(__file__).resolve().parents[1].parent / "shared" / "data"


@pytest.mark.realdata
def test_evaluate_end_to_end_on_grid(tmp_path):
    """s2's bases, driven by s2's other clip (first 20 frames): lipgl beats the unwarped nearest."""
    pytest.importorskip("mediapipe", reason="pip install 'lipgl[track]'")
    data = _data_dir()
    if not (data / "grid" / "pwij3p.mpg").is_file():
        pytest.skip(f"shared clips not found at {data} (set LIPGL_DATA)")

    selection = select_bases(data / "grid" / "id2_vcd_swwp2s.mpg", m=6)
    assert len(set(selection.frames.tolist())) == 6
    assert selection.baseset.n == lm.SCHEME.n and selection.baseset.labels[0] == "B0"
    np.testing.assert_allclose(selection.baseset.points, selection.track.points[selection.frames])
    result = evaluate(
        selection.baseset,
        data / "grid" / "pwij3p.mpg",
        max_frames=20,
        settings=Settings(method="joint", power=4.0),
        sheet_frames=2,
    )
    assert result.frames == tuple(range(20))
    for name in methods():
        s = result.scores[name]
        assert s["no_face"] == 0
        assert 0 < s["mouth_px"] < 10 and 0 < s["mouth_iod"] < 0.2
        assert 15 < s["psnr_mouth"] < 60 and 0 < s["ssim_mouth"] <= 1
    lipgl, nearest = result.scores["lipgl"], result.scores["nearest"]
    assert lipgl["mouth_px"] < nearest["mouth_px"]
    assert lipgl["psnr_mouth"] > nearest["psnr_mouth"]
    assert result.fitted["mouth_px"] < 3
    assert len(result.sheet) == 2 and "lipgl" in format_table(result)
    assert len(to_json(result)["per_frame"]["lipgl"]["psnr_mouth"]) == 20


def test_evaluate_reports_driver_frames_without_a_face(tmp_path, monkeypatch):
    """A synthetic clip with a black frame (no face): evaluated, and the frame reported."""
    bases = _synthetic_baseset()
    mean = bases.points.mean(axis=0)
    frames = [bases.images[1].copy() for _ in range(5)]
    frames[2][:] = 0  # no face here
    clip = write_video(tmp_path / "clip.mp4", frames, fps=25)

    def fake_detect(image):  # a "face" at the mean shape wherever the frame is not black
        return None if image.max() < 30 else mean.copy()

    monkeypatch.setattr(lm, "_face_mesh", lambda: None)
    monkeypatch.setattr(lm, "detect_landmarks", fake_detect)
    result = evaluate(bases, clip, settings=Settings(align=False), exclude_frames=[4])
    assert result.skipped == {"excluded": (4,), "base_frames": (), "no_face": (2,)}
    assert result.frames == (0, 1, 3)
    for name in methods():
        assert result.scores[name]["mouth_px"] == 0.0  # the fake tracker sees the same face
    assert len(result.per_frame["lipgl"]["psnr_mouth"]) == 3
    # flat base images, flat clip: every method's image error is finite (no frame compared
    # against a missing one)
    assert all(math.isfinite(result.scores[name]["psnr_frame"]) for name in methods())
    assert "no face found in driver frames 2" in format_table(result)


def test_a_registered_baseline_is_evaluated_tabulated_and_drawn(tmp_path, monkeypatch):
    """One register_baseline call: the toy baseline is in the table, the JSON and the sheet."""
    bases = _synthetic_baseset()
    mean = bases.points.mean(axis=0)
    clip = write_video(tmp_path / "clip.mp4", [bases.images[j] for j in (0, 1, 2)], fps=25)
    monkeypatch.setattr(lm, "_face_mesh", lambda: None)
    monkeypatch.setattr(lm, "detect_landmarks", lambda image: mean.copy())

    def run(tag):
        result = evaluate(bases, clip, settings=Settings(align=False), sheet_frames=2)
        with Image.open(write_sheet(result, tmp_path / f"{tag}.png", cell_height=40)) as im:
            return result, im.size

    plain, plain_size = run("plain")
    assert "toy" not in plain.scores
    # the registry is copied so that the toy is gone after the test
    monkeypatch.setattr(baselines, "BASELINES", dict(baselines.BASELINES))
    seen = []

    def toy(inputs):  # the first base as it is, whatever the frame
        seen.append(inputs)
        return inputs.baseset.images[0].copy()

    assert baselines.register_baseline("toy", toy) is toy
    with pytest.raises(InputError, match="exists"):
        baselines.register_baseline("toy", toy)
    with pytest.raises(InputError, match="lipgl"):
        baselines.register_baseline("lipgl", toy)
    assert methods()[-1] == "toy"

    result, size = run("toy")
    assert result.methods == (*plain.methods, "toy")
    assert len(seen) == 3 and seen[0].shape.shape == (lm.SCHEME.n, 2)
    assert seen[0].weights.shape == (bases.m,) and seen[0].renderer is not None
    toy_row = [line for line in format_table(result).splitlines() if line.startswith("toy ")]
    assert len(toy_row) == 1
    data = to_json(result)
    assert data["methods"][-1] == "toy" and "toy" in data["scores"] and "toy" in data["opening"]
    assert len(data["per_frame"]["toy"]["psnr_mouth"]) == 3
    # base A against a clip of bases A, B, C: closest on frame 0
    toy_psnr = result.per_frame["toy"]["psnr_frame"]
    assert toy_psnr[0] > toy_psnr[1] > toy_psnr[2]
    assert all(images["toy"].shape == (48, 64, 3) for _, images in result.sheet)
    # the sheet has one more column, of the same width as the others
    cell_w = (plain_size[0] - 70) // (1 + len(plain.methods))
    assert size == (plain_size[0] + cell_w, plain_size[1])
    # the others' numbers do not move
    for name in plain.methods:
        assert result.scores[name] == plain.scores[name]


def test_evaluate_draws_the_tracked_brows_for_every_method(tmp_path, monkeypatch):
    """A clip whose brows rise in frame 2: drawn there (render's MouthDriver), or the fit's."""
    bases = _synthetic_baseset()
    mean = bases.points.mean(axis=0)
    lifted = mean.copy()
    lifted[list(lm.BROWS), 1] -= 3.0
    frames = [bases.images[1].copy() for _ in range(4)]
    frames[2] = frames[2] + 40  # the frame the fake tracker sees with lifted brows
    clip = write_video(tmp_path / "clip.mp4", frames, fps=25)
    monkeypatch.setattr(lm, "_face_mesh", lambda: None)
    monkeypatch.setattr(
        lm, "detect_landmarks", lambda image: (lifted if image.mean() > 140 else mean).copy()
    )
    monkeypatch.setattr(baselines, "BASELINES", dict(baselines.BASELINES))
    seen = []

    def probe(inputs):  # what every baseline is drawn on: the shape lipgl draws
        seen.append(inputs.shape.copy())
        return inputs.renderer.render(inputs.shape, inputs.weights)

    baselines.register_baseline("probe", probe)
    brows = list(lm.BROWS)
    for drawn in (True, False):
        seen.clear()
        result = evaluate(bases, clip, settings=Settings(smooth=0.0), sheet_frames=0, brows=drawn)
        assert result.frames == (0, 1, 2, 3) and len(seen) == 4
        gap = np.abs(seen[2][brows] - lifted[brows]).max()
        assert gap < 1e-6 if drawn else gap > 1.0  # the lip fit does not lift the brows
        assert math.isfinite(result.scores["lipgl"]["brow_px"])


def test_lip_motion_ignores_head_pose_and_face_size():
    rng = np.random.default_rng(8)
    shapes = np.stack([_scheme_mean() for _ in range(4)])
    low = lm.SCHEME.index("lip_inner_lower_mid")
    shapes[1:, low, 1] += [2.0, 4.0, 6.0]  # the mouth opens over frames 1..3
    moved = np.empty_like(shapes)
    for t in range(4):  # each frame turned, scaled and shifted differently
        th, s = rng.uniform(-0.1, 0.1), rng.uniform(0.8, 1.25)
        rot = s * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
        moved[t] = shapes[t] @ rot.T + rng.uniform(-20, 20, 2)
    np.testing.assert_allclose(lip_motion(moved), lip_motion(shapes), atol=1e-9)
    # twice the face: the same normalised motion
    np.testing.assert_allclose(lip_motion(2 * shapes), lip_motion(shapes), atol=1e-12)
    assert np.abs(lip_motion(shapes)[0]).max() == 0.0  # frame 0 is the closed mouth
