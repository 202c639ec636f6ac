"""Another person's footage is caught: dub refuses to paste the bases' mouth onto another face.

``lipgl dub cremad/1001_DFA_NEU_XX.flv --bases <a GRID speaker's bases>`` pasted the
GRID speaker's mouth and cheeks onto the CREMA-D actor, exit 0. The check compares
the look of the upper face (lipgl.drive.likeness); docs/identity.md has the
whole table of the shared clips (experiments/identity.py).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest

from lipgl.cli.main import main
from lipgl.demo import grid_face_dir
from lipgl.drive.likeness import SAME_FACE, check_same_person, clip_faces, face_likeness
from lipgl.errors import InputError
from lipgl.model.baseset import BaseSet
from lipgl.realface.landmarks import find_face

REPO = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("LIPGL_DATA") or REPO.parent / "shared" / "data")
CLIPS = sorted((DATA / "grid").glob("*.mpg")) + sorted((DATA / "cremad").glob("*.flv"))

pytestmark = [
    pytest.mark.realdata,
    pytest.mark.skipif(not CLIPS, reason=f"no shared clips under {DATA} (set LIPGL_DATA)"),
]


@pytest.fixture(scope="module", autouse=True)
def _mediapipe():
    pytest.importorskip("mediapipe", reason="pip install 'lipgl[track]'")


def test_the_shipped_face_is_its_own_speaker_and_nobody_else():
    """The shipped face (bases of GRID swiz3n) against 8 frames of every shared clip."""
    face = BaseSet.load(grid_face_dir())
    seen = {}
    for clip in CLIPS:
        images, points = clip_faces(clip, find=find_face)
        assert len(images) == 8, clip
        seen[clip.name] = face_likeness(face.images, face.points, images, points)
    others = {name: v for name, v in seen.items() if name != "swiz3n.mpg"}
    assert seen["swiz3n.mpg"] > 0.95, seen
    assert max(others.values()) < SAME_FACE, seen


def test_the_same_person_in_another_clip_and_emotion_passes(tmp_path):
    """One person's bases against their other clip: GRID s2's two, CREMA-D 1001's two."""
    from lipgl.realface.bases import bases_from_video

    for a, b in (("grid/id2_vcd_swwp2s.mpg", "grid/pwij3p.mpg"), ("cremad/1001_DFA_NEU_XX.flv",
                 "cremad/1001_DFA_HAP_XX.flv")):  # fmt: skip
        bases = bases_from_video(DATA / a)
        images, points = clip_faces(DATA / b, find=find_face)
        likeness = check_same_person(bases, images, points, "the clip", "fix")
        assert likeness is not None and likeness >= SAME_FACE + 0.05, (a, b, likeness)


def test_check_same_person_names_the_clip_and_the_fix():
    face = BaseSet.load(grid_face_dir())
    images, points = clip_faces(DATA / "cremad" / "1001_DFA_NEU_XX.flv", find=find_face)
    with pytest.raises(InputError) as caught:
        check_same_person(face, images, points, "the footage x.flv", "make bases from it")
    assert re.fullmatch(
        r"the footage x\.flv shows another person than the bases \(their upper faces look "
        r"alike at 0\.\d\d; one person's clips measure 0\.86 or more, two people's at most "
        r"0\.74 on the shared clips, docs/identity\.md\): make bases from it, or force=True "
        r"to go on anyway",
        str(caught.value),
    ), str(caught.value)
    assert check_same_person(face, [], [], "nothing", "fix") is None  # no face: no verdict


def test_dub_of_another_person_is_refused_before_anything_is_written(tmp_path, capsys):
    footage = DATA / "cremad" / "1001_DFA_NEU_XX.flv"
    out = tmp_path / "x.mp4"
    argv = ["dub", str(footage), "--bases", str(grid_face_dir()), "--audio", str(footage)]
    assert main([*argv, "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"lipgl dub: error: the footage {footage} shows another person than ")
    assert err.endswith(
        "make bases from this footage (lipgl bases) to dub it, or --force to go on anyway\n"
    )
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_force_dubs_it_anyway():
    from lipgl.dub.run import dub_frames
    from lipgl.model.track import Track
    from lipgl.realface import landmarks as lm

    face = BaseSet.load(grid_face_dir())
    footage = DATA / "cremad" / "1001_DFA_NEU_XX.flv"
    rest = np.asarray(face.points[0], dtype=np.float64)
    track = Track(points=rest[None].repeat(3, 0), indices=np.arange(lm.SCHEME.n), fps=25.0)
    with pytest.raises(InputError, match="shows another person"):
        dub_frames(footage, face, track)
    frames = list(dub_frames(footage, face, track, force=True))
    assert len(frames) == 3 and frames[0].box is not None


def _render(capsys, *args: str) -> tuple[list[str], list[np.ndarray]]:
    from lipgl.video import read_frames

    out = args[args.index("-o") + 1]
    assert main(["render", *args, "--preset", "ultrafast", "-q"]) == 0
    notes = [line for line in capsys.readouterr().err.splitlines() if line.startswith("note:")]
    return notes, list(read_frames(out))


def test_render_of_another_persons_track_retargets_it_with_one_note(tmp_path, capsys):
    """A track measured on another person's clip is carried by its lip motion, said once.

    Before, it was fitted as it was (another person's lip shapes on these bases), with a
    face-shape note that some pairs never got."""
    other = tmp_path / "bbaf2n.track.json"
    assert main(["track", str(DATA / "grid" / "bbaf2n.mpg"), "-o", str(other), "-q"]) == 0
    face = str(grid_face_dir())  # GRID swiz3n's bases: another speaker
    notes, frames = _render(capsys, face, str(other), "-o", str(tmp_path / "a.mp4"))
    assert len(notes) == 1 and "bbaf2n.mpg shows another person than the bases" in notes[0]
    assert "(--transfer retarget)" in notes[0] and "transfer=" not in notes[0]
    asked, retargeted = _render(
        capsys, face, str(other), "-o", str(tmp_path / "b.mp4"), "--transfer", "retarget"
    )
    assert asked == [] and len(frames) == len(retargeted) == 75
    assert all(np.array_equal(a, b) for a, b in zip(frames, retargeted, strict=True))


def test_render_of_the_same_persons_other_clip_fits_it_without_a_note(tmp_path, capsys):
    bases, track = tmp_path / "s2", tmp_path / "pwij3p.track.json"
    assert main(["bases", str(DATA / "grid" / "id2_vcd_swwp2s.mpg"), "-o", str(bases), "-q"]) == 0
    assert main(["track", str(DATA / "grid" / "pwij3p.mpg"), "-o", str(track), "-q"]) == 0
    notes, frames = _render(capsys, str(bases), str(track), "-o", str(tmp_path / "s.mp4"))
    assert notes == [] and len(frames) == 75


def test_visemes_of_another_persons_clip_are_refused_before_anything_is_written(tmp_path, capsys):
    """visemes.json learnt from another person would drive every speak of these bases
    with their lip shapes; it was written without a word."""
    bases = tmp_path / "face"
    BaseSet.load(grid_face_dir()).save(bases)  # GRID swiz3n's bases
    (bases / "visemes.json").unlink(missing_ok=True)
    clip = str(DATA / "grid" / "bbaf2n.mpg")  # another speaker
    assert main(["visemes", clip, "--bases", str(bases), "-q"]) == 1
    err = capsys.readouterr().err
    assert f"the clip {clip} shows another person than the bases" in err
    assert err.rstrip().endswith("or --force to go on anyway")
    assert not (bases / "visemes.json").exists()
    assert main(["visemes", clip, "--bases", str(bases), "-q", "--force"]) == 0
    assert (bases / "visemes.json").is_file()
