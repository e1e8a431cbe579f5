"""Matrices of the pipeline: perspective, look-at, model, normal matrix.

Conventions (see docs/conventions.md): column vectors, ``p_clip = P @ V @ M @ p``,
right-handed eye space with the camera looking down -z, matrices in float64.

``perspective`` is Handmade Math 1.10's (and later's) ``HMM_Perspective(FOV, AspectRatio, Near,
Far)`` (FOV in degrees, *vertical*), which is gluPerspective. Handmade Math 1.0 to 1.9 took a
*horizontal* FOV instead (``Elements[0][0] = 1 / TanThetaOver2``, ``Elements[1][1] =
AspectRatio / TanThetaOver2``); 1.10.0 (2019) switched to the vertical one. The report's printed
``1 / tan(fov / 2)`` in the y slot is 1.10's (docs/depth.md, erratum 2). With
``c = cot(fov_y / 2)``, ``a = aspect``, ``n = near``, ``f = far``::

        | c/a  0        0             0      |
    P = |  0   c        0             0      |
        |  0   0   (n+f)/(n-f)   2nf/(n-f)   |
        |  0   0       -1             0      |

The report prints a garbled version of this matrix (docs/depth.md, erratum 1).
"""

from __future__ import annotations

import math

import numpy as np

from .conventions import (COORDINATE_MAX, checked_number, finite_vector, matrix_product, real_array, vector_dot,
                          vector_length)
from .errors import ParameterError


#: The smallest near plane distance and the smallest vertical field of view (degrees): 1 / tan(fov / 2)
#: is then at most 1.2e8, far inside float32's range.
NEAR_MIN, FOV_MIN = 1e-18, 1e-6


def validate_projection(fov_y: float, aspect: float, near: float, far: float) -> tuple[float, float, float, float]:
    """(fov_y, aspect, near, far) as floats; ParameterError unless 0 < fov_y < 180, aspect > 0 and
    0 < near < far (all finite real numbers, :func:`softraster.conventions.checked_number`)."""
    given = {"fov_y": fov_y, "aspect": aspect, "near": near, "far": far}  # shown as given
    fov_y, aspect, near, far = (checked_number(name, value, "a finite number") for name, value in given.items())
    if not 0.0 < fov_y < 180.0:
        raise ParameterError("fov_y", "degrees in the open interval (0, 180)", given["fov_y"])
    if fov_y < FOV_MIN:
        raise ParameterError("fov_y", f"at least {FOV_MIN:g} degrees (1 / tan(fov_y / 2) must stay in float32's range)",
                             given["fov_y"])
    if aspect <= 0.0:
        raise ParameterError("aspect", "a positive width / height ratio", given["aspect"])
    if near <= 0.0:
        raise ParameterError("near", "a positive distance (near > 0)", given["near"])
    if near < NEAR_MIN:
        raise ParameterError("near", f"a distance of at least {NEAR_MIN:g}", given["near"])
    if far <= near:
        raise ParameterError("far", f"a distance greater than near = {given['near']}", given["far"])
    if far > COORDINATE_MAX:
        raise ParameterError("far", f"a distance of at most {COORDINATE_MAX:g} (2 near far must not overflow; for "
                             "no far plane use depth_mode='reversed_infinite')", given["far"])
    return fov_y, aspect, near, far


def perspective(fov_y_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """HMM_Perspective / gluPerspective, drawn in the module docstring.

    fov_y_deg: vertical field of view in degrees, 0 < fov < 180.
    Returns P (4, 4) float64.
    """
    fov_y_deg, a, n, f = validate_projection(fov_y_deg, aspect, near, far)
    c = 1.0 / math.tan(math.radians(fov_y_deg) / 2.0)
    if not math.isfinite(c / a) or c / a == 0.0:
        raise ParameterError("aspect", f"a width / height ratio whose x scale cot(fov_y / 2) / aspect is finite "
                             f"and not 0 (fov_y {fov_y_deg})", aspect)
    return np.array(
        [
            [c / a, 0.0, 0.0, 0.0],
            [0.0, c, 0.0, 0.0],
            [0.0, 0.0, (n + f) / (n - f), 2.0 * n * f / (n - f)],
            [0.0, 0.0, -1.0, 0.0],
        ],
        dtype=np.float64,
    )


def orthographic(left: float, right: float, bottom: float, top: float, near: float, far: float) -> np.ndarray:
    """glOrtho: maps the box to NDC [-1, 1]^3 (z_ndc = -1 at distance near).

    With ``w = r - l``, ``h = t - b``, ``d = f - n``::

        | 2/w   0     0    -(r+l)/w |
        |  0   2/h    0    -(t+b)/h |
        |  0    0   -2/d   -(f+n)/d |
        |  0    0     0        1    |

    Returns (4, 4) float64.
    """
    left, right, bottom, top, near, far = (checked_number(name, value) for name, value in (
        ("left", left), ("right", right), ("bottom", bottom), ("top", top), ("near", near), ("far", far)))
    if right == left or top == bottom:
        raise ParameterError("orthographic box", "right != left and top != bottom")
    if far == near:
        raise ParameterError("far", f"a distance different from near = {near}", far)
    w, h, d = right - left, top - bottom, far - near
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        matrix = np.array(
            [
                [2.0 / w, 0.0, 0.0, -(right + left) / w],
                [0.0, 2.0 / h, 0.0, -(top + bottom) / h],
                [0.0, 0.0, -2.0 / d, -(far + near) / d],
                [0.0, 0.0, 0.0, 1.0],
            ],
            dtype=np.float64,
        )
    if not np.isfinite(matrix).all() or 0.0 in (matrix[0, 0], matrix[1, 1], matrix[2, 2]):
        raise ParameterError("orthographic box", "sides whose widths and scales are finite and not 0",
                             (left, right, bottom, top, near, far))
    return matrix


def look_at(eye, target, up) -> np.ndarray:
    """HMM_LookAt_RH: the view matrix of a camera at ``eye`` looking at ``target``.

    With ``F = normalize(target - eye)``, ``S = normalize(F x up)``, ``U = S x F``::

        |  S.x   S.y   S.z  -S.eye |
    V = |  U.x   U.y   U.z  -U.eye |
        | -F.x  -F.y  -F.z   F.eye |
        |   0     0     0     1    |

    The eye goes to the origin, the target onto the -z axis.
    Returns V (4, 4) float64.
    """
    eye = finite_vector("eye", eye)
    target = finite_vector("target", target)
    up = finite_vector("up", up)
    for name, point in (("eye", eye), ("target", target), ("up", up)):
        if np.abs(point).max() > COORDINATE_MAX:
            raise ParameterError(name, f"coordinates of magnitude at most {COORDINATE_MAX:g}", tuple(point))
    forward = target - eye
    distance = vector_length(forward)
    if not np.any(forward):
        raise ParameterError("target", "a point different from eye", tuple(target))
    if distance < NEAR_MIN:  # (its length may even underflow to 0)
        raise ParameterError("target", f"a point at least {NEAR_MIN:g} from eye", tuple(target))
    F = forward / distance
    up_length = vector_length(up)
    if up_length == 0.0:
        raise ParameterError("up", "a non-zero vector", tuple(up))
    side = np.cross(F, up / up_length)
    side_length = vector_length(side)
    if side_length < 1e-12:
        raise ParameterError("up", "a vector not parallel to the view direction target - eye", tuple(up))
    S = side / side_length
    U = np.cross(S, F)
    return np.array(
        [
            [S[0], S[1], S[2], -vector_dot(S, eye)],
            [U[0], U[1], U[2], -vector_dot(U, eye)],
            [-F[0], -F[1], -F[2], vector_dot(F, eye)],
            [0.0, 0.0, 0.0, 1.0],
        ],
        dtype=np.float64,
    )


def translation(offset) -> np.ndarray:
    """T (4, 4) float64 with the offset (tx, ty, tz) in the last column."""
    t = finite_vector("translate", offset)
    T = np.eye(4)
    T[:3, 3] = t
    return T


def _cos_sin(degrees) -> tuple[float, float]:
    """(cos, sin) of an angle in degrees (a finite number, else ParameterError naming ``degrees``),
    with Python's math (the C library's)."""
    radians = math.radians(checked_number("degrees", degrees, "a finite angle in degrees"))
    return math.cos(radians), math.sin(radians)


def rotation_x(degrees: float) -> np.ndarray:
    """Rx (4, 4): rotation about +x, counter-clockwise looking down the axis (degrees: a finite number)."""
    c, s = _cos_sin(degrees)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]], dtype=np.float64)


def rotation_y(degrees: float) -> np.ndarray:
    """Ry (4, 4): rotation about +y."""
    c, s = _cos_sin(degrees)
    return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1]], dtype=np.float64)


def rotation_z(degrees: float) -> np.ndarray:
    """Rz (4, 4): rotation about +z."""
    c, s = _cos_sin(degrees)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=np.float64)


def scaling(scale) -> np.ndarray:
    """S (4, 4): a uniform scale (one number) or per-axis (sx, sy, sz); no zero factor."""
    if np.ndim(scale) == 0:
        factors = np.broadcast_to(real_array("scale", scale, "finite non-zero factor(s)"), (3,))
    else:
        factors = finite_vector("scale", scale)
    if not np.all(np.isfinite(factors)) or np.any(factors == 0.0):
        raise ParameterError("scale", "finite non-zero factor(s)", scale)
    return np.diag([factors[0], factors[1], factors[2], 1.0])


def model_matrix(translate=(0.0, 0.0, 0.0), rotate_deg=(0.0, 0.0, 0.0), scale=1.0) -> np.ndarray:
    """M = T @ Rz @ Ry @ Rx @ S (scale first, then x, y, z rotations, then translation).

    rotate_deg: (rx, ry, rz) in degrees. Returns M (4, 4) float64.
    """
    rx, ry, rz = finite_vector("rotate_deg", rotate_deg)
    product = translation(translate)
    for factor in (rotation_z(rz), rotation_y(ry), rotation_x(rx), scaling(scale)):  # left to right
        product = matrix_product(product, factor)
    return product


def _binades(rows: np.ndarray) -> np.ndarray:
    """(3,) int: the binade (frexp's exponent) of each row's largest entry, 0 for a row of zeros."""
    return np.array([math.frexp(float(v))[1] if v > 0 else 0 for v in np.abs(rows).max(axis=1)])


def _inverse_transpose(upper: np.ndarray, rows: np.ndarray, columns: np.ndarray) -> np.ndarray | None:
    """(A^-1)^T of the 3x3 block A = ``upper`` as cofactor(B) / det(B) of B = Dr A Dc, A's rows
    and columns scaled by the powers of two Dr = 2^-rows, Dc = 2^-columns (exactly), then
    (A^-1)^T = Dr (B^-1)^T Dc; None when det(B) is below 1e-300 (cross products and a dot
    product, each operation rounded once: the same bits on every CPU)."""
    powers = rows[:, None] + columns[None, :]
    scaled = np.ldexp(upper, -powers)
    # (B^-1)^T = cofactor(B) / det(B): the cofactor rows are the cross products of B's rows
    cofactor = np.array([np.cross(scaled[1], scaled[2]), np.cross(scaled[2], scaled[0]),
                         np.cross(scaled[0], scaled[1])])
    determinant = vector_dot(scaled[0], cofactor[0])
    if not abs(determinant) >= 1e-300:
        return None
    with np.errstate(over="ignore"):
        return np.ldexp(cofactor / determinant, -powers)


def normal_matrix(model: np.ndarray) -> np.ndarray:
    """N (3, 3) float64 = inverse transpose of M[:3, :3]; maps object normals to world normals.
    Computed as cofactor(A) / det(A) of A scaled by a power of two to entries below 1 (exact, but
    for entries 2^1022 times smaller than the largest; cross products and a dot product, each
    operation rounded once: the same bits on every CPU, where LAPACK's inverse is not). The
    scaled determinant decides invertibility, so a tiny uniform scale (1e-120) is accepted; when it
    fails, columns and rows far apart in size (a scale (1, 1e-160, 1e-160)) are each scaled by their
    own power of two (:func:`_inverse_transpose`) before the block is refused."""
    matrix = real_array("model", model, "a 4x4 matrix of numbers")
    if matrix.shape != (4, 4) or not np.isfinite(matrix).all():
        raise ParameterError("model", "a finite 4x4 matrix", f"an array of shape {matrix.shape}"
                             if matrix.shape != (4, 4) else "non-finite entries")
    upper = matrix[:3, :3]
    largest = float(np.abs(upper).max())
    _, exponent = math.frexp(largest) if largest > 0 else (0.0, 0)
    inverse = _inverse_transpose(upper, np.full(3, exponent), np.zeros(3, int))  # one power of two: entries below 1
    if inverse is None:  # columns or rows far apart in size (scale (1, 1e-160, 1e-160)): each its own power
        columns = _binades(upper.T)
        inverse = _inverse_transpose(upper, _binades(np.ldexp(upper, -columns[None, :])), columns)
    if inverse is None:
        raise ParameterError("model", "an invertible upper-left 3x3 block")
    if not np.isfinite(inverse).all():  # a scale so small (1e-309) that its inverse exceeds float64
        raise ParameterError("model", "an upper-left 3x3 block whose inverse is finite in float64 (scales above "
                             "about 1e-308)")
    return inverse
