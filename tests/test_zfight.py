"""Z-fighting predicted and shown (issue 14, section 3): scenes/zfight_*.toml fight in unorm16,
unorm24 (and the standard float32 buffer) and not with reversed float32; the fighting pixels
agree with the prediction of softraster.zfight (exact geometry, softraster.depth's storage
models) and with llvmpipe code for code; ``softraster depth --separation``; the figure sheet.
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
from softraster.zfight import predict

REPO = Path(__file__).resolve().parent.parent
CONFIGS = (("unorm16", "standard"), ("unorm24", "standard"), ("float32", "standard"), ("float32", "reversed"))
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
    text = subprocess.run(base, capture_output=True, text=True, timeout=60)
    assert text.returncode == 0 and "unorm24" in text.stdout and "31.7434" in text.stdout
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
