"""``softraster golden check``: re-render every scene of a manifest, compare with the stored
arrays and report.

:func:`check` returns a :class:`CheckReport`: per scene the metrics of
:func:`softraster.compare.compare_framebuffers`, the tolerances exceeded, parameters changed
since the golden was made (:func:`parameter_changes`) and anything wrong with the stored files;
:func:`scene_line` and :func:`ssim_text` are its text. Tolerance profiles and specs:
:data:`softraster.compare.TOLERANCE_PROFILES`, :func:`softraster.compare.parse_tolerances`.
"""

from __future__ import annotations

import io
import json
import os
import re
import zipfile
from dataclasses import dataclass

import numpy as np

from .compare import (DEFAULT_TOLERANCE, MAX_PIXELS_IN_JSON, TOLERANCE_PROFILES, checked_tolerances, compare_framebuffers,
                      json_ready, reported_metrics, scene_allowances, scene_file_scenes, summary,
                      tolerance_failures)
from .errors import GLUnavailableError, GoldenError, ParameterError, SceneError, SoftrasterError
from .files import irregular_file
from .framebuffer import Framebuffer
from .image_io import read_png, to_unorm8
from . import gl
from .golden_generate import render_golden
from .golden_store import (BACKENDS, folder_lock, framebuffer_from_arrays, json_parameters, load_arrays,
                           manifest_path, read_manifest, scene_file_path, sha256_bytes)
from .golden_tasks import run_tasks, task_executor
from .scene import OPTIONAL_PARAMETERS, Scene, file_digest
from .version import __version__


@dataclass(frozen=True)
class CheckReport:
    """What :func:`check` found: ``scenes`` (one dict per manifest entry, manifest order: name,
    scene_file, backend, renderer, passed, failures [{kind, message}], metrics or None),
    the manifest's ``format_version`` and ``made_by`` (softraster version), the ``tolerances``."""

    folder: str
    format_version: int
    made_by: str
    tolerances: dict
    scenes: list

    @property
    def passed(self) -> bool:
        return all(scene["passed"] for scene in self.scenes)

    @property
    def failed(self) -> list:
        return [scene for scene in self.scenes if not scene["passed"]]

    def to_json(self) -> dict:
        return json_ready({
            "folder": self.folder, "format_version": self.format_version, "made_by": self.made_by,
            "checked_by": __version__, "tolerances": self.tolerances, "passed": self.passed,
            "summary": {"scenes": len(self.scenes), "passed": len(self.scenes) - len(self.failed),
                        "failed": len(self.failed)},
            # metrics that were not measured (no pixel shows the same face in both) are null
            "scenes": [{**scene, "metrics": None if scene.get("metrics") is None else reported_metrics(scene["metrics"])}
                       for scene in self.scenes],
        }, MAX_PIXELS_IN_JSON)


def _flatten(value, path: str = "") -> dict:
    """{path: leaf value} of nested dicts and lists: 'camera.eye[2]', 'lights[0].color[1]'."""
    if isinstance(value, dict) and value:
        flat = {}
        for key, item in value.items():
            flat.update(_flatten(item, f"{path}.{key}" if path else str(key)))
        return flat
    if isinstance(value, list) and value:
        flat = {}
        for index, item in enumerate(value):
            flat.update(_flatten(item, f"{path}[{index}]"))
        return flat
    return {path: value}


#: Characters of a value shown in a parameter change before it is cut (with its length said).
CHANGE_VALUE_CHARS = 160


def parameter_changes(stored: dict, current: dict) -> list[str]:
    """'path: stored -> current' for every render parameter that differs: the full path of the
    leaf that changed (``lights[0].position[1]``, ``mesh``) and both values, sorted by path;
    a list that changed length is one change of the whole list. An absent optional parameter
    (:data:`softraster.scene.OPTIONAL_PARAMETERS`) is its default on either side."""
    for name, side in (("stored", stored), ("current", current)):
        if not isinstance(side, dict):
            raise ParameterError(name, "a dict of render parameters (Scene.parameters())", type(side).__name__)
    stored, current = ({**OPTIONAL_PARAMETERS, **side} for side in (stored, current))
    try:
        old, new = _flatten(stored), _flatten(current)
    except RecursionError:  # a manifest's JSON is refused deeper than this already (json's own limit)
        raise ParameterError("stored", "render parameters nested a few levels deep, as Scene.parameters() gives them",
                             "parameters nested deeper than Python's recursion limit") from None
    absent = _ABSENT
    changes, whole_lists = [], set()
    for key in sorted(set(old) | set(new)):
        before, after = old.get(key, absent), new.get(key, absent)
        if before == after:
            continue
        if before is absent or after is absent:  # a list or table that grew or shrank: show it whole
            top = re.split(r"\[\d+\]", key, maxsplit=1)[0] if "[" in key else key.rsplit(".", 1)[0]
            if top and top != key:
                if top not in whole_lists:
                    whole_lists.add(top)
                    changes.append(f"{top}: {_shown(_lookup(stored, top))} -> {_shown(_lookup(current, top))}")
                continue
        changes.append(f"{key}: {_shown(before)} -> {_shown(after)}")
    return changes


def _lookup(data, path: str):
    value = data
    for part in re.findall(r"[^.\[\]]+|\[\d+\]", path):
        try:
            value = value[int(part[1:-1])] if part.startswith("[") else value[part]
        except (KeyError, IndexError, TypeError, ValueError):
            return "<absent>"
    return value


#: A key one side of a comparison lacks.
_ABSENT = object()


def _shown(value) -> str:
    if value is _ABSENT or (isinstance(value, str) and value == "<absent>"):
        return "<absent>"
    text = value if isinstance(value, str) else json.dumps(value, sort_keys=True, default=repr)
    if len(text) <= CHANGE_VALUE_CHARS:
        return text
    return f"{text[:CHANGE_VALUE_CHARS - 20]}...{text[-12:]} ({len(text)} characters)"


def entry_scene(scene_file: str, name: str, scenes: list | None = None) -> Scene:
    """The scene of a manifest entry: the scene of a plain scene file, or the panel named ``name``
    of a figure file (SceneError when the figure has no such panel any more). scenes: the file's
    :func:`softraster.compare.scene_file_scenes`, when loaded already (None: load it)."""
    if scenes is None:
        scenes = scene_file_scenes(scene_file)
    if len(scenes) == 1 and scenes[0][0] is None:
        return scenes[0][1]
    for _, scene in scenes:
        if scene.name == name:
            return scene
    names = ", ".join(scene.name for _, scene in scenes)
    raise SceneError(f"{scene_file}: a figure file without the panel '{name}' (its panels: {names})")


def _check_one(task: dict) -> dict:
    """Check one manifest entry (worker function): scene file, stored outputs, re-render, metrics."""
    entry, folder, tolerances = task["entry"], task["folder"], task["tolerances"]
    backend = task["backend"] or entry["backend"]
    failures = []

    def fail(kind, message):
        failures.append({"kind": kind, "message": message})

    result = {"name": entry["name"], "scene_file": entry["scene_file"], "backend": backend,
              "renderer": entry["renderer"], "passed": False, "failures": failures, "metrics": None}
    scene_path = scene_file_path(entry["scene_file"], folder)
    scene = None
    if not os.path.isfile(scene_path):
        fail("scene_missing", f"scene file {_not_a_file(scene_path)}: {scene_path}")
    else:
        digest = file_digest(scene_path)
        if digest != entry["scene_sha256"]:
            fail("scene_changed", f"scene file changed: {scene_path} (sha256 {entry['scene_sha256'][:12]}... in the "
                                  f"manifest, {digest[:12]}... now)")
        if task.get("scene") is not None:  # loaded by check(), once per scene file
            scene = task["scene"]
        elif task.get("scene_error") is not None:
            fail("scene_error", f"scene cannot be loaded: {task['scene_error']}")
        else:
            try:
                scene = entry_scene(scene_path, entry["name"])
            except SoftrasterError as error:
                fail("scene_error", f"scene cannot be loaded: {error}")
    stored, png_path = None, None
    for kind in ("png", "npz"):
        output = entry["outputs"][kind]
        path = os.path.join(folder, output["file"])
        if not os.path.isfile(path):
            fail("output_missing", f"stored output {_not_a_file(path)}: {path}")
            continue
        digest = file_digest(path)
        if digest != output["sha256"]:
            fail("output_changed", f"stored output changed: {path} (sha256 {digest[:12]}..., the manifest says "
                                   f"{output['sha256'][:12]}...)")
            continue
        size = os.path.getsize(path)
        if size != output["bytes"]:  # the right file, its record edited by hand
            fail("output_mismatch", f"stored output {path}: {size} bytes, the manifest says {output['bytes']}")
        if kind == "png":
            png_path = path
        else:
            try:
                stored = framebuffer_from_arrays(load_arrays(path), path)
            except GoldenError as error:
                fail("output_corrupt", str(error))
    if stored is not None and png_path is not None:  # the PNG is the .npz's colour in 8 bits (as generated)
        problem = png_disagreement(png_path, stored)
        if problem:
            fail("output_mismatch", problem)
    covered = None if stored is None else int(np.count_nonzero(stored.coverage))
    if covered is not None and covered != entry["covered_pixels"]:
        fail("output_mismatch", f"stored arrays cover {covered} pixels, the manifest says {entry['covered_pixels']}")
    if scene is not None:
        changes = parameter_changes(entry["parameters"], json_parameters(scene))
        if changes:
            shown = "; ".join(changes[:6]) + (f"; ... ({len(changes)} in all)" if len(changes) > 6 else "")
            fail("parameters_changed", f"render parameters changed: {shown}")
        if stored is not None:
            try:
                measured = _measured(task, scene, backend, stored)  # re-render and compare
            except GLUnavailableError as error:
                fail("render_error", f"cannot render with backend {backend}: {error}")
            except SoftrasterError as error:
                fail("render_error", f"render failed: {error}")
            else:
                if measured["metrics"] is None:
                    size = measured["size"]
                    fail("size_changed", f"size {size[0]}x{size[1]}, the golden is "
                                         f"{stored.size[0]}x{stored.size[1]}")
                else:
                    metrics = measured["metrics"]
                    result["metrics"] = metrics  # as measured; CheckReport.to_json makes it JSON
                    result["renderer"] = measured["renderer"] or result["renderer"]
                    if task.get("allowances"):  # the default "full" profile: this scene's room too
                        tolerances = scene_allowances(tolerances, scene, "full")
                        if tolerances != task["tolerances"]:
                            result["tolerances"] = tolerances
                    for line in tolerance_failures(metrics, tolerances=tolerances):
                        fail("tolerance", line)
    result["passed"] = not failures
    return result


def _not_a_file(path: str) -> str:
    """Why ``path`` (not a regular file) cannot be read as one, for a check's failure line
    (:func:`softraster.files.irregular_file`'s phrase, or a folder's, or "missing")."""
    if os.path.isdir(path):
        return "is a folder, not a file"
    return irregular_file(path) or "missing"


def png_disagreement(path: str, stored: Framebuffer) -> str | None:
    """Why the stored PNG ``path`` is not the stored arrays' colour in 8 bits (GL's unorm conversion,
    :func:`softraster.image_io.to_unorm8`, as generation writes it), or None when it is: a manifest
    whose entries were swapped by hand, each file with its own sha256, is caught here."""
    try:
        image = read_png(path)
    except SoftrasterError as error:
        return f"stored PNG unreadable: {error}"
    expected = to_unorm8(stored.color)
    if image.shape != expected.shape:
        return (f"stored PNG {path} is {image.shape[1]}x{image.shape[0]} with {image.shape[2]} channel(s), but the "
                f"stored arrays' colour is {expected.shape[1]}x{expected.shape[0]} RGBA: not the same golden")
    differing = int(np.any(image != expected, axis=2).sum())
    if differing:
        return (f"stored PNG {path} differs from the stored arrays' colour at {differing} of {image.shape[0] * image.shape[1]} "
                "pixels: not the same golden (the manifest edited by hand?)")
    return None


def _entry_scenes(entries, folder: str) -> list[tuple[Scene | None, str | None]]:
    """(Scene, None) or (None, why it cannot be loaded) per manifest entry, loading each scene file
    once (the entries of a figure's panels share their file); (None, None) for a missing file."""
    files, result = {}, []
    for entry in entries:
        path = scene_file_path(entry["scene_file"], folder)
        if path not in files:
            try:
                files[path] = scene_file_scenes(path) if os.path.isfile(path) else None
            except SoftrasterError as error:
                files[path] = error
        scenes = files[path]
        if scenes is None or isinstance(scenes, SoftrasterError):
            result.append((None, None if scenes is None else str(scenes)))
            continue
        try:
            result.append((entry_scene(path, entry["name"], scenes), None))
        except SoftrasterError as error:
            result.append((None, str(error)))
    return result


def _measure(scene: Scene, backend: str, stored: Framebuffer) -> dict:
    """Re-render ``scene`` and compare with the ``stored`` Framebuffer: {size (W, H) of the render,
    renderer (None when the backend names none), metrics (compare_framebuffers(stored, fresh);
    None when the sizes differ)}."""
    fresh, _ = render_golden(scene, backend)
    renderer = fresh.info.get("renderer")
    metrics = compare_framebuffers(stored, fresh) if fresh.depth.shape == stored.depth.shape else None
    return {"size": fresh.size, "renderer": None if renderer is None else str(renderer), "metrics": metrics}


def _measured(task: dict, scene: Scene, backend: str, stored: Framebuffer) -> dict:
    """The check's :func:`_measure` of ``scene`` against ``stored``: the one a cluster worker made
    (``task["measured"]``, from :func:`_check_measure`; its softraster error is raised here), or,
    without one, made here."""
    measured = task.get("measured")
    if measured is None:
        return _measure(scene, backend, stored)
    if isinstance(measured, BaseException):
        raise measured
    return measured


def _stored_npz(folder: str, entry: dict) -> bytes | None:
    """The bytes of an entry's stored .npz when the file holds what the manifest says (else None),
    for a cluster worker, which cannot read the folder."""
    output = entry["outputs"]["npz"]
    try:
        with open(os.path.join(folder, output["file"]), "rb") as handle:
            data = handle.read()
    except OSError:
        return None
    return data if sha256_bytes(data) == output["sha256"] else None


def _check_measure(task: dict):
    """A cluster worker's part of a check: decode the stored arrays the client sent
    (``task["stored_npz"]``), re-render and compare (:func:`_measure`). None without a scene or
    stored arrays (the client's own reading of the folder reports why); a softraster error is
    returned, not raised."""
    if task["scene"] is None or task.get("stored_npz") is None:
        return None
    try:
        with np.load(io.BytesIO(task["stored_npz"]), allow_pickle=False) as archive:
            arrays = {name: archive[name] for name in archive.files}
        stored = framebuffer_from_arrays(arrays, task["entry"]["outputs"]["npz"]["file"])
        return _measure(task["scene"], task["backend"] or task["entry"]["backend"], stored)
    except SoftrasterError as error:
        return error
    except (OSError, ValueError, zipfile.BadZipFile, EOFError):
        return None


def _cluster_check(tasks: list, folder: str):
    """The function and finish of :func:`run_tasks` for a check on a cluster: each task takes its
    stored arrays' bytes to the worker, which re-renders and compares; here, :func:`_check_one`
    reads the folder and uses the worker's measurement."""
    for task in tasks:
        task["stored_npz"] = _stored_npz(folder, task["entry"]) if task["scene"] is not None else None

    def finish(index: int, measured) -> dict:
        tasks[index] = {**tasks[index], "stored_npz": None}  # sent: not kept for the rest of the run
        return _check_one({**tasks[index], "measured": measured})

    return _check_measure, finish


def check(folder, *, tolerances: dict | None = None, backend: str | None = None, jobs: int = 1,
          progress=None, scheduler: str | None = None, executor=None) -> CheckReport:
    """Re-render every scene of the golden folder's manifest and compare with the stored arrays.

    tolerances: bounds on compare_framebuffers' metrics (default: :func:`default_tolerances`,
    "exact" when numpy makes and renders every golden, else "full" with each scene's room,
    :func:`softraster.compare.scene_allowances`; see :func:`parse_tolerances`); backend: render with this backend instead of the one each
    golden was made with. A broken manifest raises GoldenError; everything wrong with one scene
    (missing or changed scene file, changed parameters, a stored file whose sha256 does not match,
    a tolerance exceeded) is a failure of that scene in the report.

    The scenes render on ``jobs`` processes, on the Dask cluster of ``scheduler`` or on an open
    ``executor`` (see :func:`task_executor`); on a cluster this process reads the folder and sends
    each worker the scene's parameters and the stored arrays, which the worker renders and compares.
    """
    if backend is not None and backend not in BACKENDS:
        raise ParameterError("backend", "'numpy' or 'gl'", backend)
    if tolerances is not None:  # bad bounds are bad input, found before anything is read or rendered
        checked_tolerances(tolerances)
    if executor is None and scheduler is not None:
        with task_executor(jobs, scheduler) as executor:
            return check(folder, tolerances=tolerances, backend=backend, progress=progress, executor=executor)
    folder = os.path.dirname(manifest_path(folder)) or "."
    with folder_lock(folder, exclusive=False):
        manifest = read_manifest(folder)
        allowances = tolerances is None and uses_gl(backend, manifest["scenes"])  # each scene's room, as compare's
        if tolerances is None:
            tolerances = default_tolerances(backend, manifest["scenes"])
        tolerances = dict(tolerances)
        if any((backend or entry["backend"]) == "gl" for entry in manifest["scenes"]):
            gl.gl_context()  # no OpenGL is bad input (GLUnavailableError), as for softraster compare
        tasks = [{"entry": entry, "folder": folder, "tolerances": tolerances, "backend": backend, "scene": scene,
                  "scene_error": error, "allowances": allowances}
                 for entry, (scene, error) in zip(manifest["scenes"], _entry_scenes(manifest["scenes"], folder))]
        function, finish = _check_one, None
        if executor is not None and not executor.shares_files:  # workers render and compare; the folder is read here
            function, finish = _cluster_check(tasks, folder)
        results = run_tasks(function, tasks, jobs, progress, [e["name"] for e in manifest["scenes"]],
                            executor=executor, finish=finish)
    return CheckReport(folder=folder, format_version=manifest["format_version"],
                       made_by=str(manifest.get("softraster_version", "?")), tolerances=tolerances, scenes=results)


def uses_gl(backend: str | None, entries) -> bool:
    """Whether a check renders any golden with OpenGL (``backend="gl"``, or goldens made with GL
    re-rendered by their own backend) or checks GL-made goldens."""
    return backend == "gl" or any(entry.get("backend") == "gl" for entry in entries)


def default_tolerances(backend: str | None, entries) -> dict:
    """The tolerances of a check given none: :data:`DEFAULT_TOLERANCE` ("exact") when every
    golden is made and re-rendered by numpy; the "full" profile (numpy against llvmpipe, issue 4)
    when OpenGL made or renders any (:func:`uses_gl`), whose output depends on the driver and its
    version. Each scene then also gets its own room against another backend
    (:func:`softraster.compare.scene_allowances`: a unorm buffer's one code of depth, predicted
    z-fighting), as ``softraster compare`` gives it; tolerances given to :func:`check` are taken as they are."""
    return dict(TOLERANCE_PROFILES["full" if uses_gl(backend, entries) else DEFAULT_TOLERANCE])


def ssim_text(metrics: dict) -> str:
    """'SSIM 0.999812', or why it is n/a: scikit-image missing (and how to install it), or an
    image too small for its 7 x 7 window."""
    ssim = metrics.get("ssim")
    if ssim is not None:
        return f"SSIM {ssim:.6f}"
    import importlib.util

    if importlib.util.find_spec("skimage") is None:
        return "SSIM n/a (needs scikit-image: pip install scikit-image)"
    return "SSIM n/a (image too small for SSIM's 7x7 window)"


def scene_line(result: dict) -> str:
    """One line for a checked scene: PASS/FAIL, the name, the renderer, the metrics
    (softraster.compare.summary), the failures."""
    status = "PASS" if result["passed"] else "FAIL"
    text = f"{status}  {result['name']}  [{result['backend']}: {result['renderer']}]"
    if result["metrics"] is not None:
        text += "  " + summary(result["metrics"])
    if result.get("tolerances"):  # this scene's own room (the default full profile, loosened)
        text += "  (this scene's bounds: " + ", ".join(f"{k}={v:.6g}" for k, v in sorted(result["tolerances"].items())) + ")"
    if result["failures"]:
        text += "  -- " + "; ".join(f["message"] for f in result["failures"])
    return text
