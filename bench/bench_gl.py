"""softraster against Mesa llvmpipe in the same run: time per frame and the ratio, per scene and shading.

    python bench/bench_gl.py [--repeat 3] [--json bench/results/gl.json] [--only icosphere,spot] [--shadings depth]
    python bench/bench_gl.py --worker --threads 1|default [--repeat 3] [--only ...]   (internal)

llvmpipe reads LP_NUM_THREADS when its screen (the GL context) is created, so each llvmpipe
configuration runs in its own subprocess (``--worker``), which prints its timings as JSON:
``--threads 1`` with LP_NUM_THREADS=1, ``--threads default`` with LP_NUM_THREADS unset (llvmpipe
then uses one rasterizer thread per CPU). The numpy side runs in the parent, before the workers;
nothing runs concurrently.

What is timed (wall clock, time.perf_counter; best of --repeat frames after one untimed warm-up
frame of each scene and shading, on both sides):

* softraster: ``Scene.render()`` = :func:`softraster.render` with the numpy backend, the whole
  frame: vertex stage, clipping, triangle setup, rasterization, depth test, interpolation,
  shading, the Framebuffer (colour, depth, triangle id, barycentrics).
* llvmpipe frame: ``Scene.render(backend="gl", mode="full")`` = :func:`softraster.gl.render_gl`,
  the whole frame as a softraster user gets it: numpy's vertex_output (the clip coordinates it
  checks for non-finite faces), expanding the faces into unindexed per-corner arrays, buffer
  upload, uniforms, clear, the draw call (GL's vertex shader transforms: input mode "full"),
  and the readback of all five render targets (colour RGBA32F, gl_FragCoord.z R32F, primitive id
  R32I, barycentrics RGBA32F, depth DEPTH_COMPONENT32F; moderngl Texture.read), which waits for
  the rasterizer, into a Framebuffer.
* llvmpipe draw: a second, instrumented frame (same scene): from the start of
  softraster.gl.renderer.draw (buffer upload, VAO, clear, draw call) to the return of glFinish,
  plus the readback of the colour target alone. No numpy vertex stage, no other target.

ratio = softraster time / llvmpipe time (how many times slower softraster is). A measurement,
not a test: nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
import warnings
from dataclasses import dataclass

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
SCENES = os.path.join(REPO, "scenes")

#: The shadings of the mesh cases (issue 4: depth, phong and flat at least).
MESH_SHADINGS = ("depth", "gouraud", "phong", "flat")
#: The shadings of the scene-file cases, besides the scene's own.
SCENE_SHADINGS = ("depth", "phong", "flat")
#: llvmpipe configurations: name -> LP_NUM_THREADS (None: unset, llvmpipe's default).
THREADS = {"1": "1", "default": None}


@dataclass(frozen=True)
class Case:
    """A benchmark scene: ``name``, how to make its Scene, its shadings."""

    name: str
    make: object  # () -> Scene
    shadings: tuple


def _mesh_scene(name: str, mesh_factory, camera, size=(1024, 1024)):
    def make():
        from softraster.scene import MeshSpec, Scene

        return Scene(mesh=mesh_factory(), mesh_spec=MeshSpec(builtin=name), camera=camera, size=size, name=name)

    return make


def _mesh_file(name: str, normalize: bool):
    def load():
        import softraster as sr
        from softraster.scene import find_mesh_file

        mesh = sr.load_mesh(find_mesh_file(name, None))
        return mesh.normalized() if normalize else mesh

    return load


def _scene_file(file_name: str):
    loaded = []  # the Scene, loaded once: cases() reads its shading, the runs render it

    def make():
        from softraster.scene import load_scene

        if not loaded:
            loaded.append(load_scene(os.path.join(SCENES, file_name)))
        return loaded[0]

    return make


def cases() -> list[Case]:
    """The representative subset: the 327,680-triangle icosphere, Spot and Suzanne at 1024 x 1024,
    and four scene files of scenes/ at their own sizes."""
    import softraster as sr

    cases = [
        Case("icosphere(7)", _mesh_scene("icosphere(7)", lambda: sr.primitives.icosphere(7), sr.Camera(eye=(0, 0, 3))),
             MESH_SHADINGS),
        Case("spot", _mesh_scene("spot", _mesh_file("spot_triangulated.obj", False),
                                 sr.Camera(eye=(0.0, 0.25, 2.4), near=0.5)), MESH_SHADINGS),
        Case("suzanne", _mesh_scene("suzanne", _mesh_file("suzanne.obj", True), sr.Camera(eye=(0.0, 0.0, 3.0))),
             MESH_SHADINGS),
    ]
    for file_name in ("torus_two_lights.toml", "blinn_phong.toml", "icosphere_flat.toml", "cube_normals.toml"):
        make = _scene_file(file_name)
        own = make().shading
        cases.append(Case(os.path.splitext(file_name)[0], make, tuple(dict.fromkeys((own, *SCENE_SHADINGS)))))
    return cases


def chosen_shadings(case: Case, shadings) -> tuple:
    """The case's shadings, restricted to the comma-separated ``shadings`` when given."""
    if not shadings:
        return case.shadings
    wanted = {w.strip() for w in shadings.split(",") if w.strip()}
    return tuple(shading for shading in case.shadings if shading in wanted)


def selected(only) -> list[Case]:
    every = cases()
    chosen = every
    if only:
        wanted = [w.strip() for w in only.split(",") if w.strip()]
        chosen = [case for case in every if any(case.name.startswith(w) for w in wanted)]
        if not chosen:
            raise SystemExit(f"--only {only}: no case matches ({', '.join(c.name for c in every)})")
    return chosen


def best_of(function, repeat: int) -> float:
    """Best wall time of ``repeat`` calls, after one untimed warm-up call."""
    function()
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - start)
    return best


# --------------------------------------------------------------------------- llvmpipe (worker)


def instrumented_gl_frame(scene) -> tuple[float, float]:
    """(draw seconds, colour readback seconds) of one GL frame of ``scene``: see the module docstring."""
    import softraster.gl.renderer as renderer
    from softraster.gl import gl_context
    from softraster.gl.targets import RenderTargets

    marks = {}
    original_draw, original_read = renderer.draw, RenderTargets.read

    def draw(*args, **kwargs):
        marks["start"] = time.perf_counter()
        return original_draw(*args, **kwargs)

    def read(targets):
        gl_context().ctx.finish()
        marks["finished"] = time.perf_counter()
        targets.color.read(alignment=1)
        marks["color_read"] = time.perf_counter()
        return original_read(targets)

    renderer.draw, RenderTargets.read = draw, read
    try:
        scene.render(backend="gl", mode="full")
    finally:
        renderer.draw, RenderTargets.read = original_draw, original_read
    return marks["finished"] - marks["start"], marks["color_read"] - marks["finished"]


def process_threads() -> int | None:
    """Threads of this process (Linux /proc): llvmpipe's rasterizer threads show here."""
    try:
        with open("/proc/self/status") as status:
            return next(int(line.split()[1]) for line in status if line.startswith("Threads:"))
    except (OSError, StopIteration, ValueError):
        return None


def worker(arguments) -> int:
    import softraster as sr
    from softraster.gl import renderer_info

    warnings.simplefilter("ignore", sr.SoftrasterWarning)
    info = renderer_info()
    rows = []
    for case in selected(arguments.only):
        base = case.make()
        for shading in chosen_shadings(case, arguments.shadings):
            scene = base.replace(shading=shading)
            frame = best_of(lambda: scene.render(backend="gl", mode="full"), arguments.repeat)
            instrumented_gl_frame(scene)  # warm-up of the instrumented path
            parts = [instrumented_gl_frame(scene) for _ in range(arguments.repeat)]
            draw, readback = min(parts, key=lambda p: p[0] + p[1])
            rows.append({"scene": case.name, "shading": shading, "frame_seconds": frame,
                         "draw_seconds": draw + readback, "draw_only_seconds": draw, "color_readback_seconds": readback})
    json.dump({"threads": arguments.threads, "LP_NUM_THREADS": os.environ.get("LP_NUM_THREADS"),
               "process_threads": process_threads(), "renderer": info["renderer"], "gl_version": info["version"],
               "rows": rows}, sys.stdout)
    return 0


def run_worker(threads: str, arguments) -> dict:
    env = dict(os.environ)
    env.pop("LP_NUM_THREADS", None)
    if THREADS[threads] is not None:
        env["LP_NUM_THREADS"] = THREADS[threads]
    command = [sys.executable, os.path.abspath(__file__), "--worker", "--threads", threads, "--repeat", str(arguments.repeat)]
    if arguments.only:
        command += ["--only", arguments.only]
    if getattr(arguments, "shadings", None):
        command += ["--shadings", arguments.shadings]
    result = subprocess.run(command, env=env, capture_output=True, text=True, check=False)
    if result.returncode != 0:
        sys.stderr.write(result.stderr)
        raise SystemExit(f"the llvmpipe worker (--threads {threads}) failed with status {result.returncode}")
    return json.loads(result.stdout)


# --------------------------------------------------------------------------- softraster (parent)


def numpy_rows(arguments) -> list[dict]:
    import softraster as sr

    warnings.simplefilter("ignore", sr.SoftrasterWarning)
    rows = []
    for case in selected(arguments.only):
        base = case.make()
        for shading in chosen_shadings(case, arguments.shadings):
            scene = base.replace(shading=shading)
            seconds = best_of(scene.render, arguments.repeat)
            rows.append({"scene": case.name, "shading": shading, "triangles": base.mesh.face_count,
                         "size": list(base.size), "softraster_seconds": seconds})
            print(f"  softraster {case.name} {shading}: {seconds * 1e3:.1f} ms", file=sys.stderr)
    return rows


def machine() -> dict:
    import numpy

    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    return {"cpus": os.cpu_count(), "usable_cpus": usable, "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(), "python": platform.python_version(),
            "numpy": numpy.__version__}


def table(result: dict) -> list[str]:
    """The printed table: ms per frame and ratio softraster / llvmpipe."""
    threads = result["llvmpipe"]
    head = (f"{'scene':18s} {'shading':8s} {'triangles':>9s} {'size':>9s} {'softraster':>10s} "
            f"{'llvmpipe 1T':>11s} {'ratio':>6s} {'llvmpipe ' + threads['default']['label']:>11s} {'ratio':>6s} "
            f"{'draw 1T':>8s} {'ratio':>6s} {'draw ' + threads['default']['label']:>8s} {'ratio':>6s}")
    lines = [head, "-" * len(head)]
    for row in result["rows"]:
        one, default = row["llvmpipe"]["1"], row["llvmpipe"]["default"]
        lines.append(
            f"{row['scene']:18s} {row['shading']:8s} {row['triangles']:9d} {'x'.join(map(str, row['size'])):>9s} "
            f"{row['softraster_seconds'] * 1e3:10.1f} "
            f"{one['frame_seconds'] * 1e3:11.1f} {one['ratio_frame']:6.1f} "
            f"{default['frame_seconds'] * 1e3:11.1f} {default['ratio_frame']:6.1f} "
            f"{one['draw_seconds'] * 1e3:8.1f} {one['ratio_draw']:6.1f} "
            f"{default['draw_seconds'] * 1e3:8.1f} {default['ratio_draw']:6.1f}")
    return lines


def save_results(path: str, result: dict) -> None:
    """Write a benchmark's results as JSON, atomically (its folder made if missing)."""
    from softraster.image_io import atomic_write, make_folder

    make_folder(os.path.dirname(os.path.abspath(path)))
    with atomic_write(path, "w") as handle:
        json.dump(result, handle, indent=2)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="timed frames per scene and shading (best reported)")
    parser.add_argument("--json", default=os.path.join(HERE, "results", "gl.json"), help="where to write the results")
    parser.add_argument("--only", default=None, help="comma-separated case name prefixes")
    parser.add_argument("--shadings", default=None, help="comma-separated shadings (default: each case's own list)")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--threads", choices=THREADS, default="default", help=argparse.SUPPRESS)
    arguments = parser.parse_args(argv)
    if arguments.worker:
        return worker(arguments)
    started = time.perf_counter()
    rows = numpy_rows(arguments)
    workers = {}
    for threads in THREADS:
        print(f"  llvmpipe, LP_NUM_THREADS={THREADS[threads] or 'unset'} ...", file=sys.stderr)
        workers[threads] = run_worker(threads, arguments)
    cpus = machine()["usable_cpus"]
    labels = {"1": "1T", "default": f"{cpus}T"}
    for row in rows:
        row["llvmpipe"] = {}
        for threads, report in workers.items():
            timing = next(r for r in report["rows"] if (r["scene"], r["shading"]) == (row["scene"], row["shading"]))
            row["llvmpipe"][threads] = {
                **{k: v for k, v in timing.items() if k not in ("scene", "shading")},
                "ratio_frame": row["softraster_seconds"] / timing["frame_seconds"],
                "ratio_draw": row["softraster_seconds"] / timing["draw_seconds"],
            }
    first = workers["1"]
    result = {
        "machine": machine(),
        "renderer": first["renderer"],
        "gl_version": first["gl_version"],
        "repeat": arguments.repeat,
        "timed": {
            "softraster_seconds": "Scene.render() (numpy): the whole frame, best of repeat after a warm-up",
            "frame_seconds": "Scene.render(backend='gl', mode='full'): numpy vertex_output, face expansion, upload, "
                             "clear, draw, readback of all five targets, best of repeat after a warm-up",
            "draw_seconds": "instrumented GL frame: softraster.gl.renderer.draw start (upload, VAO, clear, draw) to "
                            "glFinish, plus readback of the colour target only (draw_only_seconds + "
                            "color_readback_seconds)",
            "ratio": "softraster_seconds / llvmpipe seconds",
        },
        "llvmpipe": {threads: {"LP_NUM_THREADS": report["LP_NUM_THREADS"], "label": labels[threads],
                               "process_threads": report["process_threads"]}
                     for threads, report in workers.items()},
        "rows": rows,
        "total_seconds": time.perf_counter() - started,
    }
    print(f"# softraster vs {result['renderer']} ({result['gl_version']}); {cpus} usable CPUs; ms per frame, "
          f"best of {arguments.repeat}; ratio = softraster / llvmpipe")
    print("\n".join(table(result)))
    print("# llvmpipe workers: " + "; ".join(f"LP_NUM_THREADS={v['LP_NUM_THREADS'] or 'unset'}: {v['process_threads']} "
                                            f"threads in the process" for v in result["llvmpipe"].values()))
    print(f"# benchmark wall time {result['total_seconds']:.0f} s")
    save_results(arguments.json, result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
