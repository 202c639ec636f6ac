"""The app's jobs, without the page: a face, then speech or a dub, in a session's folder.

Every function here is plain Python over lipgl's library (no gradio), so that the
page (:mod:`lipgl.app.page`) stays a thin layout and the tests can call the jobs
directly. A browser session owns a :class:`Workspace`, a temporary folder that
holds what it made and is removed when the session ends; :class:`Sessions` hands
them out and lets each run one job at a time. Mistakes become :class:`AppError`
messages, lipgl's own words, which the page shows in its error box.
"""

from __future__ import annotations

import contextlib
import shutil
import sys
import tempfile
import threading
import traceback
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lipgl.demo import attribution, shipped_faces
from lipgl.dub import dub
from lipgl.errors import InputError, LipglError
from lipgl.model.baseset import BaseSet
from lipgl.overlay import inspection_sheet
from lipgl.realface.bases import bases_from_images, bases_from_video, check_scheme
from lipgl.settings import X264_PRESET
from lipgl.speech.cues import phones_to_cues, write_cues
from lipgl.speech.inputs import from_audio, from_cues, from_text
from lipgl.speech.learn import learn_visemes
from lipgl.speech.phones import read_transcript
from lipgl.speech.visemes import save_visemes
from lipgl.synth import Synthesizer
from lipgl.video import probe, write_video

__all__ = [
    "AppError",
    "Face",
    "Progress",
    "Sessions",
    "Workspace",
    "FACE_PHOTOS",
    "FACE_CLIP",
    "MAX_UPLOAD_MB",
    "MAX_SECONDS",
    "MAX_TEXT",
    "face_choices",
    "shipped_face",
    "make_face",
    "face_sheet",
    "speak_job",
    "dub_job",
    "message_of",
]

#: the face menu's two entries beside the shipped faces
FACE_PHOTOS = "my photos (upload, one per mouth shape)"
FACE_CLIP = "a clip of me (upload: bases picked from it)"
#: the largest upload the page takes, each file (gradio refuses bigger ones in the page)
MAX_UPLOAD_MB = 50
#: the longest speech a job renders, in seconds (a shared page must not be tied up)
MAX_SECONDS = 120.0
#: the longest text a job says, in characters
MAX_TEXT = 2000

#: progress(fraction 0..1, what is being done)
Progress = Callable[[float, str], None]


class AppError(LipglError, ValueError):
    """A job's input was wrong; the message is shown in the page as it is."""


def _no_progress(fraction: float, what: str) -> None:
    pass


# Ways past a refusal that the library offers by a parameter and the page has no
# control for: a page user is told the fix, not a Python keyword.
_NO_PAGE_OPTION = (", or force=True to go on anyway", ", or allow_blink=True to keep it")


def _page_terms(text: str) -> str:
    for offer in _NO_PAGE_OPTION:
        text = text.replace(offer, "")
    return text


def message_of(error: BaseException) -> str:
    """The one line the page shows for ``error``: lipgl's own message, never a traceback.

    lipgl's errors (and ValueError from checks) say what was wrong and where; anything
    else is a bug, shown by its kind, with the traceback printed on the server.
    """
    if isinstance(error, LipglError | ValueError | FileNotFoundError):
        return _page_terms(str(error)) or type(error).__name__
    traceback.print_exception(error, file=sys.stderr)
    return f"lipgl failed ({type(error).__name__}: {error}); the server's log has the details"


@dataclass(frozen=True)
class Face:
    """A base set ready to speak: its folder, what to call it, its credit line."""

    folder: Path
    name: str
    credit: str | None = None


@dataclass
class Workspace:
    """One browser session's temporary folder, and the faces it built (by their inputs)."""

    folder: Path
    lock: threading.Lock = field(default_factory=threading.Lock)
    faces: dict[tuple, Face] = field(default_factory=dict)
    _count: int = 0

    def new_path(self, stem: str, suffix: str) -> Path:
        """A fresh name in the folder: every job's outputs stay downloadable."""
        self._count += 1
        return self.folder / f"{stem}-{self._count}{suffix}"


class Sessions:
    """Workspaces by session id under one root folder; one job at a time in each.

    Parameters
    ----------
    root : path, optional
        Where the session folders go (default: a new temporary folder, removed by
        :meth:`close`).
    """

    def __init__(self, root: str | Path | None = None) -> None:
        self.root = Path(tempfile.mkdtemp(prefix="lipgl-app-") if root is None else root)
        self.root.mkdir(parents=True, exist_ok=True)
        self._spaces: dict[str, Workspace] = {}
        self._guard = threading.Lock()

    def get(self, session: str) -> Workspace:
        """The session's workspace, made on first use."""
        with self._guard:
            space = self._spaces.get(session)
            if space is None:
                folder = Path(tempfile.mkdtemp(prefix="session-", dir=self.root))
                space = self._spaces[session] = Workspace(folder)
            return space

    @contextlib.contextmanager
    def job(self, session: str) -> Iterator[Workspace]:
        """Run one job in the session's workspace; a second one at the same time is refused."""
        space = self.get(session)
        if not space.lock.acquire(blocking=False):
            raise AppError("a job is already running in this page: wait for it to finish")
        try:
            yield space
        finally:
            space.lock.release()

    def end(self, session: str) -> None:
        """The session is over (its page was closed): remove its folder."""
        with self._guard:
            space = self._spaces.pop(session, None)
        if space is not None:
            shutil.rmtree(space.folder, ignore_errors=True)

    def close(self) -> None:
        """Remove every session's folder and the root."""
        with self._guard:
            self._spaces.clear()
        shutil.rmtree(self.root, ignore_errors=True)

    def __len__(self) -> int:
        return len(self._spaces)


def face_choices() -> list[str]:
    """The face menu: the shipped faces (the real one first), then photos, then a clip."""
    return [*shipped_faces(), FACE_PHOTOS, FACE_CLIP]


def _upload(path: str | Path | None, what: str) -> Path:
    """An uploaded file, checked to exist and to be within the size limit."""
    if path is None or str(path) == "":
        raise AppError(f"upload {what} first")
    path = Path(path)
    if not path.is_file():
        raise AppError(f"{what}: the upload {path.name} is gone; upload it again")
    if path.stat().st_size > MAX_UPLOAD_MB * 1024 * 1024:
        raise AppError(f"{what}: {path.name} is larger than {MAX_UPLOAD_MB} MB")
    return path


def _labels(text: str | None, photos: Sequence[Path]) -> list[str]:
    """The photos' labels: the comma-separated list, else each file's name (a.jpg -> A)."""
    if text and text.strip():
        labels = [label.strip() for label in text.split(",") if label.strip()]
        if len(labels) != len(photos):
            raise AppError(
                f"labels: {len(labels)} labels ({', '.join(labels)}) for {len(photos)} photos; "
                "give one label per photo, in upload order"
            )
    else:
        labels = [p.stem.upper() for p in photos]
    if len(set(labels)) != len(labels):
        raise AppError(f"labels: each photo needs its own label, got {', '.join(labels)}")
    return labels


def shipped_face(choice: str) -> Face | None:
    """The shipped face the menu names, or None for another choice."""
    folder = shipped_faces().get(choice)
    return None if folder is None else Face(folder, choice, attribution(folder))


def make_face(
    space: Workspace,
    choice: str,
    photos: Sequence[str | Path] | None = None,
    labels: str | None = None,
    clip: str | Path | None = None,
    words: str | None = None,
    progress: Progress = _no_progress,
) -> Face:
    """The face the page's menu names: shipped, or built from photos or a clip (cached).

    Parameters
    ----------
    space : Workspace
        The session's folder, where a built base set is saved.
    choice : str
        One of :func:`face_choices`.
    photos, labels : uploaded photos and their labels (``FACE_PHOTOS``).
    clip, words : an uploaded clip of the face talking and, optionally, its words,
        from which the visemes are learnt (``FACE_CLIP``).
    """
    face = shipped_face(choice)
    if face is not None:
        return face
    if choice == FACE_PHOTOS:
        files = [_upload(p, "photos") for p in photos or ()]
        if len(files) < 2:
            raise AppError("photos: upload at least two photos of the face, one per mouth shape")
        names = _labels(labels, files)
        key = ("photos", tuple(map(str, files)), tuple(names))
        if key not in space.faces:
            progress(0.05, "finding the face in the photos")
            baseset = bases_from_images(dict(zip(names, files, strict=True)))
            folder = space.new_path("photos", "")
            baseset.save(folder)
            space.faces[key] = Face(folder, "your photos")
        return space.faces[key]
    if choice == FACE_CLIP:
        video = _upload(clip, "the clip")
        key = ("clip", str(video), (words or "").strip())
        if key not in space.faces:
            progress(0.05, "picking bases from the clip")
            probe(video)  # one line naming the file when it holds no video
            baseset = bases_from_video(video)
            folder = space.new_path("clip", "")
            baseset.save(folder)
            progress(0.2, "learning the visemes from the clip's sound")
            baseset = BaseSet.load(folder)
            transcript = read_transcript(words) if words and words.strip() else None
            shapes = learn_visemes(video, baseset, transcript, force=True)  # its own bases
            save_visemes(folder, shapes, scheme=baseset.scheme.name, source=video.name)
            space.faces[key] = Face(folder, "your clip")
        return space.faces[key]
    raise AppError(f"face: choose one of {', '.join(face_choices())}; got {choice!r}")


def face_sheet(face: Face) -> np.ndarray:
    """The face's inspection sheet (``lipgl show``), at most 1000 px wide for the page."""
    return inspection_sheet(BaseSet.load(face.folder), max_width=1000)


def _check_text(text: str | None) -> str | None:
    if text is None or not text.strip():
        return None
    if len(text) > MAX_TEXT:
        raise AppError(f"text: {len(text)} characters; the page says at most {MAX_TEXT}")
    return text.strip()


def _driver(space: Workspace, text, lang, audio, transcript, cues, fps: float = 25.0):
    """The speech driver of the page's inputs: text, or audio (+ words), or a cue file."""
    text = _check_text(text)
    if transcript and transcript.strip() and not audio:
        raise AppError("the transcript is the words of the audio: upload the audio too")
    if text is None and not audio and not cues:
        raise AppError("say what: type a text, upload speech audio or a cue file")
    if text is not None and (audio or cues):
        raise AppError("text makes its own speech: give text, or audio, or a cue file, not both")
    if text is not None:
        wav = space.new_path("speech", ".wav")
        driver = from_text(text, wav, lang=lang or "en", fps=fps)
    elif cues:
        sound = _upload(audio, "the audio") if audio else None
        driver = from_cues(_upload(cues, "the cue file"), audio=sound, fps=fps)
    else:
        words = transcript.strip() if transcript and transcript.strip() else None
        driver = from_audio(_upload(audio, "the audio"), words, fps=fps)
    if driver.duration > MAX_SECONDS:
        raise AppError(
            f"the speech lasts {driver.duration:.0f} s; the page renders at most "
            f"{MAX_SECONDS:.0f} s (use lipgl speak for longer ones)"
        )
    return driver


def _counted(frames, total: int, progress: Progress, what: str):
    """The frames, reporting progress as each is drawn (in the job's own thread)."""
    for i, frame in enumerate(frames):
        progress(0.3 + 0.7 * i / max(total, 1), what)
        yield frame


def speak_job(
    space: Workspace,
    face: Face,
    text: str | None = None,
    lang: str = "en",
    audio: str | Path | None = None,
    transcript: str | None = None,
    cues: str | Path | None = None,
    progress: Progress = _no_progress,
) -> tuple[Path, Path]:
    """``lipgl speak`` for the page: the face says text, audio or cues.

    Returns
    -------
    video : Path
        The MP4 (H.264 + AAC) in the session's folder.
    cues : Path
        The mouth cues of the speech (Rhubarb TSV), to download.
    """
    progress(0.1, "timing the speech")
    driver = _driver(space, text, lang, audio, transcript, cues)
    baseset = BaseSet.load(face.folder)
    output = space.new_path("speak", ".mp4")
    with Synthesizer(baseset) as synth:
        frames = _counted(synth.frames(driver), driver.frame_count, progress, "drawing the face")
        write_video(output, frames, fps=driver.fps, preset=X264_PRESET, audio=driver.audio)
    cue_file = write_cues(space.new_path("cues", ".tsv"), phones_to_cues(driver.phones))
    progress(1.0, "done")
    return output, cue_file


def dub_job(
    space: Workspace,
    face: Face,
    footage: str | Path | None,
    text: str | None = None,
    lang: str = "en",
    audio: str | Path | None = None,
    transcript: str | None = None,
    progress: Progress = _no_progress,
) -> Path:
    """``lipgl dub`` for the page: the footage's mouth says text or audio, from the face.

    Returns
    -------
    Path
        The dubbed MP4 in the session's folder.
    """
    clip = _upload(footage, "the footage")
    probe(clip)  # one line naming the file when it holds no video
    baseset = BaseSet.load(face.folder)
    try:
        check_scheme(baseset, what="the footage's faces")
    except InputError as error:
        raise AppError(
            f"{face.name} cannot dub footage: {error}; choose the real face, or one built "
            "from your photos or clip"
        ) from error
    progress(0.1, "timing the speech")
    driver = _driver(space, text, lang, audio, transcript, None)
    output = space.new_path("dub", ".mp4")
    frames = max(driver.frame_count, 1)

    def report(done: int) -> None:
        progress(0.2 + 0.8 * min(done / frames, 1.0), "dubbing the footage")

    dub(clip, baseset, driver, output, progress=report)
    progress(1.0, "done")
    return output
