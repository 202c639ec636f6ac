"""Plane similarity transforms and image warping, shared by fitting, evaluation and retargeting."""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from lipgl.errors import InputError


def similarity_fit(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Least-squares similarity transform (scale, rotation, translation) taking src to dst.

    Parameters
    ----------
    src, dst : (p, 2) float
        Corresponding points, p >= 2.

    Returns
    -------
    (2, 3) float64 matrix ``M`` with ``dst ~= src @ M[:, :2].T + M[:, 2]``.
    """
    src = np.asarray(src, dtype=np.float64)
    dst = np.asarray(dst, dtype=np.float64)
    if src.shape != dst.shape or src.ndim != 2 or src.shape[1] != 2 or src.shape[0] < 2:
        raise InputError(
            f"similarity_fit needs two (p, 2) arrays of the same shape, p >= 2; got "
            f"{src.shape} and {dst.shape}"
        )
    ms, md = src.mean(axis=0), dst.mean(axis=0)
    s, d = src - ms, dst - md
    var = float((s**2).sum())
    if var == 0.0:
        raise InputError("similarity_fit: the source points all coincide")
    # complex-number form of the 2D similarity: d = z * s with z = a + ib
    a = float((s[:, 0] * d[:, 0] + s[:, 1] * d[:, 1]).sum()) / var
    b = float((s[:, 0] * d[:, 1] - s[:, 1] * d[:, 0]).sum()) / var
    rot = np.array([[a, -b], [b, a]])
    return np.hstack([rot, (md - rot @ ms)[:, None]])


def apply_similarity(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a (2, 3) transform to points (..., 2) -> (..., 2)."""
    points = np.asarray(points, dtype=np.float64)
    return points @ matrix[:, :2].T + matrix[:, 2]


def warp_image(image: np.ndarray, matrix: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Resample an image by a (2, 3) pixel-coordinate transform (bilinear, edge clamp).

    Parameters
    ----------
    image : (H, W, 3) uint8
        Source image; ``matrix`` maps its pixel coordinates to the output's.
    matrix : (2, 3) float
    size : (W_out, H_out)

    Returns
    -------
    (H_out, W_out, 3) uint8
    """
    lin = np.vstack([matrix, [0.0, 0.0, 1.0]])
    inv = np.linalg.inv(lin)
    # lipgl's pixel centres are at +0.5; ndimage samples at integer (row, col), so shift
    # both sides; ndimage wants the output->input map in (row, col) order
    a = inv[:2, :2]
    t = inv[:2, 2]
    # output (x, y) = (c + .5, r + .5) -> input x' = a @ (x, y) + t; input col = x' - .5
    rc_mat = np.array([[a[1, 1], a[1, 0]], [a[0, 1], a[0, 0]]])
    off_xy = a @ np.array([0.5, 0.5]) + t - 0.5
    rc_off = np.array([off_xy[1], off_xy[0]])
    width, height = int(size[0]), int(size[1])
    out = np.empty((height, width, image.shape[2]), dtype=np.uint8)
    for ch in range(image.shape[2]):
        res = ndimage.affine_transform(
            image[..., ch].astype(np.float64),
            rc_mat,
            offset=rc_off,
            output_shape=(height, width),
            order=1,
            mode="nearest",
        )
        out[..., ch] = np.clip(np.rint(res), 0, 255).astype(np.uint8)
    return out

