#!/usr/bin/env python3
"""Random scenes compared with GL in both input modes: where softraster and llvmpipe part.

    python tools/parity_sweep.py [--first 0] [--count 100] [--modes shared,full] [--objects] [--json OUT.json]

Each seed makes one scene (:func:`random_scene`, reproducible from the seed with this numpy): a
built-in mesh (icosphere, torus, cube, plane, uv_sphere; jittered half of the time) or a random
triangle soup, plain or of slivers 1e-4 thick; a camera 0.3 to 80 away in a random direction, near
0.001 to 0.9 of that distance, far 1.5 to 1e4 times near, fov 5 to 150 degrees; a size from 1 x 1
to 200 x 160; a random shading, cull, depth format, depth mode and rotation (``--objects``: 2 to 4
objects, :func:`random_objects_scene`). Each is compared
(:func:`softraster.compare.compare_scene`, the scene's own acceptance) in each mode; a line of JSON
is printed for every comparison that fails (the scene's parameters and the failures) or raises,
then a summary. Exit status 1 when any comparison failed or raised.

A measurement of the bounds, not a test: ``shared`` mode (the same clip coordinates on both sides)
is expected to pass every scene; ``full`` mode's absolute bounds were measured on frames of
ordinary scale, and docs/compare.md ("Where the default bounds do not hold") lists the kinds of
scene this sweep finds beyond them.
"""

from __future__ import annotations

import argparse
import json
import sys
import traceback
import warnings

import numpy as np


def random_mesh(rng: np.random.Generator):
    """One mesh of the sweep (see the module's docstring)."""
    import softraster as sr
    from softraster.mesh import Mesh

    kind = int(rng.integers(0, 7))
    if kind == 0:
        mesh = sr.primitives.icosphere(int(rng.integers(0, 4)))
    elif kind == 1:
        mesh = sr.primitives.torus(major_segments=int(rng.integers(3, 30)), minor_segments=int(rng.integers(3, 16)))
    elif kind == 2:
        mesh = sr.primitives.cube()
    elif kind == 3:
        mesh = sr.primitives.plane(segments_x=int(rng.integers(1, 9)), segments_y=int(rng.integers(1, 9)))
    elif kind == 4:
        mesh = sr.primitives.uv_sphere(int(rng.integers(3, 20)), int(rng.integers(3, 30)))
    else:  # a soup of n triangles; kind 6: slivers, the third corner 1e-4 off the line of the other two
        n = int(rng.integers(1, 300))
        positions = rng.normal(size=(3 * n, 3)) * rng.choice([0.01, 0.3, 1.0, 3.0])
        if kind == 6:
            positions[1::3] = positions[0::3] + rng.normal(size=(n, 3)) * 0.5
            along = rng.random((n, 1))
            positions[2::3] = (positions[0::3] + (positions[1::3] - positions[0::3]) * along
                               + rng.normal(size=(n, 3)) * 1e-4)
        mesh = Mesh(positions=positions.astype(np.float32), faces=np.arange(3 * n).reshape(n, 3), name=f"soup{kind}")
    if rng.random() < 0.5:
        jittered = mesh.positions + rng.normal(size=mesh.positions.shape) * 0.02
        mesh = Mesh(positions=jittered.astype(np.float32), faces=mesh.faces, name=mesh.name + "+jitter")
    return mesh


def random_scene(seed: int):
    """(Scene, parameters: a JSON-ready dict of what was drawn) of one seed."""
    import softraster as sr
    from softraster.scene import Scene

    rng = np.random.default_rng(seed)
    mesh = random_mesh(rng)
    distance = float(rng.choice([0.3, 1.2, 2.5, 4.0, 10.0, 80.0]))
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    eye = tuple(float(x) for x in direction * distance)
    near = float(rng.choice([0.001, 0.05, 0.5, 1.0, distance * 0.9]))
    far = float(near * rng.choice([1.5, 10.0, 100.0, 1e4]))
    target = tuple(float(x) for x in rng.normal(size=3) * 0.2)
    up = (0.0, 1.0, 0.0) if abs(direction[1]) < 0.9 else (1.0, 0.0, 0.0)
    camera = sr.Camera(eye=eye, target=target, up=up, fov_y=float(rng.choice([5.0, 30.0, 45.0, 90.0, 150.0])),
                       near=near, far=far)
    size = (int(rng.choice([1, 7, 33, 64, 128, 200])), int(rng.choice([1, 5, 31, 64, 100, 160])))
    choices = dict(shading=str(rng.choice(["depth", "flat", "gouraud", "phong", "normals", "linear_depth"])),
                   cull=str(rng.choice(["none", "none", "back", "front"])),
                   depth_format=str(rng.choice(["float32", "float32", "unorm24", "unorm16"])),
                   depth_mode=str(rng.choice(["standard", "standard", "reversed", "reversed_infinite"])))
    model = dict(translate=(0.0, 0.0, 0.0), rotate_deg=tuple(float(x) for x in rng.uniform(-180.0, 180.0, 3)),
                 scale=float(rng.choice([0.5, 1.0, 2.0])))
    scene = Scene(mesh=mesh, camera=camera, size=size, name=f"sweep{seed}").replace(model_params=model, **choices)
    parameters = dict(seed=seed, mesh=mesh.name, faces=int(mesh.faces.shape[0]), eye=list(eye), target=list(target),
                      fov_y=camera.fov_y, near=near, far=far, size=list(size),
                      model={key: list(value) if isinstance(value, tuple) else value for key, value in model.items()},
                      **choices)
    return scene, parameters


def random_objects_scene(seed: int):
    """(Scene, parameters) of one seed with ``--objects``: :func:`random_scene`'s camera, size,
    shading, depth buffer (its mesh unused), drawn with 2 or 3 objects of :func:`random_mesh`, each
    with its own model (moved, turned, scaled), shininess and cull, and, 3 times in 10, a copy of
    the first object (the same surface twice: exact depth ties, z-fighting everywhere it shows)."""
    import softraster as sr

    scene, parameters = random_scene(seed)
    rng = np.random.default_rng(10**6 + seed)
    objects, drawn = [], []
    for _ in range(int(rng.integers(2, 4))):
        mesh = random_mesh(rng)
        model = dict(translate=tuple(float(x) for x in rng.normal(size=3) * 0.3),
                     rotate_deg=tuple(float(x) for x in rng.uniform(-180.0, 180.0, 3)),
                     scale=float(rng.choice([0.3, 0.7, 1.0])))
        shininess = float(rng.choice([1.0, 8.0, 64.0]))
        cull = str(rng.choice(["none", "back", "front"]))
        objects.append(sr.Object(mesh=mesh, model=sr.model_matrix(**model), material=sr.Material(shininess=shininess),
                                 cull=cull))
        drawn.append(dict(mesh=mesh.name, faces=int(mesh.faces.shape[0]), shininess=shininess, cull=cull,
                          model={key: list(value) if isinstance(value, tuple) else value for key, value in model.items()}))
    if rng.random() < 0.3:
        objects.append(sr.Object(mesh=objects[0].mesh, model=objects[0].model, cull="none"))
        drawn.append(dict(copy_of=0))
    parameters = {key: value for key, value in parameters.items() if key not in ("mesh", "faces", "model", "cull")}
    return scene.replace(objects=tuple(objects)), dict(parameters, objects=drawn)


def sweep(first: int, count: int, modes: tuple, out=sys.stdout, objects: bool = False) -> list[dict]:
    """Compare the scenes of seeds first .. first + count - 1 (:func:`random_scene`, or
    :func:`random_objects_scene` with ``objects``) in each of ``modes``; print (and return) a dict
    per comparison that failed or raised."""
    from softraster.compare import compare_scene

    problems = []
    for seed in range(first, first + count):
        scene, parameters = (random_objects_scene if objects else random_scene)(seed)
        for mode in modes:
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # "nothing covered" and the like: the comparison says it
                    comparison = compare_scene(scene, mode=mode)
                problem = None if comparison.passed else dict(parameters, mode=mode, failures=comparison.failures)
            except Exception as error:  # a raise is a finding too: reported, the sweep goes on
                problem = dict(parameters, mode=mode, error=f"{type(error).__name__}: {error}",
                               traceback=traceback.format_exc(limit=4))
            if problem is not None:
                problems.append(problem)
                print(json.dumps(problem), file=out, flush=True)
    return problems


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--first", type=int, default=0, help="the first seed")
    parser.add_argument("--count", type=int, default=100, help="how many seeds")
    parser.add_argument("--modes", default="shared,full", help="comma-separated input modes")
    parser.add_argument("--objects", action="store_true", help="scenes of 2 to 4 objects (random_objects_scene)")
    parser.add_argument("--json", help="write the failures there as a JSON list")
    arguments = parser.parse_args(argv)
    modes = tuple(mode.strip() for mode in arguments.modes.split(",") if mode.strip())
    from softraster.gl.programs import MODES

    if not modes or any(mode not in MODES for mode in modes):
        parser.error(f"--modes: expected a comma-separated list of {', '.join(MODES)}, got {arguments.modes!r}")
    if arguments.count < 0:
        parser.error(f"--count: expected a whole number >= 0, got {arguments.count}")
    problems = sweep(arguments.first, arguments.count, modes, objects=arguments.objects)
    by_mode = {mode: sum(1 for p in problems if p["mode"] == mode) for mode in modes}
    print(f"{arguments.count} scenes{' of several objects' if arguments.objects else ''} (seeds {arguments.first} to {arguments.first + arguments.count - 1}): "
          + ", ".join(f"{mode} {by_mode[mode]} failed" for mode in modes))
    if arguments.json:
        with open(arguments.json, "w") as stream:
            json.dump(problems, stream, indent=1)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
