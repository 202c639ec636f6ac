"""A sharper mouth, measured honestly (issue #11, part 3): texture-weight rules on 8 drives.

From the repository root:

    .venv/bin/python experiments/mouth.py --data ../shared/data

Experiment A on real clips, 8 drives: bases picked automatically (m = 6) from
each of four clips (GRID s2: ``grid/id2_vcd_swwp2s.mpg``, ``grid/pwij3p.mpg``;
CREMA-D 1001: ``cremad/1001_DFA_NEU_XX.flv``, ``cremad/1001_DFA_HAP_XX.flv``),
each driven (a) by its own clip, base frames left out, and (b) by the other clip
of the same person. Every drive is one :func:`lipgl.eval.run.evaluate` call with
today's evaluation settings (``method="joint"``, ``power=3``,
``align="similarity"``); each candidate blend rule is registered as an extra
baseline for the run, so it is scored on the same frames, with the same fitted
shape, by the same re-detection as lipgl and the three baselines. A candidate
renders with :func:`lipgl.model.blend.blend_weights` and the Renderer as
``Synthesizer(blend=...)`` does (see :class:`CandidateRenderer`).

Printed per drive and as means over the drives: mouth PSNR (dB), mouth landmark
error (px, re-detected), GMSD on the mouth box (lower is better), the sharpness
ratio to the real frame (1 = as sharp) and the darkness error inside the real
inner lip contour (grey levels, open-mouth frames). The mediapipe tracks of the
clips are cached (``--cache``, default a folder under the system's temporary
folder), written through :mod:`lipgl._io`.

``--oracle`` adds two bounds that no method can reach, because they see the real
frame: ``oracle`` draws each frame with the uniform texture weights that best
fit the real frame's mouth box (non-negative least squares, summing to 1, on the
same fitted shape), ``oracle_single`` with the single base that fits it best.
They say how much any texture-weight rule of this one-pass design could gain over
``nearest_warped`` (measured: +2.55 and +1.22 dB mean mouth PSNR, lipgl +1.10).
It also prints how often the best single base is lipgl's nearest in shape, and,
within a clip, the base cut nearest in time. Measured: on GRID s2's within-clip
drives 70-74 % in shape and 38-46 % in time; on CREMA-D's 22-27 % in shape and
66-75 % in time. There the best base is the one whose frame is nearest in time
(the face's look drifts over the clip), which nothing a track gives can tell, so
part of the bound is out of reach of any rule.

Two more ways past lipgl's rule, each measured the same way (``--learned --morph
none``, 9 minutes here):

- ``learned`` (:class:`Learned`): weights predicted from the lip shape by kernel
  regression on the oracle's weights of the *other* drive of the same base set
  (real frames of the same person, never the scored ones). Measured: +1.02 dB
  mean, below lipgl's +1.10: the oracle's weights follow the light and the look
  of their own frames more than the lip shape, and that does not carry over.
- ``morph`` (:class:`Morph`): lipgl's weights, the bases first aligned by dense
  optical flow on every frame so the blend does not ghost (MikeTalk's morphing).
  Measured: +1.15 dB, 0.05 over lipgl, for a per-frame CPU flow that the one-pass
  design does not have.

Where the data folder is absent the script says so and exits with status 0.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import pickle
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from lipgl._io import atomic_write, atomic_write_text

REPO = Path(__file__).resolve().parent.parent
CLIPS = {
    "grid/id2_vcd_swwp2s.mpg": "grid/pwij3p.mpg",
    "grid/pwij3p.mpg": "grid/id2_vcd_swwp2s.mpg",
    "cremad/1001_DFA_NEU_XX.flv": "cremad/1001_DFA_HAP_XX.flv",
    "cremad/1001_DFA_HAP_XX.flv": "cremad/1001_DFA_NEU_XX.flv",
}
BASELINES = ("nearest", "nearest_warped", "dissolve")
SCORES = (
    ("psnr_mouth", "PSNR mouth", "{:.2f}"),
    ("mouth_px", "mouth px", "{:.3f}"),
    ("gmsd_mouth", "GMSD mouth", "{:.4f}"),
    ("sharp_mouth", "sharp/real", "{:.3f}"),
    ("dark_mouth", "dark err", "{:.2f}"),
)


def default_data() -> Path:
    """``$LIPGL_DATA``, else ``<repo>/../shared/data``."""
    env = os.environ.get("LIPGL_DATA")
    return Path(env) if env else REPO.parent / "shared" / "data"


def cache_tracks(folder: Path) -> None:
    """Cache ``landmarks.track_video`` on disk (mediapipe on every frame is the slow part).

    The evaluation and the base selection look the tracker up on the module at call
    time, so replacing the module attribute caches both. Keyed by the clip's path,
    size, modification time and the call's arguments.
    """
    from lipgl.realface import landmarks as lm

    folder.mkdir(parents=True, exist_ok=True)
    track = lm.track_video

    def cached(path, max_gap=5, progress=None, step=1, max_frames=None):
        p = Path(path).resolve()
        st = p.stat()
        key = f"{p.name}-{st.st_size}-{int(st.st_mtime)}-{max_gap}-{step}-{max_frames}.pkl"
        file = folder / key
        if file.is_file():
            # our own cache file, written below by this script
            return pickle.loads(file.read_bytes())
        result = track(path, max_gap=max_gap, progress=progress, step=step, max_frames=max_frames)
        data = pickle.dumps(result)
        atomic_write(file, lambda tmp: tmp.write_bytes(data))
        return result

    lm.track_video = cached


def parse_rule(text: str):
    """A candidate's name -> its Blend: ``key=value`` pairs joined by ``,``.

    Keys are :class:`lipgl.model.blend.Blend`'s fields; ``mouth`` and
    ``mouth_points`` take point groups of the lipgl scheme: ``inner`` (the inner
    lip contour), ``outer`` or ``lips`` (both contours), joined by ``+``;
    ``mouth_gaps=inner`` the inner lips' three gaps (as ``RETARGET_BLEND``).
    """
    from lipgl.drive.mouth import RETARGET_BLEND
    from lipgl.model.blend import Blend
    from lipgl.realface import landmarks as lm

    groups = {"inner": lm.INNER_LIP, "outer": lm.OUTER_LIP, "lips": lm.MOUTH}
    fields = {}
    for part in text.split(","):
        key, _, value = part.partition("=")
        if key in ("mouth", "mouth_points"):
            fields[key] = tuple(sorted({i for g in value.split("+") for i in groups[g]}))
        elif key == "mouth_gaps" and value == "inner":
            fields[key] = RETARGET_BLEND.mouth_gaps
        elif key in ("top", "mouth_top"):
            fields[key] = int(value)
        else:
            fields[key] = float(value)
    return Blend(**fields)


class _FrameModel:
    """The parts of the frame's shape model that :func:`blend_weights` reads, rebuilt
    from what a baseline gets (the fitted shape and lipgl's own texture weights).

    lipgl's weights are ``(d_min / d_j)**p`` normalised (``p`` the evaluation's power),
    so ``w_j**(q / p)`` normalised is exactly the PC-space rule at power ``q`` for the
    evaluation's own model (whatever k its driver chose), without rebuilding it.
    """

    def __init__(self, baseset, shape, weights, power: float) -> None:
        self.base_points = np.asarray(baseset.points, dtype=np.float64)
        self.shape = shape
        self.weights = np.asarray(weights, dtype=np.float64)
        self.power = power

    def texture_weights(self, coeffs, power: float) -> np.ndarray:
        if power == self.power:
            return self.weights.copy()
        if self.power <= 0:
            raise ValueError("the evaluation's power must be > 0 to re-weight")
        w = self.weights ** (power / self.power)
        return w / w.sum()

    def reconstruct(self, coeffs) -> np.ndarray:
        return self.shape


class CandidateRenderer:
    """Draws a candidate rule for a frame the evaluation gives its baselines.

    What ``Synthesizer(blend=rule)`` draws (``tests/test_synth.py`` checks the loop
    against the Renderer fed by :func:`lipgl.model.blend.blend_weights`): the same
    ``blend_weights`` on the frame's model (:class:`_FrameModel`), then a Renderer
    whose mouth points are the rule's (one per base set, made in the evaluation's
    thread) or, without a mouth region, the evaluation's own renderer.
    """

    def __init__(self, rule, power: float) -> None:
        self.rule = rule
        self.power = power
        self.cache = {}

    def __call__(self, inputs):
        from lipgl.gl.renderer import Renderer
        from lipgl.model.blend import blend_weights

        bases = inputs.baseset
        if id(bases) not in self.cache:
            own = Renderer(bases, mouth=self.rule.mouth) if self.rule.mouth else None
            for old in self.cache.values():
                if old is not None:  # one base set at a time: free the last one's renderer
                    old.close()
            self.cache = {id(bases): own}
        own = self.cache[id(bases)]
        # without a mouth region, the evaluation's own renderer (it lives for one drive)
        renderer = inputs.renderer if own is None else own
        model = _FrameModel(bases, inputs.shape, inputs.weights, self.power)
        weights, mouth = blend_weights(self.rule, model, None, self.power, shape=inputs.shape)
        if mouth is None:
            return renderer.render(inputs.shape, weights)
        return renderer.render(inputs.shape, weights, mouth)


def register(names: list[str], power: float) -> None:
    """Register every candidate as a baseline named after it."""
    from lipgl.eval.baselines import register_baseline

    for name in names:
        register_baseline(name, CandidateRenderer(parse_rule(name), power), replace=True)


class Oracle:
    """The bounds of ``--oracle``: texture weights chosen by looking at the real frame.

    :func:`lipgl.eval.run.evaluate` gives a baseline only what lipgl gets (no real
    frame), so the oracle wraps the module's ``warp_image``, which maps each real
    frame onto the bases just before the baselines run, and keeps the last one.
    The box is the evaluation's: the real frame's re-detected lip points, padded 25 %.
    """

    def __init__(self) -> None:
        import lipgl.eval.run as eval_run

        self.real = None
        self.picks = []  # per evaluated frame: (best single base, lipgl's heaviest base)
        self.drive = None  # set by run() before each drive
        self.table = {}  # drive -> [(fitted lip points (20, 2), best weights (m,))], for Learned
        warp = eval_run.warp_image

        def keep(frame, sim, size):
            self.real = warp(frame, sim, size)
            return self.real

        eval_run.warp_image = keep

    def _fit(self, inputs):
        from scipy.optimize import nnls

        from lipgl.eval import metrics
        from lipgl.realface import landmarks as lm

        real = self.real
        found = lm.detect_landmarks(real)
        points = inputs.shape if found is None else found
        size = (real.shape[1], real.shape[0])
        x0, y0, x1, y1 = metrics.points_box(points[list(lm.MOUTH)], size, pad=0.25)
        m = inputs.baseset.m
        alone = [inputs.renderer.render(inputs.shape, np.eye(m)[j]) for j in range(m)]
        a = np.stack([im[y0:y1, x0:x1].ravel() for im in alone], axis=1).astype(np.float64)
        b = real[y0:y1, x0:x1].ravel().astype(np.float64)
        heavy = 1e3 * 255.0 * math.sqrt(len(b))  # the row that makes the weights sum to 1
        w, _ = nnls(np.vstack([a, np.full((1, m), heavy)]), np.append(b, heavy))
        errors = ((a - b[:, None]) ** 2).mean(axis=0)
        return alone, w / w.sum(), int(np.argmin(errors))

    def blend(self, inputs):
        from lipgl.realface import landmarks as lm

        alone, w, _ = self._fit(inputs)
        self.table.setdefault(self.drive, []).append((inputs.shape[list(lm.MOUTH)].copy(), w))
        mixed = sum(wj * im.astype(np.float64) for wj, im in zip(w, alone, strict=True))
        return np.clip(np.rint(mixed), 0, 255).astype(np.uint8)

    def single(self, inputs):
        alone, _, j = self._fit(inputs)
        self.picks.append((j, int(np.argmax(inputs.weights))))
        return alone[j]

    def agreement(self, frames, base_frames) -> dict:
        """How often the best single base is lipgl's nearest in shape, and nearest in time.

        ``frames`` are the evaluated frames in order (``EvalResult.frames``), one per
        pick; ``base_frames`` the frames the bases were cut from (within-clip drives).
        """
        picks, self.picks = self.picks, []
        best = np.array([b for b, _ in picks])
        shape = np.mean(best == np.array([n for _, n in picks]))
        if not base_frames:
            return {"shape": float(shape), "time": math.nan}
        near = [int(np.argmin([abs(t - f) for f in base_frames])) for t in frames]
        return {"shape": float(shape), "time": float(np.mean(best == np.array(near)))}

    def register(self) -> list[str]:
        from lipgl.eval.baselines import register_baseline

        register_baseline("oracle", self.blend, replace=True)
        register_baseline("oracle_single", self.single, replace=True)
        return ["oracle", "oracle_single"]


class Learned:
    """``--learned``: texture weights predicted from the lip shape, learned on another clip.

    The oracle's weights of one drive (``Oracle.table``: per frame the fitted lip
    points and the weights that best fit the real frame) are the training table of
    the *other* drive of the same base set: the within-clip drive learns from the
    cross-clip drive's frames and the reverse, so no scored frame is ever learned
    from. A frame's weights are the Gaussian-kernel mean of the table's weights over
    the RMS distance of the lip points; the bandwidth is chosen by leave-one-out on
    the table. Texture weights are all a rule of this one-pass design can choose,
    so this says how far a rule learned from real frames of the person gets.
    """

    BANDWIDTHS = (0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0)  # px, RMS over the lip points

    def __init__(self, tables: dict, partner: dict) -> None:
        self.models = {}
        for drive, other in partner.items():
            shapes, weights = (np.stack(c) for c in zip(*tables[other], strict=True))
            self.models[drive] = (shapes, weights, self._bandwidth(shapes, weights))
        self.drive = None

    @staticmethod
    def _distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.sqrt(((a[:, None] - b[None]) ** 2).sum(-1).mean(-1))

    def _bandwidth(self, shapes: np.ndarray, weights: np.ndarray) -> float:
        d = self._distances(shapes, shapes)
        errors = []
        for h in self.BANDWIDTHS:
            k = np.exp(-0.5 * (d / h) ** 2)
            np.fill_diagonal(k, 0.0)
            pred = k @ weights / np.maximum(k.sum(axis=1, keepdims=True), 1e-12)
            errors.append(((pred - weights) ** 2).sum(axis=1).mean())
        return self.BANDWIDTHS[int(np.argmin(errors))]

    def __call__(self, inputs):
        from lipgl.realface import landmarks as lm

        shapes, weights, h = self.models[self.drive]
        d = self._distances(inputs.shape[list(lm.MOUTH)][None], shapes)[0]
        k = np.exp(-0.5 * (d / h) ** 2)
        # a shape far from every training frame keeps lipgl's own weights
        w = inputs.weights if k.sum() < 1e-12 else k @ weights / k.sum()
        return inputs.renderer.render(inputs.shape, w / w.sum())


class Morph:
    """``--morph``: lipgl's weights, the bases first brought into line by optical flow.

    A bound on what a flow-aligned blend (MikeTalk's morphing, Ezzat's multidimensional
    morphable model) adds to the mesh warp: on every frame, the bases drawn alone on
    the frame's shape are aligned by dense optical flow (OpenCV's Farneback, from the
    tracking extra) to the heaviest one, and each is moved by its flow less the
    weighted mean flow, so that the blend's features sit at the weighted mean place
    (no ghosting) before they are blended with lipgl's weights. Flow per frame on
    the CPU is not this design's one GL pass: it measures what the idea could give.
    The region is the fitted mouth's box, padded 60 %, which holds the scored box.
    """

    def __call__(self, inputs):
        import cv2

        from lipgl.eval import metrics
        from lipgl.realface import landmarks as lm

        m = inputs.baseset.m
        w = np.asarray(inputs.weights, dtype=np.float64)
        w = w / w.sum()
        alone = [inputs.renderer.render(inputs.shape, np.eye(m)[j]) for j in range(m)]
        out = sum(wj * im.astype(np.float64) for wj, im in zip(w, alone, strict=True))
        size = (out.shape[1], out.shape[0])
        x0, y0, x1, y1 = metrics.points_box(inputs.shape[list(lm.MOUTH)], size, pad=0.6)
        boxes = [im[y0:y1, x0:x1] for im in alone]
        ref = int(np.argmax(w))
        grey = [cv2.cvtColor(np.ascontiguousarray(b), cv2.COLOR_RGB2GRAY) for b in boxes]
        flows = [
            np.zeros(grey[ref].shape + (2,), np.float32)
            if j == ref
            else cv2.calcOpticalFlowFarneback(grey[ref], grey[j], None, 0.5, 3, 9, 3, 5, 1.1, 0)
            for j in range(m)
        ]
        mean = sum(wj * f for wj, f in zip(w, flows, strict=True))
        gy, gx = np.mgrid[0 : y1 - y0, 0 : x1 - x0].astype(np.float32)
        box = np.zeros(boxes[0].shape, np.float64)
        for wj, b, f in zip(w, boxes, flows, strict=True):
            d = (f - mean).astype(np.float32)
            moved = cv2.remap(
                b.astype(np.float32),
                gx + d[..., 0],
                gy + d[..., 1],
                cv2.INTER_LINEAR,
                borderMode=cv2.BORDER_REPLICATE,
            )
            box += wj * moved
        out[y0:y1, x0:x1] = box
        return np.clip(np.rint(out), 0, 255).astype(np.uint8)


def drives(data: Path, only: list[str] | None) -> list[tuple[str, str, str]]:
    """(name, base clip, driving clip) of the 8 drives, in order."""
    out = []
    for base, other in CLIPS.items():
        stem = Path(base).stem
        out.append((f"{stem} within", base, base))
        out.append((f"{stem} cross", base, other))
    if only:
        out = [d for d in out if any(o in d[0] for o in only)]
    return out


def run(
    data: Path,
    names: list[str],
    m: int,
    max_frames,
    only,
    power: float,
    bounds=(),
    oracle=None,
    learned=None,
) -> dict:
    from lipgl.eval.run import evaluate
    from lipgl.realface.bases import select_bases
    from lipgl.settings import Settings

    register(names, power)
    names = [*names, *bounds]
    selections = {}
    results = {}
    for drive, base_clip, clip in drives(data, only):
        if base_clip not in selections:
            selections[base_clip] = select_bases(data / base_clip, m=m)
        sel = selections[base_clip]
        exclude = sel.frames.tolist() if clip == base_clip else []
        for bound in (oracle, learned):
            if bound is not None:
                bound.drive = drive
        started = time.time()
        res = evaluate(
            sel.baseset,
            data / clip,
            exclude_frames=exclude,
            settings=Settings(method="joint", power=power, align=True),
            max_frames=max_frames,
            sheet_frames=0,
        )
        results[drive] = {
            "base_frames": sel.frames.tolist(),
            "frames": len(res.frames),
            "scores": res.scores,
            "per_frame": res.per_frame,
        }
        if oracle is not None:
            results[drive]["best_single_is_nearest"] = oracle.agreement(res.frames, exclude)
        print(
            f"== {drive}: bases {sel.frames.tolist()} of {base_clip}, {len(res.frames)} frames, "
            f"{time.time() - started:.0f} s"
        )
        print(table({drive: results[drive]}, ["lipgl", *BASELINES, *names]))
        if oracle is not None:
            agree = results[drive]["best_single_is_nearest"]
            in_time = "-" if math.isnan(agree["time"]) else f"{agree['time']:.0%}"
            print(
                f"best single base = lipgl's nearest in shape on {agree['shape']:.0%} of the "
                f"frames, the base nearest in time on {in_time}"
            )
        sys.stdout.flush()
    return results


def _mean(values) -> float:
    arr = np.asarray([v for v in values if v is not None and not math.isnan(v)], dtype=float)
    return float(arr.mean()) if arr.size else math.nan


def margin(results: dict, name: str) -> float:
    """Mean mouth-PSNR margin of ``name`` over nearest_warped over the drives, dB."""
    return _mean(
        r["scores"][name]["psnr_mouth"] - r["scores"]["nearest_warped"]["psnr_mouth"]
        for r in results.values()
    )


def table(results: dict, methods: list[str]) -> str:
    """Means over the drives given, one row per method, plus the margin over nearest_warped,
    on how many drives the method beats all three baselines on PSNR, mouth px and GMSD, and
    on how many its sharpness ratio is within 15 % of 1."""
    head = ["method", *[t for _, t, _ in SCORES], "dPSNR vs nw", "beats all (P/px/G)", "sharp ok"]
    rows = [head]
    for name in methods:
        cells = [name]
        for key, _, fmt in SCORES:
            cells.append(fmt.format(_mean(r["scores"][name][key] for r in results.values())))
        cells.append(f"{margin(results, name):+.2f}")
        wins = [0, 0, 0]
        for r in results.values():
            s = r["scores"]
            others = [b for b in BASELINES if b != name]
            wins[0] += all(s[name]["psnr_mouth"] > s[b]["psnr_mouth"] for b in others)
            wins[1] += all(s[name]["mouth_px"] < s[b]["mouth_px"] for b in others)
            wins[2] += all(s[name]["gmsd_mouth"] < s[b]["gmsd_mouth"] for b in others)
        cells.append("/".join(f"{w}" for w in wins) + f" of {len(results)}")
        sharp = [abs(r["scores"][name]["sharp_mouth"] - 1.0) <= 0.15 for r in results.values()]
        cells.append(f"{sum(sharp)} of {len(results)}")
        rows.append(cells)
    widths = [max(len(r[i]) for r in rows) for i in range(len(head))]
    lines = [
        "  ".join(
            c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths, strict=True))
        )
        for r in rows
    ]
    lines.insert(1, "-" * len(lines[0]))
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, default=default_data())
    parser.add_argument("--cache", type=Path, default=Path(tempfile.gettempdir()) / "lipgl-mouth")
    parser.add_argument("--m", type=int, default=6)
    parser.add_argument("--power", type=float, default=3.0)
    parser.add_argument("--max-frames", type=int, default=None)
    parser.add_argument("--only", nargs="*", default=None, help="drives whose name contains ...")
    parser.add_argument("--json", type=Path, default=None, help="write the scores here")
    parser.add_argument(
        "--oracle", action="store_true", help="add the bounds that see the real frame"
    )
    parser.add_argument(
        "--learned",
        action="store_true",
        help="add weights learned from the other drive's oracle weights (implies --oracle)",
    )
    parser.add_argument(
        "--morph", action="store_true", help="add the flow-aligned blend bound (OpenCV)"
    )
    parser.add_argument(
        "--page",
        type=Path,
        default=None,
        help="write the tables as a markdown page here (docs/mouth.md)",
    )
    parser.add_argument(
        "--show",
        type=Path,
        nargs="+",
        default=None,
        help="print the tables of earlier --json files (merged by drive) and exit",
    )
    parser.add_argument(
        "candidates",
        nargs="*",
        help="blend rules to score (key=value,...; see parse_rule), or 'none'",
        default=[
            "power=6",
            "top=2",
            "mouth=inner,mouth_power=12",
            "mouth=inner,mouth_top=1",
            "mouth=lips,mouth_top=2",
            "mouth=inner,mouth_points=lips,mouth_power=6",
        ],
    )
    args = parser.parse_args(argv)
    if args.candidates == ["none"]:
        args.candidates = []
    if args.show:
        show(args.show)
        return 0
    if not (args.data / "grid").is_dir():
        print(f"no data folder at {args.data}: nothing to measure (set --data or LIPGL_DATA)")
        return 0
    cache_tracks(args.cache)
    started = time.time()
    oracle = Oracle() if args.oracle or args.learned else None
    bounds = oracle.register() if oracle else []
    if args.morph:
        from lipgl.eval.baselines import register_baseline

        register_baseline("morph", Morph(), replace=True)
        bounds.append("morph")
    results = run(
        args.data, args.candidates, args.m, args.max_frames, args.only, args.power, bounds, oracle
    )
    if args.learned:
        results = learn(args, results, oracle)
        bounds.append("learned")
    print(f"== means over {len(results)} drives ({time.time() - started:.0f} s)")
    methods = ["lipgl", *BASELINES, *args.candidates, *bounds]
    print(table(results, methods))
    if args.page is not None:
        atomic_write_text(args.page, page(results, methods, argv, args.max_frames))
        print(f"wrote {args.page}")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(args.json, json.dumps(_plain(results), indent=1) + "\n")
    return 0


PAGE = """# How far texture weights can go: experiment A's mouth, against its bounds

Written by `.venv/bin/python experiments/mouth.py {command}` (issue #11, part 3).

lipgl draws each frame in one GL pass as a blend of the m base photos with uniform
texture weights, so the weights are all a rule can choose. These are {scope} of
the 8 experiment-A drives of `docs/results.md` (bases of one clip, driven by the same clip
with the base frames left out, or by the person's other clip), each scored by one
`lipgl.eval.run.evaluate` call in which every row below is a baseline drawn on the
same fitted shape and re-detected the same way.

- `lipgl`: the paper's rule (weights inverse to the distance in PC space), power 3.
- `nearest`, `nearest_warped`, `dissolve`: the three baselines of `lipgl eval`.
- `oracle`: sees the real frame: the weights (non-negative, summing to 1) that best
  fit its mouth box. `oracle_single`: the single base that fits it best. No method
  can see the frame it is scored on: these bound what any weight rule could reach.
- `learned`: weights predicted from the lip shape by kernel regression on the
  oracle weights of the *other* drive of the same base set (real frames of the same
  person, never the scored ones).
- `morph`: lipgl's weights, the bases aligned by dense optical flow on every frame
  before they are blended (MikeTalk's morphing; per-frame CPU flow, not one GL pass).

Columns: mouth PSNR (dB), re-detected mouth landmark error (px), GMSD on the mouth
box (lower is better), sharpness against the real frame (1 = as sharp), darkness
error inside the real inner lip contour, the margin over `nearest_warped`, on how
many drives the row beats the three baselines on PSNR / landmark error / GMSD, and
on how many its sharpness is within 15 % of the real frame's.

## Means over the drives

```
{means}
```

{verdict}

## Per drive

{drives}
"""


def page(results: dict, methods: list[str], argv, max_frames=None) -> str:
    """docs/mouth.md: the run's tables, with the command that made them.

    A run of fewer drives or frames says so where the page names the drives, so that
    its verdict line is not taken for the whole experiment's.
    """
    scope = "all" if len(results) == len(CLIPS) * 2 else f"{len(results)}"
    if max_frames is not None:
        scope += f" (only the first {max_frames} frames of each clip: a quick run)"
    args = sys.argv[1:] if argv is None else list(argv)
    drives = "\n\n".join(
        f"### {drive}\n\n```\n{table({drive: r}, methods)}\n```" for drive, r in results.items()
    )
    margins = {name: margin(results, name) for name in methods}
    reach = [name for name in methods if margins[name] >= 1.5]
    verdict = (
        f"Rows whose mean margin over `nearest_warped` reaches #11's 1.5 dB: "
        f"{', '.join(f'`{n}` ({margins[n]:+.2f} dB)' for n in reach) or 'none'}; "
        f"lipgl's is {margins['lipgl']:+.2f} dB."
    )
    return PAGE.format(
        command=" ".join(args),
        scope=scope,
        means=table(results, methods),
        verdict=verdict,
        drives=drives,
    )


def learn(args, results: dict, oracle: Oracle) -> dict:
    """The second pass of ``--learned``: every drive again, with weights learned from
    its partner drive's oracle table; the scores are merged into ``results``."""
    from lipgl.eval.baselines import BASELINES as registry
    from lipgl.eval.baselines import register_baseline

    partner = {}
    for drive in results:
        stem, kind = drive.rsplit(" ", 1)
        other = f"{stem} {'cross' if kind == 'within' else 'within'}"
        if other in oracle.table:
            partner[drive] = other
        else:
            print(f"{drive}: its partner drive {other!r} was not run, so nothing to learn from")
    learned = Learned(oracle.table, partner)
    register_baseline("learned", learned, replace=True)
    for name in list(registry):  # the candidates and bounds were scored by the first pass
        if name not in (*BASELINES, "learned"):
            registry.pop(name)
    print("== learned weights: every drive again, learned from its partner drive")
    again = run(
        args.data,
        [],
        args.m,
        args.max_frames,
        sorted(partner),
        args.power,
        ["learned"],
        learned=learned,
    )
    for drive, r in again.items():
        results[drive]["scores"]["learned"] = r["scores"]["learned"]
    return results


def show(files: list[Path]) -> None:
    """Print per-drive and mean tables of earlier runs, their methods merged by drive."""
    results = {}
    for file in files:
        for drive, r in json.loads(file.read_text(encoding="utf-8")).items():
            merged = results.setdefault(drive, {"scores": {}})
            merged["scores"].update(r["scores"])
    for r in results.values():
        for s in r["scores"].values():  # JSON null is NaN
            for key, value in s.items():
                s[key] = math.nan if value is None else value
    methods = list(dict.fromkeys(m for r in results.values() for m in r["scores"]))
    for drive, r in results.items():
        print(f"== {drive}")
        print(table({drive: r}, methods))
    print(f"== means over {len(results)} drives")
    print(table(results, methods))


def _plain(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return _plain(value.item())
    return value


if __name__ == "__main__":
    sys.exit(main())
