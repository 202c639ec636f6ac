"""Metrics on constructed cases whose answers are known in closed form."""

import math

import numpy as np
import pytest

from lipgl.errors import InputError
from lipgl.eval.metrics import (
    correlation,
    landmark_rmse,
    mean_point_error,
    point_distances,
    points_box,
    psnr,
    ssim,
)


def _image(seed=0, shape=(48, 64, 3)):
    return np.random.default_rng(seed).integers(0, 256, shape).astype(np.uint8)


def test_identical_frames_zero_error_infinite_psnr_ssim_one():
    img = _image()
    pts = np.random.default_rng(1).uniform(0, 60, (5, 20, 2))
    assert mean_point_error(pts, pts) == 0.0
    assert landmark_rmse(pts, pts) == 0.0
    assert psnr(img, img) == math.inf
    assert ssim(img, img) == pytest.approx(1.0, abs=1e-12)


def test_known_shift_gives_known_error():
    pts = np.random.default_rng(2).uniform(0, 100, (3, 10, 2))
    shifted = pts + np.array([3.0, 4.0])
    assert mean_point_error(shifted, pts) == pytest.approx(5.0)
    assert landmark_rmse(shifted, pts) == pytest.approx(5.0)
    # normalised by an inter-ocular distance of 50 px per frame
    assert mean_point_error(shifted, pts, norm=np.full(3, 50.0)) == pytest.approx(0.1)


def test_indices_select_points():
    pts = np.zeros((4, 2))
    moved = pts.copy()
    moved[2] = [6.0, 8.0]
    assert point_distances(moved, pts).tolist() == [0, 0, 10, 0]
    assert mean_point_error(moved, pts, indices=[2]) == pytest.approx(10.0)
    assert mean_point_error(moved, pts, indices=[0, 1]) == 0.0
    with pytest.raises(InputError, match="out of range"):
        mean_point_error(moved, pts, indices=[7])


def test_shape_mismatch_is_a_clear_error():
    with pytest.raises(InputError, match="differ in shape"):
        mean_point_error(np.zeros((3, 2)), np.zeros((4, 2)))
    with pytest.raises(InputError, match="differ in shape"):
        psnr(np.zeros((4, 4, 3)), np.zeros((4, 5, 3)))


def test_known_constant_error_gives_expected_psnr():
    # every pixel off by exactly 5 grey levels: MSE = 25
    a = np.full((32, 32, 3), 100, np.uint8)
    b = a + 5
    assert psnr(a, b) == pytest.approx(10 * math.log10(255**2 / 25))


def test_known_noise_level_gives_expected_psnr():
    rng = np.random.default_rng(3)
    a = np.full((256, 256, 3), 128.0)
    sigma = 8.0
    b = a + rng.normal(0.0, sigma, a.shape)
    # PSNR of Gaussian noise with std sigma is 20 log10(255 / sigma), within sampling error
    assert psnr(a, b) == pytest.approx(20 * math.log10(255 / sigma), abs=0.05)


def test_psnr_box_only_sees_the_region():
    a = _image(4)
    b = a.copy()
    b[:10] = 0  # damage outside the box
    assert psnr(a, b, box=(0, 20, 64, 48)) == math.inf
    assert psnr(a, b) < 20
    with pytest.raises(InputError, match="box"):
        psnr(a, b, box=(10, 10, 10, 20))


def test_ssim_matches_scikit_image():
    metrics = pytest.importorskip("skimage.metrics")
    a = _image(5)
    rng = np.random.default_rng(6)
    b = np.clip(a + rng.normal(0, 25, a.shape), 0, 255).astype(np.uint8)
    expected = metrics.structural_similarity(
        a,
        b,
        gaussian_weights=True,
        sigma=1.5,
        use_sample_covariance=False,
        channel_axis=2,
        data_range=255,
    )
    assert ssim(a, b) == pytest.approx(expected, abs=1e-9)
    assert ssim(a, b) < 0.99


def test_ssim_drops_with_structure_change():
    a = _image(7)
    assert ssim(a, 255 - a) < 0


def test_points_box_pads_and_clips():
    pts = np.array([[10.0, 20.0], [30.0, 30.0]])
    assert points_box(pts, (100, 100), pad=0.0, min_side=0) == (10, 20, 30, 30)
    # a box thinner than min_side grows about its centre (y 20..30 -> 17..33)
    assert points_box(pts, (100, 100), pad=0.0, min_side=16) == (10, 17, 30, 33)
    # extent 20 px, 25 % pad = 5 px on each side
    assert points_box(pts, (100, 100), pad=0.25) == (5, 15, 35, 35)
    # clipped to the image
    assert points_box(pts, (32, 32), pad=0.5) == (0, 10, 32, 32)


def test_correlation():
    t = np.linspace(0, 6, 50)
    assert correlation(np.sin(t), 3 * np.sin(t) + 2) == pytest.approx(1.0)
    assert correlation(np.sin(t), -np.sin(t)) == pytest.approx(-1.0)
    assert math.isnan(correlation(np.ones(5), np.arange(5)))
    with pytest.raises(InputError):
        correlation(np.ones(5), np.ones(4))
