"""A slow, obviously-correct numpy rasteriser that does what the GL pass should.

Used only by the tests, to check lipgl.gl.renderer.Renderer pixel by pixel. It follows
the GL rules the renderer relies on, one step at a time:

1. Output pixel (row r, column c) is sampled at its centre (c + 0.5, r + 0.5) in
   output pixels, i.e. at ((c + 0.5) * W / W_out, (r + 0.5) * H / H_out) in
   base-image pixels (x right, y down).
2. The pixel belongs to the first triangle of the target mesh whose barycentric
   coordinates there are all >= 0 (GL's fill rule decides pixels exactly on a
   shared edge differently; there are few, and PSNR tolerates them).
3. In base j the pixel maps to the same barycentric combination of that base's
   vertex positions (an affine map per triangle, as GL's linear interpolation of
   texture coordinates gives with w = 1).
4. Base j is sampled bilinearly with GL's texel-centre convention: texel (i, k)
   has its centre at (k + 0.5, i + 0.5), so the sample at (x, y) blends the four
   texels around (x - 0.5, y - 0.5); indices outside the image are clamped (clamp
   to edge).
5. The samples are blended with the weights and converted to UNORM8 the way GL
   converts a fragment colour: round(v * 255) after clamping to [0, 1].

Pixels no triangle covers get ``clear``.
"""

from __future__ import annotations

import numpy as np


def pixel_centres(out_size: tuple[int, int], base_size: tuple[int, int]) -> np.ndarray:
    """Centres of the output pixels in base-image pixels.

    Returns
    -------
    (H_out, W_out, 2) float64
        (x, y) of each output pixel's centre.
    """
    w_out, h_out = out_size
    w, h = base_size
    rows, cols = np.mgrid[0:h_out, 0:w_out].astype(np.float64)
    return np.stack([(cols + 0.5) * w / w_out, (rows + 0.5) * h / h_out], axis=-1)


def barycentric(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Barycentric coordinates of points ``p`` (k, 2) in triangle (a, b, c). Returns (k, 3)."""
    v0, v1, v2 = b - a, c - a, p - a
    den = v0[0] * v1[1] - v1[0] * v0[1]
    l1 = (v2[:, 0] * v1[1] - v1[0] * v2[:, 1]) / den
    l2 = (v0[0] * v2[:, 1] - v2[:, 0] * v0[1]) / den
    return np.stack([1.0 - l1 - l2, l1, l2], axis=1)


def bilinear(image: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Sample ``image`` (H, W, 3) at base-pixel positions ``xy`` (k, 2), GL style.

    Returns
    -------
    (k, 3) float64 in [0, 1]
    """
    h, w = image.shape[:2]
    tex = image.astype(np.float64) / 255.0
    u = xy[:, 0] - 0.5  # texel-centre convention: texel k is centred at k + 0.5
    v = xy[:, 1] - 0.5
    k0 = np.floor(u).astype(np.int64)
    i0 = np.floor(v).astype(np.int64)
    fu = (u - k0)[:, None]
    fv = (v - i0)[:, None]

    def texel(i, k):
        return tex[np.clip(i, 0, h - 1), np.clip(k, 0, w - 1)]  # clamp to edge

    top = texel(i0, k0) * (1 - fu) + texel(i0, k0 + 1) * fu
    bottom = texel(i0 + 1, k0) * (1 - fu) + texel(i0 + 1, k0 + 1) * fu
    return top * (1 - fv) + bottom * fv


def reference_render(
    images: np.ndarray,
    base_vertices: np.ndarray,
    target_vertices: np.ndarray,
    triangles: np.ndarray,
    weights: np.ndarray,
    out_size: tuple[int, int] | None = None,
    clear: tuple[int, int, int] = (255, 0, 255),
) -> np.ndarray:
    """Warp and blend the base images exactly as the renderer should.

    Parameters
    ----------
    images : (m, H, W, 3) uint8
    base_vertices : (m, V, 2) float
        Every mesh vertex (points and anchors) in each base, base-image pixels.
    target_vertices : (V, 2) float
        The target positions of the vertices, base-image pixels.
    triangles : (t, 3) int
    weights : (m,) float
    out_size : (W_out, H_out), optional
        Default: the base size.
    clear : (r, g, b)
        Colour of pixels outside every triangle.

    Returns
    -------
    (H_out, W_out, 3) uint8
    """
    m, h, w = images.shape[:3]
    out_size = (w, h) if out_size is None else out_size
    centres = pixel_centres(out_size, (w, h)).reshape(-1, 2)
    colour = np.zeros((centres.shape[0], 3))
    done = np.zeros(centres.shape[0], dtype=bool)
    for tri in triangles:
        a, b, c = target_vertices[tri]
        lam = barycentric(centres, a, b, c)
        inside = (lam >= 0).all(axis=1) & ~done
        if not inside.any():
            continue
        lam_in = lam[inside]
        acc = np.zeros((lam_in.shape[0], 3))
        for j in range(m):
            if weights[j] == 0:
                continue
            src = lam_in @ base_vertices[j][tri]  # same barycentric point in base j
            acc += weights[j] * bilinear(images[j], src)
        colour[inside] = acc
        done |= inside
    out = np.floor(np.clip(colour, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
    out[~done] = clear
    return out.reshape(out_size[1], out_size[0], 3)


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    """Peak signal-to-noise ratio of two uint8 images in dB (inf when equal)."""
    mse = np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2)
    return float("inf") if mse == 0 else float(10.0 * np.log10(255.0**2 / mse))
