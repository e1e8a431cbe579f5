"""Core pipeline benchmark: covered fragments per second, time per frame, peak memory.

    python bench/bench_core.py [--repeat 3] [--json bench/results/core.json] [--big] [--no-gl]

Scenes: an icosphere of 327,680 triangles and the Spot cow (../shared/meshes, or
SOFTRASTER_MESH_PATH) at 1024 x 1024, depth shading, no culling; with --big also the
icosphere at 4096 x 4096 for peak memory (tracemalloc: every numpy allocation is traced).
Each frame is timed best of --repeat after one untimed warm-up frame.
Unless --no-gl, the same scenes are rendered by Mesa llvmpipe on one thread in the same run
(bench_gl.py's worker, in a subprocess with LP_NUM_THREADS=1) and the ratios printed:
softraster / llvmpipe frame (with readback of all targets) and softraster / llvmpipe draw
(draw call to glFinish plus the colour readback); see bench_gl.py for what each one times.
A measurement, not a test: nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import tracemalloc

# "on one core": no BLAS or OpenMP threads (set before numpy is imported) and, in main, the
# process pinned to one CPU (the llvmpipe worker inherits both, and runs with LP_NUM_THREADS=1)
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

import softraster as sr  # noqa: E402
from softraster.scene import find_mesh_file  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import bench_gl  # noqa: E402  (its llvmpipe worker and results writer)


def find_spot() -> str | None:
    """spot_triangulated.obj where a scene's mesh is searched (SOFTRASTER_MESH_PATH, else the
    project's shared mesh folder), or None."""
    try:
        return find_mesh_file("spot_triangulated.obj", None)
    except sr.SceneError:
        return None


def covered_fragments(mesh, camera, size) -> int:
    """(pixel, triangle) pairs the rasterizer covers: the workload of the frame, counted once
    with the occlusion test off (with it on, ``info["fragments_tested"]`` counts only the
    fragments that reached the depth test, fewer for the same frame)."""
    from softraster import occlusion

    enabled, occlusion.ENABLED = occlusion.ENABLED, False
    try:
        return sr.render(mesh, camera, size, "depth").info["fragments_tested"]
    finally:
        occlusion.ENABLED = enabled


def measure(name, mesh, camera, size, repeat):
    """Best-of-``repeat`` wall time of one ``sr.render`` frame (depth view), after one untimed
    warm-up frame, and its fragment counts (:func:`covered_fragments`)."""
    best, framebuffer = float("inf"), sr.render(mesh, camera, size, "depth")
    for _ in range(repeat):
        start = time.perf_counter()
        framebuffer = sr.render(mesh, camera, size, "depth")
        best = min(best, time.perf_counter() - start)
    fragments = covered_fragments(mesh, camera, size)
    return {
        "scene": name,
        "triangles": mesh.face_count,
        "size": list(size),
        "seconds_per_frame": best,
        "fragments": fragments,
        "visible_pixels": int(framebuffer.coverage.sum()),
        "fragments_per_second": fragments / best,
    }


def peak_memory(mesh, camera, size):
    tracemalloc.start()
    sr.render(mesh, camera, size, "depth")
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak


def pin_to_one_cpu() -> int | None:
    """Pin this process to the first CPU it may use (Linux); returns that CPU, or None."""
    try:
        cpu = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpu})
    except (AttributeError, OSError, ValueError):
        return None
    return cpu


def llvmpipe_one_thread(scenes, repeat) -> tuple[dict, str | None]:
    """({scene: bench_gl timings}, renderer) of llvmpipe on one thread for the depth view of
    ``scenes``; ({}, None) (with a note) when no GL context can be made."""
    print("  llvmpipe, LP_NUM_THREADS=1 ...", file=sys.stderr)
    try:
        report = bench_gl.run_worker("1", argparse.Namespace(repeat=repeat, only=",".join(scenes), shadings="depth"))
    except SystemExit as failure:
        print(f"no llvmpipe ratio: {failure}", file=sys.stderr)
        return {}, None
    return {row["scene"]: row for row in report["rows"] if row["scene"] in scenes}, report["renderer"]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--json", default=os.path.join(HERE, "results", "core.json"))
    parser.add_argument("--big", action="store_true", help="also measure peak memory at 4096 x 4096")
    parser.add_argument("--no-gl", action="store_true", help="do not measure llvmpipe (no ratios)")
    arguments = parser.parse_args(argv)
    cpu = pin_to_one_cpu()
    print(f"# pinned to CPU {cpu}" if cpu is not None else "# could not pin to one CPU", file=sys.stderr)
    sphere = sr.primitives.icosphere(7)
    camera = sr.Camera(eye=(0, 0, 3))
    rows = [measure("icosphere(7)", sphere, camera, (1024, 1024), arguments.repeat)]
    spot_path = find_spot()
    if spot_path:
        spot = sr.load_mesh(spot_path)
        rows.append(measure("spot", spot, sr.Camera(eye=(0.0, 0.25, 2.4), near=0.5), (1024, 1024), arguments.repeat))
    else:
        print("spot_triangulated.obj not found (set SOFTRASTER_MESH_PATH): skipped", file=sys.stderr)
    llvmpipe, renderer = ({}, None) if arguments.no_gl else llvmpipe_one_thread([row["scene"] for row in rows],
                                                                                 arguments.repeat)
    print(f"{'scene':14s} {'triangles':>9s} {'size':>10s} {'ms/frame':>9s} {'fragments':>10s} {'Mfrag/s':>8s}"
          + (f" {'llvmpipe 1T':>11s} {'ratio':>6s} {'draw 1T':>8s} {'ratio':>6s}" if llvmpipe else ""))
    for row in rows:
        line = (f"{row['scene']:14s} {row['triangles']:9d} {'x'.join(map(str, row['size'])):>10s} "
                f"{row['seconds_per_frame'] * 1e3:9.1f} {row['fragments']:10d} {row['fragments_per_second'] / 1e6:8.2f}")
        timing = llvmpipe.get(row["scene"])
        if timing:
            row["llvmpipe_1T"] = {**timing, "ratio_frame": row["seconds_per_frame"] / timing["frame_seconds"],
                                  "ratio_draw": row["seconds_per_frame"] / timing["draw_seconds"]}
            line += (f" {timing['frame_seconds'] * 1e3:11.1f} {row['llvmpipe_1T']['ratio_frame']:6.1f}"
                     f" {timing['draw_seconds'] * 1e3:8.1f} {row['llvmpipe_1T']['ratio_draw']:6.1f}")
        print(line)
    if llvmpipe:
        print("# ratio = softraster / llvmpipe (how many times slower softraster is); llvmpipe: "
              f"{renderer}, LP_NUM_THREADS=1")
    result = {"frames": rows, "llvmpipe_renderer": renderer, "pinned_cpu": cpu}
    if arguments.big:
        peak = peak_memory(sphere, camera, (4096, 4096))
        result["peak_bytes_4096"] = peak
        print(f"peak traced memory at 4096x4096: {peak / 2**20:.0f} MiB")
    bench_gl.save_results(arguments.json, result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
