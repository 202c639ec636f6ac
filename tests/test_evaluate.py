"""Base-frame selection, alignment helpers and the evaluation on constructed data."""

import numpy as np
import pytest

from lipgl import landmarks as lm
from lipgl.errors import InputError
from lipgl.evaluate import (
    apply_similarity,
    parse_at,
    select_base_frames,
    similarity_fit,
    warp_image,
)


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


def test_similarity_fit_recovers_a_known_transform():
    rng = np.random.default_rng(3)
    src = rng.uniform(0, 100, (7, 2))
    th, s, t = 0.3, 1.2, np.array([5.0, -7.0])
    rot = s * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    dst = src @ rot.T + t
    matrix = similarity_fit(src, dst)
    np.testing.assert_allclose(matrix[:, :2], rot, atol=1e-12)
    np.testing.assert_allclose(matrix[:, 2], t, atol=1e-10)
    np.testing.assert_allclose(apply_similarity(matrix, src), dst, atol=1e-10)


def test_warp_image_moves_content_with_the_points():
    img = np.zeros((40, 60, 3), np.uint8)
    img[10:14, 20:24] = 255  # a 4x4 square whose centre is at (22, 12) in lipgl pixels
    shift = np.array([[1.0, 0.0, 7.0], [0.0, 1.0, 3.0]])
    out = warp_image(img, shift, (60, 40))
    ys, xs = np.nonzero(out[..., 0] > 127)
    assert (xs.mean() + 0.5, ys.mean() + 0.5) == pytest.approx((29.0, 15.0))
    # identity is exact
    assert np.array_equal(warp_image(img, np.eye(2, 3), (60, 40)), img)
    # a scale about the origin maps the square's centre to twice its coordinates
    out = warp_image(img, np.array([[2.0, 0, 0], [0, 2.0, 0]]), (60, 40))
    ys, xs = np.nonzero(out[..., 0] > 127)
    assert (xs.mean() + 0.5, ys.mean() + 0.5) == pytest.approx((44.0, 24.0), abs=0.3)
