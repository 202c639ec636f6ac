"""Metrics on constructed cases whose answers are known in closed form."""

import math

import numpy as np
import pytest
from scipy import ndimage

from lipgl.errors import InputError
from lipgl.eval.metrics import (
    correlation,
    darkness_error,
    gmsd,
    gradient_magnitude,
    landmark_rmse,
    luma,
    mean_point_error,
    point_distances,
    points_box,
    polygon_mask,
    psnr,
    sharpness,
    sharpness_ratio,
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


# ---------------------------------------------------------------- blur-aware scores

_MOUTH_BOX = (8, 12, 56, 40)
_INNER_LIP = np.array([[14.0, 26.0], [32.0, 18.0], [50.0, 26.0], [32.0, 34.0]])


def _mouth(shift: int = 0) -> np.ndarray:
    """A drawn open mouth: skin, a dark cavity (the inner-lip diamond), two white teeth."""
    img = np.full((48, 64, 3), (200, 150, 130), np.uint8)
    inside = polygon_mask(_INNER_LIP + [shift, 0], (48, 64))
    img[inside] = (25, 10, 10)
    img[19:24, 26 + shift : 31 + shift] = 245  # teeth: sharp edges inside the cavity
    img[19:24, 33 + shift : 38 + shift] = 245
    return img


def _blurred(img: np.ndarray, sigma: float) -> np.ndarray:
    out = ndimage.gaussian_filter(img.astype(float), sigma=(sigma, sigma, 0))
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


def test_luma_and_gradient_magnitude_of_known_images():
    assert luma(np.full((2, 2, 3), (100, 100, 100), np.uint8)) == pytest.approx(
        np.full((2, 2), 100)
    )
    assert luma(np.array([[[255, 0, 0]]], np.uint8))[0, 0] == pytest.approx(0.299 * 255)
    step = np.zeros((9, 9))
    step[:, 5:] = 90.0
    g = gradient_magnitude(step)
    # Prewitt / 3 on a step of 90: the central difference, 90 on the two columns beside it
    assert g[4, 4] == pytest.approx(90.0) and g[4, 5] == pytest.approx(90.0)
    assert g[4, 0] == 0.0 and g[4, 8] == 0.0


def test_identical_images_score_perfect():
    img = _mouth()
    assert gmsd(img, img) == 0.0
    assert gmsd(img, img, box=_MOUTH_BOX) == 0.0
    assert sharpness_ratio(img, img, box=_MOUTH_BOX) == pytest.approx(1.0)
    assert darkness_error(img, img, _INNER_LIP) == 0.0


def test_blur_scores_worse_the_more_it_blurs():
    sharp = _mouth()
    soft, softer = _blurred(sharp, 1.0), _blurred(sharp, 2.0)
    assert (
        sharpness(softer, _MOUTH_BOX) < sharpness(soft, _MOUTH_BOX) < sharpness(sharp, _MOUTH_BOX)
    )
    assert sharpness_ratio(softer, sharp, _MOUTH_BOX) < sharpness_ratio(soft, sharp, _MOUTH_BOX)
    assert sharpness_ratio(soft, sharp, _MOUTH_BOX) < 0.85
    assert 0.0 < gmsd(soft, sharp, _MOUTH_BOX) < gmsd(softer, sharp, _MOUTH_BOX)
    # blur greys the cavity between the teeth and the lips
    assert 0.0 < darkness_error(soft, sharp, _INNER_LIP) < darkness_error(softer, sharp, _INNER_LIP)


def test_shifted_mouth_scores_worse():
    real = _mouth()
    shifted = _mouth(shift=3)
    assert gmsd(shifted, real, _MOUTH_BOX) > 0.05
    assert gmsd(shifted, real, _MOUTH_BOX) > gmsd(_mouth(shift=1), real, _MOUTH_BOX)
    assert darkness_error(shifted, real, _INNER_LIP) > 5.0
    # equally sharp, just in the wrong place: the sharpness ratio alone cannot tell
    assert sharpness_ratio(shifted, real, _MOUTH_BOX) == pytest.approx(1.0, abs=0.05)


def test_blending_two_mouths_loses_to_the_right_one_on_gmsd_not_on_psnr():
    # The case: the average of two disagreeing mouths beats a sharp but shifted
    # one on PSNR; GMSD and the sharpness ratio see the blend's double, softened edges.
    real = _mouth()
    other = _mouth(shift=4)
    blend = ((real.astype(float) + other) / 2).round().astype(np.uint8)
    near_miss = _mouth(shift=1)
    assert gmsd(near_miss, real, _MOUTH_BOX) < gmsd(blend, real, _MOUTH_BOX)
    assert sharpness_ratio(_blurred(blend, 1.0), real, _MOUTH_BOX) < 0.85


def test_polygon_mask_tests_pixel_centres():
    square = np.array([[2.0, 1.0], [6.0, 1.0], [6.0, 4.0], [2.0, 4.0]])
    mask = polygon_mask(square, (8, 10))
    # centres (c + 0.5, r + 0.5) with 2 < x < 6 and 1 < y < 4: columns 2..5, rows 1..3
    expected = np.zeros((8, 10), bool)
    expected[1:4, 2:6] = True
    assert np.array_equal(mask, expected)
    # off the image: empty, not an error
    assert not polygon_mask(square + 100, (8, 10)).any()
    with pytest.raises(InputError, match="at least 3"):
        polygon_mask(square[:2], (8, 10))


def test_darkness_error_is_nan_for_a_closed_mouth():
    img = _mouth()
    closed = np.array([[14.0, 26.0], [32.0, 25.8], [50.0, 26.0], [32.0, 26.2]])
    assert math.isnan(darkness_error(img, 255 - img, closed))
    # a grey cavity (the symptom) is its grey-level difference, on the real contour
    grey = img.copy()
    grey[polygon_mask(_INNER_LIP, (48, 64))] = 100
    inside = polygon_mask(_INNER_LIP, (48, 64))
    expected = np.abs(luma(grey)[inside] - luma(img)[inside]).mean()
    assert darkness_error(grey, img, _INNER_LIP) == pytest.approx(expected)
    assert expected > 40


def test_sharpness_ratio_of_a_flat_real_box_is_nan():
    flat = np.full((20, 20, 3), 90, np.uint8)
    assert sharpness(flat) == 0.0
    assert math.isnan(sharpness_ratio(_image(8, (20, 20, 3)), flat))
