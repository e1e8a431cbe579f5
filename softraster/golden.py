"""Golden images: reference renders stored with a manifest, and the checks against them.

A golden folder ``DIR`` holds, per scene, an 8-bit PNG and an ``.npz`` of the float arrays, and
one ``DIR/manifest.json`` that says what made them (see docs/golden.md for the format)::

    DIR/manifest.json                  written last, atomically: the only file that is ever replaced
    DIR/<name>.<sha256[:16]>.png       8-bit colour, GL's unorm conversion (image_io.to_unorm8)
    DIR/<name>.<sha256[:16]>.npz       color, depth, triangle_id, bary as rendered

This module is the front: every name below is importable from ``softraster.golden``. The work is
done in one module per responsibility, each readable alone:

    golden_store      the folder on disk: manifest, content-addressed output files, stored
                      arrays, locking and cleanup, scene sources
    golden_tasks      where tasks run: ProcessExecutor (this machine), task_executor (or a Dask
                      cluster, golden_cluster), run_tasks
    golden_generate   ``golden generate``: render the scenes and store them (generate)
    golden_check      ``golden check``: re-render, compare with the stored arrays, report
    golden_images     comparing any two images (``golden compare``, softraster.testing)

Comparisons reuse softraster.compare (:func:`~softraster.compare.compare_framebuffers`, the
tolerance check :func:`~softraster.compare.tolerance_failures`, the tolerance profiles
:data:`~softraster.compare.TOLERANCE_PROFILES` and :func:`~softraster.compare.parse_tolerances`,
:func:`~softraster.compare.heat_map`, :func:`~softraster.compare.json_ready`). Scene sources are
scene files and folders of them (:func:`find_scene_files`); a figure file gives one golden per
panel (:func:`softraster.compare.scene_file_scenes`), named ``<figure>#<k>``.
"""

# ruff: noqa: F401  (re-exports)
from .compare import (COVERAGE_MISMATCH_COLOR, DEFAULT_TOLERANCE, MAX_PIXELS_IN_JSON, TOLERANCE_PROFILES, bound_rule,
                      checked_bound, checked_scale, checked_tolerances, compare_framebuffers, heat_map,
                      image_framebuffer, json_ready, metric_keys, parse_tolerances, scene_file_scenes,
                      tolerance_failures)
from .figures import slug
from .golden_check import (CHANGE_VALUE_CHARS, CheckReport, check, default_tolerances, entry_scene,
                           parameter_changes, scene_line, ssim_text)
from .golden_generate import GenerateResult, generate, render_golden
from .golden_images import (Comparable, Comparison, as_comparable, checked_image_bounds, compare, image_failures,
                            levels_text, save_heat_map)
from .golden_store import (ARRAY_NAMES, BACKENDS, FORMAT_VERSION, MANIFEST_FORMAT, MANIFEST_NAME, NAME_DIGITS,
                           OUTPUT_PATTERN, READABLE_FORMAT_VERSIONS, TEMP_PATTERN, find_scene_files, folder_lock,
                           framebuffer_from_arrays, golden_file, load_arrays, load_scenes, manifest_bytes,
                           manifest_path, output_file_name, prepare_folder, read_manifest, remove_new_folders,
                           remove_unreferenced, sha256_bytes)
from .golden_tasks import ProcessExecutor, run_tasks, task_executor
from .image_io import ZIP_DATE_TIME, npz_bytes, png_bytes
