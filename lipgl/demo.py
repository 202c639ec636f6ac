"""The embedded demo: the paper's experiments A and B on drawn faces, and the real face.

The data in ``assets/demo`` (shipped in the wheel as ``lipgl/demo_data``) is
made by ``assets/make_demo.py``: two drawn faces with six bases each (A I U E O
N; 32 and 52 feature points) and a "konnichiwa" track that gives only 10 lip
points per frame, with the full ground-truth shapes and frames beside it. The
real face in ``assets/grid_face`` (``lipgl/grid_face``) is a base set lipgl
built from one GRID clip, with its visemes learnt (``assets/make_grid_face.sh``).

:func:`run_demo` re-synthesises the track on face A from its six bases
(experiment A), carries the same motion onto face B by label (experiment B),
has the real face say the same syllables from its visemes, and writes ground
truth | A | B | real face side by side to an MP4, scoring A against the ground
truth on the way. The track is fitted once, on face A; experiment B is that
motion transferred, not a second fit.
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from lipgl.drive.track import TrackDriver
from lipgl.drive.transfer import TransferDriver
from lipgl.errors import InputError
from lipgl.eval.metrics import landmark_rmse, psnr
from lipgl.model.baseset import BaseSet
from lipgl.model.track import Track
from lipgl.settings import DEFAULTS, X264_PRESET
from lipgl.speech.driver import SpeechDriver
from lipgl.speech.phones import SILENCE, Phone
from lipgl.speech.romaji import romaji_phones
from lipgl.synth import Synthesizer
from lipgl.video import write_video

__all__ = [
    "ATTRIBUTION_FILE",
    "CAPTIONS",
    "DemoResult",
    "attribution",
    "demo_dir",
    "grid_face_dir",
    "load_truth",
    "run_demo",
    "shipped_faces",
]

CAPTION_HEIGHT = 32
CAPTIONS = (
    "ground truth",
    "A: re-synthesis (6 bases, 10 points)",
    "B: motion carried to face B",
    "real face (GRID corpus, CC BY 4.0) saying konnichiwa from its visemes",
)
#: a base-set folder's credit line, shown on its inspection sheet (``lipgl show``)
ATTRIBUTION_FILE = "attribution.txt"


def _shipped(installed: str, checkout: str, marker: str, what: str, fix: str) -> Path:
    """A data folder that ships with lipgl: beside the installed package, or the checkout's."""
    here = Path(__file__).resolve().parent
    candidates = (here / installed, here.parent / "assets" / checkout)
    for candidate in candidates:
        if (candidate / marker).is_file():
            return candidate
    raise InputError(
        f"the {what} is missing (looked in {candidates[0]} and {candidates[1]}); {fix}"
    )


def demo_dir() -> Path:
    """Folder of the demo data: installed beside the package, or the checkout's."""
    fix = "reinstall lipgl or run 'python assets/make_demo.py' in a checkout"
    return _shipped("demo_data", "demo", "konnichiwa.track.json", "demo data", fix)


def grid_face_dir() -> Path:
    """Folder of the shipped real face (a GRID speaker): installed, or the checkout's."""
    return _shipped("grid_face", "grid_face", "baseset.json", "shipped face", "reinstall lipgl")


def shipped_faces() -> dict[str, Path]:
    """The base sets that ship with lipgl, by a name to show: the real face first."""
    demo = demo_dir()
    return {
        "real face (GRID corpus)": grid_face_dir(),
        "drawn face A": demo / "face_a",
        "drawn face B": demo / "face_b",
    }


def attribution(folder: str | Path) -> str | None:
    """The credit line a base-set folder records in ``attribution.txt``, or None.

    A separate file rather than a ``baseset.json`` field, so that base sets of every
    version load as they are and a user can add one beside their own photos.
    """
    path = Path(folder)
    if path.is_file():  # a baseset.json
        path = path.parent
    try:
        text = (path / ATTRIBUTION_FILE).read_text(encoding="utf-8")
    except (FileNotFoundError, NotADirectoryError, UnicodeDecodeError):
        return None
    return " ".join(text.split()) or None


def load_truth(folder: Path) -> tuple[np.ndarray, list[Path]]:
    """Ground truth of the demo track.

    Returns
    -------
    shapes : (T, n, 2) float64
        The true 32-point shape of face A in every frame.
    frames : list of T paths
        The true frames, drawn by the same script.
    """
    data = json.loads((folder / "konnichiwa.truth.json").read_text())
    shapes = np.asarray(data["shapes"], dtype=np.float64)
    frames = sorted((folder / "konnichiwa_truth").glob("*.png"))
    if len(frames) != len(shapes):
        raise InputError(
            f"{folder / 'konnichiwa_truth'}: {len(frames)} frames for {len(shapes)} "
            "ground-truth shapes; regenerate with 'python assets/make_demo.py'"
        )
    return shapes, frames


@dataclass(frozen=True)
class DemoResult:
    """What :func:`run_demo` measured and wrote."""

    path: Path
    frames: int
    landmark_rmse: float  # px over all n points of face A, fitted shape vs truth
    mean_psnr: float  # dB, mean over the frames that differ from the truth at all
    identical: int  # frames pixel-identical to the truth (infinite PSNR, left out of the mean)


def _caption_strip(widths: list[int]) -> np.ndarray:
    strip = Image.new("RGB", (sum(widths), CAPTION_HEIGHT), (24, 24, 24))
    draw = ImageDraw.Draw(strip)
    for left, text in zip(np.cumsum([0, *widths[:-1]]), CAPTIONS, strict=True):
        draw.text((int(left) + 8, 10), text, fill=(235, 235, 235))
    return np.asarray(strip)


def _spoken_like_truth(folder: Path, frames: int, fps: float) -> SpeechDriver:
    """The truth's syllables (ko-n-ni-chi-wa) as timed phones, for a face with visemes.

    Each syllable's morae fill the frames the truth gives it, silence the frames
    without one, so the real face speaks in step with the drawn ones (no sound).
    """
    data = json.loads((folder / "konnichiwa.truth.json").read_text())
    phones: list[Phone] = []
    first = 0
    for syllable, run in itertools.groupby(data["syllables"][:frames]):
        last = first + len(list(run))
        start, end = first / fps, last / fps
        phones += romaji_phones(syllable, start, end) if syllable else [Phone(SILENCE, start, end)]
        first = last
    if not phones:
        raise InputError(f"{folder / 'konnichiwa.truth.json'}: no syllables")
    return SpeechDriver(phones, fps, duration=frames / fps)


def run_demo(
    output: str | Path = "demo.mp4",
    crf: int = 18,
    preset: str = X264_PRESET,
    progress: Callable[[int], None] | None = None,
    method: str = DEFAULTS.method,
    k: int | float | None = None,
) -> DemoResult:
    """Render the demo to ``output`` (MP4) and score experiment A.

    Parameters
    ----------
    output : path
        MP4 to write; written under a temporary name and renamed when complete.
    crf, preset : x264 quality and speed settings.
    method, k : the shape model (see :class:`lipgl.ShapeModel`).
        The demo defaults to the centred "joint" model: fitted from 10 of 32
        points it recovers the whole shape (k = m - 1 = 5 components span every
        combination of the six bases), while the paper's uncentred Eq. 3 model
        needs nearly as many components as the bases have coordinates and then
        amplifies tracking noise (see ``ShapeModel.fit_noise_gain``).
    progress : callable(frames_done), optional
        Called as frames are encoded (the CLI's progress bar).
    """
    folder = demo_dir()
    face_a = BaseSet.load(folder / "face_a")
    face_b = BaseSet.load(folder / "face_b")
    track = Track.load(folder / "konnichiwa.track.json")
    truth_shapes, truth_paths = load_truth(folder)
    if len(truth_shapes) != track.T:
        raise InputError(f"{folder}: the truth has {len(truth_shapes)} frames, the track {track.T}")

    scores: list[float] = []
    # Experiment A: the one fit of the track (Sec. 3) on face A's model. Experiment B
    # carries that same motion onto face B by label, as transfer_from= would after
    # fitting the track on face A again.
    motion_a = TrackDriver(track, k=k, method=method).motion(face_a)
    motion_b = TransferDriver(face_a, motion_a, k=k, method=method).motion(face_b)
    rmse = landmark_rmse(motion_a.shapes(), truth_shapes)
    # The real face, scaled to the drawn faces' height, says the same syllables.
    real = BaseSet.load(grid_face_dir())
    real_size = (2 * round(real.width * face_a.height / real.height / 2), face_a.height)
    speech = _spoken_like_truth(folder, track.T, track.fps)
    with (
        Synthesizer(face_a) as synth_a,
        Synthesizer(face_b) as synth_b,
        Synthesizer(real, size=real_size) as synth_real,
    ):
        caption = _caption_strip([face_a.width] * 3 + [real_size[0]])

        def frames() -> Iterator[np.ndarray]:
            for truth_path, frame_a, frame_b, frame_real in zip(
                truth_paths,
                synth_a.frames(motion_a),
                synth_b.frames(motion_b),
                synth_real.frames(speech),
                strict=True,
            ):
                truth = np.asarray(Image.open(truth_path).convert("RGB"))
                scores.append(psnr(frame_a, truth))
                yield np.vstack([caption, np.hstack([truth, frame_a, frame_b, frame_real])])

        path = write_video(
            output, frames(), fps=track.fps, crf=crf, preset=preset, progress=progress
        )
    finite = [s for s in scores if np.isfinite(s)]
    return DemoResult(
        path=Path(path),
        frames=len(scores),
        landmark_rmse=float(rmse),
        mean_psnr=float(np.mean(finite)) if finite else float("inf"),
        identical=len(scores) - len(finite),
    )
