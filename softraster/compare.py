"""Pixel-by-pixel comparison of two Framebuffers (numpy vs GL), with the tolerances of issue 4.

:func:`compare_framebuffers` measures; :func:`tolerance_failures` checks the measurements
against :data:`TOLERANCES` of the input mode. "Same-triangle pixels" are the pixels where both
renders drew the same face: colour, barycentrics and depth are compared there, because the
numpy renderer shades *deferred* from its visibility result and a pixel that shows different
faces in the two renders has no common value to compare.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import ParameterError
from .framebuffer import Framebuffer
from .image_io import to_unorm8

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
    def ordered(x):
        bits = np.asarray(x, dtype=np.float32).view(np.int32).astype(np.int64)
        return np.where(bits < 0, -(bits & 0x7FFFFFFF), bits)

    return np.abs(ordered(a) - ordered(b))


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


def difference_map(reference: Framebuffer, candidate: Framebuffer) -> np.ndarray:
    """(H, W) float32: the largest |colour difference| over RGBA at each pixel (for heat maps)."""
    return np.abs(reference.color.astype(np.float32) - candidate.color.astype(np.float32)).max(axis=-1)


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
      unorm8_half_level_ties (same-triangle pixels that differ in 8 bits only in channels whose
      reference value is a rounding tie, :data:`HALF_LEVEL_TIE`) and
      unorm8_identical_fraction_excluding_ties (identical / (pixels - ties));
    * psnr, ssim (scikit-image on the clamped RGB, data_range 1; None without scikit-image).
    """
    if reference.depth.shape != candidate.depth.shape:
        raise ParameterError("candidate", f"a framebuffer of size {reference.size}", candidate.size)
    ref_cover, cand_cover = reference.coverage, candidate.coverage
    mismatch = ref_cover != cand_cover
    both = ref_cover & cand_cover
    same = both & (reference.triangle_id == candidate.triangle_id)
    id_mismatch = both & ~same
    tied = id_mismatch & (reference.depth == candidate.depth)

    def max_or_zero(values):
        return float(values.max()) if values.size else 0.0

    depth_diff = np.abs(reference.depth.astype(np.float64) - candidate.depth.astype(np.float64))
    color_diff = np.abs(reference.color.astype(np.float64) - candidate.color.astype(np.float64)).max(axis=-1)
    bary_diff = np.abs(reference.bary.astype(np.float64) - candidate.bary.astype(np.float64)).max(axis=-1)
    ref8, cand8 = to_unorm8(reference.color), to_unorm8(candidate.color)
    channel_diff = ref8 != cand8  # (H, W, 4)
    level_diff = np.abs(ref8.astype(np.int16) - cand8.astype(np.int16)).max(axis=-1)
    levels = np.nan_to_num(reference.color.astype(np.float64)) * 255.0
    at_half_level = np.abs(levels - np.floor(levels) - 0.5) <= HALF_LEVEL_TIE
    ties = same & np.any(channel_diff, axis=-1) & np.all(~channel_diff | at_half_level, axis=-1)
    identical = int(np.count_nonzero(~np.any(channel_diff, axis=-1)))
    same_color = color_diff[same]
    percentiles = (
        {p: float(v) for p, v in zip(PERCENTILES, np.percentile(same_color, PERCENTILES))}
        if same_color.size
        else {p: 0.0 for p in PERCENTILES}
    )
    ref_rgb = np.clip(np.nan_to_num(reference.color[..., :3].astype(np.float64)), 0.0, 1.0)
    cand_rgb = np.clip(np.nan_to_num(candidate.color[..., :3].astype(np.float64)), 0.0, 1.0)
    union = int(np.count_nonzero(ref_cover | cand_cover))
    mismatches = int(np.count_nonzero(mismatch))
    return {
        "pixels": int(mismatch.size),
        "covered_reference": int(np.count_nonzero(ref_cover)),
        "covered_candidate": int(np.count_nonzero(cand_cover)),
        "covered_union": union,
        "coverage_mismatches": mismatches,
        "only_reference": int(np.count_nonzero(ref_cover & ~cand_cover)),
        "only_candidate": int(np.count_nonzero(cand_cover & ~ref_cover)),
        "coverage_mismatch_fraction": mismatches / union if union else 0.0,
        "coverage_mismatch_pixels": np.argwhere(mismatch),
        "covered_both": int(np.count_nonzero(both)),
        "same_triangle": int(np.count_nonzero(same)),
        "triangle_id_mismatches": int(np.count_nonzero(id_mismatch)),
        "triangle_id_mismatches_tied": int(np.count_nonzero(tied)),
        "triangle_id_mismatches_not_tied": int(np.count_nonzero(id_mismatch & ~tied)),
        "triangle_id_mismatch_pixels": np.argwhere(id_mismatch),
        "depth_max_abs": max_or_zero(depth_diff[same]),
        "depth_max_ulps": int(float32_ulps(reference.depth[same], candidate.depth[same]).max()) if same.any() else 0,
        "depth_max_abs_covered_both": max_or_zero(depth_diff[both]),
        "color_max_abs": max_or_zero(same_color),
        "color_percentiles": percentiles,
        "bary_max_abs": max_or_zero(bary_diff[same]),
        "unorm8_identical_fraction": identical / mismatch.size,
        "unorm8_half_level_ties": int(np.count_nonzero(ties)),
        "unorm8_identical_fraction_excluding_ties": identical / max(1, mismatch.size - int(np.count_nonzero(ties))),
        "unorm8_max_level_diff": int(level_diff[same].max()) if same.any() else 0,
        "unorm8_max_level_diff_all": int(level_diff.max()),
        "psnr": _psnr(ref_rgb, cand_rgb),
        "ssim": _ssim(ref_rgb, cand_rgb),
    }


def tolerance_failures(metrics: dict, mode: str, tolerances: dict | None = None) -> list[str]:
    """The tolerances of ``mode`` ("shared" or "full", or a ``tolerances`` dict of the same keys)
    that ``metrics`` (from :func:`compare_framebuffers`) exceed, as readable lines; [] when all hold."""
    if tolerances is None:
        if mode not in TOLERANCES:
            raise ParameterError("mode", f"one of {', '.join(TOLERANCES)}", mode)
        tolerances = TOLERANCES[mode]
    failures = []
    for key, limit in tolerances.items():
        if key.endswith("_min"):
            value = metrics[key[: -len("_min")]]
            if not value >= limit:
                failures.append(f"{key[: -len('_min')]} = {value} < {limit}")
        else:
            value = metrics[key]
            if not value <= limit:
                failures.append(f"{key} = {value} > {limit}")
    return failures


def summary(metrics: dict) -> str:
    """One line of the main metrics, for test messages and logs."""
    return (
        f"coverage mismatches {metrics['coverage_mismatches']}/{metrics['covered_union']} "
        f"(ref only {metrics['only_reference']}, cand only {metrics['only_candidate']}), "
        f"id mismatches {metrics['triangle_id_mismatches']} (tied {metrics['triangle_id_mismatches_tied']}), "
        f"depth {metrics['depth_max_abs']:.3g} ({metrics['depth_max_ulps']} ulp), "
        f"colour {metrics['color_max_abs']:.3g} (p99 {metrics['color_percentiles'][99.0]:.3g}), "
        f"bary {metrics['bary_max_abs']:.3g}, 8-bit identical {metrics['unorm8_identical_fraction']:.5f} "
        f"({metrics['unorm8_half_level_ties']} half-level ties) "
        f"max level {metrics['unorm8_max_level_diff']} (all {metrics['unorm8_max_level_diff_all']})"
    )
