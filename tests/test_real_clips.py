"""track and bases on every shared clip, and the experiment script's clean skip."""

import importlib.util
import os
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]


def _data_dir() -> Path:
    env = os.environ.get("LIPGL_DATA")
    return Path(env) if env else REPO.parent / "shared" / "data"


def _clips() -> list[Path]:
    data = _data_dir()
    return sorted((data / "grid").glob("*.mpg")) + sorted((data / "cremad").glob("*.flv"))


def _need_data():
    pytest.importorskip("mediapipe", reason="pip install 'lipgl[track]'")
    if not _clips():
        pytest.skip(f"shared clips not found at {_data_dir()} (set LIPGL_DATA)")


@pytest.mark.realdata
def test_track_every_shared_clip():
    _need_data()
    from lipgl import video
    from lipgl.realface.landmarks import MOUTH, SCHEME, track_video

    for clip in _clips():
        result = track_video(clip, step=3)
        info = video.probe(clip)
        assert result.image_size == (info["width"], info["height"]), clip
        assert result.track.T == len(range(0, info["frames"], 3)), clip
        assert result.track.p == SCHEME.n
        assert result.missing == (), f"{clip}: no face in frames {result.missing}"
        lips = result.points[:, list(MOUTH)]
        # the mouth lies in the lower middle of these frontal head-and-shoulders shots
        w, h = result.image_size
        assert np.all((lips[..., 0] > 0.2 * w) & (lips[..., 0] < 0.8 * w)), clip
        assert np.all((lips[..., 1] > 0.25 * h) & (lips[..., 1] < 0.9 * h)), clip


@pytest.mark.realdata
def test_bases_from_every_shared_clip(tmp_path):
    _need_data()
    from lipgl.model.baseset import BaseSet
    from lipgl.realface.bases import bases_from_video, select_bases

    for clip in _clips():
        selection = select_bases(clip, m=6)
        frames = selection.frames.tolist()
        assert len(set(frames)) == 6 and frames == sorted(frames), clip
        folder = selection.baseset.save(tmp_path / clip.stem)
        loaded = BaseSet.load(folder)
        assert loaded.m == 6 and loaded.labels == tuple(f"B{j}" for j in range(6))
        assert np.array_equal(loaded.images, selection.baseset.images)
    # frames named by time: 0.4 s and 2.0 s at 25 fps are frames 10 and 50
    clip = _data_dir() / "grid" / "id2_vcd_swwp2s.mpg"
    named = bases_from_video(clip, at={"N": 0.4, "A": 2.0})
    assert named.labels == ("N", "A")
    from lipgl.video import read_frames

    frames = [f for i, f in enumerate(read_frames(clip)) if i in (10, 50)]
    assert np.array_equal(named.images[0], frames[0])
    assert np.array_equal(named.images[1], frames[1])


@pytest.mark.realdata
def test_no_automatic_base_is_a_blink():
    _need_data()
    from lipgl.realface.bases import select_bases

    for clip in _clips():
        blinks = _blinks(clip)
        chosen = select_bases(clip, m=6).frames.tolist()
        assert not set(chosen) & set(blinks), (clip, chosen, blinks)
    # the measure does see blinks: GRID s2's at frames 27-29 and 43-46 (43 was once a base)
    assert {27, 28, 43, 44} <= set(_blinks(_data_dir() / "grid" / "id2_vcd_swwp2s.mpg"))


def _blinks(clip) -> list[int]:
    """Frames whose eye openness is under BLINK of the clip's median."""
    from lipgl.realface import landmarks as lm
    from lipgl.realface.bases import BLINK
    from lipgl.video import read_frames

    every = [lm.eye_openness(f) for f in read_frames(clip)]
    median = float(np.median([v for v in every if v is not None]))
    return [i for i, v in enumerate(every) if v is not None and v < BLINK * median]


@pytest.mark.realdata
def test_bases_at_outside_the_clip_is_a_clear_error():
    _need_data()
    from lipgl.errors import InputError
    from lipgl.realface.bases import bases_from_video

    clip = _data_dir() / "grid" / "id2_vcd_swwp2s.mpg"
    with pytest.raises(InputError, match=r"A at 9 s is frame 225, outside .*id2_vcd_swwp2s"):
        bases_from_video(clip, at={"A": 9.0})


def _experiment_module():
    spec = importlib.util.spec_from_file_location(
        "real_clips", REPO / "experiments" / "real_clips.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_experiment_skips_cleanly_without_data(tmp_path, capsys):
    module = _experiment_module()
    out = tmp_path / "docs"
    assert module.main(["--data", str(tmp_path / "absent"), "--out", str(out)]) == 0
    assert "skipping: the shared clips are not at" in capsys.readouterr().out
    assert not out.exists()  # nothing half-written


def test_smoothing_experiment_skips_cleanly_without_data(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location(
        "smoothing", REPO / "experiments" / "smoothing.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.main(["--data", str(tmp_path / "absent")]) == 0
    assert "skipping: the shared clips are not at" in capsys.readouterr().out


@pytest.mark.realdata
def test_experiment_runs_short(tmp_path, capsys):
    """The whole script in its quick mode: writes the page and the sheets."""
    _need_data()
    module = _experiment_module()
    out = tmp_path / "docs"
    args = ["--data", str(_data_dir()), "--out", str(out), "--work", str(tmp_path / "w")]
    assert module.main([*args, "--quick"]) == 0
    page = (out / "results.md").read_text()
    assert "| lipgl |" in page and "CC BY 4.0" in page and "ODbL" in page
    assert "real_clips.py --data ../shared/data --out docs --quick" in page  # the command shown
    assert "| the paper's Table 1 |" in page and "| demo face A | centroid |" in page
    assert (out / "figures" / "a_id2_vcd_swwp2s_id2_vcd_swwp2s_mouth.png").is_file()
    assert (tmp_path / "w" / "b_s2_on_bbaf2n.mp4").is_file()
    assert "Over the 2 pairs: retarget mean" in page  # both experiment-B pairs ran


@pytest.mark.realdata
def test_cli_track_bases_eval_on_every_shared_clip(tmp_path, capsys):
    """`lipgl track`, `lipgl bases` and `lipgl eval` run on every clip without a crash."""
    _need_data()
    import json

    from lipgl.cli import main

    for clip in _clips():
        track_json = tmp_path / f"{clip.stem}.json"
        folder = tmp_path / f"{clip.stem}-bases"
        report = tmp_path / f"{clip.stem}-eval.json"
        assert main(["track", str(clip), "-o", str(track_json), "--step", "3"]) == 0, clip
        assert json.loads(track_json.read_text())["format"] == "lipgl-track"
        assert main(["bases", str(clip), "-o", str(folder)]) == 0, clip
        assert (folder / "baseset.json").is_file()
        args = ["eval", str(folder), str(clip), "--max-frames", "6", "--json", str(report)]
        assert main(args) == 0, clip
        scores = json.loads(report.read_text())["scores"]
        assert set(scores) == {"lipgl", "nearest", "nearest_warped", "dissolve"}
        assert "lipgl fitted shape" in capsys.readouterr().out
