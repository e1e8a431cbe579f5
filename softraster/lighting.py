"""The report's lighting equations as pure functions, shared by every lit shading model.

With unit vectors N (normal), L = normalize(light - P), V = normalize(eye - P) and
R = reflect(-L, N) = 2 (N . L) N - L::

    I_a = k_a
    I_d = max(N . L, 0) k_d
    I_s = max(R . V, 0)^n k_s            (report: Phong reflection; not gated by N . L)
    colour = I_a + sum_lights light_colour * (I_d + I_s)      per channel, alpha 1

Blinn-Phong (``Material(model="blinn_phong")``, beyond the report) replaces R . V by
N . H with H = normalize(L + V).

GLSL twins: softraster/gl/shaders/lighting.glsl, functions of the same names.
Reference twin (one pixel, each term named): ``softraster/reference/shading.py``, which calls
these functions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .conventions import checked_number
from .errors import ParameterError

REFLECTION_MODELS = ("phong", "blinn_phong")


def _rgb(name: str, value) -> tuple[float, float, float]:
    """``value`` (one number or three) as an RGB triple of finite floats, else ParameterError."""
    if isinstance(value, (bool, np.bool_, str, bytes)):
        raise ParameterError(name, "a number or an RGB triple", value)
    try:
        array = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ParameterError(name, "a number or an RGB triple", value) from None
    if array.shape == (1,):
        array = np.repeat(array, 3)
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise ParameterError(name, "a finite number or an RGB triple of finite numbers", value)
    return tuple(float(v) for v in array)


@dataclass(frozen=True)
class PointLight:
    """A point light. position: world-space 3-vector (finite); color: RGB or one number (>= 0).

    Invalid values raise ParameterError naming the field (``light.position``, ``light.color``).
    """

    position: tuple = (7.5, 5.0, 4.5)
    color: tuple = (1.0, 1.0, 1.0)

    def __post_init__(self):
        try:
            position = np.asarray(self.position, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise ParameterError("light.position", "3 finite numbers", self.position) from None
        if position.shape != (3,) or not np.all(np.isfinite(position)):
            raise ParameterError("light.position", "3 finite numbers", self.position)
        object.__setattr__(self, "position", tuple(float(v) for v in position))
        color = _rgb("light.color", self.color)
        if min(color) < 0:
            raise ParameterError("light.color", "non-negative intensities", self.color)
        object.__setattr__(self, "color", color)


@dataclass(frozen=True)
class Material:
    """Phong material: k_a, k_d, k_s (numbers or RGB triples, >= 0) and shininess n >= 0.

    model: "phong" (the report's R . V, default) or "blinn_phong" (N . H).
    """

    ambient: object = 0.1
    diffuse: object = 0.7
    specular: object = 0.5
    shininess: float = 32.0
    model: str = "phong"

    def __post_init__(self):
        for name in ("ambient", "diffuse", "specular"):
            rgb = _rgb(f"material.{name}", getattr(self, name))
            if min(rgb) < 0:
                raise ParameterError(f"material.{name}", "non-negative coefficient(s)", getattr(self, name))
            object.__setattr__(self, name, rgb)
        object.__setattr__(self, "shininess", checked_number("material.shininess", self.shininess,
                                                             "a finite number >= 0", 0.0))
        if not isinstance(self.model, str) or self.model not in REFLECTION_MODELS:
            raise ParameterError("material.model", f"one of {', '.join(REFLECTION_MODELS)}", self.model)


def component_major(vectors) -> np.ndarray:
    """``vectors`` (..., 3) as float64 stored component-major (``result.T`` C-contiguous), so that
    ``result[..., c]`` is contiguous and every operation below runs whole components; a no-op for
    arrays already laid out so (softraster's interpolated attributes are)."""
    return np.ascontiguousarray(np.asarray(vectors, dtype=np.float64).T).T


def normalize(vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors (N, 3) float64 and a mask (N,) bool of the zero-length (or non-finite) inputs,
    which come out as (0, 0, 0) instead of NaN. (Any (..., 3) shape; in the layout of ``vectors``.)"""
    vectors = np.asarray(vectors)
    length = np.sqrt(dot(vectors, vectors))
    bad = ~(np.isfinite(length) & (length > 0))
    unit = np.empty_like(vectors, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        for c in range(3):  # whole components, into the result (the bad ones replaced below)
            np.divide(vectors[..., c], length, out=unit[..., c])
    if bad.any():
        unit[bad] = 0.0
    return unit, bad


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot product (N, 3), (N, 3) -> (N,): ``(a_x b_x + a_y b_y) + a_z b_z`` (broadcasting
    as numpy does, e.g. a (3,) vector against (N, 3) rows)."""
    a, b = np.asarray(a), np.asarray(b)
    total = a[..., 0] * b[..., 0]
    if np.ndim(total) == 0:  # two single vectors
        return (a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]) + a[..., 2] * b[..., 2]
    term = a[..., 1] * b[..., 1]
    total += term  # the same sums in the same order, in place (two arrays, not five)
    total += np.multiply(a[..., 2], b[..., 2], out=term)
    return total


def reflect(incident: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """GLSL reflect(I, N) = I - 2 (N . I) N. (N, 3), (N, 3) -> (N, 3) (broadcasting; in the
    layout of ``incident`` when the shapes agree)."""
    incident, normal = np.asarray(incident, dtype=np.float64), np.asarray(normal, dtype=np.float64)
    twice_cosine = 2.0 * dot(normal, incident)
    shape = np.broadcast_shapes(incident.shape, normal.shape)
    reflected = np.empty_like(incident) if incident.shape == shape else np.empty(shape)
    for c in range(3):  # whole components
        reflected[..., c] = incident[..., c] - twice_cosine * normal[..., c]
    return reflected


def _scaled(rgb: np.ndarray, factor: np.ndarray) -> np.ndarray:
    """``factor[..., None] * rgb``: rgb (3,), factor (...,) -> (..., 3); stored component-major
    for (N,) factors (the shaders' case)."""
    factor = np.asarray(factor)
    return (rgb[:, None] * factor).T if factor.ndim == 1 else factor[..., None] * rgb


def ambient(material: Material) -> np.ndarray:
    """I_a = k_a, (3,) float64."""
    return np.asarray(material.ambient, dtype=np.float64)


def diffuse(normal: np.ndarray, light_dir: np.ndarray, material: Material) -> np.ndarray:
    """I_d = max(N . L, 0) k_d. normal, light_dir (N, 3) unit -> (N, 3)."""
    return _scaled(np.asarray(material.diffuse), np.maximum(dot(normal, light_dir), 0.0))


def specular(normal: np.ndarray, light_dir: np.ndarray, view_dir: np.ndarray, material: Material) -> np.ndarray:
    """I_s = max(R . V, 0)^n k_s with R = reflect(-L, N) (or max(N . H, 0)^n for Blinn-Phong).

    normal, light_dir, view_dir (N, 3) unit -> (N, 3). 0^0 is 1, as GLSL's pow(0, 0) on llvmpipe.
    """
    if material.model == "blinn_phong":
        half, _ = normalize(light_dir + view_dir)
        cosine = dot(normal, half)
    else:
        cosine = dot(reflect(-light_dir, normal), view_dir)
    return _scaled(np.asarray(material.specular), np.power(np.maximum(cosine, 0.0), material.shininess))


def phong_lighting(position: np.ndarray, normal: np.ndarray, eye, lights, material: Material) -> tuple[np.ndarray, np.ndarray]:
    """The report's colour at points: k_a + sum over lights of light_colour (I_d + I_s).

    position (N, 3) world, normal (N, 3) world (any length: renormalised here), eye (3,),
    lights: a PointLight or a sequence of them (diffuse and specular summed, ambient once).
    Returns rgba (N, 4) float64 (alpha 1, not clamped) and a mask (N,) bool of the points whose
    normal had zero length or was not finite: those get exactly the ambient colour k_a.
    At a point on a light's position L is taken as (0, 0, 0) (GLSL's normalize(0) is undefined),
    so that light adds nothing there for n > 0; nothing here produces NaN for finite positions.
    """
    if isinstance(lights, PointLight):
        lights = (lights,)
    position = component_major(position)
    unit_normal, degenerate = normalize(component_major(normal))
    view_dir, _ = normalize(np.asarray(eye, dtype=np.float64) - position)
    rgba = np.empty((4, position.shape[0]))  # component-major (N, 4) result, transposed
    rgb = rgba[:3].T
    rgb[...] = ambient(material)
    for light in lights:  # a handful of lights, each vectorised over all points
        light_dir, _ = normalize(np.asarray(light.position) - position)
        term = diffuse(unit_normal, light_dir, material)
        term += specular(unit_normal, light_dir, view_dir, material)  # I_d + I_s
        term *= np.asarray(light.color)  # light_colour (I_d + I_s), in place: the same products
        rgb += term
    if degenerate.any():
        rgb[degenerate] = ambient(material)
    rgba[3] = 1.0
    return rgba.T, degenerate


def normalize_in_place(vectors: np.ndarray, length: np.ndarray) -> np.ndarray:
    """:func:`normalize` of (3, N) component rows, in place: ``length`` (N,) scratch gets
    ``sqrt(dot(v, v))``, every row is divided by it, the zero-length or non-finite ones become
    (0, 0, 0). Returns the mask (N,) bool of those (the same numbers as :func:`normalize`)."""
    np.multiply(vectors[0], vectors[0], out=length)  # dot(v, v) = (x x + y y) + z z
    term = vectors[1] * vectors[1]
    length += term
    length += np.multiply(vectors[2], vectors[2], out=term)
    np.sqrt(length, out=length)
    good = np.less(length, np.inf)  # 0 < length < inf: finite and not zero (NaN fails both)
    good &= length > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        vectors /= length
    if good.all():
        return np.zeros(good.shape, bool)
    bad = ~good
    vectors[:, bad] = 0.0
    return bad


def phong_lighting_components(position: np.ndarray, normal: np.ndarray, eye, lights,
                              material: Material) -> tuple[np.ndarray, np.ndarray]:
    """:func:`phong_lighting` on (3, N) component rows, for the engine's per-pixel shaders:
    the same operations on the same numbers in the same order (so the same colours, bit for bit:
    tests/test_fast_paths.py), without its temporaries. ``normal`` (3, N) float64 is overwritten
    (with the unit normal); ``position`` (3, N) float64 is read. Returns rgba (4, N) float64 (alpha
    1) and the degenerate mask (N,) bool.

    One shortcut, exact: reflect(-L, N) = -L - 2 (N . -L) N is computed as 2 (N . L) N - L with
    the diffuse term's N . L (negating a product or a sum negates its rounding)."""
    if isinstance(lights, PointLight):
        lights = (lights,)
    count = position.shape[1]
    scratch = np.empty(count)
    degenerate = normalize_in_place(normal, scratch)
    view_dir = np.subtract(np.asarray(eye, dtype=np.float64)[:, None], position)
    normalize_in_place(view_dir, scratch)
    rgba = np.empty((4, count))
    rgb = rgba[:3]
    rgb[...] = ambient(material)[:, None]
    light_dir, mirror = np.empty((3, count)), np.empty((3, count))
    kd, ks = np.asarray(material.diffuse), np.asarray(material.specular)
    n_dot_l, term, cosine = np.empty(count), np.empty(count), np.empty(count)
    for light in lights:  # a handful of lights, each vectorised over all points
        np.subtract(np.asarray(light.position, dtype=np.float64)[:, None], position, out=light_dir)
        normalize_in_place(light_dir, scratch)  # L
        _dot_rows(normal, light_dir, n_dot_l, term)  # N . L
        factor = np.maximum(n_dot_l, 0.0)
        if material.model == "blinn_phong":
            np.add(light_dir, view_dir, out=mirror)
            normalize_in_place(mirror, scratch)  # H
            _dot_rows(normal, mirror, cosine, term)  # N . H
        else:
            n_dot_l *= 2.0  # R = reflect(-L, N) = 2 (N . L) N - L
            np.multiply(normal, n_dot_l, out=mirror)
            mirror -= light_dir
            _dot_rows(mirror, view_dir, cosine, term)  # R . V
        np.maximum(cosine, 0.0, out=cosine)
        power = np.power(cosine, material.shininess, out=cosine)
        color = np.asarray(light.color)
        gray = kd[0] == kd[1] == kd[2] and ks[0] == ks[1] == ks[2] and color[0] == color[1] == color[2]
        for c in range(1 if gray else 3):  # light_colour (k_d max(N . L, 0) + k_s max(R . V, 0)^n), per channel
            np.multiply(kd[c], factor, out=term)
            term += np.multiply(ks[c], power, out=scratch)
            term *= color[c]
            if gray:  # the same numbers for the three channels: made once
                rgb += term
            else:
                rgb[c] += term
    if degenerate.any():
        rgb[:, degenerate] = ambient(material)[:, None]
    rgba[3] = 1.0
    return rgba, degenerate


def _dot_rows(a: np.ndarray, b: np.ndarray, out: np.ndarray, term: np.ndarray) -> np.ndarray:
    """:func:`dot` of (3, N) component rows into ``out`` (N,): (a_x b_x + a_y b_y) + a_z b_z."""
    np.multiply(a[0], b[0], out=out)
    out += np.multiply(a[1], b[1], out=term)
    out += np.multiply(a[2], b[2], out=term)
    return out
