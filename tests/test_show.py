"""lipgl.overlay and ``lipgl show``: every base drawn with its points where they are,
the tracked points on the right frames of their clip, and bad input in one line."""

import math
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from lipgl.cli import main
from lipgl.errors import InputError
from lipgl.model import provenance
from lipgl.model.baseset import BaseSet
from lipgl.model.track import Track
from lipgl.overlay import (
    GROUP_COLORS,
    POINT_COLOR,
    baseset_sheet,
    inspection_sheet,
    point_colors,
    track_sheet,
)
from lipgl.realface.landmarks import SCHEME, SCHEME_NAME
from lipgl.testing import tiny_baseset
from lipgl.video import write_video

SIZE = (40, 30)  # W, H: small, so the tiles are scaled up 4x
# Three points well inside the frame; 0 and 1 on one row, so the edge between them is level.
TRIANGLE = np.array([[8.3, 6.6], [30.7, 6.6], [19.2, 24.1]])


def _colour(j: int) -> tuple[int, int, int]:
    return (20 + 23 * j, 200 - 17 * j, 90 + 13 * j)


def flat_baseset(m: int, points: np.ndarray = TRIANGLE, size=SIZE, **kw) -> BaseSet:
    """m bases, each one flat colour (_colour(j)), the same points on each (jittered)."""
    width, height = size
    images = np.empty((m, height, width, 3), np.uint8)
    shapes = []
    for j in range(m):
        images[j] = _colour(j)
        shapes.append(points + 0.1 * j)
    return BaseSet(images, shapes, [f"L{j}" for j in range(m)], **kw)


def tile_box(sheet: np.ndarray, colour) -> tuple[int, int, int, int]:
    """(x0, y0, x1, y1) of the pixels of one exact colour: the tile of that base."""
    ys, xs = np.nonzero((sheet == np.array(colour, np.uint8)).all(axis=2))
    assert len(xs), f"no pixel of {colour} on the sheet"
    return int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1


# --- the base-set sheet ---------------------------------------------------------------


@pytest.mark.parametrize("m", [2, 3, 5, 9])
def test_every_base_has_one_tile_of_the_same_size(m):
    sheet = baseset_sheet(flat_baseset(m), mesh=False, region="frame")
    assert sheet.dtype == np.uint8 and sheet.ndim == 3 and sheet.shape[2] == 3
    boxes = [tile_box(sheet, _colour(j)) for j in range(m)]
    sizes = {(x1 - x0, y1 - y0) for x0, y0, x1, y1 in boxes}
    assert sizes == {(4 * SIZE[0], 4 * SIZE[1])}, sizes  # scaled up 4x, all alike
    # Tiles do not overlap: each base's colour fills its own box (but for its 3 points).
    for j, (x0, y0, x1, y1) in enumerate(boxes):
        inside = (sheet[y0:y1, x0:x1] == np.array(_colour(j), np.uint8)).all(axis=2)
        assert inside.mean() > 0.97
    columns = math.ceil(math.sqrt(m))
    assert len({b[0] for b in boxes}) == columns
    assert len({b[1] for b in boxes}) == math.ceil(m / columns)


def test_the_sheet_grows_with_m():
    areas = [
        baseset_sheet(flat_baseset(m), mesh=False).shape[0]
        * baseset_sheet(flat_baseset(m), mesh=False).shape[1]
        for m in (2, 3, 5, 7, 10)
    ]
    assert areas == sorted(areas) and len(set(areas)) == len(areas), areas


def test_points_are_drawn_where_they_are():
    bs = flat_baseset(3)
    sheet = baseset_sheet(bs, mesh=False, region="frame")
    for j in range(bs.m):
        x0, y0, x1, _ = tile_box(sheet, _colour(j))
        scale = (x1 - x0) / bs.width
        for x, y in bs.points[j]:
            pixel = sheet[y0 + math.floor(y * scale), x0 + math.floor(x * scale)]
            assert tuple(pixel) == POINT_COLOR, (j, x, y, pixel)
        # ...and not elsewhere: the tile's centre-left is the base's own colour.
        assert tuple(sheet[y0 + 2, x0 + 2]) == _colour(j)


def test_the_face_region_crops_every_tile_to_the_same_box():
    bs = flat_baseset(2, points=TRIANGLE * 0.5 + 5, size=(200, 150))
    whole = baseset_sheet(bs, mesh=False, region="frame")
    face = baseset_sheet(bs, mesh=False)  # region="face" is the default
    x0, y0, x1, y1 = tile_box(face, _colour(0))
    assert (x1 - x0) < 200 * 4 and (x1 - x0) / (y1 - y0) != pytest.approx(200 / 150)
    assert tile_box(face, _colour(1))[2] - tile_box(face, _colour(1))[0] == x1 - x0
    assert whole.shape != face.shape
    with pytest.raises(InputError, match="region"):
        baseset_sheet(bs, region="mouth")


def test_the_mesh_is_drawn_between_the_points():
    bs = flat_baseset(2)
    bare = baseset_sheet(bs, mesh=False, region="frame")
    meshed = baseset_sheet(bs, mesh=True, region="frame")
    # The mesh adds a legend line to the header: the same tile, lower down.
    bare = bare[bare.shape[0] - meshed.shape[0] :] if bare.shape[0] > meshed.shape[0] else bare
    meshed = meshed[meshed.shape[0] - bare.shape[0] :]
    assert bare.shape == meshed.shape
    x0, y0, x1, _ = tile_box(bare, _colour(0))
    # The frame's border (anchor to anchor) is not drawn: the tile's edge keeps its colour.
    assert tile_box(meshed, _colour(0)) == tile_box(bare, _colour(0))
    scale = (x1 - x0) / bs.width
    # The level edge between points 0 and 1, halfway: a white line blended over the colour.
    a, b = bs.points[0][0], bs.points[0][1]
    mid = (a + b) / 2
    row, col = y0 + math.floor(mid[1] * scale), x0 + math.floor(mid[0] * scale)
    assert tuple(bare[row, col]) == _colour(0)
    assert (meshed[row, col].astype(int) > np.array(_colour(0))).all(), meshed[row, col]
    # The points are drawn over the mesh.
    assert tuple(meshed[y0 + math.floor(a[1] * scale), x0 + math.floor(a[0] * scale)]) == (
        POINT_COLOR
    )


def scheme_points(width: int = 320, height: int = 240) -> np.ndarray:
    """48 points on an 8 x 6 grid (a stand-in for a face in the lipgl scheme)."""
    xs, ys = np.meshgrid(np.linspace(30, width - 30, 8), np.linspace(30, height - 30, 6))
    return np.stack([xs.ravel(), ys.ravel()], axis=1) + 0.3


def test_scheme_points_are_coloured_by_group():
    pts = scheme_points()
    bs = flat_baseset(2, points=pts, size=(320, 240), scheme=SCHEME_NAME)
    sheet = baseset_sheet(bs, mesh=True, region="frame")
    x0, y0, x1, _ = tile_box(sheet, _colour(0))
    scale = (x1 - x0) / bs.width
    brows = set(range(SCHEME.n)) - {
        i for g in ("OUTER_LIP", "INNER_LIP", "JAW", "NOSE", "EYES") for i in SCHEME.groups[g]
    }
    groups = {g: SCHEME.groups[g] for g in ("OUTER_LIP", "INNER_LIP", "JAW", "NOSE", "EYES")}
    groups["BROWS_CHEEKS"] = tuple(sorted(brows))
    for group, indices in groups.items():
        for i in indices:
            x, y = bs.points[0][i]
            pixel = sheet[y0 + math.floor(y * scale), x0 + math.floor(x * scale)]
            assert tuple(pixel) == GROUP_COLORS[group], (group, i, pixel)
    assert len(set(GROUP_COLORS.values())) == len(GROUP_COLORS)
    # Another scheme's 48 points, or unrecorded ones, are one colour.
    assert set(point_colors(48, None)) == {POINT_COLOR}
    assert set(point_colors(48, "custom-48")) == {POINT_COLOR}


def test_numbers_give_two_bigger_tiles_a_row():
    bs = flat_baseset(6, points=scheme_points(), size=(320, 240))
    plain = baseset_sheet(bs, mesh=False, region="frame")
    numbered = baseset_sheet(bs, mesh=False, region="frame", numbers=True)
    assert len({tile_box(numbered, _colour(j))[0] for j in range(6)}) == 2
    assert tile_box(numbered, _colour(0))[2] - tile_box(numbered, _colour(0))[0] > (
        tile_box(plain, _colour(0))[2] - tile_box(plain, _colour(0))[0]
    )


def test_max_width_holds_for_large_frames():
    bs = tiny_baseset(4, (900, 600))
    sheet = baseset_sheet(bs, region="frame", max_width=800)
    assert sheet.shape[1] <= 800


# --- the track sheet --------------------------------------------------------------------

VIDEO_SIZE = (64, 64)


def _frame_colour(t: int) -> tuple[int, int, int]:
    return (10 + 20 * t, 120, 230 - 20 * t)


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    """A 10-frame 64 x 64 clip, each frame one flat colour, and a track of 3 moving points."""
    folder = tmp_path_factory.mktemp("show")
    frames = [np.full((64, 64, 3), _frame_colour(t), np.uint8) for t in range(10)]
    video = write_video(folder / "clip.mp4", frames, fps=25, crf=0, preset="ultrafast")
    points = np.stack([TRIANGLE + [t, 2 * t] for t in range(10)]) * 1.2
    track = Track(points, [0, 1, 2], 25.0, image_size=VIDEO_SIZE)
    return video, track


def _near(pixel, colour, tol: int = 8) -> bool:
    return bool((np.abs(pixel.astype(int) - np.array(colour)) <= tol).all())


def test_track_sheet_shows_the_chosen_frames_with_their_points(clip):
    video, track = clip
    sheet = track_sheet(track, video, frames=3, region="frame")
    # Frames 0, 4 (round(4.5) is even) and 9: each tile shows that frame's colour.
    shown = [0, 4, 9]
    left = 6  # the first tile's left edge (the sheet's margin)
    for t in range(10):
        found = any(
            _near(sheet[row, col], _frame_colour(t), tol=3)
            for row in range(0, sheet.shape[0], 7)
            for col in range(0, sheet.shape[1], 7)
        )
        assert found == (t in shown), t
    # The points of frame 0, in the first tile, scaled 4x.
    ys, xs = np.nonzero((np.abs(sheet.astype(int) - np.array(_frame_colour(0))) <= 3).all(axis=2))
    x0, y0 = int(xs.min()), int(ys.min())
    assert x0 == left
    for x, y in track.points[0]:
        pixel = sheet[y0 + math.floor(y * 4), x0 + math.floor(x * 4)]
        assert tuple(pixel) == POINT_COLOR, (x, y, pixel)


def test_track_sheet_refuses_another_clip(clip, tmp_path):
    video, track = clip
    other = Track(track.points, track.indices, 25.0, image_size=(640, 480))
    with pytest.raises(InputError, match="640x480"):
        track_sheet(other, video)
    longer = Track(np.concatenate([track.points] * 3), track.indices, 25.0)
    with pytest.raises(InputError, match="ends after 10 frames"):
        track_sheet(longer, video, frames=3)
    with pytest.raises(InputError, match="frames"):
        track_sheet(track, video, frames=0)


def test_inspection_sheet_puts_the_track_below_the_bases(clip):
    video, track = clip
    bs = flat_baseset(2)
    alone = baseset_sheet(bs)
    both = inspection_sheet(bs, track, video)
    assert both.shape[0] > alone.shape[0]
    assert (both[: alone.shape[0], : alone.shape[1]] == alone).all()
    with pytest.raises(InputError, match="video="):
        inspection_sheet(bs, track)


# --- the command ----------------------------------------------------------------------


@pytest.fixture
def bases(tmp_path) -> Path:
    folder = tmp_path / "bases"
    flat_baseset(3).save(folder)
    return folder


def _one_line(capsys, *needles: str) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "Traceback" not in err[0]
    for needle in needles:
        assert needle in err[0], err[0]
    return err[0]


def test_show_writes_the_sheet(bases, tmp_path, capsys):
    out = tmp_path / "sheet.png"
    assert main(["show", str(bases), "-o", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    picture = np.asarray(Image.open(out).convert("RGB"))
    assert (picture == baseset_sheet(BaseSet.load(bases))).all()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no partial left


def test_show_with_a_track_and_its_video(bases, clip, tmp_path, capsys):
    video, track = clip
    track.save(tmp_path / "t.track.json")
    out = tmp_path / "both.png"
    argv = ["show", str(bases), "-o", str(out), "--track", str(tmp_path / "t.track.json")]
    assert main([*argv, "--video", str(video), "--frames", "2", "--numbers", "-q"]) == 0
    assert capsys.readouterr().out == ""
    alone = baseset_sheet(BaseSet.load(bases), numbers=True)
    assert Image.open(out).height > alone.shape[0]
    # No --video: a track that records no clip asks for it, in the CLI's words.
    assert getattr(track, "clip", None) is None
    assert main(argv) == 1
    _one_line(capsys, "--video CLIP", "t.track.json")


def test_show_finds_the_clip_a_track_records(bases, clip, tmp_path, capsys):
    video, track = clip
    recorded = Track(track.points, track.indices, 25.0, clip=provenance.Clip.of(video))
    recorded.save(tmp_path / "r.track.json")
    out = tmp_path / "r.png"
    argv = ["show", str(bases), "-o", str(out), "--track", str(tmp_path / "r.track.json")]
    assert main(argv) == 0, capsys.readouterr().err
    assert "on clip.mp4" in capsys.readouterr().out
    # The recorded clip moved away: its name, and --video, in one line.
    lost = provenance.Clip("lost.mp4", str(tmp_path / "lost.mp4"))
    gone = Track(track.points, track.indices, 25.0, clip=lost)
    gone.save(tmp_path / "g.track.json")
    argv[-1] = str(tmp_path / "g.track.json")
    assert main(argv) == 1
    _one_line(capsys, "'lost.mp4'", "--video CLIP")


def test_show_a_bad_base_set_says_so_in_one_line(tmp_path, capsys):
    out = tmp_path / "x.png"
    assert main(["show", str(tmp_path / "nope"), "-o", str(out)]) == 1
    _one_line(capsys, "lipgl show: error:", "nope")
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "baseset.json").write_text('{"format": "lipgl-baseset", "version": 1, "bases": 3}')
    assert main(["show", str(broken), "-o", str(out)]) == 1
    _one_line(capsys, "baseset.json", "bases")
    assert not out.exists()


def test_show_refuses_an_output_that_is_an_input(bases, clip, tmp_path, capsys):
    image = bases / "L0.png"
    if not image.exists():  # whatever name the writer gave the first image
        image = sorted(bases.glob("*.png"))[0]
    before = image.read_bytes()
    assert main(["show", str(bases), "-o", str(image)]) == 1
    _one_line(capsys, str(image))
    assert image.read_bytes() == before
    assert main(["show", str(bases), "-o", str(bases / "new.png")]) == 1
    _one_line(capsys, "new.png")
    assert not (bases / "new.png").exists()
    # A link to a base image is the image.
    link = tmp_path / "link.png"
    os.symlink(image, link)
    assert main(["show", str(bases), "-o", str(link)]) == 1
    _one_line(capsys)
    assert image.read_bytes() == before


def test_show_usage_errors(bases, clip, tmp_path, capsys):
    video, _ = clip
    assert main(["show", str(bases), "-o", str(tmp_path / "x.jpg")]) == 1
    _one_line(capsys, ".png")
    assert main(["show", str(bases), "-o", str(tmp_path / "x.png"), "--video", str(video)]) == 1
    _one_line(capsys, "--video goes with --track")
    assert main(["show", str(bases), "-o", str(tmp_path / "no" / "x.png")]) == 1
    _one_line(capsys, "does not exist")
    track = tmp_path / "missing.track.json"
    assert main(["show", str(bases), "-o", str(tmp_path / "x.png"), "--track", str(track)]) == 1
    _one_line(capsys, "--track", "does not exist")
    for bad in (["--frames", "0"], ["--region", "mouth"]):
        with pytest.raises(SystemExit) as exc:
            main(["show", str(bases), *bad])
        assert exc.value.code == 2  # argparse: a bad value (-o has a default now)
        capsys.readouterr()


# --- a real clip, as a user would ----------------------------------------------------------


def _grid_clip() -> Path:
    data = Path(os.environ.get("LIPGL_DATA", Path(__file__).parents[2] / "shared" / "data"))
    clip = data / "grid" / "bbaf2n.mpg"
    if not clip.is_file():
        pytest.skip(f"shared clip not found at {clip} (set LIPGL_DATA)")
    return clip


def test_show_on_bases_and_a_track_of_a_real_clip(tmp_path, capsys):
    pytest.importorskip("mediapipe", reason="pip install 'lipgl[track]'")
    clip = _grid_clip()
    assert main(["bases", str(clip), "-o", str(tmp_path / "b"), "-q"]) == 0
    track = ["track", str(clip), "-o", str(tmp_path / "t.track.json"), "--max-frames", "20"]
    assert main([*track, "-q"]) == 0
    capsys.readouterr()
    argv = ["show", str(tmp_path / "b"), "-o", str(tmp_path / "s.png")]
    argv += ["--track", str(tmp_path / "t.track.json"), "--video", str(clip)]
    assert main(argv) == 0, capsys.readouterr().err
    sheet = np.asarray(Image.open(tmp_path / "s.png").convert("RGB"))
    assert sheet.shape[1] <= 1500
    # The scheme's groups are on it: lips, eyes, jaw each in their own colour.
    for group in ("OUTER_LIP", "EYES", "JAW"):
        assert (sheet == np.array(GROUP_COLORS[group], np.uint8)).all(axis=2).sum() > 50, group
    shutil.rmtree(tmp_path / "b")
