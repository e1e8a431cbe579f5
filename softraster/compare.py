"""Pixel-by-pixel comparison of two Framebuffers (numpy vs GL), with the tolerances of issue 4.

:func:`compare_framebuffers` measures; :func:`tolerance_failures` checks the measurements
against :data:`TOLERANCES` of the input mode (or any bounds); :func:`difference_image` and
:func:`heat_map` draw the colour difference, :func:`summary` is the one-line report and
:func:`json_ready` the JSON conversion of every softraster report. "Same-triangle pixels" are the pixels where both
renders drew the same face: colour, barycentrics and depth are compared there, because the
numpy renderer shades *deferred* from its visibility result and a pixel that shows different
faces in the two renders has no common value to compare.

Scenes against OpenGL (``softraster compare``, :func:`softraster.testing.assert_gl_parity`):
:func:`compare_scene` / :func:`compare_render` render both backends and return a
:class:`SceneComparison` (metrics, the tolerances of :func:`tolerances_for` with the measured
:data:`EXCEPTIONS`, failures, a text report, JSON, a heat map and a side-by-side image);
:func:`scene_file_scenes` expands a figure file into its panels.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass

import numpy as np

from .backends import DEFAULT_GL_MODE
from .conventions import checked_number, real_array
from .depth_buffer import depth_setup
from .errors import OutputError, ParameterError, SceneError, checked_path, closest_name
from .figures import contact_sheet, figure_from_data, is_figure_data, panel_image, slug
from .framebuffer import Framebuffer
from .gl import render_gl
from .gl.programs import MODES, check_mode  # noqa: F401  (MODES: the GL renderer's input modes, compared here too)
from .image_io import OutputSet, joined, png_bytes, to_unorm8
from .pipeline import render
from .scene import checked_scene, load_scene_data, mesh_digest, scene_from_dict
from .shading import shading_names
from .zfight import predict

#: Acceptance of issue 4 per input mode (against llvmpipe).
#:  shared: zero coverage mismatches; triangle ids identical except at exact depth ties;
#:          depth |diff| <= 1e-6; colour |diff| <= 1e-4 (same-triangle pixels).
#:  full:   coverage mismatches <= 1e-4 of the covered pixels; depth |diff| <= 1e-5;
#:          colour |diff| <= 2e-4; 8-bit images identical on >= 99.9% of the pixels and never
#:          more than 1 level apart (on same-triangle pixels: at a coverage mismatch a pixel is
#:          background in one render and surface in the other, which the 1e-4 allowance admits).
TOLERANCES = {
    "shared": {
        "coverage_mismatch_fraction": 0.0,
        "triangle_id_mismatches_not_tied": 0,
        "depth_max_abs": 1e-6,
        "color_max_abs": 1e-4,
    },
    "full": {
        "coverage_mismatch_fraction": 1e-4,
        "depth_max_abs": 1e-5,
        "color_max_abs": 2e-4,
        "unorm8_identical_fraction_min": 0.999,
        "unorm8_max_level_diff": 1,
    },
}

#: Percentiles of the per-pixel colour difference that are reported.
PERCENTILES = (50.0, 99.0, 99.9, 100.0)

#: A reference colour channel within this many 8-bit levels of a half level (k + 0.5) / 255 is a
#: rounding tie: either neighbouring level is a correct 8-bit value of it (e.g. the default
#: ambient 0.1 is 25.5 levels: Gouraud's unlit pixels, where float32 interpolation of the constant
#: 0.1 lands one ulp either side).
HALF_LEVEL_TIE = 1e-4


def float32_ulps(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance in float32 units in the last place between finite float32 arrays (same shape) -> int64.

    Uses the monotonic mapping of IEEE bit patterns to integers, so it is right across zero too.
    """
    def ordered(name, x):
        values = np.asarray(x)
        if values.dtype.kind not in "biuf":
            raise ParameterError(name, "an array of real numbers", f"an array of {values.dtype}")
        with np.errstate(over="ignore"):  # beyond float32's range: +-inf, as the float32 buffers hold it
            bits = values.astype(np.float32).view(np.int32).astype(np.int64)
        return np.where(bits < 0, -(bits & 0x7FFFFFFF), bits)

    first, second = ordered("a", a), ordered("b", b)
    if first.shape != second.shape:
        raise ParameterError("b", f"an array of a's shape {first.shape}", second.shape)
    return np.abs(first - second)


def _ssim(reference: np.ndarray, candidate: np.ndarray) -> float | None:
    try:
        from skimage.metrics import structural_similarity
    except ImportError:
        return None
    side = min(reference.shape[:2])
    win = min(7, side if side % 2 else side - 1)
    if win < 3:
        return None
    return float(structural_similarity(reference, candidate, data_range=1.0, channel_axis=-1, win_size=win))


def _psnr(reference: np.ndarray, candidate: np.ndarray) -> float | None:
    try:
        from skimage.metrics import peak_signal_noise_ratio
    except ImportError:
        return None
    if np.array_equal(reference, candidate):
        return math.inf
    return float(peak_signal_noise_ratio(reference, candidate, data_range=1.0))


def difference_image(reference: np.ndarray, candidate: np.ndarray, eight_bit: bool = False) -> np.ndarray:
    """(H, W) float64: the largest |colour difference| over the channels at each pixel, of two
    (H, W, C) colour images (for heat maps and per-pixel thresholds); a NaN or infinite value on
    either side is an infinite difference. ParameterError naming the side for finite values so
    large that their difference is beyond float64 (|value| about 1e308).

    eight_bit: the colours are k / 255 levels (already through GL's unorm conversion): the
    difference is then computed in whole levels, |k_ref - k_cand| / 255 exactly in float64, so
    that a threshold of 1/255 admits one level.
    """
    sides = {}
    for name, image in (("reference", reference), ("candidate", candidate)):
        try:
            sides[name] = np.asarray(image, dtype=np.float64)
        except (TypeError, ValueError, OverflowError):
            raise ParameterError(name, "a colour image (H, W, C) of real numbers", type(image).__name__) from None
    reference, candidate = sides["reference"], sides["candidate"]
    if reference.ndim != 3:
        raise ParameterError("reference", "a colour image (H, W, C)", reference.shape)
    if reference.shape != candidate.shape:
        raise ParameterError("candidate", f"a colour image of the reference's shape {reference.shape} (H, W, C)",
                             candidate.shape)
    with np.errstate(over="ignore", invalid="ignore"):  # NaN, infinite or beyond float64: checked below
        if eight_bit:
            difference = np.abs(np.rint(reference * 255.0) - np.rint(candidate * 255.0)).max(axis=-1) / 255.0
        else:
            difference = np.abs(reference - candidate).max(axis=-1)
    finite = np.isfinite(reference).all(axis=-1) & np.isfinite(candidate).all(axis=-1)
    beyond = finite & ~np.isfinite(difference)  # two finite colours whose difference float64 cannot hold
    if beyond.any():
        row, column = np.argwhere(beyond)[0]
        side = "reference" if np.abs(reference[row, column]).max() >= np.abs(candidate[row, column]).max() else "candidate"
        limit = "levels (value x 255 within float64: |value| up to about 7e305)" if eight_bit else (
            "values whose differences float64 holds (|value| up to about 8e307)")
        raise ParameterError(side, f"colour {limit}; NaN and infinite values count as an infinite difference",
                             float(np.abs(sides[side][row, column]).max()))
    difference[~finite] = np.inf
    return difference


#: A pixel's colour is drawn in this colour in heat maps where only one side covers it.
COVERAGE_MISMATCH_COLOR = (255, 0, 255)


def checked_scale(name: str, scale, allow_zero: bool = False) -> float:
    """A heat map's scale (the difference drawn white) as a float: a finite number > 0 (>= 0 with
    ``allow_zero``: :func:`heat_map`'s scale 0 draws every differing pixel white), else
    ParameterError naming ``name`` (``scale``, golden diff's ``--scale``)."""
    words = "a finite number >= 0" if allow_zero else "a finite number > 0"
    return checked_number(name, scale, f"{words} (the difference drawn white)", 0.0, above=not allow_zero)


def heat_map(difference: np.ndarray, scale: float | None = None,
             coverage_mismatch: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """((H, W, 3) uint8, scale) of a :func:`difference_image`: black (no difference) through red
    and yellow to white at ``scale`` (default: the largest finite difference, which is returned);
    infinite (NaN-colour) differences white; pixels covered on one side only in magenta
    (:data:`COVERAGE_MISMATCH_COLOR`). A scale of 0 (no finite difference) draws every
    differing pixel white."""
    difference = real_array("difference", difference, "an (H, W) array of differences (difference_image)")
    if difference.ndim != 2:
        raise ParameterError("difference", "an (H, W) array of differences (difference_image)", difference.shape)
    if (difference < 0).any():
        raise ParameterError("difference", "differences >= 0 (NaN and inf: drawn white)", float(difference.min()))
    if coverage_mismatch is not None:
        mask = np.asarray(coverage_mismatch)
        if mask.dtype != bool or mask.shape != difference.shape:
            raise ParameterError("coverage_mismatch", f"a bool array of the difference's shape {difference.shape}",
                                 f"an array of {mask.dtype} of shape {mask.shape}")
    if scale is not None:
        checked_scale("scale", scale, allow_zero=True)
    if scale is None:
        finite = difference[np.isfinite(difference)]
        scale = float(finite.max()) if finite.size else 0.0
    scale = float(scale)
    if not scale > 0:
        t = np.where(difference > 0, 1.0, 0.0)
        t[np.isnan(difference)] = 1.0
    else:
        with np.errstate(over="ignore"):  # a difference beyond float64 / scale: white, as any above the scale
            t = np.clip(np.nan_to_num(difference / scale, nan=1.0, posinf=1.0), 0.0, 1.0)
    ramp = np.stack([np.clip(3.0 * t, 0, 1), np.clip(3.0 * t - 1.0, 0, 1), np.clip(3.0 * t - 2.0, 0, 1)], axis=-1)
    image = np.rint(ramp * 255.0).astype(np.uint8)
    if coverage_mismatch is not None:
        image[mask] = COVERAGE_MISMATCH_COLOR
    return image, scale


#: Metrics measured on the pixels that show the same face in both (same_triangle of them).
SAME_FACE_METRICS = ("depth_max_abs", "depth_max_ulps", "depth_code_max_diff", "color_max_abs", "color_percentiles",
                     "bary_max_abs", "unorm8_max_level_diff")
#: Why a metric was not measured (the text of ``metrics["not_measured"]``).
NO_SAME_FACE = "no pixel shows the same face in both"
NO_COVERED_BOTH = "no pixel is covered in both"
NO_ARRAYS = "images have no coverage, faces, depth or barycentrics"
#: The metrics a comparison of two images (colours alone: PNGs, golden diff) does not measure.
IMAGE_UNMEASURED = ("covered_reference", "covered_candidate", "covered_union", "coverage_mismatches",
                    "only_reference", "only_candidate", "coverage_mismatch_fraction", "coverage_mismatch_pixels",
                    "covered_both", "same_triangle", "triangle_id_mismatches", "triangle_id_mismatches_tied",
                    "triangle_id_mismatches_not_tied", "triangle_id_mismatch_pixels", "object_id_mismatches",
                    "depth_max_abs", "depth_max_ulps", "depth_max_abs_covered_both", "depth_code_mismatches",
                    "depth_code_max_diff", "bary_max_abs")


def not_measured(metrics: dict) -> dict:
    """{metric: why} of the metrics of ``metrics`` that were not measured (no pixel to measure them
    on: e.g. every covered pixel shows another face), from ``metrics["not_measured"]``; {} for none.
    ParameterError when ``metrics`` is not a dict (what every report of metrics reads first)."""
    if not isinstance(metrics, dict):
        raise ParameterError("metrics", "a dict of metrics (softraster.compare.compare_framebuffers)",
                             type(metrics).__name__)
    return metrics.get("not_measured") or {}


def reported_metrics(metrics: dict) -> dict:
    """``metrics`` as the reports give them: every metric that was not measured (:func:`not_measured`)
    is None (JSON null; its key stays), ``not_measured`` says why. The values in ``metrics`` itself
    stay numbers (0 where nothing was measured), so that code reading them as numbers keeps working."""
    missing = not_measured(metrics)
    return {key: (None if key in missing else value) for key, value in metrics.items()}


def measured(metrics: dict, key: str, digits: int = 3) -> str:
    """A metric for a text report: :func:`number`, or "n/a" when it was not measured."""
    return "n/a" if key in not_measured(metrics) else number(metrics.get(key), digits)


#: compare_framebuffers measures bands of whole rows of at most this many pixels at a time (at
#: least :data:`COMPARE_BAND_ROWS_LEAST` rows): a frame of up to 2048 x 2048 is one band, and the
#: metrics' temporaries (about 280 bytes a pixel) no longer grow with the frame (16000 x 4000 asked
#: for 25 GB of them).
COMPARE_BAND = 1 << 22
COMPARE_BAND_ROWS_LEAST = 16


def compare_framebuffers(reference: Framebuffer, candidate: Framebuffer) -> dict:
    """Metrics of ``candidate`` (e.g. GL) against ``reference`` (e.g. numpy), both (W, H) the same.

    Returns a dict of plain Python numbers, plus ``coverage_mismatch_pixels`` ((N, 2) int64 array
    of (row, column), row 0 at the top) and ``triangle_id_mismatch_pixels`` (the same for pixels
    covered by both with different faces):

    * pixels, covered_reference, covered_candidate, covered_union;
    * coverage_mismatches (= only_reference + only_candidate), coverage_mismatch_fraction
      (of covered_union);
    * covered_both, same_triangle, triangle_id_mismatches, triangle_id_mismatches_tied (equal
      depth in both renders: an exact depth tie, where the draw order decides),
      triangle_id_mismatches_not_tied;
    * depth_max_abs, depth_max_ulps (same-triangle pixels), depth_max_abs_covered_both;
    * color_max_abs, color_percentiles {p: value} of the per-pixel max |diff| over RGBA,
      bary_max_abs (same-triangle pixels);
    * unorm8_identical_fraction (all pixels, all four channels equal after GL's unorm8
      conversion), unorm8_max_level_diff (same-triangle pixels), unorm8_max_level_diff_all;
      unorm8_half_level_ties (pixels covered by both, whatever face each shows, that differ in
      8 bits by one level and only in channels whose reference value is a rounding tie,
      :data:`HALF_LEVEL_TIE`) and
      unorm8_identical_fraction_excluding_ties (identical / (pixels - ties));
    * psnr, ssim (scikit-image on the clamped RGB, data_range 1; None without scikit-image);
    * not_measured: {metric: why} of the metrics there was no pixel to measure on
      (:data:`SAME_FACE_METRICS` when no pixel shows the same face in both,
      depth_max_abs_covered_both when none is covered in both; {} otherwise). Their values are 0
      here; the reports show them as "n/a: why" and the JSON as null (:func:`reported_metrics`),
      and a bound on one of them holds (there is no pixel to exceed it).

    Measured band by band (:data:`COMPARE_BAND`): the memory beyond the two framebuffers is a
    band's temporaries and 8 bytes per same-triangle pixel (the colour differences the percentiles
    need), whatever the size. A frame of one band gets the numbers of one whole-frame computation;
    over several bands, the sums of PSNR and SSIM are added band by band (SSIM's windows see the
    rows either side of a band: the same map, the mean's roundings aside).
    """
    for name, framebuffer in (("reference", reference), ("candidate", candidate)):
        if not isinstance(framebuffer, Framebuffer):
            raise ParameterError(name, "a softraster Framebuffer", type(framebuffer).__name__)
        # (its arrays' shapes are consistent: a Framebuffer checks them when it is made, framebuffer.check_arrays)
    if reference.depth.shape != candidate.depth.shape:
        raise ParameterError("candidate", f"a framebuffer of size {reference.size}", candidate.size)
    if reference.depth.size == 0:  # a Framebuffer may be made empty; no render is
        raise ParameterError("reference", "a framebuffer of at least 1 x 1 pixels", reference.size)
    height, width = reference.depth.shape
    rows = max(COMPARE_BAND_ROWS_LEAST, COMPARE_BAND // width)
    starts = list(range(0, height, rows))
    if len(starts) > 1 and height - starts[-1] < COMPARE_BAND_ROWS_LEAST:  # a short last band joins the one before
        starts.pop()
    bands = [_band_metrics(reference, candidate, row0, stop) for row0, stop in zip(starts, starts[1:] + [height])]
    whole = len(bands) == 1

    def total(key):
        return sum(band[key] for band in bands)

    def largest(key, where):  # the largest of the bands' maxima (NaN wins, as in one max), 0 where none
        values = [band[key] for band in bands if band[where]]
        return np.max(values) if values else 0

    same_color = np.concatenate([band["same_color"] for band in bands])
    with np.errstate(over="ignore", invalid="ignore"):  # infinite differences (inf - inf in the interpolation)
        percentiles = ({p: float(v) for p, v in zip(PERCENTILES, np.percentile(same_color, PERCENTILES))}
                       if same_color.size else {p: 0.0 for p in PERCENTILES})
    pixels, union, mismatches = height * width, total("covered_union"), total("coverage_mismatches")
    same_any, both_any = total("same_triangle") > 0, total("covered_both") > 0
    identical, ties = total("identical"), total("unorm8_half_level_ties")
    codes = {}
    if reference.depth_code is not None and candidate.depth_code is not None:  # unorm buffers: the stored codes
        codes = {"depth_code_mismatches": total("depth_code_mismatches"),
                 "depth_code_max_diff": int(largest("depth_code_max_diff", "same_triangle"))}
    missing = {}
    if not same_any:
        missing.update({key: NO_SAME_FACE for key in SAME_FACE_METRICS if key in codes or not key.startswith("depth_code")})
    if not both_any:
        missing["depth_max_abs_covered_both"] = NO_COVERED_BOTH
    return {
        **codes,
        "not_measured": missing,
        "object_id_mismatches": total("object_id_mismatches"),
        "pixels": pixels,
        "covered_reference": total("covered_reference"),
        "covered_candidate": total("covered_candidate"),
        "covered_union": union,
        "coverage_mismatches": mismatches,
        "only_reference": total("only_reference"),
        "only_candidate": total("only_candidate"),
        "coverage_mismatch_fraction": mismatches / union if union else 0.0,
        "coverage_mismatch_pixels": np.concatenate([band["coverage_mismatch_pixels"] for band in bands]),
        "covered_both": total("covered_both"),
        "same_triangle": total("same_triangle"),
        "triangle_id_mismatches": total("triangle_id_mismatches"),
        "triangle_id_mismatches_tied": total("triangle_id_mismatches_tied"),
        "triangle_id_mismatches_not_tied": total("triangle_id_mismatches_not_tied"),
        "triangle_id_mismatch_pixels": np.concatenate([band["triangle_id_mismatch_pixels"] for band in bands]),
        "depth_max_abs": float(largest("depth_max_abs", "same_triangle")),
        "depth_max_ulps": int(largest("depth_max_ulps", "same_triangle")),
        "depth_max_abs_covered_both": float(largest("depth_max_abs_covered_both", "covered_both")),
        "color_max_abs": float(same_color.max()) if same_color.size else 0.0,
        "color_percentiles": percentiles,
        "bary_max_abs": float(largest("bary_max_abs", "same_triangle")),
        "unorm8_identical_fraction": identical / pixels,
        "unorm8_half_level_ties": ties,
        "unorm8_identical_fraction_excluding_ties": identical / max(1, pixels - ties),
        "unorm8_max_level_diff": int(largest("unorm8_max_level_diff", "same_triangle")),
        "unorm8_max_level_diff_all": int(largest("unorm8_max_level_diff_all", "pixels")),
        "psnr": bands[0]["psnr"] if whole else _banded_psnr(bands, pixels),
        "ssim": bands[0]["ssim"] if whole else _banded_ssim(bands),
    }


def _band_metrics(reference: Framebuffer, candidate: Framebuffer, row0: int, row1: int) -> dict:
    """The counts, maxima and sums of :func:`compare_framebuffers` over the rows [row0, row1) (a
    band of B pixels): what it adds up; ``same_color`` (M,) float64 the colour differences of the
    band's same-triangle pixels, the mismatch pixels (n, 2) in frame rows. A band that is the whole
    frame has its ``psnr`` and ``ssim`` (:func:`_psnr`, :func:`_ssim`), the others the sums of
    :func:`_banded_psnr` and :func:`_banded_ssim`."""
    height = reference.depth.shape[0]
    rows = slice(row0, row1)
    ref_cover, cand_cover = reference.triangle_id[rows] >= 0, candidate.triangle_id[rows] >= 0  # the band's coverage
    mismatch = ref_cover != cand_cover
    both = ref_cover & cand_cover
    ref_depth, cand_depth = reference.depth[rows], candidate.depth[rows]
    same = both & (reference.triangle_id[rows] == candidate.triangle_id[rows]) & (
        reference.object_id[rows] == candidate.object_id[rows])
    id_mismatch = both & ~same
    tied = id_mismatch & (ref_depth == cand_depth)
    ref_color, cand_color = reference.color[rows], candidate.color[rows]
    # infinite colours, depths or barycentrics (a float32 overflow) give NaN or infinite metrics, which fail
    # every bound: without numpy's warnings (inf - inf, inf * 255)
    with np.errstate(over="ignore", invalid="ignore"):
        depth_diff = np.abs(ref_depth.astype(np.float64) - cand_depth.astype(np.float64))
        color_diff = np.abs(ref_color.astype(np.float64) - cand_color.astype(np.float64)).max(axis=-1)
        bary_diff = np.abs(reference.bary[rows].astype(np.float64) - candidate.bary[rows].astype(np.float64)).max(axis=-1)
        ref8, cand8 = to_unorm8(ref_color), to_unorm8(cand_color)
        channel_diff = ref8 != cand8  # (b, W, 4)
        level_diff = np.abs(ref8.astype(np.int16) - cand8.astype(np.int16)).max(axis=-1)
        levels = np.nan_to_num(ref_color.astype(np.float64)) * 255.0
        at_half_level = np.abs(levels - np.floor(levels) - 0.5) <= HALF_LEVEL_TIE
        # a tie: one level off, only in channels on a half level, on any pixel covered by both (also
        # where the faces differ: a face drawn twice, in another corner order, interpolates the same
        # colour with other roundings, and the depth test picks either copy)
        ties = both & (level_diff == 1) & np.all(~channel_diff | at_half_level, axis=-1)
    same_any, both_any = bool(same.any()), bool(both.any())
    band = {
        "covered_reference": int(np.count_nonzero(ref_cover)), "covered_candidate": int(np.count_nonzero(cand_cover)),
        "covered_union": int(np.count_nonzero(ref_cover | cand_cover)),
        "coverage_mismatches": int(np.count_nonzero(mismatch)),
        "only_reference": int(np.count_nonzero(ref_cover & ~cand_cover)),
        "only_candidate": int(np.count_nonzero(cand_cover & ~ref_cover)),
        "coverage_mismatch_pixels": np.argwhere(mismatch) + (row0, 0),
        "covered_both": int(np.count_nonzero(both)), "same_triangle": int(np.count_nonzero(same)),
        "object_id_mismatches": int(np.count_nonzero(both & (reference.object_id[rows] != candidate.object_id[rows]))),
        "triangle_id_mismatches": int(np.count_nonzero(id_mismatch)),
        "triangle_id_mismatches_tied": int(np.count_nonzero(tied)),
        "triangle_id_mismatches_not_tied": int(np.count_nonzero(id_mismatch & ~tied)),
        "triangle_id_mismatch_pixels": np.argwhere(id_mismatch) + (row0, 0),
        "depth_max_abs": depth_diff[same].max() if same_any else 0.0,
        "depth_max_ulps": float32_ulps(ref_depth[same], cand_depth[same]).max() if same_any else 0,
        "depth_max_abs_covered_both": depth_diff[both].max() if both_any else 0.0,
        "same_color": color_diff[same],
        "bary_max_abs": bary_diff[same].max() if same_any else 0.0,
        "identical": int(np.count_nonzero(~np.any(channel_diff, axis=-1))),
        "unorm8_half_level_ties": int(np.count_nonzero(ties)),
        "unorm8_max_level_diff": level_diff[same].max() if same_any else 0,
        "unorm8_max_level_diff_all": level_diff.max(), "pixels": True,
    }
    if reference.depth_code is not None and candidate.depth_code is not None:
        code_diff = np.abs(reference.depth_code[rows].astype(np.int64) - candidate.depth_code[rows].astype(np.int64))
        band["depth_code_mismatches"] = int(np.count_nonzero(code_diff))
        band["depth_code_max_diff"] = code_diff[same].max() if same_any else 0
    del depth_diff, color_diff, bary_diff, ref8, cand8, channel_diff, level_diff, levels, at_half_level
    halo = slice(max(0, row0 - SSIM_HALO), min(height, row1 + SSIM_HALO))  # the rows SSIM's windows reach
    ref_rgb = np.clip(np.nan_to_num(reference.color[halo, :, :3].astype(np.float64)), 0.0, 1.0)
    cand_rgb = np.clip(np.nan_to_num(candidate.color[halo, :, :3].astype(np.float64)), 0.0, 1.0)
    if row0 == 0 and row1 == height:
        band.update(psnr=_psnr(ref_rgb, cand_rgb), ssim=_ssim(ref_rgb, cand_rgb))
    else:
        own = slice(row0 - halo.start, row1 - halo.start)  # the band's own rows of the halo's
        band.update(squared_error=float(np.sum((ref_rgb[own] - cand_rgb[own]) ** 2, dtype=np.float64)),
                    ssim_sums=_ssim_sums(ref_rgb, cand_rgb, own.start, own.stop, row0, height))
    return band


#: Rows either side of a band that SSIM's 7 x 7 windows (:func:`_ssim`) reach.
SSIM_HALO = 3


def _banded_psnr(bands: list, pixels: int) -> float | None:
    """The PSNR of :func:`_psnr` from the bands' sums of squared RGB differences (3 per pixel)."""
    if _psnr(np.zeros((1, 1, 3)), np.ones((1, 1, 3))) is None:  # no scikit-image: None, as a whole frame's
        return None
    error = sum(band["squared_error"] for band in bands) / (3 * pixels)
    return math.inf if error == 0.0 else float(10.0 * np.log10(1.0 / error))


def _ssim_sums(reference: np.ndarray, candidate: np.ndarray, first: int, stop: int, row0: int, height: int):
    """(sums (3,) float64, count) of scikit-image's SSIM map of the RGB rows ``reference``,
    ``candidate`` (h, W, 3) over their rows [first, stop) (frame rows from ``row0``) that the
    whole frame's mean keeps (not within the window's radius of an edge); None without scikit-image
    or for a frame too small for SSIM (as :func:`_ssim`)."""
    try:
        from skimage.metrics import structural_similarity
    except ImportError:
        return None
    width = reference.shape[1]
    win = min(7, height if height % 2 else height - 1, width if width % 2 else width - 1)
    if win < 3:
        return None
    pad = (win - 1) // 2
    _, ssim_map = structural_similarity(reference, candidate, data_range=1.0, channel_axis=-1, win_size=win, full=True)
    keep_first, keep_stop = max(first, pad - row0 + first), min(stop, height - pad - row0 + first)
    kept = ssim_map[max(keep_first, 0):max(keep_stop, 0), pad:width - pad]
    return kept.sum(axis=(0, 1), dtype=np.float64), kept.shape[0] * kept.shape[1]


def _banded_ssim(bands: list) -> float | None:
    """The mean SSIM of :func:`_ssim` (the channels' means, averaged) from the bands' sums."""
    sums = [band["ssim_sums"] for band in bands]
    if any(item is None for item in sums):
        return None
    count = sum(n for _, n in sums)
    return float(np.mean(np.sum([total for total, _ in sums], axis=0) / count)) if count else None


def tolerance_failures(metrics: dict, mode: str | None = None, tolerances: dict | None = None) -> list[str]:
    """The bounds that ``metrics`` (from :func:`compare_framebuffers`) exceed, as readable lines
    ([] when all hold): those of ``tolerances`` ({KEY: ceiling, KEY_min: floor}), by default
    :data:`TOLERANCES` of ``mode`` ("shared" or "full"). A metric that was not measured (None,
    e.g. the SSIM of an image under 3 pixels wide, or without scikit-image) fails every bound on
    it, with a line that says so; a NaN metric fails too."""
    missing = not_measured(metrics)  # (metrics checked first: a bad one is named as such)
    if tolerances is None:
        tolerances = TOLERANCES[check_mode(mode)]
    checked_tolerances(tolerances)
    failures = []
    for key, limit in tolerances.items():
        floor = key.endswith("_min")
        metric = key[: -len("_min")] if floor else key
        value = metrics.get(metric)
        if metric in missing:  # no pixel to measure it on: none exceeds the bound
            continue
        if value is not None and not _is_number(value):
            raise ParameterError(f"metrics['{metric}']", "a number or None (not measured)", value)
        if value is None:
            failures.append(f"{metric} not measured (bound {key} = {limit})")
        elif floor and not value >= limit:
            failures.append(f"{metric} = {value} < {limit}")
        elif not floor and not value <= limit:
            failures.append(f"{key} = {value} > {limit}")
    return failures


def _is_number(value) -> bool:
    """Whether a metric's value is a number (a Python or numpy int or float, not a bool)."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def number(value, digits: int = 3) -> str:
    """A metric for a report: ``digits`` significant digits, "n/a" for None (not measured),
    "nan" / "inf" for non-finite values."""
    if isinstance(digits, (bool, np.bool_)) or not isinstance(digits, (int, np.integer)) or digits < 1:
        raise ParameterError("digits", "a whole number >= 1 (significant digits)", digits)
    if value is None:
        return "n/a"
    if not _is_number(value):
        raise ParameterError("value", "a metric: a number, or None (not measured)", value)
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    value = float(value)
    return f"{value:.{digits}g}" if math.isfinite(value) else str(value)


#: The metrics :func:`summary` reports.
SUMMARY_METRICS = ("coverage_mismatches", "covered_union", "only_reference", "only_candidate", "triangle_id_mismatches",
                   "triangle_id_mismatches_tied", "depth_max_abs", "depth_max_ulps", "color_max_abs",
                   "color_percentiles", "bary_max_abs", "unorm8_identical_fraction", "unorm8_half_level_ties",
                   "unorm8_max_level_diff", "unorm8_max_level_diff_all")


def summary(metrics: dict) -> str:
    """One line of the main metrics, for test messages, logs and ``golden check``."""
    m = metrics
    missing = not_measured(m)
    absent = [key for key in SUMMARY_METRICS if key not in m]
    if absent:
        raise ParameterError("metrics", "the metrics of softraster.compare.compare_framebuffers",
                             f"a dict without {', '.join(absent)}")
    if "depth_max_abs" in missing:  # nothing measured on same-face pixels: say so, not "0"
        same_face = f"depth, colour, bary: n/a: {missing['depth_max_abs']}, "
        level = f"max level n/a (all {m['unorm8_max_level_diff_all']}), "
    else:
        same_face = (f"depth {number(m['depth_max_abs'])} ({m['depth_max_ulps']} ulp), "
                     f"colour {number(m['color_max_abs'])} (p99 {number(m['color_percentiles'][99.0])}), "
                     f"bary {number(m['bary_max_abs'])}, ")
        level = f"max level {m['unorm8_max_level_diff']} (all {m['unorm8_max_level_diff_all']}), "
    return (
        f"coverage mismatches {m['coverage_mismatches']}/{m['covered_union']} "
        f"(ref only {m['only_reference']}, cand only {m['only_candidate']}), "
        f"id mismatches {m['triangle_id_mismatches']} (tied {m['triangle_id_mismatches_tied']}), "
        + same_face
        + f"8-bit identical {m['unorm8_identical_fraction']:.5f} ({m['unorm8_half_level_ties']} half-level ties) "
        + level
        + f"SSIM {number(m.get('ssim'), 6)}"
    )


#: Pixel lists in JSON reports are cut to this many (the count is always complete).
MAX_PIXELS_IN_JSON = 100


def json_ready(value, max_rows: int | None = None):
    """``value`` (dicts, lists, tuples, numpy arrays and scalars) as strict JSON: numpy values as
    Python numbers and lists, arrays cut to their first ``max_rows`` rows (None: all), and
    non-finite floats as the strings "inf", "-inf" and "nan" (the one convention of every JSON
    softraster writes: compare, golden and depth reports)."""
    if isinstance(value, dict):
        return {str(k): json_ready(v, max_rows) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v, max_rows) for v in value]
    if isinstance(value, np.ndarray):
        return json_ready((value if max_rows is None else value[:max_rows]).tolist(), max_rows)
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    return value


# --------------------------------------------------------------------------- scenes: numpy against GL
#
# What `softraster compare` and softraster.testing.assert_gl_parity do: render a scene with both
# backends, measure with compare_framebuffers, check the tolerances of the input mode (with the
# measured exceptions below), report as text or JSON, and draw the difference. Tolerance specs
# and profiles are parsed by :func:`parse_tolerances` below (softraster.golden re-exports it).

#: Wider tolerances of issue 4's acceptance per (shading, mode): {tolerance key: limit (None:
#: the bound is dropped)}, each with its measured reason. tests/test_gl_parity.py checks every
#: case against TOLERANCES with these; case-specific ones live there beside their case.
EXCEPTIONS = {
    # Rounding ties: a colour exactly on a half level (k + 0.5) / 255 rounds to k or k + 1 by one
    # float32 ulp. The default ambient k_a = 0.1 is 25.5 levels (Gouraud's unlit pixels
    # interpolate the constant 0.1; llvmpipe lands an ulp either side): measured 2.0 % of all
    # pixels on icosphere, 14 % on near_plane_cuts_sphere (its inside is unlit). A zero normal
    # component is 0.5 = 127.5 levels in the normals view: 1 pixel of 91 on tiny_framebuffer_13x7.
    # Every such pixel is counted as a tie (HALF_LEVEL_TIE); without the ties the 8-bit images
    # are identical (>= 99.99 %).
    ("gouraud", "full"): {"unorm8_identical_fraction_min": None, "unorm8_identical_fraction_excluding_ties_min": 0.999},
    ("normals", "full"): {"unorm8_identical_fraction_min": None, "unorm8_identical_fraction_excluding_ties_min": 0.999},
}

#: The input mode a numpy-vs-GL comparison uses unless told (:data:`softraster.backends.DEFAULT_GL_MODE`,
#: one of :data:`MODES`, the GL renderer's input modes; render_gl itself defaults to "full").
DEFAULT_MODE = DEFAULT_GL_MODE
#: Pixels of each list shown in a text report.
PIXELS_IN_REPORT = 10


def depth_format_tolerances(depth_format: str, mode: str) -> dict:
    """The bounds a unorm depth buffer adds (none for float32): in "shared" mode the stored codes
    are identical (depth_code_mismatches 0: measured 0 on every scene, tests/test_depth_formats.py);
    in "full" mode GL's float32 vertex transform moves the depth by up to a few 1e-6, which for
    unorm16 is one code (1.5e-5 > the 1e-5 of float32): depth_max_abs is one code there, as the
    depth images hold it: two neighbouring codes read back as float32 (code / (2^b - 1), each
    rounded) differ by up to one code plus each one's rounding to float32 (:func:`one_code_apart`)."""
    setup = depth_setup(depth_format)
    check_mode(mode)
    if setup.bits is None:
        return {}
    if mode == "shared":
        return {"depth_code_mismatches": 0}
    return {"depth_max_abs": max(TOLERANCES["full"]["depth_max_abs"], one_code_apart(setup.top_code))}


def one_code_apart(top_code: int) -> float:
    """The largest difference of two neighbouring unorm codes c and c + 1 of a buffer whose top code
    is ``top_code`` (2^b - 1) as float32 depths (code / top_code rounded to float32): one code,
    1 / top_code, plus each depth's rounding to float32, at most half an ulp (2^-25 below 1) on each
    side; the bound allows 2^-24 on each side, twice that, as a margin. Checked against every pair
    of neighbouring unorm16 codes (tests/test_compare.py)."""
    checked_number("top_code", top_code, "the top code 2^b - 1 of a unorm buffer (a number >= 1)", 1.0)
    return 1.0 / top_code + 2.0 * 2.0 ** -24


def predicted_fight_share(scene) -> float:
    """Share of a scene's pixels beyond the predicted z-fighting boundary
    (:meth:`softraster.zfight.Prediction.beyond`) in its depth format: 0.0 for a one-mesh scene."""
    if getattr(scene, "objects", None) is None or len(scene.objects) < 2:
        return 0.0
    objects = tuple((mesh_digest(o.mesh), o.model.tobytes(), o.cull) for o in scene.objects)  # scenes made in code
    key = (scene.path, scene.name, scene.size, scene.depth_format, scene.depth_mode, scene.camera, objects)
    if key not in _FIGHT_SHARES:
        prediction = predict(list(scene.objects), scene.camera, scene.size, scene.depth_format, scene.depth_mode)
        _FIGHT_SHARES[key] = float(prediction.beyond().mean())
    return _FIGHT_SHARES[key]


_FIGHT_SHARES: dict = {}


def scene_tolerances(scene, shading: str, mode: str) -> dict:
    """The acceptance of a numpy-vs-GL comparison of ``scene``: :func:`tolerances_for` with the
    bounds of its depth format (:func:`depth_format_tolerances`) and, in "full" mode, room for
    z-fighting: where two objects' surfaces are closer than the buffer resolves (beyond the
    predicted boundary, softraster.zfight) which one keeps a pixel is decided by the float32
    rounding of each renderer's own vertex transform, so the 8-bit images may differ there (shared
    mode, where the clip coordinates are the same, still has identical ids and codes). The floors of
    the 8-bit identical fractions drop by that share of the pixels (measured: zfight_planes in
    unorm24 9.8 % beyond, 5.8 % differ; zfight_decal 2.4 % beyond, 0.24 % differ)."""
    checked_scene(scene)
    return scene_allowances({**tolerances_for(shading, mode), **depth_format_tolerances(scene.depth_format, mode)},
                            scene, mode)


def scene_allowances(tolerances: dict, scene, mode: str) -> dict:
    """``tolerances`` (a cross-backend acceptance: :data:`TOLERANCES` of ``mode`` or a profile of
    :data:`TOLERANCE_PROFILES` made from it) with the room ``scene`` needs against another backend
    in ``mode``, as :func:`scene_tolerances` gives it: a unorm buffer's depth bound at least one
    code (:func:`depth_format_tolerances`, "full" mode), and the 8-bit floors lowered by the share
    of predicted z-fighting ("full" mode), never below 0. Only loosens; bounds ``tolerances`` lacks
    stay absent."""
    if not isinstance(tolerances, dict):
        raise ParameterError("tolerances", "a dict {metric: bound}", type(tolerances).__name__)
    check_mode(mode)
    checked_scene(scene)
    tolerances = dict(tolerances)
    if mode != "full":
        return tolerances
    for key, limit in depth_format_tolerances(scene.depth_format, mode).items():
        if key in tolerances:
            tolerances[key] = max(tolerances[key], limit)
    share = predicted_fight_share(scene)
    if share > 0.0:
        for key in ("unorm8_identical_fraction_min", "unorm8_identical_fraction_excluding_ties_min"):
            if key in tolerances:
                # a floor, never below 0: where the whole frame may fight (two copies of a surface
                # filling it) any share of identical pixels is accepted, not a bound of -0.001
                tolerances[key] = max(0.0, min(tolerances[key], tolerances[key] - share))
    return tolerances


def tolerances_for(shading: str, mode: str, extra: dict | None = None) -> dict:
    """The acceptance of ``mode`` (:data:`TOLERANCES`) for ``shading``, with :data:`EXCEPTIONS`
    and then ``extra`` ({key: limit or None}) applied; a limit of None drops that bound."""
    check_mode(mode)
    if extra is not None and not isinstance(extra, dict):
        raise ParameterError("extra", "a dict {metric: bound or None} or None", type(extra).__name__)
    tolerances = dict(TOLERANCES[mode])
    for changes in (EXCEPTIONS.get((shading, mode), {}), extra or {}):
        for key, limit in changes.items():
            if limit is None:
                tolerances.pop(key, None)
            else:
                tolerances[key] = limit
    return checked_tolerances(tolerances) if extra else tolerances


def resolve_scene_tolerances(scene, mode: str, overrides=None) -> dict:
    """:func:`resolve_tolerances` for a scene: its own acceptance (:func:`scene_tolerances`: the
    depth format's bounds, room for predicted z-fighting in full mode), then ``overrides``."""
    checked_scene(scene)
    return resolve_tolerances(scene.shading, mode, overrides, base=scene_tolerances(scene, scene.shading, mode))


#: Tolerance profiles for ``golden check`` (keys of compare_framebuffers' metrics; ``KEY_min`` is
#: a floor on metric KEY, any other key a ceiling).
#:   exact:  the default: softraster reproduces its own renders bit for bit (same coverage, same
#:           faces, same depth, colour and barycentrics, identical 8-bit images).
#:   full / shared: the numpy-vs-llvmpipe acceptance of issue 4 (compare.TOLERANCES), for goldens
#:           checked with another backend or another GL driver than the one that made them, with
#:           one change: the 8-bit floor is on unorm8_identical_fraction_excluding_ties. A colour
#:           within 1e-4 level of a half level (compare.HALF_LEVEL_TIE: Gouraud's unlit 0.1 = 25.5
#:           levels) rounds either way in float32; measured on a 48x40 Gouraud torus against
#:           llvmpipe: 11 of 1920 pixels such ties, all 1 level off, unorm8_identical_fraction
#:           0.9943 < 0.999, 1.0 without the ties. A tie is one level off by definition
#:           (unorm8_max_level_diff <= 1 bounds the same-face ones).
def _cross_backend(values: dict) -> dict:
    values = dict(values)
    if "unorm8_identical_fraction_min" in values:
        values["unorm8_identical_fraction_excluding_ties_min"] = values.pop("unorm8_identical_fraction_min")
    return values


TOLERANCE_PROFILES = {
    "exact": {
        "coverage_mismatches": 0,
        "triangle_id_mismatches": 0,
        "depth_max_abs": 0.0,
        "color_max_abs": 0.0,
        "bary_max_abs": 0.0,
        "unorm8_identical_fraction_min": 1.0,
    },
    **{name: _cross_backend(values) for name, values in TOLERANCES.items()},
}
DEFAULT_TOLERANCE = "exact"


def image_framebuffer(color: np.ndarray) -> Framebuffer:
    """Colour alone as a Framebuffer that compare_framebuffers reads as 'every pixel covered by
    face 0': its colour metrics then cover every pixel and its coverage metrics are zero. ``color``:
    an (H, W, 4) array of real numbers, else ParameterError."""
    shape = np.shape(color) if isinstance(color, np.ndarray) else None
    if shape is None or len(shape) != 3 or shape[2] != 4 or color.dtype.kind not in "iuf":
        raise ParameterError("color", "an (H, W, 4) array of real numbers (RGBA)",
                             shape if shape is not None else type(color).__name__)
    height, width = color.shape[:2]
    return Framebuffer(color=color, depth=np.zeros((height, width), np.float32),
                       triangle_id=np.zeros((height, width), np.int64), bary=np.zeros((height, width, 3), np.float32))


# --------------------------------------------------------------------------- tolerance specs (--tolerance)


_METRIC_KEYS: tuple | None = None
_COUNT_KEYS: tuple | None = None


def metric_keys() -> tuple[str, ...]:
    """The scalar metrics of compare_framebuffers, by name (what a tolerance may bound)."""
    global _METRIC_KEYS, _COUNT_KEYS
    if _METRIC_KEYS is None:
        probe = image_framebuffer(np.zeros((3, 3, 4), np.float32))
        probe = dataclasses.replace(probe, depth_code=np.zeros((3, 3), np.uint32))  # unorm buffers' metrics too
        metrics = compare_framebuffers(probe, probe)
        _COUNT_KEYS = tuple(sorted(k for k, v in metrics.items() if isinstance(v, int) and not isinstance(v, bool)))
        _METRIC_KEYS = tuple(sorted(k for k, v in metrics.items()
                                    if v is None or (isinstance(v, (int, float)) and not isinstance(v, bool))))
    return _METRIC_KEYS


def count_metrics() -> tuple[str, ...]:
    """The metrics of compare_framebuffers that are whole numbers (counts of pixels, ulps, 8-bit
    levels, depth codes): a bound on one is a whole number too."""
    metric_keys()
    return _COUNT_KEYS


#: Metrics that are shares of pixels, in [0, 1]: a bound on one is a fraction too.
FRACTION_METRICS = ("coverage_mismatch_fraction", "unorm8_identical_fraction",
                    "unorm8_identical_fraction_excluding_ties")


def bound_rule(metric: str) -> tuple[float, float, str]:
    """(lowest, highest, words) a bound on ``metric`` may take: the one rule of every tolerance,
    whether a --tolerance spec, a dict given to the API, or golden diff's --max-abs,
    --max-differing-fraction and --ssim-min. Shares of pixels (:data:`FRACTION_METRICS`) in
    [0, 1]; SSIM in [-1, 1]; PSNR any finite number of dB; a count (of pixels, ulps, 8-bit
    levels, depth codes: :func:`count_metrics`) a whole number >= 0; every other metric (colour,
    depth and barycentric differences) a finite number >= 0."""
    if metric in FRACTION_METRICS:
        return 0.0, 1.0, "a fraction in [0, 1]"
    if metric == "ssim":
        return -1.0, 1.0, "an SSIM in [-1, 1]"
    if metric == "psnr":
        return -math.inf, math.inf, "a finite number of dB"
    if metric in count_metrics():
        return 0.0, math.inf, "a whole number >= 0 (the metric is a count)"
    return 0.0, math.inf, "a finite number >= 0"


def checked_bound(name: str, metric: str, value, text: str | None = None):
    """``value`` if it is a bound ``metric`` may take (:func:`bound_rule`; never NaN or infinite;
    a whole number for a count), else ParameterError naming ``name`` (as the user gave it:
    ``--ssim-min``, ``tolerance ssim_min``, ``max_differing_fraction``) and what was expected.
    ``text``: the value as typed."""
    low, high, words = bound_rule(metric)
    number = checked_number(name, value, words, low, high, shown=text)
    if metric in count_metrics() and not number.is_integer():  # 1.5 pixels: no count is
        raise ParameterError(name, words, value if text is None else text)
    return value


def checked_tolerances(tolerances: dict) -> dict:
    """``tolerances`` ({KEY: ceiling, KEY_min: floor}) if every key is a metric of
    :func:`compare_framebuffers` (or METRIC_min) and every bound holds :func:`bound_rule`;
    ParameterError naming ``tolerance KEY`` otherwise."""
    if not isinstance(tolerances, dict):
        raise ParameterError("tolerances", "a dict {metric: bound} (or specs, see parse_tolerances)",
                             type(tolerances).__name__)
    known = metric_keys()
    for key, limit in tolerances.items():
        metric = key[: -len("_min")] if isinstance(key, str) and key.endswith("_min") else key
        if metric not in known:
            close = closest_name(key, list(known) + [k + "_min" for k in known])
            hint = f"; did you mean '{close}'?" if close else f"; metrics: {', '.join(known)}"
            raise ParameterError("tolerances", f"keys that are metrics or METRIC_min{hint}", key)
        checked_bound(f"tolerance {key}", metric, limit)
    return tolerances


def tolerance_items(specs) -> list[str]:
    """The items of tolerance specs (strings, each a comma-separated list): ``["exact,ssim_min=0.99"]``
    -> ``["exact", "ssim_min=0.99"]``, stripped, empty ones left out (how :func:`parse_tolerances`
    reads them)."""
    return [item.strip() for spec in (specs or []) for item in str(spec).split(",") if item.strip()]


def named_bounds(specs) -> list[str]:
    """The keys the specs set by name (``KEY=VALUE`` items, not ``KEY=none``), in order: what a
    caller asked for explicitly, beyond the profiles (:func:`tolerance_items`)."""
    named = [[part.strip() for part in item.partition("=")[::2]] for item in tolerance_items(specs) if "=" in item]
    return [key for key, text in named if text.lower() != "none"]


def parse_tolerances(specs, base: dict | None = None) -> dict:
    """Tolerances from specs such as ``["exact"]``, ``["full", "color_max_abs=1e-3"]`` or
    ``["exact,ssim_min=0.99"]``: profile names (:data:`TOLERANCE_PROFILES`) are merged in order,
    ``KEY=VALUE`` sets one bound (KEY a metric of compare_framebuffers, or KEY_min for a floor;
    ``KEY=none`` drops it).

    base: the bounds the specs modify (e.g. softraster.compare.tolerances_for(shading, mode));
    None: the specs start from nothing when the first is a profile name, else from the default
    profile. No spec: ``base``, or the default profile."""
    if isinstance(specs, str):
        specs = [specs]
    if specs is not None and not (isinstance(specs, (list, tuple)) and all(isinstance(spec, str) for spec in specs)):
        raise ParameterError("tolerance", f"specs: a string or a list of strings (a profile, {', '.join(TOLERANCE_PROFILES)}, "
                             "or KEY=VALUE)", specs if isinstance(specs, (list, tuple)) else type(specs).__name__)
    if specs and any(not str(spec).strip() for spec in specs):
        raise ParameterError("tolerance", f"a profile ({', '.join(TOLERANCE_PROFILES)}) or KEY=VALUE", "")
    items = tolerance_items(specs)
    if specs and not items:  # only commas: nothing was said
        raise ParameterError("tolerance", f"a profile ({', '.join(TOLERANCE_PROFILES)}) or KEY=VALUE", ",".join(map(str, specs)))
    if base is not None and not isinstance(base, dict):
        raise ParameterError("base", "a dict of tolerances {metric: bound} or None", type(base).__name__)
    if base is not None:
        tolerances = dict(base)
    else:
        tolerances = {} if items and "=" not in items[0] else dict(TOLERANCE_PROFILES[DEFAULT_TOLERANCE])
    if not items:
        return tolerances
    known = metric_keys()
    given = {}  # key -> the KEY=VALUE item that set it: a metric bounded twice is a mistake, not the last
    for item in items:
        if "=" not in item:
            if item not in TOLERANCE_PROFILES:
                raise ParameterError("tolerance", f"a profile ({', '.join(TOLERANCE_PROFILES)}) or KEY=VALUE", item)
            tolerances.update(TOLERANCE_PROFILES[item])
            continue
        key, _, text = (part.strip() for part in item.partition("="))
        metric = key[: -len("_min")] if key.endswith("_min") else key
        if metric not in known:
            close = closest_name(key, list(known) + [k + "_min" for k in known])
            hint = f"; did you mean '{close}'?" if close else f"; metrics: {', '.join(known)}"
            raise ParameterError("tolerance", f"KEY=VALUE with KEY a metric or METRIC_min{hint}", item)
        if key in given:
            raise ParameterError("tolerance", f"each metric bounded once ({key} is given as {given[key]} and as {item})",
                                 ",".join(map(str, specs)))
        given[key] = item
        if text.lower() == "none":
            tolerances.pop(key, None)
            continue
        words = bound_rule(metric)[2]
        if not text.isascii():  # float() takes other scripts' digits ('١' is 1); a size does not
            raise ParameterError(f"tolerance {key}", f"a number in ASCII digits ({words}, or none)", text)
        try:
            value = float(text)
        except ValueError:
            raise ParameterError(f"tolerance {key}", f"a number ({words}, or none)", text) from None
        checked_bound(f"tolerance {key}", metric, value, text)
        whole = metric in count_metrics() or ("." not in text and "e" not in text.lower())
        tolerances[key] = int(value) if value.is_integer() and whole else value
    return tolerances


def resolve_tolerances(shading: str, mode: str, overrides=None, base: dict | None = None) -> dict:
    """The tolerances of a numpy-vs-GL comparison: :func:`tolerances_for` (shading, mode), then
    ``overrides``, validated.

    overrides: None; a dict {key: limit or None} (None drops the bound); or specs as the command
    line takes them (a string or a list of strings): ``"color_max_abs=1e-3"``, ``"ssim_min=0.99"``,
    ``"depth_max_abs=none"``, or a profile name of :data:`TOLERANCE_PROFILES` (``exact``,
    ``shared``, ``full``), whose bounds are added. A key is a scalar metric of
    :func:`compare_framebuffers` (a ceiling) or METRIC_min (a floor); unknown keys raise
    ParameterError naming the closest one. base: the tolerances the overrides apply to (default
    :func:`tolerances_for` (shading, mode)).
    """
    if shading not in shading_names():
        raise ParameterError("shading", f"one of {', '.join(shading_names())}", shading)
    if base is None:
        base = tolerances_for(shading, mode)
    elif not isinstance(base, dict):
        raise ParameterError("base", "a dict of tolerances {metric: bound} or None", type(base).__name__)
    if overrides is None:
        return base
    if isinstance(overrides, dict):
        specs = [f"{key}={'none' if limit is None else repr(limit)}" for key, limit in overrides.items()]
    else:
        specs = overrides  # a spec or a list of specs: parse_tolerances checks them
    return parse_tolerances(specs, base=base)


@dataclass(frozen=True)
class SceneComparison:
    """One numpy-vs-GL comparison: the numpy render ``reference``, the GL render ``candidate``
    (its ``info`` has the renderer strings), the ``metrics`` of :func:`compare_framebuffers`, the
    ``tolerances`` checked and the ``failures`` (readable lines, [] when all hold).

    name: the scene's name (a figure panel: ``<figure>#<k>``); label: the figure panel's caption
    (None for a plain scene); path: the scene file (None for scenes made in code).
    """

    name: str
    label: str | None
    path: str | None
    shading: str
    mode: str
    tolerances: dict
    metrics: dict
    failures: list
    reference: Framebuffer
    candidate: Framebuffer

    @property
    def passed(self) -> bool:
        return not self.failures

    @property
    def size(self) -> tuple[int, int]:
        return self.reference.size

    @property
    def renderer(self) -> str:
        return str(self.candidate.info.get("renderer", "?"))

    @property
    def precision(self) -> str:
        """The numpy render's precision (``RenderSettings.precision``; GL computes in float32)."""
        return str(self.reference.info.get("precision", "float32"))

    @property
    def gl_version(self) -> str:
        return str(self.candidate.info.get("gl_version", "?"))

    @property
    def title(self) -> str:
        """The scene's name, with the panel's label for a figure panel."""
        return f"{self.name} ({self.label})" if self.label else self.name

    def difference(self) -> np.ndarray:
        """(H, W) float64: the largest |colour difference| over RGBA per pixel (inf for NaN):
        :func:`difference_image` of the two colours."""
        return difference_image(self.reference.color, self.candidate.color)

    def heat_map(self, scale: float | None = None) -> tuple[np.ndarray, float]:
        """((H, W, 3) uint8, scale): :func:`heat_map` of :meth:`difference`, coverage mismatches
        magenta."""
        return heat_map(self.difference(), scale, self.reference.coverage != self.candidate.coverage)

    def side_by_side(self, scale: float | None = None, heat: np.ndarray | None = None) -> np.ndarray:
        """(H', W', 3) uint8: numpy | GL | difference heat map, labelled, with the scene's name and
        the renderer above and the verdict below (softraster.figures.contact_sheet). ``heat``:
        see :meth:`side_by_side_sheet`."""
        return self.side_by_side_sheet(scale, heat).image

    def side_by_side_sheet(self, scale: float | None = None, heat: np.ndarray | None = None):
        """The :class:`softraster.figures.Sheet` of :meth:`side_by_side` (image and panel boxes).

        heat: the heat map image of :meth:`heat_map` when the caller has it already (it is then
        used as it is, and ``scale`` must be the scale it was drawn at); None draws it here."""
        if heat is None:
            heat, used = self.heat_map(scale)
        elif scale is None:
            raise ParameterError("scale", "the scale the given heat map was drawn at (heat_map's second value)", scale)
        else:
            used = float(scale)
        width, height = self.size
        labels = ["numpy (softraster)", f"GL ({self.mode})", f"|difference|, white = {used:.3g}"]
        verdict = "PASS" if self.passed else "FAIL: " + "; ".join(self.failures)
        caption = (f"{verdict}. Coverage mismatches (magenta) {self.metrics['coverage_mismatches']}, colour max "
                   f"|diff| {measured(self.metrics, 'color_max_abs')}, 8-bit identical "
                   f"{self.metrics['unorm8_identical_fraction']:.4%}.")
        title = f"{self.title}: {self.shading}, {width}x{height}, {self.renderer}"
        return contact_sheet([panel_image(self.reference.color), panel_image(self.candidate.color), heat],
                             labels, title=title, caption=caption, columns=3)

    def report(self) -> str:
        """A readable multi-line report (what ``softraster compare`` prints)."""
        m = self.metrics
        missing = not_measured(m)
        width, height = self.size
        p = m["color_percentiles"]

        def pixels(key):
            shown = m[key][:PIXELS_IN_REPORT].tolist()
            more = len(m[key]) - len(shown)
            return (" at (row, col) " + ", ".join(f"({r}, {c})" for r, c in shown) + (f", ... {more} more" if more else "")
                    ) if shown else ""

        lines = [
            f"{self.title}: {self.shading}, {width}x{height}, mode {self.mode}: {'PASS' if self.passed else 'FAIL'}",
            f"  GL          {self.renderer}; OpenGL {self.gl_version}; numpy's shading in {self.precision}",
            f"  coverage    {m['coverage_mismatches']} mismatches of {m['covered_union']} covered pixels "
            f"({m['coverage_mismatch_fraction']:.3g}; numpy only {m['only_reference']}, GL only {m['only_candidate']})"
            + pixels("coverage_mismatch_pixels"),
            f"  triangles   {m['same_triangle']} of {m['covered_both']} pixels covered by both show the same face; "
            f"{m['triangle_id_mismatches']} differ ({m['triangle_id_mismatches_tied']} exact depth ties, "
            f"{m['triangle_id_mismatches_not_tied']} not tied)" + pixels("triangle_id_mismatch_pixels"),
            (f"  depth       max |diff| {number(m['depth_max_abs'])} = {m['depth_max_ulps']} float32 ulp "
             f"(same-face pixels; {measured(m, 'depth_max_abs_covered_both')} over all pixels covered by both)")
            if "depth_max_abs" not in missing else
            f"  depth       n/a: {missing['depth_max_abs']} (over all pixels covered by both: "
            f"{measured(m, 'depth_max_abs_covered_both')})",
            (f"  colour      max |diff| {number(m['color_max_abs'])}; percentiles p50 {number(p[50.0])}, "
             f"p99 {number(p[99.0])}, p99.9 {number(p[99.9])} (same-face pixels, max over RGBA); "
             f"barycentrics {number(m['bary_max_abs'])}")
            if "color_max_abs" not in missing else
            f"  colour      n/a: {missing['color_max_abs']} (colour and barycentrics are measured on those pixels)",
            f"  8-bit       {m['unorm8_identical_fraction']:.4%} of pixels identical "
            f"({m['unorm8_half_level_ties']} half-level ties; {m['unorm8_identical_fraction_excluding_ties']:.4%} "
            f"without them); max {measured(m, 'unorm8_max_level_diff')} level(s) on same-face pixels, "
            f"{m['unorm8_max_level_diff_all']} on all",
            f"  image       PSNR {number(m['psnr'], 4)} dB, SSIM {number(m['ssim'], 6)} (RGB clamped to [0, 1], data_range 1)",
            "  tolerances  " + ", ".join(f"{key[:-4]} >= {limit}" if key.endswith("_min") else f"{key} <= {limit}"
                                         for key, limit in self.tolerances.items()),
        ]
        lines += [f"  EXCEEDED    {failure}" for failure in self.failures]
        return "\n".join(lines)

    def to_json(self) -> dict:
        """JSON-ready dict: the scene, the GL strings, verdict, tolerances and every metric
        (pixel lists cut to :data:`MAX_PIXELS_IN_JSON`; their counts are complete)."""
        width, height = self.size
        return json_ready({
            "name": self.name,
            "label": self.label,
            "scene_file": self.path,
            "shading": self.shading,
            "precision": self.precision,
            "mode": self.mode,
            "size": [width, height],
            "renderer": self.renderer,
            "gl_version": self.gl_version,
            "gl_vendor": str(self.candidate.info.get("gl_vendor", "?")),
            "passed": self.passed,
            "failures": list(self.failures),
            "tolerances": self.tolerances,
            "metrics": reported_metrics(self.metrics),
        }, MAX_PIXELS_IN_JSON)

    def write_images(self, folder, scale: float | None = None, stem: str | None = None, *,
                     outputs: OutputSet | None = None) -> dict[str, str]:
        """Write ``<stem>.<mode>.diff.png`` (the heat map, W x H) and ``<stem>.<mode>.side_by_side.png``
        into ``folder`` (both or neither; into ``outputs``, the caller's
        :class:`~softraster.image_io.OutputSet`, when given; ``stem`` defaults to the name as a
        file name); returns {"diff": path, "side_by_side": path}."""
        paths = image_paths(folder, stem or slug(self.name), self.mode)
        heat, used = self.heat_map(scale)
        with joined(outputs) as out:
            if outputs is None:
                out.add_all(paths.values())
            out.write(paths["diff"], png_bytes(heat))
            out.write(paths["side_by_side"], png_bytes(self.side_by_side(used, heat)))
        return paths


def image_paths(folder, stem: str, mode: str) -> dict[str, str]:
    """The files :meth:`SceneComparison.write_images` writes for ``stem`` and ``mode``:
    {"diff": folder/<stem>.<mode>.diff.png, "side_by_side": folder/<stem>.<mode>.side_by_side.png}."""
    folder = checked_path(folder, "folder", OutputError)
    for name, value in (("stem", stem), ("mode", mode)):
        if not isinstance(value, str) or not value:
            raise ParameterError(name, "a non-empty name (str)", value)
    base = os.path.join(folder, f"{stem}.{mode}")
    return {"diff": f"{base}.diff.png", "side_by_side": f"{base}.side_by_side.png"}


def check_comparison(name, shading: str, mode: str, reference: Framebuffer, candidate: Framebuffer,
                     tolerances=None, label: str | None = None, path: str | None = None, *,
                     resolved: dict | None = None) -> SceneComparison:
    """Measure ``candidate`` (GL) against ``reference`` (numpy) and check the tolerances
    (:func:`resolve_tolerances` of ``shading``, ``mode`` and ``tolerances``).

    resolved: tolerances already resolved (what :func:`resolve_tolerances` returned), checked as
    they are instead of resolving ``tolerances`` again (pass one or the other)."""
    if resolved is None:
        resolved = resolve_tolerances(shading, mode, tolerances)
    elif tolerances is not None:
        raise ParameterError("tolerances", "None when resolved tolerances are given", tolerances)
    metrics = compare_framebuffers(reference, candidate)
    return SceneComparison(name=name, label=label, path=path, shading=shading, mode=mode, tolerances=resolved,
                           metrics=metrics, failures=tolerance_failures(metrics, tolerances=resolved),
                           reference=reference, candidate=candidate)


def compare_scene(scene, mode: str = DEFAULT_MODE, tolerances=None, label: str | None = None, *,
                  resolved: dict | None = None) -> SceneComparison:
    """Render a :class:`softraster.scene.Scene` with numpy and with GL (input ``mode``) and
    compare (:func:`compare_render` of the scene's parameters). Raises GLUnavailableError without
    OpenGL. resolved: see :func:`check_comparison`."""
    checked_scene(scene)
    if resolved is None and tolerances is None:  # the scene's own acceptance (depth format, z-fighting)
        resolved = scene_tolerances(scene, scene.shading, mode)
    if scene.objects is not None:  # several objects: each with its own model, cull and material
        return compare_render(list(scene.objects), scene.camera, scene.size, scene.shading, None, "none",
                              scene.background, list(scene.lights), None, mode=mode, tolerances=tolerances,
                              name=scene.name, label=label, path=scene.path, resolved=resolved,
                              depth_format=scene.depth_format, depth_mode=scene.depth_mode,
                              precision=scene.precision)
    return compare_render(scene.mesh, scene.camera, scene.size, scene.shading, scene.model, scene.cull,
                          scene.background, list(scene.lights), scene.material, mode=mode, tolerances=tolerances,
                          name=scene.name, label=label, path=scene.path, resolved=resolved,
                          depth_format=scene.depth_format, depth_mode=scene.depth_mode, precision=scene.precision)


def compare_render(mesh, camera, size=(512, 512), shading: str = "depth", model=None, cull: str = "none",
                   background=(0.0, 0.0, 0.0, 1.0), light=None, material=None, *, mode: str = DEFAULT_MODE,
                   tolerances=None, name: str | None = None, label: str | None = None, path: str | None = None,
                   resolved: dict | None = None, depth_format: str = "float32",
                   depth_mode: str = "standard", precision: str = "float32") -> SceneComparison:
    """Render with GL (input ``mode``) and with numpy, the arguments of :func:`softraster.render`,
    and compare (:func:`check_comparison`). The tolerances are resolved (and bad ones fail)
    before anything is rendered, unless ``resolved`` gives them already resolved. Raises
    GLUnavailableError without OpenGL. depth_format / depth_mode: the depth buffer of both
    renders; a unorm format adds :func:`depth_format_tolerances` (before ``tolerances``). precision:
    the numpy render's (GL computes in float32); both hold the same tolerances."""
    check_mode(mode)
    if resolved is None:
        base = depth_format_tolerances(depth_format, mode)
        resolved = resolve_tolerances(shading, mode, tolerances)
        if base:  # the format's bounds, unless the caller's tolerances set the same keys
            given = resolve_tolerances(shading, mode, None)
            resolved = {**resolved, **{k: v for k, v in base.items() if resolved.get(k) == given.get(k)}}
    elif tolerances is not None:
        raise ParameterError("tolerances", "None when resolved tolerances are given", tolerances)
    arguments = dict(model=model, cull=cull, background=background, light=light, material=material)
    if (depth_format, depth_mode) != ("float32", "standard"):
        arguments.update(depth_format=depth_format, depth_mode=depth_mode)
    candidate = render_gl(mesh, camera, size, shading, mode=mode, **arguments)
    reference = render(mesh, camera, size, shading, precision=precision, **arguments)
    return check_comparison(name or getattr(mesh, "name", "mesh"), shading, mode, reference, candidate, label=label,
                            path=path, resolved=resolved)


def scene_file_scenes(path) -> list[tuple[str | None, object]]:
    """(label, Scene) of a scene file: [(None, scene)] for a plain scene, one (panel label, Scene)
    per panel for a figure file (a ``[figure]`` table; the panels' scenes are named
    ``<figure>#<k>``, see softraster.figures.load_figure). SceneError for a bad file."""
    path = checked_path(path, "scene file", SceneError)
    data = load_scene_data(path)  # parsed once, then a figure or a plain scene (as load_scene builds it)
    if is_figure_data(data):
        return [(panel.label, panel.scene) for panel in figure_from_data(data, path).panels]
    stem = os.path.splitext(os.path.basename(path))[0]
    return [(None, scene_from_dict(data, path=path, folder=os.path.dirname(os.path.abspath(path)), name=stem))]
