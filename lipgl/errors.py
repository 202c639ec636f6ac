"""lipgl's exceptions.

Every user mistake raises a subclass of :class:`LipglError`; each message says
what was wrong, where (file, base label, point index, frame) and what to do.
The classes also derive from ``ValueError`` or ``RuntimeError`` so callers who
do not know lipgl can still catch them the ordinary way.

A layer with errors of its own subclasses these beside the code that raises them
(``SpeechError`` in :mod:`lipgl.speech.phones` and ``ManifestError`` in
:mod:`lipgl.batch.manifest` are InputErrors, ``AppError`` in :mod:`lipgl.app.jobs`
a LipglError and ValueError), so ``except LipglError`` catches every one. The only
exceptions lipgl defines outside this tree are its stops, BaseExceptions like
KeyboardInterrupt (``JobStopped``, the CLI's SIGTERM), and one that never leaves
its module; ``tests/test_architecture.py`` checks all of it. :func:`errors_at` adds
the place (a file, a frame) to a lipgl error raised far from it.
"""

import contextlib
from collections.abc import Iterator

__all__ = [
    "LipglError",
    "InputError",
    "BaseSetError",
    "TrackError",
    "MeshError",
    "FitError",
    "RenderError",
    "GLUnavailableError",
    "VideoError",
    "LandmarkError",
    "LipglWarning",
    "errors_at",
]


class LipglError(Exception):
    """Base class of every error lipgl raises on purpose."""


class InputError(LipglError, ValueError):
    """Bad data handed to lipgl: arrays of the wrong shape, NaN, bad files."""


class BaseSetError(InputError):
    """A base set (images, points, labels, triangles) is invalid."""


class TrackError(InputError):
    """A track (sample points per frame) is invalid or does not fit a base set."""


class MeshError(InputError):
    """Triangles are degenerate, flipped or do not cover the frame."""


class FitError(InputError):
    """The tracked points cannot determine the shape coefficients."""


class RenderError(LipglError, RuntimeError):
    """The GL renderer failed or was asked for more than the context allows."""


class GLUnavailableError(RenderError):
    """No headless OpenGL 3.3 context could be created."""


class VideoError(LipglError, RuntimeError):
    """A video or audio file could not be read or written."""


class LandmarkError(LipglError, RuntimeError):
    """Automatic landmark tracking failed or is not installed."""


class LipglWarning(UserWarning):
    """Something works but likely not as the user hopes (the CLI prints it as a note)."""


@contextlib.contextmanager
def errors_at(where: str | None) -> Iterator[None]:
    """Prefix ``where`` to the message of any lipgl error raised in the block.

    The error keeps its class and traceback, so callers catch what they caught
    before; only the message gains the place, e.g. ``"face/baseset.json, frame
    17: point 3 is not finite ..."``. Errors found far from the file they come
    from (a base set's mesh built at render time, a frame deep in a video) say
    so this way. Nothing is added when ``where`` is None or empty.

    Parameters
    ----------
    where : str or None
        The place: a file, ``"frame 17"``, or both (``"path, frame 17"``).
    """
    try:
        yield
    except LipglError as exc:
        if where:
            # In place rather than a new instance: subclasses keep any own fields.
            exc.args = (f"{where}: {exc}",)
        raise
