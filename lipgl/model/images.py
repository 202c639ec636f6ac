"""Reading base images from files, as they look in an image viewer.

- The EXIF orientation tag is applied (a phone photo stored sideways with
  orientation 6 is turned upright), so points marked on the displayed image
  sit on the face.
- 16-bit and 32-bit integer greyscale images (``I;16``, ``I``) are scaled to 8
  bits (``v / 257``), not clipped: Pillow's own ``convert("RGB")`` clips them to
  255 and loads a 16-bit PNG as all white. Palette, greyscale, CMYK and alpha
  images are converted to RGB (alpha is dropped).
- The size is read from the header before any pixel is decoded: an image of
  more than ``max_pixels`` pixels is refused, naming the file, before it costs
  memory (a 140 KB PNG can declare 12000x12000 pixels: 1.6 GB decoded).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
from PIL import Image, ImageOps, UnidentifiedImageError

from lipgl.errors import BaseSetError, LipglWarning

__all__ = ["MAX_PIXELS", "read_image", "to_rgb8"]

#: Default largest image, in pixels: 40 Mpx holds an 8K frame (7680x4320) and a
#: 6000x6000 photo; pass ``max_pixels=`` to raise it.
MAX_PIXELS = 40_000_000

_HIGH_BIT_GREY = ("I;16", "I;16B", "I;16L", "I;16N", "I")


def to_rgb8(image: Image.Image) -> np.ndarray:
    """A Pillow image as ``(H, W, 3)`` uint8 RGB, deeper greyscale scaled to 8 bits."""
    if image.mode in _HIGH_BIT_GREY:
        values = np.asarray(image).astype(np.float64)
        grey = np.clip(np.rint(values / 257.0), 0, 255).astype(np.uint8)
        return np.repeat(grey[..., None], 3, axis=2)
    if image.mode == "F":  # float greyscale: Pillow's 0..255 convention
        grey = np.clip(np.rint(np.asarray(image)), 0, 255).astype(np.uint8)
        return np.repeat(grey[..., None], 3, axis=2)
    return np.asarray(image.convert("RGB"), dtype=np.uint8).copy()


def read_image(path: Path, what: str, max_pixels: int = MAX_PIXELS) -> np.ndarray:
    """The image file at ``path`` as ``(H, W, 3)`` uint8 RGB, upright.

    Parameters
    ----------
    path : Path
    what : str
        Names the image in errors (e.g. ``"base 'A'"``).
    max_pixels : int
        Largest width x height accepted, checked from the header before decoding.

    Raises
    ------
    BaseSetError
        Missing, unreadable or too large, naming the file.
    """
    try:
        exists = path.is_file()
    except OSError as e:  # a name too long for the file system, and the like
        raise BaseSetError(
            f"{path}: image of {what} cannot be opened ({e.strerror or e})"
        ) from None
    if not exists:
        raise BaseSetError(f"{path}: image of {what} is missing")
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            # Pillow warns past its own bomb limit; lipgl checks max_pixels instead.
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            with Image.open(path) as img:  # reads the header only
                width, height = img.size
                _check_pixels(path, what, width, height, max_pixels)
                rgb = to_rgb8(ImageOps.exif_transpose(img))
        _tell_damage(path, what, caught)
        return rgb
    except BaseSetError:  # the size check's own refusal (a ValueError too): not "unreadable"
        raise
    except Image.DecompressionBombError as e:
        raise BaseSetError(
            f"{path}: image of {what} declares more pixels than an image can sensibly have ({e})"
        ) from None
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError) as e:
        # an OSError's own text repeats the path and an "[Errno N]"; its reason is enough
        reason = e.strerror if isinstance(e, OSError) and e.strerror else e
        raise BaseSetError(f"{path}: image of {what} is unreadable ({reason})") from e


def _tell_damage(path: Path, what: str, caught: list[warnings.WarningMessage]) -> None:
    # Pillow's own warnings (damaged EXIF tags, a truncated chunk it skipped) reach
    # the user as one lipgl note naming the file, not as raw warnings from its source.
    said = dict.fromkeys(str(w.message) for w in caught)
    if said:
        warnings.warn(
            f"{path}: image of {what} was read past damage that Pillow found: "
            f"{'; '.join(said)}; check that it looks right (its EXIF orientation may be lost)",
            LipglWarning,
            stacklevel=3,
        )


def _check_pixels(path: Path, what: str, width: int, height: int, max_pixels: int) -> None:
    if width * height > max_pixels:
        raise BaseSetError(
            f"{path}: image of {what} is {width}x{height} pixels "
            f"({width * height / 1e6:.1f} Mpx), more than the limit of {max_pixels / 1e6:.1f} "
            "Mpx; make it smaller, or pass max_pixels= to raise the limit"
        )
