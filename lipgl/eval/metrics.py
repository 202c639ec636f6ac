"""Objective evaluation: landmark errors, PSNR, SSIM, blur-aware scores, mouth boxes, correlation.

The paper's discussion asks for "objective evaluation methods ... such as
calculating the errors of 2D coordinates of feature points between the
synthesized views and real conversational image sequence"; these are plain
functions over numpy arrays used by :mod:`lipgl.eval.scoring` and :mod:`lipgl.eval.run`.

Conventions: points are (..., n, 2) float (x, y) pixels; images are (H, W, 3)
uint8 (or float in [0, 255]); a box is ``(x0, y0, x1, y1)`` in integer pixel
columns/rows, half-open, so ``image[y0:y1, x0:x1]`` is the region.

Why blur-aware scores next to PSNR/SSIM: a blend of several base images that
disagree (the mouth cavity dark in one, teeth in another) is their average, and
the mean squared error of an average is never worse than that of a sharp but
slightly wrong guess, so PSNR rewards the blur a viewer sees as a grey, ghosted
mouth. Three scores that blur cannot win:

- :func:`gmsd` (gradient magnitude similarity deviation): the fidelity score
  that ranks methods; blurred edges and misplaced edges both raise it;
- :func:`sharpness` and :func:`sharpness_ratio`: the output's gradient energy
  over the real frame's (1 = as sharp as real), to say *how* blurred;
- :func:`darkness_error`: the luminance error inside the real inner-lip
  contour, where a greyed cavity shows first.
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
    "luma",
    "gradient_magnitude",
    "sharpness",
    "sharpness_ratio",
    "gmsd",
    "polygon_mask",
    "darkness_error",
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


def luma(image: np.ndarray) -> np.ndarray:
    """Grey level (ITU-R BT.601 luma, ``0.299 R + 0.587 G + 0.114 B``) of an image.

    Parameters
    ----------
    image : (H, W, 3) or (H, W) uint8 or float

    Returns
    -------
    (H, W) float64 in the image's range (0..255 for uint8).
    """
    a = _as_image(image, "image")
    if a.ndim == 2:
        return a
    if a.shape[2] != 3:
        raise InputError(f"image must have 3 channels (RGB), got shape {a.shape}")
    return a @ np.array([0.299, 0.587, 0.114])


def _crop(a: np.ndarray, box) -> np.ndarray:
    if box is None:
        return a
    x0, y0, x1, y1 = (int(v) for v in box)
    if not (0 <= x0 < x1 <= a.shape[1] and 0 <= y0 < y1 <= a.shape[0]):
        raise InputError(f"box {box} is empty or outside the {a.shape[1]}x{a.shape[0]} image")
    return a[y0:y1, x0:x1]


def gradient_magnitude(grey: np.ndarray) -> np.ndarray:
    """Gradient magnitude by Prewitt filters (each divided by 3), as GMSD uses.

    Parameters
    ----------
    grey : (H, W) float

    Returns
    -------
    (H, W) float64: ``sqrt(gx^2 + gy^2)``, in grey levels per pixel (a step of
    height h gives h on its edge). The border uses reflected pixels.
    """
    g = np.asarray(grey, dtype=np.float64)
    gx = ndimage.prewitt(g, axis=1, mode="reflect") / 3.0
    gy = ndimage.prewitt(g, axis=0, mode="reflect") / 3.0
    return np.hypot(gx, gy)


def sharpness(image: np.ndarray, box=None) -> float:
    """Gradient energy: the mean squared gradient magnitude of the grey image in a box.

    Blur spreads an edge over more pixels at a lower slope, which lowers the
    *squared* gradient summed over it (a step of height h blurred over s pixels
    keeps ``sum |g| = h`` but ``sum g^2 ~ h^2 / s``), so the energy falls as an
    image is blurred. Gradient energy rather than the variance of the Laplacian:
    a second derivative mostly measures the clips' compression noise and
    grain, while the first follows the edges (lips, teeth, cavity) a viewer
    judges. The gradient is taken on the whole grey image, then cropped, so the
    box's border sees its real neighbours.

    Parameters
    ----------
    image : (H, W, 3) or (H, W) uint8 or float
    box : (x0, y0, x1, y1) or None
        Measure only this region (e.g. the mouth box).

    Returns
    -------
    float >= 0, in (grey levels / px)^2; 0 for a flat image.
    """
    g = _crop(gradient_magnitude(luma(image)), box)
    return float(np.mean(g**2))


def sharpness_ratio(out: np.ndarray, real: np.ndarray, box=None) -> float:
    """:func:`sharpness` of an output over that of the real frame, on the same box.

    1 = as sharp as the real frame; below 1 blurred (0.5: half the gradient
    energy); above 1 more edges than real (noise, ghost edges, a doubled
    contour). Not a fidelity score on its own (a sharp image of the wrong mouth
    scores 1): read it with :func:`gmsd`.

    Parameters
    ----------
    out, real : (H, W, 3) or (H, W), the same shape
    box : (x0, y0, x1, y1) or None

    Returns
    -------
    float >= 0; NaN when the real box is flat (no edges to compare with).
    """
    out_a, real_a = _crop_pair(out, real, None)
    den = sharpness(real_a, box)
    if den == 0.0:
        return math.nan
    return sharpness(out_a, box) / den


def gmsd(a: np.ndarray, b: np.ndarray, box=None, c: float = 170.0) -> float:
    """Gradient magnitude similarity deviation (Xue, Zhang, Mou, Bovik 2014).

    Per pixel, the gradient magnitude similarity of the two grey images,
    ``GMS = (2 m_a m_b + c) / (m_a^2 + m_b^2 + c)`` (1 where the gradients agree,
    near 0 where one image has an edge the other lacks), pooled by its standard
    deviation over the box. It ranks methods where PSNR cannot: blurring an
    edge lowers the GMS along it while flat areas stay at 1, so the deviation
    grows; a sharp edge in the wrong place lowers it on both positions. Neither
    can be won by averaging images. ``c = 170`` is the paper's constant for
    0..255 grey levels; its 2x down-sampling is not done (a mouth box is only a
    few dozen pixels a side, and blur is what it must see).

    Parameters
    ----------
    a, b : (H, W, 3) or (H, W) uint8 or float, the same shape (0..255)
    box : (x0, y0, x1, y1) or None
        Compare only this region (gradients taken on the whole image first).
    c : float
        Stabilising constant.

    Returns
    -------
    float >= 0; 0 for identical images, lower is better (typical distortions
    0.05 to 0.3).
    """
    a, b = _crop_pair(a, b, None)
    ma = _crop(gradient_magnitude(luma(a)), box)
    mb = _crop(gradient_magnitude(luma(b)), box)
    gms = (2.0 * ma * mb + c) / (ma**2 + mb**2 + c)
    return float(np.std(gms))


def polygon_mask(polygon: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Pixels whose centre lies inside a polygon (even-odd rule).

    Parameters
    ----------
    polygon : (p, 2) float
        Vertices in order (x, y) in pixels, e.g. the inner lip contour.
    shape : (H, W)
        The image's rows and columns.

    Returns
    -------
    (H, W) bool; pixel (r, c) is tested at its centre (c + 0.5, r + 0.5).
    """
    poly = _as_points(polygon, "polygon").reshape(-1, 2)
    if poly.shape[0] < 3:
        raise InputError(f"a polygon needs at least 3 points, got {poly.shape[0]}")
    height, width = int(shape[0]), int(shape[1])
    mask = np.zeros((height, width), dtype=bool)
    lo = np.clip(np.floor(poly.min(axis=0)).astype(int), 0, [width, height])
    hi = np.clip(np.ceil(poly.max(axis=0)).astype(int) + 1, 0, [width, height])
    if hi[0] <= lo[0] or hi[1] <= lo[1]:
        return mask
    xs = np.arange(lo[0], hi[0]) + 0.5
    ys = (np.arange(lo[1], hi[1]) + 0.5)[:, None]
    inside = np.zeros((ys.size, xs.size), dtype=bool)
    x0, y0 = poly[:, 0], poly[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    for xa, ya, xb, yb in zip(x0, y0, x1, y1, strict=True):
        if ya == yb:
            continue  # a horizontal edge crosses no horizontal ray
        crosses = (ya > ys) != (yb > ys)  # (rows, 1): the edge spans this row's centre
        x_at = xa + (ys - ya) * (xb - xa) / (yb - ya)
        inside ^= crosses & (xs < x_at)
    mask[lo[1] : hi[1], lo[0] : hi[0]] = inside
    return mask


def darkness_error(
    out: np.ndarray, real: np.ndarray, inner_lip: np.ndarray, min_pixels: int = 12
) -> float:
    """Mean absolute grey-level difference inside the real frame's inner-lip contour.

    The mouth interior (dark cavity, teeth, tongue) is where a blend of bases
    with different openings turns grey or shows ghost teeth; the score is
    measured only there, on the *real* frame's contour, so a method cannot
    avoid it by drawing a smaller mouth.

    Parameters
    ----------
    out, real : (H, W, 3) or (H, W), the same shape
    inner_lip : (p, 2) float
        The real frame's inner lip contour, in order (lipgl scheme ``INNER_LIP``).
    min_pixels : int
        The mouth counts as open when the contour holds at least this many
        pixel centres; below, there is no interior to score.

    Returns
    -------
    float in grey levels (0..255; 0 = the interior's luminance exactly); NaN
    when the mouth is closed.
    """
    out_a, real_a = _crop_pair(out, real, None)
    mask = polygon_mask(inner_lip, out_a.shape[:2])
    if int(mask.sum()) < int(min_pixels):
        return math.nan
    return float(np.mean(np.abs(luma(out_a)[mask] - luma(real_a)[mask])))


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
