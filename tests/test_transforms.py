"""The matrices against Handmade Math's formulas, written out independently here."""

import math

import numpy as np
import pytest

import softraster as sr
from softraster import transforms


@pytest.mark.parametrize("fov, aspect, near, far", [(45.0, 1.0, 1.5, 20.0), (90.0, 16 / 9, 0.1, 100.0), (10.0, 0.5, 2.0, 3.0)])
def test_perspective_equals_hmm_formula(fov, aspect, near, far):
    cot = 1.0 / math.tan(math.radians(fov) / 2)
    expected = np.zeros((4, 4))
    expected[0, 0] = cot / aspect
    expected[1, 1] = cot
    expected[2, 2] = (near + far) / (near - far)
    expected[2, 3] = 2 * near * far / (near - far)
    expected[3, 2] = -1.0
    np.testing.assert_allclose(sr.perspective(fov, aspect, near, far), expected, rtol=1e-15, atol=0)


def test_perspective_maps_near_and_far_to_ndc_bounds():
    P = sr.perspective(60.0, 1.3, 1.5, 20.0)
    for distance, z_ndc in ((1.5, -1.0), (20.0, 1.0)):
        clip = P @ np.array([0.0, 0.0, -distance, 1.0])
        assert clip[2] / clip[3] == pytest.approx(z_ndc, abs=1e-12)


def test_look_at_maps_eye_to_origin_and_target_onto_minus_z():
    eye, target, up = np.array([3.0, -2.0, 7.0]), np.array([0.5, 1.0, -1.0]), np.array([0.0, 1.0, 0.0])
    V = sr.look_at(eye, target, up)
    np.testing.assert_allclose(V @ np.append(eye, 1), [0, 0, 0, 1], atol=1e-12)
    mapped = V @ np.append(target, 1)
    np.testing.assert_allclose(mapped[:2], [0, 0], atol=1e-12)
    assert mapped[2] == pytest.approx(-np.linalg.norm(target - eye))
    np.testing.assert_allclose(V[:3, :3] @ V[:3, :3].T, np.eye(3), atol=1e-12)  # a rotation
    assert np.linalg.det(V[:3, :3]) == pytest.approx(1.0)
    # the up vector stays in the upper half of the image
    assert (V[:3, :3] @ up)[1] > 0


def test_model_matrix_order_is_T_Rz_Ry_Rx_S():
    M = sr.model_matrix(translate=(1, 2, 3), rotate_deg=(90, 0, 0), scale=2.0)
    # x-rotation by 90 degrees takes +y to +z; scale 2 first, then translate
    np.testing.assert_allclose(M @ [0, 1, 0, 1], [1, 2, 5, 1], atol=1e-12)
    M2 = sr.model_matrix(rotate_deg=(90, 90, 0))
    # Rx first (y -> z), then Ry (z -> x)
    np.testing.assert_allclose(M2 @ [0, 1, 0, 1], [1, 0, 0, 1], atol=1e-12)


def test_normal_matrix_keeps_normals_perpendicular_under_nonuniform_scale():
    M = sr.model_matrix(rotate_deg=(20, 30, 40), scale=(1.0, 3.0, 0.5))
    tangent = np.array([1.0, -1.0, 0.0])
    normal = np.array([1.0, 1.0, 0.0])
    assert (M[:3, :3] @ tangent) @ (sr.normal_matrix(M) @ normal) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize(
    "changes, parameter",
    [({"near": 0.0}, "near"), ({"near": -1.0}, "near"), ({"far": 1.0}, "far"), ({"fov_y": 0.0}, "fov_y"),
     ({"fov_y": 180.0}, "fov_y"), ({"eye": (0, 0, float("nan"))}, "eye"), ({"up": (0, 0, 1)}, "up"),
     ({"target": (0, 0, 5)}, "target"), ({"eye": (1, 2)}, "eye"), ({"fov_y": float("inf")}, "fov_y")],
)
def test_bad_camera_values_name_the_parameter(changes, parameter):
    with pytest.raises(sr.ParameterError) as error:
        sr.Camera(**changes)
    assert error.value.parameter == parameter
    assert isinstance(error.value, sr.SoftrasterError) and isinstance(error.value, ValueError)


def test_rotations_take_a_finite_angle_in_degrees():
    import warnings

    from softraster import transforms

    for rotation in (transforms.rotation_x, transforms.rotation_y, transforms.rotation_z):
        for degrees in ("x", None, math.nan, math.inf, True, 10**400):
            with warnings.catch_warnings():
                warnings.simplefilter("error")
                with pytest.raises(sr.ParameterError, match=r"^degrees: expected a finite angle in degrees"):
                    rotation(degrees)
        assert np.array_equal(rotation(np.float32(30.0)), rotation(30.0))


def test_normal_matrix_of_a_scale_whose_inverse_overflows_is_refused_without_a_warning():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(sr.ParameterError, match=r"^model: expected an upper-left 3x3 block whose inverse is finite"):
            sr.normal_matrix(np.diag([1e-320, 1e-320, 1e-320, 1.0]))
        assert np.allclose(sr.normal_matrix(np.diag([1e-120, 1e-120, 1e-120, 1.0])), np.eye(3) * 1e120)


# --- round five of planted bugs: the survivors' tests ---------------------------------------------


def test_orthographic_maps_an_off_centre_box_onto_the_ndc_cube():
    """glOrtho's box [l, r] x [b, t] x [-n, -f] (eye space, the camera looking down -z) maps onto
    [-1, 1]^3 corner for corner (the glOrtho specification), for a box that is not centred on the
    axis: (l, b, -n) -> (-1, -1, -1), (r, t, -f) -> (1, 1, 1), the centre to the origin."""
    left, right, bottom, top, near, far = -1.0, 3.0, 2.0, 6.0, 0.5, 8.5
    M = sr.orthographic(left, right, bottom, top, near, far)
    for point, expected in (((left, bottom, -near), (-1, -1, -1)), ((right, top, -far), (1, 1, 1)),
                            ((right, bottom, -near), (1, -1, -1)), ((left, top, -far), (-1, 1, 1)),
                            (((left + right) / 2, (bottom + top) / 2, -(near + far) / 2), (0, 0, 0))):
        np.testing.assert_allclose(M @ np.append(point, 1.0), np.append(expected, 1.0), rtol=0, atol=1e-15)


@pytest.mark.parametrize("rotation, axis, start, end", [
    (transforms.rotation_x, "x", (0, 1, 0), (0, 0, 1)),
    (transforms.rotation_y, "y", (0, 0, 1), (1, 0, 0)),
    (transforms.rotation_z, "z", (1, 0, 0), (0, 1, 0)),
])
def test_each_rotation_turns_counter_clockwise_looking_down_its_axis(rotation, axis, start, end):
    """A right-handed rotation by +90 degrees about an axis takes the next axis of the cycle
    x -> y -> z -> x onto the one after it (counter-clockwise seen from the axis' positive end):
    Rx: +y -> +z, Ry: +z -> +x, Rz: +x -> +y; and +30 degrees has the sine where the cycle says."""
    np.testing.assert_allclose(rotation(90.0) @ np.append(start, 1.0), np.append(end, 1.0), atol=1e-15)
    turned = rotation(30.0) @ np.append(start, 1.0)
    np.testing.assert_allclose(turned[:3], 0.8660254037844387 * np.asarray(start) + 0.5 * np.asarray(end), atol=1e-15)


def test_model_matrix_rotates_about_z_counter_clockwise():
    """rotate_deg = (0, 0, 90) turns +x onto +y (then the translation): the z rotation of the
    model matrix has the right-handed sense, as x and y have."""
    M = sr.model_matrix(translate=(0.0, 0.0, -2.0), rotate_deg=(0.0, 0.0, 90.0))
    np.testing.assert_allclose(M @ [1.0, 0.0, 0.0, 1.0], [0.0, 1.0, -2.0, 1.0], atol=1e-15)


@pytest.mark.parametrize("rotate", [(0.0, 0.0, 0.0), (20.0, 30.0, 40.0), (10.0, -70.0, 5.0)])
def test_the_normal_matrix_of_scales_far_apart_is_the_inverse_transpose(rotate):
    """A model scaled by (1, 1e-160, 3e-170) is invertible in float64, but one power of two for the
    whole block left its determinant near 1e-321, and normal_matrix refused it (so did every render,
    a depth view too). Each column and row now gets its own power of two when the whole block's
    fails: the inverse transpose within a few ulps of LAPACK's, per column; a singular block and
    one whose inverse exceeds float64 are still refused."""
    model = sr.model_matrix(rotate_deg=rotate, scale=(1.0, 1e-160, 3e-170))
    normal = sr.normal_matrix(model)
    expected = np.linalg.inv(model[:3, :3]).T
    assert np.all(np.abs(normal - expected) <= 1e-15 * np.abs(expected).max(axis=0, keepdims=True))
    with pytest.raises(sr.ParameterError, match="model: expected an invertible upper-left 3x3 block"):
        sr.normal_matrix(np.array([[1.0, 1.0, 0, 0], [1.0, 1.0, 0, 0], [0, 0, 1e-200, 0], [0, 0, 0, 1.0]]))
    with pytest.raises(sr.ParameterError, match="inverse is finite in float64"):
        sr.normal_matrix(sr.model_matrix(scale=(1.0, 1e-160, 1e-320)))
