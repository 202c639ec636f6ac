"""lipgl.eval.scoring: one frame's scores, and the tally whose means evaluate reports."""

import math

import numpy as np
import pytest

from lipgl.eval import scoring
from lipgl.realface import landmarks as lm

SIZE = (64, 48)


def _face(seed: int = 0) -> np.ndarray:
    """The scheme's points, scattered inside a 64 x 48 frame."""
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(8, 56, lm.SCHEME.n), rng.uniform(8, 40, lm.SCHEME.n)])


def _image(seed: int = 1) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (SIZE[1], SIZE[0], 3), dtype=np.uint8)


def test_a_frame_against_itself_scores_no_error():
    points, image = _face(), _image()
    row = scoring.frame_scores(points, points, image, image, (0, 0, *SIZE), 10.0)
    assert list(row) == list(scoring.SCORES)
    assert row["mouth_px"] == row["face_px"] == row["brow_px"] == row["mouth_iod"] == 0.0
    assert row["psnr_frame"] == math.inf and row["ssim_frame"] == pytest.approx(1.0)
    assert row["sharp_mouth"] == pytest.approx(1.0)


def test_an_output_without_a_face_has_no_landmark_scores():
    points, image = _face(), _image()
    row = scoring.frame_scores(None, points, image, image, (0, 0, *SIZE), 10.0)
    assert all(math.isnan(row[key]) for key in scoring.SCORES[:5])
    assert row["psnr_frame"] == math.inf  # the images are still compared


def test_the_tally_means_leave_out_the_frames_without_a_face(monkeypatch):
    points, image = _face(), _image()
    # detected per output, in the methods' order: lipgl then "other", frame after frame
    found = iter([points, None, points + [1.0, 0.0], points])
    monkeypatch.setattr(lm, "detect_landmarks", lambda _: next(found))
    tally = scoring.Tally(("lipgl", "other"), SIZE, 0.25)
    for _ in range(2):
        tally.add(image, points, {"lipgl": image, "other": image}, points)
    assert tally.count == 2
    scores = tally.scores()
    assert (scores["lipgl"]["mouth_px"], scores["lipgl"]["no_face"]) == (0.5, 0)
    assert (scores["other"]["mouth_px"], scores["other"]["no_face"]) == (0.0, 1)
    assert len(tally.per_frame["other"]["mouth_px"]) == 2  # the NaN is kept per frame
    assert math.isnan(tally.opening["other"][0]) and len(tally.opening["real"]) == 2
    assert tally.fitted_means() == dict.fromkeys(scoring.FITTED, 0.0)
