"""The one set of synthesis defaults for the whole tool, and the paper's literal settings.

``render``, ``eval``, ``dub`` and the Python API draw the same frames from the
same inputs unless told otherwise: :data:`DEFAULTS` was chosen by measurement
on the shared GRID and CREMA-D clips (docs/results.md: the centred "joint"
model, inverse-distance power 3 and similarity alignment beat the paper's
literal reading on every experiment-A drive). :data:`PAPER` is the paper read
literally (Eq. 3 uncentred, Fig. 1's inverse distance, no alignment), one flag
away (``--paper``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the Blend rules are the model layer's; only their type is named here
    from lipgl.model.blend import Blend

__all__ = ["Settings", "DEFAULTS", "PAPER"]


@dataclass(frozen=True)
class Settings:
    """Shape model, texture weights and alignment of a synthesis.

    Attributes
    ----------
    method : {"paper", "joint"}
        The shape model (:class:`lipgl.model.shape.ShapeModel`).
    power : float
        Exponent of the inverse-distance texture weights.
    align : bool
        Map each tracked frame onto the bases' frame by a similarity first.
    blend : Blend or None
        A texture-weight rule beside the paper's (None: the paper's).
    """

    method: str = "joint"
    power: float = 3.0
    align: bool = True
    blend: Blend | None = None


DEFAULTS = Settings()
"""lipgl's defaults (see the module docstring)."""

PAPER = Settings(method="paper", power=1.0, align=False, blend=None)
"""The paper's settings read literally."""
