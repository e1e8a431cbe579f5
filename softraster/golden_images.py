"""Comparing any two images: golden PNGs, .npz arrays, Framebuffers or (H, W, 4) arrays.

:func:`as_comparable` loads any of them as a :class:`Comparable`; :func:`compare` measures two
with :func:`softraster.compare.compare_framebuffers` (colour alone counts as every pixel covered);
:func:`image_failures` is the pass/fail of :func:`softraster.testing.assert_matches_golden`
(the fraction of pixels over a threshold, optionally an SSIM floor); :func:`save_heat_map`
draws the difference. What ``softraster golden compare A B`` and the pytest helper use.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from .compare import (IMAGE_UNMEASURED, NO_ARRAYS, checked_bound, checked_scale, compare_framebuffers, difference_image,
                      heat_map, image_framebuffer)
from .errors import ComparisonError, GoldenError, OutputError, ParameterError, checked_path
from .framebuffer import Framebuffer
from .golden_store import ARRAY_NAMES, framebuffer_from_arrays, load_arrays
from .image_io import read_png, save_png, to_unorm8


@dataclass(frozen=True)
class Comparable:
    """Something to compare: a full Framebuffer (``kind`` "arrays") or colour only ("image").

    color: (H, W, 4) float32 for images (alpha 1 where the source had none);
    eight_bit: the colour is 8-bit (a PNG or a uint8 array); channels: 3 or 4 in the source.
    """

    kind: str
    source: str
    framebuffer: Framebuffer | None = None
    color: np.ndarray | None = None
    eight_bit: bool = False
    channels: int = 4

    @property
    def rgba(self) -> np.ndarray:
        return self.framebuffer.color if self.framebuffer is not None else self.color

    @property
    def size(self) -> tuple[int, int]:
        height, width = self.rgba.shape[:2]
        return width, height


def _color_comparable(color, source: str) -> Comparable:
    array = np.asarray(color)
    if array.ndim == 2:
        array = array[..., None].repeat(3, axis=2)
    if array.ndim != 3 or array.shape[2] not in (3, 4) or array.shape[0] < 1 or array.shape[1] < 1:
        raise ParameterError(source, "an (H, W, 4), (H, W, 3) or (H, W) image", array.shape)
    channels = array.shape[2]
    eight_bit = array.dtype == np.uint8
    if eight_bit:
        rgba = array.astype(np.float32) / np.float32(255.0)
    elif np.issubdtype(array.dtype, np.floating):
        with np.errstate(over="ignore"):  # beyond float32: refused below, without numpy's warning
            rgba = array.astype(np.float32)
        beyond = np.isinf(rgba) & np.isfinite(array)
        if beyond.any():
            raise ParameterError(source, "colour values within float32's range (|value| up to about 3.4e38: colours "
                                 "are compared as float32; NaN and inf count as an infinite difference)",
                                 float(array[beyond].flat[0]))
    else:
        raise ParameterError(source, "a float or uint8 image", array.dtype)
    if channels == 3:
        rgba = np.concatenate([rgba, np.ones(rgba.shape[:2] + (1,), np.float32)], axis=2)
    return Comparable(kind="image", source=source, color=rgba, eight_bit=eight_bit, channels=channels)


def as_comparable(item, source: str | None = None) -> Comparable:
    """A Framebuffer, an (H, W, 3|4) float or uint8 array, a PNG path or an .npz path -> Comparable.

    An .npz with the four arrays of a softraster Framebuffer is compared as arrays; an .npz
    with only ``color`` as an image.
    """
    if isinstance(item, Comparable):
        return item
    if isinstance(item, Framebuffer):
        return Comparable(kind="arrays", source=source or "framebuffer", framebuffer=item)
    if isinstance(item, (str, os.PathLike)):
        path = checked_path(item, source or "image", GoldenError)  # '' is no file name
        source = path  # a file is named by its path
        if not os.path.exists(path):
            raise GoldenError(f"{path}: no such file")
        if path.lower().endswith(".npz"):
            arrays = load_arrays(path)
            if all(name in arrays for name in ARRAY_NAMES):
                return Comparable(kind="arrays", source=source, framebuffer=framebuffer_from_arrays(arrays, path))
            if "color" in arrays:
                return _color_comparable(arrays["color"], source)
            raise GoldenError(f"{path}: an .npz without a 'color' array (has {', '.join(sorted(arrays)) or 'nothing'})")
        try:
            return _color_comparable(read_png(path), source)
        except OutputError as error:
            raise GoldenError(str(error)) from None
    if isinstance(item, np.ndarray):
        return _color_comparable(item, source or "array")
    raise ParameterError(source or "image", "a Framebuffer, an (H, W, 4) array, or the path of a PNG or .npz",
                         type(item).__name__)


@dataclass(frozen=True)
class Comparison:
    """What :func:`compare` measured.

    kind: "arrays" (two Framebuffers: every metric of compare_framebuffers means what it says)
    or "image" (colour only: coverage, ids, depth and bary metrics are not measured);
    eight_bit: the colours were compared as 8-bit levels (one side was 8-bit);
    metrics: compare_framebuffers(reference, candidate);
    difference: (H, W) float64, the largest |colour difference| over the channels compared, per
    pixel (levels / 255 for 8-bit comparisons; NaN counts as a difference);
    coverage_mismatch: (H, W) bool (all False for images).
    """

    kind: str
    eight_bit: bool
    reference: str
    candidate: str
    size: tuple
    metrics: dict
    difference: np.ndarray
    coverage_mismatch: np.ndarray

    @property
    def max_abs(self) -> float:
        """Largest per-pixel colour difference over all pixels."""
        values = np.nan_to_num(self.difference, nan=np.inf, posinf=np.inf)  # not the largest float for inf
        return float(values.max()) if values.size else 0.0

    def differing_count(self, max_abs: float = 0.0) -> int:
        """How many pixels have a colour that differs by more than ``max_abs`` (NaN differs);
        ``max_abs`` a colour difference (finite, >= 0), else ParameterError."""
        checked_bound("max_abs", "color_max_abs", max_abs)
        return int(np.count_nonzero(~(self.difference <= max_abs)))

    def differing_fraction(self, max_abs: float = 0.0) -> float:
        """Fraction of the pixels whose colour differs by more than ``max_abs``."""
        return self.differing_count(max_abs) / self.difference.size


def compare(reference, candidate) -> Comparison:
    """Compare ``candidate`` with ``reference`` (each anything :func:`as_comparable` takes).

    Two Framebuffers (or softraster .npz files) are compared as arrays. Otherwise the colours
    are compared, as 8-bit levels when either side is 8-bit (a PNG: the float side goes through
    GL's unorm conversion first), on RGB only when either side has no alpha. Sizes must agree
    (ComparisonError otherwise).
    """
    ref, cand = as_comparable(reference, "reference"), as_comparable(candidate, "candidate")
    if ref.size != cand.size:
        raise ComparisonError(f"{cand.source} is {cand.size[0]}x{cand.size[1]} but {ref.source} is "
                              f"{ref.size[0]}x{ref.size[1]}")
    width, height = ref.size
    if ref.kind == "arrays" and cand.kind == "arrays":
        metrics = compare_framebuffers(ref.framebuffer, cand.framebuffer)
        difference = difference_image(ref.framebuffer.color, cand.framebuffer.color)
        mismatch = ref.framebuffer.coverage != cand.framebuffer.coverage
        return Comparison("arrays", False, ref.source, cand.source, (width, height), metrics, difference, mismatch)
    eight_bit = ref.eight_bit or cand.eight_bit
    colors = []
    for side in (ref, cand):
        color = side.rgba
        if eight_bit:
            color = to_unorm8(color).astype(np.float32) / np.float32(255.0)
        else:
            color = color.astype(np.float32)
        if ref.channels == 3 or cand.channels == 3:
            color = np.concatenate([color[..., :3], np.ones(color.shape[:2] + (1,), np.float32)], axis=2)
        colors.append(color)
    metrics = compare_framebuffers(image_framebuffer(colors[0]), image_framebuffer(colors[1]))
    # colours alone: coverage, faces, depth and barycentrics are not measured (null in JSON)
    metrics["not_measured"] = {**metrics["not_measured"], **{key: NO_ARRAYS for key in IMAGE_UNMEASURED if key in metrics}}
    difference = difference_image(colors[0], colors[1], eight_bit)  # 8-bit: whole levels, exactly
    mismatch = np.zeros((height, width), bool)
    return Comparison("image", eight_bit, ref.source, cand.source, (width, height), metrics, difference, mismatch)


def checked_comparison(comparison) -> Comparison:
    """``comparison`` if it is a :class:`Comparison`, else ParameterError naming ``comparison``."""
    if not isinstance(comparison, Comparison):
        raise ParameterError("comparison", "a Comparison (softraster.golden.compare)", type(comparison).__name__)
    return comparison


def checked_image_bounds(max_abs=0.0, max_differing_fraction=0.0, ssim_min=None,
                         names=("max_abs", "max_differing_fraction", "ssim_min")) -> None:
    """ParameterError, naming the bound as ``names`` spell it (the API's, or golden diff's
    ``--max-abs``, ``--max-differing-fraction``, ``--ssim-min``), unless each holds the one rule of
    every tolerance (:func:`softraster.compare.bound_rule`): max_abs a colour difference (finite,
    >= 0), max_differing_fraction a fraction in [0, 1], ssim_min an SSIM in [-1, 1] (or None)."""
    checked_bound(names[0], "color_max_abs", max_abs)
    checked_bound(names[1], "coverage_mismatch_fraction", max_differing_fraction)
    if ssim_min is not None:
        checked_bound(names[2], "ssim", ssim_min)


def image_failures(comparison: Comparison, max_abs: float = 0.0, max_differing_fraction: float = 0.0,
                   ssim_min: float | None = None) -> list[str]:
    """The image tolerance of :func:`softraster.testing.assert_matches_golden`, as readable lines.

    A pixel *differs* when its colour differs by more than ``max_abs`` in some channel (colours
    in [0, 1]; an 8-bit level is 1/255). The comparison passes when at most
    ``max_differing_fraction`` of the pixels differ and, if ``ssim_min`` is given, the SSIM is
    at least ``ssim_min``. With the defaults (0, 0, None) the images must be identical.
    """
    checked_comparison(comparison)
    checked_image_bounds(max_abs, max_differing_fraction, ssim_min)
    failures = []
    count = comparison.differing_count(max_abs)
    fraction = count / comparison.difference.size
    if fraction > max_differing_fraction:
        failures.append(f"{count} of {comparison.difference.size} pixels ({fraction:.4%}) differ by more than "
                        f"max_abs={max_abs:.6g} (allowed: {max_differing_fraction:.4%}); largest difference "
                        f"{levels_text(comparison.max_abs, comparison.eight_bit)}")
    if ssim_min is not None:
        ssim = comparison.metrics.get("ssim")
        if ssim is None:
            failures.append(f"SSIM not measurable (scikit-image missing or an image under 3 pixels wide); "
                            f"ssim_min={ssim_min} cannot be checked")
        elif not ssim >= ssim_min:
            failures.append(f"SSIM {ssim:.6f} < ssim_min={ssim_min}")
    return failures


def levels_text(value: float, eight_bit: bool) -> str:
    """A colour difference as text: the value and its 8-bit levels ("inf (NaN colour)" for inf)."""
    if math.isnan(value):
        return "nan"
    if math.isinf(value):
        return "inf (NaN colour)"
    if eight_bit:
        return f"{value:.6g} ({int(round(value * 255))} levels)"
    return f"{value:.6g} ({value * 255:.3g} levels)"


def save_heat_map(comparison: Comparison, path, scale: float | None = None) -> float:
    """Write the heat map (:func:`softraster.compare.heat_map`) of ``comparison`` as a PNG,
    atomically; returns the scale used. scale: None (the largest difference) or a finite number > 0."""
    checked_comparison(comparison)
    if scale is not None:
        checked_scale("scale", scale)
    target = os.path.realpath(os.fspath(path)) if isinstance(path, (str, bytes, os.PathLike)) else None
    for side, source in (("reference", comparison.reference), ("candidate", comparison.candidate)):
        if target is not None and os.path.exists(source) and os.path.realpath(source) == target:
            raise OutputError(f"{os.fsdecode(path)}: the heat map would overwrite the {side} it was made from "
                              f"({source}); name another file")
    image, used = heat_map(comparison.difference, scale, comparison.coverage_mismatch)
    save_png(image, path)
    return used
