"""lipgl: talking-face synthesis from several real views.

Implements Gao, Mukaigawa and Ohta, *Synthesis of Facial Images with Lip Motion
from Several Real Views*: m base images with n corresponding feature points, a
PCA shape model, least-squares fitting to tracked points, and texture blending
with inverse-distance weights, drawn in one headless OpenGL pass.

Public names are imported lazily so that ``import lipgl`` stays cheap and does
not touch OpenGL or FFmpeg until they are used; ``dir(lipgl)`` and type checkers
see them all.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING

__version__ = "0.1.0"

#: public name -> the module that defines it
_EXPORTS = {
    "BaseSet": "lipgl.model.baseset",
    "Track": "lipgl.model.track",
    "Mesh": "lipgl.model.mesh",
    "build_mesh": "lipgl.model.mesh",
    "ShapeModel": "lipgl.model.shape",
    "format_variance_table": "lipgl.model.shape",
    "Similarity": "lipgl.geometry",
    "Renderer": "lipgl.gl.renderer",
    "Driver": "lipgl.drive",
    "TrackDriver": "lipgl.drive",
    "TransferDriver": "lipgl.drive",
    "KeyframeDriver": "lipgl.drive",
    "MouthDriver": "lipgl.drive",
    "track_driver": "lipgl.drive",
    "Synthesizer": "lipgl.synth",
    "Settings": "lipgl.settings",
    "DEFAULTS": "lipgl.settings",
    "PAPER": "lipgl.settings",
    "VideoWriter": "lipgl.video",
    "write_video": "lipgl.video",
    "read_frames": "lipgl.video",
    "probe": "lipgl.video",
    "LipglError": "lipgl.errors",
    "InputError": "lipgl.errors",
    "BaseSetError": "lipgl.errors",
    "TrackError": "lipgl.errors",
    "MeshError": "lipgl.errors",
    "FitError": "lipgl.errors",
    "RenderError": "lipgl.errors",
    "GLUnavailableError": "lipgl.errors",
    "VideoError": "lipgl.errors",
    "LandmarkError": "lipgl.errors",
    "LipglWarning": "lipgl.errors",
}

__all__ = ["__version__", *_EXPORTS]

if TYPE_CHECKING:  # what the lazy __getattr__ below returns, for IDEs and type checkers
    from lipgl.drive import (
        Driver,
        KeyframeDriver,
        MouthDriver,
        TrackDriver,
        TransferDriver,
        track_driver,
    )
    from lipgl.errors import (
        BaseSetError,
        FitError,
        GLUnavailableError,
        InputError,
        LandmarkError,
        LipglError,
        LipglWarning,
        MeshError,
        RenderError,
        TrackError,
        VideoError,
    )
    from lipgl.geometry import Similarity
    from lipgl.gl.renderer import Renderer
    from lipgl.model.baseset import BaseSet
    from lipgl.model.mesh import Mesh, build_mesh
    from lipgl.model.shape import ShapeModel, format_variance_table
    from lipgl.model.track import Track
    from lipgl.settings import DEFAULTS, PAPER, Settings
    from lipgl.synth import Synthesizer
    from lipgl.video import VideoWriter, probe, read_frames, write_video


#: subpackages reachable as attributes after ``import lipgl`` (``lipgl.speech.from_text``)
_SUBMODULES = (
    "batch",
    "demo",
    "drive",
    "dub",
    "eval",
    "geometry",
    "gl",
    "model",
    "realface",
    "speech",
    "synth",
    "testing",
    "video",
)


def __getattr__(name: str):
    if name in _SUBMODULES:
        return import_module(f"lipgl.{name}")  # the import binds it in this namespace
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'lipgl' has no attribute {name!r}")
    value = getattr(import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__) | set(_SUBMODULES))
