"""The data and the math of the paper: base sets, tracks, the mesh, the shape model and the fit."""

from lipgl.model.baseset import BaseSet
from lipgl.model.mesh import Mesh, build_mesh, triangle_problems
from lipgl.model.shape import ShapeModel, format_variance_table
from lipgl.model.track import Track

__all__ = [
    "BaseSet",
    "Mesh",
    "ShapeModel",
    "Track",
    "build_mesh",
    "format_variance_table",
    "triangle_problems",
]
