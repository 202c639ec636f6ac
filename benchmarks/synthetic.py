"""Shape sequences and tracks for the benchmarks, over lipgl's synthetic faces.

The base sets come from :mod:`lipgl.testing` (installed with lipgl, so the
scripts run from a fresh virtual environment with only ``pip install '.[bench]'``);
this module adds what only the benchmarks need: shapes that change every frame,
Fig. 1-style weights that keep every base in play, and a track of lip points.
"""

from __future__ import annotations

import numpy as np

from lipgl.testing import LIP_INDICES, synthetic_baseset  # noqa: F401  (re-exported)


def shape_sequence(base_points: np.ndarray, frames: int, step: float = 0.37) -> np.ndarray:
    """Shapes that move through the bases, a different one every frame.

    Frame i interpolates linearly between base ``floor(i * step) % m`` and the next
    one, so the mesh changes every frame (no cached result can be reused).

    Parameters
    ----------
    base_points : (m, n, 2) float
    frames : int
    step : float
        Progress along the base cycle per frame, in bases.

    Returns
    -------
    (frames, n, 2) float64
    """
    m = base_points.shape[0]
    pos = np.arange(frames) * step
    a = np.floor(pos).astype(np.int64) % m
    b = (a + 1) % m
    s = (pos - np.floor(pos))[:, None, None]
    return (1.0 - s) * base_points[a] + s * base_points[b]


def inverse_distance_weights(shape: np.ndarray, base_points: np.ndarray) -> np.ndarray:
    """Texture weights inverse to the distance from ``shape`` to each base (Fig. 1 style).

    All weights are positive, so no method can skip a base: every benchmarked
    method blends all m layers.

    Parameters
    ----------
    shape : (n, 2) float
    base_points : (m, n, 2) float

    Returns
    -------
    (m,) float64, summing to 1
    """
    d = np.sqrt(((base_points - shape[None]) ** 2).sum(axis=(1, 2)))
    w = 1.0 / (d + 1e-3 * (1.0 + d.max()))
    return w / w.sum()


def synthetic_track_points(base_points: np.ndarray, frames: int) -> np.ndarray:
    """Lip points of a smooth 'utterance' through the bases, for a track.

    Returns
    -------
    (frames, p, 2) float64
        The :data:`LIP_INDICES` columns of :func:`shape_sequence` with a slow step
        (about 6 frames per base, like speech at 25-30 fps).
    """
    shapes = shape_sequence(base_points, frames, step=1.0 / 6.0)
    return shapes[:, LIP_INDICES]
