"""BaseSet + Renderer + any driver's coefficients -> frames: the paper's synthesis loop.

A driver (:mod:`lipgl.drive`) turns its input into shape coefficients per frame
(a :class:`~lipgl.drive.base.Motion`); :meth:`Synthesizer.render_steps` is the
one loop that draws them: per frame, reconstruct the n points (Eq. 3), compute
the texture weights, inverse to the distance to each base in PC space (Fig. 1),
and draw one GL pass. Frames are yielded one at a time, never held together.
The evaluation, experiment B and the demo render through the same loop.

The Synthesizer only draws. What moves is the drivers' business: a
:class:`~lipgl.model.track.Track` passed to :meth:`Synthesizer.frames` is driven
as ``lipgl render`` drives it (:func:`lipgl.drive.choose.track_driver`, the one
decision: a scheme track's lips fitted with its head pose removed, another
person's retargeted), and another person's base set (experiment B) is the
business of that function or of a :class:`~lipgl.drive.transfer.TransferDriver`.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from lipgl._checks import check_power, check_size
from lipgl.drive.base import Driver, Motion, check_model_for
from lipgl.drive.choose import track_driver
from lipgl.errors import InputError, RenderError, errors_at
from lipgl.gl.renderer import Renderer
from lipgl.model.blend import Blend, frame_weights
from lipgl.model.track import Track
from lipgl.settings import DEFAULTS, Settings

__all__ = ["RenderStep", "Synthesizer", "motion_steps"]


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
    """Draw any driver's motion of a base set: coefficients in, frames out.

    The Synthesizer holds what drawing needs: the base set, the output size, the
    texture rule, the region and the GL backend. How a track moves is decided by
    the drivers (:mod:`lipgl.drive`); :meth:`frames` of a Track asks
    :func:`lipgl.drive.choose.track_driver`, as ``lipgl render`` does.

    Parameters
    ----------
    baseset : BaseSet
        The base set whose images are rendered (m bases, n points, W x H).
    settings : Settings
        The texture rule it draws with (``power``, the exponent of Fig. 1's
        inverse-distance weights, and ``blend``, another rule beside the paper's:
        :class:`lipgl.model.blend.Blend`), and the fit of a Track given to
        :meth:`frames` (``method``, ``k``, ``smooth``, ``align``). Default the
        tool's (:data:`lipgl.settings.DEFAULTS`, as ``lipgl render``); the paper's
        literal settings are :data:`lipgl.settings.PAPER`.
    size : (W_out, H_out), optional
        Output frame size; default the base image size.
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
    >>> with Synthesizer(baseset) as synth, VideoWriter(out, fps=25) as writer:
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
        *,
        settings: Settings = DEFAULTS,
        size: tuple[int, int] | None = None,
        backend: str | None = None,
        region: str | None = None,
    ) -> None:
        if not isinstance(settings, Settings):
            raise InputError(f"settings must be a lipgl.settings.Settings, got {settings!r}")
        if region not in (None, "auto"):
            raise InputError(f'region must be None or "auto", got {region!r}')
        blend = settings.blend
        if blend is not None and not isinstance(blend, Blend):
            raise InputError(f"blend must be a lipgl.model.blend.Blend or None, got {blend!r}")
        if blend is not None:
            blend.check_points(baseset.n)
        power = check_power(settings.power)
        self.baseset = baseset
        self.settings = settings
        self.power = power
        self.blend = None if blend is None or blend.is_paper else blend
        self.size = None if size is None else check_size(size, "size")
        self.backend = backend
        self.region = region
        self._renderer = None
        self._closed = False

    def motion(self, source) -> Motion:
        """The motion ``source`` gives this base set: a Track (driven as render drives
        it, :func:`~lipgl.drive.choose.track_driver`), a Driver or a Motion."""
        if isinstance(source, Track):
            _, source, _ = track_driver(source, self.baseset, settings=self.settings)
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
            A Track is driven as ``lipgl render`` drives it, with this
            Synthesizer's settings (:meth:`motion`); a Driver's
            ``motion(baseset)`` is rendered as it is.

        Returns
        -------
        iterator of (H_out, W_out, 3) uint8, one per frame of the motion
        """
        self._check_open()
        steps = self.render_steps(self.motion(source))
        return (step.frame for step in steps)

    def render_steps(self, motion: Motion) -> Iterator[RenderStep]:
        """THE synthesis loop: per frame reconstruct, texture weights, one GL pass.

        Every rendering of coefficients in lipgl (tracks, drivers, the
        evaluation, experiment B, the demo, batch jobs) goes through here, so they
        draw identical frames for identical coefficients. The model is checked and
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
        rule = self._rule(motion)
        renderer = self.renderer
        if renderer.mouth != (() if rule is None else rule.mouth):
            renderer.set_mouth(None if rule is None else rule.mouth)
        draw = renderer.render if self.region is None else _RegionDraw(renderer)
        steps = motion_steps(motion, self.power, rule, getattr(self.baseset, "source", None))

        def generate() -> Iterator[RenderStep]:
            for t, coeffs, points, weights, mouth, where in steps:
                with errors_at(where):  # a failing frame of a long video names itself
                    # the paper's rule draws as it always did: one weight vector
                    frame = draw(points, weights) if mouth is None else draw(points, weights, mouth)
                yield RenderStep(t, coeffs, points, weights, frame, mouth)

        return generate()

    def _rule(self, motion: Motion) -> Blend | None:
        """The texture rule of a motion: this Synthesizer's blend, else the motion's own."""
        rule = self.blend if self.blend is not None else motion.blend
        if rule is not None:
            rule.check_points(self.baseset.n)
        return None if rule is None or rule.is_paper else rule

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


def motion_steps(motion: Motion, power: float, rule: Blend | None = None, source=None):
    """The frames of a motion before they are drawn: shape and texture weights, one at a time.

    The loop's non-drawing half: :meth:`Synthesizer.render_steps` draws what it
    yields, and the dub places it in the footage before it draws it.

    Parameters
    ----------
    motion : Motion
    power : float
        Exponent of the inverse-distance texture weights.
    rule : Blend or None
        The texture rule (:func:`lipgl.model.blend.frame_weights`).
    source : str or None
        The base set's file, for the name of a failing frame.

    Yields
    ------
    (t, coeffs (c,), shape (n, 2), weights (m,), mouth weights (m,) or None, where)
        ``where`` names the frame (``"frame 17"``, or ``"face/baseset.json, frame 17"``).
    """
    for t, coeffs in enumerate(motion.coeffs):
        where = f"frame {t}" if source is None else f"{source}, frame {t}"
        with errors_at(where):
            # Frame by frame, not vectorised over T: only one frame is alive at a time.
            points = motion.shape(t)
            weights, mouth = frame_weights(motion.model, coeffs, power, rule, shape=points)
        yield t, coeffs, points, weights, mouth, where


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
