"""Three baselines that lipgl's output is measured against (:mod:`lipgl.eval.run`).

Every baseline gets exactly what lipgl gets for a frame — the fitted shape and
the texture weights of the paper's Fig. 1 (inverse distance in PC space), in a
:class:`BaselineInputs` — and returns an image; the three built in each drop one
ingredient of the method:

``nearest``
    The nearest base image (largest texture weight, i.e. nearest in PC space),
    shown as it is: no warping, no blending (like switching between stored
    mouth images).
``nearest_warped``
    The same single nearest base, warped to the fitted shape by the same GL
    renderer with a one-hot weight: the paper's "undesirable warping" of Sec. 2.2
    (all texture from one base image).
``dissolve``
    A cross-dissolve of the base images with lipgl's texture weights, without
    warping (blending alone).

:data:`BASELINES` maps each name to its function, in table order; the
evaluation, its JSON, its table and its contact sheet all iterate over it, so a
new baseline is one :func:`register_baseline` call.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from lipgl.errors import InputError

__all__ = [
    "BASELINES",
    "Baseline",
    "BaselineInputs",
    "baseline_names",
    "cross_dissolve",
    "nearest_base",
    "nearest_unwarped",
    "nearest_warped",
    "register_baseline",
]


@dataclass(frozen=True, eq=False)
class BaselineInputs:
    """What a baseline gets for one frame: the same as lipgl's own render.

    Attributes
    ----------
    baseset : BaseSet
        The m base images and their points.
    renderer : lipgl.gl.renderer.Renderer
        The renderer lipgl draws with (same mesh, same output size).
    shape : (n, 2) float64
        The fitted shape, in base-image pixels.
    weights : (m,) float64
        lipgl's texture weights (Fig. 1).
    """

    baseset: object
    renderer: object
    shape: np.ndarray
    weights: np.ndarray


#: A baseline: one frame's inputs -> its (H, W, 3) uint8 image.
Baseline = Callable[[BaselineInputs], np.ndarray]


def _weights(weights, m: int) -> np.ndarray:
    w = np.asarray(weights, dtype=np.float64)
    if w.shape != (m,) or not np.all(np.isfinite(w)):
        raise InputError(f"texture weights must be {m} finite numbers, got shape {w.shape}")
    return w


def nearest_base(weights: np.ndarray) -> int:
    """Index of the base with the largest texture weight (the nearest in PC space).

    Parameters
    ----------
    weights : (m,) float
        Texture weights (inverse distance, summing to 1).

    Returns
    -------
    int
    """
    w = np.asarray(weights, dtype=np.float64)
    return int(np.argmax(w))


def nearest_unwarped(baseset, weights: np.ndarray) -> np.ndarray:
    """Baseline 1: the nearest base image as stored.

    Parameters
    ----------
    baseset : BaseSet
    weights : (m,) float

    Returns
    -------
    (H, W, 3) uint8 (a copy of the base image)
    """
    w = _weights(weights, baseset.m)
    return np.array(baseset.images[nearest_base(w)], dtype=np.uint8, copy=True)


def nearest_warped(renderer, points: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Baseline 2: the nearest base alone, warped to the fitted shape.

    Parameters
    ----------
    renderer : lipgl.gl.renderer.Renderer
        The renderer lipgl uses (same mesh, same output size).
    points : (n, 2) float
        The fitted shape, in base-image pixels.
    weights : (m,) float
        Texture weights; only their argmax is used.

    Returns
    -------
    (H, W, 3) uint8
    """
    w = np.asarray(weights, dtype=np.float64)
    one_hot = np.zeros_like(w)
    one_hot[nearest_base(w)] = 1.0
    return renderer.render(points, one_hot)


def cross_dissolve(baseset, weights: np.ndarray) -> np.ndarray:
    """Baseline 3: the base images blended with the texture weights, not warped.

    Takes what :func:`nearest_unwarped` takes; returns ``round(sum_j w_j B_j)``,
    ``(H, W, 3)`` uint8.
    """
    w = _weights(weights, baseset.m)
    blend = np.tensordot(w, baseset.images.astype(np.float64), axes=(0, 0))
    return np.clip(np.rint(blend), 0, 255).astype(np.uint8)


def _nearest(inputs: BaselineInputs) -> np.ndarray:
    return nearest_unwarped(inputs.baseset, inputs.weights)


def _nearest_warped(inputs: BaselineInputs) -> np.ndarray:
    return nearest_warped(inputs.renderer, inputs.shape, inputs.weights)


def _dissolve(inputs: BaselineInputs) -> np.ndarray:
    return cross_dissolve(inputs.baseset, inputs.weights)


#: Baseline name -> function, in table order (the evaluation's methods after "lipgl").
BASELINES: dict[str, Baseline] = {
    "nearest": _nearest,
    "nearest_warped": _nearest_warped,
    "dissolve": _dissolve,
}


def register_baseline(name: str, fn: Baseline, replace: bool = False) -> Baseline:
    """Add a baseline to :data:`BASELINES` (after the others, so last in the tables).

    Parameters
    ----------
    name : str
        Its name in the table, the JSON and the contact sheet; not ``"lipgl"`` or
        ``"real"`` (the method itself and the real frame).
    fn : callable(BaselineInputs) -> (H, W, 3) uint8
    replace : bool
        Allow replacing a baseline of the same name.

    Returns
    -------
    fn, so that it can be used as ``register_baseline("mine", mine)`` beside the definition.

    Raises
    ------
    InputError
        A reserved, empty or taken name, or ``fn`` not callable.
    """
    if not isinstance(name, str) or not name or name in ("lipgl", "real"):
        raise InputError(f"a baseline needs a name other than 'lipgl' and 'real', got {name!r}")
    if not callable(fn):
        raise InputError(f"baseline {name!r}: fn must be callable, got {type(fn).__name__}")
    if name in BASELINES and not replace:
        raise InputError(f"a baseline named {name!r} exists; pass replace=True to replace it")
    BASELINES[name] = fn
    return fn


def baseline_names() -> tuple[str, ...]:
    """The registered baselines' names, in table order (read at call time)."""
    return tuple(BASELINES)
