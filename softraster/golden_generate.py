"""``softraster golden generate``: render every scene of the sources and store the goldens.

Output files are *content-addressed* (the 16 hex digits in a name are the start of the file's own
sha256), so a regeneration never overwrites a file the current manifest points to: it writes the
new files beside the old ones, replaces the manifest in one rename (:func:`generate`), and only
then removes the files no manifest points to. A crash or Ctrl-C at any moment leaves the previous
manifest and every file it names intact. Everything written is deterministic and does not depend
on ``jobs`` (PNGs without a time chunk, .npz with a fixed entry date, sorted JSON).
"""

from __future__ import annotations

import contextlib
import os
import warnings
from dataclasses import dataclass, field

import numpy as np

from .conventions import checked_flag
from .errors import GoldenError, ParameterError, SoftrasterWarning
from .framebuffer import Framebuffer
from .golden_store import (BACKENDS, MANIFEST_NAME, find_scene_files, folder_lock, fsync_folder, json_parameters,
                           load_scenes, manifest_bytes, output_file_name, path_in_manifest, prepare_folder, read_manifest,
                           remove_unreferenced, removes_new_empty_folder, sha256_bytes)
from .golden_tasks import run_tasks, task_executor
from .image_io import atomic_write, npz_bytes, png_bytes
from .pipeline import warn_if_precision_unused
from .scene import Scene, checked_scene, file_digest
from .version import __version__
from .workers import give_threads_warning


@dataclass(frozen=True)
class GenerateResult:
    """What :func:`generate` did: the ``folder``, its ``manifest`` path, the manifest ``entries``
    (sorted by name), the files ``written`` and ``removed`` (names in the folder)."""

    folder: str
    manifest: str
    entries: list
    written: list = field(default_factory=list)
    removed: list = field(default_factory=list)


def _write_output(folder: str, name: str, data: bytes, digest: str) -> bool:
    """Write ``data`` to folder/name atomically unless that file already holds it; whether it wrote."""
    path = os.path.join(folder, name)
    with contextlib.suppress(OSError):
        if os.path.getsize(path) == len(data) and file_digest(path) == digest:
            return False
    with atomic_write(path) as stream:  # the permissions of a plain new file, as committed files should have
        stream.write(data)
    return True


def render_golden(scene: Scene, backend: str = "numpy") -> tuple[Framebuffer, list[str]]:
    """Render ``scene`` for a golden; returns the Framebuffer and the SoftrasterWarnings' messages."""
    checked_scene(scene)
    give_threads_warning()  # the process's, not this scene's: given as it is, not recorded
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", SoftrasterWarning)
        warn_if_precision_unused(scene.precision, backend, scene.shading)  # a GL golden of a float64 scene: said in its entry
        framebuffer = scene.render(backend=backend)
    messages = sorted({str(w.message) for w in caught if issubclass(w.category, SoftrasterWarning)})
    for warning in caught:
        if not issubclass(warning.category, SoftrasterWarning):
            warnings.warn_explicit(warning.message, warning.category, warning.filename, warning.lineno)
    return framebuffer, messages


def _generate_one(task: dict) -> dict:
    """Render one scene and encode its PNG and npz (worker function: it writes nothing). Returns
    its manifest entry and ``files`` [(name, bytes, sha256)], which :func:`_store_outputs` writes
    in the calling process."""
    scene, backend = task["scene"], task["backend"]
    framebuffer, messages = render_golden(scene, backend)
    outputs, files = {}, []
    for kind, data in (("png", png_bytes(framebuffer.color)), ("npz", npz_bytes(framebuffer.arrays()))):
        digest = sha256_bytes(data)
        name = output_file_name(scene.name, digest, kind)
        files.append((name, data, digest))
        outputs[kind] = {"file": name, "sha256": digest, "bytes": len(data)}
    info = framebuffer.info
    entry = {
        "name": scene.name,
        "scene_file": task["scene_file"],
        "scene_sha256": task["scene_sha256"],
        "backend": backend,
        "renderer": str(info.get("renderer", backend)),
        "softraster_version": __version__,
        "parameters": json_parameters(scene),
        "outputs": outputs,
        "covered_pixels": int(np.count_nonzero(framebuffer.coverage)),
        "warnings": messages,
    }
    if task.get("label") is not None:  # a figure panel: its caption (check finds it by name)
        entry["label"] = task["label"]
    if backend == "gl":
        entry["gl"] = {"version": str(info.get("gl_version", "")), "vendor": str(info.get("gl_vendor", "")),
                       "mode": str(info.get("mode", ""))}
    return {"entry": entry, "files": files}


def _store_outputs(folder: str, result: dict) -> dict:
    """Write the files of a :func:`_generate_one` result into ``folder`` (content-addressed, each
    atomically, skipping a file that already holds them); its entry and the names ``written``."""
    written = [name for name, data, digest in result["files"] if _write_output(folder, name, data, digest)]
    return {"entry": result["entry"], "written": written}


@removes_new_empty_folder
def generate(sources, out, *, backend: str = "numpy", jobs: int = 1, merge: bool = False, force: bool = False,
             progress=None, scheduler: str | None = None, executor=None) -> GenerateResult:
    """Render every scene of ``sources`` (scene files or folders of them; a figure file: each of its
    panels, see :func:`load_scenes`) into the golden folder ``out``.

    Writes each scene's PNG and npz under content-addressed names, then the manifest (last, in one
    rename), then removes the files no longer referenced. ``merge``: keep the entries of the
    existing manifest for scenes not rendered now. An existing manifest that cannot be read (or
    is of an incompatible version) is an error unless ``force``, which replaces it.

    The scenes render on ``jobs`` processes, or on the Dask cluster of ``scheduler`` (see
    :func:`task_executor`), or on an open ``executor`` (:func:`task_executor`'s); the bytes written
    are the same on all of them. Only this process writes into ``out``.
    """
    if backend not in BACKENDS:
        raise ParameterError("backend", "'numpy' or 'gl'", backend)
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ParameterError("jobs", "an integer >= 1", jobs)
    merge, force = checked_flag("merge", merge), checked_flag("force", force)  # merge="no" would merge
    if executor is None and scheduler is not None:  # connect first: an unreachable scheduler writes nothing
        with task_executor(jobs, scheduler) as executor:
            return generate(sources, out, backend=backend, merge=merge, force=force, progress=progress,
                            executor=executor)
    loaded = load_scenes(find_scene_files(sources))
    folder = prepare_folder(out)
    with folder_lock(folder, exclusive=True):
        previous = None
        if os.path.exists(os.path.join(folder, MANIFEST_NAME)):
            try:
                previous = read_manifest(folder)
            except GoldenError as error:
                if not force:
                    raise GoldenError(f"{error} (the folder's current goldens; pass --force / force=True to "
                                      f"replace them)") from None
        tasks = [{"scene": scene, "label": label, "backend": backend,
                  "scene_file": path_in_manifest(path, folder), "scene_sha256": digest}
                 for path, digest, scene, label in loaded]
        results = run_tasks(_generate_one, tasks, jobs, progress, [scene.name for _, _, scene, _ in loaded],
                            executor=executor, finish=lambda index, result: _store_outputs(folder, result))
        entries = {result["entry"]["name"]: result["entry"] for result in results}
        if merge and previous is not None:
            for entry in previous["scenes"]:
                entries.setdefault(entry["name"], entry)
        ordered = sorted(entries.values(), key=lambda e: e["name"])
        data = manifest_bytes(ordered)
        path = os.path.join(folder, MANIFEST_NAME)
        with atomic_write(path) as stream:
            stream.write(data)
        fsync_folder(folder)
        removed = remove_unreferenced(folder, ordered, previous)
        written = sorted(name for result in results for name in result["written"])
    return GenerateResult(folder=folder, manifest=path, entries=ordered, written=written, removed=removed)
