"""What the viewer reads off its renders, without imgui: the pixel inspector's values, the
comparison numbers of ``softraster compare`` (softraster.compare, its tolerances), the report's
depth curves (Figs. 5 and 6) and the state document of ``softraster view --state-out``."""

from __future__ import annotations

import math

import numpy as np

from ..compare import SceneComparison, check_comparison, resolve_scene_tolerances
from ..depth import eye_distance, linearize, window_depth
from ..errors import ParameterError
from ..framebuffer import Framebuffer
from ..image_io import to_unorm8
from ..scene import OPTIONAL_PARAMETERS

#: The keys of the ``--state-out`` JSON document, in this order (issue 10).
STATE_KEYS = ("shading", "fov_y", "near", "far", "size", "coverage_mismatches", "triangle_mismatches",
              "depth_max_abs", "color_max_abs", "passed")
#: The depth buffer keys the document adds after :data:`STATE_KEYS` (issue 14).
DEPTH_KEYS = ("depth_format", "depth_mode")
#: The keys of the state document after STATE_KEYS: the depth buffer's, then the numpy render's precision.
RENDER_KEYS = DEPTH_KEYS + ("precision",)


def pixel_at(position, image_min, image_size, framebuffer_size) -> tuple[int, int] | None:
    """The framebuffer pixel (column, row), row 0 at the top, under the screen ``position`` (x, y)
    of an image drawn at ``image_min`` with ``image_size`` (screen pixels) showing a framebuffer of
    ``framebuffer_size`` (W, H); None outside the image."""
    u = (position[0] - image_min[0]) / image_size[0]
    v = (position[1] - image_min[1]) / image_size[1]
    if not (0.0 <= u < 1.0 and 0.0 <= v < 1.0):
        return None
    width, height = framebuffer_size
    return min(width - 1, int(u * width)), min(height - 1, int(v * height))


def pixel_values(framebuffer: Framebuffer, column: int, row: int, near: float, far: float,
                 depth_mode: str = "standard") -> dict:
    """The inspector's values at pixel (column, row) of ``framebuffer``:

    covered (bool), triangle_id (int, -1 where empty), depth (the float32 window depth, as a
    float), distance (:func:`eye_distance` of it: the eye-space distance z_e, the report's
    equation), z_prime (distance / far: the report's Z'-buffer gray), color (RGBA floats, linear,
    unclamped), color8 (its 8-bit value, GL's unorm conversion), depth_code (the stored code of a
    unorm depth buffer, ``framebuffer.depth_code``; None for float32) and object_id (which object
    of the scene, -1 where empty; 0 for a one-mesh scene).
    """
    width, height = framebuffer.size
    if not (0 <= column < width and 0 <= row < height):
        raise ParameterError("pixel", f"(column, row) inside {width}x{height}", (column, row))
    depth = framebuffer.depth[row, column]
    distance = float(eye_distance(np.float64(depth), near, far, depth_mode))
    color = framebuffer.color[row, column]
    return {
        "pixel": (int(column), int(row)),
        "covered": bool(framebuffer.triangle_id[row, column] >= 0),
        "triangle_id": int(framebuffer.triangle_id[row, column]),
        "depth": float(depth),
        "distance": distance,
        "z_prime": distance / far,
        "color": tuple(float(c) for c in color),
        "color8": tuple(int(c) for c in to_unorm8(color)),
        "depth_code": None if framebuffer.depth_code is None else int(framebuffer.depth_code[row, column]),
        "object_id": int(framebuffer.object_id[row, column]),
    }


def depth_curves(near: float, far: float, samples: int = 256, depth_mode: str = "standard") -> dict:
    """The report's Figs. 5 and 6 for ``near`` and ``far``: distances from near to far
    (``samples`` of them, float64), the window depth of each (softraster.depth.window_depth, the
    Z-buffer's non-linear curve; reversed_window_depth for reversed Z) and Z' = z_e / far of
    that depth (:func:`eye_distance`: the linear one)."""
    distance = np.linspace(near, far, samples)
    if depth_mode == "standard":
        depth = window_depth(distance, near, far)
    else:
        from ..depth import reversed_window_depth

        eye_distance(np.float64(0.5), near, far, depth_mode)  # validates depth_mode
        depth = reversed_window_depth(distance, near, far, infinite=depth_mode == "reversed_infinite")
    return {"distance": distance, "depth": depth, "z_prime": eye_distance(depth, near, far, depth_mode) / far}


def display_image(image: np.ndarray) -> np.ndarray:
    """The (H, W, 4) uint8 C-contiguous RGBA a panel's texture takes, of a framebuffer's colour
    ((H, W, 4) floats: GL's unorm8 conversion, softraster.image_io.to_unorm8) or of an (H, W, 3|4)
    uint8 image (the heat map: alpha 255 added). Made on the render workers, so that the window's
    frame only copies it into the texture."""
    image = np.asarray(image)
    if image.dtype != np.uint8:
        image = to_unorm8(image)
    if image.ndim != 3 or image.shape[2] not in (3, 4):
        raise ParameterError("image", "an (H, W, 3 or 4) image", image.shape)
    if image.shape[2] == 3:
        image = np.concatenate([image, np.full(image.shape[:2] + (1,), 255, np.uint8)], axis=2)
    return np.ascontiguousarray(image)


def compare_panels(scene, mode: str, numpy_fb: Framebuffer, gl_fb: Framebuffer,
                   tolerances=None) -> tuple[SceneComparison, np.ndarray, float]:
    """The comparison ``softraster compare`` makes (numpy is the reference, GL the candidate, the
    scene's tolerances in ``mode``: softraster.compare.resolve_scene_tolerances, its shading's and
    its depth format's bounds, then the overrides ``tolerances``) and its heat map: (comparison,
    (H, W, 3) uint8 image, its white-point scale: the colour tolerance, or the largest difference
    where there is none)."""
    resolved = resolve_scene_tolerances(scene, mode, tolerances)
    comparison = check_comparison(scene.name, scene.shading, mode, numpy_fb, gl_fb, resolved=resolved)
    # white = the colour tolerance, so that the picture says how close to failing a pixel is
    # (softraster compare's default, white = the largest difference, makes 1e-8 look like 1)
    heat, scale = comparison.heat_map(comparison.tolerances.get("color_max_abs"))
    return comparison, heat, scale


def comparison_numbers(comparison: SceneComparison) -> dict:
    """The numbers the difference panel shows (plain Python values): coverage_mismatches,
    triangle_mismatches (pixels covered by both showing different faces; exact depth ties
    included), triangle_mismatches_tied, depth_max_abs, color_max_abs, passed and failures."""
    m = comparison.metrics
    return {
        "coverage_mismatches": int(m["coverage_mismatches"]),
        "triangle_mismatches": int(m["triangle_id_mismatches"]),
        "triangle_mismatches_tied": int(m["triangle_id_mismatches_tied"]),
        "depth_max_abs": float(m["depth_max_abs"]),
        "color_max_abs": float(m["color_max_abs"]),
        "passed": bool(comparison.passed),
        "failures": list(comparison.failures),
    }


def state_document(scene, comparison: SceneComparison) -> dict:
    """The ``--state-out`` JSON: :data:`STATE_KEYS` (size as [W, H]; non-finite numbers as the
    strings softraster's JSON uses), then :data:`RENDER_KEYS`: ``depth_format``, ``depth_mode`` and
    the numpy render's ``precision``."""
    numbers = comparison_numbers(comparison)
    document = {
        "shading": scene.shading,
        "fov_y": float(scene.camera.fov_y),
        "near": float(scene.camera.near),
        "far": float(scene.camera.far),
        "size": [int(v) for v in scene.size],
        **{key: numbers[key] for key in STATE_KEYS[5:]},
    }
    for key, value in document.items():
        if isinstance(value, float) and not math.isfinite(value):
            document[key] = "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    document = {key: document[key] for key in STATE_KEYS}
    for key in RENDER_KEYS:
        document[key] = getattr(scene, key, OPTIONAL_PARAMETERS[key])
    return document
