"""The one way lipgl writes a file, and the one way it resolves a path inside a folder.

Every file lipgl writes (base sets, tracks, JSON, PNG sheets, MP4) is written
under a hidden temporary name in the target's own folder, flushed to disk, and
renamed over the target only when complete: an interruption leaves the previous
file intact and no half-written one. The temporary file is created with mode
0o666, so the user's umask gives it the same permissions as any new file (0644
under umask 022), and the rename keeps them.
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path, PurePosixPath, PureWindowsPath

from lipgl.errors import InputError

__all__ = ["atomic_write", "atomic_write_text", "temp_path", "inside"]


def _new_temp(path: Path) -> Path:
    """Create an empty, unique file next to ``path`` (``O_EXCL``, mode 0o666 & ~umask)."""
    suffix = path.suffix or ".tmp"
    for _ in range(100):
        temp = path.with_name(f".{path.name}.partial-{secrets.token_hex(4)}{suffix}")
        try:
            fd = os.open(temp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        except OSError as exc:
            raise InputError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from exc
        os.close(fd)
        return temp
    raise InputError(f"cannot create a temporary file next to {str(path)!r}")  # pragma: no cover


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextmanager
def temp_path(path: str | os.PathLike) -> Iterator[Path]:
    """A temporary file beside ``path``, renamed over it when the block ends without error.

    For writers that need a file name of their own (PyAV, Pillow). On any
    exception, KeyboardInterrupt and SystemExit included, the temporary file is
    removed and ``path`` is left as it was.

    Yields
    ------
    Path
        The temporary file (empty, with the final suffix so that format detection works).
    """
    path = Path(path)
    temp = _new_temp(path)
    try:
        yield temp
        _fsync(temp)
        os.replace(temp, path)
    except BaseException:
        temp.unlink(missing_ok=True)
        raise


def atomic_write(path: str | os.PathLike, write: Callable[[Path], None]) -> Path:
    """Write ``path`` all-or-nothing: ``write(temp)`` fills a temporary file that is then renamed.

    Parameters
    ----------
    path : path
        The target; its folder must exist.
    write : callable(Path) -> None
        Writes the whole content to the path it is given.

    Returns
    -------
    Path
        ``path``.
    """
    with temp_path(path) as temp:
        write(temp)
    return Path(path)


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """:func:`atomic_write` of a UTF-8 text."""
    return atomic_write(path, lambda p: p.write_text(text, encoding="utf-8"))


def inside(
    root: Path, name: object, where: str, error: type[Exception] = InputError, what: str = "path"
) -> Path:
    """``root / name`` if ``name`` is a relative path that stays inside ``root``.

    Absolute paths, drive letters, ``..`` and symbolic links that lead out of
    ``root`` are refused with ``error`` naming ``where``.
    """
    if not isinstance(name, str) or not name:
        raise error(f"{where}: {what} must be a file name, got {name!r}")
    if "\x00" in name:
        raise error(f"{where}: {what} {name!r} contains a NUL character")
    if PurePosixPath(name).is_absolute() or PureWindowsPath(name).is_absolute():
        raise error(f"{where}: {what} {name!r} is absolute; paths must be relative to the folder")
    if PureWindowsPath(name).drive:
        raise error(f"{where}: {what} {name!r} is absolute; paths must be relative to the folder")
    if ".." in PurePosixPath(name.replace("\\", "/")).parts:
        raise error(f"{where}: {what} {name!r} leaves the folder ('..' is refused)")
    path = root / name
    real_root = root.resolve()
    try:
        real = path.resolve()
    except (OSError, ValueError) as exc:
        raise error(f"{where}: {what} {name!r} cannot be resolved: {exc}") from exc
    if not real.is_relative_to(real_root):
        raise error(
            f"{where}: {what} {name!r} leads outside the folder (through a link to "
            f"{real}); keep the files inside {real_root}"
        )
    return path
