"""Pasting a rendered region into a footage frame: colour match, then feathered blend.

Every pixel outside the region's read-back box is left as it was, and so is every
pixel inside it whose alpha is 0 (the blend is ``f + a * (r - f)``, exactly ``f``
for ``a = 0``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["colour_offset", "composite"]


def colour_offset(
    rgba: np.ndarray, footage: np.ndarray, low: int = 1, high: int = 160
) -> np.ndarray:
    """Per-channel offset that makes the rendered feather band match the footage under it.

    The band (alpha in ``[low, high]`` of 255) lies where the rendered region
    meets the footage; the offset is the mean of ``footage - rendered`` there, so
    lighting and white balance that differ between the bases and this frame do
    not show as a seam.

    Parameters
    ----------
    rgba : (h, w, 4) uint8
        The rendered box.
    footage : (h, w, 3) uint8
        The footage frame's same box.

    Returns
    -------
    (3,) float32
        Zero when the band is empty.
    """
    # Every other row and column: a mean over thousands of pixels needs no more, and the
    # offset is taken every frame.
    a = rgba[::2, ::2, 3]
    band = (a >= low) & (a <= high)
    if not band.any():
        return np.zeros(3, dtype=np.float32)
    foot = footage[::2, ::2][band].astype(np.float32)
    diff = foot - rgba[::2, ::2, :3][band].astype(np.float32)
    return diff.mean(axis=0)


def composite(
    frame: np.ndarray, rgba: np.ndarray, box: tuple[int, int, int, int], offset=None
) -> np.ndarray:
    """Blend a rendered box into ``frame`` in place, with its alpha.

    Parameters
    ----------
    frame : (H, W, 3) uint8
        The footage frame; changed in place inside ``box`` only.
    rgba : (h, w, 4) uint8
        The rendered region (``Renderer.render_region``).
    box : (x0, y0, x1, y1)
        Where ``rgba`` lies in ``frame``.
    offset : (3,) float, optional
        Colour offset added to the rendered colours (:func:`colour_offset`).

    Returns
    -------
    (H, W, 3) uint8
        ``frame``.
    """
    x0, y0, x1, y1 = box
    if x1 <= x0 or y1 <= y0:
        return frame
    target = frame[y0:y1, x0:x1]
    # Rows without any alpha are skipped (the box's corners outside the region).
    rows = np.flatnonzero(rgba[..., 3].any(axis=1))
    if rows.size == 0:
        return frame
    r0, r1 = int(rows[0]), int(rows[-1]) + 1
    target = target[r0:r1]
    a = rgba[r0:r1, :, 3:4].astype(np.float32)
    a *= np.float32(1.0 / 255.0)
    out = np.subtract(rgba[r0:r1, :, :3], target, dtype=np.float32)
    if offset is not None:
        out += np.asarray(offset, dtype=np.float32)
    out *= a
    out += target
    out += np.float32(0.5)  # round half up, then truncate: one pass instead of rint
    np.clip(out, 0.0, 255.0, out=out)
    # Where alpha is 0 this is f + 0.5 truncated, f exactly: those pixels stay.
    target[...] = out.astype(np.uint8)
    return frame
