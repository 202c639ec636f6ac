"""A manifest for a folder of tracks: ``lipgl batch --from DIR --bases BASES``.

A data set is a folder of tracks (``lipgl track clips/ -o tracks/``) rendered on
one base set: writing the manifest by hand is busy work. :func:`folder_manifest`
writes one line per ``STEM.track.json`` (output ``STEM.mp4``) into
``OUTDIR/manifest.jsonl``, which :func:`lipgl.batch.run` then runs like any other
manifest (resumable: run the same command again to carry on).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from lipgl._io import atomic_write_text
from lipgl.errors import InputError

__all__ = ["MANIFEST_NAME", "folder_manifest"]

#: The manifest's name in OUTDIR.
MANIFEST_NAME = "manifest.jsonl"
# Its first line: a manifest lipgl wrote (and may write again); comments are skipped.
_MARK = "# written by lipgl batch --from"
_TRACK = ".track.json"


def folder_manifest(
    folder: str | os.PathLike, bases: str | os.PathLike, outdir: str | os.PathLike
) -> Path:
    """Write ``OUTDIR/manifest.jsonl``: every ``STEM.track.json`` of ``folder`` on ``bases``.

    Parameters
    ----------
    folder : path
        Holds the tracks (not searched below).
    bases : path
        The base set every track is rendered on.
    outdir : path
        The batch's output folder (made if missing); outputs are ``STEM.mp4``.

    Returns
    -------
    Path
        The manifest (paths in it are absolute).

    Raises
    ------
    InputError
        ``folder`` is no folder or holds no track, or ``OUTDIR/manifest.jsonl``
        is a file that lipgl did not write (it is never replaced).
    """
    folder, outdir = Path(folder), Path(outdir)
    if not folder.is_dir():
        raise InputError(f"{str(folder)!r} is not a folder of tracks")
    tracks = sorted(p for p in folder.iterdir() if p.name.endswith(_TRACK) and p.is_file())
    if not tracks:
        raise InputError(
            f"{str(folder)!r} holds no track (STEM{_TRACK}); make them with "
            f"lipgl track CLIPS -o {folder}"
        )
    manifest = outdir / MANIFEST_NAME
    if manifest.exists():
        with open(manifest, encoding="utf-8", errors="replace") as old:
            ours = old.readline().startswith(_MARK)
        if not ours:
            raise InputError(
                f"{str(manifest)!r} is a manifest lipgl did not write; run it with lipgl batch "
                f"{manifest} -o {outdir}, or choose another output folder"
            )
    lines = [f"{_MARK} {folder.resolve()}"]
    for track in tracks:
        stem = track.name[: -len(_TRACK)]
        line = {"bases": str(Path(bases).resolve()), "track": str(track.resolve())}
        lines.append(json.dumps({**line, "output": f"{stem}.mp4"}, ensure_ascii=False))
    outdir.mkdir(parents=True, exist_ok=True)
    return atomic_write_text(manifest, "\n".join(lines) + "\n")
