"""Fill-bound frames (issue 12): softraster against llvmpipe on one thread, measured in the same run.

    python bench/bench_fill.py [--repeat 5] [--json bench/results/fill.json] [--plots docs/images]
                               [--only targets,triangles,pixels] [--memory]
    python bench/bench_fill.py --serve                  (internal: the llvmpipe side, a frame per line)
    python bench/bench_fill.py --memory-child LEVEL SIZE SHADING   (internal: one frame's peak memory)

Three sets of frames:

* ``targets``: the frames of issue 12's targets: icosphere(3), icosphere(5) and icosphere(7) at
  1024 x 1024 (phong; depth too for icosphere(7)), Spot and Suzanne at 1024 x 1024 in every
  registered shading (:func:`softraster.shading.shading_names`: depth, flat, gouraud,
  linear_depth, normals, phong).
* ``triangles``: time against triangles at fixed pixels: icosphere(1) to icosphere(7) at
  1024 x 1024, depth and phong.
* ``pixels``: time against pixels at fixed triangles: icosphere(3) at 256 to 2048 pixels square,
  depth and phong.

What is timed, on both sides (wall clock and, for softraster, the process's CPU time; each frame
``--repeat`` times after one untimed warm-up; the median, minimum and maximum are reported, so
that a range shows the load of the shared machine):

* softraster: ``Scene.render()`` (numpy backend), the whole frame: vertex stage, clipping, setup,
  rasterization, depth test, interpolation, shading, the Framebuffer of four arrays.
* llvmpipe draw: bench_gl.py's instrumented frame: buffer upload, VAO, clear, draw call to the
  return of glFinish, plus the readback of the colour target alone; "to finish": the same without
  the colour readback (issue 12's "draw": clear, draw and glFinish, no readback).
* llvmpipe frame: ``Scene.render(backend="gl", mode="full")``: the project's GL path as a user
  gets it, with the readback of all five targets into a Framebuffer.

After the table, ``Targets of issue 12`` prints each target's ratio, of the medians and of the
minima of the same run, and whether it is met: icosphere(3) Phong at most 6 times llvmpipe's
draw and no slower than the GL frame; icosphere(7) Phong at most 2.5 and depth at most 2 times the
draw; Spot and Suzanne, every shading, no slower than the GL frame. ``--threads 1,2`` measures the
softraster side with each number of worker threads (:data:`softraster.workers.THREADS`) and
prints the targets for each.

Besides the wall-clock ratios, the CPU-time ones (``time.process_time``, every thread of the
process: llvmpipe's rasterizer thread included) are printed: on a loaded machine a process that is
waiting for a core loses wall time but no CPU time, so these vary less from run to run.

The numpy side runs in this process, the llvmpipe side in one subprocess (``--serve``) with
LP_NUM_THREADS=1, frame by frame: for each frame, softraster's renders and llvmpipe's (one GL
frame and one instrumented draw) alternate, ``--repeat`` times each after a warm-up, so both are
measured in the same minutes of a shared machine; nothing runs concurrently. No BLAS or
OpenMP threads on either side. ratio = softraster / llvmpipe (how many times slower softraster is).

``--memory``: peak memory of single frames, each in a fresh subprocess: ``ru_maxrss`` (the
process's resident peak, the interpreter and numpy included) and, at 4096 x 4096, tracemalloc's
peak of traced allocations (every numpy array): icosphere(7) at 4096 x 4096 and icosphere(8) at
8192 x 8192, depth shading.

With ``--plots DIR`` (matplotlib): ``fill_triangles.png`` and ``fill_pixels.png`` there, time per
frame against triangles and against pixels, both backends, linear axes (``--replot JSON`` redraws
them from a results file without measuring). A measurement, not a test:
nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import statistics
import sys
import time

for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

def every_shading() -> tuple[str, ...]:
    """Every registered shading (issue 12: Spot and Suzanne in every shading)."""
    from softraster.shading import shading_names

    return shading_names()


def target_cases() -> list[dict]:
    cases = [{"mesh": "icosphere", "level": 3, "size": 1024, "shading": "phong"},
             {"mesh": "icosphere", "level": 5, "size": 1024, "shading": "phong"},
             {"mesh": "icosphere", "level": 7, "size": 1024, "shading": "phong"},
             {"mesh": "icosphere", "level": 7, "size": 1024, "shading": "depth"}]
    for mesh in ("spot", "suzanne"):
        cases += [{"mesh": mesh, "size": 1024, "shading": shading} for shading in every_shading()]
    return cases


def triangle_cases() -> list[dict]:
    return [{"mesh": "icosphere", "level": level, "size": 1024, "shading": shading}
            for shading in ("depth", "phong") for level in range(1, 8)]


def pixel_cases() -> list[dict]:
    return [{"mesh": "icosphere", "level": 3, "size": side, "shading": shading}
            for shading in ("depth", "phong") for side in (256, 512, 1024, 2048)]


SETS = {"targets": target_cases, "triangles": triangle_cases, "pixels": pixel_cases}


def case_name(case: dict) -> str:
    mesh = f"icosphere({case['level']})" if case["mesh"] == "icosphere" else case["mesh"]
    return f"{mesh} {case['size']}x{case['size']} {case['shading']}"


_MESHES: dict = {}


def make_scene(case: dict):
    """The Scene of a case (meshes made once per process; cameras as bench_gl.py's)."""
    import softraster as sr
    from softraster.scene import MeshSpec, Scene, find_mesh_file

    key = (case["mesh"], case.get("level"))
    if key not in _MESHES:
        if case["mesh"] == "icosphere":
            _MESHES[key] = sr.primitives.icosphere(case["level"])
        elif case["mesh"] == "spot":
            _MESHES[key] = sr.load_mesh(find_mesh_file("spot_triangulated.obj", None))
        else:
            _MESHES[key] = sr.load_mesh(find_mesh_file("suzanne.obj", None)).normalized()
    camera = {"spot": sr.Camera(eye=(0.0, 0.25, 2.4), near=0.5)}.get(case["mesh"], sr.Camera(eye=(0, 0, 3)))
    spec = MeshSpec(builtin=case["mesh"]) if case["mesh"] == "icosphere" else MeshSpec(file=case["mesh"])
    return Scene(mesh=_MESHES[key], mesh_spec=spec, camera=camera, size=(case["size"],) * 2,
                 name=case_name(case)).replace(shading=case["shading"])


def summary(walls: list, cpus: list) -> dict:
    """Median, min and max of wall and CPU seconds."""
    return {"wall_min": min(walls), "wall_max": max(walls), "wall_median": statistics.median(walls),
            "cpu_min": min(cpus), "cpu_max": max(cpus), "cpu_median": statistics.median(cpus)}


def one_call(function) -> tuple[float, float]:
    """(wall, CPU) seconds of one call."""
    wall, cpu = time.perf_counter(), time.process_time()
    function()
    return time.perf_counter() - wall, time.process_time() - cpu


def instrumented_gl_frame(scene) -> tuple[float, float, float]:
    """(wall, CPU, wall to glFinish) seconds of one GL frame's draw as bench_gl.py times it (upload, VAO, clear, draw call to
    glFinish, plus the colour target's readback), timed around the renderer's drawing function
    (``draw_passes`` where the renderer has it, else ``draw``)."""
    import softraster.gl.renderer as renderer
    from softraster.gl import gl_context
    from softraster.gl.targets import RenderTargets

    name = "draw_passes" if hasattr(renderer, "draw_passes") else "draw"
    marks = {}
    original_draw, original_read = getattr(renderer, name), RenderTargets.read

    def draw(*args, **kwargs):
        marks.setdefault("start", time.perf_counter())
        marks.setdefault("cpu_start", time.process_time())
        return original_draw(*args, **kwargs)

    def read(targets):
        gl_context().ctx.finish()
        marks["finished"] = time.perf_counter()
        targets.color.read(alignment=1)
        marks["color_read"] = time.perf_counter()
        marks["cpu_read"] = time.process_time()
        return original_read(targets)

    setattr(renderer, name, draw)
    RenderTargets.read = read
    try:
        scene.render(backend="gl", mode="full")
    finally:
        setattr(renderer, name, original_draw)
        RenderTargets.read = original_read
    return (marks["color_read"] - marks["start"], marks["cpu_read"] - marks["cpu_start"],
            marks["finished"] - marks["start"])


def serve() -> int:
    """The llvmpipe side, one frame at a time (``--serve``): for each line of stdin (a JSON case),
    one GL frame and one instrumented draw of that case (warmed up the first time), answered as one
    JSON line: {"frame": [wall, cpu], "draw": [wall, cpu, wall to glFinish], "renderer": ...}. The
    parent alternates these with softraster's frames, so both sides are measured in the same minutes."""
    import warnings

    import softraster as sr
    from softraster.gl import renderer_info

    warnings.simplefilter("ignore", sr.SoftrasterWarning)
    scenes: dict = {}
    renderer = None
    for line in sys.stdin:
        case = json.loads(line)
        key = json.dumps(case, sort_keys=True)
        if key not in scenes:
            scenes[key] = make_scene(case)
            scenes[key].render(backend="gl", mode="full")  # warm-ups
            instrumented_gl_frame(scenes[key])
            renderer = renderer or renderer_info()["renderer"]
        scene = scenes[key]
        frame = one_call(lambda: scene.render(backend="gl", mode="full"))
        draw = instrumented_gl_frame(scene)
        sys.stdout.write(json.dumps({"frame": frame, "draw": draw, "renderer": renderer}) + "\n")
        sys.stdout.flush()
    return 0


class Llvmpipe:
    """The ``--serve`` subprocess (LP_NUM_THREADS=1): ``round(case)`` times one GL frame and one draw."""

    def __init__(self):
        env = dict(os.environ, LP_NUM_THREADS="1")
        self.process = subprocess.Popen([sys.executable, os.path.abspath(__file__), "--serve"], env=env,
                                        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        self.renderer = None

    def round(self, case: dict) -> dict:
        self.process.stdin.write(json.dumps(case) + "\n")
        self.process.stdin.flush()
        line = self.process.stdout.readline()
        if not line:
            raise SystemExit(f"the llvmpipe worker stopped (status {self.process.wait()})")
        answer = json.loads(line)
        self.renderer = answer["renderer"]
        return answer

    def close(self) -> None:
        self.process.stdin.close()
        self.process.wait()


def gl_row(case: dict, rounds: list[dict]) -> dict:
    """The llvmpipe numbers of a case from its rounds (:meth:`Llvmpipe.round`'s answers)."""
    frames, draws = [r["frame"] for r in rounds], [r["draw"] for r in rounds]
    frame = summary([f[0] for f in frames], [f[1] for f in frames])
    draw = summary([d[0] for d in draws], [d[1] for d in draws])
    return {"case": case, "frame_min": frame["wall_min"], "frame_max": frame["wall_max"],
            "frame_median": frame["wall_median"], "frame_cpu_median": frame["cpu_median"],
            "frame_cpu_min": frame["cpu_min"], "draw_median": draw["wall_median"], "draw_min": draw["wall_min"],
            "draw_max": draw["wall_max"], "draw_cpu_min": draw["cpu_min"],
            "finish_min": min(d[2] for d in draws), "finish_max": max(d[2] for d in draws)}


def memory_child(level: int, side: int, shading: str) -> int:
    import resource
    import tracemalloc
    import warnings

    import softraster as sr

    warnings.simplefilter("ignore", sr.SoftrasterWarning)
    mesh = sr.primitives.icosphere(level)
    traced = side <= 4096  # tracemalloc slows numpy's allocations; at 8192 only the resident peak
    if traced:
        tracemalloc.start()
    start = time.perf_counter()
    framebuffer = sr.render(mesh, sr.Camera(eye=(0, 0, 3)), (side, side), shading)
    seconds = time.perf_counter() - start
    peak = tracemalloc.get_traced_memory()[1] if traced else None
    outputs = sum(array.nbytes for array in framebuffer.arrays().values())
    held = sum(getattr(framebuffer, name).nbytes for name in ("object_id", "depth_code")
               if getattr(framebuffer, name, None) is not None)
    json.dump({"level": level, "size": side, "shading": shading, "triangles": mesh.face_count, "seconds": seconds,
               "ru_maxrss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
               "tracemalloc_peak_bytes": peak, "output_arrays_bytes": outputs,
               "other_framebuffer_arrays_bytes": held}, sys.stdout)
    return 0


def memory(rows_out: list) -> None:
    for level, side in ((7, 4096), (8, 8192)):
        command = [sys.executable, os.path.abspath(__file__), "--memory-child", str(level), str(side), "depth"]
        result = subprocess.run(command, capture_output=True, text=True, check=False)
        if result.returncode != 0:
            sys.stderr.write(result.stderr)
            print(f"memory icosphere({level}) {side}: failed with status {result.returncode}")
            continue
        row = json.loads(result.stdout)
        rows_out.append(row)
        traced = row["tracemalloc_peak_bytes"]
        print(f"memory icosphere({level}) {side}x{side} depth: {row['seconds']:.1f} s, resident peak "
              f"{row['ru_maxrss_bytes'] / 2**30:.2f} GiB"
              + (f", traced peak {traced / 2**30:.2f} GiB" if traced else "")
              + f"; the four output arrays {row['output_arrays_bytes'] / 2**30:.2f} GiB"
              + (f", other Framebuffer arrays {row['other_framebuffer_arrays_bytes'] / 2**30:.2f} GiB"
                 if row["other_framebuffer_arrays_bytes"] else ""))


def plots(rows: list[dict], folder: str) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    for name, set_name, x_key, x_label in (
        ("fill_triangles.png", "triangles", "triangles", "triangles (icosphere(1) to icosphere(7)), 1024 x 1024 pixels"),
        ("fill_pixels.png", "pixels", "pixels", "pixels (256^2 to 2048^2), icosphere(3): 1,280 triangles"),
    ):
        chosen = [row for row in rows if row["set"] == set_name]
        if not chosen:
            continue
        figure, axes = plt.subplots(figsize=(6.4, 4.4), dpi=110)  # linear axes: a straight line is linear growth
        for shading, marker, style in (("depth", "o", "-"), ("phong", "s", "--")):
            these = sorted((row for row in chosen if row["case"]["shading"] == shading), key=lambda r: r[x_key])
            x = [row[x_key] for row in these]
            for label, low, high, color in (("softraster", "softraster_min", "softraster_max", "tab:red"),
                                            ("llvmpipe 1T draw", "draw_min", "draw_max", "tab:blue"),
                                            ("llvmpipe 1T frame (GL path)", "frame_min", "frame_max", "tab:green")):
                y = [row[low] * 1e3 for row in these]
                axes.plot(x, y, style, color=color, marker=marker, label=f"{label}, {shading}")
                axes.fill_between(x, y, [row[high] * 1e3 for row in these], color=color, alpha=0.12)
        axes.set_xlim(left=0)
        axes.set_ylim(bottom=0)
        axes.set_xlabel(x_label)
        axes.set_ylabel("ms per frame (min, band to max)")
        axes.grid(True, which="both", alpha=0.3)
        axes.legend(fontsize=7)
        figure.tight_layout()
        path = os.path.join(folder, name)
        figure.savefig(path)
        plt.close(figure)
        written.append(path)
    return written


#: Issue 12's speed targets: (name, frames, against what, at most this ratio).
TARGETS = (
    ("icosphere(3) phong <= 6 x llvmpipe draw", lambda c: c.get("level") == 3, "draw", 6.0),
    ("icosphere(3) phong <= GL frame", lambda c: c.get("level") == 3, "frame", 1.0),
    ("icosphere(7) phong <= 2.5 x llvmpipe draw", lambda c: c.get("level") == 7 and c["shading"] == "phong", "draw", 2.5),
    ("icosphere(7) depth <= 2 x llvmpipe draw", lambda c: c.get("level") == 7 and c["shading"] == "depth", "draw", 2.0),
    ("Spot, every shading, <= GL frame", lambda c: c["mesh"] == "spot", "frame", 1.0),
    ("Suzanne, every shading, <= GL frame", lambda c: c["mesh"] == "suzanne", "frame", 1.0),
)


def print_targets(rows: list[dict], threads: int, repeat: int) -> None:
    """Each target of issue 12, frame by frame: softraster / llvmpipe of the medians (and of the
    minima) of this run, and whether the median ratio is within the target."""
    chosen = [row for row in rows if row["set"] == "targets"]
    if not chosen:
        return
    print(f"# Targets of issue 12 (softraster with {threads} thread(s); ratio = softraster / llvmpipe 1T, "
          f"medians of {repeat}, minima in brackets)")
    for name, wanted, against, limit in TARGETS:
        frames = [row for row in chosen if wanted(row["case"])]
        if not frames:
            continue
        verdicts = []
        for row in frames:
            own = row["softraster_by_threads"][str(threads)]
            ratio = own["wall_median"] / row[f"{against}_median"]
            ratio_min = own["wall_min"] / row[f"{against}_min"]
            verdicts.append(ratio <= limit)
            print(f"  {name:44s} {case_name(row['case']):32s} {own['wall_median'] * 1e3:6.1f} / "
                  f"{row[f'{against}_median'] * 1e3:6.1f} ms = {ratio:5.2f} ({ratio_min:5.2f})  "
                  f"{'met' if ratio <= limit else 'MISSED'}")
        print(f"  => {name}: {'met' if all(verdicts) else 'missed'} ({sum(verdicts)} of {len(verdicts)} frames)")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--json", default=os.path.join(HERE, "results", "fill.json"))
    parser.add_argument("--only", default="targets,triangles,pixels", help="comma-separated sets")
    parser.add_argument("--frames", default=None,
                        help="comma-separated parts of frame names: only the frames whose name holds one (e.g. spot,suzanne)")
    parser.add_argument("--plots", default=None, help="folder for the two plots (matplotlib)")
    parser.add_argument("--memory", action="store_true", help="also the peak memory at 4096 and 8192")
    parser.add_argument("--threads", default="1",
                        help="comma-separated numbers of softraster worker threads to measure (first: the table)")
    parser.add_argument("--replot", default=None, help="only redraw the plots (--plots) from this results JSON")
    parser.add_argument("--serve", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--memory-child", nargs=3, default=None, help=argparse.SUPPRESS)
    arguments = parser.parse_args(argv)
    if arguments.serve:
        return serve()
    if arguments.memory_child is not None:
        level, side, shading = arguments.memory_child
        return memory_child(int(level), int(side), shading)
    if arguments.replot:
        with open(arguments.replot) as handle:
            for path in plots(json.load(handle)["rows"], arguments.plots or os.path.join(os.path.dirname(HERE), "docs", "images")):
                print(f"plot: {path}")
        return 0
    import warnings

    import bench_gl
    import softraster as sr

    warnings.simplefilter("ignore", sr.SoftrasterWarning)
    sets = [name.strip() for name in arguments.only.split(",") if name.strip()]
    unknown = [name for name in sets if name not in SETS]
    if unknown:
        raise SystemExit(f"--only: unknown set(s) {', '.join(unknown)}; known: {', '.join(SETS)}")
    cases, seen = [], set()
    rows = []
    for set_name in sets:
        for case in SETS[set_name]():
            if arguments.frames and not any(part.strip().lower() in case_name(case).lower()
                                            for part in arguments.frames.split(",") if part.strip()):
                continue
            rows.append({"set": set_name, "case": case})
            key = json.dumps(case, sort_keys=True)
            if key not in seen:
                seen.add(key)
                cases.append(case)
    started = time.perf_counter()
    try:
        import softraster.workers as workers
    except ImportError:  # a softraster from before the worker threads (for before / after runs)
        workers = type("NoWorkers", (), {"THREADS": 1})()
    thread_counts = [int(value) for value in arguments.threads.split(",") if value.strip()]
    by_threads = {threads: {} for threads in thread_counts}
    server = Llvmpipe()
    gl_times = {}
    for case in cases:  # frame by frame, softraster's and llvmpipe's frames alternated: the same minutes
        key = json.dumps(case, sort_keys=True)
        scene = make_scene(case)
        for threads in thread_counts:
            workers.THREADS = threads
            scene.render()  # warm-up
        server.round(case)  # llvmpipe's warm-up round
        calls = {threads: [] for threads in thread_counts}
        rounds = []
        for _ in range(arguments.repeat):
            for threads in thread_counts:
                workers.THREADS = threads
                calls[threads].append(one_call(scene.render))
            rounds.append(server.round(case))
        for threads in thread_counts:
            by_threads[threads][key] = (summary([c[0] for c in calls[threads]], [c[1] for c in calls[threads]]),
                                        scene.mesh.face_count)
        gl_times[key] = gl_row(case, rounds)
        print(f"  {case_name(case)}: softraster " + ", ".join(
            f"{by_threads[t][key][0]['wall_median'] * 1e3:.1f} ms ({t} thread(s))" for t in thread_counts)
            + f"; llvmpipe frame {gl_times[key]['frame_median'] * 1e3:.1f} ms", file=sys.stderr)
    server.close()
    workers.THREADS = thread_counts[0]
    numpy_times = by_threads[thread_counts[0]]
    report = {"renderer": server.renderer}
    for row in rows:
        key = json.dumps(row["case"], sort_keys=True)
        numpy_time, triangles = numpy_times[key]
        gl = gl_times[key]
        row.update(triangles=triangles, pixels=row["case"]["size"] ** 2,
                   softraster_min=numpy_time["wall_min"], softraster_max=numpy_time["wall_max"],
                   softraster_cpu_min=numpy_time["cpu_min"], softraster_cpu_max=numpy_time["cpu_max"],
                   softraster_median=numpy_time["wall_median"], softraster_cpu_median=numpy_time["cpu_median"],
                   draw_median=gl["draw_median"], frame_median=gl["frame_median"],
                   frame_cpu_median=gl["frame_cpu_median"],
                   softraster_by_threads={str(t): by_threads[t][key][0] for t in thread_counts},
                   draw_min=gl["draw_min"], draw_max=gl["draw_max"], frame_min=gl["frame_min"], frame_max=gl["frame_max"],
                   draw_cpu_min=gl["draw_cpu_min"], frame_cpu_min=gl["frame_cpu_min"],
                   finish_min=gl["finish_min"], finish_max=gl["finish_max"],
                   ratio_finish=numpy_time["wall_min"] / gl["finish_min"],
                   ratio_draw=numpy_time["wall_min"] / gl["draw_min"], ratio_frame=numpy_time["wall_min"] / gl["frame_min"],
                   ratio_draw_cpu=numpy_time["cpu_min"] / gl["draw_cpu_min"],
                   ratio_frame_cpu=numpy_time["cpu_min"] / gl["frame_cpu_min"])
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = None
    print(f"# softraster vs {report['renderer']}, LP_NUM_THREADS=1, same run; ms per frame, min-max of "
          f"{arguments.repeat}; ratio = softraster min / llvmpipe min; load average before: {load}")
    head = (f"{'set':9s} {'frame':32s} {'softraster':>13s} {'draw 1T':>13s} {'ratio':>6s} "
            f"{'GL frame 1T':>13s} {'ratio':>6s} {'to finish':>13s} {'ratio':>6s} | cpu: {'sr':>6s} {'draw':>6s} {'ratio':>6s} {'frame':>6s} {'ratio':>6s}")
    print(head)
    print("-" * len(head))
    for row in rows:
        print(f"{row['set']:9s} {case_name(row['case']):32s} "
              f"{row['softraster_min'] * 1e3:6.1f}-{row['softraster_max'] * 1e3:6.1f} "
              f"{row['draw_min'] * 1e3:6.1f}-{row['draw_max'] * 1e3:6.1f} {row['ratio_draw']:6.2f} "
              f"{row['frame_min'] * 1e3:6.1f}-{row['frame_max'] * 1e3:6.1f} {row['ratio_frame']:6.2f} "
              f"{row['finish_min'] * 1e3:6.1f}-{row['finish_max'] * 1e3:6.1f} {row['ratio_finish']:6.2f} |      "
              f"{row['softraster_cpu_min'] * 1e3:6.1f} {row['draw_cpu_min'] * 1e3:6.1f} {row['ratio_draw_cpu']:6.2f} "
              f"{row['frame_cpu_min'] * 1e3:6.1f} {row['ratio_frame_cpu']:6.2f}")
    for threads in thread_counts:
        print_targets(rows, threads, arguments.repeat)
    memory_rows: list = []
    if arguments.memory:
        memory(memory_rows)
    written = plots(rows, arguments.plots) if arguments.plots else []
    for path in written:
        print(f"plot: {path}")
    bench_gl.save_results(arguments.json, {"renderer": report["renderer"], "repeat": arguments.repeat,
                                           "load_average_before": load, "machine": bench_gl.machine(),
                                           "rows": rows, "memory": memory_rows,
                                           "total_seconds": time.perf_counter() - started})
    return 0


if __name__ == "__main__":
    sys.exit(main())
