"""Base images load as a viewer shows them: EXIF orientation, 16-bit scaling, size limits."""

import os
import tracemalloc
import zlib

import numpy as np
import pytest
from PIL import Image

from lipgl.errors import BaseSetError
from lipgl.model.baseset import BaseSet
from lipgl.model.images import read_image
from lipgl.testing import tiny_baseset


def test_16_bit_greyscale_png_is_scaled_not_clipped(tmp_path):
    grey = (np.arange(40 * 30).reshape(30, 40) * 50 % 65536).astype(np.uint16)
    Image.fromarray(grey).save(tmp_path / "g.png")
    assert Image.open(tmp_path / "g.png").mode.startswith("I")
    image = read_image(tmp_path / "g.png", "base 'A'")
    assert image.shape == (30, 40, 3) and image.dtype == np.uint8
    expected = np.rint(grey / 257.0)
    assert np.abs(image[..., 0].astype(float) - expected).max() <= 0.5
    assert abs(image.mean() - expected.mean()) < 0.5  # Pillow's convert gave ~255


def test_exif_orientation_is_applied(tmp_path):
    # A landscape picture stored sideways: orientation 6 means "rotate 90 degrees
    # clockwise to display", so the stored 30x40 image displays as 40x30.
    shown = np.zeros((30, 40, 3), dtype=np.uint8)
    shown[:5, :8] = (255, 0, 0)  # a red block at the displayed top-left
    stored = np.rot90(shown, k=1)  # what a camera held sideways writes
    exif = Image.Exif()
    exif[0x0112] = 6
    Image.fromarray(np.ascontiguousarray(stored)).save(tmp_path / "p.jpg", exif=exif, quality=95)
    image = read_image(tmp_path / "p.jpg", "base 'A'")
    assert image.shape == (30, 40, 3)
    assert image[2, 3, 0] > 200 and image[2, 3, 1] < 60  # red at the top-left, as displayed
    assert image[25, 35, 0] < 60


def _png_header_only(path, width, height, pixels=True):
    """A tiny PNG that declares width x height 8-bit RGB pixels (all zero, deflated).

    ``pixels=False`` leaves the image data empty: enough for what is refused from the header.
    """

    def chunk(kind, data):
        body = kind + data
        return len(data).to_bytes(4, "big") + body + zlib.crc32(body).to_bytes(4, "big")

    header = width.to_bytes(4, "big") + height.to_bytes(4, "big") + bytes([8, 2, 0, 0, 0])
    row = b"\x00" + bytes(3 * width)
    compressor = zlib.compressobj(9)
    data = b"".join(compressor.compress(row) for _ in range(height if pixels else 0))
    data += compressor.flush()
    path.write_bytes(
        b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", data) + chunk(b"IEND", b"")
    )


def test_large_image_refused_from_its_header_before_decoding(tmp_path):
    path = tmp_path / "big.png"
    _png_header_only(path, 12000, 12000)  # ~140 KB on disk, 432 MB decoded
    tracemalloc.start()
    try:
        with pytest.raises(BaseSetError, match=r"big\.png: image of base 'A' is 12000x12000"):
            read_image(path, "base 'A'")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 50e6
    # the caller can raise the limit (checked on a smaller image that decodes cheaply)
    _png_header_only(tmp_path / "mid.png", 300, 200)
    with pytest.raises(BaseSetError, match="pass max_pixels= to raise the limit"):
        read_image(tmp_path / "mid.png", "base 'A'", max_pixels=50_000)
    assert read_image(tmp_path / "mid.png", "base 'A'", max_pixels=60_000).shape == (200, 300, 3)


def test_decompression_bomb_names_the_file(tmp_path):
    path = tmp_path / "bomb.png"
    _png_header_only(path, 30000, 30000, pixels=False)
    with pytest.raises(BaseSetError, match=r"bomb\.png"):
        read_image(path, "base 'A'")


def test_baseset_load_passes_the_limit(tmp_path):
    bases = tiny_baseset()
    bases.save(tmp_path / "set")
    with pytest.raises(BaseSetError, match="max_pixels="):
        BaseSet.load(tmp_path / "set", max_pixels=10)
    assert BaseSet.load(tmp_path / "set") == bases


def test_unreadable_image_says_why_in_one_line(tmp_path):
    path = tmp_path / "a.png"
    Image.fromarray(np.zeros((4, 4, 3), np.uint8)).save(path)
    path.chmod(0)
    try:
        if os.access(path, os.R_OK):  # root reads anything: make it unreadable another way
            path.chmod(0o644)
            path.write_bytes(b"\x89PNG\r\n\x1a\n" + b"\x00" * 10)
        with pytest.raises(BaseSetError, match=r"a\.png: image of base 'A' is unreadable") as err:
            read_image(path, "base 'A'")
        assert "[Errno" not in str(err.value)
    finally:
        path.chmod(0o644)
