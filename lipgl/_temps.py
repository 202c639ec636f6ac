"""The temporary files and folders of this process, and those a dead run left.

Every temporary name lipgl makes is on a pending list from just before it exists
until it is committed or removed (:func:`remove_pending` clears what an
interruption leaves), and holds an ``flock`` while it exists, so that the next
run can tell a killed run's leftovers from a live run's (:func:`sweep_stale`).
:func:`work_folder` is a private temporary folder for one run on the same terms.
"""

from __future__ import annotations

import fcntl
import glob
import os
import secrets
import shutil
import stat
import tempfile
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from lipgl.errors import InputError, LipglWarning

__all__ = ["remove_pending", "sweep_stale", "work_folder"]


# The temporary files and folders of this process that are neither committed nor
# removed yet. A name goes in *before* its file is made and leaves only after the file
# is renamed or removed: a signal raised between two bytecodes of the making (after
# os.open returned, before its caller kept the name) leaves no stray that nothing knows
# of. The CLI removes what is left as it exits on a signal (remove_pending).
_PENDING: set[Path] = set()
# Each temporary file or folder that exists holds an flock on an fd of its own
# until it is committed or removed. The kernel drops the lock when the process
# dies, however it dies (SIGKILL included): a ``.partial`` nobody holds is a dead
# run's, and the next writer of the same output removes it (sweep_stale).
_LOCKS: dict[Path, int] = {}


def _after_fork_in_child() -> None:
    # A forked child must not remove its parent's files; closing its copies of the
    # fds leaves the parent's locks in place (flock locks belong to the open file).
    _PENDING.clear()
    for fd in _LOCKS.values():
        os.close(fd)
    _LOCKS.clear()


os.register_at_fork(after_in_child=_after_fork_in_child)


def hold(temp: Path) -> None:
    """Lock ``temp`` (just made by us) for as long as it is pending."""
    try:
        fd = os.open(temp, os.O_RDONLY | os.O_CLOEXEC | os.O_NOFOLLOW)
    except OSError:  # unreadable to its own maker (a strange umask): simply not swept
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:  # a file system without flock: the temporary is simply not swept
        os.close(fd)
        return
    _LOCKS[temp] = fd


def unpend(temp: Path) -> None:
    """``temp`` is committed or removed: no longer pending, its lock let go."""
    _PENDING.discard(temp)
    fd = _LOCKS.pop(temp, None)
    if fd is not None:
        os.close(fd)


def _abandoned(path: Path) -> bool:
    """Whether ``path`` (one of lipgl's temporaries) is held by no living process."""
    try:
        info = os.lstat(path)
        kind = stat.S_IFMT(info.st_mode)
        if info.st_uid != os.getuid() or kind not in (stat.S_IFREG, stat.S_IFDIR):
            return False  # another user's, or a link: not ours to judge
        fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC | os.O_NOFOLLOW)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:  # held: a writer is alive
        return False
    finally:
        os.close(fd)
    return True


def sweep_stale(pattern_in: Path, pattern: str, mark: str | None = None) -> list[Path]:
    """Remove the temporaries matching ``pattern`` in folder ``pattern_in`` that nobody holds.

    With ``mark``, only folders holding a file of that name (written once the
    folder's lock is held) are judged. Tells what it removed as a LipglWarning
    (the CLI's "note:"), so a dead run's leftovers are neither kept forever nor
    removed without a word.
    """
    removed = []
    try:
        found = sorted(pattern_in.glob(pattern))
    except OSError:
        return removed
    for temp in found:
        if temp in _PENDING or (mark and not (temp / mark).is_file()) or not _abandoned(temp):
            continue
        if temp.is_dir():
            shutil.rmtree(temp, ignore_errors=True)
        else:
            temp.unlink(missing_ok=True)
        if not os.path.lexists(temp):
            removed.append(temp)
    if removed:
        names = ", ".join(repr(str(p)) for p in removed[:3])
        more = f" and {len(removed) - 3} more" if len(removed) > 3 else ""
        warnings.warn(
            f"removed the temporary files of an earlier lipgl run that was killed: {names}{more}",
            LipglWarning,
            stacklevel=3,
        )
    return removed


_WORK_MARK = ".lipgl-work"


@contextmanager
def work_folder(prefix: str) -> Iterator[Path]:
    """A private temporary folder for one run, removed when the block ends.

    Like ``tempfile.TemporaryDirectory``, but a run killed outright (SIGKILL, a
    lost machine) does not leave it forever: the folder is locked while in use,
    and the next run with the same ``prefix`` removes the ones nobody holds (and
    says so). An interrupted run removes its own (it is on the pending list).

    Parameters
    ----------
    prefix : str
        The start of the folder's name in the system's temporary folder
        (``"lipgl-speak-"``).

    Yields
    ------
    Path
        The new, empty folder (but for its marker file).
    """
    root = Path(tempfile.gettempdir())
    sweep_stale(root, f"{glob.escape(prefix)}*", mark=_WORK_MARK)
    for _ in range(100):
        folder = root / f"{prefix}{secrets.token_hex(4)}"
        _PENDING.add(folder)  # before it exists: see remove_pending
        try:
            folder.mkdir(mode=0o700)
        except FileExistsError:
            _PENDING.discard(folder)
            continue
        except BaseException:
            _PENDING.discard(folder)
            raise
        break
    else:  # pragma: no cover - a hundred random names taken
        raise InputError(f"cannot make a temporary folder in {str(root)!r}")
    try:
        hold(folder)
        (folder / _WORK_MARK).touch()  # only now may another run judge it
        yield folder
    finally:
        shutil.rmtree(folder, ignore_errors=True)
        unpend(folder)


def remove_pending() -> list[Path]:
    """Remove every temporary file and folder this process made and has not finished.

    For the end of an interrupted run, when nothing will commit them any more:
    the atomic writers clean up after themselves, but an interruption landing
    between a temporary file's creation and the moment its writer holds on to it
    would otherwise leave the file behind. Only lipgl's own hidden
    ``.NAME.partial-XXXXXXXX`` names are ever in the list.

    Returns
    -------
    list of Path
        The paths that were removed.
    """
    removed = []
    for temp in sorted(_PENDING):
        if temp.is_dir() and not temp.is_symlink():
            shutil.rmtree(temp, ignore_errors=True)
        else:
            try:
                temp.unlink()
            except FileNotFoundError:  # renamed into place, or removed already
                unpend(temp)
                continue
            except OSError:
                continue
        if not os.path.lexists(temp):
            removed.append(temp)
            unpend(temp)
    return removed
