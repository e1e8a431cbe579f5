"""The report's lighting equations as pure functions, shared by every lit shading model.

With unit vectors N (normal), L = normalize(light - P), V = normalize(eye - P) and
R = reflect(-L, N) = 2 (N . L) N - L::

    I_a = k_a
    I_d = max(N . L, 0) k_d
    I_s = max(R . V, 0)^n k_s            (report: Phong reflection; not gated by N . L)
    colour = I_a + sum_lights light_colour * (I_d + I_s)      per channel, alpha 1

Blinn-Phong (``Material(model="blinn_phong")``, beyond the report) replaces R . V by
N . H with H = normalize(L + V).

Precision: every function computes in one floating type and returns it, float32 (GLSL's
``float``, the renders' default, :data:`softraster.shading.PRECISIONS`) or float64 (for
checking the equations): :func:`phong_lighting` its ``dtype``, the others that of their inputs. The power n of the specular term is
:func:`specular_power`, one deterministic evaluation on every CPU.

GLSL twins: softraster/gl/shaders/lighting.glsl, functions of the same names.
Reference twin (one pixel, each term named): ``softraster/reference/shading.py``, which calls
these functions.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .conventions import COORDINATE_MAX, checked_number, finite_vector, real_array
from .errors import ParameterError

REFLECTION_MODELS = ("phong", "blinn_phong")


#: The largest intensity or coefficient a light or material may have: float32's largest, so that
#: every one is a float32 number as GL's uniforms are (the lighting may compute in float32).
INTENSITY_MAX = float(np.finfo(np.float32).max)


def _rgb(name: str, value) -> tuple[float, float, float]:
    """``value`` (one number or three) as an RGB triple of finite floats, else ParameterError (real
    numbers: not strings or bools, :func:`softraster.conventions.real_array`)."""
    array = real_array(name, value, "a number or an RGB triple of finite numbers")
    array = array.reshape(1) if array.ndim == 0 else array  # one number; nested lists are not flattened
    if array.shape == (1,):
        array = np.repeat(array, 3)
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise ParameterError(name, "a finite number or an RGB triple of finite numbers", value)
    if np.abs(array).max() > INTENSITY_MAX:
        raise ParameterError(name, f"numbers of magnitude at most {INTENSITY_MAX:.7g} (float32's largest, as GL's "
                             "uniforms)", value)
    return tuple(float(v) for v in array)


@dataclass(frozen=True)
class PointLight:
    """A point light. position: world-space 3-vector (finite, coordinates of magnitude at most
    :data:`softraster.conventions.COORDINATE_MAX`, 1e18, as the camera's: the float32 lighting
    squares the distances); color: RGB or one number (>= 0, at most :data:`INTENSITY_MAX`).

    Invalid values raise ParameterError naming the field (``light.position``, ``light.color``).
    """

    position: tuple = (7.5, 5.0, 4.5)
    color: tuple = (1.0, 1.0, 1.0)

    def __post_init__(self):
        position = real_array("light.position", self.position, "3 finite numbers").reshape(-1)
        if position.shape != (3,) or not np.all(np.isfinite(position)):
            raise ParameterError("light.position", "3 finite numbers", self.position)
        if np.abs(position).max() > COORDINATE_MAX:
            raise ParameterError("light.position", f"coordinates of magnitude at most {COORDINATE_MAX:g} (the "
                                 "float32 lighting squares its distances; for a light far away, 1e6 is as good)",
                                 self.position)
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


def checked_lights(name: str, lights) -> tuple:
    """``lights``, a PointLight or a non-empty list of them, as a tuple; else ParameterError naming
    ``name`` (sr.render's ``light``, a Scene's ``lights``): the one check of a list of lights."""
    if isinstance(lights, PointLight):
        return (lights,)
    if not (isinstance(lights, (list, tuple)) and lights and all(isinstance(light, PointLight) for light in lights)):
        raise ParameterError(name, "a PointLight or a non-empty list of PointLight", lights)
    return tuple(lights)


def checked_material(name: str, material) -> "Material":
    """``material`` when it is a :class:`Material`, else ParameterError naming ``name`` (sr.render's
    ``material``, a Scene's or an Object's): the one check of a material."""
    if not isinstance(material, Material):
        raise ParameterError(name, "a softraster.Material", type(material).__name__)
    return material


def _points(name: str, value) -> np.ndarray:
    """``value`` as an array (no copy) when it is (N, 3) real numbers, else ParameterError naming ``name``."""
    array = np.asarray(value)
    if array.ndim != 2 or array.shape[1] != 3 or array.dtype.kind not in "iuf":
        raise ParameterError(name, "an (N, 3) array of real numbers", f"an array of {array.dtype} of shape {array.shape}")
    return array


def quiet_float_errors(function):
    """``function`` run with numpy's underflow, overflow and invalid-operation reports off (no
    RuntimeWarning, no error under ``np.errstate(all="raise")``): a tiny cosine's power becomes
    subnormal or zero, and in float32 a huge but finite coordinate's square overflows to inf, as
    on the GPU; the lighting turns non-finite lengths into zero vectors and counts the normals
    (:func:`normalize`), so the colours stay finite and nothing else needs reporting. On the
    engine's shaders and the reference pipeline's loop, around the readable functions here
    (which, called directly, report as numpy does)."""
    @functools.wraps(function)
    def wrapped(*args, **kwargs):
        with np.errstate(under="ignore", over="ignore", invalid="ignore"):
            return function(*args, **kwargs)

    return wrapped


def working_type(*arrays) -> type:
    """The floating type the lighting computes in for these inputs: float32 when every one that
    is an ndarray is float32 (and at least one is), else float64."""
    given = [a.dtype for a in arrays if isinstance(a, np.ndarray)]
    return np.float32 if given and all(d == np.float32 for d in given) else np.float64


def component_major(vectors, dtype=np.float64) -> np.ndarray:
    """``vectors`` (..., 3) as ``dtype`` (float64 or float32) stored component-major (``result.T``
    C-contiguous), so that ``result[..., c]`` is contiguous and every operation below runs whole
    components; a no-op for arrays already laid out so (softraster's interpolated attributes are)."""
    return np.ascontiguousarray(np.asarray(vectors, dtype=dtype).T).T


def normalize(vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors (N, 3) and a mask (N,) bool of the zero-length (or non-finite) inputs, which
    come out as (0, 0, 0) instead of NaN. float32 in, float32 out; anything else gives float64.
    (Any (..., 3) shape; in the layout of ``vectors``.)"""
    vectors = np.asarray(vectors)
    if vectors.ndim == 0 or vectors.shape[-1] != 3 or vectors.dtype.kind not in "iuf":
        raise ParameterError("vectors", "an (..., 3) array of real numbers",
                             f"an array of {vectors.dtype} of shape {vectors.shape}")
    if vectors.dtype not in (np.float32, np.float64):
        vectors = vectors.astype(np.float64)
    length = np.sqrt(dot(vectors, vectors))
    bad = ~(np.isfinite(length) & (length > 0))
    unit = np.empty_like(vectors)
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
    dtype = working_type(np.asarray(incident), np.asarray(normal))
    incident, normal = np.asarray(incident, dtype=dtype), np.asarray(normal, dtype=dtype)
    twice_cosine = 2.0 * dot(normal, incident)
    shape = np.broadcast_shapes(incident.shape, normal.shape)
    reflected = np.empty_like(incident) if incident.shape == shape else np.empty(shape, dtype)
    for c in range(3):  # whole components
        reflected[..., c] = incident[..., c] - twice_cosine * normal[..., c]
    return reflected


def _scaled(rgb: np.ndarray, factor: np.ndarray) -> np.ndarray:
    """``factor[..., None] * rgb``: rgb (3,), factor (...,) -> (..., 3); stored component-major
    for (N,) factors (the shaders' case)."""
    factor = np.asarray(factor)
    return (rgb[:, None] * factor).T if factor.ndim == 1 else factor[..., None] * rgb


def ambient(material: Material, dtype=np.float64) -> np.ndarray:
    """I_a = k_a, (3,) of ``dtype``."""
    return np.asarray(material.ambient, dtype=dtype)


def diffuse(normal: np.ndarray, light_dir: np.ndarray, material: Material) -> np.ndarray:
    """I_d = max(N . L, 0) k_d. normal, light_dir (N, 3) unit -> (N, 3), in their type."""
    cosine = dot(normal, light_dir)
    return _scaled(np.asarray(material.diffuse, dtype=np.asarray(cosine).dtype), np.maximum(cosine, 0.0))


#: Integer exponents up to these are raised by repeated squaring in :func:`specular_power`, in
#: the cosine's type: its relative error grows as about (n - 1) units in the last place, so
#: float32 squares up to 256 (at most 1.5e-5), float64 up to 65536 (7e-12); above them the
#: float64 polynomial, rounded once.
SQUARING_MAX = {np.float32: 1 << 8, np.float64: 1 << 16}
#: ln 2 (float64's nearest) and the Taylor coefficients 1 / k! of exp near 0, k = 0 .. 14.
_LN2 = 0.6931471805599453
_EXP_TAYLOR = tuple(1.0 / float(np.prod(np.arange(1, k + 1), dtype=np.float64)) for k in range(15))


def _deterministic_log2(x: np.ndarray) -> np.ndarray:
    """log2 of finite x > 0 (float64), from +, *, / and frexp only (the same bits on every CPU):
    x = m 2^e with m in [sqrt(1/2), sqrt(2)), ln m = 2 atanh(s) = 2 (s + s^3/3 + ... + s^23/23),
    s = (m - 1) / (m + 1), |s| <= 0.172 (relative error below 1e-16)."""
    mantissa, exponent = np.frexp(x)
    low = mantissa < np.sqrt(0.5)
    mantissa = np.where(low, mantissa * 2.0, mantissa)
    exponent = exponent - low
    s = (mantissa - 1.0) / (mantissa + 1.0)
    s2 = s * s
    series = np.full_like(s, 1.0 / 23.0)
    for k in range(21, 0, -2):  # Horner in s^2: 1 + s^2/3 + s^4/5 + ... + s^22/23
        series = series * s2 + 1.0 / k
    return exponent + (2.0 * s * series) / _LN2


def _deterministic_exp2(t: np.ndarray) -> np.ndarray:
    """2^t (float64) from +, * and ldexp only: t = k + r, |r| <= 1/2, 2^r = exp(r ln 2) by its
    Taylor polynomial of degree 14 (relative error below 1e-16); below 2^-1074 it is 0."""
    t = np.clip(t, -1100.0, 1100.0)
    whole = np.rint(t)
    z = (t - whole) * _LN2
    poly = np.full_like(z, _EXP_TAYLOR[-1])
    for coefficient in _EXP_TAYLOR[-2::-1]:
        poly = poly * z + coefficient
    return np.ldexp(poly, whole.astype(np.int32))  # |whole| <= 1100: a C int on every platform


@quiet_float_errors
def zero_power(cosine: np.ndarray) -> np.ndarray:
    """cosine^0 as llvmpipe's GLSL pow(cosine, 0.0) gives it: 1 for cosine > 0, 0 for cosine = 0
    (pow(0, 0), which the GLSL spec leaves undefined: exp2(0 * log2 0) = exp2(NaN), which
    llvmpipe's exp2 makes 0; tests/test_gl_parity.py checks it), 1 for NaN (C's pow); in the type
    of ``cosine``."""
    return np.where(cosine > 0, 1.0, np.where(np.isnan(cosine), 1.0, 0.0)).astype(cosine.dtype)


def specular_power(cosine: np.ndarray, shininess: float) -> np.ndarray:
    """cosine^n for cosine >= 0 (max(R . V, 0) or max(N . H, 0)), in the type of ``cosine``
    (float32 or float64, any shape), with 0^0 = 0 as GLSL's pow(0, 0) on llvmpipe (the GLSL spec
    leaves it undefined; llvmpipe computes pow(x, y) as exp2(y log2 x), and exp2(0 * -inf) is 0
    there; for x > 0, x^0 = 1).

    One evaluation on every CPU and numpy version (numpy's ``power`` is SVML's on AVX-512
    processors and the C library's elsewhere, and their last bits differ): an integer n up to
    :data:`SQUARING_MAX` of the type by repeated squaring (the bits of n from the lowest: the
    result multiplied by cosine^(2^k) where bit k is set), in the type of cosine; any other n as
    2^(n log2 cosine) in float64 from additions and multiplications (:func:`_deterministic_log2`,
    :func:`_deterministic_exp2`), rounded once to the type of cosine. NaN stays NaN (but NaN^0
    = 1, as C's pow); any type but float32 is computed and returned as float64. shininess: a
    finite number >= 0 (as :class:`Material`'s); ParameterError for it or a cosine not of numbers."""
    cosine = np.asarray(cosine)
    if cosine.dtype.kind not in "iuf":
        raise ParameterError("cosine", "real numbers", cosine.dtype)
    if cosine.dtype != np.float32:
        cosine = cosine.astype(np.float64)
    n = checked_number("shininess", shininess, "a finite number >= 0", 0.0)
    if n == int(n) and 0 <= n <= SQUARING_MAX[cosine.dtype.type]:
        remaining = int(n)
        result = None
        base = cosine
        while remaining:
            if remaining & 1:
                result = base.copy() if result is None else np.multiply(result, base, out=result)
            remaining >>= 1
            if remaining:
                base = base * base
        return zero_power(cosine) if result is None else result
    wide = np.asarray(cosine, dtype=np.float64)
    positive = wide > 0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore", under="ignore"):
        raised = _deterministic_exp2(n * _deterministic_log2(np.where(positive, wide, 1.0)))
    raised = np.where(positive, raised, 0.0)  # 0^n = 0 for n > 0 (n = 0 took the path above)
    raised = np.where(np.isinf(wide), np.inf if n > 0 else 1.0, raised)
    if n != 0:
        raised = np.where(np.isnan(wide), np.nan, raised)
    return raised.astype(cosine.dtype)


def specular(normal: np.ndarray, light_dir: np.ndarray, view_dir: np.ndarray, material: Material) -> np.ndarray:
    """I_s = max(R . V, 0)^n k_s with R = reflect(-L, N) (or max(N . H, 0)^n for Blinn-Phong).

    normal, light_dir, view_dir (N, 3) unit -> (N, 3), in their type. The power is
    :func:`specular_power` (0^0 is 0, as GLSL's pow(0, 0) on llvmpipe).
    """
    if material.model == "blinn_phong":
        half, _ = normalize(light_dir + view_dir)
        cosine = dot(normal, half)
    else:
        cosine = dot(reflect(-light_dir, normal), view_dir)
    cosine = np.asarray(cosine)
    return _scaled(np.asarray(material.specular, dtype=cosine.dtype),
                   specular_power(np.maximum(cosine, 0.0), material.shininess))


def checked_lighting_arguments(position, normal, eye, lights, material, dtype) -> tuple[tuple, np.ndarray]:
    """(lights as a tuple, eye (3,) float64) of :func:`phong_lighting`'s arguments, else
    ParameterError naming the bad one: position and normal (N, 3) real numbers of the same
    shape, eye three finite numbers, lights PointLight(s), material a Material, dtype float
    (float64) or np.float32."""
    lights = checked_lights("lights", lights)
    checked_material("material", material)
    try:
        working = None if dtype is None else np.dtype(dtype)  # (np.dtype(None) would be float64)
    except (TypeError, ValueError):  # not a type
        working = None
    if working is None or working not in (np.dtype(np.float32), np.dtype(np.float64)):
        raise ParameterError("dtype", "float (float64) or np.float32", dtype)
    if _points("position", position).shape != _points("normal", normal).shape:
        raise ParameterError("normal", f"one normal per position, {np.shape(position)}", np.shape(normal))
    eye = finite_vector("eye", eye)
    return lights, eye


def phong_lighting(position: np.ndarray, normal: np.ndarray, eye, lights, material: Material,
                   dtype=float) -> tuple[np.ndarray, np.ndarray]:
    """The report's colour at points: k_a + sum over lights of light_colour (I_d + I_s).

    position (N, 3) world, normal (N, 3) world (any length: renormalised here), eye (3,),
    lights: a PointLight or a sequence of them (diffuse and specular summed, ambient once);
    everything is converted to ``dtype`` (``float``, i.e. float64, or np.float32 as GLSL
    computes) first.
    Returns rgba (N, 4) of ``dtype`` (alpha 1, not clamped) and a mask (N,) bool of the points whose
    normal had zero length or was not finite: those get exactly the ambient colour k_a.
    At a point on a light's position L is taken as (0, 0, 0) (GLSL's normalize(0) is undefined),
    so that light adds nothing there for n > 0; nothing here produces NaN for finite positions.
    ParameterError naming a bad argument.
    """
    lights, eye = checked_lighting_arguments(position, normal, eye, lights, material, dtype)
    position = component_major(position, dtype)
    unit_normal, degenerate = normalize(component_major(normal, dtype))
    view_dir, _ = normalize(np.asarray(eye, dtype=dtype) - position)
    rgba = np.empty((4, position.shape[0]), dtype)  # component-major (N, 4) result, transposed
    rgb = rgba[:3].T
    rgb[...] = ambient(material, dtype)
    for light in lights:  # a handful of lights, each vectorised over all points
        light_dir, _ = normalize(np.asarray(light.position, dtype=dtype) - position)
        term = diffuse(unit_normal, light_dir, material)
        term += specular(unit_normal, light_dir, view_dir, material)  # I_d + I_s
        term *= np.asarray(light.color, dtype=dtype)  # light_colour (I_d + I_s), in place: the same products
        rgb += term
    if degenerate.any():
        rgb[degenerate] = ambient(material, dtype)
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


@quiet_float_errors
def phong_lighting_components(position: np.ndarray, normal: np.ndarray, eye, lights,
                              material: Material) -> tuple[np.ndarray, np.ndarray]:
    """:func:`phong_lighting` on (3, N) component rows, for the engine's per-pixel shaders:
    the same operations on the same numbers in the same order (so the same colours, bit for bit:
    tests/test_fast_paths.py), without its temporaries. ``normal`` (3, N) is overwritten (with
    the unit normal); ``position`` (3, N) is read; both float32 or both float64, the type of the
    computation (phong_lighting's ``dtype``). Returns rgba (4, N) of that type (alpha 1) and the
    degenerate mask (N,) bool.

    One shortcut, exact: reflect(-L, N) = -L - 2 (N . -L) N is computed as 2 (N . L) N - L with
    the diffuse term's N . L (negating a product or a sum negates its rounding)."""
    if isinstance(lights, PointLight):
        lights = (lights,)
    count, dtype = position.shape[1], position.dtype
    if normal.dtype != dtype or dtype not in (np.float32, np.float64):
        raise ValueError(f"position and normal must both be float32 or both float64, got {dtype} and {normal.dtype}")
    scratch = np.empty(count, dtype)
    degenerate = normalize_in_place(normal, scratch)
    view_dir = np.subtract(np.asarray(eye, dtype=dtype)[:, None], position)
    normalize_in_place(view_dir, scratch)
    rgba = np.empty((4, count), dtype)
    rgb = rgba[:3]
    rgb[...] = ambient(material, dtype)[:, None]
    light_dir, mirror = np.empty((3, count), dtype), np.empty((3, count), dtype)
    kd, ks = np.asarray(material.diffuse, dtype), np.asarray(material.specular, dtype)
    n_dot_l, term, cosine = np.empty(count, dtype), np.empty(count, dtype), np.empty(count, dtype)
    for light in lights:  # a handful of lights, each vectorised over all points
        np.subtract(np.asarray(light.position, dtype=dtype)[:, None], position, out=light_dir)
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
        power = specular_power(cosine, material.shininess)
        color = np.asarray(light.color, dtype)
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
        rgb[:, degenerate] = ambient(material, dtype)[:, None]
    rgba[3] = 1.0
    return rgba, degenerate


def _dot_rows(a: np.ndarray, b: np.ndarray, out: np.ndarray, term: np.ndarray) -> np.ndarray:
    """:func:`dot` of (3, N) component rows into ``out`` (N,): (a_x b_x + a_y b_y) + a_z b_z."""
    np.multiply(a[0], b[0], out=out)
    out += np.multiply(a[1], b[1], out=term)
    out += np.multiply(a[2], b[2], out=term)
    return out
