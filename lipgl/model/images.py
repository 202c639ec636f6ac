"""Reading base images from files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError

from lipgl.errors import BaseSetError

__all__ = ["read_image"]


def read_image(path: Path, what: str) -> np.ndarray:
    """The image file at ``path`` as ``(H, W, 3)`` uint8 RGB; ``what`` names it in errors."""
    if not path.is_file():
        raise BaseSetError(f"{path}: image of {what} is missing")
    try:
        with Image.open(path) as img:
            return np.asarray(img.convert("RGB"), dtype=np.uint8).copy()
    except (UnidentifiedImageError, OSError, ValueError) as e:
        raise BaseSetError(f"{path}: image of {what} is unreadable ({e})") from e
