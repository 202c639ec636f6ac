"""KeyframeDriver: a smooth motion through lip shapes named at given times.

A key is a time and a shape, given as a base label (``"A"``), a mix of bases
(``{"O": 0.5, "U": 0.5}``, Eq. 2's base weights) or an explicit ``(n, 2)`` point
array. Each key becomes shape coefficients on the driven base set's model, and
the frames in between follow a monotone cubic (``scipy``'s PCHIP) in
coefficient space: it passes through every key exactly, has a continuous first
derivative, and never overshoots between two keys (a mouth held open from "A"
to "A" does not wobble, and an interpolated mouth does not open wider than
both of its keys). A speech driver builds on this: phonemes -> visemes -> keys.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence

import numpy as np
from scipy.interpolate import PchipInterpolator

from lipgl.drive.base import Motion
from lipgl.errors import InputError
from lipgl.model.shape import ShapeModel
from lipgl.settings import DEFAULTS

__all__ = ["INTERPOLATIONS", "Key", "KeyframeDriver", "frame_times", "interpolate_keys"]

#: A key's shape: a base label, base weights by label, or an (n, 2) point array.
Key = str | Mapping[str, float] | np.ndarray

#: Interpolations between keys: "pchip" (monotone cubic, smooth), "linear".
INTERPOLATIONS = ("pchip", "linear")


def frame_times(fps: float, duration: float) -> np.ndarray:
    """Times of the frames ``0, 1/fps, ...`` up to and including ``duration``.

    A key at ``duration`` (the default: the last key) gets a frame of its own when
    it falls on the frame grid, so the motion ends on the last key's shape.

    Returns
    -------
    (T,) float64, ``T = floor(duration * fps) + 1``
    """
    count = int(math.floor(duration * fps + 1e-9)) + 1  # 1e-9: 0.3 s * 10 fps is 3 frames
    return np.arange(count, dtype=np.float64) / fps


def interpolate_keys(
    times: np.ndarray, values: np.ndarray, at: np.ndarray, kind: str = "pchip"
) -> np.ndarray:
    """The curve through ``(times[i], values[i])`` sampled at ``at``, held flat outside.

    Parameters
    ----------
    times : (K,) float
        Strictly increasing key times.
    values : (K, c) float
        The key values (coefficients).
    at : (T,) float
        Where to sample.
    kind : {"pchip", "linear"}
        Monotone cubic per column (C1, no overshoot), or piecewise linear.

    Returns
    -------
    (T, c) float64
        ``values[i]`` exactly where ``at == times[i]``; before the first key the
        first value, after the last the last (a face at rest, not an extrapolation).
    """
    times = np.asarray(times, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    at = np.clip(np.asarray(at, dtype=np.float64), times[0], times[-1])
    if len(times) == 1:
        return np.repeat(values, len(at), axis=0)
    if kind == "linear":
        return np.stack([np.interp(at, times, col) for col in values.T], axis=1)
    out = PchipInterpolator(times, values, axis=0, extrapolate=False)(at)
    # Evaluate keys exactly: a polynomial piece read at its own knot can be an ulp off,
    # and "the key's shape at the key's time" should be an equality, not a tolerance.
    hit = np.searchsorted(times, at)
    exact = (hit < len(times)) & (times[np.minimum(hit, len(times) - 1)] == at)
    out[exact] = values[hit[exact]]
    return out


class KeyframeDriver:
    """Coefficients interpolated through shapes given at times.

    Parameters
    ----------
    keys : sequence of (time, key)
        Times in seconds (finite, >= 0, strictly increasing) and shapes: a base
        label, base weights ``{label: weight}`` (missing labels weigh 0; the
        weights must sum to 1, as a mix of faces does), or an ``(n, 2)`` point
        array in base-image pixels (projected on the model).
    fps : float
        Frames per second of the motion.
    duration : float, optional
        Seconds to cover; default the last key's time. The shape is held before
        the first key and after the last.
    k : int or float, optional
        Components of the shape model (default all: every label and mix of bases
        is then hit exactly).
    method : {"paper", "joint"}
        Shape model variant (default the tool's, :data:`lipgl.settings.DEFAULTS`).
    interpolation : {"pchip", "linear"}
        See :func:`interpolate_keys`.

    Examples
    --------
    >>> from lipgl.synth import Synthesizer
    >>> from lipgl.testing import tiny_baseset
    >>> bases = tiny_baseset()  # labels A I U E O N
    >>> drive = KeyframeDriver([(0.0, "N"), (0.3, "A"), (0.6, {"O": 0.5, "U": 0.5})], fps=25.0)
    >>> drive.motion(bases).coeffs.shape  # 0.6 s at 25 fps, both ends included
    (16, 5)
    >>> with Synthesizer(bases) as synth:
    ...     frames = list(synth.frames(drive))  # (H, W, 3) uint8 each
    >>> len(frames)
    16
    """

    def __init__(
        self,
        keys: Sequence[tuple[float, Key]],
        fps: float,
        duration: float | None = None,
        k: int | float | None = None,
        method: str = DEFAULTS.method,
        interpolation: str = "pchip",
    ) -> None:
        self.times, self.shapes = _check_keys(keys)
        self.fps = _positive(fps, "fps")
        if duration is None:
            self.duration = float(self.times[-1])
        else:
            self.duration = _positive(duration, "duration", allow_zero=True)
        if interpolation not in INTERPOLATIONS:
            raise InputError(
                f"interpolation must be one of {list(INTERPOLATIONS)}, got {interpolation!r}"
            )
        self.interpolation = interpolation
        self.k = k
        self.method = method

    def __repr__(self) -> str:
        return (
            f"KeyframeDriver({len(self.times)} keys, fps={self.fps:g}, "
            f"duration={self.duration:g}, interpolation={self.interpolation!r})"
        )

    def key_coefficients(self, model: ShapeModel) -> np.ndarray:
        """Each key as coefficients of ``model``, ``(K, model.n_coeffs)`` float64.

        Raises
        ------
        InputError
            A label the model does not have, weights that do not sum to 1, or
            points of the wrong shape (the key is named by its index and time).
        """
        rows = []
        for i, (time, key) in enumerate(zip(self.times, self.shapes, strict=True)):
            try:
                rows.append(_key_coefficients(model, key))
            except InputError as exc:
                raise InputError(f"key {i} (at {time:g} s): {exc}") from None
        return np.stack(rows)

    def coefficients(self, model: ShapeModel) -> np.ndarray:
        """The interpolated coefficients of every frame, ``(T, model.n_coeffs)`` float64."""
        at = frame_times(self.fps, self.duration)
        return interpolate_keys(self.times, self.key_coefficients(model), at, self.interpolation)

    def motion(self, baseset) -> Motion:
        """The keyed motion on ``baseset``'s model.

        Returns
        -------
        Motion
            ``T = floor(duration * fps) + 1`` frames at ``fps``.
        """
        model = ShapeModel.from_baseset(baseset, k=self.k, method=self.method)
        return Motion(model, self.coefficients(model), self.fps)


def _positive(value, name: str, allow_zero: bool = False) -> float:
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool)
    number = float(value) if ok else math.nan
    if not (math.isfinite(number) and (number > 0 or (allow_zero and number == 0))):
        bound = ">= 0" if allow_zero else "> 0"
        raise InputError(f"{name} must be a finite number {bound}, got {value!r}")
    return number


def _check_keys(keys) -> tuple[np.ndarray, tuple]:
    """(times (K,), shapes) from the user's keys; times checked, shapes kept as given."""
    try:
        pairs = [tuple(pair) for pair in keys]
    except TypeError:
        raise InputError("keys must be a sequence of (time, shape) pairs") from None
    if not pairs:
        raise InputError("keys must hold at least one (time, shape) pair")
    for i, pair in enumerate(pairs):
        if len(pair) != 2:
            raise InputError(f"key {i} must be a (time, shape) pair, got {len(pair)} items")
    times = np.array([_positive(t, f"key {i}'s time", True) for i, (t, _) in enumerate(pairs)])
    back = np.flatnonzero(np.diff(times) <= 0)
    if back.size:
        i = int(back[0]) + 1
        raise InputError(
            f"key times must increase strictly: key {i} at {times[i]:g} s follows "
            f"key {i - 1} at {times[i - 1]:g} s"
        )
    return times, tuple(shape for _, shape in pairs)


def _key_coefficients(model: ShapeModel, key) -> np.ndarray:
    """One key's coefficients on ``model``, ``(n_coeffs,)``."""
    labels = model.labels
    if isinstance(key, str | Mapping):
        if labels is None:
            raise InputError("a key by label needs a model with labels (ShapeModel.from_baseset)")
        weights_by_label = {key: 1.0} if isinstance(key, str) else dict(key)
        unknown = sorted(set(weights_by_label) - set(labels))
        if unknown:
            raise InputError(f"no base labelled {unknown} (the bases are {list(labels)})")
        weights = np.zeros(model.m)
        for label, weight in weights_by_label.items():
            weights[labels.index(label)] = float(weight)
        if not np.isfinite(weights).all() or abs(weights.sum() - 1.0) > 1e-6:
            # Refused, not normalised: weights summing elsewhere scale the whole face.
            raise InputError(f"base weights must be finite and sum to 1, got {weights_by_label}")
        return np.asarray(model.from_base_weights(weights), dtype=np.float64)
    try:
        points = np.asarray(key, dtype=np.float64)
    except (TypeError, ValueError):
        points = np.empty((0,))
    if points.shape != (model.n, 2) or not np.isfinite(points).all():
        raise InputError(
            f"a key shape must be a label, {{label: weight}} or finite ({model.n}, 2) "
            f"points, got {type(key).__name__} of shape {points.shape}"
        )
    return np.asarray(model.project(points), dtype=np.float64)
