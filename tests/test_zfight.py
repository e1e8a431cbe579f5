"""Z-fighting predicted and shown (issue 14, section 3): scenes/zfight_*.toml fight in unorm16,
unorm24 (and the standard float32 buffer) and not with reversed float32; the bound E on the
pipeline's float32 depth error holds on every fragment of many triangles and is within a stated
factor of the largest error seen; every pixel whose winner the bounds decide is won by that object
in the render (numpy, and llvmpipe in shared and full mode), the undecided ones are the stated
shares; llvmpipe fights code for code; ``softraster depth --separation``; the figure sheet.
"""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import softraster as sr
from softraster import depth as D
from softraster.scene import load_scene
from softraster import zfight as Z
from softraster.zfight import predict

from helpers import refused
from softraster.depth_buffer import depth_setup

REPO = Path(__file__).resolve().parent.parent
CONFIGS = (("unorm16", "standard"), ("unorm24", "standard"), ("float32", "standard"), ("float32", "reversed"))
#: every format x mode the bounds are checked in
ALL_CONFIGS = CONFIGS + (("float32", "reversed_infinite"), ("unorm24", "reversed"))
#: (scene file, size of the test renders)
SCENES = {"zfight_planes": (384, 288), "zfight_decal": (128, 128)}


def _scene(name: str, fmt: str, mode: str):
    scene = load_scene(REPO / "scenes" / f"{name}.toml")
    return scene.replace(size=SCENES[name], depth_format=fmt, depth_mode=mode)


def _render(scene, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return scene.render(**kw)


_CACHE: dict = {}


def _case(name, fmt, mode):
    """(scene, framebuffer, prediction, two, fight): ``two`` the pixels both of the two nearest
    surfaces cover, ``fight`` those of them where the nearer one, drawn after the farther, lost."""
    key = (name, fmt, mode)
    if key not in _CACHE:
        scene = _scene(name, fmt, mode)
        fb = _render(scene)
        prediction = predict(list(scene.objects), scene.camera, scene.size, fmt, mode)
        distance = np.where(np.isfinite(prediction.distance), prediction.distance, np.inf)
        order = np.argsort(distance, axis=0, kind="stable")
        nearer, farther = order[0], order[1]
        two = np.isfinite(prediction.separation) & fb.coverage & (nearer > farther)  # the nearer drawn later
        fight = two & (fb.object_id != nearer)
        _CACHE[key] = scene, fb, prediction, two, fight
    return _CACHE[key]


@pytest.mark.parametrize("name", sorted(SCENES))
@pytest.mark.parametrize("fmt,mode", CONFIGS)
def test_no_fighting_where_the_prediction_tells_the_surfaces_apart(name, fmt, mode):
    """Where resolution / separation <= 1 (before the predicted boundary: the two surfaces are
    told apart), the nearer surface wins every pixel (measured: no exception in any format)."""
    _, _, prediction, two, fight = _case(name, fmt, mode)
    told_apart = two & ~prediction.beyond()
    assert told_apart.sum() > (5000 if name == "zfight_planes" else 10)  # the decal: where it lies in front
    assert not fight[told_apart].any()


@pytest.mark.parametrize("name", sorted(SCENES))
def test_the_scenes_fight_in_unorm16_and_unorm24_and_not_with_reversed_float32(name):
    counts = {}
    for fmt, mode in CONFIGS:
        _, _, prediction, two, fight = _case(name, fmt, mode)
        counts[(fmt, mode)] = (int(fight.sum()), int(prediction.beyond().sum()))
    for fmt in ("unorm16", "unorm24", "float32"):
        fighting, beyond = counts[(fmt, "standard")]
        assert fighting > 200 and beyond > 300, (fmt, counts)
    fighting, beyond = counts[("float32", "reversed")]
    assert beyond <= 4 and fighting <= 0.0005 * np.prod(SCENES[name]), counts  # measured: 0 to 3


def test_unorm16_fights_in_the_predicted_share_of_the_pixels():
    """unorm16 (storage dominates the error): beyond the boundary the nearer surface wins in a
    share separation / resolution of the pixels, so the far one in 1 - 1/ratio: per range of the
    ratio, the rendered share agrees with the predicted mean within 0.02 (measured: within 0.003;
    the stripes are wide, so the pixels of a range are far from independent samples)."""
    _, _, prediction, two, fight = _case("zfight_planes", "unorm16", "standard")
    checked = 0
    for low, high in ((1.2, 2.0), (2.0, 5.0), (5.0, np.inf)):
        chosen = two & (prediction.ratio >= low) & (prediction.ratio < high)
        if chosen.sum() < 500:
            continue
        expected = np.mean(1.0 - 1.0 / prediction.ratio[chosen])
        assert abs(fight[chosen].mean() - expected) < 0.02, (low, high, fight[chosen].mean(), expected)
        checked += 1
    assert checked >= 2


@pytest.mark.parametrize("name", sorted(SCENES))
def test_unorm16_winners_are_the_predicted_codes_winners(name):
    """unorm16: the exact depth of each surface, encoded, predicts the winner at >= 99.9 % of the
    covered pixels (measured: 100 % and 99.99 %; the rest lie within float32 rounding of a code
    boundary)."""
    _, fb, prediction, _, _ = _case(name, "unorm16", "standard")
    agree = (prediction.winner == fb.object_id)[fb.coverage].mean()
    assert agree >= 0.999


@pytest.mark.gl
@pytest.mark.parametrize("name", sorted(SCENES))
@pytest.mark.parametrize("fmt,mode", CONFIGS)
def test_gl_fights_code_for_code(name, fmt, mode):
    """llvmpipe with real DEPTH_COMPONENT16 / 24 / 32F attachments, fed softraster's clip
    coordinates (one draw call per object): the same object and face at every pixel, and the same
    codes (stored values)."""
    scene, fb, _, _, fight = _case(name, fmt, mode)
    gl = _render(scene, backend="gl", mode="shared")
    np.testing.assert_array_equal(gl.object_id, fb.object_id)
    np.testing.assert_array_equal(gl.triangle_id, fb.triangle_id)
    np.testing.assert_array_equal(gl.depth, fb.depth)
    if fmt != "float32":
        np.testing.assert_array_equal(gl.depth_code, fb.depth_code)


def test_depth_separation_command(tmp_path):
    """softraster depth --separation S --json: per format the distance beyond which S is no longer
    told apart (the resolution crosses S there) and where the nearer wins half and a tenth of the
    time (the resolution crosses 2 S and 10 S); the text form; a bad S is one error line."""
    base = [sys.executable, "-m", "softraster", "depth", "--near", "0.1", "--far", "100", "--separation", "6e-4"]
    done = subprocess.run(base + ["--json"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)["separation"]
    assert set(report["formats"]) == set(D.BUFFER_FORMATS)
    for fmt, entry in report["formats"].items():
        for key, share in (("told_apart_until", 1.0), ("nearer_wins_half_beyond", 0.5),
                           ("nearer_wins_tenth_beyond", 0.1)):
            limit = entry[key]
            if limit is None:
                assert D.resolution(100.0, 0.1, 100.0, fmt) <= 6e-4 / share
                continue
            assert D.resolution(limit * (1 - 1e-6), 0.1, 100.0, fmt) <= 6e-4 / share < D.resolution(limit * (1 + 1e-6), 0.1, 100.0, fmt)
    assert 1.9 < report["formats"]["unorm16"]["told_apart_until"] < 2.1
    assert 31 < report["formats"]["unorm24"]["told_apart_until"] < 33
    assert report["formats"]["reversed_float32"]["told_apart_until"] is None
    # with the float32 error bound the nearer is certain to win only up to may_fight_from, before
    # told_apart_until (measured: unorm16 1.96, unorm24 11.5, float32 12.4, reversed float32 none)
    for fmt, entry in report["formats"].items():
        onset = entry["may_fight_from"]
        if onset is None:
            assert not Z.may_fight_at(np.geomspace(0.1, 100 - 6e-4, 4096), 6e-4, 0.1, 100.0, fmt).any()
            continue
        assert Z.may_fight_at(np.array([onset]), 6e-4, 0.1, 100.0, fmt)[0]
        assert not Z.may_fight_at(np.array([onset * (1 - 1e-6)]), 6e-4, 0.1, 100.0, fmt)[0]
        assert entry["told_apart_until"] is None or onset <= entry["told_apart_until"]
    assert 1.9 < report["formats"]["unorm16"]["may_fight_from"] < 1.98
    assert 11 < report["formats"]["unorm24"]["may_fight_from"] < 12
    assert report["formats"]["reversed_float32"]["may_fight_from"] is None
    text = subprocess.run(base, capture_output=True, text=True, timeout=60)
    assert text.returncode == 0 and "unorm24" in text.stdout and "31.7434" in text.stdout and "11.5242" in text.stdout
    for bad in ("0", "-1", "nan"):
        failed = subprocess.run(base[:-1] + [bad], capture_output=True, text=True, timeout=60)
        assert failed.returncode == 2 and "separation" in failed.stderr and "Traceback" not in failed.stderr


def test_figure_sheet_draws_the_predicted_boundary():
    """The z-fight figure: three panels (unorm16, unorm24, reversed float32); the white
    boundary of the prediction is drawn on the fighting formats and not on reversed float32."""
    from softraster.figures import BOUNDARY_COLOR, load_figure, render_figure

    figure = load_figure(REPO / "scenes" / "zfight_planes.toml", (192, 144))
    assert [p.label for p in figure.panels] == ["unorm16", "unorm24", "reversed float32"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sheet, images = render_figure(figure)
    white = [int(np.all(image == BOUNDARY_COLOR, axis=-1).sum()) for image in images]
    assert white[0] > 100 and white[1] > 50 and white[2] == 0, white
    for panel, image in zip(figure.panels, images):  # the outline is where the prediction says
        scene = panel.scene
        boundary = predict(list(scene.objects), scene.camera, scene.size, scene.depth_format,
                           scene.depth_mode).boundary()
        np.testing.assert_array_equal(np.all(image == BOUNDARY_COLOR, axis=-1) & boundary, boundary)


# ---- the bound on the computed depth's error (docs/depth.md, "The error of a fragment's depth") ----

def _random_triangles(rng, count, camera_far=100.0):
    """``count`` triangles of all shapes (a tenth of them slivers) at eye depths 0.3 to 90 before a
    camera that is not at the origin, under a model matrix that rotates, scales and moves them."""
    d = np.exp(rng.uniform(np.log(0.3), np.log(90.0), count))
    centre = np.stack([rng.uniform(-0.35, 0.35, count) * d, rng.uniform(-0.3, 0.3, count) * d, -d], axis=1)
    radius = d * rng.uniform(0.01, 0.12, count)
    offsets = rng.normal(size=(count, 3, 3))
    offsets /= np.linalg.norm(offsets, axis=2, keepdims=True)
    sliver = rng.random(count) < 0.1
    offsets[sliver, 2] = offsets[sliver, 0] + 0.02 * offsets[sliver, 2]  # nearly collinear corners
    eye_points = (centre[:, None, :] + radius[:, None, None] * offsets).reshape(-1, 3)
    camera = sr.Camera(eye=(1.5, -2.0, 3.0), target=(1.5, -2.0, 2.0), up=(0.0, 1.0, 0.0), fov_y=50.0,
                       near=0.1, far=camera_far)
    model = sr.model_matrix(translate=(1.5, -2.0, 3.0), rotate_deg=(0.0, 0.0, 0.0), scale=1.0)
    scale_rotate = sr.model_matrix(rotate_deg=(20.0, -35.0, 10.0), scale=2.5)
    # object-space positions whose world positions (model @ scale_rotate) are the eye points seen from the camera
    inverse = np.linalg.inv(scale_rotate)
    object_points = (np.c_[eye_points, np.ones(len(eye_points))] @ inverse.T)[:, :3]
    return object_points, np.arange(3 * count).reshape(count, 3), model @ scale_rotate, camera


def _fragments(bound, size):
    """(computed, exact, E, triangle) of every fragment of the bound's triangles (bounded ones)."""
    from softraster.interpolate import fragment_depth
    from softraster.rasterize import rasterize
    from softraster.triangle_setup import take_triangles

    tris = bound.triangles
    parts = []
    for chunk in rasterize(tris, size):
        keep = bound.bounded[chunk.triangle]
        t, i, j = chunk.triangle[keep], chunk.column[keep], chunk.row[keep]
        computed = fragment_depth(take_triangles(tris.depth_plane, t), i, j).astype(np.float64)
        parts.append((computed, bound.exact_depth(t, i, j), bound.bound(t, i, j), t, i, j))
    return [np.concatenate(column) for column in zip(*parts)]


@pytest.mark.parametrize("mode", ("standard", "reversed", "reversed_infinite"))
def test_the_depth_bound_holds_on_every_fragment_and_is_sharp(mode):
    """3000 triangles (slivers among them), every fragment: |computed - exact| <= E, and E is not
    loose by more than a factor 2.5 on the worst fragment, 10 on the median triangle (measured, 77 934
    fragments: the largest error is 0.56 to 0.69 of E; each triangle's largest a median 0.18 to 0.30 of its E)."""
    size = (160, 120)
    positions, faces, model, camera = _random_triangles(np.random.default_rng(7), 3000)
    bound, _ = Z.depth_bound(positions, faces, model, camera, size, "float32", mode)
    assert bound.bounded.size > 2900 and bound.bounded.mean() > 0.9  # the rest: clipped into pieces
    computed, exact, limit, triangle, _, _ = _fragments(bound, size)
    assert computed.size > 40000
    ratio = np.abs(computed - exact) / limit
    assert ratio.max() <= 1.0, ratio.max()
    assert ratio.max() >= 0.4, ratio.max()
    worst = np.zeros(bound.bounded.size)
    np.maximum.at(worst, triangle, ratio)
    assert np.median(worst[worst > 0]) >= 0.1, np.median(worst[worst > 0])


@pytest.mark.parametrize("mode", ("standard", "reversed", "reversed_infinite"))
def test_the_depth_bound_holds_on_the_clippers_pieces(mode):
    """Large triangles crossing the near plane and the sides of the view: the pieces the clipper
    makes are bounded too (their corners measured against the face's exact points with the
    clipper's weights) and no fragment of them exceeds its bound (measured: at most 0.69 to 0.86
    of E)."""
    rng = np.random.default_rng(11)
    count = 120
    d = np.exp(rng.uniform(np.log(0.3), np.log(60.0), count))
    centre = np.stack([rng.uniform(-0.6, 0.6, count) * d, rng.uniform(-0.5, 0.5, count) * d, -d], axis=1)
    offsets = rng.normal(size=(count, 3, 3))
    offsets /= np.linalg.norm(offsets, axis=2, keepdims=True)
    points = (centre[:, None, :] + (d * rng.uniform(0.3, 1.2, count))[:, None, None] * offsets).reshape(-1, 3)
    camera = sr.Camera(eye=(0, 0, 0), target=(0, 0, -1), up=(0, 1, 0), fov_y=50.0, near=0.1, far=100.0)
    size = (96, 72)
    bound, _ = Z.depth_bound(points, np.arange(3 * count).reshape(count, 3), np.eye(4), camera, size, "float32", mode)
    pieces = bound.triangles.piece
    assert pieces is not None and pieces.sum() > 100 and bound.bounded[pieces].all()
    computed, exact, limit, triangle, _, _ = _fragments(bound, size)
    on_piece = pieces[triangle]
    assert on_piece.sum() > 20000
    ratio = np.abs(computed - exact) / limit
    assert ratio.max() <= 1.0, ratio.max()


def test_the_float64_reference_is_exact_enough():
    """The "exact" depths are float64 (clip coordinates P V M p and the plane through the corners):
    against rational arithmetic (fractions.Fraction) on 60 fragments they are off by less than
    BOUND_SLACK * E, which the bound adds for them."""
    from fractions import Fraction

    size = (160, 120)
    positions, faces, model, camera = _random_triangles(np.random.default_rng(3), 200)
    bound, _ = Z.depth_bound(positions, faces, model, camera, size, "float32", "standard")
    computed, exact, limit, triangle, column, row = _fragments(bound, size)
    chosen = np.random.default_rng(0).choice(computed.size, 60, replace=False)
    width, height = size
    view = camera.view_matrix()
    projection = camera.projection_matrix(width / height)
    pv = [[sum(Fraction(projection[r, k]) * Fraction(view[k, c]) for k in range(4)) for c in range(4)] for r in range(4)]
    full = [[sum(pv[r][k] * Fraction(model[k, c]) for k in range(4)) for c in range(4)] for r in range(4)]
    face_of = bound.triangles.face
    for index in chosen:
        corners = []
        for vertex in faces[face_of[triangle[index]]]:
            p = [Fraction(v) for v in positions[vertex]] + [Fraction(1)]
            clip = [sum(full[r][c] * p[c] for c in range(4)) for r in range(4)]
            x, y, z = (clip[k] / clip[3] for k in range(3))
            corners.append((x * width / 2 + Fraction(width, 2), y * height / 2 + Fraction(height, 2), z / 2 + Fraction(1, 2)))
        px, py = Fraction(int(column[index])) + Fraction(1, 2), Fraction(int(row[index])) + Fraction(1, 2)
        (x0, y0, z0), (x1, y1, z1), (x2, y2, z2) = corners
        area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        b1 = ((px - x0) * (y2 - y0) - (x2 - x0) * (py - y0)) / area
        b2 = ((x1 - x0) * (py - y0) - (px - x0) * (y1 - y0)) / area
        rational = z0 + b1 * (z1 - z0) + b2 * (z2 - z0)
        assert abs(float(rational - Fraction(exact[index]))) <= Z.BOUND_SLACK * limit[index] / 16


def test_a_dropped_error_term_breaks_the_bound():
    """The soundness check can fail: without the corners' error term (the vertex stage, the divide,
    the viewport) the bound is exceeded on some fragments (measured: 0.8 %)."""
    size = (160, 120)
    positions, faces, model, camera = _random_triangles(np.random.default_rng(7), 1000)
    bound, _ = Z.depth_bound(positions, faces, model, camera, size, "float32", "standard")
    crippled = Z.DepthBound(**{**bound.__dict__, "corner_error": np.zeros_like(bound.corner_error)})
    computed, exact, _, triangle, column, row = _fragments(bound, size)
    assert (np.abs(computed - exact) > crippled.bound(triangle, column, row)).mean() > 0.002


# ---- the per-pixel classification ----

#: measured shares of the two-surface pixels the bounds leave undecided (numpy = GL shared mode),
#: per (scene, format, mode): the fight's own region where the error exceeds the code width.
UNDECIDED_SHARE = {
    ("zfight_planes", "unorm16", "standard"): 0.018, ("zfight_planes", "unorm24", "standard"): 0.334,
    ("zfight_planes", "float32", "standard"): 0.334, ("zfight_planes", "float32", "reversed"): 0.0,
    ("zfight_planes", "float32", "reversed_infinite"): 0.0, ("zfight_planes", "unorm24", "reversed"): 0.012,
    ("zfight_decal", "unorm16", "standard"): 0.014, ("zfight_decal", "unorm24", "standard"): 0.605,
    ("zfight_decal", "float32", "standard"): 0.605, ("zfight_decal", "float32", "reversed"): 0.538,
    ("zfight_decal", "float32", "reversed_infinite"): 0.536, ("zfight_decal", "unorm24", "reversed"): 0.360,
}


def _classified(name, fmt, mode):
    key = ("classified", name, fmt, mode)
    if key not in _CACHE:
        scene = _scene(name, fmt, mode)
        fb = _render(scene)
        _CACHE[key] = scene, fb, predict(list(scene.objects), scene.camera, scene.size, fmt, mode)
    return _CACHE[key]


@pytest.mark.parametrize("name", sorted(SCENES))
@pytest.mark.parametrize("fmt,mode", ALL_CONFIGS)
def test_every_decided_pixel_is_won_as_predicted(name, fmt, mode):
    """Every pixel whose winner the error bounds decide (near wins, far wins or ties, background) is
    won by that object in the render: 100 %; the two-surface pixels left undecided are the measured
    share (UNDECIDED_SHARE, to 0.005); the nearer wins certainly wherever the exact gap exceeds the
    margin (quantisation + both bounds: Prediction.may_fight), and no far-wins pixel lies outside it."""
    _, fb, prediction = _classified(name, fmt, mode)
    decided = (prediction.certain != Z.UNDECIDED) & fb.coverage
    np.testing.assert_array_equal(prediction.certain[decided], fb.object_id[decided])
    classes = prediction.classes()
    two = prediction.two & fb.coverage
    assert two.sum() > 500
    undecided = (classes == Z.UNDECIDED_CLASS)[two].mean()
    assert abs(undecided - UNDECIDED_SHARE[(name, fmt, mode)]) <= 0.005, undecided
    assert (classes == Z.NEAR)[two].sum() > 250  # decided pixels of two surfaces: not a vacuous check
    outside = two & ~prediction.may_fight()
    assert np.all(classes[outside] == Z.NEAR)
    far_wins = two & (fb.object_id != prediction.nearer)
    assert not (far_wins & ~prediction.may_fight()).any()


@pytest.mark.parametrize("name", sorted(SCENES))
@pytest.mark.parametrize("fmt", sorted(Z.BUFFER_SETUPS))
def test_no_far_wins_pixel_before_the_onset_distance(name, fmt):
    """``softraster depth --separation``'s per-distance onset (softraster.zfight.onset_distance, the
    same error bound on the view axis) and the pixels agree: no rendered far-wins pixel has its
    nearer surface closer than the onset for its separation (pixels binned by separation, each bin
    checked against the onset of its least separation, the earliest); and the pixels the bounds
    classify as possibly fighting lie no more than 2 % nearer than it (measured: 0.5 %; the per-pixel
    bound of a tilted plane exceeds the on-axis one by up to 22 %)."""
    depth_format, depth_mode = Z.BUFFER_SETUPS[fmt]
    scene, fb, prediction = _classified(name, depth_format, depth_mode)
    two = prediction.two & fb.coverage
    rows, cols = np.indices(prediction.nearer.shape)
    d1 = prediction.distance[np.maximum(prediction.nearer, 0), rows, cols]
    far_wins = two & (fb.object_id != prediction.nearer)
    may = two & prediction.may_fight()
    near, far = scene.camera.near, scene.camera.far
    checked = 0
    for chosen, slack in ((far_wins, 1.0), (may, 0.98)):
        if not chosen.any():
            continue
        separation, distance = prediction.separation[chosen], d1[chosen]
        edges = np.quantile(separation, np.linspace(0, 1, 9))
        for low, high in zip(edges[:-1], edges[1:]):
            group = (separation >= low) & (separation <= high)
            if not group.any():
                continue
            onset = Z.onset_distance(float(low), near, far, fmt)
            assert distance[group].min() >= slack * onset, (fmt, low, distance[group].min(), onset)
            checked += 1
    if fmt != "reversed_float32":
        assert checked > 0


@pytest.mark.gl
@pytest.mark.parametrize("name", sorted(SCENES))
@pytest.mark.parametrize("fmt,mode", ALL_CONFIGS)
def test_gl_full_mode_decided_pixels_agree(name, fmt, mode):
    """Full mode (GL's own float32 vertex shader): with the float32 vertex-transform bound
    (vertex_arithmetic="float32": gamma_16 |P||V||M||p|) every decided pixel is won by that object
    in llvmpipe too (where both renders cover it); more pixels are undecided than in shared mode (the
    clipper's pieces among them: their bound is made for softraster's vertex stage only)."""
    scene = _scene(name, fmt, mode)
    gl = _render(scene, backend="gl", mode="full")
    prediction = predict(list(scene.objects), scene.camera, scene.size, fmt, mode, vertex_arithmetic="float32")
    _, fb, shared = _classified(name, fmt, mode)
    covered = gl.coverage & fb.coverage
    decided = (prediction.certain != Z.UNDECIDED) & covered
    assert decided.sum() > 0.4 * covered.sum()
    np.testing.assert_array_equal(prediction.certain[decided], gl.object_id[decided])
    assert (prediction.certain == Z.UNDECIDED).sum() >= (shared.certain == Z.UNDECIDED).sum()


@pytest.mark.parametrize("arguments, name", [
    (("x", 1, 10, "float32"), "separation"), ((None, 1, 10, "float32"), "separation"), ((np.nan, 1, 10, "float32"), "separation"),
    ((np.inf, 1, 10, "float32"), "separation"), ((-1.0, 1, 10, "float32"), "separation"), ((True, 1, 10, "float32"), "separation"),
    ((np.array([0.01, 0.02]), 1, 10, "float32"), "separation"), ((1e300, 1, 10, "float32"), "separation"),
    ((0.01, "x", 10, "float32"), "near"), ((0.01, 0, 10, "float32"), "near"), ((0.01, -1, 10, "float32"), "near"),
    ((0.01, True, 10, "float32"), "near"), ((0.01, 1, 0.5, "float32"), "far"), ((0.01, 1, np.inf, "float32"), "far"),
    ((0.01, 1, 1e300, "unorm16"), "far"), ((0.01, 1, 10, "x"), "fmt"), ((0.01, 1, 10, None), "fmt"),
    ((0.01, 1, 10, ["float32"]), "fmt"), ((0.01, 1, 10, "unorm8"), "fmt"),
])
def test_onset_distance_checks_its_arguments(arguments, name):
    refused(lambda: Z.onset_distance(*arguments), f"{name}: expected")


@pytest.mark.parametrize("samples", ["x", 0, 1, -5, 1.5, True, None, 10**20])
def test_onset_distance_checks_its_samples(samples):
    refused(lambda: Z.onset_distance(0.01, 1, 10, "float32", samples=samples), "samples: expected an integer in [2, 100000]")


def test_onset_distance_of_coplanar_surfaces_is_the_near_plane():
    assert Z.onset_distance(0.0, 1.5, 20.0, "unorm24") == 1.5
    assert Z.onset_distance(np.array(6e-4), np.array(0.1), 100, "unorm16") == Z.onset_distance(6e-4, 0.1, 100.0, "unorm16")


@pytest.mark.parametrize("arguments, name", [
    (("x", 0.01, 1, 10, "float32"), "distance"), ((None, 0.01, 1, 10, "float32"), "distance"),
    (([[1, 2]], 0.01, 1, 10, "float32"), "distance"), ((np.full((2, 2), 2.0), 0.01, 1, 10, "float32"), "distance"),
    ((-3.0, 0.01, 1, 10, "float32"), "distance"), ((0.0, 0.01, 1, 10, "float32"), "distance"),
    (([True, False], 0.01, 1, 10, "float32"), "distance"), ((1e300, 0.01, 1, 10, "float32"), "distance"),
    ((2.0, "x", 1, 10, "float32"), "separation"), ((2.0, None, 1, 10, "float32"), "separation"),
    ((2.0, -1, 1, 10, "float32"), "separation"), ((2.0, np.nan, 1, 10, "float32"), "separation"),
    ((2.0, 1e300, 1, 10, "float32"), "separation"), ((2.0, 0.01, 1, 10, "x"), "fmt"),
    ((2.0, 0.01, 0, 10, "float32"), "near"), ((2.0, 0.01, 1, 0.5, "float32"), "far"),
])
def test_may_fight_at_checks_its_arguments(arguments, name):
    refused(lambda: Z.may_fight_at(*arguments), f"{name}: expected")


def test_the_axis_bound_and_the_prediction_check_their_arguments():
    objects = [sr.Object(sr.primitives.icosphere(1))]
    camera = sr.Camera()
    for call, words in [
        (lambda: Z.axis_window("x", 1, 10), "distance: expected real numbers"),
        (lambda: Z.axis_window(2.0, 1, 10, "x"), "depth_mode: expected one of"),  # was the reversed mapping, silently
        (lambda: Z.axis_error("x", 1, 10), "distance: expected real numbers"),
        (lambda: Z.axis_error(np.ones((2, 2)) * 2, 1, 10), "distance: expected a number or a 1-D array"),
        (lambda: Z.predict(objects, "x", (8, 8)), "camera: expected a softraster.Camera"),
        (lambda: Z.predict(objects, None, (8, 8)), "camera: expected a softraster.Camera"),
        (lambda: Z.predict(objects, camera, "x"), "size: expected two integers"),
        (lambda: Z.predict(objects, camera, (8, 8, 8)), "size: expected two integers"),
        (lambda: Z.predict(objects, camera, (8, 8), vertex_arithmetic=["x"]), "vertex_arithmetic: expected one of"),
        (lambda: Z.gamma("x", 2**-24), "n: expected an integer"),
        (lambda: Z.gamma(2**30, 2**-24), "n: expected a count with n u < 1"),
        (lambda: Z.gamma(3, 2.0), "u: expected a unit roundoff in (0, 1)"),
        (lambda: Z.rounding_bound("x"), "magnitude: expected real numbers"),
        (lambda: Z.code_margin(np.zeros(3), None), "setup: expected a softraster.depth_buffer.DepthSetup"),
        (lambda: Z.order_interval(np.zeros(3), np.zeros(3), "unorm24"), "setup: expected a softraster.depth_buffer.DepthSetup"),
        (lambda: Z.exact_distances("x", camera, (8, 8), np.zeros((8, 8), np.int64)), "item: expected a softraster.Object"),
        (lambda: Z.exact_distances(objects[0], camera, (8, 8), np.zeros((4, 4), np.int64)), "face_id: expected an (8, 8)"),
        (lambda: Z.depth_bound(objects[0].mesh.positions, objects[0].mesh.faces, np.eye(4), "x", (8, 8)), "camera: expected"),
        (lambda: Z.depth_bound(objects[0].mesh.positions, objects[0].mesh.faces, "x", camera, (8, 8)), "model: expected"),
        (lambda: Z.depth_bound(objects[0].mesh.positions, objects[0].mesh.faces, np.eye(4), camera, (8, 8), cull=3), "cull"),
    ]:
        refused(call, words)
    assert Z.gamma(16, Z.U32) == 16 * 2.0**-24 / (1 - 16 * 2.0**-24)


def test_no_share_is_predicted_where_the_float32_rounding_decides_the_winner():
    """Beyond 'told apart until' the nearer wins about S / r(d) of the pixels only where the two
    depths' float32 error is small beside the storage step: rendered on scenes/zfight_planes.toml
    (near 0.1, far 100, S = 6e-4) unorm16 gave 0.281, 0.128, 0.061 against 0.283, 0.128, 0.058
    predicted, but unorm24 and float32 gave 0.48, 0.56, 0.81 where 0.75, 0.36, 0.18 were
    predicted: their step (one code, or one float32 spacing below 1: about 6e-8) is below the
    error (about 1e-7). The report says '(rounding)' there instead of a distance."""
    from softraster.commands.depth import format_separation, separation_report
    from softraster.zfight import SHARE_ERROR_PART, axis_error, axis_window, share_predicted_at

    report = separation_report(6e-4, 0.1, 100.0)
    formats = report["formats"]
    assert formats["unorm16"]["share_by_rounding"] == []
    for fmt in ("unorm24", "float32"):
        assert "nearer_wins_half_beyond" in formats[fmt]["share_by_rounding"]
    for fmt, mode, step in (("unorm16", "standard", 1 / 65535), ("unorm24", "standard", 1 / 16777215)):
        d = formats[fmt]["nearer_wins_half_beyond"]
        error = float(np.ravel(axis_error(d, 0.1, 100.0, mode))[0] + np.ravel(axis_error(d + 6e-4, 0.1, 100.0, mode))[0])
        assert bool(np.ravel(share_predicted_at(d, 6e-4, 0.1, 100.0, fmt))[0]) == (error <= SHARE_ERROR_PART * step), fmt
    d = formats["float32"]["nearer_wins_half_beyond"]
    spacing = float(np.spacing(np.float32(np.ravel(axis_window(d, 0.1, 100.0))[0])))
    assert float(np.ravel(axis_error(d, 0.1, 100.0))[0]) > SHARE_ERROR_PART * spacing
    text = format_separation(report)
    assert "(rounding)" in text and "no share is predicted" in text
    assert "(rounding)" not in format_separation(separation_report(1e-3, 1.5, 20.0))


# --- round five of planted bugs: the survivors' tests ---------------------------------------------


def _prediction(window, margin, nearer, farther, certain=None):
    """A Prediction of K = 2 objects made by hand: exact window depths (2, H, W), the margins,
    the nearer / farther object and the certain winner (H, W); the other arrays are unused here."""
    window = np.asarray(window, np.float64)
    shape = window.shape[1:]
    unused = np.full(window.shape, np.nan)
    flat = np.full(shape, np.nan)
    return Z.Prediction(distance=unused, window=window, error=unused, low=unused, high=unused, stored=unused,
                             winner=np.zeros(shape, np.int64),
                             certain=np.zeros(shape, np.int64) if certain is None else np.asarray(certain, np.int64),
                             nearer=np.asarray(nearer, np.int64), farther=np.asarray(farther, np.int64),
                             margin=np.asarray(margin, np.float64), separation=flat, resolution=flat, ratio=flat)


def test_the_boundary_of_the_fight_includes_the_frames_edge():
    """The boundary is the outline of may_fight: its pixels with a 4-neighbour outside it *or on the
    image's edge* (the docstring's rule, computed here pixel by pixel). A fight that fills the
    frame is outlined along the frame; an inner blob by its own rim."""
    height, width = 6, 7
    gap = np.ones((height, width))
    gap[:, :5] = 0.0  # may fight in columns 0..4 (gap 0 <= margin), not in 5, 6
    window = np.stack([np.full((height, width), 0.5), 0.5 + gap])
    prediction = _prediction(window, np.full((height, width), 0.1), np.zeros((height, width)), np.ones((height, width)))
    inside = prediction.may_fight()
    assert inside[:, :5].all() and not inside[:, 5:].any()
    expected = np.zeros((height, width), bool)
    for r in range(height):
        for c in range(width):
            if inside[r, c]:
                neighbours = [(r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)]
                expected[r, c] = any(not (0 <= i < height and 0 <= j < width) or not inside[i, j] for i, j in neighbours)
    np.testing.assert_array_equal(prediction.boundary(), expected)
    assert expected[0, 2] and expected[height - 1, 2] and expected[3, 0]  # the frame's edge is outlined


def test_a_pixel_the_cleared_buffer_keeps_is_far_not_one():
    """classes(): with two surfaces at a pixel, the cleared buffer winning certainly (certain = -1)
    is FAR (the nearer does not win), as the docstring says; NEAR, UNDECIDED and ONE by hand."""
    certain = [[0, 1, -1, Z.UNDECIDED, -1]]
    prediction = _prediction(np.full((2, 1, 5), 0.5), np.zeros((1, 5)), [[0, 0, 0, 0, 0]], [[1, 1, 1, 1, -1]], certain)
    expected = [[Z.NEAR, Z.FAR, Z.FAR, Z.UNDECIDED_CLASS, Z.ONE]]
    np.testing.assert_array_equal(prediction.classes(), expected)


def test_the_code_margin_bounds_llvmpipes_float32_product_and_rint():
    """llvmpipe stores a float32 depth z as rint(float32(z (2^24 - 1))) (tests/test_depth_gl.py): the
    product rounded to float32 first, then to the nearest code (ties to even). Computed here in
    numpy's float32 for 20000 depths of every binade from 2^-8 up, the code never differs from the
    exact z (2^24 - 1) by more than code_margin(z) (2^24 - 1): half a code plus the product's
    rounding (three quarters of a code for depths in [1/4, 1/2), where that product is a multiple of 1/2)."""
    setup = depth_setup("unorm24")
    top = 2**24 - 1
    generator = np.random.default_rng(11)
    z = np.ldexp(generator.uniform(0.5, 1.0, 20000), generator.integers(-7, 1, 20000)).astype(np.float32)
    code = np.rint((z * np.float32(top)).astype(np.float64))  # float32 product, then rint
    error = np.abs(code - z.astype(np.float64) * top)
    assert error.max() > 0.5  # the precondition: the float32 product costs more than half a code
    assert np.all(error <= Z.code_margin(z.astype(np.float64), setup) * top * (1 + 1e-12))
