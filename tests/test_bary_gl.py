"""Barycentrics against OpenGL: a bound with its measured reason.

softraster interpolates the perspective-correct barycentrics in float64 from the unsnapped
float32 window positions; llvmpipe sets up a float32 plane per attribute, anchored at the
window origin, and evaluates it at the pixel centre (x, y). The rounding of that evaluation is
a few float32 ulps of the terms ``dadx * x`` and ``dady * y``, and the gradient of a barycentric
is at most 1 / h per pixel, h the triangle's least altitude in pixels. Hence, per pixel,

    |bary_numpy - bary_gl| <= C * 2^-24 * (1 + (x + y) / h)

Measured over the cases of tests/test_gl_parity.py (both modes, depth shading, faces in front
of the camera): the ratio of the difference to ``2^-24 (1 + (x + y) / h)`` is at most 3
in every case but two with clipped faces: near_plane_cuts_sphere (5.5 shared, 10.4 full) and
crosses_all_four_edges (21.1 full: llvmpipe's clipper interpolates the varyings in float32
too); C = 32. Sub-pixel triangles far
from the origin are where the absolute difference peaks: 2.15e-3 on icosphere(7) at 128 x 128
(full mode; ratio 2.0), 5.1e-4 on spot at fov 10 (issue 17 quotes 3.35e-4 on spot), 6.4e-4 on
the culled torus in flat shading. :data:`ABSOLUTE` = 3e-3 bounds every same-triangle pixel of
these cases, those of faces with a corner behind the camera (which the per-pixel bound skips)
included.

A barycentric computed screen-linearly instead of perspective-correctly is off by up to ~0.1 on
these cases: both bounds fail it.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np
import pytest

import softraster as sr
from softraster.testing import running_in_ci

pytestmark = pytest.mark.gl

#: The constant of the per-pixel bound (measured ratio: at most 21.1).
C = 32.0
#: Every same-triangle pixel (measured: at most 2.15e-3, icosphere(7) at 128 x 128).
ABSOLUTE = 3e-3


def mesh_from_shared(name: str) -> sr.Mesh:
    folders = [Path(p) for p in os.environ.get("SOFTRASTER_MESH_PATH", "").split(os.pathsep) if p]
    folders.append(Path(__file__).resolve().parent.parent.parent / "shared" / "meshes")
    for folder in folders:
        if (folder / name).is_file():
            return sr.load_mesh(str(folder / name)).normalized()
    message = f"{name} not found in {folders} (set SOFTRASTER_MESH_PATH)"
    if running_in_ci():
        pytest.fail(message, pytrace=False)
    pytest.skip(message)


CASES = {  # name: (mesh, camera, size, (translate, rotate_deg, scale), shading)
    "torus": (sr.primitives.torus, sr.Camera(eye=(0.0, 0.0, 4.0)), (192, 160), ((0, 0, 0), (35, 20, 0), 1.0), "depth"),
    "torus_clipped_on_all_sides": (sr.primitives.torus, sr.Camera(eye=(0.0, 0.0, 4.0)), (192, 160),
                                   ((0, 0, 0), (70, 0, 10), 2.6), "depth"),
    "torus_flat_culled": (sr.primitives.torus, sr.Camera(eye=(0.0, 0.0, 4.0)), (192, 160),
                          ((0, 0, 0), (40, 0, 0), 1.0), "flat"),
    "near_plane_cuts_sphere": (lambda: sr.primitives.icosphere(3), sr.Camera(eye=(0.3, 0.2, 1.8), near=1.5, far=20.0),
                               (192, 160), ((0, 0, 0), (0, 0, 0), 1.0), "depth"),
    "many_tiny_triangles": (lambda: sr.primitives.icosphere(7), sr.Camera(eye=(0.0, 0.0, 4.0)), (128, 128),
                            ((0, 0, 0), (0, 0, 0), 1.0), "depth"),
    "spot_fov_10": (lambda: mesh_from_shared("spot_triangulated.obj"), sr.Camera(eye=(0.0, 0.3, 12.0), fov_y=10.0),
                    (256, 256), ((0, 0, 0), (0, 0, 0), 1.0), "depth"),
}


def least_altitudes(clip: np.ndarray, faces: np.ndarray, size) -> tuple[np.ndarray, np.ndarray]:
    """(F,) least altitude in pixels of each face's projection (float64), and (F,) whether all
    three corners are in front of the camera (w > 0), where that projection is a triangle."""
    width, height = size
    clip = clip.astype(np.float64)
    front = (clip[faces][..., 3] > 0).all(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        window = np.stack([(clip[:, 0] / clip[:, 3] + 1) * width / 2, (clip[:, 1] / clip[:, 3] + 1) * height / 2], 1)
        corners = window[faces]
        edges = [corners[:, (k + 2) % 3] - corners[:, (k + 1) % 3] for k in range(3)]
        doubled_area = np.abs(edges[0][:, 0] * edges[1][:, 1] - edges[0][:, 1] * edges[1][:, 0])
        longest = np.max([np.hypot(e[:, 0], e[:, 1]) for e in edges], axis=0)
        return doubled_area / longest, front & np.isfinite(doubled_area / longest)


@pytest.mark.parametrize("mode", ["shared", "full"])
@pytest.mark.parametrize("name", sorted(CASES))
def test_barycentrics_agree_with_gl_within_the_float32_plane_bound(name, mode):
    build, camera, size, (translate, rotate, scale), shading = CASES[name]
    mesh = build()
    model = sr.model_matrix(translate=translate, rotate_deg=rotate, scale=scale)
    cull = "back" if name == "torus_flat_culled" else "none"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sr.SoftrasterWarning)
        numpy_fb = sr.render(mesh, camera, size, shading, model=model, cull=cull)
        gl_fb = sr.render(mesh, camera, size, shading, model=model, cull=cull, backend="gl", gl_mode=mode)
    same = numpy_fb.coverage & (numpy_fb.triangle_id == gl_fb.triangle_id)
    assert same.sum() > 1000
    difference = np.abs(numpy_fb.bary.astype(np.float64) - gl_fb.bary.astype(np.float64)).max(axis=-1)[same]
    assert difference.max() <= ABSOLUTE, f"{name} {mode}: barycentrics differ by {difference.max():.3g}"
    altitude, front = least_altitudes(sr.clip_coordinates(mesh, camera, size, model), mesh.faces, size)
    rows, columns = np.nonzero(same)
    x, y = columns + 0.5, (size[1] - 1 - rows) + 0.5  # window position of the pixel centre, y up
    face = numpy_fb.triangle_id[same]
    bound = C * 2.0**-24 * (1.0 + (x + y) / altitude[face])
    checked = front[face]
    assert checked.sum() > 0.9 * same.sum()
    over = checked & (difference > bound)
    assert not over.any(), (f"{name} {mode}: {int(over.sum())} pixels over the bound, worst ratio "
                            f"{(difference[checked] / bound[checked]).max() * C:.1f} (C = {C})")
