"""Experiments A and B of the paper on the shared real clips; writes docs/results.md.

One command reproduces docs/results.md (from the repository root):

    .venv/bin/python experiments/real_clips.py --data ../shared/data --out docs

A (same person, speaker s2): bases picked automatically from
``grid/id2_vcd_swwp2s.mpg``; driven (1) by the same clip's other frames (base
frames left out) and (2) by ``grid/pwij3p.mpg`` (another take, head placed a
little differently: similarity alignment on the stable points). lipgl is
compared with the three baselines of :mod:`lipgl.eval.baselines`.

B (other people): s2's motion from ``grid/id2_vcd_swwp2s.mpg`` carried onto
each other speaker's bases; no ground truth, so the score is the correlation of
the output's mouth opening with the driver's. Side-by-side videos go to
``--videos`` (outside the repository by default: MP4s are not committed).

Where the data folder is absent the script says so and exits with status 0.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from lipgl._io import atomic_write_text

REPO = Path(__file__).resolve().parent.parent
A_BASES = "grid/id2_vcd_swwp2s.mpg"
A_CROSS = "grid/pwij3p.mpg"
B_TARGETS = (
    "grid/bbaf2n.mpg",
    "grid/brbk7n.mpg",
    "grid/lbax4n.mpg",
    "grid/swiz3n.mpg",
    "cremad/1001_DFA_NEU_XX.flv",
)

#: Other settings run for the "Other settings" table: (method, k, power).
SWEEP = (("paper", None, 1.0), ("paper", 4, 4.0), ("joint", None, 1.0), ("joint", None, 4.0))

ATTRIBUTION = """\
GRID: Cooke, M., Barker, J., Cunningham, S., & Shao, X. (2006). *The Grid Audio-Visual
Speech Corpus* (1.0) [Data set]. Zenodo. https://doi.org/10.5281/zenodo.3625687 —
Creative Commons Attribution 4.0 (CC BY 4.0). The frames shown in the contact sheets
are from this corpus (speaker s2), resampled and cropped.

CREMA-D: Cao H., Cooper D. G., Keutmann M. K., Gur R. C., Nenkova A., Verma R.
*CREMA-D: Crowd-sourced Emotional Multimodal Actors Dataset.* IEEE Transactions on
Affective Computing 5(4):377-390, 2014. Open Database License (ODbL 1.0); individual
contents under the Database Contents License (DbCL 1.0)."""


def default_data() -> Path:
    """``$LIPGL_DATA``, else ``<repo>/../shared/data``."""
    env = os.environ.get("LIPGL_DATA")
    return Path(env) if env else REPO.parent / "shared" / "data"


def _machine(gl_renderer: str) -> str:
    import mediapipe
    import numpy

    return (
        f"{platform.platform()}, {os.cpu_count()} CPU cores ({platform.machine()}), "
        f"Python {platform.python_version()}, numpy {numpy.__version__}, "
        f"mediapipe {mediapipe.__version__}, OpenGL renderer: {gl_renderer}"
    )


def _beats(result) -> dict[str, bool]:
    """Does lipgl beat every baseline on mouth PSNR and on mouth landmark error?"""
    from lipgl.eval.baselines import BASELINES

    s = result.scores
    return {
        "psnr_mouth": all(s["lipgl"]["psnr_mouth"] > s[b]["psnr_mouth"] for b in BASELINES),
        "mouth_px": all(s["lipgl"]["mouth_px"] < s[b]["mouth_px"] for b in BASELINES),
    }


def _write_text(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, text)


def run(
    data: Path,
    out: Path,
    videos: Path,
    m: int = 6,
    power: float = 3.0,
    method: str = "joint",
    k: int | None = None,
    max_frames: int | None = None,
    command: str = "",
    sweep_settings: tuple = (),
) -> dict:
    """Run both experiments; write ``out/results.md`` and ``out/figures/*.png``.

    Returns
    -------
    dict with the EvalResults ("within", "cross"), the transfer results and the
    acceptance flags.
    """
    from lipgl.errors import LipglError
    from lipgl.eval.report import format_table, write_json, write_sheet
    from lipgl.eval.run import transfer_motion
    from lipgl.realface.bases import match_bases, select_bases

    started = time.time()
    figures = out / "figures"
    videos.mkdir(parents=True, exist_ok=True)
    settings = dict(power=power, method=method, k=k, max_frames=max_frames)

    print(f"== experiment A: bases from {A_BASES} (m = {m}, automatic PCA selection)")
    selection = select_bases(data / A_BASES, m=m)
    bases = selection.baseset
    base_frames = selection.frames.tolist()
    print(f"base frames: {base_frames} (labels {' '.join(bases.labels)})")
    bases.save(videos / "bases_s2", overwrite=True)

    within = _evaluate(bases, data / A_BASES, base_frames, settings)
    print(format_table(within))
    cross = _evaluate(bases, data / A_CROSS, [], settings)
    print(format_table(cross))
    write_json(within, videos / "eval_within.json")
    write_json(cross, videos / "eval_cross.json")
    write_sheet(within, figures / "a_within.png", cell_height=100, colors=256)
    write_sheet(cross, figures / "a_cross.png", cell_height=100, colors=256)
    write_sheet(cross, figures / "a_cross_mouth.png", cell_height=100, colors=256, region="mouth")
    beats = {"within": _beats(within), "cross": _beats(cross)}
    print(f"lipgl beats all baselines: {beats}")

    sweep = []
    if sweep_settings:
        print("== experiment A, other settings (lipgl vs the best baseline under each)")
    for method_i, k_i, power_i in sweep_settings:
        row_settings = dict(settings, method=method_i, k=k_i, power=power_i)
        pair = [_evaluate(bases, data / A_BASES, base_frames, row_settings, sheet=0)]
        pair.append(_evaluate(bases, data / A_CROSS, [], row_settings, sheet=0))
        row = (method_i, k_i, power_i, [_best_vs(r) for r in pair])
        print(_sweep_line(row))
        sweep.append(row)

    print(f"== experiment B: s2's motion ({A_BASES}) onto other people")
    transfers = []
    for target in B_TARGETS:
        clip = data / target
        name = Path(target).stem
        common = dict(k=k, method=method, power=power, max_frames=max_frames)
        try:
            sel = select_bases(clip, m=m)
            res = transfer_motion(
                sel.baseset, data / A_BASES, out_video=videos / f"b_{name}.mp4", **common
            )
            matched = match_bases(clip, selection)
            res_paper = transfer_motion(
                matched.baseset,
                data / A_BASES,
                out_video=videos / f"b_{name}_paper.mp4",
                source=bases,
                **common,
            )
        except LipglError as exc:
            print(f"{target}: failed: {exc}")
            transfers.append((target, None, None, None, None, str(exc)))
            continue
        print(
            f"{target}: retarget: bases {sel.frames.tolist()}, mouth-opening correlation "
            f"{res.correlation:.3f}, output frames without a face {res.no_face}; "
            f"paper transfer: matched bases {matched.frames.tolist()}, correlation "
            f"{res_paper.correlation:.3f}, output frames without a face {res_paper.no_face}"
        )
        transfers.append((target, sel.frames.tolist(), res, matched.frames.tolist(), res_paper, ""))

    text = _results_page(
        bases=bases,
        base_frames=base_frames,
        within=within,
        cross=cross,
        beats=beats,
        sweep=sweep,
        transfers=transfers,
        settings=dict(settings, m=m),
        machine=_machine(within.settings.get("gl_renderer", "?")),
        command=command,
        seconds=time.time() - started,
        attribution=ATTRIBUTION,
        format_table=format_table,
    )
    _write_text(out / "results.md", text)
    print(
        f"wrote {out / 'results.md'}, {figures}/a_within.png, {figures}/a_cross.png; "
        f"videos and JSON in {videos}"
    )
    return {"within": within, "cross": cross, "transfers": transfers, "beats": beats}


def _best_vs(result) -> tuple[float, float, float, float, float]:
    """(lipgl mouth PSNR, best baseline's, lipgl mouth px, best baseline's, lipgl face px)."""
    from lipgl.eval.baselines import BASELINES

    s = result.scores
    return (
        s["lipgl"]["psnr_mouth"],
        max(s[b]["psnr_mouth"] for b in BASELINES),
        s["lipgl"]["mouth_px"],
        min(s[b]["mouth_px"] for b in BASELINES),
        s["lipgl"]["face_px"],
    )


def _sweep_cells(row) -> list[str]:
    method, k, power, pairs = row
    cells = [f"`{method}`, k = {k or 'all'}, power {power:g}"]
    for psnr_l, psnr_b, px_l, px_b, face_l in pairs:
        cells.append(f"{psnr_l:.2f} / {psnr_b:.2f}")
        cells.append(f"{px_l:.2f} / {px_b:.2f}")
        cells.append(f"{face_l:.2f}")
    return cells


def _sweep_line(row) -> str:
    c = _sweep_cells(row)
    return (
        f"{c[0]}: within PSNR mouth {c[1]}, mouth px {c[2]}, lipgl face px {c[3]}; "
        f"cross PSNR mouth {c[4]}, mouth px {c[5]}, lipgl face px {c[6]} "
        "(lipgl / best baseline)"
    )


def _evaluate(bases, clip, exclude, settings, sheet=4):
    from lipgl.eval.run import evaluate

    return evaluate(
        bases,
        clip,
        exclude_frames=exclude,
        k=settings["k"],
        method=settings["method"],
        power=settings["power"],
        max_frames=settings["max_frames"],
        sheet_frames=sheet,
    )


def _results_page(**kw) -> str:
    fmt = kw["format_table"]
    within, cross = kw["within"], kw["cross"]
    s = kw["settings"]
    lines = [
        "# lipgl on real faces: experiments A and B",
        "",
        "Generated by `experiments/real_clips.py`; every number below is one the script "
        "printed. Reproduce from the repository root with:",
        "",
        "```",
        kw["command"],
        "```",
        "",
        f"Machine: {kw['machine']}. Run time {kw['seconds']:.0f} s.",
        "",
        f"Settings: m = {s['m']} bases chosen automatically, shape model "
        f"method `{s['method']}`, k = {s['k'] or 'all'}, texture-weight power {s['power']:g}, "
        "fitted to the 20 lip points of the lipgl landmark scheme (outer and inner lip "
        "contours, like the paper's 10 tracked points), similarity alignment on.",
        "",
        "## How it is measured",
        "",
        "- Landmarks: mediapipe FaceMesh 0.10.14 in static-image mode, reduced to lipgl's "
        "48-point scheme (`lipgl/landmarks.py`).",
        "- Bases: the paper's second method in Sec. 4.1 — PCA over the (aligned) lip points "
        "of the whole clip, frames picked by farthest-point sampling in the top components, "
        "seeded with the most closed mouth (`select_base_frames`).",
        "- Cross-clip alignment: for every driver frame, a similarity transform (scale, "
        "rotation, translation; least-squares Procrustes) is estimated from the driver's "
        "STABLE points (eye corners, nose bridge) onto the base set's mean STABLE points. "
        "The driver's points are mapped by it before fitting, and the real driver frame is "
        "resampled with the same transform (bilinear, `warp_image`) so that the real frame "
        "and every output are compared in the base set's frame. The within-clip drive goes "
        "through the same path (its transforms are close to the identity).",
        "- Landmark error: landmarks are RE-DETECTED with the same tracker on every output "
        "(lipgl and baselines alike) and compared with those detected on the (aligned) real "
        "frame: mean point-to-point distance in px, and divided by the real frame's "
        "inter-ocular (outer eye corner) distance. `mouth` = the 20 lip points, `face` = all "
        "48. `lipgl fitted shape` is the fitted shape itself against the real landmarks "
        "(no rendering, no re-detection).",
        "- PSNR / SSIM (Gaussian window, sigma 1.5): on the mouth box (the real lip "
        "landmarks' box, padded by 25 % of its extent) and on the whole frame.",
        "- Baselines (same fitted shape and texture weights as lipgl): `nearest` — the "
        "nearest base in PC space shown unwarped; `nearest_warped` — that base alone "
        'warped to the fitted shape (the paper\'s "undesirable warping"); `dissolve` — the '
        "bases cross-dissolved with lipgl's texture weights, no warping.",
        "",
        "## Experiment A: speaker s2, same person",
        "",
        f"Bases: frames {kw['base_frames']} of `{A_BASES}` (labels "
        f"{', '.join(kw['bases'].labels)}).",
        "",
        f"### Within-clip drive: `{A_BASES}`, base frames left out ({len(within.frames)} frames)",
        "",
        fmt(within, markdown=True),
        "",
        f"### Cross-clip drive: `{A_CROSS}` ({len(cross.frames)} frames)",
        "",
        fmt(cross, markdown=True),
        "",
        "Landmark errors: lower is better; PSNR (dB) and SSIM: higher is better. "
        "`no face`: output frames where the tracker found no face (left out of the "
        "landmark means).",
        "",
        "Acceptance (lipgl better than all three baselines on mouth PSNR and on mouth "
        f"landmark error): within-clip {_yes(kw['beats']['within'])}; cross-clip "
        f"{_yes(kw['beats']['cross'])}.",
        "",
        "Contact sheets (real | lipgl | nearest | nearest_warped | dissolve):",
        "",
        "![within-clip](figures/a_within.png)",
        "",
        "![cross-clip](figures/a_cross.png)",
        "",
        "The cross-clip drive, mouth close-up:",
        "",
        "![cross-clip mouth](figures/a_cross_mouth.png)",
        "",
        *_sweep_section(kw["sweep"]),
        "## Experiment B: s2's motion on other people",
        "",
        f"Driver: `{A_BASES}` (s2). Two ways of carrying the motion over, both rendered by "
        "lipgl with the settings above:",
        "",
        '- **paper transfer** (the paper\'s experiment B, "the same coefficients"): the '
        "driver is fitted on s2's own base set (as in experiment A), and the coefficients "
        "are carried to the target's bases of the same label (`ShapeModel.transfer`). That "
        "needs bases holding the same lip shapes under the same labels (the paper's "
        "A I U E O N); for the automatic bases B0..B5 the target's frames are matched to "
        "s2's bases by their lip displacement from the closed mouth, pose and face size "
        "removed (`match_bases`).",
        "- **retarget**: the target's bases are picked automatically from its own clip; "
        "every driver frame is similarity-aligned on its STABLE points onto the target's "
        "mean face, the lip points' displacement from the driver's most closed mouth is "
        "added to the target's most closed base mouth, and the target's shape model is "
        "fitted to those points (`retarget_mouth`).",
        "",
        "There is no ground truth: the score is the correlation over time between the "
        "driver's mouth opening (inner-lip midpoints, divided by the inter-ocular "
        "distance) and the opening re-detected on the output (1 = the output's mouth opens "
        "and closes exactly in step). Side-by-side videos (driver | output) are written "
        "outside the repository.",
        "",
        "| target | paper transfer: matched bases | correlation | retarget: bases | "
        "correlation | output frames without face (paper / retarget) |",
        "|---|---|---|---|---|---|",
    ]
    for target, frames, res, frames_p, res_p, error in kw["transfers"]:
        if res is None:
            lines.append(f"| `{target}` | - | failed: {error} | - | - | - |")
        else:
            lines.append(
                f"| `{target}` | {frames_p} | {_corr(res_p.correlation)} | {frames} | "
                f"{_corr(res.correlation)} | {res_p.no_face} / {res.no_face} |"
            )
    done = [t for t in kw["transfers"] if t[2] is not None]
    if done:
        mean_p = float(np.nanmean([t[4].correlation for t in done]))
        mean_r = float(np.nanmean([t[2].correlation for t in done]))
        lines += [
            "",
            f"Mean correlation over the {len(done)} targets: paper transfer {mean_p:.3f}, "
            f"retarget {mean_r:.3f}.",
        ]
    lines += ["", "## Data and attribution", "", kw["attribution"], ""]
    return "\n".join(lines)


def _sweep_section(sweep) -> list[str]:
    if not sweep:
        return []
    lines = [
        "### Other settings",
        "",
        "The same two drives under other shape-model settings, to show what the choice "
        "above rests on (the baselines change with the settings too: they share lipgl's "
        "fitted shape and texture weights). Each cell: lipgl / the best of the three "
        "baselines under that setting; `face px` is lipgl's whole-face landmark error. "
        "`paper` with all components (the paper's Eq. 3 read literally, uncentred: up to "
        "2m components per axis) is fitted to the 20 lip points only, and the points it "
        "does not see (jaw, nose, eyes) drift, which shows in `face px`; limiting k or "
        "using the centred `joint` model (m - 1 components) avoids that, and a "
        "texture-weight power above 1 keeps the blend closer to the nearest bases.",
        "",
        "| setting | within: PSNR mouth | within: mouth px | within: face px | "
        "cross: PSNR mouth | cross: mouth px | cross: face px |",
        "|---|---|---|---|---|---|---|",
    ]
    lines += ["| " + " | ".join(_sweep_cells(row)) + " |" for row in sweep]
    return [*lines, ""]


def _corr(value: float) -> str:
    return "undefined" if math.isnan(value) else f"{value:.3f}"


def _yes(flags: dict[str, bool]) -> str:
    return ", ".join(f"{k} {'yes' if v else 'NO'}" for k, v in flags.items())


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=None, help="shared data folder")
    parser.add_argument("--out", type=Path, default=REPO / "docs", help="docs folder to write")
    parser.add_argument(
        "--videos",
        type=Path,
        default=Path(tempfile.gettempdir()) / "lipgl-results",
        help="folder for the MP4s, JSON and base set (outside the repo by default)",
    )
    parser.add_argument("--m", type=int, default=6, help="number of bases (default 6)")
    parser.add_argument("--power", type=float, default=3.0, help="texture-weight power")
    parser.add_argument("--method", choices=("paper", "joint"), default="joint")
    parser.add_argument("--k", type=int, default=None, help="principal components kept")
    parser.add_argument("--max-frames", type=int, default=None, help="first N frames only")
    parser.add_argument("--no-sweep", action="store_true", help="skip the table of other settings")
    args = parser.parse_args(argv)
    data = args.data if args.data is not None else default_data()
    if not (data / A_BASES).is_file():
        print(f"skipping: the shared clips are not at {data} (set LIPGL_DATA or --data)")
        return 0
    try:
        import mediapipe  # noqa: F401
    except ImportError:
        print("skipping: mediapipe is missing; pip install 'lipgl[track]'")
        return 0
    command = ".venv/bin/python experiments/real_clips.py --data ../shared/data --out docs"
    defaults = {"m": 6, "power": 3.0, "method": "joint", "k": None, "max_frames": None}
    for key, default in defaults.items():
        value = getattr(args, key)
        if value != default:
            command += f" --{key.replace('_', '-')} {value}"
    if args.no_sweep:
        command += " --no-sweep"
    run(
        data,
        args.out,
        args.videos,
        m=args.m,
        power=args.power,
        method=args.method,
        k=args.k,
        max_frames=args.max_frames,
        command=command,
        sweep_settings=() if args.no_sweep else SWEEP,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
