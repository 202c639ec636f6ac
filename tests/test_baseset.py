"""BaseSet: construction, validation messages, folder format, importers."""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from lipgl.errors import BaseSetError, InputError, LipglWarning
from lipgl.model.baseset import BaseSet
from lipgl.testing import base_labels, face_shapes, smooth_images, tiny_baseset


def _parts(m=3, size=(32, 24), n=24):
    images = smooth_images(m, size)
    points = face_shapes(m, n) * np.array([size[0] / 256, size[1] / 256])
    return list(images), points.copy(), list(base_labels(m))


# ------------------------------------------------------------ construction
def test_construct_from_lists_and_properties():
    images, points, labels = _parts()
    bs = BaseSet(images, [p.tolist() for p in points], labels)
    assert (bs.m, bs.n, bs.width, bs.height, bs.size) == (3, 24, 32, 24, (32, 24))
    assert bs.images.shape == (3, 24, 32, 3) and bs.images.dtype == np.uint8
    assert bs.points.dtype == np.float64
    assert bs.labels == ("A", "I", "U")
    assert bs.index("U") == 2
    with pytest.raises(ValueError):
        bs.points[0, 0, 0] = 1.0  # read-only
    with pytest.raises(ValueError):
        bs.images[0, 0, 0, 0] = 1


def test_constructor_copies_its_inputs():
    images, points, labels = _parts()
    bs = BaseSet(np.stack(images), points, labels)
    points[0, 0, 0] = 5.0
    assert bs.points[0, 0, 0] != 5.0


def test_index_of_unknown_label_names_the_labels():
    bs = tiny_baseset(3)
    with pytest.raises(BaseSetError, match=r"'Z'.*A, I, U"):
        bs.index("Z")


def test_errors_are_value_errors():
    assert issubclass(BaseSetError, InputError) and issubclass(BaseSetError, ValueError)


# ------------------------------------------------------- validation cases
def test_images_of_different_sizes_named():
    images, points, labels = _parts()
    images[2] = np.zeros((24, 30, 3), np.uint8)
    with pytest.raises(BaseSetError, match=r"base 'U' is 30x24.*base 'A' is 32x24"):
        BaseSet(images, points, labels)


def test_image_not_rgb_uint8_named():
    images, points, labels = _parts()
    images[1] = images[1].astype(np.float32)
    with pytest.raises(BaseSetError, match=r"base 'I'.*uint8"):
        BaseSet(images, points, labels)
    images[1] = np.zeros((24, 32), np.uint8)
    with pytest.raises(BaseSetError, match=r"base 'I'.*\(H, W, 3\)"):
        BaseSet(images, points, labels)


def test_different_point_counts_named():
    images, points, labels = _parts()
    pts = list(points)
    pts[1] = pts[1][:-1]
    with pytest.raises(BaseSetError, match=r"base 'I' has 23 points but base 'A' has 24"):
        BaseSet(images, pts, labels)


def test_point_outside_image_named():
    images, points, labels = _parts()
    points[2, 7] = (32.5, 3.0)
    with pytest.raises(BaseSetError, match=r"base 'U', point 7: \(32.5, 3\) is outside"):
        BaseSet(images, points, labels)
    points[2, 7] = (3.0, -0.1)
    with pytest.raises(BaseSetError, match=r"base 'U', point 7"):
        BaseSet(images, points, labels)


def test_points_on_the_border_are_allowed():
    images, points, labels = _parts()
    points[0, 0] = (32.0, 24.0)
    points[0, 1] = (0.0, 0.0)
    assert BaseSet(images, points, labels).points[0, 0, 0] == 32.0


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nan_or_inf_named(bad):
    images, points, labels = _parts()
    points[1, 5, 1] = bad
    with pytest.raises(BaseSetError, match=r"base 'I', point 5: .* not finite"):
        BaseSet(images, points, labels)


def test_duplicate_labels_named():
    images, points, labels = _parts()
    with pytest.raises(BaseSetError, match=r"duplicate label 'A' \(bases 0 and 2\)"):
        BaseSet(images, points, ["A", "I", "A"])


def test_fewer_than_two_bases():
    images, points, labels = _parts()
    with pytest.raises(BaseSetError, match=r"at least 2 bases, got 1"):
        BaseSet(images[:1], points[:1], labels[:1])


def test_label_count_mismatch():
    images, points, labels = _parts()
    with pytest.raises(BaseSetError, match=r"3 images for 2 labels"):
        BaseSet(images, points, labels[:2])


def test_single_string_labels_refused():
    images, points, _ = _parts()
    with pytest.raises(
        BaseSetError,
        match=r"^labels must be a sequence of strings, got the single string 'AIU'; "
        r"write e\.g\. \['A', 'I', 'U', 'E', 'O', 'N'\]$",
    ):
        BaseSet(images, points, "AIU")


def test_triangle_index_out_of_range_named():
    images, points, labels = _parts()
    with pytest.raises(BaseSetError, match=r"triangle 1 uses point index 24, out of range 0..23"):
        BaseSet(images, points, labels, triangles=[[0, 1, 2], [3, 4, 24]])
    with pytest.raises(BaseSetError, match=r"triangle 0 uses point index -1"):
        BaseSet(images, points, labels, triangles=[[-1, 1, 2]])


def test_triangle_shape_and_repeats():
    images, points, labels = _parts()
    with pytest.raises(BaseSetError, match=r"\(t, 3\)"):
        BaseSet(images, points, labels, triangles=[[0, 1]])
    with pytest.raises(BaseSetError, match=r"triangle 0 repeats a point"):
        BaseSet(images, points, labels, triangles=[[0, 1, 1]])
    with pytest.raises(BaseSetError, match=r"integer"):
        BaseSet(images, points, labels, triangles=[[0, 1, 2.5]])


def test_point_names_count_checked():
    images, points, labels = _parts()
    with pytest.raises(BaseSetError, match=r"24 strings"):
        BaseSet(images, points, labels, point_names=["a", "b"])


# --------------------------------------------------------------- folders
def test_save_load_round_trip(tmp_path):
    images, points, labels = _parts()
    tri = [[0, 1, 2], [2, 3, 4]]
    names = [f"p{i}" for i in range(24)]
    bs = BaseSet(images, points, labels, triangles=tri, point_names=names)
    path = bs.save(tmp_path / "set")
    assert path == tmp_path / "set" / "baseset.json"
    doc = json.loads(path.read_text())
    assert doc["format"] == "lipgl-baseset" and doc["version"] == 1
    assert doc["image_size"] == [32, 24]
    assert [b["image"] for b in doc["bases"]] == ["A.png", "I.png", "U.png"]
    back = BaseSet.load(tmp_path / "set")
    assert back == bs
    assert np.array_equal(back.points, bs.points)  # floats survive JSON exactly
    assert BaseSet.load(path) == bs  # the json path works too
    leftovers = [p.name for p in (tmp_path / "set").iterdir() if p.name.startswith(".")]
    assert leftovers == []


def test_save_without_triangles_writes_null(tmp_path):
    bs = tiny_baseset(2, (16, 16))
    doc = json.loads(bs.save(tmp_path).read_text())
    assert doc["triangles"] is None
    assert BaseSet.load(tmp_path).triangles is None


def test_save_refuses_to_overwrite_a_different_set(tmp_path):
    a = tiny_baseset(3, (16, 16), seed=0)
    b = tiny_baseset(3, (16, 16), seed=1)
    a.save(tmp_path)
    a.save(tmp_path)  # the same set again is fine
    with pytest.raises(BaseSetError, match=r"different base set.*overwrite=True"):
        b.save(tmp_path)
    assert BaseSet.load(tmp_path) == a
    b.save(tmp_path, overwrite=True)
    assert BaseSet.load(tmp_path) == b


def test_labels_become_safe_unique_file_names(tmp_path):
    images, points, _ = _parts()
    bs = BaseSet(images, points, ["a/b", "A/B", "../x"])
    doc = json.loads(bs.save(tmp_path).read_text())
    names = [b["image"] for b in doc["bases"]]
    assert len({n.casefold() for n in names}) == 3
    assert all("/" not in n and ".." not in n for n in names)
    assert BaseSet.load(tmp_path) == bs


def _saved(tmp_path):
    bs = tiny_baseset(3, (16, 16))
    path = bs.save(tmp_path / "set")
    return bs, path, json.loads(path.read_text())


def _rewrite(path, doc):
    path.write_text(json.dumps(doc))


def test_load_missing_folder_or_json(tmp_path):
    with pytest.raises(BaseSetError, match=r"baseset.json: no such file"):
        BaseSet.load(tmp_path)


def test_load_bad_json_named(tmp_path):
    (tmp_path / "baseset.json").write_text("{not json")
    with pytest.raises(BaseSetError, match=r"baseset.json: cannot read it as JSON"):
        BaseSet.load(tmp_path)


def test_load_wrong_format_or_version(tmp_path):
    _, path, doc = _saved(tmp_path)
    _rewrite(path, {**doc, "format": "other"})
    with pytest.raises(BaseSetError, match=r"not a lipgl base set"):
        BaseSet.load(path)
    _rewrite(path, {**doc, "version": 99})
    with pytest.raises(BaseSetError, match=r"unsupported version 99"):
        BaseSet.load(path)


def test_load_missing_image_named(tmp_path):
    _, path, doc = _saved(tmp_path)
    (path.parent / "I.png").unlink()
    with pytest.raises(BaseSetError, match=r"I\.png: image of base 'I' is missing"):
        BaseSet.load(path)


def test_load_unreadable_image_named(tmp_path):
    _, path, doc = _saved(tmp_path)
    (path.parent / "U.png").write_bytes(b"this is not a png")
    with pytest.raises(BaseSetError, match=r"U\.png: image of base 'U' is unreadable"):
        BaseSet.load(path)


def test_load_images_of_different_sizes_names_files(tmp_path):
    _, path, doc = _saved(tmp_path)
    Image.fromarray(np.zeros((16, 20, 3), np.uint8)).save(path.parent / "I.png")
    del doc["image_size"]
    _rewrite(path, doc)
    with pytest.raises(BaseSetError, match=r"'I.png' of base 'I' is 20x16 but 'A.png' is 16x16"):
        BaseSet.load(path)


def test_load_image_size_mismatch_named(tmp_path):
    _, path, doc = _saved(tmp_path)
    _rewrite(path, {**doc, "image_size": [17, 16]})
    with pytest.raises(
        BaseSetError, match=r"'A.png' of base 'A' is 16x16 but image_size says 17x16"
    ):
        BaseSet.load(path)


def test_load_malformed_image_size(tmp_path):
    _, path, doc = _saved(tmp_path)
    _rewrite(path, {**doc, "image_size": "16x16"})
    with pytest.raises(BaseSetError, match=r"image_size\" must be \[W, H\], two positive integers"):
        BaseSet.load(path)


def test_load_jpeg_and_grey_images_become_rgb(tmp_path):
    _, path, doc = _saved(tmp_path)
    Image.fromarray(np.full((16, 16), 77, np.uint8)).save(path.parent / "I.jpg", quality=95)
    doc["bases"][1]["image"] = "I.jpg"
    _rewrite(path, doc)
    bs = BaseSet.load(path)
    assert bs.images.shape == (3, 16, 16, 3)
    assert abs(int(bs.images[1, 8, 8, 0]) - 77) <= 2


@pytest.mark.parametrize("name", ["/etc/passwd", "C:\\x.png", "../A.png", "sub/../../A.png"])
def test_load_refuses_paths_leaving_the_folder(tmp_path, name):
    _, path, doc = _saved(tmp_path)
    doc["bases"][0]["image"] = name
    _rewrite(path, doc)
    with pytest.raises(BaseSetError, match=r"base 'A': image path .*(absolute|leaves the folder)"):
        BaseSet.load(path)


def test_load_refuses_symlink_out_of_the_folder(tmp_path):
    _, path, doc = _saved(tmp_path)
    outside = tmp_path / "outside.png"
    Image.fromarray(np.zeros((16, 16, 3), np.uint8)).save(outside)
    os.symlink(outside, path.parent / "link.png")
    doc["bases"][0]["image"] = "link.png"
    _rewrite(path, doc)
    with pytest.raises(BaseSetError, match=r"'link.png' leads outside the folder"):
        BaseSet.load(path)


def test_load_invalid_points_names_file_and_base(tmp_path):
    _, path, doc = _saved(tmp_path)
    doc["bases"][2]["points"][4] = [100.0, 1.0]
    _rewrite(path, doc)
    with pytest.raises(BaseSetError, match=r"baseset.json: base 'U', point 4: .* outside"):
        BaseSet.load(path)


def test_load_malformed_base_entry(tmp_path):
    _, path, doc = _saved(tmp_path)
    del doc["bases"][1]["points"]
    _rewrite(path, doc)
    with pytest.raises(BaseSetError, match=r"bases\[1\] must be an object"):
        BaseSet.load(path)


# -------------------------------------------------------------- importers
def _write_pts(path, pts):
    lines = ["version: 1", f"n_points:  {len(pts)}", "{"]
    lines += [f"{x:.6f} {y:.6f}" for x, y in pts]
    lines.append("}")
    path.write_text("\n".join(lines) + "\n")


def test_from_pts_converts_one_based_pixels(tmp_path):
    images, points, labels = _parts()
    paths = []
    for label, pts in zip(labels, points, strict=True):
        p = tmp_path / f"{label}.pts"
        _write_pts(p, pts + 0.5)  # 1-based: our (0.5, 0.5) is the file's (1, 1)
        paths.append(p)
    bs = BaseSet.from_pts(images, paths, labels)
    np.testing.assert_allclose(bs.points, points, atol=1e-6)


def test_from_pts_reads_image_paths(tmp_path):
    images, points, labels = _parts()
    img_paths, pts_paths = [], []
    for label, img, pts in zip(labels, images, points, strict=True):
        Image.fromarray(img).save(tmp_path / f"{label}.png")
        _write_pts(tmp_path / f"{label}.pts", pts + 0.5)
        img_paths.append(tmp_path / f"{label}.png")
        pts_paths.append(tmp_path / f"{label}.pts")
    bs = BaseSet.from_pts(img_paths, pts_paths, labels)
    assert np.array_equal(bs.images, np.stack(images))


def test_from_pts_bad_file_names_line(tmp_path):
    images, points, labels = _parts()
    p = tmp_path / "A.pts"
    p.write_text("version: 1\nn_points: 2\n{\n1 2\n3 x\n}\n")
    with pytest.raises(BaseSetError, match=r"A\.pts, line 5: expected 'x y'"):
        BaseSet.from_pts(images, [p, p, p], labels)
    p.write_text("version: 1\nn_points: 3\n{\n1 2\n3 4\n}\n")
    with pytest.raises(BaseSetError, match=r"n_points says 3 but 2"):
        BaseSet.from_pts(images, [p, p, p], labels)
    with pytest.raises(BaseSetError, match=r"cannot read the .pts file"):
        BaseSet.from_pts(images, [tmp_path / "nope.pts"] * 3, labels)


def test_from_csv_round_trip_any_row_order(tmp_path):
    images, points, labels = _parts()
    rows = [
        f"{label},{i},{float(x)!r},{float(y)!r}"
        for label, pts in zip(labels, points, strict=True)
        for i, (x, y) in enumerate(pts)
    ]
    rows.reverse()
    path = tmp_path / "points.csv"
    path.write_text("label,point,x,y\n" + "\n".join(rows) + "\n")
    bs = BaseSet.from_csv(images, path, labels)
    assert np.array_equal(bs.points, points)


def test_from_csv_errors_name_line_and_base(tmp_path):
    images, points, labels = _parts(m=2, n=24)
    path = tmp_path / "p.csv"
    good = [f"{lab},{i},1.0,2.0" for lab in labels for i in range(24)]
    path.write_text("label,point,x\n" + "\n".join(good))
    with pytest.raises(BaseSetError, match=r"missing column\(s\) y"):
        BaseSet.from_csv(images, path, labels)
    path.write_text("label,point,x,y\n" + "\n".join(good[:3] + ["Q,0,1,2"]))
    with pytest.raises(BaseSetError, match=r"line 5: label 'Q' is not one of A, I"):
        BaseSet.from_csv(images, path, labels)
    path.write_text("label,point,x,y\n" + "\n".join(good[:3] + ["A,3,one,2"]))
    with pytest.raises(BaseSetError, match=r"line 5: point must be an integer"):
        BaseSet.from_csv(images, path, labels)
    path.write_text("label,point,x,y\n" + "\n".join(good + ["A,3,1,2"]))
    with pytest.raises(BaseSetError, match=r"base 'A', point 3 is listed twice"):
        BaseSet.from_csv(images, path, labels)
    path.write_text("label,point,x,y\n" + "\n".join(g for g in good if g != "I,7,1.0,2.0"))
    with pytest.raises(BaseSetError, match=r"base 'I' lacks point 7"):
        BaseSet.from_csv(images, path, labels)


def test_save_refuses_a_folder_of_other_files(tmp_path):
    folder = tmp_path / "photos"
    folder.mkdir()
    (folder / "B0.png").write_bytes(b"the user's own picture")
    with pytest.raises(BaseSetError, match="holds files but no baseset.json"):
        tiny_baseset(3, (16, 16)).save(folder)
    assert (folder / "B0.png").read_bytes() == b"the user's own picture"
    with pytest.raises(BaseSetError, match="is not a folder"):
        tiny_baseset(3, (16, 16)).save(folder / "B0.png")


def test_overwrite_keeps_other_files_and_drops_the_old_images(tmp_path):
    folder = tmp_path / "set"
    old = BaseSet(
        tiny_baseset(3, (16, 16)).images, tiny_baseset(3, (16, 16)).points, ["X", "Y", "Z"]
    )
    old.save(folder)
    (folder / "notes.txt").write_text("mine")
    new = tiny_baseset(3, (16, 16), seed=1)
    new.save(folder, overwrite=True)
    assert BaseSet.load(folder) == new
    assert sorted(p.name for p in folder.iterdir()) == [
        "A.png",
        "I.png",
        "U.png",
        "baseset.json",
        "notes.txt",
    ]
    assert [p.name for p in tmp_path.iterdir()] == ["set"]  # nothing hidden left beside it


# ------------------------------------------- equality, repr, file details
def test_equality_compares_triangles_labels_and_points():
    images, points, labels = _parts()
    plain = BaseSet(images, points, labels)
    tri_a = BaseSet(images, points, labels, triangles=[[0, 1, 2]])
    tri_b = BaseSet(images, points, labels, triangles=[[0, 1, 3]])
    assert plain == BaseSet(images, points.copy(), labels)
    assert tri_a == BaseSet(images, points, labels, triangles=[[0, 1, 2]])
    assert plain != tri_a and tri_a != plain  # automatic triangles are not these ones
    assert tri_a != tri_b
    assert plain != BaseSet(images, points, ["X", "Y", "Z"])  # same images and points
    moved = points.copy()
    moved[1, 3, 0] += 0.25
    assert plain != BaseSet(images, moved, labels)


def test_repr_counts_triangles_or_says_auto():
    images, points, labels = _parts()
    assert repr(BaseSet(images, points, labels)) == (
        "BaseSet(m=3, n=24, size=(32, 24), labels=('A', 'I', 'U'), triangles=auto)"
    )
    two = BaseSet(images, points, labels, triangles=[[0, 1, 2], [2, 3, 4]])
    assert repr(two).endswith("triangles=2)")


def test_save_creates_missing_parents_and_writes_readable_json(tmp_path):
    bs = tiny_baseset(2, (16, 16))
    path = bs.save(tmp_path / "a" / "b" / "set")
    assert path == tmp_path / "a" / "b" / "set" / "baseset.json"
    assert BaseSet.load(tmp_path / "a" / "b" / "set") == bs
    text = path.read_text(encoding="ascii")
    # one key per line, indented by one space: a file a person can read and diff
    assert text.startswith('{\n "format": "lipgl-baseset",\n "version": 1,\n')
    assert text.endswith("}\n")
    with Image.open(path.parent / "A.png") as im:
        assert im.format == "PNG"


def test_image_file_names_from_labels(tmp_path):
    images, points, _ = _parts()
    long = "x" * 70
    bs = BaseSet(images, points, ["ab", "a b", long])
    doc = json.loads(bs.save(tmp_path).read_text())
    assert [b["image"] for b in doc["bases"]] == ["ab.png", "a_b.png", "x" * 64 + ".png"]
    bs = BaseSet(images, points, ["é", "baseset", "BaseSet.json"])
    doc = json.loads(bs.save(tmp_path / "two").read_text())
    assert [b["image"] for b in doc["bases"]] == ["_.png", "baseset.png", "BaseSet_json.png"]


# ------------------------------------------------------- load refusals
def test_load_missing_folder_names_the_json_it_looked_for(tmp_path):
    with pytest.raises(BaseSetError, match=r"nowhere[/\\]baseset\.json: no such file"):
        BaseSet.load(tmp_path / "nowhere")
    with pytest.raises(BaseSetError, match=r"\(write one with BaseSet\.save\)$"):
        BaseSet.load(tmp_path)
    # a folder whose name ends in .json is still a folder
    bs = tiny_baseset(2, (16, 16))
    bs.save(tmp_path / "odd.json")
    assert BaseSet.load(tmp_path / "odd.json") == bs


def test_load_points_that_are_not_pairs_of_numbers_named(tmp_path):
    _, path, doc = _saved(tmp_path)
    doc["bases"][1]["points"][2] = [1.0, "two"]
    _rewrite(path, doc)
    with pytest.raises(
        BaseSetError, match=r"baseset\.json: base 'I': \"points\" must hold numbers"
    ):
        BaseSet.load(path)
    doc["bases"][1]["points"] = [[1.0, 2.0, 3.0]] * 4
    _rewrite(path, doc)
    with pytest.raises(
        BaseSetError, match=r"base 'I': \"points\" has shape \(4, 3\); expected a list of \[x, y\]"
    ):
        BaseSet.load(path)


def test_load_different_sizes_names_both_files_w_by_h(tmp_path):
    images = np.zeros((2, 12, 20, 3), np.uint8)
    bs = BaseSet(images, [[[1, 1], [6, 1], [4, 6]]] * 2, ["A", "N"])
    path = bs.save(tmp_path)
    Image.fromarray(np.zeros((10, 20, 3), np.uint8)).save(tmp_path / "N.png")
    doc = json.loads(path.read_text())
    del doc["image_size"]
    _rewrite(path, doc)
    with pytest.raises(
        BaseSetError,
        match=r"'N.png' of base 'N' is 20x10 but 'A.png' is 20x12; all base images must "
        r"have the same size$",
    ):
        BaseSet.load(path)


# ------------------------------------------------------- save refusals
def test_save_refusal_messages(tmp_path):
    folder = tmp_path / "photos"
    folder.mkdir()
    (folder / "x.txt").write_text("mine")
    with pytest.raises(
        BaseSetError, match=r"only into an empty or new folder, or over another base set$"
    ):
        tiny_baseset(2, (16, 16)).save(folder)
    a, b = tiny_baseset(2, (16, 16), seed=0), tiny_baseset(2, (16, 16), seed=1)
    a.save(tmp_path / "set")
    with pytest.raises(BaseSetError, match=r"choose another folder or pass overwrite=True$"):
        b.save(tmp_path / "set")


def test_save_over_an_unreadable_json(tmp_path):
    folder = tmp_path / "set"
    tiny_baseset(2, (16, 16), seed=0).save(folder)
    (folder / "baseset.json").write_text("{broken")
    with pytest.raises(
        BaseSetError, match=r"baseset\.json: unreadable \(.*\); pass overwrite=True"
    ):
        tiny_baseset(2, (16, 16), seed=1).save(folder)
    new = tiny_baseset(2, (16, 16), seed=1)
    new.save(folder, overwrite=True)
    assert BaseSet.load(folder) == new


def test_save_over_a_set_that_no_longer_loads_needs_overwrite(tmp_path):
    folder = tmp_path / "set"
    bs = tiny_baseset(2, (16, 16))
    bs.save(folder)
    (folder / "I.png").unlink()  # the old set cannot be read back: not known to be the same
    with pytest.raises(BaseSetError, match=r"different base set"):
        bs.save(folder)
    bs.save(folder, overwrite=True)
    assert BaseSet.load(folder) == bs


# --------------------------------------------------------- importers
def test_importers_take_a_stacked_array_and_triangles(tmp_path):
    images, points, labels = _parts()
    rows = [
        f"{label},{i},{float(x)!r},{float(y)!r}"
        for label, pts in zip(labels, points, strict=True)
        for i, (x, y) in enumerate(pts)
    ]
    csv = tmp_path / "points.csv"
    csv.write_text("label,point,x,y\n" + "\n".join(rows) + "\n")
    tri = [[0, 1, 2], [1, 2, 3]]
    bs = BaseSet.from_csv(np.stack(images), csv, labels, triangles=tri)
    assert np.array_equal(bs.images, np.stack(images))
    assert bs.triangles.tolist() == tri
    paths = []
    for label, pts in zip(labels, points, strict=True):
        _write_pts(tmp_path / f"{label}.pts", pts + 0.5)
        paths.append(tmp_path / f"{label}.pts")
    bs = BaseSet.from_pts(np.stack(images), paths, labels, triangles=tri)
    assert bs.triangles.tolist() == tri
    with pytest.raises(BaseSetError, match=r"got 1 images for 3 labels"):
        BaseSet.from_csv(images[0], csv, labels)  # one (H, W, 3) image is one image


def test_importers_count_their_inputs_and_name_the_base(tmp_path):
    images, points, labels = _parts()
    paths = []
    for label, pts in zip(labels, points, strict=True):
        _write_pts(tmp_path / f"{label}.pts", pts + 0.5)
        paths.append(tmp_path / f"{label}.pts")
    with pytest.raises(BaseSetError, match=r"^got 2 .pts files for 3 labels$"):
        BaseSet.from_pts(images, paths[:2], labels)
    with pytest.raises(BaseSetError, match=r"^got 2 images for 3 labels$"):
        BaseSet.from_pts(images[:2], paths, labels)
    Image.fromarray(images[0]).save(tmp_path / "A.png")
    missing = [tmp_path / "A.png", tmp_path / "I.png", tmp_path / "A.png"]
    with pytest.raises(BaseSetError, match=r"I\.png: image of base 'I' is missing"):
        BaseSet.from_pts(missing, paths, labels)


# -------------------------------------------------- basechecks at their bounds
def test_label_checks():
    images, points, _ = _parts(m=2)
    for bad, shown in (("", "''"), (3, "3"), (None, "None")):
        with pytest.raises(
            BaseSetError, match=rf"^label 1 must be a non-empty string, got {shown}$"
        ):
            BaseSet(images, points, ["A", bad])
    with pytest.raises(BaseSetError, match=r"^duplicate label 'A' \(bases 0 and 1\); labels must"):
        BaseSet(images, points, ["A", "A"])
    with pytest.raises(BaseSetError, match=r"^a base set needs at least 2 bases, got 0"):
        BaseSet([], [], [])
    assert BaseSet(images, points, ("A", "N")).labels == ("A", "N")


def test_image_checks():
    images, points, labels = _parts()
    with pytest.raises(
        BaseSetError,
        match=r"^images must be \(m, H, W, 3\) uint8, got an array of shape \(24, 32, 3\)$",
    ):
        BaseSet(images[0], points, labels)
    with pytest.raises(BaseSetError, match=r"^got 2 images for 3 labels$"):
        BaseSet(np.stack(images[:2]), points, labels)
    images[1] = np.zeros((20, 32, 3), np.uint8)
    with pytest.raises(
        BaseSetError,
        match=r"^images differ in size: base 'I' is 32x20, base 'A' is 32x24 \(W x H\); all base "
        r"images must have the same size$",
    ):
        BaseSet(images, points, labels)


def test_point_checks():
    images, points, labels = _parts()
    with pytest.raises(BaseSetError, match=r"^got 2 point arrays for 3 labels$"):
        BaseSet(images, points[:2], labels)
    with pytest.raises(BaseSetError, match=r"^points of base 'I' are not numbers \("):
        BaseSet(images, [points[0], [["a", "b"]] * 24, points[2]], labels)
    with pytest.raises(
        BaseSetError,
        match=r"^points of base 'U' have shape \(24, 3\); expected \(n, 2\) as \(x, y\)$",
    ):
        BaseSet(images, [points[0], points[1], np.zeros((24, 3))], labels)
    with pytest.raises(BaseSetError, match=r"^points of base 'A' have shape \(48,\)"):
        BaseSet(images, [points[0].ravel(), points[1], points[2]], labels)
    three = [[[1, 1], [6, 1], [4, 6]]] * 3
    assert BaseSet(images, three, labels).n == 3  # three points are enough
    with pytest.raises(BaseSetError, match=r"^base 'A' has 2 points; at least 3 are needed$"):
        BaseSet(images, [p[:2] for p in three], labels)
    with pytest.raises(
        BaseSetError, match=r"^base 'I' has 2 points but base 'A' has 3; every base needs the same"
    ):
        BaseSet(images, [three[0], three[1][:2], three[2]], labels)
    bad = points.copy()
    bad[2, 4] = (np.nan, 1.0)
    bad[2, 9] = (np.inf, 1.0)
    with pytest.raises(
        BaseSetError,
        match=r"^base 'U', point 4: coordinates \(nan, 1\.0\) are not finite \(NaN or inf; 2 such",
    ):
        BaseSet(images, bad, labels)
    out = points.copy()
    out[1, 6] = (1.0, 24.5)
    out[1, 8] = (-0.5, 1.0)
    with pytest.raises(
        BaseSetError,
        match=r"^base 'I', point 6: \(1, 24\.5\) is outside the 32x24 image \(0 <= x <= 32, "
        r"0 <= y <= 24; 2 such point\(s\)\)$",
    ):
        BaseSet(images, out, labels)
    for xy in [(-0.01, 1), (32.01, 1), (1, -0.01), (1, 24.01)]:
        out = points.copy()
        out[0, 5] = xy
        with pytest.raises(BaseSetError, match=r"^base 'A', point 5: .* 1 such point"):
            BaseSet(images, out, labels)
    edge = points.copy()
    edge[0, :4] = [(0, 0), (32, 0), (0, 24), (32, 24)]
    assert BaseSet(images, edge, labels).points[0, :4].tolist() == [
        [0, 0],
        [32, 0],
        [0, 24],
        [32, 24],
    ]


def test_triangle_checks():
    images, points, labels = _parts()
    points = points[:, :4]  # four points: indices 0..3

    def make(tri):
        return BaseSet(images, points, labels, triangles=tri)

    assert make([[0, 1, 2], [1, 2, 3]]).triangles.dtype == np.int64
    assert make(np.array([[0.0, 1.0, 3.0]])).triangles.tolist() == [[0, 1, 3]]  # whole floats
    with pytest.raises(BaseSetError, match=r"^triangles is empty; pass None for automatic"):
        make([])
    with pytest.raises(BaseSetError, match=r"^triangles have shape \(3,\); expected \(t, 3\)"):
        make([0, 1, 2])
    with pytest.raises(BaseSetError, match=r"^triangles have shape \(1, 4\)"):
        make([[0, 1, 2, 3]])
    with pytest.raises(
        BaseSetError, match=r"^triangles must be integer point indices, got dtype bool$"
    ):
        make([[True, False, True]])
    with pytest.raises(
        BaseSetError, match=r"^triangles must be integer point indices, got dtype <U1$"
    ):
        make([["a", "b", "c"]])
    with pytest.raises(
        BaseSetError, match=r"^triangles must be integer point indices, got dtype float64$"
    ):
        make([[0.0, 1.0, np.nan]])
    with pytest.raises(
        BaseSetError, match=r"^triangles must be integer point indices, got dtype float64$"
    ):
        make([[0.0, 1.0, 2.5]])
    with pytest.raises(BaseSetError, match=r"^triangles are not an integer array \("):
        make([[0, 1, 2], [0, 1]])
    with pytest.raises(
        BaseSetError, match=r"^triangle 1 uses point index 4, out of range 0\.\.3 \(2 such triangle"
    ):
        make([[0, 1, 2], [1, 2, 4], [4, 5, 6]])
    with pytest.raises(
        BaseSetError, match=r"^triangle 0 uses point index 9223372036854775808, out"
    ):
        make(np.array([[0.0, 1.0, 2.0**63]]))
    with pytest.raises(BaseSetError, match=r"^triangle 1 repeats a point: \[2, 3, 2\]$"):
        make([[0, 1, 2], [2, 3, 2]])
    with pytest.raises(BaseSetError, match=r"^triangle 0 repeats a point: \[3, 3, 1\]$"):
        make([[3, 3, 1]])


def test_point_names_source_and_sources_checked():
    images, points, labels = _parts()
    with pytest.raises(
        BaseSetError, match=r"^point_names must be a sequence of strings, got 'abc'$"
    ):
        BaseSet(images, points, labels, point_names="abc")
    names = [f"p{i}" for i in range(24)]
    with pytest.raises(
        BaseSetError, match=r"^point_names must be 24 strings \(one per point\), got 24"
    ):
        BaseSet(images, points, labels, point_names=names[:-1] + [5])
    assert BaseSet(images, points, labels, point_names=names).point_names == tuple(names)
    bs = BaseSet(images, points, labels, source=Path("/x/baseset.json"))
    assert bs.source == "/x/baseset.json"
    with pytest.raises(BaseSetError, match=r"^source must be a path \(str\) or None, got 5$"):
        BaseSet(images, points, labels, source=5)
    with pytest.raises(BaseSetError, match=r"^sources must be 3 FrameSource-or-None entries"):
        BaseSet(images, points, labels, sources=[None, None])
    with pytest.raises(BaseSetError, match=r"^sources must be 3 FrameSource-or-None entries"):
        BaseSet(images, points, labels, sources=[None, None, "clip.mp4"])
    assert BaseSet(images, points, labels, sources=[None] * 3).sources == (None, None, None)


# ------------------------------------------------ the json is always UTF-8
def _latin1_default(monkeypatch):
    """Make text files opened without an encoding read as Latin-1 (a Windows-like locale)."""
    import builtins
    import io

    import lipgl.model.baseset as baseset_module

    def latin1_open(file, mode="r", *args, encoding=None, **kw):
        if "b" not in mode and encoding is None:
            encoding = "latin-1"
        return builtins.open(file, mode, *args, encoding=encoding, **kw)

    monkeypatch.setattr(baseset_module, "open", latin1_open, raising=False)
    monkeypatch.setattr(io, "text_encoding", lambda enc, stacklevel=2: enc or "latin-1")


def test_hand_written_utf8_json_reads_the_same_in_any_locale(tmp_path, monkeypatch):
    bs = tiny_baseset(2, (16, 16))
    path = bs.save(tmp_path)
    doc = json.loads(path.read_text())
    doc["bases"][0]["label"] = "É"
    doc["bases"][0]["image"] = "É.png"
    (tmp_path / "A.png").rename(tmp_path / "É.png")
    path.write_text(json.dumps(doc, ensure_ascii=False), encoding="utf-8")
    _latin1_default(monkeypatch)
    back = BaseSet.load(tmp_path)
    assert back.labels == ("É", "I")
    new = tiny_baseset(2, (16, 16), seed=1)
    new.save(tmp_path, overwrite=True)  # the old set's images go, whatever their names
    assert sorted(p.name for p in tmp_path.iterdir()) == ["A.png", "I.png", "baseset.json"]


def test_scheme_given_by_name_is_kept_and_saved(tmp_path):
    images, points, labels = _parts()
    bs = BaseSet(images, points, labels, scheme="lipgl-mediapipe-48")
    assert (bs.scheme.name, bs.scheme.version) == ("lipgl-mediapipe-48", 1)
    doc = json.loads(bs.save(tmp_path).read_text())
    assert doc["scheme"] == {"name": "lipgl-mediapipe-48", "version": 1}
    assert BaseSet(images, points, labels, scheme="custom").scheme is None
    with pytest.raises(BaseSetError, match=r"^scheme must be a Scheme, a name or None, got 48$"):
        BaseSet(images, points, labels, scheme=48)


# ------------------------------------------- load: each refusal worded once, provenance kept
def test_load_refusals_name_the_file_once(tmp_path):
    _, path, doc = _saved(tmp_path)
    cases = [
        ({"bases": 3}, '"bases" must be a non-empty list'),
        ({"bases": []}, '"bases" must be a non-empty list'),
        ({"triangles": [[0, 1, True]]}, '"triangles" must hold numbers only, found True'),
        ({"scheme": 5}, '"scheme" must be {"name": ..., "version": ...} or "custom"'),
    ]
    for change, message in cases:
        _rewrite(path, {**doc, **change})
        with pytest.raises(BaseSetError) as info:
            BaseSet.load(path)
        assert str(info.value) == f"{path}: {message}", change


def test_load_non_square_size_mismatch_gives_w_by_h(tmp_path):
    bs = tiny_baseset(2, (20, 12))  # 20 wide, 12 high
    path = bs.save(tmp_path / "set")
    doc = json.loads(path.read_text())
    _rewrite(path, {**doc, "image_size": [12, 20]})
    with pytest.raises(
        BaseSetError, match=r"'A.png' of base 'A' is 20x12 but image_size says 12x20"
    ):
        BaseSet.load(path)


def test_load_keeps_the_file_and_the_frame_sources(tmp_path):
    from lipgl.model.provenance import Clip, FrameSource

    plain = tiny_baseset(3, (16, 16))
    path = plain.save(tmp_path / "plain")
    back = BaseSet.load(path)
    assert back.source == str(path) and back.sources is None  # no base said where it came from
    clip = Clip("talk.mp4", None, 1234)
    sources = [FrameSource(clip, 5, 0.2), FrameSource(clip, 9, 0.36), FrameSource(clip, 40, 1.6)]
    rich = BaseSet(plain.images, plain.points, plain.labels, sources=sources)
    back = BaseSet.load(rich.save(tmp_path / "rich"))
    assert back.sources == tuple(sources)


def test_overwrite_refuses_to_lose_a_users_file_under_a_new_name(tmp_path):
    """The folder holds a set labelled A, I and the user's own B0.png: a set labelled B0..
    would write over it. Refused, naming it; nothing changes (it used to be replaced)."""
    folder = tmp_path / "userset"
    tiny_baseset(2, (16, 16), seed=0).save(folder)  # labels A, I
    (folder / "B0.png").write_bytes(b"the user's own picture")
    (folder / "B1.png").write_bytes(b"and another")
    (folder / "notes.txt").write_text("mine")
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    new = tiny_baseset(2, (16, 16), seed=1)
    new = BaseSet(new.images, new.points, ("B0", "B1"))
    with pytest.raises(BaseSetError) as caught:
        new.save(folder, overwrite=True)
    assert str(caught.value) == (
        f"{folder}: holds B0.png, B1.png, which the base set saved there does not own, under "
        "a name the new set writes; move it out first"
    )
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before


def test_another_set_does_not_inherit_the_old_sets_visemes(tmp_path):
    """visemes.json was learnt on the old bases: replaced with them (with a warning), kept
    when the same set is saved again; the user's other files stay either way."""
    folder = tmp_path / "set"
    old = tiny_baseset(2, (16, 16), seed=0)
    old.save(folder)
    (folder / "visemes.json").write_text("{}")
    (folder / "notes.txt").write_text("mine")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        old.save(folder)  # the same set again: its visemes still belong
    assert (folder / "visemes.json").read_text() == "{}"
    new = tiny_baseset(2, (16, 16), seed=1)
    with pytest.warns(LipglWarning) as said:
        new.save(folder, overwrite=True)
    assert [str(w.message) for w in said] == [
        f"{folder / 'visemes.json'}: the visemes learnt on the base set replaced there were "
        "removed with it (learn them again for the new bases)"
    ]
    assert said[0].filename == __file__  # pointed at the caller of save
    assert not (folder / "visemes.json").exists() and (folder / "notes.txt").read_text() == "mine"
    assert BaseSet.load(folder) == new


def test_a_link_to_a_base_set_is_followed_and_kept(tmp_path):
    """save(LINK, overwrite=True): the set where LINK points is replaced, LINK stays a link
    to it, and nothing is left beside either (it used to replace the link by a folder)."""
    real = tmp_path / "real"
    tiny_baseset(2, (16, 16), seed=0).save(real)
    link = tmp_path / "link"
    link.symlink_to(real)
    new = tiny_baseset(2, (16, 16), seed=1)
    assert new.save(link, overwrite=True) == link / "baseset.json"
    assert link.is_symlink() and os.readlink(link) == str(real)
    assert BaseSet.load(real) == new and BaseSet.load(link) == new
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link", "real"]


@pytest.mark.parametrize("folder", [".", "..", "/", "sub/.."])
def test_save_refuses_a_folder_without_a_name_of_its_own(folder, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "sub").mkdir()
    with pytest.raises(BaseSetError, match="names no folder of its own"):
        tiny_baseset().save(folder)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sub"]
