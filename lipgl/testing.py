"""Face-like synthetic shapes and base sets, for tests, benchmarks and experiments.

A user checking an installation, a benchmark script and the test suite all need
the same thing: a deterministic base set that behaves like a face without any
image data. The shapes mimic the paper's setting: an outer and an inner lip contour whose
opening and width change with the vowel (A I U E O and closed mouth N), plus
fixed face points (eyes, nose, jaw) that are the same in every base, inside a
256 x 256 frame. Everything is deterministic for a given seed.

Point layout for ``n`` points (``n >= 24``):

- ``0 .. 11``  outer lip contour, clockwise as seen on screen (y points down)
  from the right mouth corner (index 0): bottom middle 3, left corner 6, top middle 9;
- ``12 .. 19`` inner lip contour, same order (right corner 12, bottom 14,
  left corner 16, top 18);
- ``20 .. n-1`` fixed face points on an oval around the face.
"""

from __future__ import annotations

import numpy as np

from lipgl.model.baseset import BaseSet

__all__ = [
    "FRAME",
    "N_OUTER",
    "N_INNER",
    "N_LIPS",
    "VOWELS",
    "LIP_INDICES",
    "mouth_shape",
    "fixed_points",
    "face_shapes",
    "base_labels",
    "smooth_images",
    "tiny_baseset",
    "scale_shapes",
    "synthetic_baseset",
]

FRAME = 256.0
N_OUTER = 12
N_INNER = 8
N_LIPS = N_OUTER + N_INNER
VOWELS = ("A", "I", "U", "E", "O", "N")

# 10 points spread over both lip contours (the paper tracks 10 of 32 points):
# six on the outer contour (both corners, two above, two below), four on the inner.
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


def mouth_shape(opening: float, half_width: float, asym: float = 0.0) -> np.ndarray:
    """Lip contours for one mouth.

    Parameters
    ----------
    opening : float
        Gap between the inner lips in pixels (> 0 keeps inner triangles non-degenerate).
    half_width : float
        Half the distance between the outer mouth corners in pixels.
    asym : float
        Vertical offset of the left corner relative to the right, in pixels.

    Returns
    -------
    (20, 2) float64
        Outer contour (12 points) then inner contour (8 points).
    """
    cx, cy = _MOUTH_CENTRE
    t_out = 2.0 * np.pi * np.arange(N_OUTER) / N_OUTER
    # y points down, so sin > 0 is below the centre: right, bottom, left, top.
    s, c = np.sin(t_out), np.cos(t_out)
    upper, lower = 9.0 + opening / 2.0, 11.0 + opening / 2.0
    outer = np.stack(
        [cx + half_width * c, cy + s * np.where(s > 0, lower, upper) + asym * (c < 0) * -c],
        axis=1,
    )
    t_in = 2.0 * np.pi * np.arange(N_INNER) / N_INNER
    s, c = np.sin(t_in), np.cos(t_in)
    inner = np.stack(
        [cx + 0.72 * half_width * c, cy + s * opening / 2.0 + asym * (c < 0) * -c], axis=1
    )
    return np.concatenate([outer, inner], axis=0)


def fixed_points(count: int) -> np.ndarray:
    """``count`` face points on an oval around the mouth, the same in every base.

    Returns
    -------
    (count, 2) float64
    """
    t = 2.0 * np.pi * (np.arange(count) + 0.25) / count
    return np.stack([128.0 + 96.0 * np.cos(t), 120.0 + 108.0 * np.sin(t)], axis=1)


def face_shapes(m: int = 6, n: int = 32, seed: int = 0) -> np.ndarray:
    """Face-like base shapes in a 256 x 256 frame.

    The first six bases are the vowels A I U E O N; further bases (m > 6) are
    random mouths in the same range. Each base gets small random changes of its
    mouth parameters and 0.3 px of jitter on every lip point, so the shapes are
    linearly independent (as real annotations are).

    Parameters
    ----------
    m : int
        Number of bases (>= 2).
    n : int
        Number of points (>= 24): 20 lip points then ``n - 20`` fixed face points.
    seed : int
        Seed of the random changes.

    Returns
    -------
    (m, n, 2) float64
    """
    if n < N_LIPS + 4:
        raise ValueError(f"face_shapes needs n >= {N_LIPS + 4}, got {n}")
    rng = np.random.default_rng(seed)
    face = fixed_points(n - N_LIPS)
    shapes = np.empty((m, n, 2))
    for j in range(m):
        if j < len(VOWELS):
            opening, half_width = _MOUTHS[VOWELS[j]]
        else:
            opening, half_width = rng.uniform(1.5, 22.0), rng.uniform(20.0, 36.0)
        opening = max(1.0, opening + rng.normal(0.0, 0.5))
        half_width += rng.normal(0.0, 0.5)
        lips = mouth_shape(opening, half_width, asym=rng.normal(0.0, 1.0))
        lips += rng.normal(0.0, 0.3, size=lips.shape)
        shapes[j, :N_LIPS] = lips
        shapes[j, N_LIPS:] = face
    return shapes


def base_labels(m: int) -> tuple[str, ...]:
    """The vowel labels for the first six bases, then ``B6``, ``B7``, ..."""
    return tuple(VOWELS[j] if j < len(VOWELS) else f"B{j}" for j in range(m))


def smooth_images(m: int, size: tuple[int, int], seed: int = 0, detail: float = 0.0) -> np.ndarray:
    """Smooth, distinct RGB images (sums of a few low-frequency waves).

    Parameters
    ----------
    m : int
        Number of images.
    size : (W, H)
        Image size in pixels.
    seed : int
        Seed of the waves (and of the detail).
    detail : float
        Standard deviation (grey levels) of per-pixel noise added on top, so that
        samplers and encoders see fine texture (0: none).

    Returns
    -------
    (m, H, W, 3) uint8
    """
    width, height = size
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float64)
    xx, yy = (xx + 0.5) / width, (yy + 0.5) / height
    images = np.empty((m, height, width, 3), dtype=np.uint8)
    for j in range(m):
        img = np.full((height, width, 3), 128.0)
        for _ in range(3):
            fx, fy = rng.uniform(0.5, 3.0, size=2)
            phase = rng.uniform(0.0, 2.0 * np.pi, size=3)
            wave = 2.0 * np.pi * (fx * xx + fy * yy)
            img += 30.0 * np.sin(wave[..., None] + phase)
        if detail > 0:
            img += rng.normal(0.0, detail, size=(height, width, 1))
        images[j] = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    return images


def tiny_baseset(
    m: int = 6, size: tuple[int, int] = (64, 64), n: int = 32, seed: int = 0
) -> BaseSet:
    """A small BaseSet: smooth images and the face shapes scaled to ``size``.

    Parameters
    ----------
    m : int
        Number of bases.
    size : (W, H)
        Image size in pixels.
    n : int
        Number of points (>= 24).
    seed : int
        Seed for shapes and images.
    """
    width, height = size
    points = face_shapes(m, n, seed) * np.array([width / FRAME, height / FRAME])
    return BaseSet(smooth_images(m, size, seed), points, base_labels(m))


def scale_shapes(shapes: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Scale shapes drawn in the 256 x 256 frame to a (W, H) image, keeping the aspect.

    The face is scaled by ``min(W, H) / 256`` and centred, as a face in a wide
    video frame would be.

    Returns
    -------
    (..., n, 2) float64
    """
    width, height = size
    scale = min(width, height) / FRAME
    offset = np.array([(width - FRAME * scale) / 2.0, (height - FRAME * scale) / 2.0])
    return np.asarray(shapes, dtype=np.float64) * scale + offset


def synthetic_baseset(
    size: tuple[int, int], m: int = 6, n: int = 32, seed: int = 0, detail: float = 4.0
) -> BaseSet:
    """A face-like BaseSet at any ``size`` (W, H), the face centred with its aspect kept.

    Unlike :func:`tiny_baseset` (which stretches the 256 x 256 layout to the
    frame), this is what a face in a video frame of that size looks like; the
    images carry fine ``detail`` so samplers and encoders have texture to work on.
    """
    points = scale_shapes(face_shapes(m, n, seed), size)
    return BaseSet(smooth_images(m, size, seed, detail=detail), points, base_labels(m))
