"""Plane similarity transforms and image warping, shared by fitting, evaluation and retargeting.

:class:`Similarity` is lipgl's one similarity type (scale, rotation, translation
of the plane): the shape model's ``fit(align=True)``, the real-face alignment on
the stable points and the evaluation's frame mapping all estimate it with
:meth:`Similarity.from_points` and apply it by calling it. Coordinates follow
lipgl's pixel convention (x right, y down, pixel (r, c) centred at
(c + 0.5, r + 0.5)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from lipgl.errors import InputError

__all__ = ["Similarity", "warp_image"]


@dataclass(frozen=True)
class Similarity:
    """A similarity transform of the plane: ``x -> scale * R(rotation) @ x + translation``.

    Parameters
    ----------
    scale : float
        >= 0 (0 only from a fit onto coincident points; such a map has no inverse).
    rotation : float
        Angle in radians; ``R = [[cos, -sin], [sin, cos]]`` acts on (x, y), so with
        y pointing down a positive angle turns clockwise on screen.
    translation : (2,) float
        Stored as a tuple of two floats (so the transform is hashable).

    Raises
    ------
    InputError
        A negative or non-finite scale, a non-finite angle or translation.

    Examples
    --------
    >>> import numpy as np
    >>> src = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    >>> sim = Similarity.from_points(src, 2 * src + [3.0, 4.0])
    >>> bool(np.allclose(sim(src), 2 * src + [3.0, 4.0]))
    True
    >>> bool(np.allclose(sim.inverse()(sim(src)), src))
    True
    """

    scale: float = 1.0
    rotation: float = 0.0
    translation: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        scale, rotation = float(self.scale), float(self.rotation)
        trans = np.asarray(self.translation, dtype=np.float64)
        if not (math.isfinite(scale) and scale >= 0.0):
            raise InputError(f"scale must be a finite number >= 0, got {self.scale!r}")
        if not math.isfinite(rotation):
            raise InputError(f"rotation must be a finite angle in radians, got {self.rotation!r}")
        if trans.shape != (2,) or not np.isfinite(trans).all():
            raise InputError(f"translation must be two finite numbers, got {self.translation!r}")
        object.__setattr__(self, "scale", scale)
        object.__setattr__(self, "rotation", rotation)
        object.__setattr__(self, "translation", (float(trans[0]), float(trans[1])))

    @classmethod
    def identity(cls) -> Similarity:
        """The transform that leaves every point where it is."""
        return cls()

    @classmethod
    def from_points(cls, src: np.ndarray, dst: np.ndarray) -> Similarity:
        """Least-squares similarity taking ``src`` onto ``dst``.

        Minimises ``sum_i |scale R src_i + translation - dst_i|^2`` over
        ``scale >= 0``, a proper rotation ``R`` (no reflection) and the
        translation: Umeyama's closed form, which in the plane reduces to one
        complex number ``a + ib = scale * exp(i rotation)`` fitted to the centred
        points.

        Parameters
        ----------
        src, dst : (p, 2) float
            Corresponding points, p >= 2, finite.

        Returns
        -------
        Similarity

        Raises
        ------
        InputError
            Shapes that are not the same (p, 2), fewer than 2 points, NaN or inf,
            or ``src`` points all at the same place (no rotation or scale can be
            told from them).
        """
        src = np.asarray(src, dtype=np.float64)
        dst = np.asarray(dst, dtype=np.float64)
        if src.shape != dst.shape or src.ndim != 2 or src.shape[1] != 2:
            raise InputError(
                f"src and dst must be (p, 2) arrays of the same shape, got {src.shape} and "
                f"{dst.shape}"
            )
        if len(src) < 2:
            raise InputError(f"a similarity alignment needs at least 2 points, got {len(src)}")
        for name, pts in (("src", src), ("dst", dst)):
            bad = np.flatnonzero(~np.isfinite(pts).all(axis=1))
            if bad.size:
                raise InputError(f"{name} point {int(bad[0])} is NaN or inf")
        mu_s, mu_d = src.mean(axis=0), dst.mean(axis=0)
        s, d = src - mu_s, dst - mu_d
        var = float((s**2).sum())
        # relative to the coordinates' size: far from the origin, round-off leaves a
        # spread of ~1e-12 px between points that are meant to coincide
        if var <= 1e-24 * len(src) * (1.0 + float(np.abs(src).max()) ** 2):
            raise InputError("cannot align: the src points are all at the same place")
        a = float((s[:, 0] * d[:, 0] + s[:, 1] * d[:, 1]).sum()) / var
        b = float((s[:, 0] * d[:, 1] - s[:, 1] * d[:, 0]).sum()) / var
        linear = np.array([[a, -b], [b, a]])
        return cls(math.hypot(a, b), math.atan2(b, a), mu_d - linear @ mu_s)

    @property
    def linear(self) -> np.ndarray:
        """(2, 2) float64 ``scale * R``."""
        c, s = math.cos(self.rotation), math.sin(self.rotation)
        return self.scale * np.array([[c, -s], [s, c]])

    @property
    def matrix(self) -> np.ndarray:
        """(2, 3) float64 ``M`` with ``self(x) == x @ M[:, :2].T + M[:, 2]``."""
        return np.hstack([self.linear, np.array(self.translation)[:, None]])

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """Apply to points.

        Parameters
        ----------
        points : (..., 2) float

        Returns
        -------
        (..., 2) float64
        """
        pts = np.asarray(points, dtype=np.float64)
        if pts.ndim < 1 or pts.shape[-1] != 2:
            raise InputError(f"points must have shape (..., 2), got {pts.shape}")
        return pts @ self.linear.T + np.array(self.translation)

    def inverse(self) -> Similarity:
        """The transform that undoes this one.

        Raises
        ------
        InputError
            ``scale == 0``.
        """
        if self.scale == 0.0:
            raise InputError("a similarity of scale 0 maps every point to one place: no inverse")
        back = Similarity(1.0 / self.scale, -self.rotation)
        return Similarity(back.scale, back.rotation, -back(np.array(self.translation)))

    def compose(self, first: Similarity) -> Similarity:
        """The transform ``x -> self(first(x))``: ``first`` applied, then this one."""
        return Similarity(
            self.scale * first.scale,
            self.rotation + first.rotation,
            self(np.array(first.translation)),
        )


def warp_image(image: np.ndarray, similarity: Similarity, size: tuple[int, int]) -> np.ndarray:
    """Resample an image by a pixel-coordinate similarity (bilinear, edge clamp).

    Parameters
    ----------
    image : (H, W, C) uint8
        Source image; ``similarity`` maps its pixel coordinates to the output's.
    similarity : Similarity
    size : (W_out, H_out)

    Returns
    -------
    (H_out, W_out, C) uint8

    Raises
    ------
    InputError
        ``similarity`` is not a :class:`Similarity`, or has scale 0.
    """
    if not isinstance(similarity, Similarity):
        raise InputError(
            f"similarity must be a lipgl.geometry.Similarity, got {type(similarity).__name__}"
        )
    inv = similarity.inverse()
    a = inv.linear
    t = np.array(inv.translation)
    # lipgl's pixel centres are at +0.5; ndimage samples at integer (row, col), so shift
    # both sides; ndimage wants the output->input map in (row, col) order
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
