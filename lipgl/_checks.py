"""Validation of the arrays that travel between the layers (points, weights, sizes)."""

from __future__ import annotations

import math

import numpy as np

from lipgl.errors import InputError

__all__ = [
    "FPS_MAX",
    "FPS_MIN",
    "WEIGHT_SUM_TOL",
    "check_colour",
    "check_fps",
    "check_power",
    "check_indices",
    "check_points",
    "check_rgb_image",
    "check_size",
    "check_weights",
    "json_int",
    "json_numbers",
    "json_size",
    "non_finite_rows",
]

#: Tolerance on the sum of the texture weights.
WEIGHT_SUM_TOL = 1e-6


def _real_array(value, what: str) -> np.ndarray:
    """``value`` as a float64 array; only real floating or integer data is accepted."""
    try:
        arr = np.asarray(value)
    except Exception as exc:  # ragged lists and the like
        raise InputError(f"{what} could not be read as a numeric array: {exc}") from exc
    if arr.dtype == np.bool_ or not (
        np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)
    ):
        raise InputError(
            f"{what} has dtype {arr.dtype}; pass real floating-point or integer numbers "
            "(bool, complex, object and string arrays are refused)"
        )
    return arr.astype(np.float64, copy=False)


def non_finite_rows(points: np.ndarray) -> np.ndarray:
    """Indices (int64, ascending) of the rows of ``(k, 2)`` points that hold NaN or inf."""
    return np.flatnonzero(~np.isfinite(points).all(axis=1))


def check_rgb_image(image, what: str, error: type[Exception] = InputError) -> np.ndarray:
    """``image`` as an ``(H, W, 3)`` uint8 array, else ``error`` naming ``what``."""
    arr = np.asarray(image)
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise error(f"{what} has shape {arr.shape}; expected an (H, W, 3) RGB image")
    if arr.dtype != np.uint8:
        raise error(
            f"{what} has dtype {arr.dtype}; expected uint8 (0-255): convert with "
            "np.clip(image, 0, 255).astype(np.uint8)"
        )
    if arr.shape[0] == 0 or arr.shape[1] == 0:
        raise error(f"{what} is empty ({arr.shape})")
    return arr


def check_points(points, n: int) -> np.ndarray:
    """Validate target points: ``(n, 2)`` real, finite. Returns float64 ``(n, 2)``."""
    pts = _real_array(points, "points")
    if pts.shape != (n, 2):
        raise InputError(
            f"points have shape {pts.shape}, expected ({n}, 2): the base set's {n} feature "
            "points as (x, y) in base-image pixels (border anchors are added by the mesh)"
        )
    bad = non_finite_rows(pts)
    if bad.size:
        raise InputError(
            f"point {bad[0]} is not finite ({pts[bad[0]].tolist()}); {bad.size} point(s) are "
            "NaN or infinite. Check the fit that produced them"
        )
    return pts


def check_weights(weights, labels: tuple[str, ...]) -> np.ndarray:
    """Validate texture weights: ``(m,)`` real, finite, >= 0, summing to 1 within 1e-6.

    Weights that do not sum to 1 are refused rather than normalised: a wrong sum
    usually means the caller passed the wrong array (base weights c_j of Eq. 2,
    which may be negative, instead of texture weights), and a silent rescale would
    hide that.
    """
    m = len(labels)
    w = _real_array(weights, "weights")
    if w.shape != (m,):
        raise InputError(f"weights have shape {w.shape}, expected ({m},): one per base {labels}")
    for j in range(m):
        if not np.isfinite(w[j]):
            raise InputError(f"weight {j} (base {labels[j]!r}) is {w[j]}; weights must be finite")
        if w[j] < 0:
            raise InputError(
                f"weight {j} (base {labels[j]!r}) is negative ({w[j]:.6g}); texture weights "
                "must be >= 0 (use ShapeModel.texture_weights, not base_weights)"
            )
    total = float(w.sum())
    if abs(total - 1.0) > WEIGHT_SUM_TOL:
        raise InputError(
            f"weights sum to {total:.9g}, expected 1 within {WEIGHT_SUM_TOL:g}; lipgl does not "
            "normalise them silently: divide by their sum yourself if that is what you mean"
        )
    return w


def check_size(size, what: str = "size") -> tuple[int, int]:
    """``size`` as (width, height) of positive ints, else InputError."""
    try:
        w, h = size
    except (TypeError, ValueError) as exc:
        raise InputError(f"{what} must be (width, height), got {size!r}") from exc
    for v in (w, h):
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
            raise InputError(f"{what} must be two positive integers (width, height), got {size!r}")
    return int(w), int(h)


# FFmpeg refuses an image whose (W + 128) * (H + 128) reaches INT_MAX / 8
# (av_image_check_size), and x264 a side over 16384: libx264 opens no stream past
# either (tests/test_video_writer.py asks the encoder itself at the edges).
VIDEO_AREA_MAX = (2**31 - 1) // 8
VIDEO_SIDE_MAX = 16384


def check_video_size(
    width: int, height: int, what: str = "video size", error: type[Exception] = InputError
) -> None:
    """Refuse a frame size that FFmpeg's H.264 encoder cannot open.

    Checked before rendering: a frame that large takes gigabytes and tens of seconds
    to draw before the encoder would say no. The size is taken after yuv420p's
    padding to even sides.
    """
    w, h = width + width % 2, height + height % 2
    if max(w, h) > VIDEO_SIDE_MAX or (w + 128) * (h + 128) >= VIDEO_AREA_MAX:
        raise error(
            f"{what} {_short(width)}x{_short(height)} is larger than H.264 in FFmpeg encodes: "
            "each side at "
            f"most {VIDEO_SIDE_MAX}, and (width + 128) x (height + 128) under "
            f"{VIDEO_AREA_MAX:,} (about 16000x16000)"
        )


def check_colour(colour, what: str = "colour") -> tuple[float, float, float]:
    """``colour`` (r, g, b) in 0..255 as three floats in 0..1, else InputError."""
    rgb = np.asarray(colour)
    if (
        rgb.shape != (3,)
        or not np.issubdtype(rgb.dtype, np.number)
        or not ((rgb >= 0) & (rgb <= 255)).all()
    ):
        raise InputError(f"{what} must be (r, g, b) in 0..255, got {colour!r}")
    return tuple(float(c) / 255.0 for c in rgb)


def check_indices(indices, n: int, what: str) -> tuple[int, ...]:
    """Point indices in ``0..n-1`` as a tuple of ints (None: none), else InputError."""
    out = tuple(int(i) for i in (() if indices is None else indices))
    if any(not 0 <= i < n for i in out):
        raise InputError(f"{what} {list(out)} must be in 0..{n - 1}")
    return out


# --------------------------------------------------------------------------- JSON values


def json_numbers(value: object, where: str, error: type[Exception] = InputError) -> np.ndarray:
    """A JSON value that must be a number or nested lists of numbers, as float64.

    Booleans, strings, null and objects are refused (``np.asarray`` would read
    ``true`` as 1.0), as are lists of unequal lengths and numbers beyond float64.
    """
    stack = [value]
    while stack:  # iterative: a deeply nested file must not exhaust the stack
        item = stack.pop()
        if isinstance(item, list):
            stack.extend(item)
        elif item is not None and (isinstance(item, bool) or not isinstance(item, int | float)):
            raise error(f"{where} must hold numbers only, found {_short(item)}")
    try:
        return np.array(value, dtype=np.float64)
    except (ValueError, OverflowError) as exc:
        raise error(
            f"{where} must be nested lists of the same length, of numbers within float range "
            f"({exc})"
        ) from None


def json_int(value: object, where: str, error: type[Exception] = InputError) -> int:
    """A JSON value that must be an integer (``3`` or ``3.0``; never ``true``)."""
    if isinstance(value, bool | np.bool_) or not isinstance(
        value, int | float | np.integer | np.floating
    ):
        raise error(f"{where} must be an integer, found {_short(value)}")
    if isinstance(value, float | np.floating) and not (np.isfinite(value) and value.is_integer()):
        raise error(f"{where} must be an integer, found {_short(value)}")
    if abs(value) >= 2**62:  # past int64 once stored: no image or index is that large
        raise error(f"{where} is out of range: {_short(value)}")
    return int(value)


def json_size(value: object, where: str, error: type[Exception] = InputError) -> tuple[int, int]:
    """A JSON ``[W, H]`` of positive integers."""
    if not isinstance(value, list | tuple | np.ndarray) or len(value) != 2:
        raise error(f"{where} must be [W, H], two positive integers; found {_short(value)}")
    w, h = (json_int(v, where, error) for v in value)
    if w < 1 or h < 1:
        raise error(f"{where} must be [W, H], two positive integers; found {_short(value)}")
    return w, h


def _short(value: object) -> str:
    """``repr(value)`` cut to 60 characters, for messages about hostile input."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


#: Frame rates lipgl accepts: slower than a frame in 10 s or faster than 1000 frames/s
#: is a mistake (a rate in frames per millisecond, a period given as a rate).
FPS_MIN, FPS_MAX = 0.1, 1000.0


def check_fps(fps: object, what: str = "fps", error: type[Exception] = InputError) -> float:
    """``fps`` as a float in [FPS_MIN, FPS_MAX]; booleans and non-numbers refused."""
    if isinstance(fps, bool) or not isinstance(fps, int | float | np.integer | np.floating):
        raise error(f"{what} must be a number of frames per second, got {_short(fps)}")
    try:
        value = float(fps)
    except OverflowError:  # an int of hundreds of digits: far too high
        value = math.inf
    if not (FPS_MIN <= value <= FPS_MAX):  # NaN fails too
        raise error(
            f"{what} must be between {FPS_MIN:g} and {FPS_MAX:g} frames per second, got "
            f"{_short(fps)}"
        )
    return value


def check_power(power: object, what: str = "power", error: type[Exception] = InputError) -> float:
    """``power`` (the texture weights' exponent) as a finite float >= 0: the one rule of it.

    0 weighs every base alike; the Synthesizer, the dub and every command's ``--power``
    check it here.
    """
    try:
        value = float(power)  # type: ignore[arg-type]
    except (TypeError, ValueError, OverflowError):
        value = math.nan
    if isinstance(power, bool) or not (math.isfinite(value) and value >= 0.0):
        raise error(f"{what} must be a finite number >= 0, got {_short(power)}")
    return value


def check_count(value: object, what: str, error: type[Exception] = InputError) -> int:
    """``value`` as a whole number >= 1 (a frame count); booleans and others refused.

    The message reads ``what=VALUE``, which the CLI shows as its flag (``--max-frames 0``).
    """
    whole = isinstance(value, int | np.integer) and not isinstance(value, bool)
    if not (whole and value >= 1):
        raise error(f"{what}={_short(value)} is no count of frames: give a whole number >= 1")
    return int(value)
