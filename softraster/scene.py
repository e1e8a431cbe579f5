"""Scenes: everything one render needs, from a TOML file or from code.

A scene file (stdlib ``tomllib``)::

    name = "monkey_phong"            # optional, default: the file's stem
    size = [512, 512]                # W, H
    shading = "phong"                # depth, linear_depth, gouraud, phong, flat, normals
    cull = "none"                    # none, back, front
    background = [0, 0, 0, 1]
    precision = "float32"            # the lit shadings' arithmetic: float32 (GLSL's) or float64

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

    [figure]                         # optional: makes the file a figure (``softraster figures``)
    title = "Figure 10"
    caption = "Gouraud (left), Phong (middle), flat (right)."
    columns = 3                      # optional; default: all panels in one row up to 5
    panels = [                       # each panel: a label and overrides of the scene above
        { label = "Gouraud", shading = "gouraud" },
        { label = "near 2.5", camera.near = 2.5 },     # dotted keys = merged into [camera]
    ]
    # ... or a sweep of one parameter (a dotted key of this file), one panel per value:
    # sweep = { parameter = "camera.fov_y", values = [30, 60, 90], label = "fov {value:g} deg" }
    # With both, the panels are the rows and the sweep the columns.

Panel overrides are merged into the scene's tables key by key, except ``mesh`` and
``light``, which a panel replaces as a whole. A panel's scene is validated like a file.

Unknown keys are errors that name the key, the file and the closest known key.

Meshes named by ``mesh.file`` are looked up beside the scene file, then in the folders of
SOFTRASTER_MESH_PATH; when that variable is unset, in the project's shared mesh folder
(``<repo>/../shared/meshes``) if it exists (:func:`mesh_search_path`, the one place).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import re
import tomllib
from dataclasses import dataclass, field

import numpy as np

from .backends import check_gl_mode
from .camera import Camera
from .conventions import checked_flag, matrix_product, validate_size, vector_length
from .depth_buffer import DEPTH_FORMATS, DEPTH_MODES
from .errors import (MeshError, ParameterError, SceneError, SoftrasterError, checked_path, closest_name, did_you_mean,
                     shown, warn)
from .files import refuse_irregular_file
from .framebuffer import Framebuffer
from .lighting import Material, PointLight, checked_lights, checked_material
from .mesh import DEFAULT_MESH_FOLDER, MESH_PATH_VARIABLE, Mesh, bounding_sphere, load_mesh, mesh_search_path  # noqa: F401
from .mesh import find_mesh_file as _find_mesh_file
from .objects import Object
from .pipeline import render_with
from .primitives import BUILTIN_MESHES, builtin_mesh
from .settings import RenderSettings
from .shading import PRECISIONS, get_shader
from .transforms import model_matrix
from .triangle_setup import CULL_MODES, validate_cull
from .validate import background_color, check_mesh_and_camera, validated_model

TOP_KEYS = {"name", "size", "shading", "cull", "background", "mesh", "model", "camera", "light", "material", "figure",
            "object", "depth_format", "depth_mode", "precision"}
#: The keys of an [[object]] table (several objects, drawn in order): the one-mesh scene's tables.
OBJECT_KEYS = {"mesh", "model", "material", "cull"}
#: Keys a scene of [[object]] tables must not have at the top level (each object has its own).
PER_OBJECT_KEYS = {"mesh", "model", "material", "cull"}
MESH_KEYS = {"file", "builtin", "normalize"}
MODEL_KEYS = {"translate", "rotate_deg", "scale"}
CAMERA_KEYS = {"eye", "target", "up", "fov_y", "near", "far"}
LIGHT_KEYS = {"position", "color"}
MATERIAL_KEYS = {"ambient", "diffuse", "specular", "shininess", "model"}
FIGURE_KEYS = {"title", "caption", "columns", "panels", "sweep", "overlay"}
#: What a figure may draw over its panels: "zfight_boundary" (softraster.zfight's predicted boundary).
FIGURE_OVERLAYS = ("zfight_boundary",)
SWEEP_KEYS = {"parameter", "values", "label"}
#: What a figure panel may set: a label and any scene key but ``name`` and ``figure``.
PANEL_KEYS = {"label"} | (TOP_KEYS - {"name", "figure"})
#: Tables a panel replaces as a whole; the other tables are merged key by key.
REPLACED_TABLES = {"mesh", "light"}
#: The keys of each table of a scene file (``mesh`` also takes a built-in's parameters).
TABLE_KEYS = {"model": MODEL_KEYS, "camera": CAMERA_KEYS, "material": MATERIAL_KEYS, "light": LIGHT_KEYS}
#: Top-level keys that hold a value rather than a table.
VALUE_KEYS = {"size", "shading", "cull", "background", "depth_format", "depth_mode", "precision"}

#: The render parameters that :meth:`Scene.parameters` names only when they differ from these
#: defaults (an absent one is its default: :func:`softraster.golden_check.parameter_changes`).
OPTIONAL_PARAMETERS = {"precision": "float32", "depth_format": "float32", "depth_mode": "standard"}

#: Room left around the mesh's bounding sphere by :func:`fit_camera` (1.0: the sphere touches the frame).
FIT_MARGIN = 1.05


#: Scene.model_params of no transform: the arguments of softraster.transforms.model_matrix, its defaults.
DEFAULT_MODEL_PARAMS = {"translate": (0.0, 0.0, 0.0), "rotate_deg": (0.0, 0.0, 0.0), "scale": 1.0}


@dataclass(frozen=True)
class MeshSpec:
    """Where a scene's mesh comes from: ``file`` (a path as written) or ``builtin`` with ``parameters``;
    neither (``MeshSpec()``, a Scene's default): a mesh made in code, which the Scene holds and no
    file or built-in can make again (:func:`load_scene_mesh` refuses it, a scene file cannot name it)."""

    file: str | None = None
    builtin: str | None = None
    parameters: dict = field(default_factory=dict)
    normalize: bool = False

    def __post_init__(self):
        """ParameterError naming the field unless at most one of ``file`` and ``builtin`` is a str
        (the other None), ``parameters`` a dict (empty without a built-in) and ``normalize`` a bool."""
        if self.file is not None and self.builtin is not None:
            raise ParameterError("mesh_spec", "one of file and builtin, or neither for a mesh made in code",
                                 f"file={self.file!r}, builtin={self.builtin!r}")
        object.__setattr__(self, "file", optional_path("mesh_spec.file", self.file))
        if self.builtin is not None and not isinstance(self.builtin, str):
            raise ParameterError("mesh_spec.builtin", "a built-in mesh's name (a str)", type(self.builtin).__name__)
        if not isinstance(self.parameters, dict):
            raise ParameterError("mesh_spec.parameters", "a dict of the built-in mesh's parameters",
                                 type(self.parameters).__name__)
        if self.builtin is None and self.parameters:
            raise ParameterError("mesh_spec.parameters", "no parameters without a built-in mesh", self.parameters)
        object.__setattr__(self, "normalize", checked_flag("mesh_spec.normalize", self.normalize))

    @property
    def in_memory(self) -> bool:
        """Whether the mesh was made in code (neither a file nor a built-in)."""
        return self.file is None and self.builtin is None

    def describe(self) -> str:
        if self.file is not None:
            return self.file
        if self.builtin is None:
            return "(a mesh made in code)"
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
    mesh_spec: MeshSpec = field(default_factory=MeshSpec)  # MeshSpec(): a mesh made in code
    camera: Camera = Camera()
    size: tuple = (512, 512)
    shading: str = "phong"
    cull: str = "none"
    background: tuple = (0.0, 0.0, 0.0, 1.0)
    model_params: dict = field(default_factory=lambda: dict(DEFAULT_MODEL_PARAMS))
    lights: tuple = (PointLight(),)
    material: Material = Material()
    name: str = "scene"
    path: str | None = None
    mesh_path: str | None = None
    figure: dict | None = None
    objects: tuple | None = None
    object_specs: tuple | None = None
    depth_format: str = "float32"
    depth_mode: str = "standard"
    precision: str = "float32"

    def __post_init__(self):
        """Every field checked, however the Scene is made (a scene file, code, :meth:`replace`):
        ParameterError naming the field. model_params is stored with all its keys
        (:func:`_checked_model_params`), lights and objects as tuples; the render parameters are
        checked by building the render record (:meth:`render_settings`)."""
        check_mesh_and_camera(self.mesh, self.camera)
        if not isinstance(self.mesh_spec, MeshSpec):
            raise ParameterError("mesh_spec", "a softraster.scene.MeshSpec", type(self.mesh_spec).__name__)
        params, matrix = _checked_model_params(self.model_params)
        object.__setattr__(self, "model_params", params)
        object.__setattr__(self, "_model", matrix)  # made once (model_matrix of model_params): :attr:`model`
        object.__setattr__(self, "lights", checked_lights("lights", self.lights))
        checked_material("material", self.material)
        if not isinstance(self.name, str):
            raise ParameterError("name", "a str", type(self.name).__name__)
        for key in ("path", "mesh_path"):
            object.__setattr__(self, key, optional_path(key, getattr(self, key)))
        if self.figure is not None and not isinstance(self.figure, dict):
            raise ParameterError("figure", "None or a [figure] table as validate_figure returns it (a dict)",
                                 type(self.figure).__name__)
        settings = self.render_settings()  # camera, size, shading, cull, background, lights, material, depth, objects
        object.__setattr__(self, "objects", settings.objects)
        object.__setattr__(self, "size", settings.size)  # as checked: Python ints, JSON-ready (parameters())
        background = tuple(float(v) for v in np.asarray(self.background, dtype=np.float64).reshape(-1))  # checked above
        object.__setattr__(self, "background", background)  # Python floats as given (numpy scalars too), JSON-ready
        _check_object_specs(self.object_specs, self.objects)

    @property
    def model(self) -> np.ndarray:
        """(4, 4) float64: model_matrix(**model_params), made once when the scene is (a copy each time)."""
        return self._model.copy()

    def render(self, backend: str = "numpy", mode: str = "full") -> Framebuffer:
        """Render this scene; ``mode`` is the GL input mode with backend="gl" ("full" or "shared").

        A render that covers no pixel warns (SoftrasterWarning) with the reason, counted from the
        pipeline's stages (:func:`softraster.pipeline.render_with`). With backend="gl" the
        shading is GL's float32 whatever ``precision`` says, silently (the viewer and compare
        render so every frame; ``sr.render`` and ``softraster render`` warn). Vertices that overflow
        float32 become infinite and are dropped with the NaN warning, without numpy's
        RuntimeWarning."""
        check_gl_mode(mode)  # named as here (render_with calls it gl_mode)
        with np.errstate(over="ignore", invalid="ignore"):  # huge / infinite vertices: dropped and counted
            return render_with(self.mesh if self.objects is None else None, self.render_settings(), backend, mode)

    def render_settings(self) -> RenderSettings:
        """This scene as the render record (:class:`softraster.settings.RenderSettings`): its camera,
        size, shading, background, lights and depth buffer, and either its objects or its one
        mesh's model, cull and material."""
        if self.objects is not None:
            return RenderSettings(self.camera, self.size, self.shading, None, "none", self.background,
                                  list(self.lights), None, self.depth_format, self.depth_mode, self.objects,
                                  self.precision)
        return RenderSettings(self.camera, self.size, self.shading, self.model, self.cull, self.background,
                              list(self.lights), self.material, self.depth_format, self.depth_mode, None,
                              self.precision)

    def fitted(self, carry_lights: bool = False) -> "Scene":
        """A copy whose camera frames the mesh (:func:`fit_camera`). carry_lights: the lights move
        with the view (:func:`carried_lights`), so that they light the framed mesh as they lit the
        view before: what the command line does for a mesh file given on its own with the default
        light (an off-centre mesh was lit from the side, darker than its figures)."""
        camera = fit_camera(self.camera, self.mesh, self.size, self.model)
        if not checked_flag("carry_lights", carry_lights):
            return self.replace(camera=camera)
        return self.replace(camera=camera, lights=carried_lights(self.lights, self.camera, camera))

    def replace(self, **changes) -> "Scene":
        """A copy with some fields changed, checked as a scene file's are: ParameterError naming
        the field for an unknown field or a bad value (every render parameter is checked by
        building the render record, :meth:`render_settings`)."""
        fields = [item.name for item in dataclasses.fields(self)]
        for key in changes:
            if key not in fields:
                close = closest_name(key, fields)
                raise ParameterError(f"Scene.replace({key}=...)", "a field of Scene"
                                     + (f" (did you mean {close!r}?)" if close else f": {', '.join(fields)}"), key)
        if changes.get("objects", self.objects) is not None:  # a scene of objects: no one-mesh field to change
            ignored = [key for key in ONE_MESH_FIELDS if key in changes and not _same(changes[key], getattr(self, key))]
            if ignored:
                raise ParameterError(f"Scene.replace({ignored[0]}=...)", "no change of the one-mesh fields "
                                     f"({', '.join(ONE_MESH_FIELDS)}) in a scene of objects: each sr.Object has its own "
                                     "mesh, model, material and cull (replace objects, or set objects=None)", ignored)
        if "objects" in changes and changes["objects"] is not self.objects and "object_specs" not in changes:
            changes["object_specs"] = None  # the old specs describe the old objects
        return dataclasses.replace(self, **changes)  # checked by __post_init__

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
            **self._extra_parameters(),
        }

    def _extra_parameters(self) -> dict:
        """Depth format and mode and the precision (when not their :data:`OPTIONAL_PARAMETERS`
        defaults: the manifests of golden sets made before they existed stay valid) and the
        objects (for [[object]] scenes)."""
        extra = {key: getattr(self, key) for key, default in OPTIONAL_PARAMETERS.items()
                 if getattr(self, key) != default}
        if self.objects is not None:
            extra["objects"] = [
                {**({"mesh": spec["mesh"].describe(), "mesh_normalize": spec["mesh"].normalize} if spec is not None
                    else {"mesh": item.mesh.name}),
                 "mesh_sha256": mesh_digest(item.mesh), "faces": item.mesh.face_count,
                 "model": ({k: (list(v) if isinstance(v, tuple) else v) for k, v in spec["model"].items()}
                           if spec is not None else {"matrix": item.model.tolist()}),  # objects made in code
                 "material": {k: (list(v) if isinstance(v, tuple) else v)
                              for k, v in dataclasses.asdict(item.material).items()},
                 "cull": item.cull}
                for spec, item in zip(self.object_specs or (None,) * len(self.objects), self.objects)]
        return extra


#: The fields of a one-mesh Scene that a scene of objects (``Scene.objects``) does not render with:
#: each object has its own (:meth:`Scene.replace` refuses to change them there).
ONE_MESH_FIELDS = ("mesh", "mesh_spec", "mesh_path", "model_params", "material", "cull")


def _same(new, old) -> bool:
    """Whether a field's new value is its old one (the same object, or equal; arrays never compared)."""
    if new is old:
        return True
    try:
        return bool(new == old)
    except Exception:  # noqa: BLE001 - an array or an object without a plain ==: not the same
        return False


def checked_scene(scene, name: str = "scene") -> "Scene":
    """``scene`` if it is a :class:`Scene`, else ParameterError naming ``name``: the one check of
    the functions that take a Scene (render_golden, run_stages, compare_scene, ...)."""
    if not isinstance(scene, Scene):
        raise ParameterError(name, "a softraster Scene (softraster.load_scene)", type(scene).__name__)
    return scene


def optional_path(name: str, value) -> str | None:
    """``value`` as a str when it is one or an os.PathLike of str (a pathlib.Path), None for None;
    else ParameterError naming ``name``: a Scene's path and mesh_path, a MeshSpec's file."""
    if value is None:
        return None
    path = os.fspath(value) if isinstance(value, os.PathLike) else value
    if not isinstance(path, str):
        raise ParameterError(name, "None or a path (a str or a pathlib.Path)", type(value).__name__)
    return path


def _check_object_specs(specs, objects) -> None:
    """ParameterError naming ``object_specs`` unless it is None (objects made in code, or none) or,
    for a scene of objects, one dict per object with its ``mesh`` (a MeshSpec) and ``model`` (its
    model_params), as a scene file's [[object]] tables give them."""
    if specs is None:
        return
    count = 0 if objects is None else len(objects)
    if objects is None or not (isinstance(specs, (list, tuple)) and len(specs) == count and all(
            isinstance(spec, dict) and isinstance(spec.get("mesh"), MeshSpec) and isinstance(spec.get("model"), dict)
            for spec in specs)):
        expected = ("None for a scene without objects" if objects is None else
                    f"None or one dict {{mesh: MeshSpec, model: model_params}} per object ({count})")
        raise ParameterError("object_specs", expected, type(specs).__name__ if not isinstance(specs, (list, tuple))
                             else f"{len(specs)} item(s)")


def _checked_model_params(params) -> tuple[dict, np.ndarray]:
    """(``params`` as Scene.model_params, its model matrix (4, 4)): a dict of some of the keys of
    :data:`DEFAULT_MODEL_PARAMS` whose values model_matrix takes (each checked there), with the
    missing ones at their defaults."""
    keys = ", ".join(DEFAULT_MODEL_PARAMS)
    if not isinstance(params, dict):
        raise ParameterError("model_params", f"a dict of {keys}", type(params).__name__)
    unknown = sorted(set(params) - set(DEFAULT_MODEL_PARAMS))
    if unknown:
        raise ParameterError("model_params", f"keys among {keys}", unknown[0])
    full = {**DEFAULT_MODEL_PARAMS, **params}
    return full, model_matrix(**full)  # bad values are ParameterErrors naming them


def mesh_digest(mesh: Mesh) -> str:
    """sha256 of the mesh's positions, faces and normals (bytes as stored)."""
    if not isinstance(mesh, Mesh):
        raise ParameterError("mesh", "a softraster Mesh", type(mesh).__name__)
    digest = hashlib.sha256()
    for array in (mesh.positions, mesh.faces, mesh.normals):
        digest.update(np.ascontiguousarray(array).tobytes())
    return digest.hexdigest()


def _unknown_keys(table: dict, known: set, where: str, path: str) -> None:
    for key in table:
        if key not in known:
            close = closest_name(key, sorted(known))
            hint = f"; did you mean '{close}'?" if close else f"; known keys: {', '.join(sorted(known))}"
            raise SceneError(f"{path}: unknown key {shown(key)!r} in {where}{hint}{_top_level_hint(key, where)}")


def _top_level_hint(key, where: str) -> str:
    """For a top-level key found inside a table (written below a [table] header, where TOML puts it
    in that table): how to mend it; "" for any other key."""
    if where == "the top level" or key not in VALUE_KEYS | {"name"}:  # (the tables are written as [table] headers)
        return ""
    return (f" ('{key}' is a top-level key: in TOML a key written below a [table] header belongs to that table; "
            f"move it above the first table)")


def _table(data: dict, key: str, path: str) -> dict:
    value = data.get(key, {})
    if not isinstance(value, dict):
        raise SceneError(f"{path}: '{key}' must be a table ([{key}]), got {type(value).__name__}")
    return value


def _numbers(value, length: int, key: str, path: str) -> tuple:
    if not isinstance(value, list) or len(value) != length or not all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
    ):
        raise SceneError(f"{path}: '{key}' must be a list of {length} numbers, got {shown(value)!r}")
    return tuple(_as_float(v, key, path) for v in value)


def _number(value, key: str, path: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SceneError(f"{path}: '{key}' must be a number, got {shown(value)!r}")
    return _as_float(value, key, path)


def _as_float(value, key: str, path: str) -> float:
    """``float(value)`` of a scene file's number; SceneError for a TOML integer beyond the range of
    a float (more than about 1.8e308: float() raises OverflowError)."""
    try:
        return float(value)
    except OverflowError:
        digits = int(abs(value).bit_length() * 0.30103) + 1  # str() of it may exceed Python's 4300-digit limit
        raise SceneError(f"{path}: '{key}' must be a finite number, got an integer of about {digits} digits "
                         "(beyond the range of a float, about 1.8e308)") from None


def find_mesh_file(name: str, scene_folder: str | None) -> str:
    """Resolve a scene's mesh file name (softraster.mesh.find_mesh_file, the one search rule);
    SceneError naming every place searched when it is nowhere."""
    try:
        return _find_mesh_file(name, scene_folder)
    except MeshError as error:
        raise SceneError(str(error)) from None


def fit_camera(camera: Camera, mesh: Mesh, size=(512, 512), model=None) -> Camera:
    """``camera`` moved to frame ``mesh`` (after ``model``): it looks at the centre of the mesh's
    bounding sphere from the same direction, with the same up and field of view, from the distance
    at which the sphere fits the narrower of the two fields of view (with :data:`FIT_MARGIN`),
    and near / far just outside the sphere. The camera is returned unchanged, with a warning naming
    why, when the mesh has no finite extent (a single point, or coordinates so large that the
    distance overflows) or so small an extent that no camera frames it (a radius of 1e-19: near
    below the least near a Camera takes); silently when no position is finite at all (the
    render says so).
    ParameterError naming ``camera``, ``mesh``, ``size`` or ``model`` for a bad one."""
    check_mesh_and_camera(mesh, camera)
    width, height = validate_size(size)
    matrix = validated_model(model)
    with np.errstate(over="ignore", invalid="ignore"):
        points = matrix_product(mesh.finite_positions(), matrix[:3, :3].T) + matrix[:3, 3]
    points = points[np.all(np.isfinite(points), axis=1)]
    if points.shape[0] == 0:
        return camera
    centre, radius = bounding_sphere(points)
    eye, target = np.asarray(camera.eye), np.asarray(camera.target)
    direction = (eye - target) / vector_length(eye - target)
    half = math.radians(camera.fov_y) / 2.0  # Python's math (the C library's), not numpy's per-CPU SIMD kernels
    narrower = min(half, math.atan(math.tan(half) * width / height))
    with np.errstate(over="ignore", invalid="ignore"):
        distance = FIT_MARGIN * float(radius) / math.sin(narrower)
        near, far = (distance - radius) * 0.99, (distance + radius) * 1.01
        new_eye = centre + distance * direction
    if not (radius > 0 and np.isfinite(far) and near > 0 and np.all(np.isfinite(new_eye)) and far > near):
        return _not_framed(camera, mesh, float(radius), "its extent is a single point" if not radius > 0 else
                           f"the distance it needs ({shown(float(distance))}) gives no near and far planes in floating point")
    try:
        return camera.replace(eye=tuple(new_eye), target=tuple(centre), near=float(near), far=float(far))
    except ParameterError as error:  # e.g. the new eye coincides with the target in float64
        return _not_framed(camera, mesh, float(radius), f"the framing camera is refused ({error})")


def _not_framed(camera: Camera, mesh: Mesh, radius: float, why: str) -> Camera:
    """``camera``, with a warning that :func:`fit_camera` could not frame ``mesh`` and why (a fit
    that was asked for is never skipped silently)."""
    hint = "" if not radius > 0 else "; scale the mesh up (--scale or --normalize; normalize = true in [mesh])"
    warn(f"fit: mesh '{mesh.name}' (bounding sphere radius {shown(radius)}) cannot be framed: {why}; the camera "
         f"is kept (eye {shown(tuple(float(x) for x in camera.eye))}){hint}")
    return camera


def carried_lights(lights, before: Camera, after: Camera) -> tuple:
    """The point lights ``lights`` moved with the view from camera ``before`` to ``after``, which
    looks the same way (:func:`fit_camera` only moves and scales the view): each position p goes to
    ``after.target + (p - before.target) * d_after / d_before``, d the eye's distance to its target.
    A light that would land beyond the coordinates a light may have stays where it was."""
    before_target, after_target = np.asarray(before.target, float), np.asarray(after.target, float)
    scale = (vector_length(np.asarray(after.eye, float) - after_target)
             / vector_length(np.asarray(before.eye, float) - before_target))
    moved = []
    for light in checked_lights("lights", lights):
        try:
            position = after_target + (np.asarray(light.position) - before_target) * scale
            moved.append(dataclasses.replace(light, position=tuple(float(v) for v in position)))
        except ParameterError:  # beyond COORDINATE_MAX: the light as it was
            moved.append(light)
    return tuple(moved)


#: Recently loaded meshes (Mesh is immutable, so sharing is safe): key -> Mesh. A figure's
#: panels load the same mesh many times; files are keyed by path, size and mtime.
_MESH_CACHE: dict = {}
_MESH_CACHE_SIZE = 8


def _cached(key, make):
    try:
        hash(key)
    except TypeError:
        return make()
    if key in _MESH_CACHE:
        _MESH_CACHE[key] = _MESH_CACHE.pop(key)  # most recent last
        return _MESH_CACHE[key]
    mesh = make()
    _MESH_CACHE[key] = mesh
    while len(_MESH_CACHE) > _MESH_CACHE_SIZE:
        _MESH_CACHE.pop(next(iter(_MESH_CACHE)))
    return mesh


def load_scene_mesh(spec: MeshSpec, scene_folder: str | None) -> tuple[Mesh, str | None]:
    """The Mesh of a MeshSpec and the file it came from (None for a built-in)."""
    if not isinstance(spec, MeshSpec):
        raise ParameterError("spec", "a softraster.scene.MeshSpec", type(spec).__name__)
    if spec.in_memory:
        raise ParameterError("spec", "a MeshSpec of a file or a built-in mesh (a mesh made in code has no "
                             "source to load it from again)", "MeshSpec()")
    if spec.file is not None:
        mesh_file = find_mesh_file(spec.file, scene_folder)
        stat = os.stat(mesh_file)
        key = ("file", os.path.abspath(mesh_file), stat.st_size, stat.st_mtime_ns, spec.normalize)
        make = lambda: load_mesh(mesh_file)  # noqa: E731
    else:
        mesh_file = None
        key = ("builtin", spec.builtin, tuple(sorted(spec.parameters.items())), spec.normalize)
        make = lambda: builtin_mesh(spec.builtin, **spec.parameters)  # noqa: E731
    mesh = _cached(key, lambda: make().normalized() if spec.normalize else make())
    return mesh, mesh_file


def _mesh_spec(table: dict, path: str) -> MeshSpec:
    if ("file" in table) == ("builtin" in table):
        raise SceneError(f"{path}: [mesh] needs exactly one of 'file' or 'builtin'")
    normalize = table.get("normalize", False)
    if not isinstance(normalize, bool):
        raise SceneError(f"{path}: 'mesh.normalize' must be true or false, got {shown(normalize)!r}")
    if "file" in table:
        _unknown_keys(table, MESH_KEYS, "[mesh]", path)
        if not isinstance(table["file"], str):
            raise SceneError(f"{path}: 'mesh.file' must be a string")
        return MeshSpec(file=table["file"], normalize=normalize)
    builtin = table["builtin"]
    if not isinstance(builtin, str):
        raise SceneError(f"{path}: 'mesh.builtin' must be a string (one of {', '.join(BUILTIN_MESHES)}), got {shown(builtin)!r}")
    try:
        _builtin_function(builtin)  # the one check of a built-in's name, with the closest one
    except SceneError as error:
        raise SceneError(f"{path}: {error}") from None
    parameters = {k: v for k, v in table.items() if k not in MESH_KEYS}
    try:
        check_builtin_parameters(builtin, parameters)
    except SoftrasterError as error:
        hint = next((_top_level_hint(key, "[mesh]") for key in parameters if _top_level_hint(key, "[mesh]")), "")
        raise SceneError(f"{path}: [mesh]: {error}{hint}") from None
    return MeshSpec(builtin=builtin, parameters=parameters, normalize=normalize)


def builtin_parameters(name: str) -> dict:
    """{parameter: default} of the built-in mesh ``name`` (its function's signature); SceneError
    for an unknown name (:func:`_builtin_function`)."""
    import inspect

    return {key: p.default for key, p in inspect.signature(_builtin_function(name)).parameters.items()}


def _builtin_function(name):
    """The function of the built-in mesh ``name``, else SceneError listing them (and the closest)."""
    if not isinstance(name, str) or name not in BUILTIN_MESHES:
        raise SceneError(f"unknown built-in mesh {shown(name)!r} (known: {', '.join(BUILTIN_MESHES)})"
                         f"{did_you_mean(name, BUILTIN_MESHES)}")
    return BUILTIN_MESHES[name]


def check_builtin_parameters(name, parameters: dict) -> None:
    """SceneError for an unknown built-in mesh or parameter, listing the valid ones with their
    defaults (and the closest name); the values are checked by the mesh function itself. The one
    check of scene files' [mesh] tables and the command line's ``name:key=value``."""
    accepted = builtin_parameters(name)
    if not isinstance(parameters, dict):
        raise SceneError(f"built-in mesh '{name}': parameters must be a table of name = value, got "
                         f"{type(parameters).__name__}")
    for key in parameters:
        if key not in accepted:
            close = closest_name(key, accepted)
            hint = f"did you mean '{close}'? " if close else ""
            listing = ", ".join(f"{k} (default {v!r})" for k, v in accepted.items()) or "none"
            raise SceneError(f"built-in mesh '{name}' has no parameter {shown(key)!r}; {hint}its parameters: {listing}")


def _model_params(model_table: dict, path: str, where: str = "model") -> dict:
    """translate / rotate_deg / scale of a [model] table, validated (SceneError naming ``where``)."""
    _unknown_keys(model_table, MODEL_KEYS, f"[{where}]", path)
    try:
        params = {
            "translate": _numbers(model_table.get("translate", [0, 0, 0]), 3, f"{where}.translate", path),
            "rotate_deg": _numbers(model_table.get("rotate_deg", [0, 0, 0]), 3, f"{where}.rotate_deg", path),
            "scale": (_number(model_table["scale"], f"{where}.scale", path) if not isinstance(model_table.get("scale"), list)
                      else _numbers(model_table["scale"], 3, f"{where}.scale", path)) if "scale" in model_table else 1.0,
        }
        model_matrix(**params)
    except SceneError:
        raise
    except SoftrasterError as error:
        raise SceneError(f"{path}: [{where}]: {error}") from None
    return params


def _material(material_table: dict, path: str, where: str = "material") -> Material:
    """A Material from a [material] table (SceneError naming ``where`` and the key)."""
    _unknown_keys(material_table, MATERIAL_KEYS, f"[{where}]", path)
    args = {}
    try:
        for key in ("ambient", "diffuse", "specular"):
            if key in material_table:
                value = material_table[key]
                args[key] = (_numbers(value, 3, f"{where}.{key}", path) if isinstance(value, list)
                             else _number(value, f"{where}.{key}", path))
        if "shininess" in material_table:
            args["shininess"] = _number(material_table["shininess"], f"{where}.shininess", path)
        if "model" in material_table:
            args["model"] = material_table["model"]
        return Material(**args)
    except SceneError:
        raise
    except SoftrasterError as error:
        raise SceneError(f"{path}: [{where}]: {error}") from None


def _scene_objects(data: dict, path: str, folder: str | None) -> tuple[tuple, tuple]:
    """The [[object]] tables of a scene: (Objects, specs), in draw order. SceneError for a bad
    table, naming its number (``[[object]] #k``) and key."""
    tables = data["object"]
    if isinstance(tables, dict):
        tables = [tables]
    if not isinstance(tables, list) or not tables or not all(isinstance(t, dict) for t in tables):
        raise SceneError(f"{path}: 'object' must be one or more [[object]] tables")
    both = sorted(PER_OBJECT_KEYS & set(data))
    if both:
        raise SceneError(f"{path}: a scene of [[object]] tables gives {', '.join(both)} per object, not at the "
                         f"top level (found top-level {', '.join(both)})")
    objects, specs = [], []
    for number, table in enumerate(tables, start=1):
        where = f"[[object]] #{number}"
        _unknown_keys(table, OBJECT_KEYS, where, path)
        mesh_table = table.get("mesh")
        if not isinstance(mesh_table, dict) or not mesh_table:
            raise SceneError(f"{path}: {where} needs a [object.mesh] table with 'file' or 'builtin'")
        for key in ("model", "material"):
            if key in table and not isinstance(table[key], dict):
                raise SceneError(f"{path}: {where}: '{key}' must be a table ([object.{key}])")
        spec = _mesh_spec(mesh_table, f"{path}: {where}")
        params = _model_params(table.get("model", {}), path, f"object #{number} model")
        material = _material(table.get("material", {}), path, f"object #{number} material")
        cull = table.get("cull", "none")
        if not isinstance(cull, str) or cull not in CULL_MODES:
            raise SceneError(f"{path}: {where}: 'cull' must be one of {', '.join(CULL_MODES)}, got {shown(cull)!r}")
        try:
            mesh, mesh_file = load_scene_mesh(spec, folder)
        except SoftrasterError as error:
            raise SceneError(f"{path}: {where}: {error}") from None
        objects.append(Object(mesh, model_matrix(**params), material, cull))
        specs.append({"mesh": spec, "model": params, "mesh_path": mesh_file})
    return tuple(objects), tuple(specs)


def _precision_key(data: dict, path: str) -> str:
    """The scene's ``precision`` (SceneError naming the key)."""
    precision = data.get("precision", OPTIONAL_PARAMETERS["precision"])
    if not isinstance(precision, str) or precision not in PRECISIONS:
        raise SceneError(f"{path}: 'precision' must be one of {', '.join(PRECISIONS)}, got {shown(precision)!r}")
    return precision


def _depth_keys(data: dict, path: str) -> tuple[str, str]:
    """depth_format and depth_mode of a scene (SceneError naming the key)."""
    depth_format = data.get("depth_format", "float32")
    if not isinstance(depth_format, str) or depth_format not in DEPTH_FORMATS:
        raise SceneError(f"{path}: 'depth_format' must be one of {', '.join(DEPTH_FORMATS)}, got {shown(depth_format)!r}")
    depth_mode = data.get("depth_mode", "standard")
    if not isinstance(depth_mode, str) or depth_mode not in DEPTH_MODES:
        raise SceneError(f"{path}: 'depth_mode' must be one of {', '.join(DEPTH_MODES)}, got {shown(depth_mode)!r}")
    return depth_format, depth_mode


def scene_from_dict(data: dict, path: str = "<scene>", folder: str | None = None, name: str = "scene") -> Scene:
    """Build and validate a Scene from parsed TOML ``data``. Errors name ``path`` and the key."""
    if not isinstance(data, dict):
        raise SceneError(f"{path}: a scene is a table of keys (parsed TOML, a dict), got {type(data).__name__}")
    _unknown_keys(data, TOP_KEYS, "the top level", path)
    depth_format, depth_mode = _depth_keys(data, path)
    precision = _precision_key(data, path)
    objects = specs = None
    if "object" in data:
        objects, specs = _scene_objects(data, path, folder)
        data = {**{k: v for k, v in data.items() if k != "object"}, "mesh": _first_mesh_table(data["object"]),
                "model": _first_table(data["object"], "model")}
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
    if "light" in data and not light_tables:  # light = [] (as sr.render's light=[]): no default to fall back on
        raise SceneError(f"{path}: 'light' must be one or more [[light]] tables, got an empty list "
                         "(leave the key out for the default light)")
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
        get_shader(shading)
        cull = data.get("cull", "none")
        validate_cull(cull)
        background = data.get("background", [0, 0, 0, 1])
        if not isinstance(background, list) or len(background) not in (3, 4):
            raise SceneError(f"{path}: 'background' must be a list of 3 or 4 numbers, got {shown(background)!r}")
        background = _numbers(background, len(background), "background", path)
        if len(background) == 3:
            background = background + (1.0,)
        background_color(background)  # NaN, inf or beyond float32: refused here, where the file is named
    except SceneError:
        raise
    except SoftrasterError as error:
        raise SceneError(f"{path}: {error}") from None
    scene_name = data.get("name", name)
    if not isinstance(scene_name, str) or ("name" in data and not scene_name.strip()):
        raise SceneError(f"{path}: 'name' must be a string that is not empty (it names the scene's goldens "
                         f"and reports), got {shown(scene_name)!r}")
    figure = validate_figure(data["figure"], path) if "figure" in data else None
    try:
        mesh, mesh_file = load_scene_mesh(spec, folder)
    except SoftrasterError as error:
        raise SceneError(f"{path}: {error}") from None
    extra = {}
    if objects is not None:  # the first object stands for the scene where one mesh is asked for
        extra = {"objects": objects, "object_specs": specs}
        cull, material = objects[0].cull, objects[0].material
    return Scene(
        mesh=mesh, mesh_spec=spec, camera=camera, size=size, shading=shading, cull=cull, background=background,
        model_params=model_params, lights=tuple(lights) or (PointLight(),), material=material, name=scene_name,
        path=path, mesh_path=mesh_file, figure=figure, depth_format=depth_format, depth_mode=depth_mode,
        precision=precision, **extra,
    )


def _first_table(tables, key: str) -> dict:
    first = tables[0] if isinstance(tables, list) else tables
    return dict(first.get(key, {}))


def _first_mesh_table(tables) -> dict:
    return _first_table(tables, "mesh")


def load_scene_data(path) -> dict:
    """The parsed TOML of a scene file, unvalidated. SceneError for a missing or malformed file."""
    path = scene_file_path(path)
    refuse_irregular_file(path, "a scene file", SceneError)
    try:
        with open(path, "rb") as handle:
            raw = handle.read()
    except FileNotFoundError:
        raise SceneError(f"{path}: no such scene file") from None
    except IsADirectoryError:
        raise SceneError(f"{path}: is a folder, not a scene file") from None
    except OSError as error:
        raise SceneError(f"{path}: cannot be read ({error.strerror or error})") from None
    return parse_scene_text(raw, path)


def scene_file_path(value) -> str:
    """``value`` as a path string (str, bytes or os.PathLike), else SceneError."""
    return checked_path(value, "scene file", SceneError)


def parse_scene_text(raw: bytes, path: str = "<scene>") -> dict:
    """The TOML of a scene file's bytes: UTF-8 (a leading byte-order mark is skipped), else
    SceneError naming the file, the offending byte and its offset, or TOML's own complaint."""
    if not isinstance(raw, (bytes, bytearray)):
        raise ParameterError("raw", "the bytes of a scene file (str.encode() a text)", type(raw).__name__)
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as error:
        line = raw.count(b"\n", 0, error.start) + 1
        raise SceneError(f"{path}: not a UTF-8 text file (byte 0x{raw[error.start]:02x} at offset {error.start}, "
                         f"line {line}); scene files are TOML, which is UTF-8") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise SceneError(f"{path}: not valid TOML ({error})") from None
    except ValueError:  # an integer of more than 4300 digits: int()'s limit, raised through tomllib
        raise SceneError(f"{path}: an integer of more than 4300 digits (the most Python reads as a number; "
                         "a scene's numbers are floats, at most about 1.8e308)") from None
    except RecursionError:
        raise SceneError(f"{path}: not valid TOML (nested too deeply)") from None


def load_scene(path) -> Scene:
    """Read and validate a scene file. SceneError names the file (and key) at fault."""
    if not isinstance(path, (str, os.PathLike)):
        raise ParameterError("path", "a scene file's path (a str or os.PathLike)", type(path).__name__)
    path = os.fspath(path)
    data = load_scene_data(path)
    stem = os.path.splitext(os.path.basename(path))[0]
    return scene_from_dict(data, path=path, folder=os.path.dirname(os.path.abspath(path)), name=stem)


# --- figures: the [figure] table -------------------------------------------------------------


def _close_hint(key: str, known) -> str:
    close = closest_name(key, sorted(known))
    return f"; did you mean '{close}'?" if close else f"; known: {', '.join(sorted(known))}"


def _check_parameter(parameter, path: str) -> tuple[str, ...]:
    """A sweep parameter: a dotted key of a scene file ('camera.fov_y', 'size', 'mesh.subdivisions')."""
    if not isinstance(parameter, str) or not parameter:
        raise SceneError(f"{path}: 'figure.sweep.parameter' must be a dotted key such as \"camera.fov_y\", got {shown(parameter)!r}")
    parts = tuple(parameter.split("."))
    top = parts[0]
    if top not in PANEL_KEYS - {"label"}:
        raise SceneError(f"{path}: figure.sweep.parameter '{parameter}': unknown key '{top}'"
                         f"{_close_hint(top, PANEL_KEYS - {'label'})}")
    if top == "object":  # a list of tables, not a key of one: no dotted key names a value in it
        raise SceneError(f"{path}: figure.sweep.parameter '{parameter}': the [[object]] tables are a list, which a "
                         "sweep cannot vary; give each arrangement as a panel (figure.panels) instead")
    if top in VALUE_KEYS:
        if len(parts) != 1:
            raise SceneError(f"{path}: figure.sweep.parameter '{parameter}': '{top}' is a value, not a table")
        return parts
    if len(parts) != 2 or not parts[1]:
        raise SceneError(f"{path}: figure.sweep.parameter '{parameter}' must be 'table.key' (e.g. '{top}."
                         f"{sorted(TABLE_KEYS.get(top, MESH_KEYS))[0]}')")
    if top in TABLE_KEYS and parts[1] not in TABLE_KEYS[top]:
        raise SceneError(f"{path}: figure.sweep.parameter '{parameter}': unknown key '{parts[1]}' in [{top}]"
                         f"{_close_hint(parts[1], TABLE_KEYS[top])}")
    return parts


#: The longest title, caption or panel label a figure takes (characters): what a contact sheet
#: can show (Pillow refuses to lay out more than 10^6), and a bound on format widths in sweep labels.
FIGURE_TEXT_MAX = 10_000


def _check_figure_text(text: str, what: str) -> None:
    """SceneError when a figure's text ``text`` (``what``: where it is) is longer than
    :data:`FIGURE_TEXT_MAX` characters, or, for a sweep label template, asks for a wider field."""
    if len(text) > FIGURE_TEXT_MAX:
        raise SceneError(f"{what} is {len(text):,} characters; expected at most {FIGURE_TEXT_MAX:,}")
    import string

    try:
        fields = list(string.Formatter().parse(text))
    except ValueError:
        return  # not a template (the format itself reports a bad one)
    for _, _, spec, _ in fields:
        widths = [int(number) for number in re.findall(r"\d+", spec or "")]
        if widths and max(widths) > FIGURE_TEXT_MAX:
            raise SceneError(f"{what} asks for a field {max(widths):,} characters wide (in {shown(spec)!r}); "
                             f"expected at most {FIGURE_TEXT_MAX:,}")


def validate_figure(table, path: str) -> dict:
    """Check a [figure] table's structure; returns it normalised.

    Returns dict(title: str, caption: str, columns: int | None, panels: list of dict,
    sweep: dict(parameter, values, label) | None). The panels' scene overrides are checked
    for unknown top-level keys here and fully when each panel's scene is built
    (:func:`figure_panel_data` then :func:`scene_from_dict`).
    """
    where = f"{path}: [figure]"
    if not isinstance(table, dict):
        raise SceneError(f"{path}: 'figure' must be a table ([figure]), got {type(table).__name__}")
    _unknown_keys(table, FIGURE_KEYS, "[figure]", path)
    figure = {"title": table.get("title", ""), "caption": table.get("caption", ""), "columns": None,
              "panels": [], "sweep": None, "overlay": table.get("overlay")}
    if figure["overlay"] is not None and figure["overlay"] not in FIGURE_OVERLAYS:
        raise SceneError(f"{where} 'overlay' must be one of {', '.join(FIGURE_OVERLAYS)}, got {shown(figure['overlay'])!r}")
    for key in ("title", "caption"):
        if not isinstance(figure[key], str):
            raise SceneError(f"{where} '{key}' must be a string, got {shown(figure[key])!r}")
        _check_figure_text(figure[key], f"{where} '{key}'")
    if "columns" in table:
        columns = table["columns"]
        if isinstance(columns, bool) or not isinstance(columns, int) or columns < 1:
            raise SceneError(f"{where} 'columns' must be an integer >= 1, got {shown(columns)!r}")
        figure["columns"] = columns
    if "panels" not in table and "sweep" not in table:
        raise SceneError(f"{where} needs 'panels' (a list of {{label = ..., overrides}}) or 'sweep'")
    if "panels" in table:
        panels = table["panels"]
        if not isinstance(panels, list) or not panels or not all(isinstance(p, dict) for p in panels):
            raise SceneError(f"{where} 'panels' must be a non-empty list of tables, got {shown(panels)!r}")
        for index, panel in enumerate(panels):
            _unknown_keys(panel, PANEL_KEYS, f"[figure] panel #{index + 1}", path)
            if "label" in panel and not isinstance(panel["label"], str):
                raise SceneError(f"{where} panel #{index + 1}: 'label' must be a string, got {shown(panel['label'])!r}")
            if "label" in panel:
                _check_figure_text(panel["label"], f"{where} panel #{index + 1}: 'label'")
            for key, value in panel.items():
                if key in TABLE_KEYS or key == "mesh":
                    ok = isinstance(value, dict) or (key == "light" and isinstance(value, list)
                                                     and all(isinstance(v, dict) for v in value))
                    if not ok:
                        raise SceneError(f"{where} panel #{index + 1}: '{key}' must be a table, got {shown(value)!r}")
                    if key in TABLE_KEYS:
                        for item in (value if isinstance(value, list) else [value]):
                            _unknown_keys(item, TABLE_KEYS[key], f"[{key}] of [figure] panel #{index + 1}", path)
        figure["panels"] = [dict(p) for p in panels]
    if "sweep" in table:
        sweep = table["sweep"]
        if not isinstance(sweep, dict):
            raise SceneError(f"{where} 'sweep' must be a table {{parameter = ..., values = [...]}}, got {shown(sweep)!r}")
        _unknown_keys(sweep, SWEEP_KEYS, "[figure.sweep]", path)
        if "parameter" not in sweep or "values" not in sweep:
            raise SceneError(f"{where} 'sweep' needs 'parameter' and 'values'")
        parts = _check_parameter(sweep["parameter"], path)
        values = sweep["values"]
        if not isinstance(values, list) or not values:
            raise SceneError(f"{where} 'sweep.values' must be a non-empty list, got {shown(values)!r}")
        label = sweep.get("label")
        if label is not None:
            if not isinstance(label, str):
                raise SceneError(f"{where} 'sweep.label' must be a string, got {shown(label)!r}")
            _check_figure_text(label, f"{where} 'sweep.label'")
            for value in values:
                try:
                    text = label.format(value=value, parameter=sweep["parameter"])
                except (KeyError, IndexError, ValueError, TypeError, AttributeError, OverflowError) as error:
                    raise SceneError(f"{where} 'sweep.label' {shown(label[:60])!r} cannot format the value {shown(value)!r} "
                                     f"({type(error).__name__}: {error}); use {{value}}") from None
                _check_figure_text(text, f"{where} 'sweep.label' for the value {value!r}")
        figure["sweep"] = {"parameter": ".".join(parts), "values": list(values), "label": label}
    return figure


def merge_scene_data(base: dict, override: dict) -> dict:
    """A copy of the scene data ``base`` with a panel's ``override`` applied.

    Tables are merged key by key, except :data:`REPLACED_TABLES` (``mesh``, ``light``), which
    are replaced whole; ``label`` is not a scene key and is dropped. ``base`` is not changed.
    """
    for name, value in (("base", base), ("override", override)):
        if not isinstance(value, dict):
            raise ParameterError(name, "a scene's data (a dict, as parsed from TOML)", type(value).__name__)
    merged = {key: (dict(value) if isinstance(value, dict) else value) for key, value in base.items()}
    for key, value in override.items():
        if key == "label":
            continue
        if key not in REPLACED_TABLES and isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = {**merged[key], **value}
        else:
            merged[key] = value
    return merged


def set_scene_parameter(data: dict, parameter: str, value) -> dict:
    """A copy of scene data with the dotted key ``parameter`` set to ``value``.

    ``light.position`` / ``light.color`` set the key of every light (of a new one if none).
    """
    if not isinstance(data, dict):
        raise ParameterError("data", "a scene's data (a dict, as parsed from TOML)", type(data).__name__)
    parts = parameter.split(".") if isinstance(parameter, str) else []
    if not 1 <= len(parts) <= 2 or not all(parts):
        raise ParameterError("parameter", "a key or a dotted table.key of a scene file ('size', 'camera.fov_y')",
                             parameter)
    data = {key: (dict(v) if isinstance(v, dict) else v) for key, v in data.items()}
    if len(parts) == 1:
        data[parts[0]] = value
        return data
    table, key = parts
    if table == "light":
        lights = data.get("light", [])
        lights = [lights] if isinstance(lights, dict) else list(lights)
        data["light"] = [{**light, key: value} for light in lights] or [{key: value}]
        return data
    current = data.get(table, {})
    data[table] = {**(current if isinstance(current, dict) else {}), key: value}
    return data


def file_digest(path) -> str:
    """sha256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
