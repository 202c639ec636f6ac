"""The seam between the shape model and its fit: lipgl.model.fit reads only FitModel's side.

fit.py imports nothing of shape.py (tests/test_architecture.py refuses the circle); here an
object that has nothing but the public attributes :class:`FitModel` lists fits exactly as
the ShapeModel it copies them from, and the arrays ShapeModel hands out cannot be changed.
"""

from __future__ import annotations

import numpy as np
import pytest

from lipgl.model import fit as fit_module
from lipgl.model.shape import ShapeModel
from lipgl.model.track import Track
from lipgl.testing import LIP_INDICES, face_shapes

SHAPES = face_shapes()
#: what FitModel lists (its properties and with_k), read from the Protocol itself
PUBLIC = [name for name in vars(fit_module.FitModel) if not name.startswith("_")]


class _Public:
    """A ShapeModel's public FitModel side and nothing else (no private attribute)."""

    def __init__(self, model: ShapeModel) -> None:
        self._model = model
        for name in PUBLIC:
            if name != "with_k":
                setattr(self, name, getattr(model, name))

    def __getattr__(self, name):  # only for names that __init__ did not set
        raise AttributeError(f"lipgl.model.fit read {name!r}, which FitModel does not list")

    def with_k(self, k: int) -> _Public:
        return _Public(self._model.with_k(k))


def test_fit_model_lists_what_the_fitting_functions_read():
    assert set(PUBLIC) == {
        "method",
        "n",
        "k",
        "rank",
        "n_coeffs",
        "basis",
        "mean_shape",
        "all_components",
        "base_points",
        "base_coeffs",
        "with_k",
    }


@pytest.mark.parametrize("method", ["paper", "joint"])
def test_fitting_through_the_public_side_alone_gives_the_same_coefficients(method):
    model = ShapeModel(SHAPES, k=3, method=method)
    public = _Public(model)
    rng = np.random.default_rng(4)
    target = SHAPES[2] + rng.normal(0.0, 0.5, SHAPES[2].shape)
    sample = target[LIP_INDICES]
    for options in ({}, {"ridge": 0.5}, {"clamp": 1.0}, {"align": True, "ridge": 0.1}):
        np.testing.assert_array_equal(
            fit_module.fit(public, sample, LIP_INDICES, **options),
            model.fit(sample, LIP_INDICES, **options),
        )
    track = Track(np.stack([target[LIP_INDICES], SHAPES[3][LIP_INDICES]]), LIP_INDICES, fps=25)
    np.testing.assert_array_equal(
        fit_module.fit_track(public, track, clamp=2.0), model.fit_track(track, clamp=2.0)
    )
    assert fit_module.max_fit_components(public, LIP_INDICES) == model.max_fit_components(
        LIP_INDICES
    )
    assert fit_module.default_fit_components(public, LIP_INDICES) == (
        model.default_fit_components(LIP_INDICES)
    )
    assert fit_module.fit_noise_gain(public, LIP_INDICES, ridge=0.5) == model.fit_noise_gain(
        LIP_INDICES, ridge=0.5
    )


@pytest.mark.parametrize("name", ["basis", "all_components", "base_coeffs", "eigenvalues"])
def test_the_model_arrays_it_hands_out_are_read_only(name):
    array = getattr(ShapeModel(SHAPES, k=3), name)
    with pytest.raises(ValueError, match="read-only"):
        array[0] = 0.0
