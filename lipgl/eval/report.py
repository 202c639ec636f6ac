"""Output of an evaluation: the text/markdown table, JSON, and the contact sheet.

Rows and columns come from the methods a result scored (``EvalResult.methods``:
"lipgl" and every baseline registered in :data:`lipgl.eval.baselines.BASELINES`
when it ran), never from a list of their own.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from lipgl._io import atomic_write
from lipgl.errors import InputError
from lipgl.eval import metrics
from lipgl.eval.run import EvalResult, methods
from lipgl.realface import landmarks as lm

__all__ = ["contact_sheet", "face_crop", "format_table", "to_json", "write_json", "write_sheet"]

_COLUMNS = (
    ("mouth_px", "mouth px", "{:.2f}"),
    ("mouth_iod", "mouth/IOD", "{:.4f}"),
    ("face_px", "face px", "{:.2f}"),
    ("face_iod", "face/IOD", "{:.4f}"),
    ("brow_px", "brow px", "{:.2f}"),
    ("psnr_mouth", "PSNR mouth", "{:.2f}"),
    ("psnr_frame", "PSNR frame", "{:.2f}"),
    ("ssim_mouth", "SSIM mouth", "{:.4f}"),
    ("ssim_frame", "SSIM frame", "{:.4f}"),
    ("gmsd_mouth", "GMSD mouth", "{:.4f}"),
    ("sharp_mouth", "sharp/real", "{:.2f}"),
    ("dark_mouth", "dark err", "{:.1f}"),
    ("no_face", "no face", "{:d}"),
)


def _cell(scores: dict, key: str, fmt: str) -> str:
    # Results made before a score existed (older JSON, hand-made ones) show "-" there.
    value = scores.get(key)
    return "-" if value is None else fmt.format(value)


def format_table(result: EvalResult, markdown: bool = False) -> str:
    """The scores as a plain-text (or Markdown) table, one row per method.

    Landmark errors: lower is better; PSNR (dB) and SSIM: higher is better; the
    blur-aware mouth scores (:mod:`lipgl.eval.metrics`): GMSD lower is better,
    sharp/real best at 1 (below: blurred), dark err (grey levels inside the real
    inner lip contour, open-mouth frames only) lower is better.
    """
    head = ["method"] + [title for _, title, _ in _COLUMNS]
    rows = []
    for name in result.methods:
        s = result.scores[name]
        rows.append([name] + [_cell(s, key, fmt) for key, _, fmt in _COLUMNS])
    fit = result.fitted
    rows.append(
        ["lipgl fitted shape", f"{fit['mouth_px']:.2f}", f"{fit['mouth_iod']:.4f}"]
        + [f"{fit['face_px']:.2f}", f"{fit['face_iod']:.4f}"]
        + ["-"] * (len(_COLUMNS) - 4)
    )
    if markdown:
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        lines += ["| " + " | ".join(r) + " |" for r in rows]
        return "\n".join(lines)
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]
    lines = []
    for r in [head, *rows]:
        cells = [r[0].ljust(widths[0])] + [
            c.rjust(w) for c, w in zip(r[1:], widths[1:], strict=True)
        ]
        lines.append("  ".join(cells))
    lines.insert(1, "-" * len(lines[0]))
    skipped = ", ".join(f"{why}: {len(frames)}" for why, frames in result.skipped.items())
    lines.append(
        f"{len(result.frames)} frames of {result.video} evaluated ({skipped} left out); "
        "landmark errors re-detected on each output, lower is better; PSNR/SSIM higher is better; "
        "GMSD and dark err lower is better, sharp/real best at 1"
    )
    if result.skipped.get("no_face"):
        frames = ", ".join(str(t) for t in result.skipped["no_face"])
        lines.append(f"no face found in driver frames {frames}: not scored (no ground truth)")
    for name in result.methods:
        failed = [
            t
            for t, v in zip(result.frames, result.per_frame[name]["mouth_px"], strict=True)
            if math.isnan(v)
        ]
        if failed:
            lines.append(
                f"{name}: no face re-detected on output frames {', '.join(map(str, failed))}"
            )
    return "\n".join(lines)


def _jsonable(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return _jsonable(value.item())
    return value


def to_json(result: EvalResult) -> dict:
    """The result as plain JSON data (NaN -> null, inf -> "inf"; no images)."""
    return _jsonable(
        {
            "format": "lipgl-eval",
            "version": 1,
            "video": result.video,
            "methods": list(result.methods),
            "frames": list(result.frames),
            "skipped": result.skipped,
            "scores": result.scores,
            "fitted": result.fitted,
            "settings": result.settings,
            "per_frame": result.per_frame,
            "opening": result.opening,
        }
    )


def _with_folder(path: str | Path) -> Path:
    """``path``, its folder created if missing (reports often go to a new docs/ folder)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def write_json(result: EvalResult, path: str | Path) -> Path:
    """Write :func:`to_json` to a file (atomically)."""
    text = json.dumps(to_json(result), indent=1)
    return atomic_write(_with_folder(path), lambda p: p.write_text(text + "\n", encoding="utf-8"))


def contact_sheet(
    rows: Sequence[tuple[str, dict[str, np.ndarray]]],
    columns: Sequence[str] | None = None,
    crop: tuple[int, int, int, int] | None = None,
    cell_height: int = 150,
) -> np.ndarray:
    """Grid of images: one row per frame, one column per method, titled.

    Parameters
    ----------
    rows : sequence of (row title, {column name: (H, W, 3) uint8})
    columns : column names, in order; default ``"real"`` and every method
        (:func:`lipgl.eval.run.methods`)
    crop : (x0, y0, x1, y1) or None
        Region of each image to show (e.g. the face).
    cell_height : int
        Height of each cell in pixels (aspect kept).

    Returns
    -------
    (H_sheet, W_sheet, 3) uint8
    """

    if not rows:
        raise InputError("contact sheet needs at least one row")
    if columns is None:
        columns = ("real", *methods())
    title_h, label_w = 16, 70
    first = next(iter(rows[0][1].values()))
    x0, y0, x1, y1 = crop if crop is not None else (0, 0, first.shape[1], first.shape[0])
    cell_w = max(1, int(round(cell_height * (x1 - x0) / (y1 - y0))))
    sheet = Image.new("RGB", (label_w + cell_w * len(columns), title_h + cell_height * len(rows)))
    draw = ImageDraw.Draw(sheet)
    for c, name in enumerate(columns):
        draw.text((label_w + c * cell_w + 3, 2), name, fill=(255, 255, 255))
    for r, (title, images) in enumerate(rows):
        top = title_h + r * cell_height
        draw.text((3, top + cell_height // 2 - 6), title, fill=(255, 255, 255))
        for c, name in enumerate(columns):
            tile = Image.fromarray(np.ascontiguousarray(images[name][y0:y1, x0:x1]))
            tile = tile.resize((cell_w, cell_height), Image.Resampling.LANCZOS)
            sheet.paste(tile, (label_w + c * cell_w, top))
    return np.asarray(sheet)


def face_crop(result: EvalResult, size: tuple[int, int], pad: float = 0.1, region: str = "face"):
    """A box around the face (or the mouth) in the sheet's real frames, for :func:`contact_sheet`.

    ``region``: ``"face"`` (all scheme points) or ``"mouth"`` (the lip points, padded
    by 60 % of their extent so that chin and nose stay in view).
    """
    if region not in ("face", "mouth"):
        raise InputError(f"region must be 'face' or 'mouth', got {region!r}")
    boxes = []
    for _, images in result.sheet:
        pts = lm.detect_landmarks(images["real"])
        if pts is not None:
            if region == "mouth":
                boxes.append(metrics.points_box(pts[list(lm.MOUTH)], size, pad=0.6))
            else:
                boxes.append(metrics.points_box(pts, size, pad=pad))
    if not boxes:
        return None
    arr = np.array(boxes)
    return (int(arr[:, 0].min()), int(arr[:, 1].min()), int(arr[:, 2].max()), int(arr[:, 3].max()))


def write_sheet(
    result: EvalResult,
    path: str | Path,
    cell_height: int = 150,
    colors: int | None = None,
    region: str = "face",
) -> Path:
    """Write the contact sheet of an EvalResult (real | lipgl | baselines) as PNG, atomically.

    ``region``: crop every cell to the ``"face"`` or the ``"mouth"`` (see :func:`face_crop`).
    ``colors``: quantise to a palette of that many colours (a much smaller file, for
    sheets committed to the docs); None keeps full RGB.
    """

    if not result.sheet:
        raise InputError("the result holds no frames for a contact sheet (sheet_frames=0)")
    first = result.sheet[0][1]["real"]
    crop = face_crop(result, (first.shape[1], first.shape[0]), region=region)
    rows = [(f"frame {t}", images) for t, images in result.sheet]
    columns = ("real", *result.methods)
    picture = Image.fromarray(
        contact_sheet(rows, columns=columns, crop=crop, cell_height=cell_height)
    )
    if colors is not None:
        picture = picture.quantize(colors=int(colors), dither=Image.Dither.NONE)
    return atomic_write(_with_folder(path), lambda p: picture.save(p, format="PNG", optimize=True))
