"""Dubbing real footage: scores, seam, head motion, contact sheets -> docs/dub.md.

Run: ``.venv/bin/python experiments/dub.py [--data DIR] [--out DOCS]`` (needs the
shared clips, ``$LIPGL_DATA`` or ``../shared/data`` by default, and ``lipgl[track]``;
the new-speech part needs ``lipgl[speech]`` and is skipped, said so on the page,
without it). Scored against real frames that are not bases: the
bases come from GRID s2 ``id2_vcd_swwp2s``, the footage is s2 ``pwij3p``.
``--speed-only`` rewrites only the Speed section, from ``benchmarks/results/dub.json``.
``--out`` is the docs folder (default ``docs``): ``dub.md`` and ``figures/`` in it.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from PIL import Image

from lipgl._io import atomic_write, atomic_write_text
from lipgl.cli.main import main as lipgl_main
from lipgl.dub.composite import colour_offset, composite
from lipgl.dub.footage import footage_indices
from lipgl.dub.region import CORE
from lipgl.dub.run import DubStats, dub_frames, mouth_driver
from lipgl.eval import metrics
from lipgl.eval.report import contact_sheet
from lipgl.geometry import Similarity, warp_image
from lipgl.realface import landmarks as lm
from lipgl.realface.bases import bases_from_video
from lipgl.realface.landmarks import detect_landmarks, track_video
from lipgl.settings import Settings
from lipgl.synth import Synthesizer
from lipgl.video import probe, read_frames

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("LIPGL_DATA") or ROOT.parent / "shared" / "data")
GRID = DATA / "grid"
BASES = GRID / "id2_vcd_swwp2s.mpg"
FOOTAGE = GRID / "pwij3p.mpg"
OTHER = GRID / "bbaf2n.mpg"
BASES_WORDS = "set white with p two soon"
DOC = ROOT / "docs" / "dub.md"
FIG = ROOT / "docs" / "figures"
MOUTH = list(lm.MOUTH)
STABLE = list(lm.STABLE)
POWER = 3.0
SPARSE = "lipgl dub, track_every=2"
# What the speed section says beyond the run's figures (written by hand, from the
# measurements named in it).
SPEED_NOTES = [
    "What was done for the dub / transcode ratio, and what was tried (2026-12-13, the",
    "A/B and the quick checks with throwaway scripts, not kept):",
    "",
    "- The face is found in a tracking thread of its own, ahead of the render (a bounded",
    "  queue of 3 frames), which also does the geometry; mediapipe's set-up is made there,",
    "  beside the GL set-up. Before, the calling thread found the face, then rendered, then",
    "  pasted: a 512x512 dub used 17 ms of CPU a frame in 17 ms of wall time (load 0.3).",
    "  The code before against after, alternating, two rounds at load 4-5: 1080p 0.56 and",
    "  0.80 before, 0.70 and 1.13 after; 512x512 0.33 and 0.40 before, 0.34 and 0.35 after.",
    "- `region='auto'` draws the face region over the still background on the GL side",
    "  (`Renderer.render_region(..., under=background)` fills the box before the draw), so",
    "  the box read back is pasted whole; before, a masked copy on the CPU put it over the",
    "  background: 3.61x on the quiet machine (5.67x in a run at load 3-7, where the",
    "  whole-frame render, on llvmpipe's threads, suffered more).",
    "- The paste in 16-bit integers over whole rows: it took 0.86 ms a 512x512 frame and",
    "  4.1 ms at 1080p before (load 0.3); now the composite column above.",
    "- At 1080p the ratio sits at the target: 0.77 in this run (load 1.4-2.6), 0.76 in a",
    "  run just before it, 0.77 and 0.80 in the two runs before those (load 3-12).",
    "- Why 512x512 stays below the target on this machine: a transcode there is about 7 ms",
    "  of CPU a frame (the decode and encode columns) on about one and a half cores; the dub",
    "  adds mediapipe (4 ms of CPU a frame alone; inside the pipeline its calling thread and",
    "  its two workers took 5-8 ms a frame, per-thread CPU from /proc), the render with",
    "  llvmpipe's threads (1.3 ms), the colour match and the paste (0.8 ms) and its threads'",
    "  Python: more than the second core holds. The column *dub, faces known* is the dub with",
    "  every footage frame's points handed in (measured in the same rounds): the ceiling of",
    "  any cheaper face tracking. It stays at 0.71 at 512x512 (0.67-0.77 in five runs of a",
    "  throwaway script on the quiet machine), so landmarks alone cannot close the gap: the",
    "  render, the paste and the threads' overhead cost more than a third of a 512x512",
    "  transcode's time on two cores. At 1080p the transcode's own encode (50-65 ms of CPU)",
    "  dominates, and the dub's extra fits beside it.",
    "- `--track-every 2` (mediapipe on every other frame, an option, off by default; its",
    "  accuracy cost is in the tables above: no change in the same-person scores, every",
    "  clip's head-centre difference below 0.5 px) cuts the tracking CPU by half; it was",
    "  not made the default because it does not reach the target at 512x512 either (its",
    "  ratio column), nor could any n (the faces-known column). Also tried in this",
    "  session, with throwaway scripts: `sys.setswitchinterval` of 0.2-0.5 ms and",
    "  `LP_NUM_THREADS=0` (llvmpipe drawing in the calling thread): within the noise.",
    "- Tried and left: mediapipe on a crop around the face at 1080p (within the noise,",
    "  under 1 ms a frame: tracking mode already works on its own crop); XNNPack on one",
    "  thread (3.64 ms of CPU a call either way); FaceMesh without refine_landmarks (2.6",
    "  against 3.5 ms of CPU a call, but the stable points move 2.1 px from the refined ones",
    "  the bases are made with: the head pose would shift).",
]


def _gradient(image: np.ndarray) -> np.ndarray:
    grey = image.astype(np.float64) @ np.array([0.299, 0.587, 0.114])
    gy, gx = np.gradient(grey)
    return np.hypot(gx, gy)


def _ring(shape: tuple[int, int], box, alpha: np.ndarray) -> np.ndarray:
    """The region's border: the outer quarter of the feather, grown by one pixel outward."""
    x0, y0, x1, y1 = box
    full = np.zeros(shape, dtype=np.uint8)
    full[y0:y1, x0:x1] = alpha
    band = (full >= 1) & (full <= 64)
    grown = band.copy()
    grown[1:] |= band[:-1]
    grown[:-1] |= band[1:]
    grown[:, 1:] |= band[:, :-1]
    grown[:, :-1] |= band[:, 1:]
    return grown


def _opening(points) -> float:
    return math.nan if points is None else float(lm.mouth_opening(points) / lm.inter_ocular(points))


def _head(points) -> np.ndarray | None:
    return None if points is None else points[STABLE].mean(axis=0)


def same_person(bases, track) -> dict:
    real = list(read_frames(FOOTAGE))
    size = (real[0].shape[1], real[0].shape[0])
    stats = DubStats()
    dubbed = list(dub_frames(FOOTAGE, bases, track, stats=stats, power=POWER))
    # The option: mediapipe on every other footage frame, the points between interpolated.
    sparse = list(dub_frames(FOOTAGE, bases, track, power=POWER, track_every=2))
    motion = mouth_driver(track, bases).motion(bases)
    names = ("lipgl dub", SPARSE, "nearest base, similarity paste",
             "lipgl render (whole frame)", "footage unchanged")  # fmt: skip
    rows = {n: {"psnr": [], "ssim": [], "mouth": [], "seam": [], "lost": 0} for n in names}
    sheet = []
    picks = {15, 37, 60}
    outside_identical = True
    # Where the option's points differ from tracking every frame: the stable points'
    # centre (the head) and the region's points (the mouth's placement and its ring).
    moved = {"head": [], "region": [], "found": []}
    with Synthesizer(bases, settings=Settings(power=POWER)) as synth:
        whole = list(synth.frames(motion))
    for d, d2 in zip(dubbed, sparse, strict=True):
        t = d.index
        head_gap = float(np.linalg.norm(_head(d2.face) - _head(d.face)))
        # footage frames 0, 2, 4, .. and the last are found, the others interpolated
        found = d.footage_index % 2 == 0 or d.footage_index == len(real) - 1
        moved["found" if found else "head"].append(head_gap)
        gap = np.linalg.norm(d2.face[list(CORE)] - d.face[list(CORE)], axis=1)
        moved["region"].append(float(gap.mean()))
        truth = real[d.footage_index]
        x0, y0, x1, y1 = d.box
        outside = np.ones(truth.shape[:2], bool)
        outside[y0:y1, x0:x1] = False
        outside_identical &= bool(np.array_equal(d.frame[outside], truth[outside]))
        x0s, y0s, x1s, y1s = d2.box
        outside2 = np.ones(truth.shape[:2], bool)
        outside2[y0s:y1s, x0s:x1s] = False
        outside_identical &= bool(np.array_equal(d2.frame[outside2], truth[outside2]))
        real_pts = detect_landmarks(truth)
        if real_pts is None:
            continue
        iod = float(lm.inter_ocular(real_pts))
        mbox = metrics.points_box(real_pts[MOUTH], size, pad=0.25)
        # Baseline: the nearest base (largest weight), similarity-warped by the stable
        # points, pasted with the same feather and colour match as the dub.
        weights = motion.model.texture_weights(motion.coeffs[t], power=POWER)
        j = int(np.argmax(weights))
        sim = Similarity.from_points(bases.points[j][STABLE], d.face[STABLE])
        warped = warp_image(np.asarray(bases.images[j]), sim, size)
        rgba = np.concatenate([warped[y0:y1, x0:x1], d.alpha[..., None]], axis=2)
        nearest = truth.copy()
        composite(nearest, rgba, d.box, colour_offset(rgba, truth[y0:y1, x0:x1]))
        outputs = dict(zip(names, (d.frame, d2.frame, nearest, whole[t], truth), strict=True))
        ring = _ring(truth.shape[:2], d.box, d.alpha)
        real_grad = float(_gradient(truth)[ring].mean())
        for name, image in outputs.items():
            rows[name]["psnr"].append(metrics.psnr(image, truth, box=mbox))
            rows[name]["ssim"].append(metrics.ssim(image, truth, box=mbox))
            rows[name]["seam"].append(float(_gradient(image)[ring].mean()) / real_grad)
            pts = detect_landmarks(image)
            if pts is None:
                rows[name]["lost"] += 1
            else:
                rows[name]["mouth"].append(
                    100 * metrics.mean_point_error(pts, real_pts, indices=MOUTH) / iod
                )
        if t in picks:
            sheet.append((f"frame {t}", {"real": truth, **outputs}))
    table = {
        name: {
            "psnr": float(np.mean([v for v in r["psnr"] if np.isfinite(v)] or [math.inf])),
            "ssim": float(np.mean(r["ssim"])),
            "mouth": float(np.mean(r["mouth"])) if r["mouth"] else math.nan,
            "seam": float(np.mean(r["seam"])),
            "lost": r["lost"],
            "frames": len(r["ssim"]),
        }
        for name, r in rows.items()
    }
    moved = {k: float(np.mean(v)) for k, v in moved.items()}
    return {"table": table, "sheet": sheet, "identical": outside_identical, "stats": stats,
            "box": dubbed[0].box, "moved": moved}  # fmt: skip


def other_person(bases, footage_track) -> dict:
    driver_track = track_video(OTHER).track
    frames = list(
        dub_frames(FOOTAGE, bases, mouth_driver(driver_track, bases, retarget=True), power=POWER)
    )
    real = list(read_frames(FOOTAGE))
    out_open, drv_open, head = [], [], []
    for d in frames:
        pts = detect_landmarks(d.frame)
        ref = detect_landmarks(real[d.footage_index])
        out_open.append(_opening(pts))
        drv_open.append(_opening(driver_track.points[d.index]))
        if pts is not None and ref is not None:
            head.append(float(np.linalg.norm(_head(pts) - _head(ref))))
    ok = np.isfinite(out_open)
    r = metrics.correlation(np.asarray(out_open)[ok], np.asarray(drv_open)[ok])
    return {"r": r, "head": float(np.mean(head)), "frames": len(frames),
            "sheet": frames[30].frame}  # fmt: skip


def new_speech(bases) -> dict | str:
    try:
        from lipgl.model.baseset import BaseSet
        from lipgl.speech import from_audio
        from lipgl.speech.learn import learn_visemes
        from lipgl.speech.visemes import save_visemes
    except ImportError as exc:
        return f"not run: lipgl[speech] is missing ({exc})"
    try:
        with tempfile.TemporaryDirectory() as tmp:
            folder = Path(tmp) / "bases"
            bases.save(folder)
            shapes = learn_visemes(BASES, bases, BASES_WORDS)
            save_visemes(folder, shapes, source=str(BASES))
            with_visemes = BaseSet.load(folder)
            driver = from_audio(BASES, BASES_WORDS)
            frames = list(dub_frames(FOOTAGE, with_visemes, driver, power=POWER))
    except Exception as exc:  # the speech tools (pocketsphinx, espeak-ng) are optional
        return f"not run: {type(exc).__name__}: {exc}"
    truth = track_video(BASES).track.points
    out_open = [_opening(detect_landmarks(d.frame)) for d in frames]
    real_open = [_opening(truth[min(d.index, len(truth) - 1)]) for d in frames]
    ok = np.isfinite(out_open)
    r = metrics.correlation(np.asarray(out_open)[ok], np.asarray(real_open)[ok])
    return {"r": r, "frames": len(frames)}


def every_clip(track_path: Path, tmp: Path) -> list[dict]:
    """`lipgl bases` and `lipgl dub` as a user runs them, on every shared clip."""
    rows = []
    clips = sorted(GRID.glob("*.mpg")) + sorted((DATA / "cremad").glob("*.flv"))
    for clip in clips:
        bases_dir = tmp / f"bases_{clip.stem}"
        out = tmp / f"{clip.stem}.dub.mp4"
        t0 = time.perf_counter()
        rc = lipgl_main(["-q", "bases", str(clip), "-o", str(bases_dir)])
        other = [] if clip.name in ("pwij3p.mpg", BASES.name) else ["--retarget"]
        rc = rc or lipgl_main(["-q", "dub", str(clip), "--bases", str(bases_dir), *other,
                               "--track", str(track_path), "-o", str(out)])  # fmt: skip
        seconds = time.perf_counter() - t0
        out2 = tmp / f"{clip.stem}.dub2.mp4"
        rc2 = lipgl_main(["-q", "dub", str(clip), "--bases", str(bases_dir), *other, "--track",
                          str(track_path), "--track-every", "2", "-o", str(out2)])  # fmt: skip
        row = {"clip": clip.name, "rc": rc, "seconds": seconds, "head": math.nan,
               "rc2": rc2, "head2": math.nan}  # fmt: skip
        if rc == 0:
            foot = list(read_frames(clip))
            # The footage frame each output frame came from: the dub's own mapping
            # (same time at the footage's frame rate, then back and forth).
            ffps = float(probe(clip)["fps"])
            times = np.floor(np.arange(75) * ffps / 25.0 + 1e-6).astype(np.int64)
            index = footage_indices(int(times.max()) + 1, len(foot), "pingpong")[times]
            real = [detect_landmarks(f) for f in foot]
            for key, path, code in (("head", out, rc), ("head2", out2, rc2)):
                if code:
                    continue
                diffs = []
                for t, frame in enumerate(read_frames(path)):
                    a, b = detect_landmarks(frame), real[index[t]]
                    if a is not None and b is not None:
                        diffs.append(float(np.linalg.norm(_head(a) - _head(b))))
                row[key] = float(np.mean(diffs)) if diffs else math.nan
            row["frames"] = t + 1
        rows.append(row)
        print(row, flush=True)
    return rows


def _save_png(path: Path, image: np.ndarray, colors: int = 128) -> None:
    img = Image.fromarray(image).quantize(colors=colors, method=Image.Quantize.MEDIANCUT)
    atomic_write(path, lambda p: img.save(p, format="PNG", optimize=True))


def _configure(data: Path, out: Path) -> None:
    """Point the clips and the page at ``data`` and ``out`` (the script's paths are globals)."""
    global DATA, GRID, BASES, FOOTAGE, OTHER, DOC, FIG
    DATA, GRID = data, data / "grid"
    BASES, FOOTAGE, OTHER = (GRID / clip.name for clip in (BASES, FOOTAGE, OTHER))
    DOC, FIG = out / "dub.md", out / "figures"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, default=DATA, help="the shared clips' folder")
    parser.add_argument("--out", type=Path, default=DOC.parent, help="the docs folder")
    parser.add_argument("--speed-only", action="store_true", help="rewrite only the Speed section")
    args = parser.parse_args(argv)
    _configure(args.data, args.out)
    if args.speed_only:
        # Only the Speed section, from the benchmark's JSON (no dubbing): after a rerun
        # of benchmarks/dub.py alone.
        if not DOC.is_file():
            print(f"no {DOC} to rewrite the Speed section of: run without --speed-only first")
            return 2
        text = DOC.read_text()
        head = text[: text.index("## Speed")] if "## Speed" in text else text + "\n"
        atomic_write_text(DOC, head + "\n".join(_speed_lines()))
        print(f"wrote the speed section of {DOC}")
        return 0
    if not GRID.is_dir():
        print(f"skipped: {GRID} is missing", file=sys.stderr)
        return 0
    FIG.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    bases = bases_from_video(BASES, m=6)
    footage_track = track_video(FOOTAGE).track
    same = same_person(bases, footage_track)
    other = other_person(bases, footage_track)
    speech = new_speech(bases)
    with tempfile.TemporaryDirectory() as tmp:
        track_path = Path(tmp) / "pwij3p.track.json"
        footage_track.save(track_path)
        clips = every_clip(track_path, Path(tmp))
    # Contact sheets: full frame, and the mouth close-up.
    columns = ["real", "lipgl dub", "nearest base, similarity paste", "lipgl render (whole frame)"]
    full = contact_sheet(same["sheet"], columns=columns, cell_height=170)
    x0, y0, x1, y1 = same["box"]
    close = contact_sheet(same["sheet"], columns=columns, crop=(x0, y0 + 20, x1, y1),
                          cell_height=150)  # fmt: skip
    _save_png(FIG / "dub_sheet.png", full)
    _save_png(FIG / "dub_mouth.png", close)
    real0, dub0 = same["sheet"][1][1]["real"], same["sheet"][1][1]["lipgl dub"]
    crop = (slice(40, 288), slice(60, 300))
    pic = np.concatenate(
        [
            real0[crop],
            np.full((248, 4, 3), 255, np.uint8),
            dub0[crop],
            np.full((248, 4, 3), 255, np.uint8),
            other["sheet"][crop],
        ],
        axis=1,
    )
    _save_png(FIG / "dub_readme.png", pic)
    write_doc(same, other, speech, clips, time.perf_counter() - start)
    print(f"wrote {DOC}")
    return 0


def _fmt(v: float, digits: int = 2) -> str:
    return "inf" if v == math.inf else ("–" if not np.isfinite(v) else f"{v:.{digits}f}")


def write_doc(same, other, speech, clips, seconds: float) -> None:
    t = same["table"]
    dub, near, whole = (
        t["lipgl dub"],
        t["nearest base, similarity paste"],
        t["lipgl render (whole frame)"],
    )
    beats = dub["psnr"] > max(near["psnr"], whole["psnr"]) and dub["mouth"] < min(
        near["mouth"], whole["mouth"]
    )
    seam_ok = abs(dub["seam"] - 1.0) <= 0.2
    lines = [
        "# Dubbing real footage (`lipgl dub`)",
        "",
        "Made by `.venv/bin/python experiments/dub.py` (this page and `docs/figures/dub_*.png`),",
        f"{seconds:.0f} s on the 2-core machine. GRID clips: Cooke et al. 2006, CC BY 4.0.",
        "",
        "The command a user runs (bases from the footage itself are the common case):",
        "",
        "```sh",
        "lipgl bases footage.mpg -o bases/",
        "lipgl track other.mpg -o other.track.json",
        "lipgl dub footage.mpg --bases bases/ --track other.track.json -o dubbed.mp4",
        "```",
        "",
        "## Same person, own motion (a ground truth exists)",
        "",
        "Bases: 6 frames of s2 `id2_vcd_swwp2s` (automatic). Footage: s2 `pwij3p` (75 frames, none",
        "of them a base), dubbed with its own tracked lip motion; every frame is scored against",
        "the real frame: mouth PSNR / SSIM in the box of the real mouth landmarks (padded 25 %),",
        "mouth landmark error = mean distance of the 20 lip points re-detected (mediapipe) on the",
        "output to those of the real frame, % of the inter-ocular distance; seam = mean gradient",
        "magnitude on the region's border ring (outer quarter of the feather, grown by a pixel)",
        "over the same ring of the real frame (1.00 = no seam added).",
        "",
        "| method | mouth PSNR dB | mouth SSIM | mouth error % IOD | seam / real | faces lost |",
        "|---|---|---|---|---|---|",
    ]
    for name, r in t.items():
        lines.append(f"| {name} | {_fmt(r['psnr'])} | {_fmt(r['ssim'], 3)} | {_fmt(r['mouth'])} "
                     f"| {_fmt(r['seam'], 3)} | {r['lost']} of {r['frames']} |")  # fmt: skip
    lines += [
        "",
        "- Nearest base, similarity paste: the base with the largest texture weight, warped by the",
        "  similarity of its stable points onto the footage's, pasted with the dub's own feather",
        "  and colour match (so only the warp differs). lipgl render: today's whole-frame output",
        "  from the bases, as a user gets it (the bases' head pose, not the footage's).",
        "  Footage unchanged is the real frame: the seam's floor, not a competitor.",
        f"- {SPARSE} (`--track-every 2`, an option for speed, off by default): mediapipe on",
        "  every other footage frame, the points of the frames between interpolated linearly.",
        "  Its points differ from tracking every frame by "
        f"{same['moved']['head']:.3f} px at the head centre (stable points) on the",
        f"  interpolated frames ({same['moved']['found']:.3f} px on the frames it finds: "
        "mediapipe's tracking",
        "  mode depends on the frames it saw before) and "
        f"{same['moved']['region']:.3f} px over the",
        "  region's points, all frames; means, the inter-ocular distance is about 68 px.",
        "- The seam measure is a weak discriminator here: the three outputs score alike, the",
        "  border ring lying on smooth skin, neck and backdrop in any of them. Below 1 means no",
        "  edge was added (the pasted border is a little smoother than the real frame, from the",
        "  texture filtering); a visible seam would show as a ratio above 1.",
        f"- Beats both non-trivial baselines on mouth PSNR and mouth landmark error: "
        f"**{'met' if beats else 'not met'}**. Seam within 20 % of the real frame's: "
        f"**{'met' if seam_ok else 'not met'}** ({dub['seam']:.2f}).",
        f"- Pixels outside the region's bounding box bit-identical to the decoded footage frame "
        f"(before encoding, every frame): **{'yes' if same['identical'] else 'NO'}**.",
        "",
        "![full frames](figures/dub_sheet.png)",
        "",
        "![mouth close-up](figures/dub_mouth.png)",
        "",
        "What still shows: where the driver's jaw line and the footage's differ, the feather",
        "blends both, a faint second jaw edge at the sides of the chin; the pasted region is a",
        "little softer than the footage (bilinear texture sampling of the bases).",
        "",
        "## Another person's motion",
        "",
        "s2 footage `pwij3p` driven by another GRID speaker's track (`bbaf2n`), its lip",
        "displacements retargeted onto s2's closed mouth (`model.scheme.retarget_mouth`).",
        "",
        "| opening correlation with the driver | head-centre difference output vs footage, px |",
        "|---|---|",
        f"| {other['r']:.3f} | {other['head']:.3f} |",
        "",
        "## New speech onto footage",
        "",
    ]
    if isinstance(speech, str):
        lines.append(f"s2 footage with the audio of `id2_vcd_swwp2s`: {speech}.")
    else:
        lines += [
            's2 footage `pwij3p` dubbed with the audio of `id2_vcd_swwp2s` ("set white with p two',
            'soon", aligned by `lipgl.speech.from_audio`, visemes learnt from that clip); opening',
            "correlation of the output (re-detected) with the real mouth of that sentence, as in",
            "`docs/speech.md`:",
            "",
            "| frames | opening correlation with the real speaker |",
            "|---|---|",
            f"| {speech['frames']} | {speech['r']:.3f} |",
        ]
    lines += [
        "",
        "## Every shared clip",
        "",
        "`lipgl bases CLIP -o bases/`, then",
        "`lipgl dub CLIP --bases bases/ --track pwij3p.track.json`",
        "(the driver: s2's `pwij3p` track, 75 frames, with `--retarget` on other people's footage;",
        "shorter footage plays back and forth, other frame rates are resampled by time). Head",
        "motion: the mean distance between the stable points' centre re-detected on each output",
        "frame and on the footage frame it came from (target < 0.5 px).",
        "",
        "| clip | exit | frames | seconds (bases + dub) | head-centre difference px | "
        "with `--track-every 2`: exit | head-centre difference px |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in clips:
        lines.append(f"| {row['clip']} | {row['rc']} | {row.get('frames', '–')} | "
                     f"{row['seconds']:.1f} | {_fmt(row['head'], 3)} | {row['rc2']} | "
                     f"{_fmt(row['head2'], 3)} |")  # fmt: skip
    lines += ["", *_speed_lines()]
    atomic_write_text(DOC, "\n".join(lines))


def _known(r: dict) -> str:
    # Runs before the known-faces ceiling was measured have no such figure.
    value = r.get("dub_known_faces_over_transcode")
    return "n/a" if value is None else f"{value:.2f}"


def _speed_lines() -> list[str]:
    """The speed section, from the last `benchmarks/dub.py` runs (its JSON)."""
    import json

    path = ROOT / "benchmarks" / "results" / "dub.json"
    if not path.is_file():
        return ["## Speed", "", "`benchmarks/dub.py` has not been run yet.", ""]
    data = json.loads(path.read_text())
    machine = data["machine"]

    def load(values) -> str:
        return "[" + ", ".join(f"{v:.2f}" for v in values) + "]"

    lines = [
        "## Speed",
        "",
        f"From `{data['command']}` ({data['date']}, x264 `{data['preset']}`, load average "
        f"{load(machine['loadavg_at_start'])} at the start and "
        f"{load(machine['loadavg_at_end'])} at the end",
        "on the shared 2-core machine: other engineers' work ran beside it, so single figures",
        "move by tens of percent between runs. Each ratio is taken within the run: the",
        "transcode and the dubs alternate, three rounds, and the ratio is the median of the",
        "rounds' ratios (fps: medians). 150 frames of footage; the dub's time includes its",
        "set-up (mediapipe's graph, the GL context, the first draw: the time of a one-frame dub",
        "in the last column).",
        "",
        "| footage | whole frame ms | region ms | region x (target >= 5 at 1080p) | "
        "synth fps | region='auto' fps | auto x (target >= 4 at 1080p) | transcode fps | "
        "dub fps | dub / transcode (target >= 0.75) | dub `--track-every 2` fps | its ratio | "
        "dub, faces known: ratio | dub set-up s |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in data["sizes"].items():
        lines.append(
            f"| {name} | {r['whole_ms']:.1f} | {r['region_ms']:.2f} | {r['region_speedup']:.1f} | "
            f"{r['synth_fps']:.1f} | {r['synth_region_auto_fps']:.1f} | "
            f"{r['region_auto_speedup']:.2f} | {r['transcode_fps']:.1f} | {r['dub_fps']:.1f} | "
            f"{r['dub_over_transcode']:.2f} | {r['dub_every2_fps']:.1f} | "
            f"{r['dub_every2_over_transcode']:.2f} | {_known(r)} | {r['setup_s']:.2f} |"
        )
    stages = list(next(iter(data["sizes"].values()))["stages_ms"])
    lines += [
        "",
        "Where the time goes: each stage alone, one after the other in one thread, ms a frame",
        "(wall / CPU of the whole process, so a stage's helper threads count: x264's,",
        "mediapipe's, llvmpipe's), same run:",
        "",
        "| footage | " + " | ".join(stages) + " |",
        "|---|" + "---|" * len(stages),
    ]
    for name, r in data["sizes"].items():
        cells = [
            f"{r['stages_ms'][k]['wall']:.2f} / {r['stages_ms'][k]['cpu']:.2f}" for k in stages
        ]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    memory = data.get("memory")
    if memory:
        lines += [
            "",
            f"Memory: from `{memory['command']}` ({memory['date']}, x264 `{memory['preset']}`: "
            "memory is the",
            "measure here, not speed; load average "
            f"{load(memory['loadavg_at_start'])} at the start and "
            f"{load(memory['loadavg_at_end'])} at the end), each dub in its own process:",
            "",
            "| 1080p footage dubbed | frames | peak RSS MiB | fps |",
            "|---|---|---|---|",
        ]
        for label, r in memory["runs"].items():
            lines.append(f"| {label} | {r['frames']} | {r['peak_rss_mb']:.0f} | {r['fps']:.1f} |")
        lines += ["", f"Long over short peak: {memory['long_over_short']:.3f} (flat: <= 1.10)."]
        if memory.get("note"):
            lines += ["", f"(The memory run: {memory['note']}.)"]
    hd, sd = data["sizes"]["1920x1080"], data["sizes"]["512x512"]

    def verdict(ok: bool) -> str:
        return "**met**" if ok else "**not met**"

    lines += [
        "",
        f"- Region rendering >= 5x whole-frame at 1080p: {verdict(hd['region_speedup'] >= 5)} "
        f"({hd['region_speedup']:.1f}x).",
        f'- `region="auto"` synthesis >= 4x at 1080p: '
        f"{verdict(hd['region_auto_speedup'] >= 4)} ({hd['region_auto_speedup']:.2f}x).",
        f"- `lipgl dub` >= 0.75x a transcode, by default: "
        f"{verdict(hd['dub_over_transcode'] >= 0.75)} at 1080p "
        f"({hd['dub_over_transcode']:.2f}), {verdict(sd['dub_over_transcode'] >= 0.75)} at "
        f"512x512 ({sd['dub_over_transcode']:.2f}); with `--track-every 2`: "
        f"{hd['dub_every2_over_transcode']:.2f} at 1080p, "
        f"{sd['dub_every2_over_transcode']:.2f} at 512x512; with the faces known beforehand "
        f"(landmarks free: the ceiling of any cheaper tracking): {_known(hd)} at 1080p, "
        f"{_known(sd)} at 512x512.",
    ]
    if memory:
        lines.append(
            f"- Peak memory flat: {verdict(memory['long_over_short'] <= 1.10)} "
            f"({memory['long_over_short']:.3f}, "
            + " against ".join(f"{label}" for label in memory["runs"])
            + ")."
        )
    lines += ["", *SPEED_NOTES, ""]
    return lines


if __name__ == "__main__":
    sys.exit(main())
