"""Plant rule bugs one at a time in a copy of softraster and check that the tests catch each.

    .venv/bin/python tools/mutants.py            # every mutant; a table; exit 1 if one survives
    .venv/bin/python tools/mutants.py --list     # the mutants and where they go
    .venv/bin/python tools/mutants.py --show near_plane_removed     # the diff of one mutant
    .venv/bin/python tools/mutants.py --only snap_floor --only snap_ties_up --keep
    .venv/bin/python tools/mutants.py --count    # every test of the subset for each mutant: how many fail

How it works (docs/testing.md says the same in prose):

1. The package (softraster/), the tests (tests/), scenes/, docs/, README.md, pyproject.toml and .gitignore are
   copied once from the working tree into a temporary folder: the *base*. The working tree is
   never written to (several people share it).
2. The fast subset (:data:`FAST_SUBSET`) runs once against the base: it must pass, or nothing
   that follows would mean anything (exit 2).
3. Each mutant (:data:`MUTANTS`) gets its own copy of the base, with its edits applied. An edit
   is located by the file, the function it lives in (``"Class.method"``, or ``"<module>"`` for a
   module-level statement) and an exact piece of source text inside that function, which must
   occur there exactly ``count`` times: a pattern that is not found (the code moved, or changed)
   is an error of this tool (exit 2), never a silently skipped mutant. The mutated module must
   still parse.
4. pytest runs in the copy (``cwd`` = the copy, ``PYTHONPATH`` = the copy first), so ``import
   softraster`` finds the mutated package and not the editable install of .venv (its finder comes
   after the path entries); a plugin (``-p mutant_guard``) checks ``softraster.__file__`` inside
   the test process and stops the run (exit 2 of this tool) if it is not the copy. The mutant's
   own tests (``first``) run first, then the rest of the fast subset, with ``-x``: the run stops
   at the first failure, which is reported as the catching test.
5. The table: mutant, where, caught or not, by which test, seconds. A surviving mutant makes the
   exit status 1 (CI fails until a test catches it).

``--jobs 2`` runs two mutants at a time; on the 2-core CI machine it measured no faster than one
at a time under load (see docs/testing.md), so the default is 1.
"""

from __future__ import annotations

import argparse
import ast
import compileall
import difflib
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
#: What is copied into the temporary folder (the package, its tests and what they read).
COPIED = ("softraster", "tests", "scenes", "docs", "README.md", "pyproject.toml", ".gitignore")  # .gitignore: test_hardening reads it

#: The fast subset of the suite every mutant runs against (after its own ``first`` tests), 13 s on
#: the idle 2-core machine when nothing fails (35 s under a load of 5): everything but the slow
#: files (the 364 tests of test_gl_parity.py, the golden CLI and interruption tests, the reference
#: pipeline's, the viewer's, the hardening, depth-format, object and z-fight tests), plus a few GL
#: parity tests that exercise the rules directly.
FAST_SUBSET = (
    "tests/test_ties_gl.py",
    "tests/test_snapping_exact.py",
    "tests/test_clip_planes.py",
    "tests/test_bary_gl.py",
    "tests/test_golden_guards.py",
    "tests/test_rasterize.py",
    "tests/test_clipping.py",
    "tests/test_transforms.py",
    "tests/test_lighting.py",
    "tests/test_pipeline.py",
    "tests/test_depth.py",
    "tests/test_depth_gl.py",
    "tests/test_compare.py",
    "tests/test_scenes.py",
    "tests/test_gl_parity.py::test_fill_rule_on_shared_edges_matches_llvmpipe",
    "tests/test_gl_parity.py::test_llvmpipe_owns_left_and_bottom_edges",
    "tests/test_gl_parity.py::test_random_clip_space_triangles_match_exactly",
    "tests/test_gl_parity.py::test_flat_program_depth_is_the_unfused_viewport_of_llvmpipe",
    "tests/test_gl_parity.py::test_parity[odd_size_257x193-depth-shared]",
    "tests/test_gl_parity.py::test_parity[near_plane_cuts_sphere-phong-shared]",
    "tests/test_gl_parity.py::test_parity[floor_through_camera_w0-gouraud-full]",
)


@dataclass(frozen=True)
class Edit:
    """Replace ``old`` by ``new`` inside ``function`` of ``path`` (relative to the package copy's
    root); ``old`` must occur there exactly ``count`` times."""

    path: str
    function: str
    old: str
    new: str
    count: int = 1


@dataclass(frozen=True)
class Mutant:
    name: str
    bug: str
    edits: tuple[Edit, ...]
    first: tuple[str, ...] = field(default=())  # the tests meant to catch it, run before the rest


MUTANTS = (
    Mutant("depth_tie_later_wins", "depth test < becomes <= (> becomes >= reversed: the later face wins exact ties)", (
        Edit("softraster/depth_buffer.py", "depth_keys", "| (triangle + 1)", "| (0xFFFFFFFE - triangle)"),
        Edit("softraster/depth_buffer.py", "stored_keys", "keys = (order << 32) | (triangle + 1)",
             "keys = (order << 32) | (0xFFFFFFFE - triangle)"),
        Edit("softraster/depth_buffer.py", "KeyBuffer._decode", "triangle -= 1",
             "np.subtract(0xFFFFFFFE, triangle, out=triangle)"),
        Edit("softraster/depth_buffer.py", "_standard_keys", "np.add(triangle, 1, out=halves[:, _LOW_HALF], casting=\"unsafe\")",
             "np.subtract(0xFFFFFFFE, triangle, out=halves[:, _LOW_HALF], casting=\"unsafe\")"),
    ), ("tests/test_ties_gl.py",)),
    Mutant("fill_rule_bottom_edge", "fill rule: bottom edge dx > 0 becomes dx < 0", (
        Edit("softraster/rasterize.py", "inclusive_edges", "(dy == 0) & (dx > 0)", "(dy == 0) & (dx < 0)"),
    ), ("tests/test_snapping_exact.py",)),
    Mutant("float_span_falling_floor", "spans in float64: a falling edge's last pixel from floor, not ceil", (
        Edit("softraster/rasterize.py", "float_edge_span", "np.ceil(negated, out=bound)", "np.floor(negated, out=bound)"),
    ), ("tests/test_fast_paths.py::test_spans_in_float64_and_in_integers_are_the_same_fragments",)),
    Mutant("snap_floor", "snapping: rint becomes floor", (
        Edit("softraster/triangle_setup.py", "snap", "np.rint(shifted)", "np.floor(shifted)"),
    ), ("tests/test_snapping_exact.py",)),
    Mutant("snap_ties_up", "snapping: ties round half up, not to even", (
        Edit("softraster/triangle_setup.py", "snap", "np.rint(shifted)", "np.floor(shifted + np.float32(0.5))"),
    ), ("tests/test_snapping_exact.py",)),
    Mutant("subpixel_bits_4", "SUBPIXEL_BITS 8 becomes 4", (
        Edit("softraster/conventions.py", "<module>", "SUBPIXEL_BITS = 8", "SUBPIXEL_BITS = 4"),
    ), ("tests/test_snapping_exact.py",)),
    Mutant("near_plane_removed", "the near-plane clip pass removed", (
        Edit("softraster/clipping.py", "clip_polygons", "for plane_index in range(len(CLIP_PLANES)):",
             "for plane_index in (0, 1, 2, 3, 5):"),
    ), ("tests/test_clip_planes.py",)),
    Mutant("golden_manifest_in_place", "golden manifest written in place with open(), order kept", (
        Edit("softraster/golden_generate.py", "generate", "with atomic_write(path) as stream:", 'with open(path, "wb") as stream:'),
    ), ("tests/test_golden_guards.py",)),
    Mutant("golden_manifest_in_place_old_removed_first",
           "golden manifest written in place with open(), old files removed first", (
        Edit("softraster/golden_generate.py", "generate", "removed = remove_unreferenced(folder, ordered, previous)",
             "removed = removed_first"),
        Edit("softraster/golden_generate.py", "generate", "data = manifest_bytes(ordered)",
             "removed_first = remove_unreferenced(folder, ordered, previous); data = manifest_bytes(ordered)"),
        Edit("softraster/golden_generate.py", "generate", "with atomic_write(path) as stream:", 'with open(path, "wb") as stream:'),
    ), ("tests/test_golden_guards.py",)),
    Mutant("perspective_affine", "perspective-correct interpolation replaced by screen-linear", (
        Edit("softraster/interpolate.py", "perspective_planes", "np.multiply(planes[:, k, c], inv_w[:, k], out=out[:, k, c])",
             "np.multiply(planes[:, k, c], inv_w[:, k] * 0 + 1, out=out[:, k, c])"),
    ), ("tests/test_bary_gl.py",)),
    Mutant("depth_clamp_removed", "the depth clamp to the depth range removed", (
        Edit("softraster/interpolate.py", "clamp_depth",
             "np.clip(depth, np.float32(DEPTH_RANGE[0]), np.float32(DEPTH_RANGE[1]), out=out)", "depth"),
    ), ("tests/test_clip_planes.py",)),
    Mutant("fma32_unfused", "fma32 rounds twice (a * b + c in float32)", (
        Edit("softraster/conventions.py", "fma32", "return fused_round(product, np.asarray(c, dtype=np.float64))",
             "return (np.asarray(a, np.float32) * np.asarray(b, np.float32) + np.asarray(c, np.float32)).astype(np.float32)"),
    ), ("tests/test_pipeline.py",)),
    Mutant("fma32_no_round_to_odd", "fma32 without its round-to-odd fix of double rounding", (
        Edit("softraster/conventions.py", "fused_round", "nudge = (error != 0) & ((t.view(np.int64) & 1) == 0)",
             "nudge = (error != 0) & False"),
    ), ("tests/test_pipeline.py",)),
    Mutant("clip_base_inside", "clip interpolation base: always the inside corner, not the nearer one", (
        Edit("softraster/clipping.py", "intersection",
             "base_is_cur = np.where(going_out, -dist_cur < dist_prev, ~(-dist_prev < dist_cur))",
             "base_is_cur = ~going_out"),
    ), ("tests/test_gl_parity.py::test_random_clip_space_triangles_match_exactly",)),
    Mutant("viewport_fused_for_clipper_vertices", "the clipper's new vertices get the fused viewport rounding too", (
        Edit("softraster/triangle_setup.py", "viewport_fused", "return ~np.asarray(created) & viewport_fma",
             "return np.ones_like(np.asarray(created)) & viewport_fma"),
    ), ("tests/test_gl_parity.py::test_random_clip_space_triangles_match_exactly",)),
    Mutant("depth_plane_corner_order", "depth plane set up in corner order 0, 1, 2 for every triangle", (
        Edit("softraster/triangle_setup.py", "setup_triangles", "swap_first_two=front", "swap_first_two=front & False"),
    ), ("tests/test_gl_parity.py::test_parity[odd_size_257x193-depth-shared]",)),
    Mutant("cull_swapped", "cull back keeps the clockwise faces", (
        Edit("softraster/triangle_setup.py", "keeps_triangle", "return area > 0", "return area < 0"),
    ), ("tests/test_clipping.py",)),
    Mutant("unorm_code_floor", "unorm depth codes truncated (floor) instead of rounded", (
        Edit("softraster/depth_buffer.py", "stored_value", "np.rint(np.nan_to_num(product, nan=0.0))",
             "np.floor(np.nan_to_num(product, nan=0.0))"),
    ), ("tests/test_ties_gl.py",)),
    Mutant("reversed_z_less", "reversed Z tested with GL_LESS instead of GL_GREATER", (
        Edit("softraster/depth_buffer.py", "stored_keys", "order = _FLOAT_ONE_BITS - order", "order = order"),
    ), ("tests/test_ties_gl.py",)),
    Mutant("occlusion_reversed_far_corner", "occlusion test: the reversed-Z bound from the farthest corner (min f, not max)", (
        Edit("softraster/occlusion.py", "nearest_corner", "np.maximum if setup.reversed", "np.minimum if setup.reversed"),
    ), ("tests/test_occlusion.py",)),
    Mutant("occlusion_no_margin", "occlusion test: no margin for the float32 roundings of the fragment depth", (
        Edit("softraster/occlusion.py", "<module>", "MARGIN = 2.0 ** -22", "MARGIN = 0.0"),
    ), ("tests/test_occlusion.py",)),
    Mutant("y_flip_removed", "the y-flip of the numpy scatter removed (row 0 at the bottom)", (
        Edit("softraster/conventions.py", "window_pixels_to_image", "flipped *= -2 * width", "flipped *= 0"),
        Edit("softraster/conventions.py", "window_pixels_to_image", "flipped += (height - 1) * width", "flipped += 0"),
        Edit("softraster/conventions.py", "window_band_to_image", "return slice(height - row1, height - row0)",
             "return slice(row0, row1)"),
        Edit("softraster/conventions.py", "image_as_window_rows", "return image[::-1]", "return image"),
    ), ("tests/test_pipeline.py",)),
    Mutant("band_fill_skipped", "the pieces' bands of the barycentric image not cleared (a recycled block's old bytes show)", (
        Edit("softraster/pipeline.py", "assemble_framebuffer",
             "targets = [fill_image(image[band], fill) for image, (fill, _, _) in zip(images, fills)]",
             "targets = [fill_image(image[band], fill) if image.ndim != 3 or image.shape[2] != 3 else image[band]"
             " for image, (fill, _, _) in zip(images, fills)]"),
    ), ("tests/test_memory.py",)),
    Mutant("reflect_sign", "lighting: reflect(I, N) = I + 2 (N . I) N", (
        Edit("softraster/lighting.py", "reflect", "incident[..., c] - twice_cosine * normal[..., c]",
             "incident[..., c] + twice_cosine * normal[..., c]"),
        Edit("softraster/lighting.py", "phong_lighting_components", "mirror -= light_dir",
             "np.negative(mirror, out=mirror); mirror -= light_dir"),
    ), ("tests/test_lighting.py",)),
    Mutant("shininess_halved", "lighting: specular exponent n / 2", (
        Edit("softraster/lighting.py", "specular", "specular_power(np.maximum(cosine, 0.0), material.shininess)",
             "specular_power(np.maximum(cosine, 0.0), material.shininess / 2)"),
        Edit("softraster/lighting.py", "phong_lighting_components", "specular_power(cosine, material.shininess)",
             "specular_power(cosine, material.shininess / 2)"),
    ), ("tests/test_lighting.py",)),
    Mutant("power_bit_dropped", "lighting: repeated squaring keeps only the lowest set bit of n", (
        Edit("softraster/lighting.py", "specular_power",
             "result = base.copy() if result is None else np.multiply(result, base, out=result)",
             "result = base.copy() if result is None else result"),
    ), ("tests/test_precision.py", "tests/test_lighting.py")),
    Mutant("precision_ignored", "shading: the lit shadings compute in float64 whatever the precision", (
        Edit("softraster/shading.py", "ShadingContext.dtype",
             "return precision_type(self.precision)", "return np.float64"),
    ), ("tests/test_precision.py",)),
    Mutant("diffuse_no_max", "lighting: |N . L| instead of max(N . L, 0)", (
        Edit("softraster/lighting.py", "diffuse", "np.maximum(cosine, 0.0)", "np.abs(cosine)"),
        Edit("softraster/lighting.py", "phong_lighting_components", "factor = np.maximum(n_dot_l, 0.0)",
             "factor = np.abs(n_dot_l)"),
    ), ("tests/test_lighting.py",)),
    Mutant("specular_no_max", "lighting: |R . V|^n instead of max(R . V, 0)^n", (
        Edit("softraster/lighting.py", "specular", "np.maximum(cosine, 0.0)", "np.abs(cosine)"),
        Edit("softraster/lighting.py", "phong_lighting_components", "np.maximum(cosine, 0.0, out=cosine)",
             "np.abs(cosine, out=cosine)"),
    ), ("tests/test_lighting.py",)),
    Mutant("linearize_window_depth", "depth linearization with the window depth as z_ndc (no 2 d - 1)", (
        Edit("softraster/depth_mapping.py", "linearize", "z_n = dtype.type(2) * z - dtype.type(1)", "z_n = z"),
    ), ("tests/test_depth.py",)),
    Mutant("zero_power_one", "lighting: 0^0 = 1 (C's pow), not llvmpipe's 0", (
        Edit("softraster/lighting.py", "zero_power", "np.where(np.isnan(cosine), 1.0, 0.0)", "1.0"),
    ), ("tests/test_precision.py", "tests/test_gl_parity.py::test_parity[shininess_zero_phong-phong-shared]")),
    Mutant("depth_program_clamped", "the depth programs show the depth clamped to [0, 1], not gl_FragCoord.z", (
        Edit("softraster/shading.py", "depth_shader", "gray(fragments.frag_z)", "gray(fragments.depth)"),
    ), ("tests/test_gl_parity.py::test_the_depth_programs_show_gl_fragcoord_z_unclamped",)),
    Mutant("clip_corner_on_plane_outside", "clipping: a corner exactly on a plane counts as outside (dist > 0)", (
        Edit("softraster/clipping.py", "keeps_corner", "return dist >= 0", "return dist > 0"),
    ), ("tests/test_clipping.py",)),
    Mutant("gl_nan_normals_zeroed", "GL's shared-mode upload turns NaN normals into 0 (GL lights them)", (
        Edit("softraster/gl/renderer.py", "_mesh_attributes", "expand_faces(vertices.world_normal, faces)",
             "expand_faces(np.nan_to_num(vertices.world_normal), faces)"),
    ), ("tests/test_gl_parity.py::test_parity[nan_and_zero_normals-phong-shared]",)),
    Mutant("linear_depth_standard_mapping", "the Z'-buffer linearizes a reversed depth by the standard mapping", (
        Edit("softraster/shading.py", "linear_depth_shader", "camera.near, camera.far, context.depth_mode)",
             "camera.near, camera.far, \"standard\")"),
    ), ("tests/test_depth_gl.py::test_the_linear_depth_view_is_distance_over_far_with_reversed_z_too",)),
    Mutant("occlusion_tie_culled", "occlusion test: a bound equal to the stored depth culls (>=, not >)", (
        Edit("softraster/occlusion.py", "occluded", "return nearest > farthest", "return nearest >= farthest"),
    ), ("tests/test_occlusion_adversarial.py",)),
    Mutant("occlusion_level_one_cell_short", "occlusion test: a box of exactly the level's span reads one cell too few", (
        Edit("softraster/occlusion.py", "level_shifts",
             "wide = ((x1 >> shift) - (x0 >> shift) >= most) | ((y1 >> shift) - (y0 >> shift) >= most)",
             "wide = ((x1 >> shift) - (x0 >> shift) > most) | ((y1 >> shift) - (y0 >> shift) > most)"),
    ), ("tests/test_occlusion_adversarial.py",)),
    Mutant("occlusion_cell_edge_centres_dropped", "occlusion cell test: centres on an inclusive edge not counted", (
        Edit("softraster/occlusion.py", "occluded_in_cells", "inside &= largest > 0", "inside &= largest > 256"),
    ), ("tests/test_occlusion_adversarial.py",)),
    Mutant("orbit_yaw_against_the_cursor", "viewer: a sideways drag turns the model against the cursor", (
        Edit("softraster/viewer/state.py", "orbit", "math.radians(yaw_deg)", "math.radians(-yaw_deg)"),
    ), ("tests/test_viewer.py::test_a_drag_turns_the_model_with_the_cursor_both_ways",)),
    Mutant("span_right_column_past_the_box", "span rasterizer: each row's run may reach one column past the box (column W wraps into the next row)", (
        Edit("softraster/rasterize.py", "span_fragments", "hi = own[9] - 1.0", "hi = own[9] + 0.0"),
    ), ("tests/test_rasterize.py::test_rasterize_never_makes_a_pixel_outside_the_window",)),
    Mutant("front_cull_keeps_zero_area", "cull front keeps zero-area triangles (area <= 0)", (
        Edit("softraster/triangle_setup.py", "keeps_triangle", "return area < 0", "return area <= 0"),
    ), ("tests/test_rasterize.py::test_zero_area_triangles_are_dropped_whatever_the_cull_mode",)),
    Mutant("far_corner_limit_2_23", "the far-corner drop at 2^23 pixels, not 2^21 (int64 edge functions can overflow)", (
        Edit("softraster/triangle_setup.py", "<module>", "_WINDOW_LIMIT = np.float32(1 << 21)", "_WINDOW_LIMIT = np.float32(1 << 23)"),
    ), ("tests/test_rasterize.py::test_a_corner_beyond_2_21_pixels_drops_its_triangle",)),
    Mutant("reduced_size_truncated", "viewer: the dragged preview's size truncated (W // 4), not rounded", (
        Edit("softraster/viewer/state.py", "reduced_size", "return max(1, round(width / factor)), max(1, round(height / factor))",
             "return max(1, width // factor), max(1, height // factor)"),
    ), ("tests/test_viewer.py::test_the_reduced_size_is_the_size_over_the_factor_rounded",)),
    Mutant("recycle_any_bigger_block", "frame memory: a free block of any larger size is handed to a smaller array", (
        Edit("softraster/memory.py", "_block", "if _tracked[k].size == nbytes:", "if _tracked[k].size >= nbytes:"),
    ), ("tests/test_memory.py::test_a_free_block_of_another_size_is_not_handed_to_a_smaller_array",)),
    Mutant("workers_without_callers_context", "worker threads run without a copy of the caller's context (np.errstate lost)", (
        Edit("softraster/workers.py", "Workers.submit",
             "return self.executor.submit(contextvars.copy_context().run, function, *args)",
             "return self.executor.submit(function, *args)"),
    ), ("tests/test_fast_paths.py::test_errstate_reaches_a_workers_task",)),
    Mutant("rotation_z_clockwise", "rotation_z turns clockwise (the sines' signs swapped)", (
        Edit("softraster/transforms.py", "rotation_z", "[[c, -s, 0, 0], [s, c, 0, 0]", "[[c, s, 0, 0], [-s, c, 0, 0]"),
    ), ("tests/test_transforms.py::test_each_rotation_turns_counter_clockwise_looking_down_its_axis",)),
    Mutant("normalize_in_place_inf_length_kept", "lighting: an infinite normal length (float32 overflow) not flagged degenerate", (
        Edit("softraster/lighting.py", "normalize_in_place", "good = np.less(length, np.inf)",
             "good = np.less(length, np.inf) | np.isinf(length)"),
    ), ("tests/test_lighting.py::test_a_normal_whose_length_overflows_float32_gets_exactly_the_ambient_colour",)),
    Mutant("coverage_fraction_of_the_frame", "compare: coverage_mismatch_fraction of all pixels, not of the covered union", (
        Edit("softraster/compare.py", "compare_framebuffers", '"coverage_mismatch_fraction": mismatches / union if union else 0.0',
             '"coverage_mismatch_fraction": mismatches / pixels if union else 0.0'),
    ), ("tests/test_compare.py::test_the_coverage_mismatch_fraction_is_of_the_covered_union_not_of_the_frame",)),
    Mutant("code_margin_without_float32_product", "zfight: the unorm code margin forgets the float32 rounding of z (2^b - 1)", (
        Edit("softraster/zfight.py", "code_margin", "return (0.5 + np.where(rounding < 0.5, rounding, 0.0)) / setup.top_code",
             "return 0.5 / setup.top_code"),
    ), ("tests/test_zfight.py::test_the_code_margin_bounds_llvmpipes_float32_product_and_rint",)),
    Mutant("sight_line_ndc_y_over_width", "explain: the line of sight's NDC y divided by the width (non-square frames)", (
        Edit("softraster/explain.py", "_crossing_faces_clipped_away", "2.0 * (row + PIXEL_CENTER) / height - 1.0",
             "2.0 * (row + PIXEL_CENTER) / width - 1.0"),
    ), ("tests/test_explain.py::test_faces_crossing_the_eye_plane_in_a_tall_frame_are_clipped_away_where_the_ray_says",)),
    Mutant("plane_height_from_width", "primitives.plane: the y extent taken from the width", (
        Edit("softraster/primitives.py", "plane", "ys = np.linspace(-height / 2, height / 2, segments_y + 1)",
             "ys = np.linspace(-width / 2, width / 2, segments_y + 1)"),
    ), ("tests/test_primitives.py::test_the_plane_spans_its_width_and_height_and_faces_plus_z",)),
    # the sixth round of planted bugs (tests/test_promises_round6.py)
    Mutant("distance_zero_accepted", "depth mappings: a distance of 0 passes the check of positive distances (<, not <=)", (
        Edit("softraster/depth_mapping.py", "depth_array", "if positive and np.any(array <= 0):",
             "if positive and np.any(array < 0):"),
    ), ("tests/test_promises_round6.py::test_a_distance_of_zero_is_refused_not_divided_by",)),
    Mutant("objects_scene_replace_cull_ignored", "Scene.replace: a scene of objects takes a new one-mesh cull silently", (
        Edit("softraster/scene.py", "<module>",
             'ONE_MESH_FIELDS = ("mesh", "mesh_spec", "mesh_path", "model_params", "material", "cull")',
             'ONE_MESH_FIELDS = ("mesh", "mesh_spec", "mesh_path", "model_params", "material")'),
    ), ("tests/test_promises_round6.py::test_a_scene_of_objects_refuses_a_change_of_the_one_mesh_cull",)),
    Mutant("same_face_ignores_object", "compare: same-triangle pixels by face index alone (face k of another object counts)", (
        Edit("softraster/compare.py", "_band_metrics",
             "same = both & (reference.triangle_id[rows] == candidate.triangle_id[rows]) & (\n"
             "        reference.object_id[rows] == candidate.object_id[rows])",
             "same = both & (reference.triangle_id[rows] == candidate.triangle_id[rows])"),
    ), ("tests/test_promises_round6.py::test_a_face_of_another_object_is_not_the_same_triangle",)),
    Mutant("clip_tie_base_outside", "clipping: on a tie of distances the new vertex is interpolated from the outside corner", (
        Edit("softraster/clipping.py", "intersection", "~(-dist_prev < dist_cur)", "~(-dist_prev <= dist_cur)"),
    ), ("tests/test_promises_round6.py::test_the_clipper_interpolates_from_the_inside_corner_on_a_tie",)),
    Mutant("fragments_subset_fragcoord_whole", "Fragments.subset: the optional fragcoord_z not subset (the whole array kept)", (
        Edit("softraster/fragments.py", "Fragments.subset", "optional(self.depth_code), optional(self.fragcoord_z))",
             "optional(self.depth_code), self.fragcoord_z)"),
    ), ("tests/test_promises_round6.py::test_a_subset_of_fragments_takes_every_field_alike",)),
    Mutant("zfight_clear_value_passes", "zfight: an order equal to the clear value wins for certain (<=, not GL_LESS's <)", (
        Edit("softraster/zfight.py", "certain_winner", "wins = present[a] & (hi[a] < clear)",
             "wins = present[a] & (hi[a] <= clear)"),
    ), ("tests/test_promises_round6.py::test_a_depth_equal_to_the_clear_value_never_wins_for_certain",)),
    Mutant("image_extension_case_sensitive", "image_format: an upper-case extension (.PNG) read as an unknown format", (
        Edit("softraster/image_io.py", "image_format", "extension = os.path.splitext(path)[1].lower()",
             "extension = os.path.splitext(path)[1]"),
    ), ("tests/test_promises_round6.py::test_image_extensions_are_read_in_any_case",)),
    Mutant("ply_bad_index_names_the_face_before", "PLY reader: a bad first corner of face k named as face k - 1", (
        Edit("softraster/mesh.py", "_read_ply",
             'k = int(np.searchsorted(np.cumsum(sizes), int(np.flatnonzero(outside)[0]), side="right"))',
             'k = int(np.searchsorted(np.cumsum(sizes), int(np.flatnonzero(outside)[0]), side="left"))'),
    ), ("tests/test_promises_round6.py::test_a_ply_index_out_of_range_names_its_own_face",)),
    # round 7 (tests/test_promises_round7.py)
    Mutant("far_equal_to_near_accepted", "perspective: far == near passes the check (0 < near < far) and divides by n - f = 0", (
        Edit("softraster/transforms.py", "validate_projection", "if far <= near:", "if far < near:"),
    ), ("tests/test_promises_round7.py::test_perspective_refuses_far_equal_to_near_by_name",)),
    Mutant("zero_up_vector_accepted", "look_at: up = (0, 0, 0) is not refused (a NaN view matrix)", (
        Edit("softraster/transforms.py", "look_at", "if up_length == 0.0:", "if False:"),
    ), ("tests/test_promises_round7.py::test_a_zero_up_vector_is_refused_by_name",)),
    Mutant("negative_zero_depth_stored", "depth buffer: -0.0 stored as it is (orders before +0.0: the later of two depth-0 fragments wins)", (
        Edit("softraster/depth_buffer.py", "stored_depth", "return np.asarray(depth, dtype=np.float32) + np.float32(0.0)",
             "return np.asarray(depth, dtype=np.float32)"),
    ), ("tests/test_promises_round7.py::test_a_negative_zero_depth_is_stored_and_ordered_as_positive_zero",)),
    Mutant("power_of_zero_non_integer_is_one", "specular_power: 0^n = 1 for a non-integer shininess (GLSL pow(0, n) = 0)", (
        Edit("softraster/lighting.py", "specular_power", "raised = np.where(positive, raised, 0.0)",
             "raised = np.where(positive | (wide == 0), raised, 0.0)"),
    ), ("tests/test_promises_round7.py::test_non_integer_shininess_powers_are_accurate_in_float64",)),
    Mutant("float32_varyings_not_rounded", "float32 shading interpolates with the float64 barycentrics (GL rounds its varyings to float32)", (
        Edit("softraster/lighting_shaders.py", "shading_barycentrics", "if context.dtype == np.float64:", "if True:"),
    ), ("tests/test_promises_round7.py::test_the_normals_view_is_the_normalised_interpolated_normal_halved_and_shifted",)),
    Mutant("normals_view_scale", "normals view: normal * 0.45 + 0.5 instead of * 0.5 + 0.5", (
        Edit("softraster/lighting_shaders.py", "normals_shader", "np.multiply(normal, 0.5, out=rgba[:3])",
             "np.multiply(normal, 0.45, out=rgba[:3])"),
    ), ("tests/test_promises_round7.py::test_the_normals_view_is_the_normalised_interpolated_normal_halved_and_shifted",)),
    Mutant("covers_any_skips_last_band", "Framebuffer.covers_any never looks at the last band of rows (a false 'nothing covered')", (
        Edit("softraster/framebuffer.py", "Framebuffer.covers_any", "range(0, rows, band)", "range(0, rows - 1, band)"),
    ), ("tests/test_promises_round7.py::test_covers_any_finds_a_pixel_in_any_row",)),
    Mutant("reference_reversed_clear_depth_one", "reference pipeline: the depth image is cleared to 1.0 for reversed Z too (GL clears to 0)", (
        Edit("softraster/reference/pipeline.py", "render", "depth_image = np.full(height * width, setup.clear_depth, np.float32)",
             "depth_image = np.full(height * width, 1.0, np.float32)"),
    ), ("tests/test_promises_round7.py::test_reversed_z_buffers_are_cleared_to_zero_where_nothing_is_drawn",)),
    Mutant("span_blocks_empty_run", "the spans' row blocks may be empty (first, first): yielded for ever where a row is wider than the budget", (
        Edit("softraster/rasterize.py", "_span_blocks", "stop = max(stop, first + 1)", "stop = max(stop, first)"),
    ), ("tests/test_promises_round8.py::test_span_blocks_are_consecutive_runs_of_whole_rows_of_at_least_one_row",)),
    Mutant("nan_key_only_when_all", "a NaN depth gets the failing key only where every depth of the chunk is NaN", (
        Edit("softraster/depth_buffer.py", "stored_keys", "if nan is not None and nan.any():",
             "if nan is not None and nan.all():"),
    ), ("tests/test_promises_round8.py::test_a_nan_depth_fails_the_depth_test_beside_finite_ones",)),
    Mutant("row_counts_uint16_at_65536", "a row of 2^16 pixels counted in uint16 (wraps to 0)", (
        Edit("softraster/depth_buffer.py", "KeyBuffer.row_counts", "count_type = np.uint16 if width < (1 << 16) else np.int64",
             "count_type = np.uint16 if width <= (1 << 16) else np.int64"),
    ), ("tests/test_promises_round8.py::test_row_counts_of_a_fully_covered_row_of_65536_pixels",)),
    Mutant("edge_centres_drawn_any", "stages: an edge's centre drawn where any edge passes the fill rule, not all", (
        Edit("softraster/stages.py", "edge_centres", "drawn = np.stack(passes, axis=1)[on].all(axis=1)",
             "drawn = np.stack(passes, axis=1)[on].any(axis=1)"),
    ), ("tests/test_promises_round8.py::test_edge_centres_are_drawn_only_where_every_edge_passes_the_fill_rule",)),
    Mutant("commit_keeps_new_files", "a failed commit of outputs leaves the new files it had renamed into place", (
        Edit("softraster/image_io.py", "OutputSet.commit", "elif not existed:", "elif False:"),
    ), ("tests/test_promises_round8.py::test_a_failed_commit_removes_the_new_files_it_had_renamed_into_place",)),
    Mutant("edge_planes_origin_rint", "the barycentric planes' origin rounded (rint) instead of the pixel centre of corner 0 (floor)", (
        Edit("softraster/interpolate.py", "edge_planes", "np.floor(corner_x[0], out=origin[0])",
             "np.rint(corner_x[0], out=origin[0])"),
    ), ("tests/test_promises_round8.py::test_edge_planes_are_set_up_about_the_centre_of_corner_zeros_pixel",)),
    Mutant("draw_batch_1366", "llvmpipe's draw batches taken as 1366 triangles, not 1365 (4095 vertices)", (
        Edit("softraster/clipping.py", "<module>", "DRAW_BATCH = 1365", "DRAW_BATCH = 1366"),
    ), ("tests/test_draw_pipeline_cull.py",)),
    Mutant("draw_cull_zero_front", "the draw module's cull stage takes a zero float32 area as front facing", (
        Edit("softraster/triangle_setup.py", "keeps_in_draw_pipeline", "return det > 0", "return det >= 0"),
    ), ("tests/test_draw_pipeline_cull.py",)),
    Mutant("draw_batches_one_draw", "every object's faces batched as one draw call (the batches do not restart at an object)", (
        Edit("softraster/pipeline.py", "_render_objects", "setup.format, setup.mode, combined.face_offset[:-1])",
             "setup.format, setup.mode, None)"),
    ), ("tests/test_draw_pipeline_cull.py",)),
    Mutant("draw_cull_skipped", "no second cull of the triangles of a batch with a clipped face", (
        Edit("softraster/triangle_setup.py", "culled_in_draw_batches", "second = np.flatnonzero(clipped.pipeline & keep)",
             "second = np.flatnonzero(clipped.pipeline & False)"),
    ), ("tests/test_draw_pipeline_cull.py",)),
)

GUARD_PLUGIN = '''"""Loaded by tools/mutants.py (pytest -p mutant_guard): the tests must import the mutated copy."""
import os

import pytest


def pytest_configure(config):
    import softraster

    expected = os.environ["MUTANT_PACKAGE"]
    actual = os.path.dirname(os.path.abspath(softraster.__file__))
    if actual != expected:
        raise pytest.UsageError(f"mutant_guard: softraster imported from {actual}, not the copy {expected}")
'''


class ToolError(Exception):
    """A problem of the tool or of its inputs (a pattern not found, a failing baseline): exit 2."""


def _function_spans(tree: ast.Module) -> dict[str, tuple[int, int]]:
    """Qualified name -> (first line, last line) (1-based, inclusive) of every function."""
    spans = {}

    def visit(node, prefix):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                name = prefix + child.name
                spans.setdefault(name, (child.lineno, child.end_lineno))
                visit(child, name + ".")
            elif isinstance(child, ast.ClassDef):
                visit(child, prefix + child.name + ".")

    visit(tree, "")
    return spans


def _module_level_spans(tree: ast.Module) -> list[tuple[int, int]]:
    return [(node.lineno, node.end_lineno) for node in tree.body
            if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef))]


def apply_edit(source: str, edit: Edit) -> str:
    """``source`` with ``edit`` applied inside its function; ToolError if it cannot be located."""
    where = f"{edit.path}: {edit.function}"
    tree = ast.parse(source)
    lines = source.splitlines(keepends=True)
    if edit.function == "<module>":
        spans = _module_level_spans(tree)
    else:
        found = _function_spans(tree).get(edit.function)
        if found is None:
            raise ToolError(f"{where}: no such function (it moved or was renamed: update tools/mutants.py)")
        spans = [found]
    hits = []  # (line index of the span start, span text) of each span holding the pattern
    for first, last in spans:
        text = "".join(lines[first - 1:last])
        hits += [(first, last, text)] * text.count(edit.old)
    if len(hits) != edit.count:
        raise ToolError(f"{where}: the pattern {edit.old!r} occurs {len(hits)} times there, expected {edit.count} "
                        f"(the code moved or changed: update tools/mutants.py)")
    first, last, text = hits[0]
    mutated_text = text.replace(edit.old, edit.new)
    mutated = "".join(lines[:first - 1]) + mutated_text + "".join(lines[last:])
    try:
        ast.parse(mutated)
    except SyntaxError as error:
        raise ToolError(f"{where}: the mutated source does not parse ({error})") from None
    return mutated


def mutated_sources(root: Path, mutant: Mutant) -> dict[str, tuple[str, str]]:
    """{path: (original, mutated)} of the files ``mutant`` changes, read from ``root``."""
    sources: dict[str, tuple[str, str]] = {}
    for edit in mutant.edits:
        path = root / edit.path
        if not path.is_file():
            raise ToolError(f"{edit.path}: no such file (for mutant {mutant.name})")
        original, current = sources.get(edit.path, (path.read_text(),) * 2)
        sources[edit.path] = (original, apply_edit(current, edit))
    return sources


def make_base(folder: Path) -> Path:
    base = folder / "base"
    base.mkdir()
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", ".pytest_cache", ".hypothesis")
    for name in COPIED:
        source = REPO / name
        if source.is_dir():
            shutil.copytree(source, base / name, ignore=ignore)
        elif source.is_file():
            shutil.copy2(source, base / name)
    (base / "mutant_guard.py").write_text(GUARD_PLUGIN)
    # the package compiled once here, so that each copy (copy2 keeps the sources' times, which the
    # .pyc files record) imports it without compiling every module again: 0.8 s a pytest run;
    # the baseline's run adds pytest's rewritten tests. A mutated module's .pyc is removed
    # (drop_bytecode), so that it is compiled from the mutated source.
    compileall.compile_dir(str(base / "softraster"), quiet=1)
    shared = REPO.parent / "shared"  # the meshes and the report, found beside the checkout: beside the copies too
    if shared.is_dir() and not (folder / "shared").exists():
        (folder / "shared").symlink_to(shared, target_is_directory=True)
    return base


def drop_bytecode(source: Path) -> None:
    """Remove the compiled forms of ``source`` (its ``__pycache__/<stem>.*.pyc``, pytest's rewritten
    ones included), so that Python compiles the file as it now reads, whatever its time stamp."""
    for compiled in (source.parent / "__pycache__").glob(f"{source.stem}.*.pyc"):
        compiled.unlink()


def environment(copy: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(copy) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env["MUTANT_PACKAGE"] = str(copy / "softraster")
    env.setdefault("CI", "true")
    meshes = REPO.parent / "shared" / "meshes"
    if not env.get("SOFTRASTER_MESH_PATH") and meshes.is_dir():
        env["SOFTRASTER_MESH_PATH"] = str(meshes)
    env.pop("PYTHONDONTWRITEBYTECODE", None)  # bytecode is written into the copies (temporary): see make_base
    return env


#: Seconds one pytest run may take (the baseline takes 13 to 35).
RUN_TIMEOUT = 600

FAILED_LINE = re.compile(r"^(FAILED|ERROR) (tests/\S+)", re.MULTILINE)  # pytest's summary lines


def run_tests(copy: Path, tests: list[str], stop_at_first: bool = True) -> tuple[int, list[str], str, float]:
    """pytest on ``tests`` in ``copy``: (exit code, failed test ids, output, seconds)."""
    command = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-p", "mutant_guard",
               "-o", "addopts=", "-rfE", "--tb=line", *(["-x"] if stop_at_first else []), *tests]
    start = time.monotonic()
    try:
        result = subprocess.run(command, cwd=copy, env=environment(copy), capture_output=True, text=True,
                                timeout=RUN_TIMEOUT)
    except subprocess.TimeoutExpired:
        raise ToolError(f"pytest in {copy} ran longer than {RUN_TIMEOUT} s (a mutant that hangs?)") from None
    output = result.stdout + result.stderr
    return result.returncode, [m.group(2) for m in FAILED_LINE.finditer(output)], output, time.monotonic() - start


def order(mutant: Mutant) -> list[str]:
    return list(mutant.first) + [test for test in FAST_SUBSET if test not in mutant.first]


@dataclass
class Outcome:
    mutant: Mutant
    caught: bool
    by: str
    seconds: float
    output: str
    failed: int = 0  # failing tests (all of them with --count, else the first)


def run_mutant(base: Path, folder: Path, mutant: Mutant, keep: bool, count: bool = False) -> Outcome:
    copy = folder / mutant.name
    shutil.copytree(base, copy)
    try:
        for path, (_, mutated) in mutated_sources(copy, mutant).items():
            (copy / path).write_text(mutated)
            drop_bytecode(copy / path)
        seconds = 0.0
        if not count:  # its own tests alone first: pytest runs a file given twice in file order, so a
            # first test listed before its whole file (in FAST_SUBSET) would wait for the file's other tests
            code, failed, output, seconds = run_tests(copy, list(mutant.first))
            if code == 1 and failed:
                return Outcome(mutant, True, failed[0], seconds, output, len(failed))
            if code != 0:
                raise ToolError(f"mutant {mutant.name}: pytest exited {code} without a failed test:\n{output[-3000:]}")
        code, failed, output, more = run_tests(copy, order(mutant), stop_at_first=not count)
        seconds += more
        if code == 1 and failed:
            return Outcome(mutant, True, failed[0], seconds, output, len(failed))
        if code == 0:
            return Outcome(mutant, False, "-", seconds, output)
        raise ToolError(f"mutant {mutant.name}: pytest exited {code} without a failed test:\n{output[-3000:]}")
    finally:
        if not keep:
            shutil.rmtree(copy, ignore_errors=True)


def table(outcomes: list[Outcome]) -> str:
    counted = any(outcome.failed > 1 for outcome in outcomes)
    rows = [("mutant", "bug", "where", "caught", "by", *(["failing"] if counted else []), "s")]
    for outcome in outcomes:
        where = ", ".join(sorted({f"{Path(e.path).name}:{e.function}" for e in outcome.mutant.edits}))
        rows.append((outcome.mutant.name, outcome.mutant.bug, where, "yes" if outcome.caught else "NO",
                     outcome.by, *([str(outcome.failed)] if counted else []), f"{outcome.seconds:.1f}"))
    widths = [max(len(row[k]) for row in rows) for k in range(len(rows[0]))]
    lines = ["  ".join(cell.ljust(width) for cell, width in zip(row, widths)).rstrip() for row in rows]
    lines.insert(1, "  ".join("-" * width for width in widths))
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--list", action="store_true", help="list the mutants and where they go")
    parser.add_argument("--show", metavar="NAME", help="print the diff of one mutant against the working tree")
    parser.add_argument("--only", metavar="NAME", action="append", help="run only these mutants (repeatable)")
    parser.add_argument("--jobs", type=int, default=1, help="mutants at a time (default 1)")
    parser.add_argument("--keep", action="store_true", help="keep the temporary copies (their paths are printed)")
    parser.add_argument("--no-baseline", action="store_true", help="skip the run of the fast subset without a mutant")
    parser.add_argument("--count", action="store_true",
                        help="run the whole subset for each mutant (no -x) and count the failing tests (slower)")
    args = parser.parse_args(argv)
    names = {mutant.name for mutant in MUTANTS}
    try:
        unknown = sorted(set(args.only or ()) - names) + ([args.show] if args.show and args.show not in names else [])
        if unknown:
            raise ToolError(f"unknown mutant(s) {', '.join(unknown)}; known: {', '.join(sorted(names))}")
        if args.list:
            for mutant in MUTANTS:
                where = "; ".join(f"{e.path}:{e.function}" for e in mutant.edits)
                print(f"{mutant.name:44s} {mutant.bug}  [{where}]")
            return 0
        for mutant in MUTANTS:  # every pattern located before anything runs: a moved one fails at once
            mutated_sources(REPO, mutant)
        if args.show:
            mutant = next(m for m in MUTANTS if m.name == args.show)
            for path, (original, mutated) in mutated_sources(REPO, mutant).items():
                sys.stdout.writelines(difflib.unified_diff(original.splitlines(True), mutated.splitlines(True),
                                                           f"a/{path}", f"b/{path}"))
            return 0
        selected = [mutant for mutant in MUTANTS if not args.only or mutant.name in args.only]
        folder = Path(tempfile.mkdtemp(prefix="softraster-mutants-"))
        started = time.monotonic()
        try:
            base = make_base(folder)
            if not args.no_baseline:
                code, failed, output, seconds = run_tests(base, list(FAST_SUBSET), stop_at_first=False)
                if code != 0:
                    raise ToolError(f"the fast subset fails WITHOUT a mutant (exit {code}; {failed[:5]}): fix that "
                                    f"first\n{output[-3000:]}")
                print(f"baseline: the fast subset passes without a mutant ({seconds:.1f} s)", flush=True)
            with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
                futures = [pool.submit(run_mutant, base, folder, mutant, args.keep, args.count) for mutant in selected]
                outcomes = []
                for future in futures:
                    outcome = future.result()
                    outcomes.append(outcome)
                    print(f"  {outcome.mutant.name}: {'caught by ' + outcome.by if outcome.caught else 'SURVIVED'} "
                          f"({outcome.seconds:.1f} s)", flush=True)
        finally:
            if args.keep:
                print(f"copies kept in {folder}")
            else:
                shutil.rmtree(folder, ignore_errors=True)
    except ToolError as error:
        print(f"mutants: error: {error}", file=sys.stderr)
        return 2
    print()
    print(table(outcomes))
    survived = [outcome.mutant.name for outcome in outcomes if not outcome.caught]
    print(f"\n{len(outcomes) - len(survived)} of {len(outcomes)} mutants caught in {time.monotonic() - started:.0f} s"
          + (f"; SURVIVED: {', '.join(survived)} (add a test that catches each)" if survived else ""))
    return 1 if survived else 0


if __name__ == "__main__":
    sys.exit(main())
