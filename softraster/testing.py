"""Test helpers for softraster's users (pytest-friendly): compare a render with a golden.

    from softraster.testing import assert_matches_golden

    def test_my_renderer():
        image = my_renderer(...)                      # (H, W, 4) float in [0, 1] or uint8
        assert_matches_golden(image, "tests/goldens/cube.png", max_abs=1 / 255, max_differing_fraction=0.001)

Failures raise :class:`softraster.ComparisonError`, a subclass of AssertionError, so pytest
reports them as failed assertions with the message below.

The numpy renderer against OpenGL, with issue 4's acceptance (see :func:`assert_gl_parity`)::

    from softraster.testing import assert_gl_parity

    def test_my_scene_matches_opengl(gl):            # gl: a fixture that skips without OpenGL
        assert_gl_parity("scenes/my_scene.toml", mode="shared")

:func:`running_in_ci` says whether the environment is a CI run (``CI=true``): softraster's own
tests fail instead of skipping there.
"""

from __future__ import annotations

import contextlib
import os

from .compare import (PIXELS_IN_REPORT, compare_render, compare_scene, measured, not_measured, scene_file_scenes,
                      summary, tolerance_failures)
from .errors import ComparisonError, ParameterError, SoftrasterError
from .golden import as_comparable, compare, image_failures, save_heat_map, ssim_text
from .image_io import atomic_write, npz_bytes, png_bytes
from .mesh import Mesh
from .scene import Scene

__all__ = ["assert_gl_parity", "assert_matches_golden", "failure_paths", "remove_failure_files", "running_in_ci"]

#: Values of the CI environment variable that mean "this is a CI run" (case-insensitive).
CI_VALUES = ("1", "true", "yes")


def running_in_ci() -> bool:
    """Whether the environment says this is a CI run: CI=true (or 1, yes), as GitHub Actions,
    GitLab CI and most others set it. CI=false, CI=0 or an empty CI are not CI."""
    return os.environ.get("CI", "").strip().lower() in CI_VALUES


def failure_paths(golden_path) -> dict[str, str]:
    """Where :func:`assert_matches_golden` saves a failure: beside the golden ``name.ext``,
    ``name.actual.png`` (the actual colour, 8-bit), ``name.diff.png`` (the heat map) and, for an
    .npz golden compared with a Framebuffer, ``name.actual.npz`` (the actual arrays)."""
    golden_path = os.fspath(golden_path)
    stem = os.path.splitext(golden_path)[0]
    return {"actual": f"{stem}.actual.png", "diff": f"{stem}.diff.png", "arrays": f"{stem}.actual.npz"}


def assert_matches_golden(actual, golden_path, *, max_abs: float = 0.0, max_differing_fraction: float = 0.0,
                          ssim_min: float | None = None, tolerances: dict | None = None,
                          save_on_failure: bool = True) -> dict:
    """Assert that ``actual`` matches the golden at ``golden_path``; returns the metrics.

    actual: a :class:`softraster.Framebuffer`, or an (H, W, 4) / (H, W, 3) image, float (0..1,
    as rendered; values outside are clamped only in 8-bit comparisons) or uint8.
    golden_path: a PNG (8-bit) or an .npz (softraster's arrays, e.g. from ``softraster golden
    generate``; :func:`softraster.golden.golden_file` finds a scene's file in a golden folder).

    Tolerance semantics (colours in [0, 1]; one 8-bit level is 1/255):

    * the colours are compared channel by channel; in 8-bit levels when either side is 8-bit
      (a PNG golden or a uint8 ``actual``: a float side goes through GL's unorm conversion,
      round(clamp(c, 0, 1) * 255), first), in float otherwise; on RGB only when either side
      has no alpha channel;
    * a pixel *differs* when some channel differs by more than ``max_abs`` (NaN always differs);
    * the assertion holds when at most ``max_differing_fraction`` of the pixels differ and, when
      ``ssim_min`` is given, the SSIM (scikit-image, RGB clamped to [0, 1], data_range 1) is at
      least ``ssim_min``;
    * ``tolerances``: optional further bounds on any metric of
      :func:`softraster.compare.compare_framebuffers` ({"coverage_mismatches": 0, ...}; a key
      ending in ``_min`` is a floor), meaningful when both sides are full framebuffers (an .npz
      golden and a Framebuffer); for images only the colour metrics are measured.

    The defaults (0, 0, None) demand identical colours. The sizes must be equal.

    On failure (with ``save_on_failure``) the actual image, the difference heat map and, for an
    .npz golden and a Framebuffer, the actual arrays are written beside the golden
    (:func:`failure_paths`), and the message names them; a later pass removes them. Raises ComparisonError (an
    AssertionError) on a mismatch, GoldenError when the golden cannot be read.
    """
    __tracebackhide__ = True  # pytest: the failure is the message, not this function's source
    golden_path = os.fspath(golden_path)
    golden = as_comparable(golden_path)
    candidate = as_comparable(actual, "actual")
    try:
        comparison = compare(golden, candidate)
    except ComparisonError as error:
        saved = _save_failure(candidate, None, golden_path) if save_on_failure else {}
        raise _error(f"{golden_path}: {error}", saved, None) from None
    failures = image_failures(comparison, max_abs, max_differing_fraction, ssim_min)
    if tolerances:
        failures += tolerance_failures(comparison.metrics, tolerances=tolerances)
    if not failures:
        if save_on_failure:
            remove_failure_files(golden_path)  # what an earlier failure left is stale now
        return comparison.metrics
    saved = _save_failure(candidate, comparison, golden_path) if save_on_failure else {}
    width, height = comparison.size
    units = "8-bit levels" if comparison.eight_bit else "float colours"
    metrics = comparison.metrics
    lines = [
        f"actual does not match the golden {golden_path} ({width}x{height}, {comparison.kind}, {units}):",
        *(f"  {line}" for line in failures),
        f"  8-bit identical {metrics['unorm8_identical_fraction']:.4%}, {ssim_text(metrics)}",
    ]
    box = differing_box(comparison.difference, max_abs)
    if box is not None:
        (top, left), (bottom, right) = box
        lines.append(f"  differing pixels within rows {top}..{bottom}, columns {left}..{right} (row 0 = top; "
                     f"{bottom - top + 1}x{right - left + 1} pixels)")
    if comparison.kind == "arrays":
        lines.append(f"  coverage mismatches {metrics['coverage_mismatches']}, triangle id mismatches "
                     f"{metrics['triangle_id_mismatches']}, depth max |difference| {measured(metrics, 'depth_max_abs')}"
                     + (f" ({not_measured(metrics)['depth_max_abs']})" if "depth_max_abs" in not_measured(metrics) else ""))
    raise _error("\n".join(lines), saved, comparison)


def differing_box(difference, max_abs: float = 0.0):
    """((top, left), (bottom, right)), inclusive, of the pixels whose difference exceeds
    ``max_abs`` (NaN exceeds), or None when none does. difference: (H, W) float."""
    import numpy as np

    differs = ~(np.asarray(difference) <= max_abs)
    if not differs.any():
        return None
    rows, columns = np.flatnonzero(differs.any(axis=1)), np.flatnonzero(differs.any(axis=0))
    return (int(rows[0]), int(columns[0])), (int(rows[-1]), int(columns[-1]))


def _error(message: str, saved: dict, comparison) -> ComparisonError:
    problems = saved.pop("_problem", None)
    if saved:
        message += "\n  saved: " + ", ".join(f"{path} ({what})" for what, path in saved.items())
    if problems:
        message += f"\n  could not save the failure files: {problems}"
    error = ComparisonError(message)
    error.saved = dict(saved)
    error.metrics = comparison.metrics if comparison is not None else None
    return error


def _save_failure(candidate, comparison, golden_path: str) -> dict:
    """Write the failure files beside the golden; {what: path} of those written."""
    paths = failure_paths(golden_path)
    saved = {}
    try:
        with atomic_write(paths["actual"]) as stream:
            stream.write(png_bytes(candidate.rgba if candidate.channels == 4 else candidate.rgba[..., :3]))
        saved["actual image"] = paths["actual"]
        if comparison is not None:
            scale = save_heat_map(comparison, paths["diff"])
            saved[f"difference heat map, white = {scale:.4g}"] = paths["diff"]
        if candidate.kind == "arrays" and golden_path.lower().endswith(".npz"):
            with atomic_write(paths["arrays"]) as stream:
                stream.write(npz_bytes(candidate.framebuffer.arrays()))
            saved["actual arrays"] = paths["arrays"]
    except (SoftrasterError, OSError) as error:
        saved["_problem"] = str(error)
    return saved


def remove_failure_files(golden_path) -> None:
    """Remove what a failed :func:`assert_matches_golden` left beside ``golden_path``."""
    for path in failure_paths(golden_path).values():
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)


# --------------------------------------------------------------------------- numpy against OpenGL


def assert_gl_parity(scene, *render_args, mode: str = "shared", tolerances=None, **render_kwargs):
    """Assert that softraster's numpy renderer and OpenGL (softraster.gl) agree on ``scene``.

    scene: a :class:`softraster.scene.Scene`; a scene file (a path to a .toml; a figure file: every
    panel is compared); or a :class:`softraster.Mesh` followed by the other arguments of
    :func:`softraster.render` (camera, size, shading, model=..., cull=..., light=..., ...).
    mode: GL's input, "shared" (GL gets softraster's clip coordinates: clipping, rasterization and
    shading are compared) or "full" (GL's vertex shader transforms too).
    tolerances: None for issue 4's acceptance of ``mode`` for the scene's shading
    (:func:`softraster.compare.tolerances_for`, with the measured exceptions), or overrides of it:
    a dict {metric: limit, metric_min: floor, metric: None (dropped)} or specs as
    ``softraster compare --tolerance`` takes them ("color_max_abs=1e-3"); the metrics are those of
    :func:`softraster.compare.compare_framebuffers`.

    Returns the :class:`softraster.compare.SceneComparison` (a list of them for a scene file).
    Raises :class:`softraster.ComparisonError` (an AssertionError) whose message names the scene,
    the GL renderer and version, every bound exceeded with its measured value, the summary of the
    metrics and the first mismatched pixels; the error's ``comparisons`` holds the failed
    comparisons.

    Skip or fail: without an OpenGL 4.5 context (moderngl, EGL, Mesa) this raises
    :class:`softraster.GLUnavailableError`, never a skip: the test code decides. For example, skip
    on a developer's machine and fail in CI::

        from softraster.gl import gl_context
        from softraster.testing import running_in_ci

        @pytest.fixture
        def gl():
            try:
                return gl_context()
            except softraster.GLUnavailableError as error:
                if running_in_ci():
                    pytest.fail(f"OpenGL unavailable in CI: {error}")
                pytest.skip(f"OpenGL unavailable: {error}")
    """
    __tracebackhide__ = True  # pytest: the failure is the message, not this function's source

    if isinstance(scene, (str, os.PathLike)):
        if render_args or render_kwargs:
            raise ParameterError("assert_gl_parity", "no render arguments after a scene file", render_args or render_kwargs)
        comparisons = [compare_scene(item, mode, tolerances, label=label) for label, item in scene_file_scenes(scene)]
    elif isinstance(scene, Scene):
        if render_args or render_kwargs:
            raise ParameterError("assert_gl_parity", "no render arguments after a Scene", render_args or render_kwargs)
        comparisons = [compare_scene(scene, mode, tolerances)]
    elif isinstance(scene, Mesh):
        comparisons = [compare_render(scene, *render_args, mode=mode, tolerances=tolerances, **render_kwargs)]
    else:
        raise ParameterError("scene", "a Scene, a scene file path or a Mesh (with render arguments)", type(scene).__name__)
    failed = [comparison for comparison in comparisons if not comparison.passed]
    if failed:
        raise _parity_error(failed, len(comparisons))
    return comparisons if isinstance(scene, (str, os.PathLike)) else comparisons[0]


def _parity_error(failed: list, total: int) -> ComparisonError:
    first = failed[0]
    lines = [f"numpy and OpenGL differ beyond tolerance in {len(failed)} of {total} comparison(s) "
             f"(GL: {first.renderer}; OpenGL {first.gl_version}):"]
    for comparison in failed:
        width, height = comparison.size
        lines.append(f"  {comparison.title}: {comparison.shading}, {width}x{height}, mode {comparison.mode}")
        lines += [f"    {failure}" for failure in comparison.failures]
        lines.append(f"    {summary(comparison.metrics)}")
        for key, what in (("coverage_mismatch_pixels", "coverage mismatches"),
                          ("triangle_id_mismatch_pixels", "triangle id mismatches")):
            pixels = comparison.metrics[key]
            if len(pixels):
                lines.append(f"    first {what} (row, col): {pixels[:PIXELS_IN_REPORT].tolist()}")
    error = ComparisonError("\n".join(lines))
    error.comparisons = failed
    error.metrics = first.metrics
    return error
