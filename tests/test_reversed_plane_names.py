"""Reversed Z names its depth planes in the camera's terms (a new user's report: every message
said "far" for the near plane). With glClipControl's zero-to-one range the reversed projection
maps the near plane to z = w and the far plane (infinity for reversed_infinite) to z = 0, so the
clipper's plane 5 (z <= w) is the near plane there and plane 4 (z >= 0) the far one. The truth
here is the camera's geometry: a point nearer than ``near`` (or farther than ``far``) must be
outside the plane called near (far)."""

from __future__ import annotations

import numpy as np
import pytest

import softraster as sr
from softraster.clipping import near_far_bits, outcodes, plane_names
from softraster.depth_buffer import depth_setup
from softraster.explain import explain_pixel

CAMERA = sr.Camera(eye=(0.0, 0.0, 3.0), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov_y=45.0, near=2.0, far=4.0)


@pytest.mark.parametrize("mode", ["standard", "reversed", "reversed_infinite"])
def test_the_plane_called_near_is_the_one_a_point_before_near_is_outside(mode):
    setup = depth_setup("float32", mode)
    projection = setup.projection_matrix(CAMERA, 1.0)
    near_bit, far_bit = near_far_bits(setup.clip_range)
    names = plane_names(setup.clip_range)
    assert names[near_bit.bit_length() - 1].startswith("near (") and names[far_bit.bit_length() - 1].startswith("far (")
    for distance, expected in ((1.0, near_bit), (3.0, 0), (8.0, 0 if setup.infinite else far_bit)):
        clip = (projection @ np.array([0.0, 0.0, -distance, 1.0])).astype(np.float32)  # eye space: -z ahead
        assert int(outcodes(clip[None], setup.clip_range)[0]) == expected, (mode, distance)


def test_the_names_of_gls_default_range_are_unchanged():
    assert plane_names() == ("right (x <= w)", "left (x >= -w)", "top (y <= w)", "bottom (y >= -w)",
                             "near (z >= -w)", "far (z <= w)")
    assert plane_names("zero_to_one")[4:] == ("far (z >= 0)", "near (z <= w)")
    assert near_far_bits() == (16, 32) and near_far_bits("zero_to_one") == (32, 16)


@pytest.mark.parametrize("mode", ["reversed", "reversed_infinite"])
def test_reversed_z_warns_of_the_near_plane_when_the_mesh_is_nearer(mode):
    mesh = sr.primitives.icosphere(1)
    near_camera = CAMERA.replace(near=4.5, far=40.0)  # the whole sphere (distance 2 to 4) between the eye and near
    with pytest.warns(sr.SoftrasterWarning, match="lie between the camera and the near plane"):
        sr.render(mesh, near_camera, (32, 32), depth_mode=mode)
    if mode == "reversed":  # reversed_infinite has no far plane
        far_camera = CAMERA.replace(near=0.5, far=1.5)  # the whole sphere beyond far
        with pytest.warns(sr.SoftrasterWarning, match="lie beyond the far plane"):
            sr.render(mesh, far_camera, (32, 32), depth_mode=mode)


@pytest.mark.parametrize("mode", ["standard", "reversed", "reversed_infinite"])
def test_explain_names_the_plane_that_cuts_a_face_near(mode):
    """A triangle from 1 to 3 in front of the eye, cut by the near plane at 2 (far 40, far
    behind it): an explained pixel of it has its corners outside 'near' only, and the clipper's cut
    is named near, in every depth mode."""
    triangle = sr.Mesh(positions=np.array([[-1.0, -1.0, 2.0], [1.0, -1.0, 2.0], [0.0, 1.0, 0.0]]),
                       faces=np.array([[0, 1, 2]]), name="tilted")
    camera = CAMERA.replace(near=2.0, far=40.0)
    drawn = sr.render(triangle, camera, (32, 32), depth_mode=mode)
    rows, columns = np.nonzero(drawn.triangle_id == 0)
    assert rows.size > 0
    report = explain_pixel(triangle, (int(columns[0]), int(rows[0])), camera=camera, size=(32, 32), depth_mode=mode)
    assert report["triangle_id"] == 0 and report["clipping"]["status"] == "clipped"
    outside = report["clipping"]["outside"]  # (the two near corners are outside the sides too)
    assert ["near" in corner for corner in outside] == [True, True, False]
    assert not any("far" in corner for corner in outside)
    assert "near" in [cut["name"].split(" ")[0] for cut in report["clipping"]["cuts"]]
    assert "far" not in [cut["name"].split(" ")[0] for cut in report["clipping"]["cuts"]]
