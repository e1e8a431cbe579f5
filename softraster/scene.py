"""Scenes: everything one render needs, from a TOML file or from code.

A scene file (stdlib ``tomllib``)::

    name = "monkey_phong"            # optional, default: the file's stem
    size = [512, 512]                # W, H
    shading = "phong"                # depth, linear_depth, gouraud, phong, flat, normals
    cull = "none"                    # none, back, front
    background = [0, 0, 0, 1]

    [mesh]                           # either a file ...
    file = "suzanne.obj"             # looked up beside the scene file, then in SOFTRASTER_MESH_PATH
    normalize = true                 # centre on the bounding box, fit in a sphere of radius 1
    # ... or a built-in mesh with its parameters:
    # builtin = "icosphere"
    # subdivisions = 3

    [model]                          # M = T @ Rz @ Ry @ Rx @ S
    translate = [0, 0, 0]
    rotate_deg = [0, 0, 0]
    scale = 1.0

    [camera]
    eye = [0, 0, 5]
    target = [0, 0, 0]
    up = [0, 1, 0]
    fov_y = 45.0
    near = 1.5
    far = 20.0

    [[light]]                        # one table per light; none = the default light
    position = [7.5, 5.0, 4.5]
    color = [1, 1, 1]

    [material]
    ambient = 0.1
    diffuse = 0.7
    specular = 0.5
    shininess = 32.0
    model = "phong"                  # or "blinn_phong"

Unknown keys are errors that name the key, the file and the closest known key.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import os
import tomllib
from dataclasses import dataclass, field

import numpy as np

from .camera import Camera
from .conventions import validate_size
from .errors import ParameterError, SceneError, SoftrasterError
from .framebuffer import Framebuffer
from .lighting import Material, PointLight
from .mesh import Mesh, load_mesh
from .primitives import BUILTIN_MESHES, builtin_mesh
from .transforms import model_matrix

#: Environment variable: folders (os.pathsep-separated) searched for scene meshes.
MESH_PATH_VARIABLE = "SOFTRASTER_MESH_PATH"

TOP_KEYS = {"name", "size", "shading", "cull", "background", "mesh", "model", "camera", "light", "material", "figure"}
MESH_KEYS = {"file", "builtin", "normalize"}
MODEL_KEYS = {"translate", "rotate_deg", "scale"}
CAMERA_KEYS = {"eye", "target", "up", "fov_y", "near", "far"}
LIGHT_KEYS = {"position", "color"}
MATERIAL_KEYS = {"ambient", "diffuse", "specular", "shininess", "model"}


@dataclass(frozen=True)
class MeshSpec:
    """Where a scene's mesh comes from: ``file`` (a path as written) or ``builtin`` with ``parameters``."""

    file: str | None = None
    builtin: str | None = None
    parameters: dict = field(default_factory=dict)
    normalize: bool = False

    def describe(self) -> str:
        if self.file is not None:
            return self.file
        args = ", ".join(f"{k}={v}" for k, v in sorted(self.parameters.items()))
        return f"{self.builtin}({args})"


@dataclass(frozen=True)
class Scene:
    """A fully resolved render: mesh, model transform, camera, lights, material, framebuffer.

    model_params: dict(translate, rotate_deg, scale) giving ``model`` = model_matrix(**model_params).
    path: the scene file it came from (None for scenes made in code).
    mesh_path: the file the mesh was read from (None for built-in meshes).
    """

    mesh: Mesh
    mesh_spec: MeshSpec
    camera: Camera = Camera()
    size: tuple = (512, 512)
    shading: str = "phong"
    cull: str = "none"
    background: tuple = (0.0, 0.0, 0.0, 1.0)
    model_params: dict = field(default_factory=lambda: {"translate": (0.0, 0.0, 0.0), "rotate_deg": (0.0, 0.0, 0.0), "scale": 1.0})
    lights: tuple = (PointLight(),)
    material: Material = Material()
    name: str = "scene"
    path: str | None = None
    mesh_path: str | None = None
    figure: dict | None = None

    @property
    def model(self) -> np.ndarray:
        return model_matrix(**self.model_params)

    def render(self, backend: str = "numpy", **options) -> Framebuffer:
        """Render this scene (``options`` go to the GL renderer, e.g. mode="shared")."""
        from .pipeline import render

        if backend == "gl":
            from .gl import render_gl

            return render_gl(self.mesh, self.camera, self.size, self.shading, self.model, self.cull,
                             self.background, list(self.lights), self.material, **options)
        return render(self.mesh, self.camera, self.size, self.shading, self.model, self.cull,
                      self.background, list(self.lights), self.material, backend=backend)

    def replace(self, **changes) -> "Scene":
        return dataclasses.replace(self, **changes)

    def parameters(self) -> dict:
        """Every render parameter as resolved, JSON-ready (for manifests and reports)."""
        return {
            "name": self.name,
            "mesh": self.mesh_spec.describe(),
            "mesh_normalize": self.mesh_spec.normalize,
            "mesh_sha256": mesh_digest(self.mesh),
            "faces": self.mesh.face_count,
            "size": list(self.size),
            "shading": self.shading,
            "cull": self.cull,
            "background": list(self.background),
            "model": {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.model_params.items()},
            "camera": {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(self.camera).items()},
            "lights": [{"position": list(l.position), "color": list(l.color)} for l in self.lights],
            "material": {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(self.material).items()},
        }


def mesh_digest(mesh: Mesh) -> str:
    """sha256 of the mesh's positions, faces and normals (bytes as stored)."""
    digest = hashlib.sha256()
    for array in (mesh.positions, mesh.faces, mesh.normals):
        digest.update(np.ascontiguousarray(array).tobytes())
    return digest.hexdigest()


def _unknown_keys(table: dict, known: set, where: str, path: str) -> None:
    for key in table:
        if key not in known:
            close = difflib.get_close_matches(key, sorted(known), n=1)
            hint = f"; did you mean '{close[0]}'?" if close else f"; known keys: {', '.join(sorted(known))}"
            raise SceneError(f"{path}: unknown key '{key}' in {where}{hint}")


def _table(data: dict, key: str, path: str) -> dict:
    value = data.get(key, {})
    if not isinstance(value, dict):
        raise SceneError(f"{path}: '{key}' must be a table ([{key}]), got {type(value).__name__}")
    return value


def _numbers(value, length: int, key: str, path: str) -> tuple:
    if not isinstance(value, list) or len(value) != length or not all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
    ):
        raise SceneError(f"{path}: '{key}' must be a list of {length} numbers, got {value!r}")
    return tuple(float(v) for v in value)


def _number(value, key: str, path: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SceneError(f"{path}: '{key}' must be a number, got {value!r}")
    return float(value)


def mesh_search_path(scene_folder: str | None) -> list[str]:
    """Folders searched for a scene's mesh file: the scene's folder, then SOFTRASTER_MESH_PATH."""
    folders = [scene_folder] if scene_folder else []
    folders += [p for p in os.environ.get(MESH_PATH_VARIABLE, "").split(os.pathsep) if p]
    return folders


def find_mesh_file(name: str, scene_folder: str | None) -> str:
    """Resolve a mesh file name; SceneError naming every place searched when it is nowhere."""
    if os.path.isabs(name):
        if os.path.isfile(name):
            return name
        raise SceneError(f"mesh file '{name}' not found")
    searched = []
    for folder in mesh_search_path(scene_folder):
        candidate = os.path.join(folder, name)
        searched.append(candidate)
        if os.path.isfile(candidate):
            return candidate
    where = ", ".join(searched) if searched else "(no folder: set SOFTRASTER_MESH_PATH)"
    raise SceneError(f"mesh file '{name}' not found; searched: {where}")


def load_scene_mesh(spec: MeshSpec, scene_folder: str | None) -> tuple[Mesh, str | None]:
    """The Mesh of a MeshSpec and the file it came from (None for a built-in)."""
    if spec.file is not None:
        mesh_file = find_mesh_file(spec.file, scene_folder)
        mesh = load_mesh(mesh_file)
    else:
        mesh_file = None
        mesh = builtin_mesh(spec.builtin, **spec.parameters)
    return (mesh.normalized() if spec.normalize else mesh), mesh_file


def _mesh_spec(table: dict, path: str) -> MeshSpec:
    if ("file" in table) == ("builtin" in table):
        raise SceneError(f"{path}: [mesh] needs exactly one of 'file' or 'builtin'")
    normalize = table.get("normalize", False)
    if not isinstance(normalize, bool):
        raise SceneError(f"{path}: 'mesh.normalize' must be true or false, got {normalize!r}")
    if "file" in table:
        _unknown_keys(table, MESH_KEYS, "[mesh]", path)
        if not isinstance(table["file"], str):
            raise SceneError(f"{path}: 'mesh.file' must be a string")
        return MeshSpec(file=table["file"], normalize=normalize)
    builtin = table["builtin"]
    if builtin not in BUILTIN_MESHES:
        close = difflib.get_close_matches(str(builtin), list(BUILTIN_MESHES), n=1)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        raise SceneError(f"{path}: unknown built-in mesh '{builtin}' (known: {', '.join(BUILTIN_MESHES)}){hint}")
    parameters = {k: v for k, v in table.items() if k not in MESH_KEYS}
    import inspect

    accepted = set(inspect.signature(BUILTIN_MESHES[builtin]).parameters)
    _unknown_keys(parameters, accepted, f"[mesh] of built-in '{builtin}'", path)
    return MeshSpec(builtin=builtin, parameters=parameters, normalize=normalize)


def scene_from_dict(data: dict, path: str = "<scene>", folder: str | None = None, name: str = "scene") -> Scene:
    """Build and validate a Scene from parsed TOML ``data``. Errors name ``path`` and the key."""
    _unknown_keys(data, TOP_KEYS, "the top level", path)
    mesh_table = _table(data, "mesh", path)
    if not mesh_table:
        raise SceneError(f"{path}: a [mesh] table with 'file' or 'builtin' is required")
    spec = _mesh_spec(mesh_table, path)
    model_table = _table(data, "model", path)
    _unknown_keys(model_table, MODEL_KEYS, "[model]", path)
    camera_table = _table(data, "camera", path)
    _unknown_keys(camera_table, CAMERA_KEYS, "[camera]", path)
    material_table = _table(data, "material", path)
    _unknown_keys(material_table, MATERIAL_KEYS, "[material]", path)
    light_tables = data.get("light", [])
    if isinstance(light_tables, dict):
        light_tables = [light_tables]
    if not isinstance(light_tables, list) or not all(isinstance(t, dict) for t in light_tables):
        raise SceneError(f"{path}: 'light' must be one or more [[light]] tables")
    try:
        model_params = {
            "translate": _numbers(model_table.get("translate", [0, 0, 0]), 3, "model.translate", path),
            "rotate_deg": _numbers(model_table.get("rotate_deg", [0, 0, 0]), 3, "model.rotate_deg", path),
            "scale": (_number(model_table["scale"], "model.scale", path) if not isinstance(model_table.get("scale"), list)
                      else _numbers(model_table["scale"], 3, "model.scale", path)) if "scale" in model_table else 1.0,
        }
        model_matrix(**model_params)
        camera_args = {}
        for key in ("eye", "target", "up"):
            if key in camera_table:
                camera_args[key] = _numbers(camera_table[key], 3, f"camera.{key}", path)
        for key in ("fov_y", "near", "far"):
            if key in camera_table:
                camera_args[key] = _number(camera_table[key], f"camera.{key}", path)
        camera = Camera(**camera_args)
        lights = []
        for index, table in enumerate(light_tables):
            _unknown_keys(table, LIGHT_KEYS, f"[[light]] #{index + 1}", path)
            args = {}
            if "position" in table:
                args["position"] = _numbers(table["position"], 3, "light.position", path)
            if "color" in table:
                color = table["color"]
                args["color"] = _number(color, "light.color", path) if not isinstance(color, list) else _numbers(color, 3, "light.color", path)
            lights.append(PointLight(**args))
        material_args = {}
        for key in ("ambient", "diffuse", "specular"):
            if key in material_table:
                value = material_table[key]
                material_args[key] = _numbers(value, 3, f"material.{key}", path) if isinstance(value, list) else _number(value, f"material.{key}", path)
        if "shininess" in material_table:
            material_args["shininess"] = _number(material_table["shininess"], "material.shininess", path)
        if "model" in material_table:
            material_args["model"] = material_table["model"]
        material = Material(**material_args)
        size = validate_size(_numbers(data.get("size", [512, 512]), 2, "size", path))
        shading = data.get("shading", "phong")
        from .shading import get_shader

        get_shader(shading)
        cull = data.get("cull", "none")
        from .triangle_setup import CULL_MODES

        if cull not in CULL_MODES:
            raise ParameterError("cull", f"one of {', '.join(CULL_MODES)}", cull)
        background = data.get("background", [0, 0, 0, 1])
        if not isinstance(background, list) or len(background) not in (3, 4):
            raise SceneError(f"{path}: 'background' must be a list of 3 or 4 numbers, got {background!r}")
        background = _numbers(background, len(background), "background", path)
        if len(background) == 3:
            background = background + (1.0,)
    except SceneError:
        raise
    except SoftrasterError as error:
        raise SceneError(f"{path}: {error}") from None
    scene_name = data.get("name", name)
    if not isinstance(scene_name, str):
        raise SceneError(f"{path}: 'name' must be a string")
    figure = data.get("figure")
    if figure is not None and not isinstance(figure, dict):
        raise SceneError(f"{path}: 'figure' must be a table")
    try:
        mesh, mesh_file = load_scene_mesh(spec, folder)
    except SceneError:
        raise
    except SoftrasterError as error:
        raise SceneError(f"{path}: {error}") from None
    return Scene(
        mesh=mesh, mesh_spec=spec, camera=camera, size=size, shading=shading, cull=cull, background=background,
        model_params=model_params, lights=tuple(lights) or (PointLight(),), material=material, name=scene_name,
        path=path, mesh_path=mesh_file, figure=figure,
    )


def load_scene(path) -> Scene:
    """Read and validate a scene file. SceneError names the file (and key) at fault."""
    path = os.fspath(path)
    try:
        with open(path, "rb") as handle:
            data = tomllib.load(handle)
    except FileNotFoundError:
        raise SceneError(f"{path}: no such scene file") from None
    except OSError as error:
        raise SceneError(f"{path}: cannot be read ({error.strerror})") from None
    except tomllib.TOMLDecodeError as error:
        raise SceneError(f"{path}: not valid TOML ({error})") from None
    stem = os.path.splitext(os.path.basename(path))[0]
    return scene_from_dict(data, path=path, folder=os.path.dirname(os.path.abspath(path)), name=stem)


def file_digest(path) -> str:
    """sha256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
