"""BaseSet + ShapeModel + Renderer -> frames: the paper's synthesis loop.

Per track (Sec. 3): fit the shape coefficients to the tracked points of every
frame by least squares (all at once: the fit is tiny, and temporal smoothing
needs the whole sequence). Per frame: reconstruct the n points (Eq. 3), compute
the texture weights, inverse to the distance to each base in PC space (Fig. 1),
and draw one GL pass. Frames are yielded one at a time, never held together.

Experiment B (another person): ``transfer_from=A`` fits the track on base set A's
model, carries the motion onto this base set by base label
(:meth:`ShapeModel.transfer`) and renders this base set's images.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator

import numpy as np

from lipgl._checks import check_points, check_size
from lipgl.errors import FitError, InputError, LipglWarning, RenderError
from lipgl.gl.renderer import Renderer
from lipgl.model.shape import ShapeModel


class Synthesizer:
    """Synthesise frames of a base set driven by tracked points.

    Parameters
    ----------
    baseset : BaseSet
        The base set whose images are rendered (m bases, n points, W x H).
    k : int or float, optional
        Principal components of the shape model (``ShapeModel`` semantics: an int
        count, or a float in (0, 1] for a share of the variance). Default: the
        largest k that the track's points determine with a noise gain of at most
        2 (``ShapeModel.default_fit_components``); with ``ridge > 0`` all components
        (the prior determines what the points do not).
    method : {"paper", "joint"}
        Shape model variant, see :class:`lipgl.model.shape.ShapeModel`.
    size : (W_out, H_out), optional
        Output frame size; default the base image size.
    power : float
        Exponent of the inverse-distance texture weights.
    transfer_from : BaseSet, optional
        Fit the track on this base set's model and carry the motion onto ``baseset``
        by label (experiment B). Tracks then index ``transfer_from``'s points.
    smooth : float
        Temporal smoothing of the coefficients passed to ``ShapeModel.fit_track``.
    align, ridge, clamp :
        Fit options passed to ``ShapeModel.fit_track``.
    backend : str, optional
        moderngl backend of the renderer (default ``LIPGL_GL_BACKEND`` or ``"egl"``).

    Examples
    --------
    >>> with Synthesizer(baseset) as synth:                 # doctest: +SKIP
    ...     for frame in synth.frames(track):               # (H, W, 3) uint8 each
    ...         writer.write(frame)
    """

    def __init__(
        self,
        baseset,
        k: int | float | None = None,
        method: str = "paper",
        size: tuple[int, int] | None = None,
        power: float = 1.0,
        transfer_from=None,
        smooth: float = 1.0,
        align: bool = False,
        ridge: float = 0.0,
        clamp=None,
        backend: str | None = None,
    ) -> None:

        self.baseset = baseset
        self.source = transfer_from
        self.k = k
        self.method = method
        self.size = None if size is None else check_size(size, "size")
        try:
            self.power = float(power)
        except (TypeError, ValueError):
            self.power = float("nan")
        if not (np.isfinite(self.power) and self.power >= 0.0):
            raise InputError(f"power must be a finite number >= 0, got {power!r}")
        self.smooth = smooth
        self.align = align
        self.ridge = ridge
        self.clamp = clamp
        self.backend = backend
        if self.source is not None and set(self.source.labels) != set(baseset.labels):
            only_source = sorted(set(self.source.labels) - set(baseset.labels))
            only_target = sorted(set(baseset.labels) - set(self.source.labels))
            raise InputError(
                "transfer_from must have the same base labels as the target base set, since "
                f"the motion is carried over by label: only in transfer_from {only_source}, "
                f"only in the target {only_target}"
            )
        self._shape_model = ShapeModel
        self._models: dict = {}  # (which, k) -> ShapeModel, built once each
        self._renderer = None
        self._closed = False
        # Build the models now, so a bad k, method or base set fails here, not mid-video.
        self._model("target", k)
        if self.source is not None:
            self._model("source", k)

    # ------------------------------------------------------------------ models

    def _model(self, which: str, k):
        """The ShapeModel of "target" (this base set) or "source" with k components."""
        key = (which, k)
        if key not in self._models:
            bs = self.baseset if which == "target" else self.source
            self._models[key] = self._shape_model.from_baseset(bs, k=k, method=self.method)
        return self._models[key]

    def models(self, track):
        """(fit model, render model) for ``track``; one object when not transferring.

        With ``k=None`` the fit model keeps the largest k that the track's points
        determine with a noise gain of at most 2 (``ShapeModel.default_fit_components``),
        so a 10-point track works out of the box and tracking noise is not
        amplified; with ``ridge > 0``, all components. When transferring, the
        render model keeps the user's k, or all components (the carried-over shape
        is a combination of the target bases, which all components represent exactly).
        """
        which = "target" if self.source is None else "source"
        k = self.k
        regularised = isinstance(self.ridge, int | float) and self.ridge > 0
        if k is None and not regularised:  # with ridge > 0 the prior fills in: keep all
            full = self._model(which, None)
            indices = np.asarray(track.indices)
            k = full.default_fit_components(indices)
            if k == 0:
                raise FitError(
                    f"the track's {len(indices)} points determine no shape "
                    "component of the model; track more points, or pass ridge > 0"
                )
            determined = full.max_fit_components(indices)
            if k < determined:
                hint = (
                    "; method='joint' (the centred model) usually does far better from "
                    "few tracked points"
                    if self.method == "paper"
                    else "; pass k= (or ridge > 0) to trade noise for detail"
                )
                warnings.warn(
                    f"the track's {len(indices)} points determine {determined} components of "
                    f"the {self.method!r} shape model, but only {k} keep tracking noise from "
                    f"being amplified more than 2x, so lipgl uses k={k}: the untracked points "
                    f"may follow the motion poorly{hint}",
                    LipglWarning,
                    stacklevel=3,
                )
            k = None if k == full.k else k
        fit_model = self._model(which, k)
        if self.source is None:
            return fit_model, fit_model
        return fit_model, self._model("target", self.k)

    @property
    def renderer(self):
        """The Renderer, created on first use and reused."""
        self._check_open()
        if self._renderer is None:

            self._renderer = Renderer(self.baseset, size=self.size, backend=self.backend)
        return self._renderer

    # ------------------------------------------------------------------ math

    def coefficients(self, track) -> np.ndarray:
        """Shape coefficients of every frame, on this base set's model.

        Returns
        -------
        (T, c) float64
            With ``transfer_from``, the coefficients fitted on the source model and
            transferred onto this base set's model.
        """
        fit_bs = self.source if self.source is not None else self.baseset
        track.check_baseset(fit_bs, allow_other_size=bool(self.align))
        fit_model, render_model = self.models(track)
        coeffs = fit_model.fit_track(
            track, smooth=self.smooth, align=self.align, ridge=self.ridge, clamp=self.clamp
        )
        if fit_model is not render_model:
            coeffs = fit_model.transfer(coeffs, render_model)
        return np.asarray(coeffs, dtype=np.float64)

    def shapes(self, track) -> np.ndarray:
        """The reconstructed n points of every frame, ``(T, n, 2)`` float64."""
        coeffs = self.coefficients(track)  # checks the track first
        _, render_model = self.models(track)
        return np.asarray(render_model.reconstruct(coeffs), dtype=np.float64)

    def weights(self, track) -> np.ndarray:
        """The texture weights of every frame, ``(T, m)`` float64."""
        coeffs = self.coefficients(track)
        _, render_model = self.models(track)
        return np.stack([render_model.texture_weights(c, power=self.power) for c in coeffs])

    # ------------------------------------------------------------------ frames

    def frames(self, track) -> Iterator[np.ndarray]:
        """The synthesised frames of ``track``, one at a time.

        The coefficients of the whole track are fitted (and the renderer made)
        now, so fit and GL errors surface at this call; each frame is then
        reconstructed, weighted and rendered only when the caller takes it
        (nothing holds more than one frame).

        Returns
        -------
        iterator of (H_out, W_out, 3) uint8, ``track.T`` frames
        """
        self._check_open()
        coeffs = self.coefficients(track)
        _, render_model = self.models(track)
        renderer = self.renderer
        power = self.power

        def generate() -> Iterator[np.ndarray]:
            for c in coeffs:
                points = render_model.reconstruct(c)
                weights = render_model.texture_weights(c, power=power)
                yield renderer.render(points, weights)

        return generate()

    def render_shape(self, points, weights=None) -> np.ndarray:
        """Render one shape of this base set.

        Parameters
        ----------
        points : (n, 2) float
            Target points in base-image pixels.
        weights : (m,) float, optional
            Texture weights (>= 0, sum 1). Default: from the shape's projection
            on this base set's model (k as given, else the model's default).

        Returns
        -------
        (H_out, W_out, 3) uint8
        """
        self._check_open()
        if weights is None:

            model = self._model("target", self.k)
            coeffs = model.project(check_points(points, self.baseset.n))
            weights = model.texture_weights(coeffs, power=self.power)
        return self.renderer.render(points, weights)

    # ------------------------------------------------------------------ lifecycle

    def _check_open(self) -> None:
        if self._closed:
            raise RenderError("this Synthesizer is closed; create a new one to render more")

    def close(self) -> None:
        """Close the renderer (if one was made). Safe to call twice."""
        self._closed = True
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> Synthesizer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
