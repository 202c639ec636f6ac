"""Three baselines that lipgl's output is measured against (:mod:`lipgl.eval.run`).

All three get exactly what lipgl gets for a frame — the fitted shape and the
texture weights of the paper's Fig. 1 (inverse distance in PC space) — and each
drops one ingredient of the method:

``nearest``
    The nearest base image (largest texture weight, i.e. nearest in PC space),
    shown as it is: no warping, no blending (like switching between stored
    mouth images).
``nearest_warped``
    The same single nearest base, warped to the fitted shape by the same GL
    renderer with a one-hot weight: the paper's "undesirable warping" of Sec. 2.2
    (all texture from one base image).
``dissolve``
    A cross-dissolve of the base images with lipgl's texture weights, without
    warping (blending alone).
"""

from __future__ import annotations

import numpy as np

from lipgl.errors import InputError

#: Baseline names, in table order.
BASELINES = ("nearest", "nearest_warped", "dissolve")


def _weights(weights, m: int) -> np.ndarray:
    w = np.asarray(weights, dtype=np.float64)
    if w.shape != (m,) or not np.all(np.isfinite(w)):
        raise InputError(f"texture weights must be {m} finite numbers, got shape {w.shape}")
    return w


def nearest_base(weights: np.ndarray) -> int:
    """Index of the base with the largest texture weight (the nearest in PC space).

    Parameters
    ----------
    weights : (m,) float
        Texture weights (inverse distance, summing to 1).

    Returns
    -------
    int
    """
    w = np.asarray(weights, dtype=np.float64)
    return int(np.argmax(w))


def nearest_unwarped(baseset, weights: np.ndarray) -> np.ndarray:
    """Baseline 1: the nearest base image as stored.

    Parameters
    ----------
    baseset : BaseSet
    weights : (m,) float

    Returns
    -------
    (H, W, 3) uint8 (a copy of the base image)
    """
    w = _weights(weights, baseset.m)
    return np.array(baseset.images[nearest_base(w)], dtype=np.uint8, copy=True)


def nearest_warped(renderer, points: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Baseline 2: the nearest base alone, warped to the fitted shape.

    Parameters
    ----------
    renderer : lipgl.gl.renderer.Renderer
        The renderer lipgl uses (same mesh, same output size).
    points : (n, 2) float
        The fitted shape, in base-image pixels.
    weights : (m,) float
        Texture weights; only their argmax is used.

    Returns
    -------
    (H, W, 3) uint8
    """
    w = np.asarray(weights, dtype=np.float64)
    one_hot = np.zeros_like(w)
    one_hot[nearest_base(w)] = 1.0
    return renderer.render(points, one_hot)


def cross_dissolve(baseset, weights: np.ndarray) -> np.ndarray:
    """Baseline 3: the base images blended with the texture weights, not warped.

    Parameters
    ----------
    baseset : BaseSet
    weights : (m,) float

    Returns
    -------
    (H, W, 3) uint8, ``round(sum_j w_j B_j)``
    """
    w = _weights(weights, baseset.m)
    blend = np.tensordot(w, baseset.images.astype(np.float64), axes=(0, 0))
    return np.clip(np.rint(blend), 0, 255).astype(np.uint8)
