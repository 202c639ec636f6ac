"""ShapeModel: the paper's PCA and the joint PDM, fit, texture weights, transfer."""

from __future__ import annotations

import inspect

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from lipgl.errors import FitError, InputError, TrackError
from lipgl.model import fit as fit_module
from lipgl.model.blend import Blend
from lipgl.model.shape import ShapeModel, components_for_variance, format_variance_table
from lipgl.model.track import Track
from lipgl.testing import LIP_INDICES, N_LIPS, VOWELS, face_shapes, tiny_baseset

SHAPES = face_shapes()  # (6, 32, 2) face-like, 256 x 256 frame
METHODS = ["paper", "joint"]


def _convex(shapes: np.ndarray, seed: int) -> np.ndarray:
    weights = np.random.default_rng(seed).dirichlet(np.ones(len(shapes)))
    return np.tensordot(weights, shapes, axes=1)


# ------------------------------------------------------------- structure
@pytest.mark.parametrize("origin", ["corner", "centroid", (100.0, 30.0)])
def test_paper_method_is_pooled_uncentred_pca(origin):
    model = ShapeModel(SHAPES, method="paper", origin=origin)
    point = {"corner": (0.0, 0.0), "centroid": SHAPES.mean(axis=(0, 1))}.get(origin, origin)
    np.testing.assert_allclose(model.origin, point)
    rel = SHAPES - np.asarray(point)  # coordinates measured from the origin
    data = np.concatenate([rel[:, :, 0], rel[:, :, 1]])  # the 2m n-vectors
    second_moment = data.T @ data / len(data)
    p = model.components  # (k, n)
    np.testing.assert_allclose(p @ second_moment @ p.T, np.diag(model.eigenvalues), atol=1e-6)
    assert model.n_coeffs == 2 * model.k
    # Cx, Cy are the projections of the x and y vectors on the shared components.
    c = model.project(SHAPES[3])
    np.testing.assert_allclose(c[: model.k], p @ rel[3, :, 0], atol=1e-9)
    np.testing.assert_allclose(c[model.k :], p @ rel[3, :, 1], atol=1e-9)
    np.testing.assert_allclose(model.reconstruct(c), SHAPES[3], atol=1e-9)
    if origin == "corner":
        # From the image corner the first component is (nearly) the mean shape's direction.
        mean = data.mean(axis=0)
        assert abs(p[0] @ mean) / np.linalg.norm(mean) > 0.99


def test_paper_origin_decides_what_the_first_components_carry():
    # Table 1 of the paper: 60.88 / 29.25 / 2.63 %; from the corner the first eats ~99 %.
    corner = [
        row[2] for row in ShapeModel(SHAPES, method="paper", origin="corner").variance_table()
    ]
    centre = [row[2] for row in ShapeModel(SHAPES, method="paper").variance_table()]
    assert corner[0] > 0.9
    assert centre[0] + centre[1] > 0.9 and max(centre[0], centre[1]) < 0.75
    with pytest.raises(InputError, match="origin must be"):
        ShapeModel(SHAPES, method="paper", origin="middle")
    with pytest.raises(InputError, match="origin must be"):
        ShapeModel(SHAPES, method="paper", origin=(1.0, np.nan))
    assert ShapeModel(SHAPES, method="joint").origin is None
    # with_k keeps the origin
    model = ShapeModel(SHAPES, method="paper", origin=(5.0, 6.0)).with_k(2)
    np.testing.assert_allclose(model.origin, (5.0, 6.0))


def test_joint_method_is_centred_pca_of_2n_vectors():
    model = ShapeModel(SHAPES, method="joint")
    z = np.concatenate([SHAPES[:, :, 0], SHAPES[:, :, 1]], axis=1)
    cov = np.cov(z.T)
    v = model.components  # (k, 2n)
    np.testing.assert_allclose(v @ cov @ v.T, np.diag(model.eigenvalues), atol=1e-8)
    assert model.rank == 5 and model.n_coeffs == model.k == 5
    np.testing.assert_allclose(model.mean_shape, SHAPES.mean(axis=0))
    np.testing.assert_allclose(model.base_coeffs.mean(axis=0), 0, atol=1e-9)


@pytest.mark.parametrize("method", METHODS)
def test_each_base_reconstructed_from_its_projection(method):
    model = ShapeModel(SHAPES, method=method)
    for j, shape in enumerate(SHAPES):
        np.testing.assert_allclose(
            model.reconstruct(model.project(shape)), shape, rtol=0, atol=1e-9
        )
        np.testing.assert_allclose(model.base_coeffs[j], model.project(shape), atol=1e-9)
    batch = model.reconstruct(model.project(SHAPES))
    assert batch.shape == SHAPES.shape
    np.testing.assert_allclose(batch, SHAPES, atol=1e-9)


@pytest.mark.parametrize("method", METHODS)
def test_k_as_int_fraction_none(method):
    model = ShapeModel(SHAPES, method=method)
    rows = model.variance_table()
    assert model.k == model.rank == len(rows)
    assert ShapeModel(SHAPES, k=2, method=method).k == 2
    cumulative = np.array([r[3] for r in rows])
    k95 = ShapeModel(SHAPES, k=0.95, method=method).k
    assert cumulative[k95 - 1] >= 0.95 and (k95 == 1 or cumulative[k95 - 2] < 0.95)
    assert ShapeModel(SHAPES, k=1.0, method=method).k == model.rank
    assert model.with_k(1).k == 1


@pytest.mark.parametrize("k", [0, -1, 13, 1.5, 0.0, True, "3"])
def test_bad_k_refused(k):
    with pytest.raises(InputError, match=r"k"):
        ShapeModel(SHAPES, k=k, method="paper")


def test_bad_inputs_refused():
    with pytest.raises(InputError, match=r"m >= 2"):
        ShapeModel(SHAPES[:1])
    with pytest.raises(InputError, match=r"method must be"):
        ShapeModel(SHAPES, method="pca")
    bad = SHAPES.copy()
    bad[2, 7, 0] = np.nan
    with pytest.raises(InputError, match=r"base 2, point 7"):
        ShapeModel(bad)
    with pytest.raises(InputError, match=r"identical"):
        ShapeModel(np.stack([SHAPES[0], SHAPES[0]]))
    with pytest.raises(InputError, match=r"6 unique labels"):
        ShapeModel(SHAPES, labels=["A"] * 6)
    model = ShapeModel(SHAPES)
    with pytest.raises(InputError, match=r"\(\.\.\., 32, 2\)"):
        model.project(SHAPES[0, :10])
    with pytest.raises(InputError, match=r"\(24,\)"):
        model.reconstruct(np.zeros(5))


def test_variance_table_and_text():
    model = ShapeModel(SHAPES, method="joint")
    rows = model.variance_table()
    assert [r[0] for r in rows] == list(range(1, model.rank + 1))
    assert np.isclose(sum(r[2] for r in rows), 1.0) and np.isclose(rows[-1][3], 1.0)
    text = format_variance_table(rows)
    lines = text.splitlines()
    assert lines[0].split("  ") == ["PRINCIPAL COMPONENTS", "EIGEN VALUE", "PROPORT", "CUMULATE"]
    assert len(lines) == 1 + len(rows)
    first = lines[1].split()
    assert first[0] == "1" and first[1] == f"{rows[0][1]:.1f}"
    assert first[2] == f"{100 * rows[0][2]:.2f}%" and first[3] == f"{100 * rows[0][3]:.2f}%"
    # The paper's own numbers format as in Table 1.
    paper = format_variance_table([(1, 2499.9, 0.6088, 0.6088), (2, 1200.9, 0.2925, 0.9013)])
    assert paper.splitlines()[2].split() == ["2", "1200.9", "29.25%", "90.13%"]


# ------------------------------------------------------------------- fit
def test_convex_combination_recovered_from_ten_lip_points_joint():
    # "joint" with k = m - 1: mean + all deviations spans every convex combination,
    # and the 10 lip points determine those 5 coefficients.
    model = ShapeModel(SHAPES, k=5, method="joint")
    assert model.max_fit_components(LIP_INDICES) == 5
    for seed in range(5):
        target = _convex(SHAPES, seed)
        coeffs = model.fit(target[LIP_INDICES], LIP_INDICES)
        np.testing.assert_allclose(model.reconstruct(coeffs), target, rtol=0, atol=1e-6)


def test_convex_combination_recovered_paper_method_from_all_lip_points():
    # "paper" with k = all 12 per axis needs >= 12 points per axis: the 20 lip points.
    model = ShapeModel(SHAPES, method="paper")
    lips = np.arange(N_LIPS)
    assert model.k == 12 and model.max_fit_components(lips) == 12
    target = _convex(SHAPES, 7)
    coeffs = model.fit(target[lips], lips)
    np.testing.assert_allclose(model.reconstruct(coeffs), target, rtol=0, atol=1e-6)


def test_paper_method_with_ten_points_and_k_they_support():
    model = ShapeModel(SHAPES, method="paper")
    k = model.max_fit_components(LIP_INDICES)
    assert k == 10 == model.max_fit_components(10)
    small = model.with_k(k)
    target = _convex(SHAPES, 3)
    coeffs = small.fit(target[LIP_INDICES], LIP_INDICES)
    # p = k: as many equations as unknowns per axis, so the fit passes through the
    # tracked points exactly (the untracked ones are extrapolated, not exact).
    fitted = small.reconstruct(coeffs)
    np.testing.assert_allclose(fitted[LIP_INDICES], target[LIP_INDICES], atol=1e-6)


def test_noisy_ten_points_full_shape_rms_below_one_pixel():
    model = ShapeModel(SHAPES, k=5, method="joint")  # k = what the 10 points support
    worst = 0.0
    for seed in range(20):
        target = _convex(SHAPES, 100 + seed)
        rng = np.random.default_rng(seed)
        noisy = target[LIP_INDICES] + rng.normal(0.0, 0.5, size=(10, 2))
        shape = model.reconstruct(model.fit(noisy, LIP_INDICES))
        worst = max(worst, float(np.sqrt(((shape - target) ** 2).sum(axis=1).mean())))
    assert worst < 1.0


def test_too_few_points_for_paper_k_says_so():
    model = ShapeModel(SHAPES, method="paper")  # 12 components per axis
    target = SHAPES[0]
    with pytest.raises(FitError, match=r"10 tracked points give 10 equations per axis.*k <= 10"):
        model.fit(target[LIP_INDICES], LIP_INDICES)


def test_points_that_do_not_move_cannot_determine_lip_motion():
    model = ShapeModel(SHAPES, k=3, method="joint")
    fixed = np.arange(N_LIPS, 32)  # face points: identical in every base
    with pytest.raises(FitError, match=r"do not determine all 3 components.*k <= 0"):
        model.fit(SHAPES[0, fixed], fixed)


def test_fit_index_errors_name_the_culprit():
    model = ShapeModel(SHAPES, k=2, method="joint")
    pts = SHAPES[0, :3]
    with pytest.raises(FitError, match=r"column 2 is point index 32, out of range 0..31"):
        model.fit(pts, [0, 1, 32])
    with pytest.raises(FitError, match=r"point index 1 is tracked twice \(columns \[1, 2\]\)"):
        model.fit(pts, [0, 1, 1])
    with pytest.raises(FitError, match=r"integers"):
        model.fit(pts, [0.0, 1.0, 2.0])
    with pytest.raises(FitError, match=r"expected \(3, 2\)"):
        model.fit(SHAPES[0, :2], [0, 1, 2])
    bad = pts.copy()
    bad[1, 0] = np.inf
    with pytest.raises(FitError, match=r"sample point 1 \(base point 1\) is NaN or inf"):
        model.fit(bad, [0, 1, 2])
    with pytest.raises(FitError, match=r"1 tracked points give 2 equations.*model's k=3"):
        ShapeModel(SHAPES, k=3, method="joint").fit(pts[:1], [0])


def test_ridge_shrinks_towards_the_bases_and_allows_too_few_points():
    model = ShapeModel(SHAPES, method="paper")
    target = _convex(SHAPES, 1)
    coeffs = model.fit(target[LIP_INDICES], LIP_INDICES, ridge=0.25)  # 10 < 12: fine with a prior
    assert np.sqrt(((model.reconstruct(coeffs) - target) ** 2).sum(axis=1).mean()) < 1.0
    joint = ShapeModel(SHAPES, k=5, method="joint")
    free = joint.fit(target[LIP_INDICES], LIP_INDICES)
    huge = joint.fit(target[LIP_INDICES], LIP_INDICES, ridge=1e12)
    np.testing.assert_allclose(huge, joint.base_coeffs.mean(axis=0), atol=1e-6)
    mid = joint.fit(target[LIP_INDICES], LIP_INDICES, ridge=10.0)
    assert np.linalg.norm(mid) < np.linalg.norm(free)
    with pytest.raises(InputError, match=r"ridge"):
        joint.fit(target[LIP_INDICES], LIP_INDICES, ridge=-1)


def test_clamp_limits_coefficients_to_sigmas_around_the_bases():
    model = ShapeModel(SHAPES, k=5, method="joint")
    wild = SHAPES[0].copy()
    wild[:N_LIPS, 1] += np.linspace(-60, 60, N_LIPS)  # far outside the bases' range
    free = model.fit(wild[LIP_INDICES], LIP_INDICES)
    clamped = model.fit(wild[LIP_INDICES], LIP_INDICES, clamp=3.0)
    sigma = np.sqrt(model.eigenvalues[:5])
    assert (np.abs(free) > 3 * sigma + 1e-9).any()
    assert (np.abs(clamped) <= 3 * sigma + 1e-9).all()
    inside = np.abs(free) <= 3 * sigma
    np.testing.assert_allclose(clamped[inside], free[inside])
    # the others sit on the bound: 3 sigma of the bases' spread (variance with m - 1)
    np.testing.assert_allclose(np.abs(clamped[~inside]), 3 * sigma[~inside], rtol=1e-9)
    with pytest.raises(InputError, match=r"clamp"):
        model.fit(wild[LIP_INDICES], LIP_INDICES, clamp=0)


@pytest.mark.parametrize("method", METHODS)
def test_align_undoes_a_similarity_of_the_sample_frame(method):
    model = ShapeModel(SHAPES, k=5 if method == "joint" else 4, method=method)
    target = _convex(SHAPES, 11)
    if method == "paper":  # use a shape inside the truncated paper model
        target = model.reconstruct(model.project(target))
    angle, scale, shift = 0.1, 1.3, np.array([40.0, -25.0])
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    filmed = scale * target @ rot.T + shift
    idx = np.arange(N_LIPS + 6)  # lips plus some face points, as a real tracker gives
    plain = model.reconstruct(model.fit(filmed[idx], idx))
    aligned = model.reconstruct(model.fit(filmed[idx], idx, align=True))
    assert np.abs(plain - target).max() > 10.0
    if method == "joint":
        assert np.abs(aligned - target).max() < 1e-6
    else:  # the uncentred model can scale the shape itself: shared scale, see fit();
        # about the face centre its x and y scales (components 1, 2) trade against the
        # similarity's scale a little more than about the image corner (0.17 px there)
        assert np.abs(aligned - target).max() < 1.5


def test_align_needs_points_that_fix_a_similarity():
    model = ShapeModel(SHAPES, k=1, method="joint")
    idx = np.array(LIP_INDICES[:4])
    with pytest.raises(FitError, match=r"align=True.*same place"):
        model.fit(np.full((4, 2), 100.0), idx, align=True)
    with pytest.raises(FitError, match=r"align=True.*at least 2"):
        model.fit(SHAPES[0, idx[:1]], idx[:1], align=True)


def test_components_for_variance_is_the_cumulative_rule():
    eig = np.array([6.0, 3.0, 1.0])
    assert [components_for_variance(eig, f) for f in (0.5, 0.6, 0.9, 0.95, 1.0)] == [1, 1, 2, 3, 3]
    assert components_for_variance(np.zeros(3), 0.9) == 1
    assert ShapeModel(SHAPES, k=0.9, method="joint").k == components_for_variance(
        ShapeModel(SHAPES, method="joint").eigenvalues, 0.9
    )
    with pytest.raises(InputError, match=r"fraction must be in \(0, 1\]"):
        components_for_variance(eig, 0.0)


def test_model_methods_are_the_fit_module_functions():
    model = ShapeModel(SHAPES, k=3, method="paper")
    for name in (
        "fit",
        "fit_track",
        "fit_noise_gain",
        "max_fit_components",
        "default_fit_components",
    ):
        assert getattr(ShapeModel, name) is getattr(fit_module, name)
    assert list(inspect.signature(model.fit).parameters) == [
        "sample_points",
        "indices",
        "align",
        "ridge",
        "clamp",
    ]
    assert list(inspect.signature(model.fit_track).parameters) == [
        "track",
        "smooth",
        "align",
        "ridge",
        "clamp",
    ]


def test_fit_noise_gain_predicts_the_noise_in_the_shape():
    model = ShapeModel(SHAPES, k=5, method="joint")
    gain = model.fit_noise_gain(LIP_INDICES)
    rng = np.random.default_rng(0)
    target = _convex(SHAPES, 4)
    sq = []
    for _ in range(2000):
        noisy = target[LIP_INDICES] + rng.normal(0.0, 0.5, size=(10, 2))
        err = model.reconstruct(model.fit(noisy, LIP_INDICES)) - target
        sq.append((err**2).sum(axis=1).mean())
    assert np.isclose(np.sqrt(np.mean(sq)), 0.5 * gain, rtol=0.05)
    assert gain < 1.0
    # The paper's method at the largest k 10 points determine amplifies noise far more;
    # a ridge prior tames it.
    paper = ShapeModel(SHAPES, method="paper").with_k(10)
    assert paper.fit_noise_gain(LIP_INDICES) > 10 * gain
    assert paper.fit_noise_gain(LIP_INDICES, ridge=0.25) < paper.fit_noise_gain(LIP_INDICES)
    with pytest.raises(FitError, match=r"k <= 10"):
        ShapeModel(SHAPES, method="paper").fit_noise_gain(LIP_INDICES)


def test_max_fit_components_bounds():
    paper = ShapeModel(SHAPES, method="paper")
    joint = ShapeModel(SHAPES, method="joint")
    assert paper.max_fit_components(3) == 3 and paper.max_fit_components(40) == 12
    assert joint.max_fit_components(2) == 4 and joint.max_fit_components(10) == 5
    assert joint.max_fit_components(np.arange(N_LIPS, 32)) == 0


# --------------------------------------------------------------- fit_track
def test_fit_track_matches_per_frame_fit_without_smoothing():
    model = ShapeModel(SHAPES, k=5, method="joint")
    shapes = np.stack([_convex(SHAPES, s) for s in range(8)])
    track = Track.from_shapes(shapes, LIP_INDICES, fps=25)
    coeffs = model.fit_track(track, smooth=0)
    assert coeffs.shape == (8, 5)
    for t in range(8):
        np.testing.assert_allclose(coeffs[t], model.fit(shapes[t, LIP_INDICES], LIP_INDICES))
    np.testing.assert_allclose(model.reconstruct(coeffs), shapes, atol=1e-6)


def _gaussian_over_frames(values: np.ndarray, sigma: float) -> np.ndarray:
    """fit_track's documented filter written out: weights exp(-t^2 / (2 sigma^2)) for
    t = -r..r, r = round(4 sigma), normalised to 1; the end frames repeated beyond the
    ends. A plain loop over frames (no scipy), to check the library's call against."""
    r = int(4 * sigma + 0.5)
    t = np.arange(-r, r + 1)
    kernel = np.exp(-(t**2) / (2 * sigma**2))
    kernel /= kernel.sum()
    padded = np.concatenate([np.repeat(values[:1], r, 0), values, np.repeat(values[-1:], r, 0)])
    return np.stack([kernel @ padded[i : i + 2 * r + 1] for i in range(len(values))])


def test_fit_track_smoothing_is_zero_phase_gaussian():
    model = ShapeModel(SHAPES, k=5, method="joint")
    # A symmetric bump in time: zero-phase smoothing keeps its peak at the same frame.
    w = np.exp(-0.5 * ((np.arange(21) - 10) / 2.0) ** 2)
    shapes = SHAPES[5] + w[:, None, None] * (SHAPES[0] - SHAPES[5])
    track = Track.from_shapes(shapes, LIP_INDICES, fps=25)
    raw = model.fit_track(track, smooth=0)
    smooth = model.fit_track(track, smooth=2.0)
    np.testing.assert_allclose(smooth, _gaussian_over_frames(raw, 2.0), rtol=0, atol=1e-9)
    bump_raw, bump_smooth = np.abs(raw[:, 0] - raw[0, 0]), np.abs(smooth[:, 0] - smooth[0, 0])
    assert np.argmax(bump_smooth) == np.argmax(bump_raw) == 10
    assert bump_smooth.max() < bump_raw.max()
    default = model.fit_track(track)
    np.testing.assert_allclose(default, _gaussian_over_frames(raw, 1.0), rtol=0, atol=1e-9)
    with pytest.raises(InputError, match=r"smooth"):
        model.fit_track(track, smooth=-1)


def test_fit_track_checks_indices_against_the_model():
    model = ShapeModel(SHAPES, k=2, method="joint")
    track = Track(np.zeros((3, 2, 2)) + 50, [4, 40], fps=25)
    with pytest.raises(TrackError, match=r"track column 1 is point index 40.*points 0..31"):
        model.fit_track(track)


def test_fit_track_with_align_and_clamp():
    model = ShapeModel(SHAPES, k=5, method="joint")
    shapes = np.stack([_convex(SHAPES, s) for s in range(4)])
    idx = np.arange(N_LIPS + 6)
    track = Track.from_shapes(shapes * 0.5 + 10.0, idx, fps=30)
    coeffs = model.fit_track(track, smooth=0, align=True, clamp=3.0)
    np.testing.assert_allclose(model.reconstruct(coeffs), shapes, atol=1e-6)


# -------------------------------------------------------- texture weights
@pytest.mark.parametrize("method", METHODS)
def test_texture_weights_one_hot_at_every_base(method):
    model = ShapeModel(SHAPES, method=method)
    for j, shape in enumerate(SHAPES):
        for offset in (0.0, 1e-12):
            w = model.texture_weights(model.project(shape + offset))
            assert np.all(np.isfinite(w))
            expected = np.zeros(6)
            expected[j] = 1.0
            assert np.array_equal(w, expected)


def _spread(model: ShapeModel) -> float:
    """The bases' rms distance to their centroid in PC space (the snap's unit)."""
    bc = model.base_coeffs
    return float(np.sqrt(((bc - bc.mean(axis=0)) ** 2).sum(axis=1).mean()))


def _paper_weights(d: np.ndarray, power: float = 1.0) -> np.ndarray:
    """Fig. 1 as the paper states it: w_j proportional to 1 / d_j**power, summing to 1."""
    inverse = 1.0 / d**power
    return inverse / inverse.sum()


@pytest.mark.parametrize("method", METHODS)
# 2e-9: twice the bound, yet within sqrt(m) = 2.4 times it (a spread summed over the
# bases instead of averaged would snap it)
@pytest.mark.parametrize("offset", [2e-9, 1e-8, 1e-6, 1e-4, 1e-2])
def test_texture_weights_slightly_off_a_base_are_not_snapped(method, offset):
    """Only a shape within 1e-9 of the spread of a base is that base: one just off it
    (1e-8 .. 1e-2 of the spread) blends by Fig. 1, its other weights small but > 0."""
    model = ShapeModel(SHAPES, method=method)
    spread = _spread(model)
    direction = np.random.default_rng(4).normal(size=model.n_coeffs)
    direction /= np.linalg.norm(direction)
    for j in range(model.m):
        c = model.base_coeffs[j] + offset * spread * direction
        d = np.linalg.norm(c - model.base_coeffs, axis=1)
        assert d[j] == pytest.approx(offset * spread, rel=1e-6)
        for power in (1.0, 2.0):
            w = model.texture_weights(c, power=power)
            others = np.delete(w, j)
            assert (others > 0).all(), (j, w)  # not one-hot (w[j] may round to 1.0)
            np.testing.assert_allclose(w, _paper_weights(d, power), rtol=1e-9, atol=0)


@pytest.mark.parametrize("method", METHODS)
def test_texture_weights_within_the_snap_bound_are_one_hot(method):
    """1e-10 and 0.9e-9 of the spread from a base (inside the 1e-9 bound): that base."""
    model = ShapeModel(SHAPES, method=method)
    direction = np.random.default_rng(4).normal(size=model.n_coeffs)
    direction /= np.linalg.norm(direction)
    for j in range(model.m):
        for offset in (1e-10, 0.9e-9):
            c = model.base_coeffs[j] + offset * _spread(model) * direction
            np.testing.assert_array_equal(model.texture_weights(c), np.eye(model.m)[j])


@pytest.mark.parametrize("method", METHODS)
def test_texture_weights_non_negative_sum_to_one(method):
    model = ShapeModel(SHAPES, method=method)
    rng = np.random.default_rng(0)
    for seed in range(20):
        coeffs = model.project(_convex(SHAPES, seed) + rng.normal(0, 1, SHAPES[0].shape))
        w = model.texture_weights(coeffs)
        assert w.shape == (6,) and (w >= 0).all() and np.isclose(w.sum(), 1.0)
    batch = model.texture_weights(model.base_coeffs)
    np.testing.assert_array_equal(batch, np.eye(6))


def test_texture_weights_are_inverse_distances():
    model = ShapeModel(SHAPES, method="joint")
    coeffs = model.project(_convex(SHAPES, 5))
    d = np.linalg.norm(model.base_coeffs - coeffs, axis=1)
    np.testing.assert_allclose(model.texture_weights(coeffs), (1 / d) / (1 / d).sum())
    w2 = model.texture_weights(coeffs, power=2.0)
    np.testing.assert_allclose(w2, (1 / d**2) / (1 / d**2).sum())
    np.testing.assert_allclose(model.texture_weights(coeffs, power=0), np.full(6, 1 / 6))
    # Nearest base gets the largest weight; far coefficients stay finite.
    assert np.argmax(model.texture_weights(coeffs)) == np.argmin(d)
    far = model.texture_weights(coeffs * 1e150)
    assert np.isfinite(far).all() and np.isclose(far.sum(), 1)
    with pytest.raises(InputError, match=r"power"):
        model.texture_weights(coeffs, power=-1)


# ---------------------------------------------------- base weights, transfer
@pytest.mark.parametrize("method", METHODS)
def test_base_weights_round_trip(method):
    model = ShapeModel(SHAPES, method=method)
    for j in range(6):
        np.testing.assert_allclose(
            model.base_weights(model.base_coeffs[j]), np.eye(6)[j], atol=1e-9
        )
    c = np.random.default_rng(2).dirichlet(np.ones(6))
    coeffs = model.from_base_weights(c)
    np.testing.assert_allclose(model.reconstruct(coeffs), np.tensordot(c, SHAPES, 1), atol=1e-9)
    np.testing.assert_allclose(model.base_weights(coeffs), c, atol=1e-9)


@pytest.mark.parametrize("method", METHODS)
def test_transfer_carries_a_base_onto_the_same_label(method):
    a = ShapeModel.from_baseset(tiny_baseset(6, (256, 256), seed=0), method=method)
    other = tiny_baseset(6, (256, 256), seed=5)
    # B lists its bases in another order: matching must go by label, not position.
    order = [3, 1, 5, 0, 2, 4]
    b = ShapeModel(other.points[order], method=method, labels=[other.labels[i] for i in order])
    for j, label in enumerate(a.labels):
        carried = a.transfer(a.base_coeffs[j], b)
        expected = other.points[other.labels.index(label)]
        np.testing.assert_allclose(b.reconstruct(carried), expected, rtol=0, atol=1e-9)
    batch = a.transfer(a.base_coeffs, b)
    assert batch.shape == (6, b.n_coeffs)


def test_transfer_onto_a_face_with_other_points_and_size():
    a = ShapeModel.from_baseset(tiny_baseset(6, (64, 64), seed=0), k=5, method="joint")
    other = tiny_baseset(6, (48, 56), n=40, seed=1)
    b = ShapeModel.from_baseset(other, method="paper")
    c = np.random.default_rng(0).dirichlet(np.ones(6))
    carried = a.transfer(a.from_base_weights(c), b)
    np.testing.assert_allclose(b.reconstruct(carried), np.tensordot(c, other.points, 1), atol=1e-9)


def test_transfer_refuses_different_labels():
    a = ShapeModel(SHAPES, labels=VOWELS)
    b = ShapeModel(SHAPES, labels=["A", "I", "U", "E", "O", "X"])
    with pytest.raises(InputError, match=r"only in the source \['N'\], only in the target \['X'\]"):
        a.transfer(a.base_coeffs[0], b)
    with pytest.raises(InputError, match=r"matches bases by label"):
        a.transfer(a.base_coeffs[0], ShapeModel(SHAPES))


# ------------------------------------------------- property tests (PCA)
point_sets = st.tuples(st.integers(2, 7), st.integers(3, 12)).flatmap(
    lambda mn: arrays(
        np.float64,
        (mn[0], mn[1], 2),
        elements=st.floats(0, 256, allow_nan=False, width=32),
    )
)


def _identical(points: np.ndarray) -> bool:
    return float(np.ptp(points, axis=0).max()) <= 1e-12 * (1.0 + float(np.abs(points).max()))


def _usable(points: np.ndarray) -> bool:
    # Far from the identical-bases edge, so round-off cannot decide the rank.
    return float(np.ptp(points, axis=0).max()) > 1e-3


@settings(max_examples=50, deadline=None)
@given(points=point_sets, method=st.sampled_from(METHODS))
def test_pca_invariants(points, method):
    if _identical(points):
        with pytest.raises(InputError, match=r"identical"):
            ShapeModel(points, method=method)
        return
    assume(_usable(points))
    model = ShapeModel(points, method=method)
    comp = model.components
    np.testing.assert_allclose(comp @ comp.T, np.eye(model.k), atol=1e-9)  # orthonormal
    eig = model.eigenvalues
    assert (eig >= 0).all() and (np.diff(eig) <= 1e-9 * eig[0]).all()  # sorted, >= 0
    rows = model.variance_table()
    assert np.isclose(sum(r[2] for r in rows), 1.0) and np.isclose(rows[-1][3], 1.0)
    assert all(0 <= r[2] <= 1 for r in rows)
    m, n = points.shape[:2]
    assert model.rank <= (min(2 * m, n) if method == "paper" else min(m - 1, 2 * n))
    # Round trip in the span: every base, and any combination of coefficients.
    scale = 1.0 + float(np.abs(points).max())
    np.testing.assert_allclose(model.reconstruct(model.project(points)), points, atol=1e-7 * scale)
    c = model.base_coeffs.mean(axis=0) + 0.3 * (model.base_coeffs[0] - model.base_coeffs[-1])
    np.testing.assert_allclose(model.project(model.reconstruct(c)), c, atol=1e-7 * scale)
    w = model.texture_weights(c)
    assert (w >= 0).all() and np.isclose(w.sum(), 1.0)


@settings(max_examples=50, deadline=None)
@given(
    points=point_sets,
    shift=st.tuples(st.floats(-50, 50), st.floats(-50, 50)),
    angle=st.floats(-np.pi, np.pi),
)
def test_joint_model_invariant_under_rigid_motion_of_all_bases(points, shift, angle):
    # Moving every base by the same rotation + translation leaves the centred
    # (joint) eigenvalues unchanged and the texture weights of a base unchanged.
    assume(_usable(points))
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    moved = points @ rot.T + np.array(shift)
    a = ShapeModel(points, method="joint")
    b = ShapeModel(moved, method="joint")
    tol = 1e-7 * (1.0 + float(a.eigenvalues[0]))
    assert a.rank == b.rank
    np.testing.assert_allclose(a.eigenvalues, b.eigenvalues, atol=tol)
    blend = np.full(len(points), 1.0 / len(points))
    np.testing.assert_allclose(
        a.texture_weights(a.from_base_weights(blend)),
        b.texture_weights(b.from_base_weights(blend)),
        atol=1e-6,
    )


@settings(max_examples=50, deadline=None)
@given(points=point_sets, factor=st.floats(0.25, 4.0))
def test_paper_model_scales_with_the_shapes(points, factor):
    # The paper's uncentred PCA is linear: scaling every coordinate by f scales
    # the eigenvalues by f^2 and leaves the proportions and weights unchanged.
    assume(_usable(points))
    a = ShapeModel(points, method="paper")
    b = ShapeModel(points * factor, method="paper")
    # The rank tolerance scales with the data, so the ranks differ only when a singular
    # value sits at round-off level on the edge: the eigenvalues both models keep must
    # scale, and any one only one keeps must be round-off (<= 1e-18 of the largest).
    both = min(a.rank, b.rank)
    np.testing.assert_allclose(
        b.eigenvalues[:both], a.eigenvalues[:both] * factor**2, rtol=1e-6, atol=1e-9
    )
    for model in (a, b):
        assert (model.eigenvalues[both:] <= 1e-18 * model.eigenvalues[0]).all()
    np.testing.assert_allclose(
        [r[2] for r in a.variance_table()][:both],
        [r[2] for r in b.variance_table()][:both],
        atol=1e-9,
    )


@settings(max_examples=50, deadline=None)
@given(points=point_sets, method=st.sampled_from(METHODS), seed=st.integers(0, 2**32 - 1))
def test_fit_from_all_points_recovers_any_coefficients(points, method, seed):
    # Every point tracked: the least-squares fit inverts reconstruct exactly.
    assume(_usable(points))
    model = ShapeModel(points, method=method)
    assume(model.max_fit_components(np.arange(model.n)) == model.k)
    rng = np.random.default_rng(seed)
    spread = model.base_coeffs.std(axis=0) + 1.0
    c = model.base_coeffs.mean(axis=0) + rng.normal(size=model.n_coeffs) * spread
    shape = model.reconstruct(c)
    fitted = model.fit(shape, np.arange(model.n))
    scale = 1.0 + float(np.abs(shape).max())
    np.testing.assert_allclose(model.reconstruct(fitted), shape, atol=1e-6 * scale)


def test_default_fit_components_bounds_noise_gain():
    """The default k is determined by the points and does not amplify noise past 2x."""
    for method in ("paper", "joint"):
        model = ShapeModel(face_shapes(m=6, n=32, seed=0), method=method)
        k = model.default_fit_components(LIP_INDICES)
        assert 1 <= k <= model.max_fit_components(LIP_INDICES)
        assert model.with_k(k).fit_noise_gain(LIP_INDICES) <= 2.0
        if k < model.max_fit_components(LIP_INDICES):
            assert model.with_k(k + 1).fit_noise_gain(LIP_INDICES) > 2.0


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("power", [0.5, 1.0, 2.0, 4.0])
def test_texture_weights_of_ordinary_coefficients_are_unchanged(method, power):
    """The overflow-proof scaling gives the paper's weights of plain distances (to 1e-12)."""
    model = ShapeModel(SHAPES, method=method)
    rng = np.random.default_rng(1)
    for seed in range(20):
        coeffs = model.project(_convex(SHAPES, seed) + rng.normal(0, 3, SHAPES[0].shape))
        d = np.linalg.norm(coeffs - model.base_coeffs, axis=-1)
        assert d.min() > 1e-3 * _spread(model)  # ordinary input: far from any base
        np.testing.assert_allclose(
            model.texture_weights(coeffs, power=power),
            _paper_weights(d, power),
            rtol=0,
            atol=1e-12,
        )
    np.testing.assert_array_equal(model.texture_weights(model.base_coeffs, power=power), np.eye(6))


@pytest.mark.parametrize("scale", [1e155, 1e200, 1e306, -1e306])
def test_texture_weights_of_huge_coefficients_are_finite(scale):
    """Squared distances of 1e200 overflow to inf; the weights must not become NaN."""
    model = ShapeModel(SHAPES, method="joint")
    coeffs = model.project(_convex(SHAPES, 3)) * scale
    w = model.texture_weights(coeffs, power=2.0)
    assert np.isfinite(w).all() and (w >= 0).all()
    assert abs(w.sum() - 1.0) <= 1e-9
    batch = model.texture_weights(np.stack([coeffs, model.base_coeffs[2]]))
    assert np.isfinite(batch).all()
    np.testing.assert_array_equal(batch[1], np.eye(6)[2])


_MAGNITUDE = st.builds(
    lambda mantissa, exponent: mantissa * 10.0**exponent,
    st.floats(-9.99, 9.99, allow_nan=False),
    st.integers(-300, 299),
)


@settings(max_examples=300, deadline=None)
@given(
    method=st.sampled_from(METHODS),
    data=st.data(),
    power=st.floats(0.5, 4.0),
)
def test_texture_weights_finite_for_every_finite_input(method, data, power):
    """Finite coefficients of any magnitude (1e-300 .. 1e300, mixed): valid weights."""
    model = ShapeModel(SHAPES, method=method)
    coeffs = np.array(
        data.draw(
            st.lists(
                _MAGNITUDE | st.floats(-1e300, 1e300),
                min_size=model.n_coeffs,
                max_size=model.n_coeffs,
            )
        )
    )
    w = model.texture_weights(coeffs, power=power)
    assert w.shape == (6,)
    assert np.isfinite(w).all() and (w >= 0).all()
    assert abs(w.sum() - 1.0) <= 1e-9


# ------------------------------------------------------------ blend rules
@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"power": -0.5}, r"^power must be a finite number >= 0 or None, got -0\.5$"),
        ({"power": float("inf")}, r"^power must be a finite number >= 0 or None, got inf$"),
        ({"mouth": (1,), "mouth_power": float("nan")}, r"^mouth_power must be a finite number"),
        ({"top": 0}, r"^top must be an int >= 1 or None, got 0$"),
        ({"top": 1.5}, r"^top must be an int >= 1 or None, got 1\.5$"),
        ({"mouth": (1,), "mouth_top": 0}, r"^mouth_top must be an int >= 1 or None, got 0$"),
        ({"mouth": (2, -1)}, r"^mouth must hold point indices >= 0, got \(2, -1\)$"),
        ({"mouth": (1,), "mouth_points": (-3,)}, r"^mouth_points must hold point indices >= 0"),
        (
            {"mouth": (1,), "mouth_gaps": ((0, 1, 2),)},
            r"^mouth_gaps must hold \(i, j\) point pairs",
        ),
        (
            {"mouth": (1,), "mouth_gaps": ((0, -1),)},
            r"^mouth_gaps must hold point indices >= 0, got \(\(0, -1\),\)$",
        ),
        (
            {"mouth": (1,), "mouth_gaps": ((0, 1),), "mouth_points": (0,)},
            r"^give one of mouth_points and mouth_gaps, not both$",
        ),
        ({"mouth_power": 2.0}, r"^mouth_power, mouth_top, mouth_points and mouth_gaps need mouth="),
        ({"mouth_top": 1}, r"need mouth="),
        ({"mouth_points": (0,)}, r"need mouth="),
        ({"mouth_gaps": ((0, 1),)}, r"need mouth="),
    ],
)
def test_bad_blend_rules_are_refused_by_name(kwargs, match):
    with pytest.raises(InputError, match=match):
        Blend(**kwargs)


def test_blend_rules_at_their_bounds_are_accepted_and_normalised():
    assert Blend().is_paper and not Blend().has_mouth_rule
    assert Blend().mouth == () and Blend().mouth_points == () and Blend().mouth_gaps == ()
    for kwargs in ({"power": 0.0}, {"power": 0.5}, {"top": 1}, {"top": np.int64(2)}):
        assert not Blend(**kwargs).is_paper
    assert Blend(mouth=(0,)).is_paper  # a region without a rule of its own
    rule = Blend(mouth=[np.int64(3), 0], mouth_power=0.0, mouth_top=1, mouth_points=[0, 2.0])
    assert rule.mouth == (3, 0) and rule.mouth_points == (0, 2) and rule.has_mouth_rule
    assert all(type(i) is int for i in rule.mouth + rule.mouth_points)
    gaps = Blend(mouth=(0,), mouth_gaps=[[np.int64(0), 1], (2, 3)])
    assert gaps.mouth_gaps == ((0, 1), (2, 3)) and gaps.has_mouth_rule
    assert all(type(i) is int for pair in gaps.mouth_gaps for i in pair)
    for kwargs in ({"mouth_power": 1.0}, {"mouth_top": 2}, {"mouth_points": (1,)}):
        assert Blend(mouth=(1,), **kwargs).has_mouth_rule


def test_blend_check_points_names_the_indices_out_of_range():
    Blend(mouth=(0, 4), mouth_points=(4,)).check_points(5)  # n - 1 is in range
    Blend(mouth=(0,), mouth_gaps=((3, 4),)).check_points(5)
    with pytest.raises(InputError, match=r"^mouth indices \[5, 7\] are out of range for 5 points$"):
        Blend(mouth=(0, 5, 7)).check_points(5)
    with pytest.raises(InputError, match=r"^mouth_points indices \[5\] are out of range for 5"):
        Blend(mouth=(0,), mouth_points=(1, 5)).check_points(5)
    with pytest.raises(InputError, match=r"^mouth_gaps indices \[9\] are out of range for 5"):
        Blend(mouth=(0,), mouth_gaps=((1, 9),)).check_points(5)


# ------------------------------------------------- edges named by mutation testing
def test_model_text_and_messages_name_what_is_wrong():
    paper = ShapeModel(SHAPES, k=2, method="paper", origin=(5.0, 6.5))
    assert repr(paper) == "ShapeModel(method='paper', m=6, n=32, k=2, rank=12, origin=(5, 6.5))"
    joint = ShapeModel(SHAPES, k=3, method="joint")
    assert repr(joint) == "ShapeModel(method='joint', m=6, n=32, k=3, rank=5)"
    with pytest.raises(InputError, match=r"^points have shape \(10, 2\)"):
        joint.project(SHAPES[0, :10])
    batch = SHAPES[:3].copy()
    batch[1, 3, 1] = np.nan
    with pytest.raises(InputError, match=r"^points: point \(1, 3\) is NaN or inf$"):
        joint.project(batch)
    with pytest.raises(
        InputError, match=r"^base weights must be finite \(6,\) or \(T, 6\), got \(5,\)$"
    ):
        joint.from_base_weights(np.ones(5))
    with pytest.raises(InputError, match=r"got \(1, 1, 6\)"):
        joint.from_base_weights(np.ones((1, 1, 6)))
    with pytest.raises(
        InputError,
        match=r"^transfer matches bases by label, but a model has none; build both with "
        r"ShapeModel\.from_baseset or pass labels=$",
    ):
        joint.transfer(joint.base_coeffs[0], joint)
    line = format_variance_table([(1, 2499.9, 0.6088, 0.6088)]).splitlines()[1]
    # right-aligned under headers 20, 11, 7 and 8 wide, two spaces apart
    assert line == " " * 19 + "1" + " " * 7 + "2499.9" + " " * 3 + "60.88%" + " " * 4 + "60.88%"


def test_from_baseset_and_with_k_keep_origin_and_labels():
    base = tiny_baseset(6, (256, 256), seed=0)
    model = ShapeModel.from_baseset(base, k=2, origin=(5.0, 6.0))
    np.testing.assert_array_equal(model.origin, [5.0, 6.0])
    assert model.with_k(1).labels == tuple(base.labels)


def test_components_for_variance_edges():
    assert components_for_variance([2.0], 0.5) == 1  # one eigenvalue is enough
    assert components_for_variance([0.5, 0.3, 0.2], 0.75) == 2  # a sum of exactly 1
    with pytest.raises(InputError, match=r"fraction must be in \(0, 1\], got 1\.5"):
        components_for_variance([2.0, 1.0], 1.5)
    with pytest.raises(
        InputError, match=r"^eigenvalues must be a non-empty \(r,\) array, got shape \(2, 1\)$"
    ):
        components_for_variance([[2.0], [1.0]], 0.5)


def test_fit_edges_named():
    joint = ShapeModel(SHAPES, k=2, method="joint")
    with pytest.raises(
        FitError, match=r"^indices must be a non-empty \(p,\) array, got shape \(1, 2\)$"
    ):
        joint.fit(SHAPES[0, :2], [[0, 1]])
    with pytest.raises(FitError, match=r"got shape \(0,\)"):
        joint.fit(SHAPES[0, :0], [])
    # 2 equations for k = 2 that a face point (identical in every base) cannot determine:
    # the count is enough, the points are not.
    with pytest.raises(
        FitError,
        match=r"do not determine all 2 components .* \(ShapeModel\.max_fit_components\), "
        r"track other points, or ridge > 0$",
    ):
        joint.fit(SHAPES[0, [25]], [25])
    # a clamp below one sigma is a clamp
    model = ShapeModel(SHAPES, k=5, method="joint")
    wild = SHAPES[0].copy()
    wild[:N_LIPS, 1] += np.linspace(-60, 60, N_LIPS)
    half = model.fit(wild[LIP_INDICES], LIP_INDICES, clamp=0.5)
    assert (np.abs(half) <= 0.5 * np.sqrt(model.eigenvalues[:5]) + 1e-9).all()


def test_max_and_default_fit_components_edges():
    paper = ShapeModel(SHAPES, method="paper")
    joint = ShapeModel(SHAPES, method="joint")
    assert paper.max_fit_components(0) == 0 and joint.max_fit_components(0) == 0
    assert paper.max_fit_components([0]) == 1  # one point, one equation per axis
    # One lip point among face points: its x and y rows carry 2 of the joint components
    # (the face points are 0 in all), found by the rank of those rows written out.
    idx = [0, 25, 26]
    rows = joint.components.T[np.r_[idx, np.add(idx, 32)]]
    assert np.linalg.matrix_rank(rows[:, :2]) == 2 and np.linalg.matrix_rank(rows) == 2
    assert joint.max_fit_components(idx) == 2
    assert joint.max_fit_components([0, 3]) == 4  # 2 points, 4 rows: x and y both count
    # No k of at least 2 meets a gain of 0: the least determined default is 1; none is 0.
    assert joint.default_fit_components(LIP_INDICES, max_gain=0.0) == 1
    assert joint.default_fit_components(np.arange(N_LIPS, 32)) == 0


def test_fit_track_honours_the_clamp_and_names_the_frame():
    model = ShapeModel(SHAPES, k=5, method="joint")
    wild = np.stack([SHAPES[0], SHAPES[0].copy()])
    wild[1, :N_LIPS, 1] += np.linspace(-60, 60, N_LIPS)
    track = Track.from_shapes(wild, LIP_INDICES, fps=25)
    clamped = model.fit_track(track, smooth=0, clamp=3.0)
    for t in range(2):
        np.testing.assert_allclose(
            clamped[t], model.fit(wild[t, LIP_INDICES], LIP_INDICES, clamp=3.0), atol=1e-12
        )
    assert not np.allclose(clamped[1], model.fit(wild[1, LIP_INDICES], LIP_INDICES))
    flat = np.stack([SHAPES[0], SHAPES[1], SHAPES[0]])
    flat[2, LIP_INDICES] = 100.0
    with pytest.raises(FitError, match=r"^frame 2: cannot align"):
        model.fit_track(Track.from_shapes(flat, LIP_INDICES, fps=25), align=True)


def test_default_fit_components_is_the_largest_k_within_the_gain():
    # paper, 5 lip points: gains 1.66, 2.26, 17, ... for k = 1, 2, 3: the default bound
    # of 2 px per px admits k = 1 only; a bound equal to k = 2's gain admits k = 2.
    paper = ShapeModel(SHAPES, method="paper")
    five = LIP_INDICES[::2]
    gains = [paper.with_k(k).fit_noise_gain(five) for k in (1, 2, 3)]
    assert gains[0] <= 2.0 < gains[1] < gains[2]
    assert paper.default_fit_components(five) == 1
    assert paper.default_fit_components(five, max_gain=gains[1]) == 2
    # joint, 10 lip points: gains rise with k (0.25 .. 0.56); a bound between k = 4's and
    # k = 5's gives 4, every k checked from the top down.
    joint = ShapeModel(SHAPES, method="joint")
    g4, g5 = (joint.with_k(k).fit_noise_gain(LIP_INDICES) for k in (4, 5))
    assert g4 < g5
    assert joint.default_fit_components(LIP_INDICES, max_gain=(g4 + g5) / 2) == 4


def test_align_with_ridge_is_the_ridge_fit_of_the_aligned_sample():
    # At convergence the aligned fit is a fixed point: the similarity from the sample
    # onto the fit's own tracked points, applied to the sample, refitted with the same
    # ridge (no align), gives the same coefficients.
    from lipgl.geometry import Similarity

    # "paper": uncentred, so the prior's mean (and the ridge's pull towards it) is not 0
    model = ShapeModel(SHAPES, k=4, method="paper")
    assert np.abs(model.base_coeffs.mean(axis=0)).max() > 1.0
    target = _convex(SHAPES, 11)
    rot = np.array([[np.cos(0.1), -np.sin(0.1)], [np.sin(0.1), np.cos(0.1)]])
    idx = np.arange(N_LIPS + 6)
    filmed = (1.3 * target @ rot.T + [40.0, -25.0])[idx]
    c = model.fit(filmed, idx, align=True, ridge=50.0)
    estimate = model.reconstruct(c)[idx]
    moved = Similarity.from_points(filmed, estimate)(filmed)
    np.testing.assert_allclose(model.fit(moved, idx, ridge=50.0), c, atol=1e-6)
    assert not np.allclose(c, model.fit(moved, idx), atol=1e-3)  # the ridge mattered


# ---------------------------------------------- refusals, dtypes and conventions, pinned
def test_model_refuses_shapes_that_are_not_m_by_n_by_2():
    for bad in (np.zeros((3, 5, 3)), np.zeros((3, 10)), np.zeros((3, 0, 2)), np.zeros((1, 4, 2))):
        with pytest.raises(InputError) as info:
            ShapeModel(bad)
        assert str(info.value) == (
            f"base shapes have shape {bad.shape}; expected (m, n, 2) with m >= 2 bases"
        )
    one_point = ShapeModel(SHAPES[:, :1])  # a single tracked point still has a motion
    assert one_point.n == 1 and one_point.k == 1


def test_model_refusal_messages_are_whole():
    with pytest.raises(InputError, match=r"^labels must be a sequence of strings, got 'abc'$"):
        ShapeModel(SHAPES[:3], labels="abc")
    with pytest.raises(
        InputError, match=r"^all base shapes are identical: there is no motion to model$"
    ):
        ShapeModel(np.repeat(SHAPES[:1], 3, axis=0))
    model = ShapeModel(SHAPES)
    with pytest.raises(InputError, match=r"^coefficients contain NaN or inf$"):
        model.texture_weights(np.full(model.n_coeffs, np.nan))
    with pytest.raises(InputError, match=r"^origin must be 'centroid', 'corner' or \(x, y\)"):
        ShapeModel(SHAPES, origin=("a", "b"))


def test_identical_means_identical_to_1e12_of_the_coordinates():
    """The "no motion" bound is relative to the coordinates' size, plus one pixel."""
    far = np.repeat(SHAPES[:1] + 1e6, 3, axis=0)
    far[1, 0, 0] += 1e-9  # 1e-15 of the coordinates: round-off, not motion
    with pytest.raises(InputError, match=r"all base shapes are identical"):
        ShapeModel(far)
    near_zero = np.zeros((3, 4, 2))
    near_zero[1, 0, 0] = 1.5e-12  # above 1e-12 * (1 + 1.5e-12): a (tiny) motion
    assert ShapeModel(near_zero, origin="corner").rank >= 1
    near_zero[1, 0, 0] = 0.5e-12
    with pytest.raises(InputError, match=r"all base shapes are identical"):
        ShapeModel(near_zero, origin="corner")


@pytest.mark.parametrize("method", METHODS)
def test_integer_input_is_read_as_float64(method):
    ints = np.rint(SHAPES).astype(np.int64)
    model = ShapeModel(ints, method=method, origin=(128, 128) if method == "paper" else "centroid")
    assert model.base_points.dtype == np.float64
    if method == "paper":
        assert model.origin.dtype == np.float64
    one_hot = [0, 0, 1, 0, 0, 0]
    np.testing.assert_allclose(model.from_base_weights(one_hot), model.base_coeffs[2], atol=1e-9)
    coeffs = np.rint(model.base_coeffs[2] * 0 + 1).astype(np.int64)  # integer coefficients
    w = model.texture_weights(coeffs)
    assert w.dtype == np.float64 and w.sum() == pytest.approx(1.0)
    fitted = model.fit(ints[4], np.arange(model.n))
    np.testing.assert_allclose(fitted, model.base_coeffs[4], atol=1e-6)
    assert components_for_variance(np.array([3, 2, 1]), 0.8) == 2  # integers: 5 / 6 >= 0.8


@pytest.mark.parametrize("method", METHODS)
def test_model_arrays_are_read_only(method):
    model = ShapeModel(SHAPES, method=method)
    for array in (model.base_points, model.eigenvalues, model.base_coeffs):
        with pytest.raises(ValueError, match="read-only"):
            array.flat[0] = 1.0


@pytest.mark.parametrize("method", METHODS)
def test_each_component_has_its_largest_entry_positive(method):
    """SVD signs are arbitrary; lipgl fixes them so that a model is the same on every machine."""
    for seed in range(5):
        shapes = SHAPES + np.random.default_rng(seed).normal(0, 2, SHAPES.shape)
        for row in ShapeModel(shapes, method=method).components:
            assert row[np.argmax(np.abs(row))] > 0


def test_the_rank_cut_is_ten_n_eps_of_the_data_norm():
    """The paper model's data matrix [x-rows; y-rows] (2m, n), built with chosen singular
    values: one at 10.5 x the tolerance counts as a component, one at 9.5 x does not."""
    m, n = 3, 4
    rng = np.random.default_rng(0)
    u, _ = np.linalg.qr(rng.normal(size=(2 * m, 3)))
    v, _ = np.linalg.qr(rng.normal(size=(n, 3)))
    for factor, rank in ((10.5, 3), (9.5, 2)):
        s = np.array([1.0, 0.5, 0.0])
        s[2] = factor * max(2 * m, n) * np.finfo(np.float64).eps * np.linalg.norm(s)
        data = u @ np.diag(s) @ v.T + 10.0  # + 10: inside the frame, origin (10, 10) below
        shapes = np.stack([data[:m], data[m:]], axis=2)  # (m, n, 2)
        model = ShapeModel(shapes, origin=(10.0, 10.0))
        assert model.rank == rank, factor


def test_fit_says_fewer_only_when_there_are_fewer_points():
    """k tracked points for k components that move alike are too few in kind, not in number."""
    shapes = SHAPES.copy()
    shapes[:, 1] = shapes[:, 0]  # point 1 sits on point 0 in every base
    model = ShapeModel(shapes, k=2)
    with pytest.raises(FitError) as info:
        model.fit(shapes[2][[0, 1]], [0, 1])
    assert "do not determine all 2 components" in str(info.value)
    with pytest.raises(FitError, match=r"1 tracked points give 1 equations per axis, fewer"):
        model.fit(shapes[2][[5]], [5])


def test_aligned_fit_stops_once_it_has_converged(monkeypatch):
    """Procrustes alternation ends when the estimate stops moving, not after all rounds."""
    model = ShapeModel(SHAPES)
    calls = []
    real = fit_module.Similarity.from_points

    def counting(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(fit_module.Similarity, "from_points", counting)
    angle = 0.1
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    sample = (SHAPES[3] - 128) @ rot.T * 1.2 + 140  # base 3, rotated, scaled, moved
    model.fit(sample, np.arange(model.n), align=True)
    assert 1 < len(calls) < fit_module._ALIGN_ROUNDS // 2, len(calls)  # 17 here


def test_ridge_fit_is_the_tikhonov_solution_written_out():
    """Normal equations of |A c - b|^2 + ridge sum((c - mu)^2 / var), var the bases'
    coefficient variance with m - 1, solved here without the code's stacked pinv."""
    model = ShapeModel(SHAPES, k=4, method="joint")
    target = _convex(SHAPES, 2)
    idx = np.asarray(LIP_INDICES)
    basis = model.components.T  # (2n, k): x rows, then y rows
    rows = np.concatenate([idx, idx + model.n])
    a = basis[rows]
    mean = SHAPES.mean(axis=0)
    b = np.concatenate([target[idx, 0] - mean[idx, 0], target[idx, 1] - mean[idx, 1]])
    coeffs = np.stack([model.project(shape) for shape in SHAPES])
    mu, var = coeffs.mean(axis=0), coeffs.var(axis=0, ddof=1)
    for ridge in (0.1, 3.0):
        lhs = a.T @ a + ridge * np.diag(1.0 / var)
        rhs = a.T @ b + ridge * mu / var
        want = np.linalg.solve(lhs, rhs)
        got = model.fit(target[idx], idx, ridge=ridge)
        np.testing.assert_allclose(got, want, rtol=1e-8, atol=1e-9)


def test_float32_input_is_read_as_float64():
    """Every entry point converts first: float32 values give the float64 answer exactly."""
    model = ShapeModel(SHAPES)
    sample = (SHAPES[2] * 1.1 + 3.0).astype(np.float32)
    wide = sample.astype(np.float64)
    idx = np.arange(model.n)
    np.testing.assert_array_equal(
        model.fit(sample, idx, align=True), model.fit(wide, idx, align=True)
    )
    coeffs = model.project(wide).astype(np.float32)
    np.testing.assert_array_equal(
        model.texture_weights(coeffs), model.texture_weights(coeffs.astype(np.float64))
    )
    w = np.full(model.m, 1 / 3, dtype=np.float32)
    np.testing.assert_array_equal(model.from_base_weights(w), model.from_base_weights(w * 1.0))
    # in float32, 1 + 3e-8 is 1: the first component would seem to hold all the variance
    eig = np.array([1.0, 3e-8], dtype=np.float32)
    assert components_for_variance(eig, 0.99999999) == 2


def test_weights_at_a_base_warn_of_nothing():
    import warnings

    model = ShapeModel(SHAPES)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a 0 / 0 at the base itself would warn
        for j in range(model.m):
            np.testing.assert_array_equal(
                model.texture_weights(model.base_coeffs[j]), np.eye(model.m)[j]
            )


def test_an_origin_too_far_for_float64_is_named():
    with pytest.raises(InputError) as info:
        ShapeModel(SHAPES, origin=(1e308, 1e308))
    assert str(info.value) == (
        "the base shapes measured from origin (1e+308, 1e+308) reach 1e+308, too large to "
        "square in float64; keep coordinates (and the origin) within 1e150"
    )
    with pytest.raises(InputError, match=r"^the base shapes reach 1e\+200, too large to square"):
        ShapeModel(SHAPES * 1e200 / SHAPES.max(), method="joint")
    assert ShapeModel(SHAPES, origin=(1e6, 1e6)).rank == ShapeModel(SHAPES).rank


def test_smoothing_longer_than_any_clip_is_refused():
    """A sigma of 1e12 frames asked scipy for a kernel of 58 TiB (issue #27)."""
    values = np.arange(10.0)[:, None]
    with pytest.raises(InputError) as info:
        fit_module.smooth_frames(values, 1e12)
    assert str(info.value) == (
        "smooth (sigma in frames) must be at most 100000, got 1e+12: a sigma longer than "
        "the clip already holds the motion still"
    )
    held = fit_module.smooth_frames(values, fit_module.MAX_SMOOTH)  # the bound itself: fine
    assert np.ptp(held) < 1e-3 and held.mean() == pytest.approx(4.5, abs=1e-3)
