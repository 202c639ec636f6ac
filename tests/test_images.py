"""Base images load as a viewer shows them: EXIF orientation, 16-bit scaling, size limits.

Also the point files a base set is imported from: iBUG ``.pts`` and CSV.
"""

import os
import re
import tracemalloc
import warnings
import zlib
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from lipgl.errors import BaseSetError
from lipgl.model.baseset import BaseSet
from lipgl.model.images import read_image, to_rgb8
from lipgl.model.pointfiles import read_points_csv, read_pts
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


def test_damaged_exif_is_one_lipgl_note_naming_the_file(tmp_path):
    # An EXIF tag that points past the file's end: Pillow skips it with a raw
    # UserWarning from its own source, which the CLI would print as is.
    import io
    import struct

    from lipgl.errors import LipglWarning

    buf = io.BytesIO()
    Image.fromarray(np.full((8, 8, 3), 128, np.uint8)).save(buf, "JPEG")
    ifd = struct.pack("<H", 1) + struct.pack("<HHII", 0x010F, 2, 1000, 9999) + b"\0" * 4
    exif = b"Exif\0\0II*\0" + struct.pack("<I", 8) + ifd
    data = buf.getvalue()
    path = tmp_path / "face.jpg"
    path.write_bytes(data[:2] + b"\xff\xe1" + struct.pack(">H", len(exif) + 2) + exif + data[2:])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rgb = read_image(path, "base 'A'")
    assert rgb.shape == (8, 8, 3)
    assert [w.category for w in caught] == [LipglWarning]
    assert str(caught[0].message) == (
        f"{path}: image of base 'A' was read past damage that Pillow found: Tag data larger "
        "than file. Skipping tag 271; check that it looks right (its EXIF orientation may be "
        "lost)"
    )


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
    with pytest.raises(
        BaseSetError, match=r"bomb\.png: image of base 'A' declares more pixels than"
    ):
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


# --- the point files a base set is imported from (lipgl.model.pointfiles) ---------------


def _pts(tmp_path, text, name="a.pts"):
    path = tmp_path / name
    path.write_bytes(text.encode("utf-8"))
    return path


def test_pts_file_read_as_written(tmp_path, ascii_locale):
    # 1-based pixels as in the file; a UTF-8 comment whatever the locale; "n_points:3" unspaced
    text = "version: 1\n// marqué à la main\nn_points:3\n{\n 10.5 20\n30 40.25\n1 1\n}\n"
    points = read_pts(_pts(tmp_path, text))
    assert points.dtype == np.float64
    assert points.tolist() == [[10.5, 20.0], [30.0, 40.25], [1.0, 1.0]]
    assert read_pts(_pts(tmp_path, "n_points: 0\n{\n}\n")).shape == (0, 2)


@pytest.mark.parametrize(
    "text, message",
    [
        ("version: 1\nn_points: 3:4\n{\n1 2\n}\n", r", line 2: bad n_points 'n_points: 3:4'$"),
        ("{\n1 2\n}\n", r": not an iBUG \.pts file \(needs 'n_points: N' and '\{'\)$"),
        ("n_points: 1\n1 2\n", r": not an iBUG \.pts file"),
        ("n_points: 2\n{\n1 2\n3 4\n", r": missing the closing '\}'$"),
        ("n_points: 1\n{\n1 2 3\n}\n", r", line 3: expected 'x y', got '1 2 3'$"),
        ("n_points: 3\n{\n1 2\n3 4\n}\n", r": n_points says 3 but 2 points are listed$"),
    ],
)
def test_bad_pts_file_named(tmp_path, text, message):
    path = _pts(tmp_path, text)
    with pytest.raises(BaseSetError, match=re.escape(str(path)) + message):
        read_pts(path)


def _csv(tmp_path, text):
    path = tmp_path / "points.csv"
    path.write_bytes(text.encode("utf-8"))
    return path


def test_points_csv_read_per_label(tmp_path, ascii_locale):
    one = _csv(tmp_path, "label,point,x,y\nÁ,0,1.5,2\n")  # a single row, a UTF-8 label
    (points,) = read_points_csv(one, ["Á"])
    assert points.dtype == np.float64 and points.tolist() == [[1.5, 2.0]]
    rows = "x,point,label,y\r\n3,1,B,4\r\n5,0,B,6\r\n7,0,A,8\r\n"  # any column order, CRLF
    a, b = read_points_csv(_csv(tmp_path, rows), ["A", "B"])
    assert a.tolist() == [[7.0, 8.0]] and b.tolist() == [[5.0, 6.0], [3.0, 4.0]]


@pytest.mark.parametrize(
    "text, message",
    [
        ("", r": no data rows \(expected a header label,point,x,y\)$"),
        ("label,point,x,y\n", r": no data rows"),
        (
            "label,point\nA,0\n",
            r": missing column\(s\) x, y; the header must include label,point,x,y$",
        ),
        ("label,point,x,y\nA,0,1,2\nC,0,1,2\n", r", line 3: label 'C' is not one of A, B$"),
        ('label,point,x,y\n"C\r\nD",0,1,2\n', r", line 2: label 'C\\r\\nD' is not one of"),
        ("label,point,x,y\nA,0,1,nan\n", r", line 2: base 'A', point 0 is not finite$"),
        ("label,point,x,y\nA,0,inf,2\n", r", line 2: base 'A', point 0 is not finite$"),
        ("label,point,x,y\nA,0,1,2\nA,-1,1,2\n", r", line 3: point index -1 is negative$"),
        ("label,point,x,y\nA,0,1,2\nA,0,3,4\n", r", line 3: base 'A', point 0 is listed twice$"),
        ("label,point,x,y\nA,1.5,1,2\n", r", line 2: point must be an integer and x, y numbers"),
        ("label,point,x,y\nA,0,1,2\n", r": no rows for base 'B'$"),
        (
            "label,point,x,y\nA,0,1,2\nA,2,1,2\nB,0,1,2\n",
            r": base 'A' lacks point 1 \(points 0\.\.2 must all be listed\)$",
        ),
        ("label,point,x,y\nA,0,\xff,2\n", r": cannot read the CSV file"),
    ],
)
def test_bad_points_csv_named(tmp_path, text, message):
    path = _csv(tmp_path, text)
    if "\xff" in text:
        path.write_bytes(text.encode("latin-1"))  # not UTF-8
    with pytest.raises(BaseSetError, match=re.escape(str(path)) + message):
        read_points_csv(path, ["A", "B"])


# --- pixel formats and refusals of read_image ------------------------------------------


def test_deep_greyscale_scaled_exactly():
    v16 = [0, 128, 129, 257, 385, 386, 32896, 65535]  # / 257, rounded: 0 0 1 1 1 2 128 255
    want = [0, 0, 1, 1, 1, 2, 128, 255]
    little = to_rgb8(Image.fromarray(np.array([v16], dtype=np.uint16)))
    assert little.dtype == np.uint8 and little.shape == (1, 8, 3)
    assert little[0, :, 0].tolist() == want and (little == little[..., :1]).all()
    big = Image.frombytes("I;16B", (8, 1), np.array(v16, dtype=">u2").tobytes())
    assert to_rgb8(big)[0, :, 1].tolist() == want
    wide = Image.fromarray(np.array([[-1000, 0, 25700, 257 * 300, 2**20]], dtype=np.int32))
    assert wide.mode == "I" and to_rgb8(wide)[0, :, 2].tolist() == [0, 0, 100, 255, 255]
    floats = Image.fromarray(np.array([[-5.0, 12.4, 12.6, 254.6, 300.0]], dtype=np.float32))
    assert floats.mode == "F" and to_rgb8(floats)[0, :, 0].tolist() == [0, 12, 13, 255, 255]
    for deep in (little, to_rgb8(big), to_rgb8(wide), to_rgb8(floats)):
        assert deep.dtype == np.uint8 and deep.shape[2] == 3


def test_other_modes_become_rgb():
    rgba = Image.fromarray(np.array([[[10, 20, 30, 0]]], dtype=np.uint8), "RGBA")
    assert to_rgb8(rgba).tolist() == [[[10, 20, 30]]]  # alpha dropped, colour kept
    grey = Image.fromarray(np.array([[7, 200]], dtype=np.uint8), "L")
    assert to_rgb8(grey).tolist() == [[[7, 7, 7], [200, 200, 200]]]
    out = to_rgb8(grey)
    out[0, 0, 0] = 1  # a writable copy of its own
    assert to_rgb8(grey)[0, 0, 0] == 7


def test_missing_or_unopenable_image_named(tmp_path):
    path = tmp_path / "gone.png"
    with pytest.raises(
        BaseSetError, match=rf"^{re.escape(str(path))}: image of base 'A' is missing$"
    ):
        read_image(path, "base 'A'")
    long = tmp_path / ("x" * 300 + ".png")
    with pytest.raises(
        BaseSetError, match=r"x\.png: image of base 'A' cannot be opened \(File name"
    ):
        read_image(long, "base 'A'")
    junk = tmp_path / "junk.png"
    junk.write_bytes(b"not an image at all")
    with pytest.raises(BaseSetError, match=r"junk\.png: image of base 'A' is unreadable \(cannot"):
        read_image(junk, "base 'A'")


def test_size_limit_message_gives_the_sizes(tmp_path):
    # 6050001 px is 6.050001 Mpx ("6.1"), the limit 5950001 px 5.950001 Mpx ("6.0")
    _png_header_only(tmp_path / "mid.png", 6050001, 1, pixels=False)
    with pytest.raises(
        BaseSetError,
        match=r"mid\.png: image of base 'B' is 6050001x1 pixels \(6\.1 Mpx\), more than the limit "
        r"of 6\.0 Mpx; make it smaller, or pass max_pixels= to raise the limit$",
    ):
        read_image(tmp_path / "mid.png", "base 'B'", max_pixels=5_950_001)
    _png_header_only(tmp_path / "tall.png", 2000, 3000, pixels=False)  # 6 Mpx, not W / H
    with pytest.raises(
        BaseSetError, match=r"is 2000x3000 pixels \(6\.0 Mpx\), more than the limit of 5\.0"
    ):
        read_image(tmp_path / "tall.png", "base 'B'", max_pixels=5_000_000)


def test_read_error_gives_the_reason_once():
    mem = Path("/proc/self/mem")  # a regular file whose first bytes cannot be read (EIO)
    if not mem.is_file():
        pytest.skip("needs Linux's /proc")
    with pytest.raises(
        BaseSetError, match=r"^/proc/self/mem: image of x is unreadable \(Input/output error\)$"
    ):
        read_image(mem, "x")


def test_other_pillow_warnings_reach_the_caller(tmp_path):
    path = tmp_path / "p.png"
    Image.fromarray(np.zeros((4, 4), np.uint8), "L").convert("P").save(
        path, transparency=bytes(256)
    )
    with pytest.warns(UserWarning, match="Transparency expressed in bytes"):
        assert read_image(path, "base 'A'").shape == (4, 4, 3)


def test_pillow_bomb_warning_left_to_lipgl_limit(tmp_path):
    # 10000x10000 passes Pillow's warning threshold (~89 Mpx): lipgl's own limit speaks instead
    _png_header_only(tmp_path / "huge.png", 10000, 10000, pixels=False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(BaseSetError, match=r"huge\.png: image of base 'A' is 10000x10000"):
            read_image(tmp_path / "huge.png", "base 'A'")
    assert not [w for w in caught if issubclass(w.category, Image.DecompressionBombWarning)]
