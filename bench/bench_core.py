"""Core pipeline benchmark: covered fragments per second, time per frame, peak memory.

    python bench/bench_core.py [--repeat 3] [--json bench/results/core.json] [--big]

Scenes: an icosphere of 327,680 triangles and the Spot cow (../shared/meshes, or
SOFTRASTER_MESH_PATH) at 1024 x 1024, depth shading, no culling; with --big also the
icosphere at 4096 x 4096 for peak memory (tracemalloc: every numpy allocation is traced).
A measurement, not a test: nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import tracemalloc

import softraster as sr
from softraster.image_io import atomic_write, make_folder
from softraster.scene import find_mesh_file

HERE = os.path.dirname(os.path.abspath(__file__))


def find_spot() -> str | None:
    """spot_triangulated.obj where a scene's mesh is searched (SOFTRASTER_MESH_PATH, else the
    project's shared mesh folder), or None."""
    try:
        return find_mesh_file("spot_triangulated.obj", None)
    except sr.SceneError:
        return None


def measure(name, mesh, camera, size, repeat):
    """Best-of-``repeat`` wall time of one ``sr.render`` frame (depth view) and its fragment counts."""
    best, framebuffer = float("inf"), None
    for _ in range(repeat):
        start = time.perf_counter()
        framebuffer = sr.render(mesh, camera, size, "depth")
        best = min(best, time.perf_counter() - start)
    fragments = framebuffer.info["fragments_tested"]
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


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--json", default=os.path.join(HERE, "results", "core.json"))
    parser.add_argument("--big", action="store_true", help="also measure peak memory at 4096 x 4096")
    arguments = parser.parse_args(argv)
    sphere = sr.primitives.icosphere(7)
    camera = sr.Camera(eye=(0, 0, 3))
    rows = [measure("icosphere(7)", sphere, camera, (1024, 1024), arguments.repeat)]
    spot_path = find_spot()
    if spot_path:
        spot = sr.load_mesh(spot_path)
        rows.append(measure("spot", spot, sr.Camera(eye=(0.0, 0.25, 2.4), near=0.5), (1024, 1024), arguments.repeat))
    else:
        print("spot_triangulated.obj not found (set SOFTRASTER_MESH_PATH): skipped", file=sys.stderr)
    print(f"{'scene':14s} {'triangles':>9s} {'size':>10s} {'ms/frame':>9s} {'fragments':>10s} {'Mfrag/s':>8s}")
    for row in rows:
        print(f"{row['scene']:14s} {row['triangles']:9d} {'x'.join(map(str, row['size'])):>10s} "
              f"{row['seconds_per_frame'] * 1e3:9.1f} {row['fragments']:10d} {row['fragments_per_second'] / 1e6:8.2f}")
    result = {"frames": rows}
    if arguments.big:
        peak = peak_memory(sphere, camera, (4096, 4096))
        result["peak_bytes_4096"] = peak
        print(f"peak traced memory at 4096x4096: {peak / 2**20:.0f} MiB")
    make_folder(os.path.dirname(os.path.abspath(arguments.json)))
    with atomic_write(arguments.json, "w") as handle:
        json.dump(result, handle, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
