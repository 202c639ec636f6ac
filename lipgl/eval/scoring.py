"""One evaluated frame's scores against the real frame, and their tally over a clip.

:func:`frame_scores` compares one output with the real frame: landmarks
re-detected on the output against the real frame's, PSNR, SSIM and the
blur-aware scores on the mouth box and the whole frame. :class:`Tally` collects
them for every method frame by frame, with lipgl's fitted shape's errors and the
mouth openings, and takes the means that :func:`lipgl.eval.run.evaluate` reports.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from lipgl.eval import metrics
from lipgl.realface import landmarks as lm

__all__ = ["FITTED", "SCORES", "Tally", "frame_scores"]

#: Every method's scores per frame, in table order (:class:`lipgl.eval.run.EvalResult`).
SCORES = (
    "mouth_px",
    "mouth_iod",
    "face_px",
    "face_iod",
    "brow_px",
    "psnr_mouth",
    "psnr_frame",
    "ssim_mouth",
    "ssim_frame",
    "gmsd_mouth",
    "sharp_mouth",
    "dark_mouth",
)
#: lipgl's fitted shape against the real landmarks, without re-detection.
FITTED = ("mouth_px", "mouth_iod", "face_px", "face_iod")


def frame_scores(out_pts, real_pts, out_img, real_img, box, iod) -> dict[str, float]:
    """:data:`SCORES` of one output frame against the real one.

    Parameters
    ----------
    out_pts : (N, 2) float or None
        Landmarks re-detected on the output; None: no face found (the landmark
        scores are NaN).
    real_pts : (N, 2) float
        The real frame's landmarks.
    out_img, real_img : (H, W, 3) uint8
    box : (x0, y0, x1, y1)
        The mouth box.
    iod : float
        The real frame's inter-ocular distance (px).
    """
    mouth = list(lm.MOUTH)
    row = {}
    if out_pts is None:
        for key in ("mouth_px", "mouth_iod", "face_px", "face_iod", "brow_px"):
            row[key] = math.nan
    else:
        row["mouth_px"] = metrics.mean_point_error(out_pts, real_pts, indices=mouth)
        row["mouth_iod"] = row["mouth_px"] / iod
        row["face_px"] = metrics.mean_point_error(out_pts, real_pts)
        row["face_iod"] = row["face_px"] / iod
        row["brow_px"] = metrics.mean_point_error(out_pts, real_pts, indices=list(lm.BROWS))
    row["psnr_mouth"] = metrics.psnr(out_img, real_img, box=box)
    row["psnr_frame"] = metrics.psnr(out_img, real_img)
    row["ssim_mouth"] = metrics.ssim(out_img, real_img, box=box)
    row["ssim_frame"] = metrics.ssim(out_img, real_img)
    # Blur-aware scores on the mouth (PSNR rewards a blend's blur): gradient similarity
    # (lower is better), gradient energy relative to the real frame's (1 = as sharp),
    # and the grey-level error inside the real inner lip contour (NaN: mouth closed).
    row["gmsd_mouth"] = metrics.gmsd(out_img, real_img, box=box)
    row["sharp_mouth"] = metrics.sharpness_ratio(out_img, real_img, box=box)
    row["dark_mouth"] = metrics.darkness_error(out_img, real_img, real_pts[list(lm.INNER_LIP)])
    return row


@dataclass
class Tally:
    """The per-frame values of one evaluation, frame after frame, and their means.

    Attributes
    ----------
    methods : tuple of str
        ``"lipgl"`` and the baselines, in table order.
    size : (W, H)
        The base frame, where every real frame is compared.
    mouth_pad : float
        Padding of the mouth box, as a fraction of the lips' extent.
    per_frame : dict of method -> dict of score -> list of float
    fitted : dict of score -> list of float
        :data:`FITTED` per frame.
    opening : dict of str -> list of float
        Mouth opening (px): ``"real"`` and each method (re-detected; NaN: no face).
    """

    methods: tuple[str, ...]
    size: tuple[int, int]
    mouth_pad: float
    per_frame: dict = field(init=False)
    fitted: dict = field(init=False)
    opening: dict = field(init=False)

    def __post_init__(self) -> None:
        self.per_frame = {name: {key: [] for key in SCORES} for name in self.methods}
        self.fitted = {key: [] for key in FITTED}
        self.opening = {name: [] for name in ("real", *self.methods)}

    @property
    def count(self) -> int:
        """Frames added so far."""
        return len(self.opening["real"])

    def add(self, real, real_pts, outputs, shape) -> None:
        """Score one frame: every method's image against the real frame, and lipgl's shape.

        Parameters
        ----------
        real : (H, W, 3) uint8
            The real frame, in the base frame.
        real_pts : (N, 2) float
            Its landmarks.
        outputs : dict of method -> (H, W, 3) uint8
            In :attr:`methods`' order; landmarks are re-detected on each.
        shape : (N, 2) float
            The shape lipgl drew (the fit's).
        """
        mouth = list(lm.MOUTH)
        iod = float(lm.inter_ocular(real_pts))
        box = metrics.points_box(real_pts[mouth], self.size, pad=self.mouth_pad)
        self.opening["real"].append(float(lm.mouth_opening(real_pts)))
        for name, image in outputs.items():
            out_pts = lm.detect_landmarks(image)
            for key, value in frame_scores(out_pts, real_pts, image, real, box, iod).items():
                self.per_frame[name][key].append(value)
            opened = math.nan if out_pts is None else float(lm.mouth_opening(out_pts))
            self.opening[name].append(opened)
        mouth_px = metrics.mean_point_error(shape, real_pts, indices=mouth)
        face_px = metrics.mean_point_error(shape, real_pts)
        values = (mouth_px, mouth_px / iod, face_px, face_px / iod)
        for key, value in zip(FITTED, values, strict=True):
            self.fitted[key].append(value)

    def scores(self) -> dict:
        """Method -> score -> mean over the frames (NaNs left out), and ``no_face``."""
        scores = {}
        for name in self.methods:
            rows = self.per_frame[name]
            scores[name] = {key: _nanmean(rows[key]) for key in SCORES}
            scores[name]["no_face"] = int(np.sum(np.isnan(rows["mouth_px"])))
        return scores

    def fitted_means(self) -> dict:
        """Score -> mean of :data:`FITTED` over the frames (NaNs left out)."""
        return {key: _nanmean(values) for key, values in self.fitted.items()}


def _nanmean(values) -> float:
    arr = np.asarray(values, dtype=np.float64)
    arr = arr[~np.isnan(arr)]
    return float(arr.mean()) if arr.size else math.nan
