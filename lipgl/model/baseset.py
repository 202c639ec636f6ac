"""Base images with corresponding feature points (the paper's B_1 .. B_m).

A :class:`BaseSet` holds m images of one face, all the same size, the n feature
points marked on each (pixel coordinates, x right, y down, origin at the top-left
corner of the image, pixel (r, c) centred at (c + 0.5, r + 0.5)), one unique label
per base (``"A" "I" "U" "E" "O" "N"`` in the paper) and optionally a list of
triangles over the n points.

Folder format (``BaseSet.save`` / ``BaseSet.load``): a ``baseset.json`` beside the
image files::

    {
      "format": "lipgl-baseset",
      "version": 1,
      "image_size": [W, H],
      "bases": [{"label": "A", "image": "A.png", "points": [[x, y], ...]}, ...],
      "triangles": [[0, 1, 2], ...],      # optional; null or absent = automatic
      "point_names": ["lip_outer_0", ...] # optional, n names
      "scheme": {"name": "lipgl-mediapipe-48", "version": 1}  # or "custom"
    }

A base cut from a video also records its ``"source"``: the clip, the frame index
and its time (:mod:`lipgl.model.provenance`).

Image paths are relative to the folder; absolute paths and paths that leave the
folder (through ``..`` or a symbolic link) are refused. Images are PNG or JPEG
(anything Pillow reads), converted to RGB.
"""

from __future__ import annotations

import json
import os
import re
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from PIL import Image

from lipgl._checks import json_numbers, json_size
from lipgl._io import atomic_folder, check_folder_name, inside
from lipgl.errors import BaseSetError, InputError, LipglWarning
from lipgl.model.basechecks import check_base_points, check_images, check_labels, check_triangles
from lipgl.model.images import MAX_PIXELS, read_image
from lipgl.model.pointfiles import read_points_csv, read_pts
from lipgl.model.provenance import FrameSource, Scheme

__all__ = ["BaseSet", "FORMAT", "VERSION", "JSON_NAME", "VISEMES", "VISEMES_JSON"]


def _image_path(root: Path, name, where: str) -> Path:
    """``root / name`` for an image named in ``baseset.json`` (relative, inside the folder)."""
    return inside(root, name, where, BaseSetError, what="image path")


#: The paper's six base labels: five vowels and N, the closed mouth (speech maps its
#: phones onto them, lipgl.speech.visemes).
VISEMES = ("A", "I", "U", "E", "O", "N")

FORMAT = "lipgl-baseset"
VERSION = 1
JSON_NAME = "baseset.json"
#: Viseme shapes learnt for a base set's points (lipgl.speech.visemes): they belong to
#: the bases they were learnt on, and go when another base set replaces them.
VISEMES_JSON = "visemes.json"


def _readonly(array: np.ndarray) -> np.ndarray:
    array = np.array(array, copy=True)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class BaseSet:
    """m base images of one face with n corresponding feature points.

    Parameters
    ----------
    images : (m, H, W, 3) uint8 array, or a sequence of m (H, W, 3) uint8 arrays
        RGB base images, all the same size.
    points : (m, n, 2) float array, or a sequence of m (n, 2) arrays
        Feature points (x, y) in pixels of each image; every point must lie in
        the image, ``0 <= x <= W`` and ``0 <= y <= H``.
    labels : sequence of m str
        Unique, non-empty base labels (e.g. ``"A" "I" "U" "E" "O" "N"``).
    triangles : (t, 3) int array or None
        Triangles over the n points; None lets :func:`lipgl.model.mesh.build_mesh`
        triangulate the mean shape.
    point_names : sequence of n str or None
        Optional names of the points (kept through save/load).
    source : str or None
        Where the base set was read from (:meth:`load` sets the ``baseset.json``
        path), so that errors found later (a mesh, a frame) can name the file.
        Not part of equality and not saved.
    scheme : Scheme, str or None
        The landmark scheme the points follow (``lipgl-mediapipe-48 v1`` for the
        base sets of :mod:`lipgl.realface`; a bare name means version 1), saved in
        ``baseset.json``, so that points of another scheme can be refused instead
        of driving the wrong points. None: hand-marked points (``"custom"``).
    sources : sequence of m FrameSource-or-None, or None
        Where each base came from (clip, frame, time; see
        :mod:`lipgl.model.provenance`), saved in ``baseset.json``. Not part of
        equality.

    Raises
    ------
    BaseSetError
        When any of the above does not hold; the message names the base label,
        the point or triangle index and the offending value.

    Examples
    --------
    >>> import numpy as np
    >>> imgs = np.zeros((2, 8, 8, 3), np.uint8)
    >>> pts = [[[1, 1], [6, 1], [4, 6]], [[1, 1], [6, 2], [4, 7]]]
    >>> bs = BaseSet(imgs, pts, ["A", "N"])
    >>> bs.m, bs.n, bs.size
    (2, 3, (8, 8))
    """

    images: np.ndarray
    points: np.ndarray
    labels: tuple[str, ...]
    triangles: np.ndarray | None = None
    point_names: tuple[str, ...] | None = None
    # Provenance only: the same images and points are the same base set wherever read.
    source: str | None = field(default=None, compare=False)
    scheme: Scheme | None = None
    sources: tuple[FrameSource | None, ...] | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        labels = check_labels(self.labels)
        images = check_images(self.images, labels)
        points = check_base_points(self.points, labels, images.shape[2], images.shape[1])
        triangles = check_triangles(self.triangles, points.shape[1])
        names = self.point_names
        if names is not None:
            if isinstance(names, str):
                raise BaseSetError(f"point_names must be a sequence of strings, got {names!r}")
            names = tuple(names)
            if len(names) != points.shape[1] or not all(isinstance(s, str) for s in names):
                raise BaseSetError(
                    f"point_names must be {points.shape[1]} strings (one per point), "
                    f"got {len(names)} entries"
                )
        object.__setattr__(self, "labels", labels)
        object.__setattr__(self, "images", _readonly(images))
        object.__setattr__(self, "points", _readonly(points))
        object.__setattr__(self, "triangles", None if triangles is None else _readonly(triangles))
        object.__setattr__(self, "point_names", names)
        source = self.source
        if isinstance(source, os.PathLike):
            source = os.fspath(source)
        if source is not None and not isinstance(source, str):
            raise BaseSetError(f"source must be a path (str) or None, got {source!r}")
        try:
            object.__setattr__(self, "scheme", Scheme.coerce(self.scheme))
        except InputError as exc:
            raise BaseSetError(str(exc)) from None
        object.__setattr__(self, "sources", _check_sources(self.sources, len(labels)))
        object.__setattr__(self, "source", source)

    # ----------------------------------------------------------------- shape
    @property
    def m(self) -> int:
        """Number of bases."""
        return self.images.shape[0]

    @property
    def n(self) -> int:
        """Number of feature points per base."""
        return self.points.shape[1]

    @property
    def width(self) -> int:
        """Image width W in pixels."""
        return self.images.shape[2]

    @property
    def height(self) -> int:
        """Image height H in pixels."""
        return self.images.shape[1]

    @property
    def size(self) -> tuple[int, int]:
        """Image size (W, H) in pixels."""
        return (self.width, self.height)

    def index(self, label: str) -> int:
        """Position of the base called ``label``.

        Raises
        ------
        BaseSetError
            When no base has that label.
        """
        try:
            return self.labels.index(label)
        except ValueError:
            raise BaseSetError(
                f"no base labelled {label!r}; the labels are {', '.join(self.labels)}"
            ) from None

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, BaseSet):
            return NotImplemented
        same_tri = (self.triangles is None and other.triangles is None) or (
            self.triangles is not None
            and other.triangles is not None
            and np.array_equal(self.triangles, other.triangles)
        )
        return (
            self.labels == other.labels
            and self.point_names == other.point_names
            and same_tri
            and np.array_equal(self.images, other.images)
            and np.array_equal(self.points, other.points)
        )

    __hash__ = None  # type: ignore[assignment]  # arrays inside: not hashable

    def __repr__(self) -> str:
        tri = "auto" if self.triangles is None else str(len(self.triangles))
        return (
            f"BaseSet(m={self.m}, n={self.n}, size={self.size}, "
            f"labels={self.labels}, triangles={tri})"
        )

    # ------------------------------------------------------------- load/save
    @classmethod
    def load(cls, folder: str | os.PathLike, max_pixels: int = MAX_PIXELS) -> BaseSet:
        """Read a base set folder (see the module docstring for the format).

        Images are read as a viewer shows them (EXIF orientation applied, 16-bit
        scaled to 8 bits; see :mod:`lipgl.model.images`).

        Parameters
        ----------
        folder : path
            The folder holding ``baseset.json``, or the path of that json file.
        max_pixels : int
            Largest image (width x height) accepted, checked before decoding.

        Raises
        ------
        BaseSetError
            Missing or malformed json, an image path that is absolute or leaves
            the folder, a missing or unreadable image, or invalid data; the
            message starts with the json file's path.
        """
        path = Path(folder)
        json_path = (
            path if path.suffix.lower() == ".json" and not path.is_dir() else path / JSON_NAME
        )
        root = json_path.parent
        if not json_path.is_file():
            raise BaseSetError(
                f"{json_path}: no such file; a base set folder holds a {JSON_NAME} "
                "(write one with BaseSet.save)"
            )
        try:
            with open(json_path, encoding="utf-8") as f:
                doc = json.load(f)
        except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
            raise BaseSetError(f"{json_path}: cannot read it as JSON ({e})") from e
        where = str(json_path)
        if not isinstance(doc, dict) or doc.get("format") != FORMAT:
            raise BaseSetError(f'{where}: not a lipgl base set (expected "format": "{FORMAT}")')
        if type(doc.get("version")) is not int or doc["version"] != VERSION:
            raise BaseSetError(
                f"{where}: unsupported version {doc.get('version')!r}; this lipgl reads "
                f"version {VERSION}"
            )
        bases = doc.get("bases")
        if not isinstance(bases, list) or not bases:
            raise BaseSetError(f'{where}: "bases" must be a non-empty list')
        images, points, labels, sources = [], [], [], []
        for j, entry in enumerate(bases):
            if not isinstance(entry, dict) or not {"label", "image", "points"} <= set(entry):
                raise BaseSetError(
                    f'{where}: bases[{j}] must be an object with "label", "image" and "points"'
                )
            label = entry["label"]
            labels.append(label)
            image_path = _image_path(root, entry["image"], f"{where}: base {label!r}")
            images.append(read_image(image_path, f"base {label!r}", max_pixels))
            points.append(_points_array(entry["points"], f"{where}: base {label!r}"))
            source = entry.get("source")
            sources.append(
                None
                if source is None
                else FrameSource.from_json(source, f"{where}: base {label!r}", BaseSetError)
            )
        size = doc.get("image_size")
        if size is not None:
            size = json_size(size, f'{where}: "image_size"', BaseSetError)
            for label, image, entry in zip(labels, images, bases, strict=True):
                if list(image.shape[1::-1]) != list(size):
                    raise BaseSetError(
                        f"{where}: image {entry['image']!r} of base {label!r} is "
                        f"{image.shape[1]}x{image.shape[0]} but image_size says "
                        f"{size[0]}x{size[1]}"
                    )
        triangles = doc.get("triangles")
        if triangles is not None:  # JSON triangles: integers only (true is no index)
            triangles = json_numbers(triangles, f'{where}: "triangles"', BaseSetError)
        # outside the try: its message names the file already
        scheme = Scheme.from_json(doc.get("scheme"), where, BaseSetError)
        try:
            return cls(
                _stack_images(images, labels, bases),
                points,
                labels,
                triangles,
                doc.get("point_names"),
                source=where,
                scheme=scheme,
                sources=sources if any(v is not None for v in sources) else None,
            )
        except BaseSetError as e:
            raise BaseSetError(f"{where}: {e}") from None

    def save(self, folder: str | os.PathLike, overwrite: bool = False) -> Path:
        """Write the base set as a folder: PNG images and ``baseset.json``, all or nothing.

        The images and the json are written into a new hidden folder beside
        ``folder``, which then takes its place (see :func:`lipgl._io.atomic_folder`):
        an interrupted save leaves the previous base set, or none, never a mix of
        old and new images. Other files of the folder (not the old set's images
        or json) are kept, except the old set's ``visemes.json`` when another
        base set replaces it (its shapes were learnt on the old bases; a
        warning says so). A symlink to a folder is followed: the set is written
        where it points, and the link stays.

        Parameters
        ----------
        folder : path
            Created if missing (parents too). An existing folder must be empty or
            hold a lipgl base set.
        overwrite : bool
            Replace a different base set already saved there. Saving the same
            base set again is always allowed.

        Returns
        -------
        Path
            The path of the written ``baseset.json``.

        Raises
        ------
        BaseSetError
            When the folder holds another base set and ``overwrite`` is False, or
            holds files but no base set, or is not a folder, or holds a file of
            its own under a name the new set writes (named: it would be lost).
        """
        check_folder_name(folder, BaseSetError)
        given = Path(folder)
        # A link to a base set: replace the set where it points, keep the link.
        root = Path(os.path.realpath(given)) if given.is_symlink() else given
        json_path = root / JSON_NAME
        old_files = _existing_set_files(root, json_path, overwrite, self)
        root.parent.mkdir(parents=True, exist_ok=True)
        names = _image_names(self.labels)
        if root.is_dir() and JSON_NAME in old_files:  # known: the set saved there owns these
            theirs = sorted(
                n for n in {*names, JSON_NAME} if (root / n).exists() and n not in old_files
            )
            if theirs:
                raise BaseSetError(
                    f"{given}: holds {', '.join(theirs)}, which the base set saved there does "
                    "not own, under a name the new set writes; move it out first"
                )
        if VISEMES_JSON in old_files and (root / VISEMES_JSON).exists():
            warnings.warn(
                f"{given / VISEMES_JSON}: the visemes learnt on the base set replaced there "
                "were removed with it (learn them again for the new bases)",
                LipglWarning,
                stacklevel=2,
            )
        doc = {
            "format": FORMAT,
            "version": VERSION,
            "image_size": [self.width, self.height],
            "bases": [
                {"label": label, "image": name, "points": pts.tolist()}
                for label, name, pts in zip(self.labels, names, self.points, strict=True)
            ],
            "triangles": None if self.triangles is None else self.triangles.tolist(),
        }
        if self.point_names is not None:
            doc["point_names"] = list(self.point_names)
        doc["scheme"] = "custom" if self.scheme is None else self.scheme.to_json()
        if self.sources is not None:
            for entry, source in zip(doc["bases"], self.sources, strict=True):
                if source is not None:
                    entry["source"] = source.to_json()

        def write(temp: Path) -> None:
            for name, image in zip(names, self.images, strict=True):
                Image.fromarray(np.ascontiguousarray(image)).save(temp / name, format="PNG")
            (temp / JSON_NAME).write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")

        atomic_folder(root, write, keep=lambda name: name not in old_files)
        return given / JSON_NAME

    # -------------------------------------------------------------- importers
    @classmethod
    def from_pts(
        cls,
        images: Sequence[np.ndarray | str | os.PathLike],
        pts_paths: Sequence[str | os.PathLike],
        labels: Sequence[str],
        triangles=None,
    ) -> BaseSet:
        """Build a base set from iBUG ``.pts`` landmark files, one per image.

        iBUG files (300-W, menpo) count pixels from 1, as Matlab does: the
        top-left pixel is at (1, 1). In lipgl's convention that pixel's centre is
        (0.5, 0.5), so every coordinate is converted as ``x = x_pts - 0.5``,
        ``y = y_pts - 0.5``.

        Parameters
        ----------
        images : sequence of m (H, W, 3) uint8 arrays or image paths
        pts_paths : sequence of m paths to ``.pts`` files
        labels : sequence of m str
        triangles : (t, 3) int or None

        Raises
        ------
        BaseSetError
            A missing or malformed ``.pts`` file (file and line named), a
            missing or unreadable image, or invalid data.
        """
        labels = list(labels)
        if len(pts_paths) != len(labels):
            raise BaseSetError(f"got {len(pts_paths)} .pts files for {len(labels)} labels")
        points = [read_pts(Path(p)) - 0.5 for p in pts_paths]
        return cls(_images_from(images, labels), points, labels, triangles)

    @classmethod
    def from_csv(
        cls,
        images: Sequence[np.ndarray | str | os.PathLike],
        csv_path: str | os.PathLike,
        labels: Sequence[str],
        triangles=None,
    ) -> BaseSet:
        """Build a base set from one CSV file of points.

        The CSV has a header row ``label,point,x,y`` (columns in any order,
        further columns ignored) and one row per base and point: ``label`` is
        the base label, ``point`` the 0-based point index, ``x, y`` the position
        in lipgl's pixel convention (pixel (r, c) centred at (c + 0.5, r + 0.5)).
        Every label must list points ``0 .. n-1`` exactly once, rows in any order.

        Parameters
        ----------
        images : sequence of m (H, W, 3) uint8 arrays or image paths, in the order of ``labels``
        csv_path : path
        labels : sequence of m str
        triangles : (t, 3) int or None

        Raises
        ------
        BaseSetError
            A missing column, a bad number (line named), a label in the CSV that
            is not in ``labels`` or the other way round, a missing or repeated
            point index.
        """
        labels = list(labels)
        points = read_points_csv(Path(csv_path), labels)
        return cls(_images_from(images, labels), points, labels, triangles)


# ---------------------------------------------------------------- file I/O
def _points_array(value, where: str) -> np.ndarray:
    pts = json_numbers(value, f'{where}: "points"', BaseSetError)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise BaseSetError(f'{where}: "points" has shape {pts.shape}; expected a list of [x, y]')
    return pts


def _check_sources(sources, m: int) -> tuple[FrameSource | None, ...] | None:
    if sources is None:
        return None
    sources = tuple(sources)
    if len(sources) != m or not all(s is None or isinstance(s, FrameSource) for s in sources):
        raise BaseSetError(f"sources must be {m} FrameSource-or-None entries (one per base)")
    return sources


def _stack_images(images: list[np.ndarray], labels: list, bases: list) -> list[np.ndarray]:
    # Name the files when sizes differ: the constructor only knows labels.
    first = images[0].shape
    for image, label, entry in zip(images, labels, bases, strict=True):
        if image.shape != first:
            raise BaseSetError(
                f"image {entry['image']!r} of base {label!r} is {image.shape[1]}x{image.shape[0]}"
                f" but {bases[0]['image']!r} is {first[1]}x{first[0]}; all base images must "
                "have the same size"
            )
    return images


def _images_from(images, labels: list) -> list[np.ndarray]:
    if isinstance(images, np.ndarray):
        return list(images) if images.ndim == 4 else [images]
    images = list(images)
    if len(images) != len(labels):
        raise BaseSetError(f"got {len(images)} images for {len(labels)} labels")
    out = []
    for label, image in zip(labels, images, strict=True):
        if isinstance(image, str | os.PathLike):
            out.append(read_image(Path(image), f"base {label!r}"))
        else:
            out.append(np.asarray(image))
    return out


def _existing_set_files(root: Path, json_path: Path, overwrite: bool, new: BaseSet) -> set[str]:
    """The names in ``root`` that belong to the base set saved there (replaced by a save).

    Refuses a folder that is a file, one holding files but no base set, and (without
    ``overwrite``) one holding a different base set.
    """
    if not root.exists():
        return set()
    if not root.is_dir():
        raise BaseSetError(f"{root}: exists and is not a folder; choose another folder")
    if not json_path.is_file():
        if any(root.iterdir()):
            raise BaseSetError(
                f"{root}: the folder holds files but no {JSON_NAME}; a base set is written "
                "only into an empty or new folder, or over another base set"
            )
        return set()
    try:
        old = json.loads(json_path.read_text(encoding="utf-8"))
        images = {entry["image"] for entry in old["bases"] if isinstance(entry["image"], str)}
    except (OSError, ValueError, KeyError, TypeError) as e:
        if not overwrite:
            raise BaseSetError(
                f"{json_path}: unreadable ({e}); pass overwrite=True to replace it"
            ) from None
        # What the broken set owned is unknown: only its json (and visemes) go, and the
        # new set's images replace files of their names (overwrite=True asked for it).
        return {VISEMES_JSON}
    try:
        same = BaseSet.load(root) == new
    except BaseSetError:
        same = False
    if not same and not overwrite:
        raise BaseSetError(
            f"{json_path}: a different base set is already saved there; choose "
            "another folder or pass overwrite=True"
        )
    # The same set saved again keeps its visemes; another one does not inherit them.
    return {JSON_NAME, *images} if same else {JSON_NAME, VISEMES_JSON, *images}


def _image_names(labels: tuple[str, ...]) -> list[str]:
    """PNG file names from labels: safe characters, unique even on case-insensitive disks."""
    names, seen = [], set()
    for j, label in enumerate(labels):
        stem = re.sub(r"[^A-Za-z0-9_-]", "_", label)[:64] or "base"
        if stem.casefold() in seen or stem.casefold() == JSON_NAME.casefold():
            stem = f"{stem}_{j}"
        seen.add(stem.casefold())
        names.append(f"{stem}.png")
    return names
