"""The depth mapping of a projection, both ways: the window depth of a point at a distance and
the distance of a window depth (the report's Z- and Z'-buffers), vectorised.

Distances are positive: ``d = -z_eye``. With P of :func:`softraster.transforms.perspective`::

    z_clip = (n+f)/(n-f) z_eye + 2nf/(n-f),   w_clip = -z_eye = d
    z_ndc  = z_clip / w_clip = (f+n)/(f-n) - 2nf / ((f-n) d)
    depth  = (z_ndc + 1) / 2                            (glDepthRange(0, 1))
           = a + b / d,  a = f / (f-n),  b = -n f / (f-n)

so window depth is affine in 1/d. The report's linearization inverts it:
``z_e = 2nf / (f + n - z_n (f - n))`` with ``z_n = 2 depth - 1``.

This module holds the equations only -- :func:`window_depth` / :func:`linearize` (the report's),
the infinite far plane, glOrtho, reversed Z (:func:`perspective_reversed`,
:func:`reversed_window_depth` / :func:`linearize_reversed`), their derivatives and the dispatch
by ``projection`` -- with the checks of their arguments. It sits in the foundation: the shading
stage (the Z'-buffer's :func:`linearize`) and the depth buffer stage (:func:`perspective_reversed`)
use it. :mod:`softraster.depth` re-exports every name and adds the precision analysis of
depth-buffer formats on top (docs/depth.md).

Arithmetic: every mapping and derivative computes in float32 when its array argument is
float32 (as a GLSL shader would, with near and far rounded to float32 first) and in float64
otherwise (Python numbers, ints and float64 arrays); the result has that dtype and the
argument's shape.
"""

from __future__ import annotations

import numpy as np

from .conventions import checked_flag, checked_number
from .errors import ParameterError
from .transforms import perspective

#: Projections of :func:`to_depth`, :func:`to_distance`, :func:`softraster.depth.resolution` and friends.
PROJECTIONS = ("perspective", "infinite", "orthographic")


# --------------------------------------------------------------------------- validation


def finite_number(name: str, value) -> float:
    """``value`` as a float if it is a finite real number, else ParameterError naming ``name``."""
    return checked_number(name, value, "a finite number")


def checked_planes(near, far=None, *, allow_zero_near: bool = False) -> tuple[float, float | None]:
    """Validate near (> 0, or >= 0 for orthographic) and far (> near), both finite."""
    n = finite_number("near", near)
    if n < 0.0 or (n == 0.0 and not allow_zero_near):
        expected = "a distance >= 0" if allow_zero_near else "a positive distance (near > 0)"
        raise ParameterError("near", expected, near)
    if far is None:
        return n, None
    f = finite_number("far", far)
    if f <= n:
        raise ParameterError("far", f"a distance greater than near = {n}", far)
    return n, f


def validate_planes(near, far, projection: str = "perspective") -> tuple[float, float]:
    """(near, far) as floats, or ParameterError naming the bad one: both finite, 0 < near < far
    (0 <= near for "orthographic"); also rejects an unknown ``projection``."""
    projection = checked_projection(projection)
    return checked_planes(near, far, allow_zero_near=projection == "orthographic")


def first_bad(array: np.ndarray, bad: np.ndarray):
    return array[bad].flat[0].item()


def depth_array(name: str, value, *, positive: bool = False) -> tuple[np.ndarray, np.dtype]:
    """``value`` as an array of the arithmetic dtype (float32 for float32 input, else float64)."""
    array = np.asarray(value)
    if array.dtype.kind not in "iuf" or array.dtype == np.bool_:
        raise ParameterError(name, "real numbers", value if array.ndim == 0 else array.dtype)
    dtype = np.dtype(np.float32 if array.dtype == np.float32 else np.float64)
    array = array.astype(dtype, copy=False)
    finite = np.isfinite(array)
    if not np.all(finite):
        raise ParameterError(name, "finite numbers", first_bad(array, ~finite))
    if positive and np.any(array <= 0):
        raise ParameterError(name, "positive distances (d = -z_eye > 0)", first_bad(array, array <= 0))
    return array, dtype


def checked_projection(projection: str) -> str:
    if projection not in PROJECTIONS:
        raise ParameterError("projection", f"one of {', '.join(PROJECTIONS)}", projection)
    return projection


# --------------------------------------------------------------------------- perspective


def depth_coefficients(near: float, far: float) -> tuple[float, float]:
    """(a, b) with window depth = a + b / d: a = f / (f - n), b = -n f / (f - n) (float64).

    Equivalently depth = (1/n - 1/d) / (1/n - 1/f): a linear interpolation of 1/d, not of d.
    """
    n, f = checked_planes(near, far)
    return f / (f - n), -n * f / (f - n)


def window_depth(distance, near: float, far: float):
    """Window depth in [0, 1] of points at ``distance`` (= -z_eye) from the eye.

    float32 input is computed in float32 by the closed form of z_clip / w_clip,
    z_ndc = (f + n) / (f - n) - 2 n f / ((f - n) d), then (z_ndc + 1) / 2 (so 5.96e-08, not 0, at
    the near plane): a float32 evaluation of the mapping with the cancellation of a float32
    pipeline, not the renderers' arithmetic bit for bit (softraster stores 0 at the near plane and
    0.930232525 at 10.75 with near 1.5, far 20, where this gives 0.930232584). float64 input uses the closed form
    f (d - n) / (d (f - n)) of the same function, which is exactly 0 at d = n and exactly 1 at
    d = f (the GL form gives -1.11e-16 at the near plane) and has no cancellation near n.
    distance: scalar or array (> 0); returns the same shape, float64 (or float32 for float32 input).
    """
    n, f = checked_planes(near, far)
    d, dtype = depth_array("distance", distance, positive=True)
    n, f = dtype.type(n), dtype.type(f)
    if dtype == np.float64:
        return f * (d - n) / (d * (f - n))
    z_ndc = (f + n) / (f - n) - dtype.type(2) * n * f / ((f - n) * d)
    return (z_ndc + dtype.type(1)) / dtype.type(2)


def linearize(depth, near: float, far: float):
    """The report's equation: distance z_e = 2nf / (f + n - z_n (f - n)), z_n = 2 depth - 1.

    The exact inverse of :func:`window_depth`. depth: window depth, scalar or array (finite;
    [0, 1] maps onto [near, far]). ``linearize(depth, n, f) / f`` is the Z'-buffer's gray.
    Returns the same shape, float64 (float32 for float32 input).
    """
    n, f = checked_planes(near, far)
    z, dtype = depth_array("depth", depth)
    n, f = dtype.type(n), dtype.type(f)
    z_n = dtype.type(2) * z - dtype.type(1)
    with np.errstate(divide="ignore", over="ignore"):  # a denominator that rounds to 0 (far / near ~ 1e36): inf
        return dtype.type(2) * n * f / (f + n - z_n * (f - n))


def window_depth_derivative(distance, near: float, far: float):
    """d depth / d distance = -b / d^2 = n f / ((f - n) d^2) of :func:`window_depth`. Same shape and dtype rule."""
    n, f = checked_planes(near, far)
    d, dtype = depth_array("distance", distance, positive=True)
    n, f = dtype.type(n), dtype.type(f)
    return n * f / (f - n) / (d * d)


def linearize_derivative(depth, near: float, far: float):
    """d distance / d depth = 4 n f (f - n) / (f + n - z_n (f - n))^2 of :func:`linearize`. Same shape and dtype rule."""
    n, f = checked_planes(near, far)
    z, dtype = depth_array("depth", depth)
    n, f = dtype.type(n), dtype.type(f)
    denominator = f + n - (dtype.type(2) * z - dtype.type(1)) * (f - n)
    return dtype.type(4) * n * f * (f - n) / (denominator * denominator)


# --------------------------------------------------------------------------- infinite far plane


def perspective_infinite(fov_y_deg: float, aspect: float, near: float) -> np.ndarray:
    """The limit far -> infinity of :func:`softraster.transforms.perspective`, (4, 4) float64::

        | c/a  0   0    0  |
        |  0   c   0    0  |
        |  0   0  -1  -2n  |
        |  0   0  -1    0  |
    """
    n, _ = checked_planes(near)
    matrix = perspective(fov_y_deg, aspect, n, 2.0 * n)  # validates fov and aspect
    matrix[2, 2:] = (-1.0, -2.0 * n)
    return matrix


def window_depth_infinite(distance, near: float):
    """Window depth with the far plane at infinity: z_ndc = 1 - 2n/d, depth = 1 - n/d (a = 1, b = -n).

    distance: scalar or array (> 0); same shape, float64 (float32 for float32 input).
    """
    n, _ = checked_planes(near)
    d, dtype = depth_array("distance", distance, positive=True)
    n = dtype.type(n)
    z_ndc = dtype.type(1) - dtype.type(2) * n / d
    return (z_ndc + dtype.type(1)) / dtype.type(2)


def linearize_infinite(depth, near: float):
    """Inverse of :func:`window_depth_infinite`: d = 2n / (1 - z_n), z_n = 2 depth - 1 (depth 1 is infinitely far)."""
    n, _ = checked_planes(near)
    z, dtype = depth_array("depth", depth)
    n = dtype.type(n)
    z_n = dtype.type(2) * z - dtype.type(1)
    with np.errstate(divide="ignore"):
        return dtype.type(2) * n / (dtype.type(1) - z_n)


def window_depth_infinite_derivative(distance, near: float):
    """d depth / d distance = n / d^2 of :func:`window_depth_infinite`."""
    n, _ = checked_planes(near)
    d, dtype = depth_array("distance", distance, positive=True)
    return dtype.type(n) / (d * d)


def linearize_infinite_derivative(depth, near: float):
    """d distance / d depth = 4n / (1 - z_n)^2 of :func:`linearize_infinite`."""
    n, _ = checked_planes(near)
    z, dtype = depth_array("depth", depth)
    one_minus = dtype.type(1) - (dtype.type(2) * z - dtype.type(1))
    with np.errstate(divide="ignore"):
        return dtype.type(4) * dtype.type(n) / (one_minus * one_minus)


# --------------------------------------------------------------------------- orthographic


def window_depth_orthographic(distance, near: float, far: float):
    """Window depth of glOrtho (:func:`softraster.transforms.orthographic`): linear in distance.

    z_ndc = (2d - (f + n)) / (f - n), depth = (d - n) / (f - n). near may be 0 here
    (glOrtho allows it); distance: any finite values. Same shape and dtype rule.
    """
    n, f = checked_planes(near, far, allow_zero_near=True)
    d, dtype = depth_array("distance", distance)
    n, f = dtype.type(n), dtype.type(f)
    z_ndc = dtype.type(2) * d / (f - n) - (f + n) / (f - n)
    return (z_ndc + dtype.type(1)) / dtype.type(2)


def linearize_orthographic(depth, near: float, far: float):
    """Inverse of :func:`window_depth_orthographic`: d = (z_n (f - n) + f + n) / 2."""
    n, f = checked_planes(near, far, allow_zero_near=True)
    z, dtype = depth_array("depth", depth)
    n, f = dtype.type(n), dtype.type(f)
    z_n = dtype.type(2) * z - dtype.type(1)
    return (z_n * (f - n) + (f + n)) / dtype.type(2)


def window_depth_orthographic_derivative(distance, near: float, far: float):
    """d depth / d distance = 1 / (f - n), broadcast to the shape of ``distance``."""
    n, f = checked_planes(near, far, allow_zero_near=True)
    d, dtype = depth_array("distance", distance)
    return np.full(d.shape, dtype.type(1) / (dtype.type(f) - dtype.type(n)), dtype=dtype)[()]


def linearize_orthographic_derivative(depth, near: float, far: float):
    """d distance / d depth = f - n, broadcast to the shape of ``depth``."""
    n, f = checked_planes(near, far, allow_zero_near=True)
    z, dtype = depth_array("depth", depth)
    return np.full(z.shape, dtype.type(f) - dtype.type(n), dtype=dtype)[()]


# --------------------------------------------------------------------------- reversed Z


def perspective_reversed(fov_y_deg: float, aspect: float, near: float, far: float, infinite: bool = False) -> np.ndarray:
    """The reversed-Z projection, (4, 4) float64: :func:`softraster.transforms.perspective` with
    its third row replaced, so that z_clip / w_clip is 1 at near and 0 at far (or infinity)::

        | c/a  0      0          0      |
        |  0   c      0          0      |
        |  0   0  n/(f-n)    nf/(f-n)   |       infinite far: (0, 0, 0, n)
        |  0   0     -1          0      |

    For glClipControl(GL_LOWER_LEFT, GL_ZERO_TO_ONE), whose clip volume is 0 <= z <= w and
    whose window depth is z_ndc (glDepthRange(0, 1)); verified against real GL in
    tests/test_depth_gl.py.
    """
    infinite = checked_flag("infinite", infinite)
    n, f = checked_planes(near, None if infinite else far)
    matrix = perspective(fov_y_deg, aspect, n, 2.0 * n if infinite else f)  # validates fov and aspect
    matrix[2, 2:] = (0.0, n) if infinite else (n / (f - n), n * f / (f - n))
    return matrix


def reversed_window_depth(distance, near: float, far: float, infinite: bool = False):
    """Reversed-Z window depth r = 1 - depth: 1 at near, 0 at far (0 at infinity when ``infinite``).

    The usual set-up: glClipControl(GL_LOWER_LEFT, GL_ZERO_TO_ONE) (depth = z_ndc), a float32
    depth buffer cleared to 0, glDepthFunc(GL_GREATER), and the projection
    :func:`perspective_reversed`, whose third row is ``(0, 0, n/(f-n), nf/(f-n))``
    (``(0, 0, 0, n)`` with infinite far). Then
    ``r = z_clip / w_clip = n (f - d) / ((f - n) d)`` (``n / d``), computed here that way.
    Same shape and dtype rule as :func:`window_depth`.
    """
    infinite = checked_flag("infinite", infinite)
    n, f = checked_planes(near, None if infinite else far)
    d, dtype = depth_array("distance", distance, positive=True)
    n = dtype.type(n)
    if infinite:
        return n / d
    f = dtype.type(f)
    z_clip = -(n / (f - n)) * d + n * f / (f - n)
    return z_clip / d


def linearize_reversed(reversed_depth, near: float, far: float, infinite: bool = False):
    """Inverse of :func:`reversed_window_depth`: d = n f / (n + r (f - n)) (``n / r`` when infinite)."""
    infinite = checked_flag("infinite", infinite)
    n, f = checked_planes(near, None if infinite else far)
    r, dtype = depth_array("reversed_depth", reversed_depth)
    n = dtype.type(n)
    with np.errstate(divide="ignore"):
        if infinite:
            return n / r
        f = dtype.type(f)
        return n * f / (n + r * (f - n))


#: The depth buffer modes :func:`eye_distance` reads (:data:`softraster.depth_buffer.DEPTH_MODES`).
EYE_DISTANCE_MODES = ("standard", "reversed", "reversed_infinite")


def eye_distance(depth, near: float, far: float, depth_mode: str = "standard"):
    """The eye-space distance z_e a window depth encodes in a depth buffer of ``depth_mode``:
    :func:`linearize` (the report's equation) for "standard", :func:`linearize_reversed` for
    "reversed" and "reversed_infinite" (inf where a reversed infinite depth is 0). In the type of
    ``depth`` (float32 stays float32, as GLSL computes; anything else float64). What the Z'-buffer
    program shows divided by far (:func:`softraster.shading.linear_depth_shader`, its GLSL twin in
    gl/shaders/linear_depth.frag), the viewer's inspector, stages and explain. ParameterError for
    another mode."""
    if depth_mode == "standard":
        return linearize(depth, near, far)
    if depth_mode not in EYE_DISTANCE_MODES:
        raise ParameterError("depth_mode", "standard, reversed or reversed_infinite", depth_mode)
    try:
        with np.errstate(divide="ignore"):
            return linearize_reversed(depth, near, far, infinite=depth_mode == "reversed_infinite")
    except ParameterError as error:  # named as here (linearize_reversed names it reversed_depth)
        if error.parameter != "reversed_depth":
            raise
        raise ParameterError("depth", error.expected, error.got) from None


# --------------------------------------------------------------------------- dispatch


#: The mapping, its inverse and their derivatives per projection: projection -> {what: function}.
#: "infinite" functions take (x, near): far is ignored there (but still validated).
PROJECTION_FUNCTIONS = {
    "perspective": {"depth": window_depth, "distance": linearize,
                    "depth_derivative": window_depth_derivative, "distance_derivative": linearize_derivative},
    "infinite": {"depth": window_depth_infinite, "distance": linearize_infinite,
                 "depth_derivative": window_depth_infinite_derivative,
                 "distance_derivative": linearize_infinite_derivative},
    "orthographic": {"depth": window_depth_orthographic, "distance": linearize_orthographic,
                     "depth_derivative": window_depth_orthographic_derivative,
                     "distance_derivative": linearize_orthographic_derivative},
}


def _dispatch(what: str, value, near: float, far: float, projection: str):
    projection = checked_projection(projection)
    function = PROJECTION_FUNCTIONS[projection][what]
    if projection == "infinite":
        checked_planes(near, far)
        return function(value, near)
    return function(value, near, far)


def to_depth(distance, near: float, far: float, projection: str = "perspective"):
    """Window depth of ``distance`` by ``projection`` (far is ignored by "infinite" but still validated)."""
    return _dispatch("depth", distance, near, far, projection)


def to_distance(depth, near: float, far: float, projection: str = "perspective"):
    """Distance of window ``depth`` by ``projection``: the inverse of :func:`to_depth`."""
    return _dispatch("distance", depth, near, far, projection)


def depth_derivative(distance, near: float, far: float, projection: str = "perspective"):
    """d depth / d distance at ``distance`` for ``projection``. Same shape and dtype rule."""
    return _dispatch("depth_derivative", distance, near, far, projection)


def distance_derivative(depth, near: float, far: float, projection: str = "perspective"):
    """d distance / d depth at window ``depth`` for ``projection``: 1 / depth_derivative there."""
    return _dispatch("distance_derivative", depth, near, far, projection)
