"""Bases with shut eyes are caught: a photo or an --at frame mid-blink is refused, named.

A base caught mid-blink closes the eyes of every frame it weighs in. The automatic
choice already leaves blinks out; a user's own photos and times are measured too
(eye openness, lid gap over eye width, against the face's eyes at rest) and one with
its eyes shut is refused with its openness, unless --allow-blink keeps it.
The blink is frame 44 (1.76 s) of the shared clip of s2: openness 0.06 against 0.37.
"""

from __future__ import annotations

import os
import re
import warnings
from pathlib import Path

import pytest
from PIL import Image

from lipgl import video
from lipgl.cli.main import main
from lipgl.errors import LandmarkError, LipglWarning
from lipgl.model.baseset import BaseSet

REPO = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("LIPGL_DATA") or REPO.parent / "shared" / "data")
CLIP = DATA / "grid" / "id2_vcd_swwp2s.mpg"

pytestmark = [
    pytest.mark.realdata,
    pytest.mark.skipif(not CLIP.is_file(), reason=f"{CLIP} not found (set LIPGL_DATA)"),
]


@pytest.fixture(scope="module")
def photos(tmp_path_factory) -> dict[str, Path]:
    """Four frames of the clip as photos; U is the heart of its blink."""
    pytest.importorskip("mediapipe", reason="pip install 'lipgl[track]'")
    folder = tmp_path_factory.mktemp("photos")
    want = {10: "A", 30: "I", 44: "U", 60: "E"}
    for i, frame in enumerate(video.read_frames(CLIP)):
        if i in want:
            Image.fromarray(frame).save(folder / f"{want[i]}.png")
    return {label: folder / f"{label}.png" for label in "AIUE"}


def _images(photos) -> str:
    return ",".join(f"{label}={path}" for label, path in photos.items())


_SHUT = (
    r"has the eyes shut or closing \(openness 0\.\d\d; {ref} 0\.\d\d; a blink is under 0\.\d\d\)"
)


def test_a_photo_with_shut_eyes_is_refused_naming_it(photos, tmp_path, capsys):
    out = tmp_path / "me"
    assert main(["bases", "--images", _images(photos), "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert re.fullmatch(
        rf"lipgl bases: error: photo 'U' \({re.escape(str(photos['U']))}\) "
        + _SHUT.format(ref="the photos' median is")
        + r": every frame it weighs in would squint; use one with open eyes, or "
        r"--allow-blink to keep it\n",
        err,
    ), err
    assert not out.exists()
    # the three open-eyed photos make a base set without a word about blinks
    open_eyed = {k: v for k, v in photos.items() if k != "U"}
    assert main(["bases", "--images", _images(open_eyed), "-o", str(out)]) == 0
    assert "blink" not in capsys.readouterr().err
    assert BaseSet.load(out).labels == ("A", "I", "E")


def test_allow_blink_keeps_it_with_a_note(photos, tmp_path, capsys):
    out = tmp_path / "me"
    assert main(["bases", "--images", _images(photos), "-o", str(out), "--allow-blink"]) == 0
    err = capsys.readouterr().err
    assert re.search(r"^note: photo 'U' .* kept, as --allow-blink asks$", err, re.M), err
    assert BaseSet.load(out).labels == ("A", "I", "U", "E")


def test_the_library_refuses_or_warns_the_same(photos):
    from lipgl.realface.bases import bases_from_images

    with pytest.raises(LandmarkError, match=r"or allow_blink=True to keep it$"):
        bases_from_images(photos)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        baseset = bases_from_images(photos, allow_blink=True)
    assert baseset.m == 4
    said = [w for w in caught if issubclass(w.category, LipglWarning)]
    assert len(said) == 1 and "kept, as allow_blink=True asks" in str(said[0].message)


def test_an_at_frame_mid_blink_is_refused_and_another_time_is_not(tmp_path, capsys):
    pytest.importorskip("mediapipe", reason="pip install 'lipgl[track]'")
    out = tmp_path / "bases"
    args = ["bases", str(CLIP), "-o", str(out)]
    assert main([*args, "--at", "A=0.4s,I=1.2s,U=1.76s"]) == 1
    err = capsys.readouterr().err
    assert re.fullmatch(
        r"lipgl bases: error: U at 1\.76 s \(frame 44\) "
        + _SHUT.format(ref=f"the eyes at rest in {re.escape(str(CLIP))} measure")
        + r": every frame it weighs in would squint; pick another time, or --allow-blink "
        r"to keep it\n",
        err,
    ), err
    assert not out.exists()
    assert main([*args, "--at", "A=0.4s,I=1.2s,U=2.4s", "-q"]) == 0
    assert BaseSet.load(out).labels == ("A", "I", "U")


@pytest.mark.parametrize(
    ("argv", "flag", "label"),
    [
        (["--images", "a=x.png,I=y.png"], "--images", "a"),
        ([str(CLIP), "--at", "A=0.4s,o=1.2s"], "--at", "o"),
        ([str(CLIP), "--m", "2", "--labels", "n,B1"], "--labels", "n"),
    ],
)
def test_a_viseme_label_in_lower_case_is_refused_at_once(tmp_path, capsys, argv, flag, label):
    # "a=..." used to make a base set that speech then never found a base of
    (tmp_path / "x.png").write_bytes(b"")
    (tmp_path / "y.png").write_bytes(b"")
    argv = [
        a.replace("x.png", str(tmp_path / "x.png")).replace("y.png", str(tmp_path / "y.png"))
        for a in argv
    ]
    out = tmp_path / "me"
    assert main(["bases", *argv, "-o", str(out)]) == 1
    assert capsys.readouterr().err == (
        f"lipgl bases: error: {flag} label {label!r} is a viseme's name in lower case: speech "
        f"maps its phones onto A I U E O N (capitals); write {label.upper()!r}, or give the "
        "base a name of its own\n"
    )
    assert not out.exists()
