"""Texture-weight rules beside the paper's: fewer, nearer bases, and a mouth of its own.

The paper blends the m warped bases with one weight vector for the whole face,
inverse to the distance in principal-component space (Fig. 1,
:meth:`lipgl.model.shape.ShapeModel.texture_weights`). Where those weights
spread over several bases whose mouths differ (dark cavity in one, teeth in
another), the blend greys the cavity and ghosts the teeth. A :class:`Blend`
says how to sharpen that, on the CPU, in weights only:

- ``power`` / ``top``: the whole face's weights with another exponent, or only
  the ``top`` largest kept (renormalised);
- ``mouth`` with ``mouth_power`` / ``mouth_top`` / ``mouth_points`` /
  ``mouth_gaps``: a second weight vector for the mouth region. The Renderer
  gives the vertices of the ``mouth`` points a mouth factor of 1 (every other
  vertex 0), interpolated across each triangle, and the fragment shader mixes
  the two vectors by it: the triangles inside the inner lip contour take the
  mouth weights, the lips fade between them, the skin keeps the face's. Still
  one pass, uniform weights.

The default ``Blend()`` is the paper's rule exactly.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lipgl.errors import InputError

__all__ = [
    "Blend",
    "blend_weights",
    "frame_weights",
    "gap_distances",
    "inverse_distance",
    "keep_top",
    "point_distances",
]


@dataclass(frozen=True)
class Blend:
    """A texture-weight rule (all None/empty: the paper's inverse distance).

    Attributes
    ----------
    power : float or None
        Exponent of the whole face's inverse-distance weights; None: the
        Synthesizer's ``power``.
    top : int or None
        Keep only the ``top`` largest face weights, renormalised (1: the nearest
        base alone).
    mouth : tuple of int
        Feature points whose vertices take the mouth weights (e.g. the lipgl
        scheme's ``INNER_LIP``: the cavity's triangles); empty: no mouth region.
    mouth_power : float or None
        Exponent of the mouth's weights; None: the face's exponent.
    mouth_top : int or None
        Keep only the ``mouth_top`` largest mouth weights.
    mouth_points : tuple of int
        Measure the mouth's distances on these points of the shape against the
        same points of each base (pixels), instead of in PC space (the face's
        distances weigh the jaw and the whole lip contour alike).
    mouth_gaps : tuple of (int, int)
        Measure the mouth's distances on the lengths of these point pairs (the
        inner lips' gaps: how far the cavity is open) against each base's, instead:
        the cavity then comes from the bases that are open as far. For shapes that
        are no combination of the bases (another person's lips drawn as they are,
        :class:`lipgl.drive.mouth.MouthDriver`), whose PC-space distances
        say little about the mouth. One of ``mouth_points`` and ``mouth_gaps``.
    """

    power: float | None = None
    top: int | None = None
    mouth: tuple[int, ...] = ()
    mouth_power: float | None = None
    mouth_top: int | None = None
    mouth_points: tuple[int, ...] = ()
    mouth_gaps: tuple[tuple[int, int], ...] = ()

    def __post_init__(self) -> None:
        for name in ("power", "mouth_power"):
            value = getattr(self, name)
            if value is not None and not (np.isfinite(value) and value >= 0):
                raise InputError(f"{name} must be a finite number >= 0 or None, got {value!r}")
        for name in ("top", "mouth_top"):
            value = getattr(self, name)
            if value is not None and (not isinstance(value, (int, np.integer)) or value < 1):
                raise InputError(f"{name} must be an int >= 1 or None, got {value!r}")
        for name in ("mouth", "mouth_points"):
            value = tuple(int(i) for i in getattr(self, name))
            if any(i < 0 for i in value):
                raise InputError(f"{name} must hold point indices >= 0, got {value}")
            object.__setattr__(self, name, value)
        try:
            gaps = tuple((int(a), int(b)) for a, b in self.mouth_gaps)
        except (TypeError, ValueError):
            raise InputError(
                f"mouth_gaps must hold (i, j) point pairs, got {self.mouth_gaps!r}"
            ) from None
        if any(i < 0 for pair in gaps for i in pair):
            raise InputError(f"mouth_gaps must hold point indices >= 0, got {gaps}")
        object.__setattr__(self, "mouth_gaps", gaps)
        if self.mouth_points and gaps:
            raise InputError("give one of mouth_points and mouth_gaps, not both")
        if not self.mouth and self.has_mouth_rule:
            raise InputError(
                "mouth_power, mouth_top, mouth_points and mouth_gaps need mouth= (point indices)"
            )

    @property
    def has_mouth_rule(self) -> bool:
        """Whether the mouth gets weights of its own."""
        return (
            self.mouth_power is not None
            or self.mouth_top is not None
            or bool(self.mouth_points)
            or bool(self.mouth_gaps)
        )

    @property
    def is_paper(self) -> bool:
        """Whether this is the paper's rule (face weights only, at the given power)."""
        return self.power is None and self.top is None and not self.has_mouth_rule

    def check_points(self, n: int) -> None:
        """Refuse point indices outside a base set of ``n`` points."""
        for name, indices in (
            ("mouth", self.mouth),
            ("mouth_points", self.mouth_points),
            ("mouth_gaps", [i for pair in self.mouth_gaps for i in pair]),
        ):
            bad = [i for i in indices if i >= n]
            if bad:
                raise InputError(f"{name} indices {bad} are out of range for {n} points")


def inverse_distance(distances: np.ndarray, power: float) -> np.ndarray:
    """Weights proportional to ``1 / d_j**power``, summing to 1 (one-hot where ``d = 0``).

    Parameters
    ----------
    distances : (m,) float >= 0
    power : float >= 0

    Returns
    -------
    (m,) float64
    """
    d = np.asarray(distances, dtype=np.float64)
    d_min = float(d.min())
    if d_min <= 1e-12 * max(float(d.max()), 1e-300):
        w = np.zeros_like(d)
        w[int(np.argmin(d))] = 1.0
        return w
    w = (d_min / d) ** float(power)  # <= 1: no overflow
    return w / w.sum()


def keep_top(weights: np.ndarray, top: int | None) -> np.ndarray:
    """The ``top`` largest weights, renormalised to sum 1; the rest 0 (None: as given).

    Parameters
    ----------
    weights : (m,) float >= 0, summing to 1
    top : int >= 1 or None

    Returns
    -------
    (m,) float64 (ties broken towards the lower index)
    """
    w = np.asarray(weights, dtype=np.float64)
    if top is None or top >= w.size:
        return w.copy()
    keep = np.argsort(-w, kind="stable")[:top]
    out = np.zeros_like(w)
    out[keep] = w[keep]
    return out / out.sum()


def point_distances(shape: np.ndarray, base_points: np.ndarray, indices: Sequence[int]):
    """Distance of a shape to each base on some points: rms over those points (px).

    Parameters
    ----------
    shape : (n, 2) float
    base_points : (m, n, 2) float
    indices : sequence of int

    Returns
    -------
    (m,) float64
    """
    idx = list(indices)
    diff = np.asarray(base_points, dtype=np.float64)[:, idx] - np.asarray(shape)[idx]
    return np.sqrt(np.mean(np.sum(diff**2, axis=-1), axis=-1))


def gap_distances(shape: np.ndarray, base_points: np.ndarray, pairs) -> np.ndarray:
    """Distance of a shape to each base in its gaps: rms over the pairs' lengths (px).

    Parameters
    ----------
    shape : (n, 2) float
    base_points : (m, n, 2) float
    pairs : sequence of (i, j) point indices

    Returns
    -------
    (m,) float64
    """
    a, b = (list(side) for side in zip(*pairs, strict=True))
    bases = np.asarray(base_points, dtype=np.float64)
    shape = np.asarray(shape, dtype=np.float64)
    gap = np.linalg.norm(shape[a] - shape[b], axis=-1)  # (p,)
    base_gaps = np.linalg.norm(bases[:, a] - bases[:, b], axis=-1)  # (m, p)
    return np.sqrt(np.mean((base_gaps - gap) ** 2, axis=-1))


def blend_weights(rule: Blend, model, coeffs: np.ndarray, power: float, shape=None):
    """The face's and the mouth's texture weights of one frame under a rule.

    Parameters
    ----------
    rule : Blend
    model : ShapeModel
        The frame's model (its ``texture_weights`` give the PC-space rule).
    coeffs : (n_coeffs,) float
        The frame's coefficients.
    power : float
        The Synthesizer's power (used where the rule gives none).
    shape : (n, 2) float or None
        The drawn points (needed with ``mouth_points`` / ``mouth_gaps``; default
        ``model.reconstruct(coeffs)``).

    Returns
    -------
    (weights (m,), mouth_weights (m,) or None)
        Both non-negative, summing to 1; ``mouth_weights`` is None without a
        mouth rule (the mouth takes the face's weights).
    """
    face_power = power if rule.power is None else rule.power
    weights = keep_top(model.texture_weights(coeffs, power=face_power), rule.top)
    if not rule.has_mouth_rule:
        return weights, None
    mouth_power = face_power if rule.mouth_power is None else rule.mouth_power
    if rule.mouth_points or rule.mouth_gaps:
        points = model.reconstruct(coeffs) if shape is None else shape
        if rule.mouth_points:
            d = point_distances(points, model.base_points, rule.mouth_points)
        else:
            d = gap_distances(points, model.base_points, rule.mouth_gaps)
        mouth = inverse_distance(d, mouth_power)
    else:
        mouth = model.texture_weights(coeffs, power=mouth_power)
    return weights, keep_top(mouth, rule.mouth_top)


def frame_weights(model, coeffs: np.ndarray, power: float, rule: Blend | None = None, shape=None):
    """THE texture-weight rule of one frame: the paper's (Fig. 1), or ``rule``'s.

    Every weight lipgl draws with comes from here (the Synthesizer's loop, which
    the dub and the batch engines go through too).

    Parameters
    ----------
    model : ShapeModel
        The frame's model.
    coeffs : (n_coeffs,) float
    power : float
        Exponent of the inverse-distance weights (where ``rule`` gives none).
    rule : Blend or None
        None, or a rule that is the paper's: one weight vector, inverse to the
        PC-space distance at ``power``.
    shape : (n, 2) float or None
        The drawn points, for a rule that measures them (:func:`blend_weights`).

    Returns
    -------
    (weights (m,), mouth_weights (m,) or None)
    """
    if rule is None or rule.is_paper:
        return model.texture_weights(coeffs, power=power), None
    return blend_weights(rule, model, coeffs, power, shape=shape)
