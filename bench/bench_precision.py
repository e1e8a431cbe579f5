"""The lit shadings' precision against OpenGL: softraster's colour in float32 and in float64 beside
llvmpipe's, on every scene file in every lit shading (docs/equations.md, "Precision").

    python bench/bench_precision.py [--json bench/results/precision.json] [--only fig10,torus]

For each scene file of ``scenes/`` (its first panel) and each of gouraud, phong, flat and normals,
the scene is rendered by OpenGL in shared mode (softraster's clip coordinates, so both draw the
same triangles) and by softraster with ``precision="float32"`` and ``precision="float64"``. On
the pixels where both draw the same triangle it prints the largest and the root mean square
colour difference (every channel), for each precision, then the worst of each over all renders.
A measurement, not a test: the bound is asserted by tests/test_precision.py and
tests/test_gl_parity.py.
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import sys
import warnings

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
LIT = ("gouraud", "phong", "flat", "normals")


def measure(only: list[str]) -> list[dict]:
    import numpy as np

    import softraster as sr
    from softraster.scene import load_scene

    warnings.simplefilter("ignore", sr.SoftrasterWarning)
    rows = []
    for path in sorted(glob.glob(os.path.join(ROOT, "scenes", "*.toml"))):
        scene = load_scene(path)
        if only and not any(part in scene.name for part in only):
            continue
        for shading in LIT:
            lit = scene.replace(shading=shading)
            gl = lit.render(backend="gl", mode="shared")
            row = {"scene": scene.name, "shading": shading}
            for precision in ("float32", "float64"):
                ours = lit.replace(precision=precision).render()
                same = (gl.triangle_id >= 0) & (ours.triangle_id == gl.triangle_id)
                difference = np.abs(ours.color[same].astype(np.float64) - gl.color[same])
                row[precision] = {"pixels": int(same.sum()),
                                  "max": float(difference.max()) if difference.size else 0.0,
                                  "rms": float(np.sqrt(np.mean(difference ** 2))) if difference.size else 0.0}
            rows.append(row)
            print(f"{scene.name:32s} {shading:8s} " + " | ".join(
                f"{p}: max {row[p]['max']:.2e} rms {row[p]['rms']:.2e}" for p in ("float32", "float64")), flush=True)
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", help="write the rows to this file")
    parser.add_argument("--only", default="", help="comma-separated parts of scene names")
    arguments = parser.parse_args(argv)
    rows = measure([part for part in arguments.only.split(",") if part])
    for precision in ("float32", "float64"):
        worst = max(row[precision]["max"] for row in rows)
        rms = [row[precision]["rms"] for row in rows]
        flat = [row[precision]["rms"] for row in rows if row["shading"] == "flat"]
        print(f"# {precision}: largest difference {worst:.2e}; rms {min(rms):.1e} to {max(rms):.1e}; "
              f"flat rms {min(flat):.1e} to {max(flat):.1e}")
    if arguments.json:
        with open(arguments.json, "w") as handle:
            json.dump(rows, handle, indent=1)
    return 0


if __name__ == "__main__":
    sys.path.insert(0, ROOT)
    sys.exit(main())
