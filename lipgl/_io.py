"""The one way lipgl writes a file, and the one way it resolves a path inside a folder.

Every file lipgl writes (base sets, tracks, JSON, PNG sheets, MP4) is written
under a hidden temporary name in the target's own folder, flushed to disk, and
renamed over the target only when complete: an interruption leaves the previous
file intact and no half-written one. The temporary file is created with mode
0o666, so the user's umask gives it the same permissions as any new file (0644
under umask 022), and the rename keeps them.

Three shapes of the same discipline: :func:`atomic_write` (a callable writes the
whole file), :func:`temp_path` (a ``with`` block writes it), and
:class:`PendingFile` (a streaming writer, such as the video encoder, writes it
over time and then commits or aborts).

All three refuse a target that exists and is not a regular file (a device such
as ``/dev/null``, a FIFO, a socket, a folder): the rename would replace the node
itself, which for root means a regular file where ``/dev/null`` was.
:func:`check_output` adds what only the caller knows: the output must not be one
of the run's inputs, nor a file inside an input folder (a base set).
"""

from __future__ import annotations

import ctypes
import errno
import glob
import os
import secrets
import shutil
import stat
import threading
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path, PurePosixPath, PureWindowsPath

from lipgl._signals import signals_deferred
from lipgl._temps import _PENDING, hold, sweep_stale, unpend
from lipgl.errors import InputError, LipglError

__all__ = [
    "PendingFile",
    "UnwritableOutput",
    "all_or_none",
    "atomic_folder",
    "atomic_write",
    "atomic_write_text",
    "check_folder_name",
    "check_output",
    "inside",
    "read_text_file",
    "resolved",
    "temp_path",
]


_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISSOCK, "a socket"),
)


def _not_regular(path: Path) -> str | None:
    """What ``path`` is (symlinks followed) when it exists and is not a regular file."""
    try:
        mode = os.stat(path).st_mode
    except (OSError, ValueError):  # missing, a dangling link, a NUL byte: nothing to replace
        return None
    if stat.S_ISREG(mode):
        return None
    return next((kind for test, kind in _KINDS if test(mode)), "not a regular file")


def _refuse_non_regular(path: Path, error: type[Exception], what: str = "output") -> None:
    kind = _not_regular(path)
    if kind is not None:
        raise error(
            f"cannot write {what} {str(path)!r}: it is {kind}, not a regular file; "
            "lipgl replaces only regular files: choose a file name"
        )


def resolved(path: str | os.PathLike, what: str, error: type[Exception] = InputError) -> Path:
    """``path`` with symbolic links followed, or ``error`` naming it."""
    text = os.fspath(path)
    if "\x00" in str(text):
        raise error(f"{what} {text!r} contains a NUL character")
    try:
        return Path(text).resolve()
    except (OSError, RuntimeError, ValueError) as exc:  # RuntimeError: a link loop
        raise error(f"{what} {text!r} cannot be resolved: {exc}") from exc


def check_folder_name(folder: str | os.PathLike, error: type[Exception] = InputError) -> None:
    """Refuse a folder to write that has no name of its own (``.``, ``..``, ``/``, the cwd).

    A folder is written beside itself and swapped in (:func:`atomic_folder`):
    the current folder would be swapped from under the shell that runs lipgl.
    """
    name = Path(os.path.normpath(os.fspath(folder))).name
    try:
        here = Path(os.fspath(folder)).resolve() == Path.cwd().resolve()
    except (OSError, RuntimeError, ValueError):  # no cwd, a loop: resolved() says so later
        here = False
    if name in ("", ".", "..") or here:
        raise error(
            f"{os.fspath(folder)!r} names no folder of its own (the current folder, its "
            "parent or the root); give the base set's folder by name, e.g. bases/"
        )


def _same_file(a: Path, b: Path) -> bool:
    """True when ``a`` and ``b`` name one file (the same path, or a hard link of it)."""
    if a == b:
        return True
    try:
        return os.path.samefile(a, b)
    except (OSError, ValueError):
        return False


def check_output(
    path: str | os.PathLike,
    inputs: Iterable[str | os.PathLike | None] = (),
    input_folders: Iterable[str | os.PathLike | None] = (),
    what: str = "output",
    error: type[Exception] = InputError,
) -> Path:
    """Refuse an output that would replace an input of the run or a non-regular file.

    Called before any work: an output resolving (symbolic links followed) to
    one of ``inputs``, or to anything inside one of ``input_folders``, would
    destroy what the run reads; one that exists and is not a regular file
    (device, FIFO, socket, folder) would be replaced by a regular file. An
    existing unrelated regular file may be replaced.

    Parameters
    ----------
    path : path
        The output to be written.
    inputs : iterable of path or None
        The files the run reads (None entries are skipped).
    input_folders : iterable of path or None
        Folders the run reads (a base set): nothing inside them may be written.
    what : str
        How messages name the output ("output", "--json").
    error : exception class
        Raised with one line naming the output and the input it would replace.

    Returns
    -------
    Path
        ``path``.
    """
    target = resolved(path, what, error)
    shown = os.fspath(path)
    _refuse_non_regular(Path(shown), error, what)
    for source in inputs:
        if source is None:
            continue
        real = resolved(source, "input", error)
        if _same_file(target, real):
            via = "" if str(real) == os.path.abspath(shown) else f" (through {str(real)!r})"
            raise error(
                f"{what} {shown!r} is the input {os.fspath(source)!r}{via}; writing it would "
                "destroy the input: choose another output name"
            )
    for folder in input_folders:
        if folder is None:
            continue
        real = resolved(folder, "input folder", error)
        if target == real or target.is_relative_to(real):
            raise error(
                f"{what} {shown!r} is inside the input folder {os.fspath(folder)!r}; lipgl "
                "does not write into a folder it reads: choose an output outside it"
            )
    return Path(shown)


#: The largest text input lipgl reads (a track, cues, a map, visemes): a track of
#: several hours at 25 fps is well under it; /dev/zero or a 100 GB file is not read.
MAX_TEXT_BYTES = 512 * 1024 * 1024


class UnreadableInput(InputError, OSError):
    """An input that is no regular file, or too large to read: its message says which.

    An OSError too, so that every reader's ``except OSError`` words it as it words
    any file it cannot read (its own error, naming the file).
    """

    def __str__(self) -> str:
        return str(self.args[0])


def read_text_file(path: str | os.PathLike, encoding: str = "utf-8") -> str:
    """The text of an input file, refusing what would block or fill the memory.

    A FIFO would block the read for ever and a device (``/dev/zero``) read until
    memory runs out: only a regular file (symlinks followed) of at most
    :data:`MAX_TEXT_BYTES` is read.

    Raises
    ------
    FileNotFoundError, UnicodeDecodeError, OSError
        As ``Path.read_text``; :class:`UnreadableInput` (an OSError) for a FIFO, a
        device, a socket, a folder or a file over the limit, its message naming which.
    """
    kind = _not_regular(Path(path))
    if kind is not None:
        raise UnreadableInput(f"it is {kind}, not a regular file")
    size = os.stat(path).st_size  # FileNotFoundError for a missing file, as read_text's
    if size > MAX_TEXT_BYTES:
        raise UnreadableInput(
            f"it holds {size:,} bytes, more than the {MAX_TEXT_BYTES:,} lipgl reads as a text input"
        )
    return Path(path).read_text(encoding=encoding)


def _new_temp(path: Path, error: type[Exception] = InputError) -> Path:
    """Create an empty, unique file next to ``path`` (``O_EXCL``, mode 0o666 & ~umask)."""
    _refuse_non_regular(path, error)
    sweep_stale(path.parent, f".{glob.escape(path.name)}.partial-*")
    suffix = path.suffix or ".tmp"
    for _ in range(100):
        temp = path.with_name(f".{path.name}.partial-{secrets.token_hex(4)}{suffix}")
        _PENDING.add(temp)
        try:
            os.close(os.open(temp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
            hold(temp)
        except FileExistsError:  # another writer's file: not ours to remove
            unpend(temp)
            continue
        except OSError as exc:
            unpend(temp)
            raise error(f"cannot write {str(path)!r}: {exc.strerror or exc}") from exc
        except ValueError as exc:  # an embedded NUL byte
            unpend(temp)
            raise error(f"cannot write {str(path)!r}: {exc}") from exc
        except BaseException:  # an interruption here must not leave the file behind
            _forget(temp)
            raise
        return temp
    raise error(f"cannot create a temporary file next to {str(path)!r}")  # pragma: no cover


def _forget(temp: Path) -> None:
    """Remove a temporary file of ours (if it is there) and drop it from the pending list."""
    temp.unlink(missing_ok=True)
    unpend(temp)


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


class PendingFile:
    """A temporary file beside ``path`` that becomes ``path`` on :meth:`commit`.

    For streaming writers that fill a file over time under their own control
    (the video encoder): create, write to :attr:`temp`, then :meth:`commit`
    (flush to disk, rename over ``path``) or :meth:`abort` (remove the temporary
    file, leave ``path`` as it was). Both are idempotent, and after either one
    the other does nothing. As a context manager it commits when the block ends
    without error and aborts on any exception, KeyboardInterrupt included.

    Parameters
    ----------
    path : path
        The target; its folder must exist.
    error : exception class
        Raised, naming ``path``, when the temporary file cannot be created or
        ``path`` exists and is not a regular file (device, FIFO, socket, folder).

    Attributes
    ----------
    path : Path
        The target.
    temp : Path
        The temporary file (empty when made, with the target's suffix so that
        format detection by name works).
    """

    def __init__(self, path: str | os.PathLike, error: type[Exception] = InputError) -> None:
        self.path = Path(path)
        self._error = error
        self.temp = _new_temp(self.path, error)
        self._done = False

    @property
    def done(self) -> bool:
        """True once committed or aborted."""
        return self._done

    def commit(self) -> Path:
        """Flush the temporary file to disk and rename it over :attr:`path`; return the path.

        On failure (a full disk, say) the temporary file is removed and the error raised.
        """
        if self._done:
            return self.path
        try:
            _fsync(self.temp)
            # Checked again: something may have been made at the target meanwhile.
            _refuse_non_regular(self.path, self._error)
            os.replace(self.temp, self.path)
            unpend(self.temp)
        except BaseException:
            self.abort()
            raise
        self._done = True
        return self.path

    def abort(self) -> None:
        """Remove the temporary file; :attr:`path` is left as it was."""
        if self._done:
            return
        self._done = True
        _forget(self.temp)

    def __enter__(self) -> PendingFile:
        return self

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        if exc_type is None:
            self.commit()
        else:
            self.abort()


class UnwritableOutput(LipglError, OSError):
    """An output that could not be written (a full disk, a quota): its message names it."""

    def __str__(self) -> str:
        return str(self.args[0])


def _unwritable(path: str | os.PathLike, exc: OSError) -> UnwritableOutput:
    # The writer's own OSError names the hidden temporary file, or no file at all
    # (a failed flush as Pillow or json closes it): name the output instead.
    return UnwritableOutput(f"cannot write {os.fspath(path)!r}: {exc.strerror or exc}")


# The writes of an all_or_none() block in this thread, committed at its end.
_GROUP = threading.local()


@contextmanager
def temp_path(path: str | os.PathLike) -> Iterator[Path]:
    """A temporary file beside ``path``, renamed over it when the block ends without error.

    For writers that need a file name of their own (PyAV, Pillow). On any
    exception, KeyboardInterrupt and SystemExit included, the temporary file is
    removed and ``path`` is left as it was; an OSError (a full disk) becomes an
    :class:`UnwritableOutput` naming ``path``. Inside :func:`all_or_none` the
    rename waits for the end of that block.

    Yields
    ------
    Path
        The temporary file (empty, with the final suffix so that format detection works).
    """
    group = getattr(_GROUP, "pending", None)
    try:
        pending = PendingFile(path)
        try:
            yield pending.temp
            if group is None:
                pending.commit()
            else:
                group.append(pending)
        except BaseException:
            pending.abort()
            raise
    except OSError as exc:
        if isinstance(exc, LipglError):
            raise
        raise _unwritable(path, exc) from exc


@contextmanager
def all_or_none() -> Iterator[None]:
    """The atomic writes of this block (in this thread) appear together at its end, or none.

    For commands with several outputs (``eval --json --sheet``): a full disk or
    an interruption while writing the second must not leave the first alone. Every
    temporary file is flushed to disk before the first rename, so what can fail
    for lack of space fails before any output is replaced.
    """
    outer = getattr(_GROUP, "pending", None)
    pending: list[PendingFile] = []
    _GROUP.pending = pending
    try:
        yield
    except BaseException:
        for each in pending:
            each.abort()
        raise
    finally:
        _GROUP.pending = outer
    try:
        for each in pending:
            try:
                _fsync(each.temp)
            except OSError as exc:
                raise _unwritable(each.path, exc) from exc
        with signals_deferred():  # the renames: all of them, or (on an error) the first few
            for each in pending:
                each.commit()
    except BaseException:
        for each in pending:
            each.abort()  # those not renamed yet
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
    except (OSError, RuntimeError, ValueError) as exc:  # RuntimeError: a link loop
        raise error(f"{where}: {what} {name!r} cannot be resolved: {exc}") from exc
    if not real.is_relative_to(real_root):
        raise error(
            f"{where}: {what} {name!r} leads outside the folder (through a link to "
            f"{real}); keep the files inside {real_root}"
        )
    return path


# --------------------------------------------------------------------------- folders

_AT_FDCWD = -100
_RENAME_EXCHANGE = 2
_libc = ctypes.CDLL(None, use_errno=True)
_renameat2 = getattr(_libc, "renameat2", None)


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths in one atomic step (Linux ``renameat2(RENAME_EXCHANGE)``).

    Returns False where the system or file system cannot (then the caller falls
    back on two renames).
    """
    if _renameat2 is None:
        return False
    done = _renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
    if done == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(code, os.strerror(code), str(b))


def atomic_folder(
    root: str | os.PathLike,
    write: Callable[[Path], None],
    keep: Callable[[str], bool] = lambda name: False,
) -> Path:
    """Write a whole folder all-or-nothing: ``write(temp)`` fills a new folder that is swapped in.

    The new folder is made beside ``root`` (hidden, ``.NAME.partial-XXXXXXXX``),
    filled by ``write``, and then takes ``root``'s place: with one atomic
    exchange where Linux offers it, else two renames with SIGINT and SIGTERM
    held back between them. An interruption while writing removes the new
    folder and leaves ``root`` as it was; after the swap the old folder is
    removed. Entries of the old folder for which ``keep(name)`` is true (the
    user's own files beside a base set) are carried into the new one first.

    Parameters
    ----------
    root : path
        The folder to write; its parent must exist.
    write : callable(Path) -> None
        Writes every file of the new folder into the folder it is given.
    keep : callable(str) -> bool
        Which entries of an existing ``root`` to carry over.

    Returns
    -------
    Path
        ``root``.
    """
    root = Path(root)
    sweep_stale(root.parent, f".{glob.escape(root.name)}.partial-*")
    temp = root.with_name(f".{root.name}.partial-{secrets.token_hex(4)}")
    _PENDING.add(temp)  # before it exists: see remove_pending
    try:
        temp.mkdir()  # mode 0o777 & ~umask, like any new folder
        hold(temp)
    except OSError as exc:
        unpend(temp)
        raise InputError(f"cannot write {str(root)!r}: {exc.strerror or exc}") from exc
    except BaseException:
        shutil.rmtree(temp, ignore_errors=True)
        unpend(temp)
        raise
    made = temp
    try:
        try:
            write(temp)
        except OSError as exc:
            if isinstance(exc, LipglError):
                raise
            raise _unwritable(root, exc) from exc
        if root.is_dir():
            for entry in root.iterdir():
                if keep(entry.name) and not (temp / entry.name).exists():
                    _carry(entry, temp / entry.name)
        _fsync(temp)
        with signals_deferred():
            if not root.exists():
                os.rename(temp, root)
            elif not _exchange(temp, root):
                old = root.with_name(f".{root.name}.old-{secrets.token_hex(4)}")
                os.rename(root, old)
                os.rename(temp, root)
                temp = old
            unpend(made)  # in place now: no longer ours to remove
            shutil.rmtree(temp, ignore_errors=True)  # the old folder, after a swap
    except BaseException:
        shutil.rmtree(temp, ignore_errors=True)
        unpend(made)
        raise
    return root


def _carry(src: Path, dst: Path) -> None:
    """Bring ``src`` into the new folder: a hard link (no copy), else a copy."""
    if src.is_dir() and not src.is_symlink():
        shutil.copytree(src, dst, symlinks=True)
        return
    try:
        os.link(src, dst, follow_symlinks=False)
    except OSError:
        shutil.copy2(src, dst, follow_symlinks=False)
