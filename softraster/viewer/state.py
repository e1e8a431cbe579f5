"""The viewer's state and every rule about it, without imgui: what the controls may set, the
model catalogue, the aspect from the panel, camera orbit and zoom, and the scene ``.toml`` that
reproduces a view with ``softraster render``.

The state is a :class:`softraster.scene.Scene` (validated by the scene's own dataclasses:
Camera, PointLight, Material, model_matrix) plus what only the viewer has (the model chosen,
whether the size follows the panel, the GL input mode, the last message). Every change goes
through :meth:`ViewerState.change`, which builds the new Scene and keeps the old one when a
value is refused: the window then shows the message, nothing raises.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import os
from dataclasses import dataclass

import numpy as np

from ..camera import Camera
from ..compare import DEFAULT_MODE, MODES, check_mode
from ..conventions import checked_number, validate_size, vector_dot, vector_length
from ..errors import ParameterError, SoftrasterError
from ..lighting import REFLECTION_MODELS, PointLight
from ..scene import OPTIONAL_PARAMETERS, MeshSpec, Scene, find_mesh_file, load_scene_mesh
from ..shading import shading_names

#: Slider ranges (the report's viewer had fov, near and far sliders). Every value inside them is
#: a valid camera by itself; near < far is checked on each change (a value that breaks it is
#: refused with a message). Near and far sliders are logarithmic.
FOV_RANGE = (5.0, 170.0)
NEAR_RANGE = (0.01, 50.0)
FAR_RANGE = (0.1, 500.0)
#: Model transform and light ranges of the sliders (any finite value typed in is accepted).
TRANSLATE_RANGE = (-5.0, 5.0)
ROTATE_RANGE = (-180.0, 180.0)
SCALE_RANGE = (0.05, 5.0)
LIGHT_RANGE = (-20.0, 20.0)
SHININESS_RANGE = (0.0, 256.0)
#: Orbit: elevation kept within this many degrees of the poles (up would be parallel to the view).
ORBIT_POLE_MARGIN = 1.0
#: Zoom keeps the eye's distance to the target in this range.
ZOOM_RANGE = (0.05, 1000.0)
#: While a control is being dragged the numpy panel renders at 1 / REDUCED_FACTOR of the size.
REDUCED_FACTOR = 4


@dataclass(frozen=True)
class ModelChoice:
    """One entry of the model combo: a label, where the mesh comes from, and the model transform
    the model starts with (None: keep the current one)."""

    label: str
    spec: MeshSpec
    model_params: dict | None = None


#: The report's models: Suzanne (the monkey) and Spot (the cow), as scenes/fig10 and fig11 set them.
MONKEY = ModelChoice("monkey", MeshSpec(file="suzanne.obj", normalize=True),
                     {"translate": (0.0, 0.0, 0.0), "rotate_deg": (0.0, 0.0, 0.0), "scale": 1.0})
COW = ModelChoice("cow", MeshSpec(file="spot_triangulated.obj", normalize=True),
                  {"translate": (0.0, 0.0, 0.0), "rotate_deg": (0.0, 140.0, 0.0), "scale": 1.0})
#: The built-in meshes in the combo, with the parameters they are shown with.
BUILTIN_CHOICES = tuple(
    ModelChoice(name, MeshSpec(builtin=name, parameters=parameters),
                {"translate": (0.0, 0.0, 0.0), "rotate_deg": rotate, "scale": 1.0})
    for name, parameters, rotate in (
        ("icosphere", {"subdivisions": 3}, (0.0, 0.0, 0.0)),
        ("uv_sphere", {}, (0.0, 0.0, 0.0)),
        ("torus", {}, (60.0, 0.0, 0.0)),
        ("cube", {}, (30.0, 40.0, 0.0)),
        ("plane", {}, (-60.0, 0.0, 0.0)),
    )
)


def shadings() -> tuple[str, ...]:
    """The programs of the combo: the report's five (depth, linear_depth, gouraud, phong, flat)
    and normals, in that order; any other registered shading after them."""
    order = ("depth", "linear_depth", "gouraud", "phong", "flat", "normals")
    names = shading_names()
    return tuple(n for n in order if n in names) + tuple(n for n in names if n not in order)


def default_scene() -> Scene:
    """The scene ``softraster view`` opens without SOURCE: the report's monkey (scenes/fig10's
    camera and light) when suzanne.obj is found, else the built-in icosphere."""
    for choice in (MONKEY, BUILTIN_CHOICES[0]):
        try:
            mesh, path = load_scene_mesh(choice.spec, None)
        except SoftrasterError:
            continue
        return Scene(mesh=mesh, mesh_spec=choice.spec, camera=Camera(eye=(0.0, 0.0, 3.0)),
                     size=(640, 480), shading="phong", name=choice.label, mesh_path=path,
                     model_params=dict(choice.model_params))
    raise SoftrasterError("no default model: neither suzanne.obj nor the built-in icosphere could be loaded")


def model_catalogue(source: Scene) -> list[ModelChoice]:
    """The model combo for a viewer opened on ``source``: the source's own mesh first (labelled
    by its file name or built-in), then monkey, cow and the built-ins that are not it. Monkey and
    cow are listed whether or not their files are found; choosing a missing one shows the
    message and keeps the current model (:meth:`ViewerState.select_model`)."""
    own = ModelChoice(_label(source.mesh_spec), source.mesh_spec, None)
    choices = [own]
    for choice in (MONKEY, COW, *BUILTIN_CHOICES):
        if not _same_mesh(choice.spec, source.mesh_spec):
            choices.append(choice)
    return choices


def _label(spec: MeshSpec) -> str:
    if spec.in_memory:
        return "mesh made in code"
    if spec.file is not None:
        name = os.path.basename(spec.file)
        return {"suzanne.obj": "monkey", "spot_triangulated.obj": "cow"}.get(name, f"file: {name}")
    return spec.builtin + "".join(f" {key}={value}" for key, value in sorted(spec.parameters.items()))


def _same_mesh(a: MeshSpec, b: MeshSpec) -> bool:
    if a.file is not None or b.file is not None:
        return a.file is not None and b.file is not None and os.path.basename(a.file) == os.path.basename(b.file)
    return a.builtin == b.builtin and a.parameters == b.parameters


def panel_size(width: float, height: float) -> tuple[int, int]:
    """The framebuffer size (W, H) of an image panel of ``width`` x ``height`` pixels (floats, as
    imgui gives them): whole pixels, at least 1 x 1, within the framebuffer limits. The projection
    uses W / H of this size, so the image follows the panel's shape (report Fig. 1: it crops,
    never squashes)."""
    expected = "finite numbers of pixels"
    width = checked_number("panel size", width, expected, shown=(width, height))
    height = checked_number("panel size", height, expected, shown=(width, height))
    return validate_size((max(1, int(width)), max(1, int(height))))


def reduced_size(size: tuple[int, int], factor: int = REDUCED_FACTOR) -> tuple[int, int]:
    """(W, H) divided by ``factor`` (rounded, at least 1): the numpy panel's size while a
    control is being dragged."""
    width, height = validate_size(size)
    if isinstance(factor, bool) or not isinstance(factor, numbers.Integral) or factor < 1:
        raise ParameterError("reduced size factor", "a whole number >= 1", factor)
    return max(1, round(width / factor)), max(1, round(height / factor))


def fit_size(image: tuple[int, int], panel: tuple[float, float]) -> tuple[float, float]:
    """The largest (w, h) of the aspect of ``image`` (W, H) that fits in ``panel``: how a
    framebuffer of a fixed size is shown, letterboxed, never squashed."""
    image = validate_size(image)
    panel = _as_tuple("panel size", panel)
    if len(panel) != 2:
        raise ParameterError("panel size", "(width, height)", panel)
    width, height = (max(0.0, checked_number("panel size", side, "finite numbers of pixels", shown=panel))
                     for side in panel)  # a panel squeezed below nothing (a narrow window) shows nothing
    scale = min(width / image[0], height / image[1])
    return image[0] * scale, image[1] * scale


#: Orbit: degrees per pixel of a panel's drag (:meth:`ViewerState.drag`).
ORBIT_DEGREES_PER_PIXEL = 0.4


def _as_tuple(name: str, value) -> tuple:
    """``tuple(value)`` of a list, tuple or array, else ParameterError naming ``name`` (a number,
    None, a string, a dict or a set: not a vector; a string's characters are not its numbers)."""
    if not isinstance(value, (list, tuple, np.ndarray)):
        raise ParameterError(name, "a sequence of numbers (a list, tuple or array)", value)
    return tuple(value)


def orbit(camera, yaw_deg: float, pitch_deg: float):
    """The camera turned about its target: ``yaw_deg`` about the world's up axis (the camera's
    ``up``), right-handed (+90 takes an eye on +z to +x for up +y), ``pitch_deg`` towards up; the
    elevation stays :data:`ORBIT_POLE_MARGIN` degrees from the poles, so that up never becomes
    parallel to the view direction. Distance kept."""
    yaw_deg, pitch_deg = checked_number("orbit yaw", yaw_deg), checked_number("orbit pitch", pitch_deg)
    target = np.asarray(camera.target)
    up = np.asarray(camera.up) / vector_length(camera.up)
    offset = np.asarray(camera.eye) - target
    distance = vector_length(offset)
    # a frame (right, up, back) with back the offset's part orthogonal to up
    elevation = math.degrees(math.asin(max(-1.0, min(1.0, vector_dot(offset, up) / distance))))
    flat = offset - vector_dot(offset, up) * up
    if vector_length(flat) < 1e-12 * distance:
        flat = np.cross(up, [1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else np.cross(up, [0.0, 0.0, 1.0])
    back = flat / vector_length(flat)
    right = np.cross(up, back)
    azimuth = math.radians(yaw_deg)
    back = back * math.cos(azimuth) + right * math.sin(azimuth)
    limit = 90.0 - ORBIT_POLE_MARGIN
    elevation = math.radians(max(-limit, min(limit, elevation + pitch_deg)))
    eye = target + distance * (math.cos(elevation) * back + math.sin(elevation) * up)
    return camera.replace(eye=tuple(float(v) for v in eye))


def zoom(camera, factor: float):
    """The camera moved along its view line: the distance to the target times ``factor``
    (> 0), kept within :data:`ZOOM_RANGE`."""
    factor = checked_number("zoom factor", factor, "a finite number > 0", 0.0, above=True)
    target = np.asarray(camera.target)
    offset = np.asarray(camera.eye) - target
    distance = vector_length(offset)
    new = min(ZOOM_RANGE[1], max(ZOOM_RANGE[0], distance * factor))
    return camera.replace(eye=tuple(float(v) for v in target + offset * (new / distance)))


def check_planes(near: float, far: float, changed: str = "near") -> None:
    """The viewer's rule for near and far, stated before Camera's own check: ParameterError,
    naming the plane that was ``changed``, unless 0 < near < far (both finite)."""
    near = checked_number("near", near, "a finite distance > 0", 0.0, above=True)
    far = checked_number("far", far, "a finite distance > 0", 0.0, above=True)
    if not near < far:
        if changed == "far":
            raise ParameterError("far", f"a distance beyond near ({near:g}); far must stay beyond near", far)
        raise ParameterError("near", f"a distance below far ({far:g}); near must stay below far", near)


class ViewerState:
    """What the window shows: ``scene`` (the current, valid Scene), ``base`` (the scene reset
    returns to), the model ``choices`` and the index ``model`` of the one shown, whether the
    framebuffer size follows the panel (``follow_panel``), the GL input ``mode``, and the last
    refusal or error ``message`` (None when the last change was taken).

    ``tolerances``: overrides of the comparison's tolerances, as ``softraster compare --tolerance``
    takes them (softraster.compare.resolve_tolerances; checked here for the scene's shading).
    ``revision`` counts the accepted changes: renders are requested per revision.
    """

    def __init__(self, scene: Scene, follow_panel: bool = True, mode: str = DEFAULT_MODE, tolerances=None,
                 refit: bool = False, planes: dict | None = None, carry_lights: bool = False):
        check_mode(mode)
        from ..compare import resolve_scene_tolerances

        resolve_scene_tolerances(scene, mode, tolerances)  # bad tolerances are bad input, refused now
        self.tolerances = tolerances
        self.base = scene
        self.scene = scene
        self.choices = model_catalogue(scene)
        self.model = 0
        self.follow_panel = bool(follow_panel)
        self.mode = mode
        self.message: str | None = None
        self.revision = 0
        # a fitted opening view (a bare mesh, --fit) is fitted again for the first panel size, with the
        # command line's near / far (``planes``) kept: the panels are tall, the fit was for scene.size
        self.refit = bool(refit) and self.follow_panel and scene.mesh is not None
        self.planes = dict(planes or {})
        self.carry_lights = bool(carry_lights)  # the refit moves the lights with the view (Scene.fitted)

    # -- the one way to change the scene -------------------------------------------------------

    def change(self, make) -> bool:
        """Apply ``make()`` (a callable returning the new Scene, raising SoftrasterError to refuse):
        True and a new revision when taken; False, the scene kept and ``message`` set when refused."""
        try:
            scene = make()
        except SoftrasterError as error:
            self.message = f"refused: {error}"
            return False
        if scene is not self.scene:  # a no-op (the same size again) leaves a refusal's message shown
            self.message = None
            self.scene = scene
            self.revision += 1
        return True

    def set_camera(self, **changes) -> bool:
        """Change camera fields (eye, target, up, fov_y, near, far); near < far is kept."""
        def make():
            camera = self.scene.camera
            check_planes(changes.get("near", camera.near), changes.get("far", camera.far),
                         "far" if "far" in changes and "near" not in changes else "near")
            return self.scene.replace(camera=camera.replace(**changes))
        return self.change(make)

    def _one_mesh(self, what: str) -> None:
        """ParameterError naming ``what`` when the scene is one of [[object]] tables, each with its own."""
        if self.scene.objects is not None:
            raise ParameterError(what, f"a scene of one mesh: this scene's {len(self.scene.objects)} [[object]] tables "
                                 f"each give their own {what}")

    def set_model_params(self, **changes) -> bool:
        """Change translate, rotate_deg or scale of the model transform."""
        def make():
            from ..transforms import model_matrix

            self._one_mesh("model")
            params = {**self.scene.model_params, **{k: (tuple(v) if isinstance(v, (list, tuple)) else v)
                                                     for k, v in changes.items()}}
            unknown = set(params) - {"translate", "rotate_deg", "scale"}
            if unknown:
                raise ParameterError("model", "translate, rotate_deg, scale", sorted(unknown))
            model_matrix(**params)
            return self.scene.replace(model_params=params)
        return self.change(make)

    def set_light(self, position=None, color=None) -> bool:
        """Change the first light's position or colour (the other lights stay)."""
        def make():
            first = self.scene.lights[0]
            light = PointLight(position=first.position if position is None else _as_tuple("light.position", position),
                               color=first.color if color is None else (color if isinstance(color, numbers.Real)
                                                                        else _as_tuple("light.color", color)))
            return self.scene.replace(lights=(light,) + tuple(self.scene.lights[1:]))
        return self.change(make)

    def set_material(self, **changes) -> bool:
        """Change ambient, diffuse, specular, shininess or model ("phong" / "blinn_phong")."""
        def make():
            self._one_mesh("material")
            if "model" in changes and changes["model"] not in REFLECTION_MODELS:
                raise ParameterError("material.model", f"one of {', '.join(REFLECTION_MODELS)}", changes["model"])
            fields = [field.name for field in dataclasses.fields(self.scene.material)]
            unknown = sorted(set(changes) - set(fields))
            if unknown:
                raise ParameterError("material", f"fields among {', '.join(fields)}", unknown)
            return self.scene.replace(material=dataclasses.replace(self.scene.material, **changes))
        return self.change(make)

    def set_shading(self, shading: str) -> bool:
        def make():
            if shading not in shadings():
                raise ParameterError("shading", f"one of {', '.join(shadings())}", shading)
            return self.scene if shading == self.scene.shading else self.scene.replace(shading=shading)
        return self.change(make)

    def set_depth(self, depth_format: str | None = None, depth_mode: str | None = None) -> bool:
        """Change the depth buffer: ``depth_format`` (float32, unorm24, unorm16) and / or
        ``depth_mode`` (standard, reversed, reversed_infinite), both renders and the comparison's
        tolerances (softraster.compare.resolve_scene_tolerances) follow; a name or combination
        softraster.depth_buffer.depth_setup refuses is refused with its message."""
        def make():
            from ..depth_buffer import depth_setup

            new_format = self.scene.depth_format if depth_format is None else depth_format
            new_mode = self.scene.depth_mode if depth_mode is None else depth_mode
            depth_setup(new_format, new_mode)
            if (new_format, new_mode) == (self.scene.depth_format, self.scene.depth_mode):
                return self.scene
            return self.scene.replace(depth_format=new_format, depth_mode=new_mode)
        return self.change(make)

    def set_precision(self, precision: str) -> bool:
        """The lit shadings' arithmetic of the numpy render: "float32" (GLSL's, as the GL panel) or
        "float64" (softraster.shading.PRECISIONS); anything else is refused with its message."""
        def make():
            from ..shading import check_precision

            check_precision(precision)
            return self.scene if precision == self.scene.precision else self.scene.replace(precision=precision)
        return self.change(make)

    def set_size(self, size) -> bool:
        """Set the framebuffer size (W, H) (from the panel, :func:`panel_size`). A fitted opening view
        (``refit``) is fitted again for the first panel size (Scene.fitted: the narrower of the two
        fields of view frames the model), keeping the command line's near / far; later resizes crop,
        as the report's Fig. 1 shows, and never move the camera; a scene's own camera is never moved."""
        def make():
            new = validate_size(_as_tuple("size", size))
            if self.refit:
                fitted = self.base.replace(size=new).fitted(carry_lights=self.carry_lights)
                if self.planes:
                    fitted = fitted.replace(camera=fitted.camera.replace(**self.planes))
                self.base, self.refit = fitted, False
                return fitted
            return self.scene if new == tuple(self.scene.size) else self.scene.replace(size=new)
        return self.change(make)

    def set_mode(self, mode: str) -> bool:
        if mode not in MODES:
            self.message = f"refused: mode: expected one of {', '.join(MODES)}, got {mode!r}"
            return False
        if mode != self.mode:
            self.mode = mode
            self.revision += 1
        return True

    def orbit(self, yaw_deg: float, pitch_deg: float) -> bool:
        return self.change(lambda: self.scene.replace(camera=orbit(self.scene.camera, yaw_deg, pitch_deg)))

    def drag(self, dx_pixels: float, dy_pixels: float) -> bool:
        """A panel dragged by (dx, dy) pixels (x to the right, y down, as the mouse moves): the
        camera orbits so that the surface under the cursor follows it, both ways
        (:data:`ORBIT_DEGREES_PER_PIXEL`): right turns the model right, down tilts its front down."""
        return self.orbit(-dx_pixels * ORBIT_DEGREES_PER_PIXEL, dy_pixels * ORBIT_DEGREES_PER_PIXEL)

    def zoom(self, factor: float) -> bool:
        return self.change(lambda: self.scene.replace(camera=zoom(self.scene.camera, factor)))

    def reset(self) -> None:
        """Back to the scene the viewer opened (its model, camera, light, material, shading);
        the size stays the panel's when it follows the panel."""
        size = self.scene.size if self.follow_panel else self.base.size
        self.scene = self.base.replace(size=size)
        self.model = 0
        self.message = None
        self.revision += 1

    # -- models --------------------------------------------------------------------------------

    def select_model(self, index: int) -> bool:
        """Show the catalogue's model ``index``; a mesh that fails to load leaves the current model
        and sets ``message``."""
        if isinstance(index, bool) or not isinstance(index, numbers.Integral) or not 0 <= index < len(self.choices):
            self.message = f"refused: model: expected an index in [0, {len(self.choices) - 1}], got {index!r}"
            return False
        choice = self.choices[index]
        if self.change(lambda: self._with_mesh(choice)):
            self.model = index
            return True
        return False

    def load_file(self, path: str) -> bool:
        """Load a mesh file (added to the catalogue); on failure the current model stays."""
        if not isinstance(path, (str, os.PathLike)):
            self.message = f"refused: mesh file: expected a file name, got {type(path).__name__}"
            return False
        path = os.path.expanduser(os.fspath(path).strip())
        if not path:
            self.message = "refused: mesh file: expected a file name"
            return False
        spec = MeshSpec(file=os.path.abspath(path) if os.path.exists(path) else path, normalize=True)
        choice = ModelChoice(_label(spec), spec, None)
        if not self.change(lambda: self._with_mesh(choice)):
            return False
        self.choices.append(choice)
        self.model = len(self.choices) - 1
        return True

    def _with_mesh(self, choice: ModelChoice) -> Scene:
        self._one_mesh("mesh")
        if choice.spec.in_memory:  # the opening scene's mesh made in code (the catalogue's first): it has no source
            return self.scene.replace(mesh=self.base.mesh, mesh_spec=choice.spec, mesh_path=None,
                                      model_params=dict(self.base.model_params), name=self.base.name)
        try:
            mesh, path = load_scene_mesh(choice.spec, None)
        except SoftrasterError as error:
            raise SoftrasterError(f"model '{choice.label}' not loaded, keeping '{self.scene.name}': {error}") from None
        if mesh.face_count == 0:
            raise SoftrasterError(f"model '{choice.label}' has no faces, keeping '{self.scene.name}'")
        params = self.scene.model_params if choice.model_params is None else dict(choice.model_params)
        name = choice.label if choice.spec.file is None else os.path.splitext(os.path.basename(choice.spec.file))[0]
        return self.scene.replace(mesh=mesh, mesh_spec=choice.spec, mesh_path=path, model_params=params, name=name)


# --- saving a view as a scene file --------------------------------------------------------------


#: The short escapes of TOML's basic strings (the other characters below U+0020, and U+007F, as \uXXXX).
_TOML_ESCAPES = {"\\": "\\\\", '"': '\\"', "\n": "\\n", "\t": "\\t", "\r": "\\r", "\b": "\\b", "\f": "\\f"}


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        value = float(value)
        if not math.isfinite(value):
            raise ParameterError("scene value", "finite numbers (a scene file holds no inf or nan)", value)
        return repr(value)
    if isinstance(value, str):  # a TOML basic string: backslash, quote and control characters escaped
        return '"' + "".join(_TOML_ESCAPES.get(c, f"\\u{ord(c):04x}" if ord(c) < 0x20 or ord(c) == 0x7F else c)
                             for c in value) + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise ParameterError("scene value", "a number, string, boolean or list", type(value).__name__)


def scene_toml(scene: Scene) -> str:
    """A scene file (TOML, the format of softraster.scene) that ``softraster render`` reads back
    into the same render: every parameter written in full (floats with ``repr``, which round-trips
    exactly), the mesh as an absolute file path or as a built-in with its parameters."""
    if getattr(scene, "objects", None) is not None:  # a scene of [[object]] tables
        raise ParameterError("scene", "a scene of one mesh (saving a scene of [[object]] tables from the viewer "
                             "is not supported; its file already reproduces it)", scene.name)
    spec = scene.mesh_spec
    if spec.in_memory:  # a scene file names its mesh by a file or a built-in
        raise ParameterError("scene", "a mesh from a file or a built-in (a mesh made in code has none for a scene "
                             "file to name: write it with trimesh or as OBJ, and load that)", scene.name)
    lines = [f"# softraster view: {_toml_value(scene.name)[1:-1]}", f"name = {_toml_value(scene.name)}",
             f"size = {_toml_value(list(scene.size))}", f"shading = {_toml_value(scene.shading)}",
             f"cull = {_toml_value(scene.cull)}", f"background = {_toml_value(list(scene.background))}"]
    for key, default in OPTIONAL_PARAMETERS.items():  # written when not the default, as Scene.parameters
        value = getattr(scene, key)
        if value != default:
            lines.append(f"{key} = {_toml_value(value)}")
    lines += ["", "[mesh]"]
    if spec.file is not None:
        mesh_file = scene.mesh_path or find_mesh_file(spec.file, None)
        lines.append(f"file = {_toml_value(os.path.abspath(mesh_file))}")
    else:
        lines.append(f"builtin = {_toml_value(spec.builtin)}")
        lines += [f"{key} = {_toml_value(value)}" for key, value in sorted(spec.parameters.items())]
    lines.append(f"normalize = {_toml_value(spec.normalize)}")
    model = scene.model_params
    lines += ["", "[model]", f"translate = {_toml_value(list(model['translate']))}",
              f"rotate_deg = {_toml_value(list(model['rotate_deg']))}", f"scale = {_toml_value(model['scale'])}"]
    camera = scene.camera
    lines += ["", "[camera]"] + [f"{key} = {_toml_value(getattr(camera, key))}"
                                 for key in ("eye", "target", "up", "fov_y", "near", "far")]
    for light in scene.lights:
        lines += ["", "[[light]]", f"position = {_toml_value(light.position)}", f"color = {_toml_value(light.color)}"]
    material = scene.material
    lines += ["", "[material]"] + [f"{key} = {_toml_value(getattr(material, key))}"
                                   for key in ("ambient", "diffuse", "specular", "shininess", "model")]
    return "\n".join(lines) + "\n"
