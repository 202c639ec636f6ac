"""Objective evaluation: landmark errors, PSNR, SSIM, mouth boxes, correlation.

The paper's discussion asks for "objective evaluation methods ... such as
calculating the errors of 2D coordinates of feature points between the
synthesized views and real conversational image sequence"; these are plain
functions over numpy arrays used by :mod:`lipgl.eval.run`.

Conventions: points are (..., n, 2) float (x, y) pixels; images are (H, W, 3)
uint8 (or float in [0, 255]); a box is ``(x0, y0, x1, y1)`` in integer pixel
columns/rows, half-open, so ``image[y0:y1, x0:x1]`` is the region.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from lipgl.errors import InputError

__all__ = [
    "point_distances",
    "mean_point_error",
    "landmark_rmse",
    "psnr",
    "ssim",
    "points_box",
    "correlation",
]


def _as_points(a: np.ndarray, name: str) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if a.ndim < 2 or a.shape[-1] != 2:
        raise InputError(f"{name} must be an (..., n, 2) array of points, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name} contains NaN or infinite coordinates")
    return a


def _pair(pred, true, indices) -> tuple[np.ndarray, np.ndarray]:
    pred = _as_points(pred, "pred")
    true = _as_points(true, "true")
    if pred.shape != true.shape:
        raise InputError(
            f"pred and true points differ in shape: {pred.shape} vs {true.shape}; "
            "compare the same points of the same frames"
        )
    if indices is not None:
        idx = np.asarray(indices, dtype=np.int64)
        n = pred.shape[-2]
        if idx.size == 0 or idx.min() < 0 or idx.max() >= n:
            raise InputError(f"point indices {idx.tolist()} out of range for {n} points")
        pred, true = pred[..., idx, :], true[..., idx, :]
    return pred, true


def point_distances(pred: np.ndarray, true: np.ndarray, indices=None) -> np.ndarray:
    """Euclidean distance of each point to its reference.

    Parameters
    ----------
    pred, true : (..., n, 2) float
        Points to compare (same shape).
    indices : sequence of int or None
        Compare only these points.

    Returns
    -------
    (..., p) float64 distances in the points' units (px).
    """
    pred, true = _pair(pred, true, indices)
    return np.linalg.norm(pred - true, axis=-1)


def mean_point_error(pred: np.ndarray, true: np.ndarray, indices=None, norm=None) -> float:
    """Mean Euclidean point-to-point error over all points (and frames).

    Parameters
    ----------
    pred, true : (..., n, 2) float
    indices : sequence of int or None
        Compare only these points.
    norm : float or (...) float or None
        Divide each frame's distances by this (e.g. the inter-ocular distance).

    Returns
    -------
    float
    """
    d = point_distances(pred, true, indices)
    if norm is not None:
        norm = np.asarray(norm, dtype=np.float64)
        if np.any(norm <= 0):
            raise InputError("normalising distance must be positive")
        d = d / norm[..., None]
    return float(d.mean())


def landmark_rmse(pred: np.ndarray, true: np.ndarray, indices=None) -> float:
    """Root mean square point-to-point distance (px).

    Parameters
    ----------
    pred, true : (..., n, 2) float
    indices : sequence of int or None

    Returns
    -------
    float: ``sqrt(mean(|pred_i - true_i|^2))``.
    """
    d = point_distances(pred, true, indices)
    return float(np.sqrt(np.mean(d**2)))


def _as_image(a: np.ndarray, name: str) -> np.ndarray:
    a = np.asarray(a)
    if a.ndim not in (2, 3):
        raise InputError(f"{name} must be an (H, W, 3) or (H, W) image, got shape {a.shape}")
    return a.astype(np.float64)


def _crop_pair(a, b, box):
    a = _as_image(a, "image a")
    b = _as_image(b, "image b")
    if a.shape != b.shape:
        raise InputError(f"images differ in shape: {a.shape} vs {b.shape}")
    if box is not None:
        x0, y0, x1, y1 = (int(v) for v in box)
        if not (0 <= x0 < x1 <= a.shape[1] and 0 <= y0 < y1 <= a.shape[0]):
            raise InputError(f"box {box} is empty or outside the {a.shape[1]}x{a.shape[0]} image")
        a, b = a[y0:y1, x0:x1], b[y0:y1, x0:x1]
    return a, b


def psnr(a: np.ndarray, b: np.ndarray, box=None, data_range: float = 255.0) -> float:
    """Peak signal-to-noise ratio in dB; ``inf`` for identical images.

    Parameters
    ----------
    a, b : (H, W, 3) or (H, W) uint8 or float
    box : (x0, y0, x1, y1) or None
        Compare only this region.
    data_range : float
        Peak value (255 for uint8).

    Returns
    -------
    float: ``10 log10(data_range^2 / MSE)``.
    """
    a, b = _crop_pair(a, b, box)
    mse = float(np.mean((a - b) ** 2))
    if mse == 0.0:
        return math.inf
    return 10.0 * math.log10(data_range**2 / mse)


def ssim(a: np.ndarray, b: np.ndarray, box=None, data_range: float = 255.0) -> float:
    """Structural similarity (Wang et al. 2004), mean over pixels and channels.

    Gaussian window with sigma 1.5, K1 = 0.01, K2 = 0.03, population
    (co)variances; the same definition as scikit-image's
    ``structural_similarity(..., gaussian_weights=True, sigma=1.5,
    use_sample_covariance=False)``, with the border of 3 sigma cropped.

    Parameters
    ----------
    a, b : (H, W, 3) or (H, W) uint8 or float
    box : (x0, y0, x1, y1) or None
        Compare only this region (the window does not see outside it).
    data_range : float

    Returns
    -------
    float in [-1, 1]; 1 for identical images.
    """
    a, b = _crop_pair(a, b, box)
    if a.ndim == 2:
        a, b = a[..., None], b[..., None]
    sigma = 1.5
    truncate = 3.5
    radius = int(truncate * sigma + 0.5)
    if min(a.shape[0], a.shape[1]) < 2 * radius + 1:
        raise InputError(
            f"region {a.shape[1]}x{a.shape[0]} is too small for SSIM (needs at least "
            f"{2 * radius + 1} px a side); use a larger box"
        )
    c1 = (0.01 * data_range) ** 2
    c2 = (0.03 * data_range) ** 2
    values = []
    for ch in range(a.shape[2]):
        x, y = a[..., ch], b[..., ch]

        def blur(img):
            return ndimage.gaussian_filter(img, sigma=sigma, truncate=truncate, mode="reflect")

        mx, my = blur(x), blur(y)
        vx = blur(x * x) - mx * mx
        vy = blur(y * y) - my * my
        cxy = blur(x * y) - mx * my
        s = ((2 * mx * my + c1) * (2 * cxy + c2)) / ((mx * mx + my * my + c1) * (vx + vy + c2))
        values.append(s[radius:-radius, radius:-radius].mean())
    return float(np.mean(values))


def points_box(
    points: np.ndarray, size: tuple[int, int], pad: float = 0.25, min_side: int = 16
) -> tuple[int, int, int, int]:
    """Integer box around points, padded and clipped to the image.

    Parameters
    ----------
    points : (p, 2) float
        E.g. the mouth landmarks of the real frame.
    size : (W, H)
        Image size.
    pad : float
        Padding on each side as a fraction of the points' larger extent.
    min_side : int
        The box is grown (about its centre) to at least this many pixels a side.

    Returns
    -------
    (x0, y0, x1, y1) ints, half-open.
    """
    pts = _as_points(points, "points").reshape(-1, 2)
    width, height = int(size[0]), int(size[1])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    extent = float(max(hi - lo))
    lo = lo - pad * extent
    hi = hi + pad * extent
    centre = (lo + hi) / 2
    half = np.maximum((hi - lo) / 2, min_side / 2)
    lo, hi = centre - half, centre + half
    x0 = int(np.clip(np.floor(lo[0]), 0, width - 1))
    y0 = int(np.clip(np.floor(lo[1]), 0, height - 1))
    x1 = int(np.clip(np.ceil(hi[0]), x0 + 1, width))
    y1 = int(np.clip(np.ceil(hi[1]), y0 + 1, height))
    return x0, y0, x1, y1


def correlation(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson correlation of two signals over time (e.g. mouth openings).

    Parameters
    ----------
    a, b : (T,) float

    Returns
    -------
    float in [-1, 1]; NaN when either signal is constant (undefined).
    """
    a = np.asarray(a, dtype=np.float64).ravel()
    b = np.asarray(b, dtype=np.float64).ravel()
    if a.shape != b.shape or a.size < 2:
        raise InputError(
            f"correlation needs two signals of the same length >= 2, got {a.size} and {b.size}"
        )
    a = a - a.mean()
    b = b - b.mean()
    denom = math.sqrt(float(a @ a) * float(b @ b))
    if denom == 0.0:
        return math.nan
    return float(a @ b) / denom
