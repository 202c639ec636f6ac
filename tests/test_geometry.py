"""Similarity: the one plane similarity of lipgl (fit, apply, invert, compose)."""

from __future__ import annotations

import numpy as np
import pytest

from lipgl.errors import InputError
from lipgl.geometry import Similarity, warp_image


def _rot(angle: float) -> np.ndarray:
    return np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])


def _umeyama(src: np.ndarray, dst: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Umeyama's SVD form with the reflection fix, written independently as the reference."""
    mu_s, mu_d = src.mean(axis=0), dst.mean(axis=0)
    xs, yd = src - mu_s, dst - mu_d
    u, s, vt = np.linalg.svd(yd.T @ xs / len(src))
    d = np.array([1.0, np.sign(np.linalg.det(u @ vt)) or 1.0])
    rot = u @ np.diag(d) @ vt
    scale = float((s * d).sum()) / (float((xs**2).sum()) / len(src))
    return scale, rot, mu_d - scale * rot @ mu_s


def test_from_points_recovers_a_known_transform():
    rng = np.random.default_rng(0)
    src = rng.uniform(0, 100, size=(10, 2))
    dst = 0.8 * src @ _rot(0.7).T + np.array([3.0, 4.0])
    sim = Similarity.from_points(src, dst)
    assert sim.scale == pytest.approx(0.8) and sim.rotation == pytest.approx(0.7)
    np.testing.assert_allclose(sim.translation, [3.0, 4.0], atol=1e-10)
    np.testing.assert_allclose(sim(src), dst, atol=1e-10)


@pytest.mark.parametrize("seed", range(5))
def test_from_points_matches_umeyama_on_noisy_and_mirrored_points(seed):
    rng = np.random.default_rng(seed)
    src = rng.uniform(0, 100, size=(8, 2))
    dst = rng.uniform(0, 100, size=(8, 2))  # unrelated points: the best fit may want a mirror
    if seed % 2:
        dst = dst * [-1.0, 1.0]
    scale, rot, trans = _umeyama(src, dst)
    sim = Similarity.from_points(src, dst)
    np.testing.assert_allclose(sim.matrix, np.hstack([scale * rot, trans[:, None]]), atol=1e-9)
    assert np.linalg.det(sim.linear) >= 0.0  # a proper rotation, never a reflection


def test_apply_inverse_compose_and_matrix_agree():
    a = Similarity(1.5, 0.4, (2.0, -3.0))
    b = Similarity(0.5, -1.1, (10.0, 7.0))
    pts = np.random.default_rng(1).normal(size=(3, 4, 2)) * 50
    assert a(pts).shape == pts.shape
    np.testing.assert_allclose(a(pts), pts @ a.matrix[:, :2].T + a.matrix[:, 2], atol=1e-12)
    np.testing.assert_allclose(a.inverse()(a(pts)), pts, atol=1e-10)
    np.testing.assert_allclose(a.compose(b)(pts), a(b(pts)), atol=1e-10)
    assert Similarity.identity().matrix.tolist() == np.eye(2, 3).tolist()
    assert Similarity(2, 0, [1, 2]) == Similarity(2.0, 0.0, (1.0, 2.0))  # values, hashable
    assert hash(Similarity.identity()) == hash(Similarity())


@pytest.mark.parametrize(
    ("src", "dst", "match"),
    [
        (np.zeros((1, 2)), np.zeros((1, 2)), r"at least 2 points, got 1"),
        (np.zeros((3, 2)), np.zeros((4, 2)), r"src and dst must be \(p, 2\) arrays"),
        (np.zeros((3, 3)), np.zeros((3, 3)), r"src and dst must be \(p, 2\) arrays"),
        (np.full((4, 2), 7.0), np.eye(4, 2), r"src points are all at the same place"),
        ([[0, 0], [1, np.nan]], [[0, 0], [1, 1]], r"src point 1 is NaN or inf"),
        ([[0, 0], [1, 0]], [[0, 0], [np.inf, 1]], r"dst point 1 is NaN or inf"),
    ],
)
def test_from_points_says_what_is_wrong(src, dst, match):
    with pytest.raises(InputError, match=match):
        Similarity.from_points(src, dst)


def test_bad_parameters_and_no_inverse():
    with pytest.raises(InputError, match=r"scale must be a finite number >= 0"):
        Similarity(scale=-1.0)
    with pytest.raises(InputError, match=r"translation must be two finite numbers"):
        Similarity(translation=(1.0, 2.0, 3.0))
    with pytest.raises(InputError, match=r"no inverse"):
        Similarity.from_points([[0, 0], [1, 0]], [[5, 5], [5, 5]]).inverse()
    with pytest.raises(InputError, match=r"points must have shape \(\.\.\., 2\)"):
        Similarity()(np.zeros((4, 3)))


def test_warp_image_takes_a_similarity_only():
    img = np.zeros((8, 8, 3), np.uint8)
    with pytest.raises(InputError, match=r"similarity must be a lipgl.geometry.Similarity"):
        warp_image(img, np.eye(2, 3), (8, 8))
