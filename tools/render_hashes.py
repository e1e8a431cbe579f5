#!/usr/bin/env python3
"""Hash every output array of a broad set of renders, to check that an engine change is bit-identical.

    python tools/render_hashes.py REPO OUT.json          # the renders of the softraster in REPO
    python tools/render_hashes.py REPO OUT.json --precision float64   # every render in that precision
    python tools/render_hashes.py --compare A.json B.json  # which renders differ

The renders (327, about 20 s): every scene file; Spot, Suzanne and icosphere(3) in every shading
at 1024 x 1024 and, smaller, in every depth format x mode; icosphere(7) in every shading (its
per-vertex corner tables) and depth format x mode; back- and front-culled; near-clipped; a scene
of three objects; random triangle soups with coplanar overlaps and duplicated faces (exact depth
ties). Each render's hash covers colour, depth, triangle_id, bary, object_id and depth_code
(dtype, shape and bytes), and each array has its own hash, so that ``--compare`` says which
arrays differ; the stats fragments_tested and triangles_occluded are kept beside.
The meshes come from SOFTRASTER_MESH_PATH (default ../shared/meshes beside the checkout).
"""

import glob
import hashlib
import json
import os
import sys
import warnings


def compare(first: str, second: str) -> int:
    a_all, b_all = json.load(open(first)), json.load(open(second))
    a, b = a_all["hashes"], b_all["hashes"]
    differ = [name for name in a if a[name] != b.get(name)] + [name for name in b if name not in a]
    print(f"{len(a)} renders, {len(differ)} differ" + (": " + ", ".join(differ[:20]) if differ else ""))
    if differ and "fields" in a_all and "fields" in b_all:  # which arrays differ
        for field in FIELDS:
            names = [n for n in differ if a_all["fields"].get(n, {}).get(field) != b_all["fields"].get(n, {}).get(field)]
            print(f"  {field}: {len(names)} differ" + (": " + ", ".join(names[:8]) if names else ""))
    return 1 if differ else 0


FIELDS = ("color", "depth", "triangle_id", "bary", "object_id", "depth_code")


def main(repo: str, out: str, precision: str | None = None) -> int:
    sys.path.insert(0, os.path.abspath(repo))
    os.environ.setdefault("SOFTRASTER_MESH_PATH", os.path.join(os.path.abspath(repo), "..", "shared", "meshes"))
    warnings.simplefilter("ignore")
    import numpy as np

    import softraster as sr
    from softraster.mesh import Mesh
    from softraster.scene import find_mesh_file, load_scene
    from softraster.shading import shading_names

    if precision is not None:  # every render of this run in that precision (sr.render's and the scenes')
        import functools

        sr.render = functools.partial(sr.render, precision=precision)
    results, stats, fields = {}, {}, {}

    def record(name, fb):  # one render: a hash of all its arrays (and of each), and its counts
        digest = hashlib.sha256()
        fields[name] = {}
        for field in FIELDS:
            array = getattr(fb, field)
            if array is None:
                digest.update(f"{field}:None".encode())
                fields[name][field] = None
                continue
            array = np.ascontiguousarray(array)
            digest.update(f"{field}:{array.dtype}:{array.shape}".encode())
            digest.update(array.tobytes())
            fields[name][field] = hashlib.sha256(array.tobytes()).hexdigest()
        results[name] = digest.hexdigest()
        stats[name] = {k: fb.info.get(k) for k in ("fragments_tested", "triangles_occluded")}

    for path in sorted(glob.glob(os.path.join(repo, "scenes", "*.toml"))):
        scene = load_scene(path)
        record("scene:" + os.path.basename(path), (scene.replace(precision=precision) if precision else scene).render())
    spot = sr.load_mesh(find_mesh_file("spot_triangulated.obj", None))
    suz = sr.load_mesh(find_mesh_file("suzanne.obj", None)).normalized()
    ico3, ico7 = sr.primitives.icosphere(3), sr.primitives.icosphere(7)
    cams = {"spot": sr.Camera(eye=(0.0, 0.25, 2.4), near=0.5), "suzanne": sr.Camera(eye=(0, 0, 3)), "ico": sr.Camera(eye=(0, 0, 3))}
    formats = [(f, m) for f in ("float32", "unorm24", "unorm16") for m in ("standard", "reversed", "reversed_infinite")]
    for sh in shading_names():
        for mname, mesh in (("spot", spot), ("suzanne", suz)):
            record(f"{mname}:{sh}:1024", sr.render(mesh, cams[mname], size=(1024, 1024), shading=sh))
            for f, m in formats:
                record(f"{mname}:{sh}:{f}:{m}:384", sr.render(mesh, cams[mname], size=(384, 320), shading=sh, depth_format=f, depth_mode=m))
        record(f"ico3:{sh}:1024", sr.render(ico3, cams["ico"], size=(1024, 1024), shading=sh))
    record("ico7:depth:1024", sr.render(ico7, cams["ico"], size=(1024, 1024), shading="depth"))
    for sh in ("gouraud", "normals", "phong", "flat"):
        record(f"ico7:{sh}:512", sr.render(ico7, cams["ico"], size=(512, 512), shading=sh))
        record(f"ico7:{sh}:unorm16:reversed:512", sr.render(ico7, cams["ico"], size=(512, 512), shading=sh, depth_format="unorm16", depth_mode="reversed"))
    for f, m in formats:
        record(f"ico7:depth:{f}:{m}:512", sr.render(ico7, cams["ico"], size=(512, 512), shading="depth", depth_format=f, depth_mode=m))
        record(f"ico3:phong:{f}:{m}:300", sr.render(ico3, cams["ico"], size=(300, 260), shading="phong", depth_format=f, depth_mode=m))
    # culled
    for cull in ("back", "front"):
        for mname, mesh in (("spot", spot), ("suzanne", suz)):
            for f, m in (("float32", "standard"), ("unorm16", "reversed")):
                record(f"{mname}:cull{cull}:{f}:{m}", sr.render(mesh, cams[mname], size=(400, 400), shading="normals", cull=cull, depth_format=f, depth_mode=m))
    # near-clipped: camera inside/near the mesh
    for mname, mesh, cam in (("spot", spot, sr.Camera(eye=(0.0, 0.1, 0.45), near=0.3)), ("suzanne", suz, sr.Camera(eye=(0, 0, 0.9), near=0.6)),
                             ("ico3", ico3, sr.Camera(eye=(0, 0, 0.5), near=0.1))):
        for f, m in formats:
            record(f"{mname}:nearclip:{f}:{m}", sr.render(mesh, cam, size=(320, 300), shading="gouraud", depth_format=f, depth_mode=m))
    # objects
    objs = [sr.Object(spot), sr.Object(suz, model=sr.model_matrix(translate=(0.3, 0, 0.2)), cull="back"),
            sr.Object(ico3, model=np.diag([0.5, 0.5, 0.5, 1.0]))]
    for f, m in formats:
        record(f"objects:{f}:{m}", sr.render(objs, cams["spot"], size=(360, 360), shading="phong", depth_format=f, depth_mode=m))
    # random soups with overlap and exact ties
    rng = np.random.default_rng(12)
    for trial in range(6):
        n = 300 if trial < 4 else 40
        scale = 1.6 if trial < 4 else 3.0
        p = rng.uniform(-1, 1, (n * 3, 3)) * [scale, scale, 0.8]
        if trial % 2:
            p[:, 2] = np.round(p[:, 2] * 4) / 4  # many coplanar
        faces = np.arange(n * 3).reshape(n, 3)
        dup = faces[rng.choice(n, n // 2, replace=False)]
        faces = np.concatenate([faces, dup[:, ::-1], dup[: n // 4]])  # reversed-winding duplicates and same-winding ones
        faces = faces[rng.permutation(len(faces))]
        mesh = Mesh(p.astype(np.float64), faces.astype(np.int64))
        cam = sr.Camera(eye=(0, 0, 3), near=0.5 if trial != 3 else 2.5)
        for f, m in formats:
            for sh in ("depth", "normals"):
                record(f"soup{trial}:{sh}:{f}:{m}", sr.render(mesh, cam, size=(257, 193), shading=sh, depth_format=f, depth_mode=m))
        record(f"soup{trial}:cullback", sr.render(mesh, cam, size=(257, 193), shading="flat", cull="back"))

    json.dump({"hashes": results, "stats": stats, "fields": fields}, open(out, "w"), indent=0)
    print(len(results), "renders hashed from", sr.__file__)
    return 0


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "--compare":
        sys.exit(compare(sys.argv[2], sys.argv[3]))
    if len(sys.argv) == 5 and sys.argv[3] == "--precision":
        sys.exit(main(sys.argv[1], sys.argv[2], sys.argv[4]))
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    sys.exit(main(sys.argv[1], sys.argv[2]))
