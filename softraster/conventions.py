"""The conventions of the pipeline, each written in exactly one place.

Coordinate systems (docs/conventions.md says the same in prose):

* clip space: ``(x, y, z, w)``, inside when ``-w <= x, y, z <= w``.
* NDC: ``(x, y, z) / w`` in ``[-1, 1]^3``.
* window space: ``x_w = (x_ndc + 1) W / 2``, ``y_w = (y_ndc + 1) H / 2``, ``z_w = (z_ndc + 1) / 2``
  (glViewport(0, 0, W, H), glDepthRange(0, 1)); with glClipControl's zero-to-one range (reversed
  Z) the clip volume is ``0 <= z <= w`` and ``z_w = z_ndc``: :func:`ndc_depth_min`; y points up, the origin is the
  bottom-left corner of the framebuffer, pixel (i, j) has its centre at (i + 0.5, j + 0.5)
  (:data:`PIXEL_CENTER`).
* image arrays (everything softraster returns): ``array[row, column]`` with row 0 at
  the top, so ``row = H - 1 - j``. The flip lives here only, in two forms of the same
  rule: :func:`window_rows_to_image` for dense arrays (GL read-back) and
  :func:`window_pixels_to_image` for flat pixel indices (the numpy pipeline's scatter).

Front faces are counter-clockwise in window space (glFrontFace(GL_CCW)).
The fill rule lives in :mod:`softraster.rasterize`, the depth test in
:mod:`softraster.depth_buffer`.

The readable reference pipeline (``softraster/reference/``, read it first) calls
:func:`viewport_transform` and :func:`fma32` one vertex at a time
(``softraster/reference/setup.py``) and :func:`window_pixels_to_image` for its stores.
"""

from __future__ import annotations

import decimal
import math
import numbers

import numpy as np

from .errors import ParameterError

#: glDepthRange(near_val, far_val) of every render: window depth in [0, 1].
DEPTH_RANGE = (0.0, 1.0)

#: Depth the depth buffer is cleared to (glClearDepth(1.0)); reversed Z clears to 0
#: (:class:`softraster.depth_buffer.DepthSetup`).
DEPTH_CLEAR = 1.0

#: glClipControl's depth modes: GL's default "negative_one_to_one" (clip volume -w <= z <= w) and
#: "zero_to_one" (0 <= z <= w, GL_ZERO_TO_ONE, what reversed Z uses).
CLIP_RANGES = ("negative_one_to_one", "zero_to_one")

#: Window x, y of the centre of pixel (0, 0): GL's half-pixel centres.
PIXEL_CENTER = 0.5

#: Bits of sub-pixel precision of window x, y (llvmpipe's FIXED_ORDER).
SUBPIXEL_BITS = 8

#: The largest framebuffer softraster renders (pixels per side; GL_MAX_VIEWPORT_DIMS of llvmpipe).
MAX_SIDE = 16384

#: The pixel budget W * H of one render (64 Mi pixels, 4096 x 4096 uses a quarter of it).
MAX_PIXELS = 1 << 26


_FLOAT32_TINY = float(np.finfo(np.float32).tiny)


def fma32(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """float32 fused multiply-add ``a * b + c`` with one rounding, for float32 inputs (or
    integers below 2^24, which float32 holds exactly).

    The product of two float32 is exact in float64, the sum is not always: rounding it to
    float64 and then to float32 rounds twice, which differs from one rounding only when the
    float64 sum is inexact and falls exactly halfway between two float32 (or is tiny). Those
    few sums (found by their bits first, then checked with TwoSum) are rounded to *odd* instead
    (moved to the neighbour with an odd last bit), after which the rounding to float32 is the
    correct one (53 >= 24 + 2 bits).
    """
    product = a.astype(np.float64) * b.astype(np.float64)
    return fused_round(product, np.asarray(c, dtype=np.float64))


_FLOAT32_TINY_32 = np.float32(_FLOAT32_TINY)


def fused_round(product: np.ndarray, addend: np.ndarray) -> np.ndarray:
    """The rounding of :func:`fma32`: ``product + addend`` (float64 arrays, broadcasting; the
    product of two float32 or of a float32 and an integer below 2^24, hence exact) rounded once
    to float32. The sum is made in float64; the sums whose rounding to float32 could be a double
    rounding (their dropped 29 bits exactly halfway, or a float32 result at most the smallest
    normal float32) are checked with TwoSum and, when inexact, rounded to odd first."""
    total = np.asarray(np.add(product, addend))
    result = total.astype(np.float32)
    low_bits = total.view(np.int64) & ((1 << 29) - 1)  # the 29 float64 bits float32 drops
    suspect = np.equal(low_bits, 1 << 28, out=np.empty(total.shape, bool))
    suspect |= np.abs(result) <= _FLOAT32_TINY_32  # every |sum| below the smallest normal float32, and a few more
    suspect = np.flatnonzero(suspect)
    if suspect.size:
        p = np.broadcast_to(product, total.shape).reshape(-1)[suspect]
        q = np.broadcast_to(addend, total.shape).reshape(-1)[suspect]
        t = total.reshape(-1)[suspect]
        back = t - p  # TwoSum: the exact error of the float64 sum
        error = (p - (t - back)) + (q - back)
        nudge = (error != 0) & ((t.view(np.int64) & 1) == 0)
        if nudge.any():
            t = np.where(nudge, np.nextafter(t, np.where(error > 0, np.inf, -np.inf)), t)
            result.reshape(-1)[suspect] = t.astype(np.float32)
    return result


def float32_toward(values: np.ndarray, upward: bool) -> np.ndarray:
    """float64 values (any shape) rounded to float32 towards +inf (``upward``: the least float32
    >= each value) or towards -inf (the greatest float32 <= it): a bound that stays on its safe
    side. NaN stays NaN; beyond float32's range, +-inf (or the largest float32 on the safe side)."""
    values = np.asarray(values, dtype=np.float64)
    with np.errstate(over="ignore", invalid="ignore"):
        rounded = np.asarray(values.astype(np.float32))
        wrong = rounded.astype(np.float64) < values if upward else rounded.astype(np.float64) > values
    rounded[wrong] = np.nextafter(rounded[wrong], np.float32(np.inf if upward else -np.inf))
    return rounded


#: The largest magnitude of a camera coordinate (eye, target, up), of far and of a light's position:
#: beyond it the view and projection matrices overflow float64 or float32, and the float32
#: lighting's squared distances overflow (also the domain of softraster depth's analysis,
#: :data:`softraster.depth.ANALYSIS_MAX`, whose float32 products n f stay inside float32's range).
COORDINATE_MAX = 1e18


def matrix_product(a, b) -> np.ndarray:
    """``a @ b`` in float64, the same bits on every CPU: a (..., K), b (K, M) -> (..., M), each
    entry ``(((a_0 b_0m + a_1 b_1m) + a_2 b_2m) + ...)``, every product and every sum rounded
    once, left to right. (numpy's ``@`` calls the BLAS library, whose kernels block the sums
    differently and fuse multiply-adds where the CPU has them, so their last bits depend on the
    machine.) One output column at a time: the temporaries are (...,), not (..., K, M)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.shape[-1] != b.shape[0] or b.ndim != 2:
        raise ValueError(f"matrix_product of shapes {a.shape} and {b.shape}")
    result = np.empty(a.shape[:-1] + (b.shape[1],))
    term = np.empty(a.shape[:-1])
    for m in range(b.shape[1]):
        column = result[..., m]
        np.multiply(a[..., 0], b[0, m], out=column)
        for k in range(1, b.shape[0]):
            column += np.multiply(a[..., k], b[k, m], out=term)
    return result


def vector_dot(a, b) -> float:
    """The dot product of two 3-vectors, ``(a_x b_x + a_y b_y) + a_z b_z`` in Python floats
    (IEEE double, each operation rounded once: the same bits on every CPU)."""
    ax, ay, az = (float(v) for v in a)
    bx, by, bz = (float(v) for v in b)
    return (ax * bx + ay * by) + az * bz


def vector_length(a) -> float:
    """The length of a 3-vector, ``sqrt(vector_dot(a, a))`` of ``a`` scaled by a power of two
    (exact) so that no square overflows or underflows: the same bits on every CPU. inf when the
    length exceeds the largest float, NaN when a component is NaN."""
    values = [float(v) for v in a]
    if any(math.isnan(v) for v in values):
        return math.nan
    largest = max(abs(v) for v in values)
    if largest == 0.0 or math.isinf(largest):
        return largest
    _, exponent = math.frexp(largest)
    scaled = [math.ldexp(v, -exponent) for v in values]
    try:
        return math.ldexp(math.sqrt(vector_dot(scaled, scaled)), exponent)
    except OverflowError:  # longer than the largest float
        return math.inf


def ndc_depth_min(clip_range: str = "negative_one_to_one") -> float:
    """The zero-to-one clip range rule, the one place it is written: glClipControl's depth mode
    gives the least NDC z inside the view volume, -1 for "negative_one_to_one" (GL's default) and
    0 for "zero_to_one" (GL_ZERO_TO_ONE). Everything else follows from it:

    * the near clip plane is ``z >= ndc_depth_min * w`` (:func:`softraster.clipping.clip_planes`);
    * the viewport maps NDC z in [ndc_depth_min, 1] onto the depth range
      (:func:`depth_viewport`): ``z_w = (z_ndc + 1) / 2`` or ``z_w = z_ndc``;
    * the depth plane is set up from those window depths, unchanged.
    """
    if clip_range not in CLIP_RANGES:
        raise ParameterError("clip_range", f"one of {', '.join(CLIP_RANGES)}", clip_range)
    return -1.0 if clip_range == "negative_one_to_one" else 0.0


def depth_viewport(clip_range: str = "negative_one_to_one") -> tuple[float, float]:
    """(scale, offset) of the viewport's depth, ``z_w = z_ndc * scale + offset``, mapping NDC z
    in [:func:`ndc_depth_min`, 1] onto :data:`DEPTH_RANGE`: (1/2, 1/2) for GL's default, (1, 0)
    for zero to one (Mesa: scale f - n, translate n)."""
    low = ndc_depth_min(clip_range)
    scale = (DEPTH_RANGE[1] - DEPTH_RANGE[0]) / (1.0 - low)
    return scale, DEPTH_RANGE[0] - low * scale


def viewport_transform(clip: np.ndarray, size: tuple[int, int], fused=True,
                       clip_range: str = "negative_one_to_one") -> np.ndarray:
    """Perspective divide and viewport transform, in float32 as GL does it.

    clip: (..., 4) float32 clip coordinates (after clipping: w >= 0; w = 0 gives non-finite
        positions, which the triangle setup drops).
    size: (W, H).
    fused: bool or (...,) bool, per vertex: True computes ``fma(ndc, scale, offset)`` with one
        rounding, False ``ndc * scale + offset`` with two. llvmpipe transforms the vertices of
        its vertex shader with a fused multiply-add (LLVM's fmuladd on an FMA CPU) and the
        vertices its clipper creates without (draw_pipe_clip.c), and the 1/256-pixel snapping
        that follows can tell the two apart.
    clip_range: glClipControl's depth mode (:func:`depth_viewport`).
    Returns window (..., 3) float32: x_w, y_w in pixels (y up), z_w in [0, 1].
    """
    width, height = size
    clip = np.asarray(clip, dtype=np.float32)
    inv_w = np.float32(1.0) / clip[..., 3:4]
    z_scale, z_offset = depth_viewport(clip_range)
    scale = np.array([width / 2.0, height / 2.0, z_scale], dtype=np.float32)
    offset = np.array([width / 2.0, height / 2.0, z_offset], dtype=np.float32)
    ndc = clip[..., :3] * inv_w
    separate = (ndc * scale + offset).astype(np.float32)
    fused = np.asarray(fused)
    # Where the scale is a power of two (z's 1/2 always; x, y for power-of-two sizes) the product
    # is exact in float32 (or, if it underflows, far below half an ulp of the offset >= 1/2),
    # so the fused and the separate forms are the same number: no emulation needed.
    needs_fma = np.frexp(scale)[0] != 0.5
    if (fused.ndim == 0 and not fused) or not needs_fma.any():
        return separate
    fused_form = separate.copy()
    fused_form[..., needs_fma] = fma32(ndc[..., needs_fma], scale[needs_fma], offset[needs_fma])
    return fused_form if fused.ndim == 0 else np.where(fused[..., None], fused_form, separate)


def window_rows_to_image(array: np.ndarray) -> np.ndarray:
    """Reorder an array whose row 0 is the window's bottom row (y = 0, as glReadPixels
    returns it) so that row 0 is the top of the image. The one y-flip of softraster."""
    return np.ascontiguousarray(np.asarray(array)[::-1])


def image_as_window_rows(image: np.ndarray) -> np.ndarray:
    """image (H, W, ...) with row 0 at the top -> the (H, W, ...) view of it with its rows in window
    order (row 0 = the window's bottom row), for writing window-ordered values into it in place:
    the flip of :func:`window_rows_to_image`, without a copy."""
    return image[::-1]


def window_pixels_to_image(pixel: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Flat window indices ``j * W + i`` (j from the bottom) -> flat image indices
    ``(H - 1 - j) * W + i`` (row 0 at the top): the same flip as :func:`window_rows_to_image`,
    for scattering sparse values straight into an image."""
    width, height = size
    flipped = pixel // width  # j, then (H - 1 - j) W + i = pixel + (H - 1) W - 2 j W: one division, exact in int64
    flipped *= -2 * width
    flipped += pixel
    flipped += (height - 1) * width
    return flipped


def window_band_to_image(row0: int, row1: int, height: int) -> slice:
    """The image rows (row 0 at the top) of the window rows [row0, row1) (row 0 at the bottom) of
    an image of ``height`` rows: ``image[slice]`` is that band, its rows in image order (the
    y-flip of :func:`window_rows_to_image`, for a band of rows)."""
    return slice(height - row1, height - row0)


def pixel_centres(pixel: np.ndarray, width: int) -> tuple[np.ndarray, np.ndarray]:
    """The centres (i + 0.5, j + 0.5) of window pixels ``pixel`` (N,) int64 (``j * W + i``), as two
    (N,) float64 arrays (px, py), exact: q = (pixel + 0.5) / W = j + (i + 0.5) / W lies at least
    0.5 / W from an integer, far more than the division's rounding (pixel < 2^26 and W <= 2^14),
    so floor(q) = j; then i + 0.5 = (pixel + 0.5) - j W. (No int64 division: about half the time
    of ``divmod``.)"""
    centre = np.add(pixel, PIXEL_CENTER)  # float64, exact below 2^52
    row = np.divide(centre, width)
    np.floor(row, out=row)  # j
    px = np.multiply(row, width)  # j W, exact
    np.subtract(centre, px, out=px)  # i + 0.5
    row += PIXEL_CENTER  # j + 0.5
    return px, row


def checked_number(name: str, value, expected: str = "a finite number", low: float = -math.inf,
                   high: float = math.inf, above: bool = False, shown=None) -> float:
    """``value`` as a float when it is a real number (:func:`_real_number`: an int or float of
    Python or numpy, a 0-d numpy array of one, a Fraction or a Decimal, as the entries of
    :func:`real_array`'s vectors; not a bool, a string or a complex number), finite, and in
    [low, high] (``above``: strictly above ``low``); else ParameterError naming ``name`` with
    ``expected`` (the parameter's own words) and ``shown`` (default: the value). The one check of
    every "finite number in a range" of softraster's parameters."""
    if not _real_number(value):
        raise ParameterError(name, expected, value if shown is None else shown)
    try:
        number = float(value)
    except OverflowError:  # an int beyond float's range
        number = math.inf
    if not (math.isfinite(number) and (number > low if above else number >= low) and number <= high):
        raise ParameterError(name, expected, value if shown is None else shown)
    return number


def checked_flag(name: str, value) -> bool:
    """``value`` as a bool when it is True or False (a Python or numpy bool), else ParameterError
    naming ``name``: a string "no" or a 1 is not taken for a flag."""
    if not isinstance(value, (bool, np.bool_)):
        raise ParameterError(name, "True or False", value)
    return bool(value)


#: The most samples of a search or a curve (zfight.onset_distance, softraster depth's distances).
SAMPLES_MOST = 100_000


def checked_count(name: str, value, low: int, high: int) -> int:
    """``value`` as an int when it is an integer (a Python or numpy int, not a bool) in [low, high];
    else ParameterError naming ``name``. The one check of a count of softraster's parameters (a
    built-in mesh's subdivisions and segments, the samples of a search)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or not low <= value <= high:
        raise ParameterError(name, f"an integer in [{low}, {high}]", value)
    return int(value)


def real_array(name: str, value, expected: str) -> np.ndarray:
    """``value`` as a float64 array when every entry is a real number (a Python or numpy int or
    float, not a bool, a string or a complex number), else ParameterError naming ``name`` with
    ``expected``. Shapes and finiteness are the caller's to check. The one check of "numbers" in
    the vectors and matrices of softraster's parameters (a string "5" or True is not one, even
    though numpy would convert it)."""
    try:
        array = np.asarray(value)
        if array.dtype.kind == "O" or not isinstance(value, np.ndarray):  # lists: (True, 0, 0) is an int array
            entries = np.asarray(value, dtype=object).ravel()
            if not all(_real_number(v) for v in entries):
                raise TypeError
        elif array.dtype.kind not in "iuf":
            raise TypeError
        with np.errstate(over="ignore"):
            return array.astype(np.float64)
    except (TypeError, ValueError, OverflowError):
        if isinstance(value, np.ndarray):
            shown = f"an array of {value.dtype} of shape {value.shape}"
        else:  # a list or tuple as given; anything else by its type (a str "abc" as 'str')
            shown = value if isinstance(value, (list, tuple)) else type(value).__name__
        raise ParameterError(name, expected, shown) from None


def finite_vector(name: str, value, length: int = 3) -> np.ndarray:
    """``value`` as a float64 vector of ``length`` finite entries (real numbers: not strings,
    bools or complex numbers, :func:`real_array`), else ParameterError naming ``name``."""
    vector = real_array(name, value, f"{length} numbers")
    if vector.shape != (length,):
        raise ParameterError(name, f"{length} numbers", value)
    if not np.all(np.isfinite(vector)):
        raise ParameterError(name, "finite numbers", value)
    return vector


def _real_number(value) -> bool:
    """A real number: a Python or numpy int or float, a Fraction or Decimal, or a 0-d numpy array
    of one; not a bool, a string or a complex number."""
    if isinstance(value, np.ndarray):
        return value.ndim == 0 and value.dtype.kind in "iuf"
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_)) or (
        isinstance(value, decimal.Decimal) and value.is_finite())


def _whole_number(value) -> bool:
    """A real number (:func:`_real_number`) equal to an int: 64, 64.0, np.int32(64), np.array(64)."""
    if not _real_number(value):
        return False
    try:
        number = float(value)
    except OverflowError:  # an int beyond float's range: whole, but no size (validate_size's range says so)
        return True
    return math.isfinite(number) and number == int(number)


def validate_size(size) -> tuple[int, int]:
    """``size`` as (W, H) ints with 1 <= W, H <= MAX_SIDE and W * H <= MAX_PIXELS (whole numbers:
    ints, or floats such as 64.0; not strings or bools)."""
    try:
        if (isinstance(size, (str, bytes, dict, set, frozenset)) or len(size) != 2
                or not all(_whole_number(v) for v in size)):  # (a dict or set has no order)
            raise ValueError
        width, height = (int(v) for v in size)
    except (TypeError, ValueError):
        raise ParameterError("size", "two integers (width, height)", size) from None
    if not (1 <= width <= MAX_SIDE and 1 <= height <= MAX_SIDE):
        raise ParameterError("size", f"width and height between 1 and {MAX_SIDE}", size)
    if width * height > MAX_PIXELS:
        raise ParameterError("size", f"at most {MAX_PIXELS} pixels (width * height)", size)
    return width, height


def validate_pixel(pixel, size=None) -> tuple[int, int]:
    """``pixel`` as (X, Y) ints inside a (W, H) frame (no range check when ``size`` is None), X the
    column and Y the row from the top (as ``fb.color[Y, X]``): a pair of whole numbers or the
    text 'X,Y'; else ParameterError naming ``pixel``. The one check of a pixel argument (explain,
    stages)."""
    expected = "two whole numbers X,Y (column, row from the top)"
    try:
        if isinstance(pixel, (bytes, dict, set, frozenset)):  # a dict or a set has no order
            raise ValueError
        values = pixel.split(",") if isinstance(pixel, str) else list(pixel)
        if len(values) != 2 or any(isinstance(v, bool) for v in values):
            raise ValueError
        if isinstance(pixel, str):
            texts = [v.strip() for v in values]
            if any(t != str(int(t)) for t in texts):
                raise ValueError
            x, y = int(texts[0]), int(texts[1])
        else:
            if any(int(v) != v for v in values):
                raise ValueError
            x, y = int(values[0]), int(values[1])
    except (TypeError, ValueError, OverflowError):
        raise ParameterError("pixel", expected, pixel) from None
    if size is None:
        return x, y
    width, height = size
    if not (0 <= x < width and 0 <= y < height):
        raise ParameterError("pixel", f"X in [0, {width - 1}] and Y in [0, {height - 1}] for a {width}x{height} frame",
                             (x, y))
    return x, y
