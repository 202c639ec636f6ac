"""BaseSet + Renderer + any driver's coefficients -> frames: the paper's synthesis loop.

A driver (:mod:`lipgl.drive`) turns its input into shape coefficients per frame
(a :class:`~lipgl.drive.base.Motion`); :meth:`Synthesizer.render_steps` is the
one loop that draws them: per frame, reconstruct the n points (Eq. 3), compute
the texture weights, inverse to the distance to each base in PC space (Fig. 1),
and draw one GL pass. Frames are yielded one at a time, never held together.
The evaluation, experiment B and the demo render through the same loop.

A :class:`~lipgl.model.track.Track` passed to :meth:`Synthesizer.frames` is
wrapped in a :class:`~lipgl.drive.track.TrackDriver` (Sec. 3, least squares on
the tracked points) with the Synthesizer's fit options; with ``transfer_from=A``
(experiment B, another person) in a :class:`~lipgl.drive.transfer.TransferDriver`
that fits it on base set A's model and carries the motion over by base label.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from lipgl._checks import check_points, check_size
from lipgl.drive.base import Driver, Motion, check_model_for
from lipgl.drive.track import TrackDriver
from lipgl.drive.transfer import TransferDriver, check_same_labels
from lipgl.errors import InputError, RenderError, errors_at
from lipgl.gl.renderer import Renderer
from lipgl.model.blend import Blend, blend_weights
from lipgl.model.shape import ShapeModel
from lipgl.model.track import Track
from lipgl.settings import DEFAULTS

__all__ = ["RenderStep", "Synthesizer"]


@dataclass(frozen=True, eq=False)
class RenderStep:
    """One frame of :meth:`Synthesizer.render_steps`: what was drawn, and from what.

    Attributes
    ----------
    index : int
        Frame index in the motion.
    coeffs : (c,) float64
        The frame's shape coefficients.
    shape : (n, 2) float64
        The reconstructed points (Eq. 3), in base-image pixels.
    weights : (m,) float64
        The texture weights (Fig. 1; the face's under a ``blend`` rule).
    frame : (H_out, W_out, 3) uint8
        The rendered image.
    mouth_weights : (m,) float64 or None
        The mouth region's weights under a ``blend`` rule with one; None: the
        mouth took ``weights`` like the rest of the face.
    """

    index: int
    coeffs: np.ndarray
    shape: np.ndarray
    weights: np.ndarray
    frame: np.ndarray
    mouth_weights: np.ndarray | None = None


class Synthesizer:
    """Render any driver's motion of a base set: coefficients in, frames out.

    The Synthesizer holds what rendering needs (the base set, output size,
    texture-weight power, the renderer). The fit options below only configure
    the :class:`~lipgl.drive.track.TrackDriver` that wraps a Track passed to
    :meth:`frames` (and :meth:`coefficients`, :meth:`shapes`, :meth:`weights`).

    Parameters
    ----------
    baseset : BaseSet
        The base set whose images are rendered (m bases, n points, W x H).
    k : int or float, optional
        Principal components of the shape model (``ShapeModel`` semantics: an int
        count, or a float in (0, 1] for a share of the variance). Default for a
        track: the largest k that the track's points determine with a noise gain
        of at most 2 (``ShapeModel.default_fit_components``); with ``ridge > 0``
        all components (the prior determines what the points do not).
    method : {"paper", "joint"}
        Shape model variant, see :class:`lipgl.model.shape.ShapeModel`. ``method``
        and ``power`` default to the tool's (:data:`lipgl.settings.DEFAULTS`: "joint",
        3), the same as ``lipgl render``'s; the paper's literal settings are
        :data:`lipgl.settings.PAPER` ("paper", 1). A Track given to :meth:`frames`
        is fitted on its points as they are (:class:`TrackDriver`); to draw a
        track of lipgl's landmark scheme as ``render`` and ``eval`` draw it (head
        pose removed by the stable points, lips fitted, brows as tracked), pass
        ``frames(MouthDriver(track))`` (:class:`lipgl.realface.retarget.MouthDriver`,
        a layer above this one).
    size : (W_out, H_out), optional
        Output frame size; default the base image size.
    power : float
        Exponent of the inverse-distance texture weights.
    transfer_from : BaseSet, optional
        Fit tracks on this base set's model and carry the motion onto ``baseset``
        by label (experiment B). Tracks then index ``transfer_from``'s points.
    smooth : float
        Temporal smoothing of the coefficients passed to ``ShapeModel.fit_track``.
    align, ridge, clamp :
        Fit options passed to ``ShapeModel.fit_track``.
    backend : str, optional
        moderngl backend of the renderer (default ``LIPGL_GL_BACKEND`` or ``"egl"``).
    region : {None, "auto"}
        None (default): every frame is drawn whole. ``"auto"``: for talking heads
        with a static camera, the first frame is drawn whole and kept as a still
        background, and every later frame draws only the face region (the mesh
        triangles between feature points, not those reaching the frame's border
        anchors) over it (``Renderer.render_region``). Inside the region the pixels
        equal the whole-frame render's; outside it they are the first frame's. So
        the region's edge must stay still: draw a ``MouthDriver`` with
        ``brows=False`` (``lipgl render --region auto`` does), since the brows are
        its top edge.
    blend : Blend, optional
        Another texture-weight rule (:class:`lipgl.model.blend.Blend`: fewer,
        nearer bases, or the mouth region's own weights); default None, the
        paper's inverse distance at ``power``.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from lipgl.drive import KeyframeDriver
    >>> from lipgl.model.track import Track
    >>> from lipgl.testing import LIP_INDICES, tiny_baseset
    >>> from lipgl.video import VideoWriter
    >>> baseset = tiny_baseset()  # 6 bases of 64 x 64, labels A I U E O N
    >>> track = Track(baseset.points[:3, LIP_INDICES], LIP_INDICES, fps=25)
    >>> folder = tempfile.TemporaryDirectory()
    >>> out = pathlib.Path(folder.name) / "talk.mp4"
    >>> with Synthesizer(baseset, method="joint") as synth, VideoWriter(out, fps=25) as writer:
    ...     for frame in synth.frames(track):  # (H, W, 3) uint8 each
    ...         writer.write(frame)
    >>> writer.frames_written
    3
    >>> with Synthesizer(baseset) as synth:
    ...     frames = list(synth.frames(KeyframeDriver([(0, "N"), (0.4, "A")], fps=25)))
    >>> len(frames), frames[0].shape
    (11, (64, 64, 3))
    >>> folder.cleanup()
    """

    def __init__(
        self,
        baseset,
        k: int | float | None = None,
        method: str = DEFAULTS.method,
        size: tuple[int, int] | None = None,
        power: float = DEFAULTS.power,
        transfer_from=None,
        smooth: float = DEFAULTS.smooth,
        align: bool = False,
        ridge: float = 0.0,
        clamp=None,
        backend: str | None = None,
        region: str | None = None,
        blend: Blend | None = None,
    ) -> None:
        if region not in (None, "auto"):
            raise InputError(f'region must be None or "auto", got {region!r}')
        self.region = region
        if blend is not None and not isinstance(blend, Blend):
            raise InputError(f"blend must be a lipgl.model.blend.Blend or None, got {blend!r}")
        if blend is not None:
            blend.check_points(baseset.n)
        self.blend = None if blend is None or blend.is_paper else blend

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
        if self.source is not None:
            check_same_labels(self.source, baseset, what="transfer_from")
        self._renderer = None
        self._closed = False
        # Build the models now, so a bad k, method or base set fails here, not mid-video;
        # the target model also gives render_shape its default weights.
        self._target_model = ShapeModel.from_baseset(baseset, k=k, method=method)
        if self.source is not None:
            ShapeModel.from_baseset(self.source, k=k, method=method)

    # ------------------------------------------------------------------ drivers

    def driver(self, track) -> Driver:
        """The driver of ``track`` with this Synthesizer's fit options.

        A :class:`~lipgl.drive.track.TrackDriver` on this base set, or with
        ``transfer_from`` a :class:`~lipgl.drive.transfer.TransferDriver` that fits
        on the source and renders this base set's model (the user's k, or all
        components: the carried-over shape is a combination of the target bases,
        which all components represent exactly).
        """
        fit = TrackDriver(
            track,
            k=self.k,
            method=self.method,
            smooth=self.smooth,
            align=self.align,
            ridge=self.ridge,
            clamp=self.clamp,
        )
        if self.source is None:
            return fit
        return TransferDriver(self.source, fit, k=self.k, method=self.method)

    def models(self, track) -> tuple[ShapeModel, ShapeModel]:
        """(fit model, render model) for ``track``; one object when not transferring.

        See :meth:`lipgl.drive.track.TrackDriver.model` for the default k.
        """
        driver = self.driver(track)
        if isinstance(driver, TransferDriver):
            fit_model = driver.driver.model(self.source)
            return fit_model, driver.target_model(self.baseset, self.method)
        fit_model = driver.model(self.baseset)
        return fit_model, fit_model

    def motion(self, source) -> Motion:
        """The motion ``source`` gives this base set: a Track (fitted), a Driver or a Motion."""
        if isinstance(source, Track):
            source = self.driver(source)
        if not isinstance(source, Driver):
            raise InputError(
                "expected a Track, a Motion or a driver with a motion(baseset) method, got "
                f"{type(source).__name__}"
            )
        return source.motion(self.baseset)

    @property
    def renderer(self):
        """The Renderer, created on first use and reused."""
        self._check_open()
        if self._renderer is None:
            mouth = None if self.blend is None else self.blend.mouth
            self._renderer = Renderer(
                self.baseset, size=self.size, backend=self.backend, mouth=mouth
            )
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
        return np.array(self.motion(track).coeffs)

    def shapes(self, track) -> np.ndarray:
        """The reconstructed n points of every frame, ``(T, n, 2)`` float64."""
        return self.motion(track).shapes()

    def weights(self, track) -> np.ndarray:
        """The texture weights of every frame, ``(T, m)`` float64 (the face's under a blend)."""
        motion = self.motion(track)
        rule = self._rule(motion)
        if rule is None:
            return motion.texture_weights(self.power)
        steps = zip(motion.coeffs, motion.shapes(), strict=True)
        return np.stack([self._weights_of(motion.model, c, s, rule)[0] for c, s in steps])

    # ------------------------------------------------------------------ frames

    def frames(self, source) -> Iterator[np.ndarray]:
        """The synthesised frames of a track or of any driver, one at a time.

        The coefficients of the whole motion are made (fitted, for a track) and
        the renderer is created now, so fit and GL errors surface at this call;
        each frame is then reconstructed, weighted and rendered only when the
        caller takes it (nothing holds more than one frame).

        Parameters
        ----------
        source : Track, Driver or Motion
            A Track is fitted by :meth:`driver`'s TrackDriver (this Synthesizer's
            fit options); a Driver's ``motion(baseset)`` is rendered as it is.

        Returns
        -------
        iterator of (H_out, W_out, 3) uint8, one per frame of the motion
        """
        self._check_open()
        return self.render_motion(self.motion(source))

    def render_motion(self, motion: Motion) -> Iterator[np.ndarray]:
        """Render given coefficients: the frames of :meth:`render_steps`.

        Parameters
        ----------
        motion : Motion
            ``(T, c)`` coefficients on a model of this base set.

        Returns
        -------
        iterator of T (H_out, W_out, 3) uint8
        """
        steps = self.render_steps(motion)
        return (step.frame for step in steps)

    def render_steps(self, motion: Motion) -> Iterator[RenderStep]:
        """THE synthesis loop: per frame reconstruct, texture weights, one GL pass.

        Every rendering of coefficients in lipgl (tracks, drivers, the
        evaluation, experiment B, the demo) goes through here, so they draw
        identical frames for identical coefficients. The model is checked and
        the renderer made at the call; frames are drawn as they are taken.

        Parameters
        ----------
        motion : Motion
            ``(T, c)`` coefficients on a model built on this base set.

        Returns
        -------
        iterator of T RenderStep (coefficients, shape, weights and frame)

        Raises
        ------
        InputError
            The motion's model was built on another base set.
        RenderError
            The Synthesizer is closed.
        LipglError
            A frame fails while it is drawn (points that are not finite, invalid
            weights, a GL error): raised as it was, its message prefixed with the
            frame index and, for a base set read from a file, the file, e.g.
            ``"face/baseset.json, frame 17: point 3 is not finite ..."``.
        """
        self._check_open()
        check_model_for(motion.model, self.baseset)
        model = motion.model
        coeffs = motion.coeffs
        rule = self._rule(motion)
        renderer = self.renderer
        if renderer.mouth != (() if rule is None else rule.mouth):
            renderer.set_mouth(None if rule is None else rule.mouth)
        source = getattr(self.baseset, "source", None)

        draw = renderer.render if self.region is None else _RegionDraw(renderer)

        def generate() -> Iterator[RenderStep]:
            for t, c in enumerate(coeffs):
                # A failing frame of a long video names itself (and the base set's file).
                with errors_at(f"frame {t}" if source is None else f"{source}, frame {t}"):
                    # Frame by frame, not vectorised over T: only one frame is alive at a time.
                    points = motion.shape(t)
                    weights, mouth = self._weights_of(model, c, points, rule)
                    # the paper's rule draws as it always did: one weight vector
                    frame = draw(points, weights) if mouth is None else draw(points, weights, mouth)
                yield RenderStep(t, c, points, weights, frame, mouth)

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
        mouth = None
        if weights is None:
            model = self._target_model
            coeffs = model.project(check_points(points, self.baseset.n))
            weights, mouth = self._weights_of(model, coeffs, points, self.blend)
        if mouth is None:
            return self.renderer.render(points, weights)
        return self.renderer.render(points, weights, mouth)

    def _rule(self, motion: Motion) -> Blend | None:
        """The texture rule of a motion: this Synthesizer's blend, else the motion's own."""
        rule = self.blend if self.blend is not None else motion.blend
        if rule is not None:
            rule.check_points(self.baseset.n)
        return None if rule is None or rule.is_paper else rule

    def _weights_of(self, model, coeffs, points, rule: Blend | None):
        """(face weights, mouth weights or None) of one frame: the paper's, or the rule's."""
        if rule is None:
            return model.texture_weights(coeffs, power=self.power), None
        return blend_weights(rule, model, coeffs, self.power, shape=points)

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


class _RegionDraw:
    """``region="auto"``: the first frame whole, later frames only the face region over it."""

    def __init__(self, renderer: Renderer) -> None:
        self.renderer = renderer
        tri = np.asarray(renderer.mesh.triangles)
        # Triangles between feature points only: those reaching a border anchor span
        # the (static) background, and are what makes a whole frame expensive.
        inner = tri[(tri < renderer.n).all(axis=1)]
        self.region = renderer.region(inner) if len(inner) else None
        self.background: np.ndarray | None = None
        self._under: np.ndarray | None = None  # the background as RGBA, for render_region

    def __call__(self, points: np.ndarray, weights: np.ndarray, mouth=None) -> np.ndarray:
        # mouth None: the paper's rule, one weight vector everywhere
        if self.background is None or self.region is None:
            frame = self.renderer.render(points, weights, mouth)
            self.background = frame
            self._under = np.concatenate([frame, np.zeros_like(frame[..., :1])], axis=2)
            return frame.copy()
        # The region drawn over the background's box on the GL side: the box read back
        # is the finished pixels, pasted whole (no masked copy on the CPU).
        rgba, (x0, y0, x1, y1) = self.renderer.render_region(
            points, weights, self.region, mouth, under=self._under
        )
        frame = self.background.copy()
        frame[y0:y1, x0:x1] = rgba[..., :3]
        return frame
