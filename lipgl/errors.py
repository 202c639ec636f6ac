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
its module; ``tests/test_architecture.py`` checks all of it.
"""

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
