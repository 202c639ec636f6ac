"""Deterministic face-like base sets and tracks for the benchmarks.

Copied (simplified) from ``tests/faces.py`` so that the benchmark scripts run from a
fresh virtual environment with only ``pip install '.[bench]'``: no import of the test
suite. The shapes mimic the paper's setting: outer and inner lip contours whose
opening and width change with the vowel (A I U E O and closed mouth N), plus fixed
face points on an oval, drawn in a 256 x 256 frame and scaled to any image size.
"""

from __future__ import annotations

import numpy as np

FRAME = 256.0
N_OUTER = 12
N_INNER = 8
N_LIPS = N_OUTER + N_INNER
VOWELS = ("A", "I", "U", "E", "O", "N")

#: 10 lip points (6 outer, 4 inner) a sample sequence tracks, as in the paper.
LIP_INDICES = np.array([0, 2, 4, 6, 8, 10, 13, 15, 17, 19], dtype=np.int64)

# (mouth opening, outer half-width) in pixels of the 256 x 256 frame, per vowel.
_MOUTHS = {
    "A": (22.0, 30.0),
    "I": (6.0, 36.0),
    "U": (8.0, 20.0),
    "E": (12.0, 33.0),
    "O": (16.0, 22.0),
    "N": (1.5, 29.0),
}
_MOUTH_CENTRE = (128.0, 168.0)


def mouth_shape(opening: float, half_width: float) -> np.ndarray:
    """Lip contours of one mouth: (20, 2) float64, outer 12 then inner 8 points."""
    cx, cy = _MOUTH_CENTRE
    t = 2.0 * np.pi * np.arange(N_OUTER) / N_OUTER
    s, c = np.sin(t), np.cos(t)
    upper, lower = 9.0 + opening / 2.0, 11.0 + opening / 2.0
    outer = np.stack([cx + half_width * c, cy + s * np.where(s > 0, lower, upper)], axis=1)
    t = 2.0 * np.pi * np.arange(N_INNER) / N_INNER
    s, c = np.sin(t), np.cos(t)
    inner = np.stack([cx + 0.72 * half_width * c, cy + s * opening / 2.0], axis=1)
    return np.concatenate([outer, inner], axis=0)


def face_shapes(m: int = 6, n: int = 32, seed: int = 0) -> np.ndarray:
    """Face-like base shapes in the 256 x 256 frame.

    Returns
    -------
    (m, n, 2) float64
        Base j < 6 is vowel ``VOWELS[j]``; later ones are random mouths. Each gets
        0.3 px of jitter on its lip points so the shapes are linearly independent.
    """
    if m > len(VOWELS):
        raise ValueError(f"the synthetic base set has at most {len(VOWELS)} bases, got m={m}")
    rng = np.random.default_rng(seed)
    t = 2.0 * np.pi * (np.arange(n - N_LIPS) + 0.25) / (n - N_LIPS)
    face = np.stack([128.0 + 96.0 * np.cos(t), 120.0 + 108.0 * np.sin(t)], axis=1)
    shapes = np.empty((m, n, 2))
    for j in range(m):
        lips = mouth_shape(*_MOUTHS[VOWELS[j]])
        lips += rng.normal(0.0, 0.3, size=lips.shape)
        shapes[j, :N_LIPS] = lips
        shapes[j, N_LIPS:] = face
    return shapes


def scale_shapes(shapes: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Scale shapes drawn in the 256 x 256 frame to a (W, H) image, keeping the aspect.

    The face is scaled by ``min(W, H) / 256`` and centred, as a face in a wide video
    frame would be.

    Returns
    -------
    (..., n, 2) float64
    """
    width, height = size
    scale = min(width, height) / FRAME
    offset = np.array([(width - FRAME * scale) / 2.0, (height - FRAME * scale) / 2.0])
    return shapes * scale + offset


def smooth_images(m: int, size: tuple[int, int], seed: int = 0) -> np.ndarray:
    """Smooth, distinct RGB images (sums of low-frequency waves plus fine detail).

    Returns
    -------
    (m, H, W, 3) uint8
    """
    width, height = size
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float32)
    xx, yy = (xx + 0.5) / width, (yy + 0.5) / height
    images = np.empty((m, height, width, 3), dtype=np.uint8)
    for j in range(m):
        img = np.full((height, width, 3), 128.0, dtype=np.float32)
        for _ in range(3):
            fx, fy = rng.uniform(0.5, 3.0, size=2)
            phase = rng.uniform(0.0, 2.0 * np.pi, size=3).astype(np.float32)
            wave = np.float32(2.0 * np.pi) * (np.float32(fx) * xx + np.float32(fy) * yy)
            img += 30.0 * np.sin(wave[..., None] + phase)
        # A little deterministic fine texture so the encoder and samplers see detail.
        img += rng.normal(0.0, 4.0, size=(height, width, 1)).astype(np.float32)
        images[j] = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    return images


def synthetic_baseset(size: tuple[int, int], m: int = 6, n: int = 32, seed: int = 0):
    """A :class:`lipgl.baseset.BaseSet` of m face-like bases at ``size`` (W, H)."""
    from lipgl.baseset import BaseSet

    points = scale_shapes(face_shapes(m, n, seed), size)
    return BaseSet(smooth_images(m, size, seed), points, VOWELS[:m])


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
