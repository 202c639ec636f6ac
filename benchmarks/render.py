"""Frame rendering speed: lipgl against CPU warping and against two floors.

Run from the repository root (after ``pip install '.[bench]'``)::

    python benchmarks/render.py                  # full run: benchmarks/results/render.json
    python benchmarks/render.py --quick --json /tmp/r.json   # a smoke test, seconds

For each image size (256x256, 512x512, 1024x1024, 1920x1080) and m = 6 bases of a
deterministic synthetic face (``benchmarks/synthetic.py``), one process times one
frame of each method in turn, frame after frame (so load from other processes hits
all methods alike), and reports the median per-frame time after a warm-up:

``lipgl``
    ``lipgl.gl.renderer.Renderer.render(points, weights)``: the one-draw-call GL warp and
    blend plus the read-back into a new ``(H, W, 3)`` uint8 array. The shape changes
    every frame (it moves between the bases).
``floor_quad``
    The GL floor: the same fragment shader file (``shaders/blend.frag``, same ``M``,
    same ``u_weights`` uniform, same RGBA8 texture array, same read-back into a new
    uint8 array) drawn on a full-screen quad in its own moderngl context, with no mesh:
    texture coordinates are the position. Nothing that samples the m layers can cost less.
``floor_numpy`` / ``floor_cv2``
    The CPU floor: the weighted sum of the m images without any warp (float32
    ``weights @ images`` with numpy, or a ``cv2.scaleAdd`` chain), rounded to uint8.
``opencv_triangles``
    What the face-morphing scripts do (learnopencv's FaceMorph): for every triangle of
    the same mesh (border anchors included) and every base, ``cv2.boundingRect``,
    ``cv2.getAffineTransform`` + ``cv2.warpAffine`` on the bounding box, then the
    weighted patch is pasted through a ``cv2.fillConvexPoly`` mask.
``opencv_triangles_tuned``
    The same with the weighted sum of the patches accumulated in place by
    ``cv2.scaleAdd`` instead of FaceMorph's numpy expressions: faster than what the
    scripts do, shown beside it (the issue's target is against the scripts' way).
``skimage_piecewise``
    ``skimage.transform.PiecewiseAffineTransform`` estimated per base on the same
    vertices + ``skimage.transform.warp`` (bilinear) per base, then the weighted sum.
    It is slow, so it gets fewer frames (``frames`` in its row says how many).

All methods get the same shapes and the same texture weights (inverse distance to
each base, all > 0, so no method can skip a layer) and produce uint8 RGB frames; the
``agreement`` entries check that the CPU warps draw the same picture as lipgl and that
the GL floor computes the same sum as the numpy floor.
"""

from __future__ import annotations

import argparse
import gc
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import (  # noqa: E402
    RESULTS,
    command_line,
    loadavg,
    machine_info,
    now_iso,
    summary,
    table,
    write_json_atomic,
)
from synthetic import inverse_distance_weights, shape_sequence, synthetic_baseset  # noqa: E402

HERE = Path(__file__).resolve().parent
SIZES = ((256, 256), (512, 512), (1024, 1024), (1920, 1080))
#: Frames for the slow scikit-image method, per size (the others get --frames).
SKIMAGE_FRAMES = {256 * 256: 10, 512 * 512: 5, 1024 * 1024: 3, 1920 * 1080: 3}
#: The size the issue's targets are stated at, and the targets.
TARGET_SIZE = (512, 512)
TARGET_FLOOR_RATIO = 1.3  # lipgl / floor_quad at most
TARGET_OPENCV_SPEEDUP = 8.0  # opencv_triangles / lipgl at least

FAST_METHODS = (
    "lipgl",
    "floor_quad",
    "floor_numpy",
    "floor_cv2",
    "opencv_triangles",
    "opencv_triangles_tuned",
)
ALL_METHODS = (*FAST_METHODS, "skimage_piecewise")
#: How the fast methods are grouped into blocks (see bench_size).
BLOCKS = (
    ("lipgl", "floor_quad"),
    ("floor_numpy",),
    ("floor_cv2",),
    ("opencv_triangles",),
    ("opencv_triangles_tuned",),
)


# --------------------------------------------------------------------------- the case


class Case:
    """One image size: base set, mesh, and the per-frame shapes and weights.

    Attributes
    ----------
    baseset : lipgl.model.baseset.BaseSet
    mesh : lipgl.model.mesh.Mesh
    shapes : (F, n, 2) float64
        Target points of frame i, a different shape every frame.
    weights : (F, m) float64
        Texture weights of frame i, all > 0, summing to 1.
    """

    def __init__(self, size: tuple[int, int], frames: int, m: int = 6) -> None:
        from lipgl.model.mesh import build_mesh

        self.size = size
        self.baseset = synthetic_baseset(size, m=m)
        self.mesh = build_mesh(self.baseset.points, size)
        base_points = np.asarray(self.baseset.points)
        self.shapes = shape_sequence(base_points, frames)
        self.weights = np.stack([inverse_distance_weights(s, base_points) for s in self.shapes])


# --------------------------------------------------------------------------- methods


class LipglMethod:
    """lipgl's Renderer: render + read-back."""

    def __init__(self, case: Case, backend: str | None) -> None:
        from lipgl.gl.renderer import Renderer

        self.case = case
        # The Renderer builds the same mesh as case.mesh (build_mesh is deterministic);
        # letting it do so is the user's path, where it knows the frame is tiled.
        self.renderer = Renderer(case.baseset, backend=backend)
        if not np.array_equal(self.renderer.mesh.triangles, case.mesh.triangles):
            raise RuntimeError("lipgl built another mesh than the CPU methods use")

    def frame(self, i: int) -> np.ndarray:
        return self.renderer.render(self.case.shapes[i], self.case.weights[i])

    def close(self) -> None:
        self.renderer.close()


def _lipgl_readback(fbo, size: tuple[int, int]):
    """lipgl's own read-back object for ``fbo``, or None where lipgl uses read_into."""
    try:
        from lipgl.gl.readback import GilFreeReadback
    except ImportError:  # an older lipgl: it reads back with moderngl's read_into
        return None
    return GilFreeReadback.create(fbo, size)


class QuadFloor:
    """The same fragment shader on a full-screen quad, in its own context (no mesh)."""

    def __init__(self, case: Case, backend: str | None) -> None:
        from lipgl.gl.context import create_context
        from lipgl.gl.shaders import FRAGMENT_SHADER, load_shader, with_defines

        self.case = case
        images = np.asarray(case.baseset.images)
        m, h, w = images.shape[:3]
        self.size = (w, h)
        self.ctx = create_context(backend)
        with self.ctx:
            ctx = self.ctx
            defines = {"M": m}
            vert = with_defines((HERE / "fullscreen.vert").read_text(encoding="utf-8"), defines)
            frag = with_defines(load_shader(FRAGMENT_SHADER), defines)
            self.program = ctx.program(vertex_shader=vert, fragment_shader=frag)
            # The texture array exactly as lipgl makes it: RGBA8, linear, clamp to edge.
            rgba = np.empty((m, h, w, 4), dtype=np.uint8)
            rgba[..., :3] = images
            rgba[..., 3] = 255
            self.texture = ctx.texture_array((w, h, m), 4, data=rgba.tobytes())
            self.texture.filter = (ctx.LINEAR, ctx.LINEAR)
            self.texture.repeat_x = False
            self.texture.repeat_y = False
            quad = np.array([[0, 0], [1, 0], [0, 1], [1, 1]], dtype=np.float32)
            self.vbo = ctx.buffer(quad.tobytes())
            self.vao = ctx.vertex_array(self.program, [(self.vbo, "2f", "a_pos")])
            self.program["u_bases"].value = 0
            self.weights_uniform = self.program["u_weights"]
            self.renderbuffer = ctx.renderbuffer((w, h), components=4)
            self.fbo = ctx.framebuffer(color_attachments=[self.renderbuffer])
            # The read-back lipgl's Renderer uses (glReadPixels without the GIL where
            # it passes its self-test, else moderngl's read_into), so it is the same.
            self.readback = _lipgl_readback(self.fbo, (w, h))

    def frame(self, i: int) -> np.ndarray:
        w, h = self.size
        out = np.empty((h, w, 3), dtype=np.uint8)
        with self.ctx:
            self.weights_uniform.write(self.case.weights[i].astype(np.float32))
            self.texture.use(location=0)
            self.fbo.use()
            self.vao.render(self.ctx.TRIANGLE_STRIP)
            if self.readback is not None:
                self.readback(out)
            else:
                self.fbo.read_into(out, components=3, alignment=1)
        return out

    def close(self) -> None:
        with self.ctx:
            for obj in (
                self.fbo,
                self.renderbuffer,
                self.vao,
                self.vbo,
                self.texture,
                self.program,
            ):
                obj.release()
        self.ctx.release()


class NumpyFloor:
    """Weighted sum of the unwarped images: float32 ``weights @ images``."""

    def __init__(self, case: Case) -> None:
        images = np.asarray(case.baseset.images)
        self.shape = images.shape[1:]
        self.flat = images.reshape(images.shape[0], -1).astype(np.float32)
        self.case = case

    def frame(self, i: int) -> np.ndarray:
        acc = self.case.weights[i].astype(np.float32) @ self.flat
        acc += 0.5  # round half up when truncating to uint8 (values stay in [0, 255.5))
        return acc.astype(np.uint8).reshape(self.shape)


class Cv2Floor:
    """Weighted sum of the unwarped images with OpenCV: a cv2.scaleAdd chain."""

    def __init__(self, case: Case) -> None:
        import cv2

        self.cv2 = cv2
        self.images = [img.astype(np.float32) for img in np.asarray(case.baseset.images)]
        self.case = case

    def frame(self, i: int) -> np.ndarray:
        cv2, w = self.cv2, self.case.weights[i]
        acc = cv2.multiply(self.images[0], float(w[0]))
        for j in range(1, len(self.images)):
            cv2.scaleAdd(self.images[j], float(w[j]), acc, dst=acc)
        return cv2.convertScaleAbs(acc)  # rounds and saturates to uint8


class OpenCVTriangles:
    """Per-triangle affine warp and blend, the face-morphing scripts' way.

    Follows learnopencv's FaceMorph ``morphTriangle``, generalised from 2 to m images:
    per triangle, warp each base's bounding-box patch with ``cv2.warpAffine``, sum
    the patches with the weights, and paste the result through a
    ``cv2.fillConvexPoly`` mask. Images are float32 as in FaceMorph (converted once,
    outside the timing). Coordinates are shifted by -0.5: OpenCV puts pixel centres
    on integers, lipgl at +0.5.

    Parameters
    ----------
    case : Case
    tuned : bool
        False: the weighted sum of the warped patches with numpy expressions, as
        FaceMorph writes ``(1 - alpha) * warpImage1 + alpha * warpImage2``. True: the
        same sum accumulated in place with ``cv2.scaleAdd`` (no temporaries), a faster
        variant than the scripts, reported beside it so the comparison is not only
        against the slower way.
    """

    def __init__(self, case: Case, tuned: bool = False) -> None:
        import cv2

        self.cv2 = cv2
        self.case = case
        self.tuned = tuned
        self.images = [img.astype(np.float32) for img in np.asarray(case.baseset.images)]
        self.triangles = np.asarray(case.mesh.triangles)
        self.src = [
            np.asarray(case.mesh.vertices(p), dtype=np.float32) - 0.5
            for p in np.asarray(case.baseset.points)
        ]
        self.width, self.height = case.size

    def _rect(self, tri: np.ndarray) -> tuple[int, int, int, int]:
        x, y, w, h = self.cv2.boundingRect(tri)
        # Border triangles reach past the last pixel centre; keep the box in the image.
        x0, y0 = max(x, 0), max(y, 0)
        x1, y1 = min(x + w, self.width), min(y + h, self.height)
        return x0, y0, x1 - x0, y1 - y0

    def frame(self, i: int) -> np.ndarray:
        cv2 = self.cv2
        dst_all = np.asarray(self.case.mesh.vertices(self.case.shapes[i]), np.float32) - 0.5
        weights = self.case.weights[i]
        out = np.zeros((self.height, self.width, 3), dtype=np.float32)
        for tri in self.triangles:
            dst = dst_all[tri]
            x, y, w, h = self._rect(dst)
            if w <= 0 or h <= 0:
                continue
            dst_rect = dst - np.array([x, y], dtype=np.float32)
            mask = np.zeros((h, w, 3), dtype=np.float32)
            cv2.fillConvexPoly(mask, np.int32(dst_rect), (1.0, 1.0, 1.0), 16, 0)
            patch = np.zeros((h, w, 3), dtype=np.float32)
            tuned = self.tuned
            for j, img in enumerate(self.images):
                src = self.src[j][tri]
                sx, sy, sw, sh = self._rect(src)
                crop = img[sy : sy + sh, sx : sx + sw]
                src_rect = src - np.array([sx, sy], dtype=np.float32)
                warp = cv2.getAffineTransform(src_rect, dst_rect)
                warped = cv2.warpAffine(
                    crop,
                    warp,
                    (w, h),
                    None,
                    flags=cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_REFLECT_101,
                )
                if tuned:
                    cv2.scaleAdd(warped, float(weights[j]), patch, dst=patch)
                else:
                    patch = patch + weights[j] * warped
            region = out[y : y + h, x : x + w]
            region[:] = region * (1.0 - mask) + patch * mask
        return cv2.convertScaleAbs(out)


class SkimagePiecewise:
    """scikit-image PiecewiseAffineTransform + warp per base, then the weighted sum."""

    def __init__(self, case: Case) -> None:
        from skimage.transform import PiecewiseAffineTransform, warp

        self.Transform = PiecewiseAffineTransform
        self.warp = warp
        self.case = case
        # Float images in [0, 255] once, outside the timing (warp works in float).
        self.images = [img.astype(np.float64) for img in np.asarray(case.baseset.images)]
        self.src = [
            np.asarray(case.mesh.vertices(p), dtype=np.float64) - 0.5
            for p in np.asarray(case.baseset.points)
        ]
        self.width, self.height = case.size

    def _transform(self, dst: np.ndarray, src: np.ndarray):
        # warp() needs the map from output coordinates to input coordinates.
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)
            if hasattr(self.Transform, "from_estimate"):  # scikit-image >= 0.26
                return self.Transform.from_estimate(dst, src)
            tform = self.Transform()
            tform.estimate(dst, src)
            return tform

    def frame(self, i: int) -> np.ndarray:
        dst = np.asarray(self.case.mesh.vertices(self.case.shapes[i]), np.float64) - 0.5
        weights = self.case.weights[i]
        acc = np.zeros((self.height, self.width, 3), dtype=np.float64)
        for j, img in enumerate(self.images):
            tform = self._transform(dst, self.src[j])
            warped = self.warp(
                img,
                tform,
                output_shape=(self.height, self.width),
                order=1,
                mode="edge",
                preserve_range=True,
            )
            acc += weights[j] * warped
        return np.clip(np.rint(acc), 0, 255).astype(np.uint8)


# --------------------------------------------------------------------------- running


def mean_abs(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a.astype(np.int16) - b.astype(np.int16)).mean())


def max_abs(a: np.ndarray, b: np.ndarray) -> int:
    return int(np.abs(a.astype(np.int16) - b.astype(np.int16)).max())


def bench_size(
    size: tuple[int, int],
    frames: int,
    warmup: int,
    rounds: int,
    skimage_frames: int,
    backend: str | None,
    log=print,
) -> tuple[dict, dict]:
    """Time every method at one size; return its JSON entry and the GL context's info.

    The fast methods run in ``rounds`` blocks each, in turn (lipgl + floor_quad,
    floor_numpy, ..., then lipgl + floor_quad again), so a burst of load from other
    processes is spread over all of them. Within a block one library runs alone:
    thread pools (OpenCV's, OpenBLAS's) that keep spinning after a call cannot then
    slow down another method's frames, except the first one of each block, which is
    run untimed. lipgl and its GL floor share a block and alternate frame by frame,
    so their ratio, the one that needs the most precision, sees the same load.
    """
    rounds = max(1, min(rounds, frames))
    per_round = -(-frames // rounds)
    total = warmup + rounds * (per_round + 1) + skimage_frames + 1
    case = Case(size, total)
    methods = {
        "lipgl": LipglMethod(case, backend),
        "floor_quad": QuadFloor(case, backend),
        "floor_numpy": NumpyFloor(case),
        "floor_cv2": Cv2Floor(case),
        "opencv_triangles": OpenCVTriangles(case),
        "opencv_triangles_tuned": OpenCVTriangles(case, tuned=True),
    }
    gl_info = dict(methods["lipgl"].renderer.ctx.info)
    times: dict[str, list[float]] = {name: [] for name in FAST_METHODS}
    outputs: dict[str, np.ndarray] = {}
    # Every method walks through the same frame indices, so frame `warmup` (the first
    # timed one) has the same shape and weights everywhere: its outputs are compared.
    next_index = dict.fromkeys(FAST_METHODS, 0)
    try:
        for r in range(rounds):
            for group in BLOCKS:
                untimed = warmup if r == 0 else 1
                for k in range(untimed + per_round):
                    for name in group:  # lipgl and floor_quad alternate frame by frame
                        i = next_index[name]
                        next_index[name] += 1
                        t0 = time.perf_counter()
                        out = methods[name].frame(i)
                        dt = time.perf_counter() - t0
                        if k >= untimed:
                            times[name].append(dt)
                        if i == warmup:
                            outputs[name] = out
        sk_times: list[float] = []
        if skimage_frames > 0:
            sk = SkimagePiecewise(case)
            # One warm-up frame, then its own (fewer) frames at the same shapes.
            for i in range(warmup - 1, warmup + skimage_frames):
                t0 = time.perf_counter()
                out = sk.frame(max(i, 0))
                dt = time.perf_counter() - t0
                if i >= warmup:
                    sk_times.append(dt)
                if i == warmup:
                    outputs["skimage_piecewise"] = out
    finally:
        for name in ("lipgl", "floor_quad"):
            methods[name].close()

    results = {name: summary(times[name]) for name in FAST_METHODS}
    if sk_times:
        results["skimage_piecewise"] = summary(sk_times)
    med = {name: r["median_ms"] for name, r in results.items()}
    ratios = {
        "lipgl_over_floor_quad": med["lipgl"] / med["floor_quad"],
        "lipgl_over_floor_cpu": med["lipgl"] / min(med["floor_numpy"], med["floor_cv2"]),
        "opencv_over_lipgl": med["opencv_triangles"] / med["lipgl"],
        "opencv_tuned_over_lipgl": med["opencv_triangles_tuned"] / med["lipgl"],
        "skimage_over_lipgl": med["skimage_piecewise"] / med["lipgl"] if sk_times else None,
    }
    ref = outputs["lipgl"]
    agreement = {
        # Mean absolute difference in grey levels of frame `warmup` (same shape, weights).
        "opencv_triangles_vs_lipgl_mean_abs": mean_abs(outputs["opencv_triangles"], ref),
        "opencv_tuned_vs_opencv_max_abs": max_abs(
            outputs["opencv_triangles_tuned"], outputs["opencv_triangles"]
        ),
        "skimage_piecewise_vs_lipgl_mean_abs": (
            mean_abs(outputs["skimage_piecewise"], ref) if sk_times else None
        ),
        # The GL floor samples texel centres, so it must equal the numpy sum within 1.
        "floor_quad_vs_floor_numpy_max_abs": max_abs(outputs["floor_quad"], outputs["floor_numpy"]),
        "floor_cv2_vs_floor_numpy_max_abs": max_abs(outputs["floor_cv2"], outputs["floor_numpy"]),
    }
    entry = {
        "size": list(size),
        "label": f"{size[0]}x{size[1]}",
        "triangles": int(len(case.mesh.triangles)),
        "methods": results,
        "ratios": ratios,
        "agreement": agreement,
    }
    log(size_table(entry))
    return entry, gl_info


def size_table(entry: dict) -> str:
    rows = []
    lipgl_ms = entry["methods"]["lipgl"]["median_ms"]
    for name in ALL_METHODS:
        r = entry["methods"].get(name)
        if r is None:
            continue
        rows.append([name, r["frames"], r["median_ms"], r["fps"], r["median_ms"] / lipgl_ms])
    head = f"\n{entry['label']} (m = 6, {entry['triangles']} triangles)\n\n"
    return head + table(["method", "frames", "median ms", "fps", "x lipgl time"], rows)


def summary_table(entries: list[dict]) -> str:
    rows = []
    for e in entries:
        r = e["ratios"]
        rows.append(
            [
                e["label"],
                e["methods"]["lipgl"]["median_ms"],
                e["methods"]["lipgl"]["fps"],
                r["lipgl_over_floor_quad"],
                r["opencv_over_lipgl"],
                r["opencv_tuned_over_lipgl"],
                r["skimage_over_lipgl"],
            ]
        )
    return table(
        [
            "size",
            "lipgl ms",
            "lipgl fps",
            "lipgl / floor_quad",
            "OpenCV / lipgl",
            "OpenCV tuned / lipgl",
            "skimage / lipgl",
        ],
        rows,
    )


def check_targets(entries: list[dict]) -> dict | None:
    label = f"{TARGET_SIZE[0]}x{TARGET_SIZE[1]}"
    for e in entries:
        if e["label"] == label:
            r = e["ratios"]
            return {
                "size": label,
                "lipgl_over_floor_quad": r["lipgl_over_floor_quad"],
                "lipgl_over_floor_quad_max": TARGET_FLOOR_RATIO,
                "opencv_over_lipgl": r["opencv_over_lipgl"],
                "opencv_over_lipgl_min": TARGET_OPENCV_SPEEDUP,
                # Not the target (the scripts do not do this), shown beside it:
                "opencv_tuned_over_lipgl": r["opencv_tuned_over_lipgl"],
                "floor_met": r["lipgl_over_floor_quad"] <= TARGET_FLOOR_RATIO,
                "opencv_met": r["opencv_over_lipgl"] >= TARGET_OPENCV_SPEEDUP,
            }
    return None


def parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must be WxH, e.g. 512x512, got {text!r}") from None
    if w < 16 or h < 16:
        raise argparse.ArgumentTypeError(f"size must be at least 16x16, got {text!r}")
    return w, h


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--sizes",
        type=parse_size,
        nargs="+",
        default=None,
        help="image sizes WxH (default: 256x256 512x512 1024x1024 1920x1080)",
    )
    parser.add_argument(
        "--frames",
        type=int,
        default=50,
        help="timed frames per method and size after the warm-up (default 50)",
    )
    parser.add_argument("--warmup", type=int, default=3, help="untimed frames first (default 3)")
    parser.add_argument(
        "--rounds",
        type=int,
        default=10,
        help="blocks the timed frames of each method are split into, run in "
        "turn with the other methods (default 10)",
    )
    parser.add_argument(
        "--skimage-frames",
        type=int,
        default=None,
        help="timed frames for scikit-image (default 10/5/3/3 by size; 0 skips)",
    )
    parser.add_argument(
        "--backend",
        default=None,
        help="moderngl backend for lipgl and the GL floor (default: LIPGL_GL_BACKEND or egl)",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="smoke test: 64x64, 2 frames, 1 warm-up, 1 scikit-image frame",
    )
    parser.add_argument(
        "--json",
        type=Path,
        default=None,
        help="output JSON (default benchmarks/results/render.json; render-quick.json with --quick)",
    )
    args = parser.parse_args(argv)

    if args.quick:
        sizes = args.sizes or [(64, 64)]
        frames, warmup, rounds, sk_default = 2, 1, 2, 1
    else:
        sizes = args.sizes or list(SIZES)
        frames, warmup, rounds, sk_default = args.frames, args.warmup, args.rounds, None
    if frames < 1 or warmup < 1:
        parser.error("--frames and --warmup must be at least 1")
    out_path = args.json or RESULTS / ("render-quick.json" if args.quick else "render.json")

    entries, gl_info = [], None
    load_at_start = loadavg()
    for size in sizes:
        sk = args.skimage_frames
        if sk is None:
            sk = (
                sk_default
                if sk_default is not None
                else SKIMAGE_FRAMES.get(
                    size[0] * size[1], 3 if size[0] * size[1] > 512 * 512 else 10
                )
            )
        gc.collect()
        entry, gl_info = bench_size(size, frames, warmup, rounds, sk, args.backend)
        entries.append(entry)

    machine = machine_info(gl_info, loadavg_at_start=load_at_start)
    targets = check_targets(entries)
    data = {
        "benchmark": "render",
        "created": now_iso(),
        "command": command_line(),
        "quick": bool(args.quick),
        "machine": machine,
        "config": {
            "m": 6,
            "n": 32,
            "warmup": warmup,
            "frames": frames,
            "rounds": rounds,
            "timing": "median of per-frame perf_counter times in one process; each fast method "
            "runs in `rounds` blocks taken in turn with the others, the first frame "
            "of a block untimed; lipgl and floor_quad share their blocks, alternating "
            "frame by frame",
            "shapes": "a different shape every frame, moving between the bases",
            "weights": "inverse distance to each base, all > 0 (no layer can be skipped)",
            "output": "(H, W, 3) uint8 RGB, a new array per frame, for every method",
        },
        "sizes": entries,
        "targets": targets,
    }
    write_json_atomic(out_path, data)
    print("\nsummary (ratios of median frame times)\n" + summary_table(entries))
    if targets:
        print(
            f"\ntargets at {targets['size']}: lipgl / floor_quad = "
            f"{targets['lipgl_over_floor_quad']:.2f} (<= {TARGET_FLOOR_RATIO}: "
            f"{'met' if targets['floor_met'] else 'NOT met'}), OpenCV / lipgl = "
            f"{targets['opencv_over_lipgl']:.1f} (>= {TARGET_OPENCV_SPEEDUP:g}: "
            f"{'met' if targets['opencv_met'] else 'NOT met'}); against the tuned OpenCV "
            f"variant {targets['opencv_tuned_over_lipgl']:.1f}"
        )
    print(
        f"\nGL: {machine.get('GL_RENDERER')} | CPU: {machine['cpu_model']} x "
        f"{machine['cpu_count']}\nwrote {out_path}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
