"""lipgl's exceptions.

Every user mistake raises a subclass of :class:`LipglError`; each message says
what was wrong, where (file, base label, point index, frame) and what to do.
The classes also derive from ``ValueError`` or ``RuntimeError`` so callers who
do not know lipgl can still catch them the ordinary way.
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
