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

    ``out = (f * (255 - a) + c * a + 127) // 255`` per channel, in 16-bit
    integers, where ``c`` is the rendered colour plus the rounded ``offset``,
    clipped to 0..255: exactly ``f`` where ``a = 0`` and ``c`` where ``a = 255``.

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
    # Only the rows and columns with some alpha (the box's corners lie outside the region).
    alpha = rgba[..., 3]
    rows = np.flatnonzero(alpha.any(axis=1))
    if rows.size == 0:
        return frame
    cols = np.flatnonzero(alpha.any(axis=0))
    r0, r1, c0, c1 = int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1
    h, w = r1 - r0, c1 - c0
    # Every array (h, 3w), channels side by side: numpy's loops then run over whole rows
    # (an (h, w, 1) alpha broadcast over 3 channels runs them 3 elements at a time).
    target = frame[y0 + r0 : y0 + r1, x0 + c0 : x0 + c1].reshape(h, 3 * w)
    a = np.repeat(alpha[r0:r1, c0:c1], 3, axis=1).astype(np.uint16)
    colour = rgba[r0:r1, c0:c1, :3].reshape(h, 3 * w)
    if offset is not None:
        shift = np.rint(np.asarray(offset, dtype=np.float32)).astype(np.int16)
        shifted = colour.astype(np.int16)
        shifted += np.tile(shift, w)
        np.clip(shifted, 0, 255, out=shifted)
        c = shifted.view(np.uint16)
    else:
        c = colour.astype(np.uint16)
    # At most 255 * 255 + 127 + 254 + 1 before the shift: no overflow in 16 bits.
    c *= a
    np.subtract(255, a, out=a)
    out = target.astype(np.uint16)
    out *= a
    out += c
    out += 127
    # x // 255 == (x + 1 + (x >> 8)) >> 8 for 0 <= x < 65535 (no division).
    np.right_shift(out, 8, out=c)
    out += c
    out += 1
    out >>= 8
    target[...] = out
    return frame
