"""lipgl: talking-face synthesis from several real views.

Implements Gao, Mukaigawa and Ohta, *Synthesis of Facial Images with Lip Motion
from Several Real Views*: m base images with n corresponding feature points, a
PCA shape model, least-squares fitting to tracked points, and texture blending
with inverse-distance weights, drawn in one headless OpenGL pass.

Public names are imported lazily so that ``import lipgl`` stays cheap and does
not touch OpenGL or FFmpeg until they are used.
"""

from importlib import import_module

__version__ = "0.1.0"

_EXPORTS = {
    "BaseSet": "lipgl.baseset",
    "Mesh": "lipgl.mesh",
    "build_mesh": "lipgl.mesh",
    "ShapeModel": "lipgl.shape",
    "Track": "lipgl.track",
    "format_variance_table": "lipgl.shape",
    "probe": "lipgl.video",
    "Renderer": "lipgl.render",
    "Synthesizer": "lipgl.synth",
    "VideoWriter": "lipgl.video",
    "write_video": "lipgl.video",
    "read_frames": "lipgl.video",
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


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'lipgl' has no attribute {name!r}")
    value = getattr(import_module(module), name)
    globals()[name] = value
    return value
