"""Argument helpers shared by the subcommands: scene sources and their overrides, and the
common options (--no-progress with its progress bar, --json, --jobs).

A SOURCE is a scene file (.toml), a mesh file (found as given, then in SOFTRASTER_MESH_PATH,
default ``../shared/meshes``) or a built-in mesh with parameters (``icosphere:subdivisions=4``)
(:func:`scene_from_source`; :func:`scenes_from_sources` adds folders and figure files). A bare
mesh file has no camera of its own: :func:`apply_overrides` frames it (``--fit``) unless the
command line places the camera (``--eye``, ``--target``) or says ``--no-fit``.
"""

from __future__ import annotations

import argparse
import os
import re

from ..errors import ParameterError, SceneError, closest_name
from ..lighting import PointLight
from ..primitives import BUILTIN_MESHES
from ..progress import Elapsed, ProgressBar
from ..scene import MeshSpec, Scene, check_builtin_parameters, load_scene, load_scene_mesh
from ..triangle_setup import CULL_MODES


def number_argument(text: str) -> float:
    """A number given on the command line: as float() reads it, but ASCII and without underscores
    (float() takes '1_0' for 10 and other scripts' digits; a mesh file's numbers are read the same
    way). The ranges are checked where the value is used."""
    if not isinstance(text, str) or not text.isascii() or "_" in text:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}")
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


def colour_argument(text: str) -> tuple[float, ...]:
    """'R G B' or 'R G B A' (spaces or commas: what cli.join_number_runs makes of ``--background
    R G B [A]``, or one token as given, '1,0,0' or '1 0 0') -> (R, G, B, A) floats, alpha 1 when
    left out, as a scene file's background; the numbers themselves are checked with the scene."""
    parts = text.replace(",", " ").split()
    try:
        values = tuple(number_argument(part) for part in parts)
    except argparse.ArgumentTypeError:
        values = ()
    if len(values) not in (3, 4):
        raise argparse.ArgumentTypeError(f"expected 3 or 4 numbers (R G B, or R G B A), got {text!r}")
    return values + (1.0,) * (4 - len(values))


def parse_builtin(source: str) -> MeshSpec:
    """'icosphere' or 'icosphere:subdivisions=4,radius=1.5' -> MeshSpec."""
    name, _, arguments = source.partition(":")
    parameters = {}
    for item in filter(None, arguments.split(",")):
        key, sep, value = item.partition("=")
        if not sep:
            raise ParameterError(f"{name} parameters", f"key=value items (e.g. {name}:key=1,other=2)", item)
        try:
            number = float(value)
        except ValueError:
            raise ParameterError(f"{name} {key.strip()}", "a number", value) from None  # as primitives name it
        if key.strip() in parameters:
            raise ParameterError(f"{name} parameters", "each key once", f"{key.strip()} given twice in {source!r}")
        parameters[key.strip()] = int(number) if number.is_integer() and "." not in value else number
    check_builtin_parameters(name, parameters)
    return MeshSpec(builtin=name, parameters=parameters)


def scene_from_source(source: str, normalize: bool = False) -> Scene:
    """A scene file (.toml), a mesh file, or a built-in mesh name (with parameters). A figure file
    is its base scene, and its panels are checked as ``softraster figures`` and ``compare`` check
    them (a bad panel is the file's error here too, not only there)."""
    if source.lower().endswith(".toml"):
        scene = load_scene(source)
        if scene.figure is not None:
            from ..figures import load_figure

            load_figure(source)  # every panel's scene validated: SceneError naming the panel
        return scene
    if source.partition(":")[0] in BUILTIN_MESHES and not os.path.exists(source):
        spec = parse_builtin(source)
        spec = MeshSpec(builtin=spec.builtin, parameters=spec.parameters, normalize=normalize)
        mesh, _ = load_scene_mesh(spec, None)
        return Scene(mesh=mesh, mesh_spec=spec, name=spec.builtin)
    from ..errors import MeshError
    from ..mesh import find_mesh_file

    try:
        found = find_mesh_file(source)
    except MeshError as error:
        if "no such mesh file" not in str(error):
            raise
        raise SceneError(
            f"'{source}' is neither a scene file (.toml), a mesh file, nor a built-in mesh "
            f"({', '.join(BUILTIN_MESHES)}): {error}{closest_source(source)}"
        ) from None
    spec = MeshSpec(file=os.path.abspath(found), normalize=normalize)
    mesh, path = load_scene_mesh(spec, None)
    return Scene(mesh=mesh, mesh_spec=spec, name=os.path.splitext(os.path.basename(source))[0], mesh_path=path)


def closest_source(source: str) -> str:
    """"; did you mean 'X'?" for the built-in mesh or the mesh file of the search path whose name
    is closest to ``source`` (its name before any ':' parameters; letter case ignored: 'Cube'
    is 'cube'), or "" when none is close."""
    from ..mesh import search_path_mesh_files

    name, _, parameters = source.partition(":")
    files = [file for entry in search_path_mesh_files(None) for file in entry["files"]]
    by_stem = {}  # the files by their names without the extension, which alone are compared ('nope.obj'
    for file in files:  # is not close to 'suzanne.obj' for the '.obj' they share)
        by_stem.setdefault(os.path.splitext(file)[0], file)
    stem, extension = os.path.splitext(name)
    # a file name (it has an extension) is answered with a file, a bare name with a built-in or a file
    found = closest_name(stem, list(by_stem) if extension else list(BUILTIN_MESHES) + list(by_stem))
    if found is None:
        return ""
    found = by_stem.get(found, found) if found not in BUILTIN_MESHES else found
    return f"; did you mean '{found}{':' + parameters if parameters and found in BUILTIN_MESHES else ''}'?"


def is_bare_mesh_file(scene: Scene) -> bool:
    """Whether ``scene`` is a mesh file given on its own (no scene file, so no camera of its own)."""
    return scene.path is None and scene.mesh_spec.file is not None


def scenes_from_sources(sources, normalize: bool = False) -> list[tuple[str | None, Scene]]:
    """(label, Scene) of every source: a scene file (a figure file: each of its panels, labelled),
    a folder of scene files, a mesh file or a built-in mesh (label None)."""
    from ..compare import scene_file_scenes
    from ..golden import find_scene_files

    items = []
    for source in sources:
        text = os.fspath(source)
        if text.lower().endswith(".toml") or os.path.isdir(text):
            for path in find_scene_files([text]):
                items += scene_file_scenes(path)
        else:
            items.append((None, scene_from_source(text, normalize)))
    return items


def size_argument(text: str) -> tuple[int, int]:
    """'640x480' -> (640, 480)."""
    try:
        parts = text.lower().split("x")
        if not all(re.fullmatch(r"\s*-?[0-9]+\s*", part) for part in parts):  # int() would take '1_6' and '+5'
            raise ValueError(text)  # (a negative number is a size, refused with the range by validate_size)
        width, height = (int(v) for v in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT such as 640x480, got {text!r}") from None
    return width, height


def add_scene_overrides(parser: argparse.ArgumentParser) -> None:
    """The options that override a scene's parameters (the group's text gives the defaults a mesh
    file or a built-in mesh starts from: Scene's and Camera's own)."""
    from ..camera import Camera

    camera, scene = Camera(), Scene.__dataclass_fields__
    numbers = lambda values: ", ".join(f"{v:g}" for v in values)  # noqa: E731
    group = parser.add_argument_group(
        "scene overrides",
        "each replaces the scene file's value; a mesh file or a built-in mesh starts from "
        f"size {'x'.join(map(str, scene['size'].default))}, shading {scene['shading'].default}, "
        f"fov {camera.fov_y:g}, near {camera.near:g}, far {camera.far:g}, eye ({numbers(camera.eye)}) looking at "
        f"({numbers(camera.target)}), up ({numbers(camera.up)}), cull {scene['cull'].default} (a mesh file is then "
        "framed, --fit: the eye moved back along its view until the mesh fills the field of view, near and far "
        "set just outside its bounding sphere; --near / --far replace those)")
    group.add_argument("--shading", help="depth, linear_depth, gouraud, phong, flat or normals")
    group.add_argument("--size", type=size_argument, metavar="WxH", help="framebuffer size, e.g. 640x480")
    group.add_argument("--fov", type=number_argument, help="vertical field of view in degrees")
    group.add_argument("--near", type=number_argument, help="near plane distance (> 0)")
    group.add_argument("--far", type=number_argument, help="far plane distance (> near)")
    group.add_argument("--eye", type=number_argument, nargs=3, metavar=("X", "Y", "Z"), help="camera position")
    group.add_argument("--target", type=number_argument, nargs=3, metavar=("X", "Y", "Z"), help="point looked at")
    group.add_argument("--up", type=number_argument, nargs=3, metavar=("X", "Y", "Z"), help="camera up vector")
    group.add_argument("--translate", type=number_argument, nargs=3, metavar=("X", "Y", "Z"), help="model translation")
    group.add_argument("--rotate", type=number_argument, nargs=3, metavar=("RX", "RY", "RZ"), help="model rotation in degrees")
    group.add_argument("--scale", type=number_argument, help="uniform model scale")
    group.add_argument("--light", type=number_argument, nargs=3, action="append", metavar=("X", "Y", "Z"),
                       help="a point light position (repeat for several lights)")
    group.add_argument("--cull", choices=CULL_MODES, help="face culling")
    from ..depth_buffer import DEPTH_FORMATS, DEPTH_MODES

    group.add_argument("--depth-format", choices=DEPTH_FORMATS,
                       help="depth buffer: float32 (GL_DEPTH_COMPONENT32F, the default), unorm24 or unorm16")
    group.add_argument("--depth-mode", choices=DEPTH_MODES,
                       help="standard (GL_LESS, cleared to 1) or reversed Z (reversed, reversed_infinite: "
                            "clip range zero to one, GL_GREATER, cleared to 0)")
    from ..shading import PRECISIONS

    group.add_argument("--precision", choices=PRECISIONS,
                       help="the lit shadings' arithmetic: float32 (GLSL's float, the default) or float64 (to check "
                            "the report's equations)")
    background = group.add_argument("--background", type=colour_argument, metavar="R G B [A]",
                                    help="clear colour: R G B, or R G B A (alpha 1 when left out)")
    background.number_run = True  # its value is the run of numbers after it (cli.join_number_runs)
    group.add_argument("--normalize", action="store_true", help="centre the mesh and fit it in the unit sphere")
    group.add_argument("--fit", action=argparse.BooleanOptionalAction, default=None,
                       help="frame the camera to the mesh's bounds, looking from the camera's direction (default: "
                       "on for a bare mesh file unless --eye or --target is given; scene files and built-in meshes "
                       "keep their camera)")


def apply_overrides(scene: Scene, arguments: argparse.Namespace) -> Scene:
    """A copy of ``scene`` with the command-line overrides applied (and validated). A scene of
    several objects ([[object]] tables) has a model, cull and mesh per object: the one-mesh
    overrides are refused for it, never dropped silently."""
    if scene.objects is not None:
        per_object = [flag for flag, value in (("--translate", arguments.translate), ("--rotate", arguments.rotate),
                                               ("--scale", arguments.scale), ("--cull", arguments.cull),
                                               ("--normalize", getattr(arguments, "normalize", False) or None))
                      if value is not None]
        if per_object:
            raise ParameterError(per_object[0], f"no {'/'.join(per_object)} for a scene of {len(scene.objects)} "
                                 "objects ([[object]] tables): set model, cull and mesh in each [[object]] table")
    fit = wants_fit(scene, arguments)
    camera_changes = {
        key: value
        for key, value in (("fov_y", arguments.fov), ("eye", arguments.eye), ("target", arguments.target),
                           ("up", arguments.up))
        if value is not None
    }
    changes = {}
    try:
        camera = scene.camera.replace(**camera_changes) if camera_changes else scene.camera
    except ParameterError as error:  # named as the option given: --fov, --eye, --target, --up
        if error.parameter not in camera_changes:
            raise
        raise error.renamed("--fov" if error.parameter == "fov_y" else f"--{error.parameter}") from None
    if plane_overrides(arguments) and not fit:  # (with a fit, they replace the fitted planes, below)
        camera = with_planes(camera, plane_overrides(arguments), "the scene's camera")
    if camera is not scene.camera:
        changes["camera"] = camera
    if arguments.shading is not None:
        from ..shading import get_shader

        get_shader(arguments.shading)
        changes["shading"] = arguments.shading
    if arguments.size is not None:
        from ..conventions import validate_size

        changes["size"] = validate_size(arguments.size)
    model = dict(scene.model_params)
    for key, value in (("translate", arguments.translate), ("rotate_deg", arguments.rotate), ("scale", arguments.scale)):
        if value is not None:
            model[key] = tuple(value) if isinstance(value, list) else value
    if model != scene.model_params:
        from ..transforms import model_matrix

        model_matrix(**model)
        changes["model_params"] = model
    if arguments.light:
        changes["lights"] = tuple(PointLight(position=tuple(p)) for p in arguments.light)
    if arguments.cull is not None:
        changes["cull"] = arguments.cull
    for key in ("depth_format", "depth_mode", "precision"):
        if getattr(arguments, key, None) is not None:
            changes[key] = getattr(arguments, key)
    if arguments.background is not None:
        changes["background"] = arguments.background
    if getattr(arguments, "normalize", False) and not scene.mesh_spec.normalize:
        changes["mesh"] = scene.mesh.normalized()
        spec = scene.mesh_spec
        changes["mesh_spec"] = MeshSpec(file=spec.file, builtin=spec.builtin, parameters=spec.parameters, normalize=True)
    scene = scene.replace(**changes)
    if fit:
        scene = scene.fitted(carry_lights=carries_lights(scene, arguments))
        planes = plane_overrides(arguments)
        if planes:  # the command line's planes win over the fitted ones
            scene = scene.replace(camera=with_planes(scene.camera, planes, "the camera fitted to the mesh"))
    return scene


def with_planes(camera, planes: dict, whose: str):
    """``camera`` with the command line's ``--near`` / ``--far`` (``planes``); when one of them
    given alone does not lie on its side of the other plane, which the user did not give, a
    ParameterError naming the option given and where the other plane comes from (``whose``):
    "--near: expected a distance below far = 20 (the scene's camera; give --far too), got 100"."""
    near, far = planes.get("near", camera.near), planes.get("far", camera.far)
    if len(planes) == 1 and isinstance(near, (int, float)) and isinstance(far, (int, float)) and 0 < near and near >= far:
        if "near" in planes:
            raise ParameterError("--near", f"a distance below far = {far:.6g} ({whose}; give --far too)", near)
        raise ParameterError("--far", f"a distance beyond near = {near:.6g} ({whose}; give --near too)", far)
    try:
        return camera.replace(**planes)
    except ParameterError as error:  # named as the option given (--near 0, --far 1e400, both the wrong way)
        if error.parameter not in planes:
            raise
        raise error.renamed(f"--{error.parameter}") from None


def wants_fit(scene: Scene, arguments: argparse.Namespace) -> bool:
    """Whether the command line frames ``scene``'s camera: ``--fit`` / ``--no-fit`` when given, else
    for a bare mesh file whose camera the command line does not place (``--eye``, ``--target``)."""
    fit = getattr(arguments, "fit", None)
    if fit is None:
        fit = is_bare_mesh_file(scene) and arguments.eye is None and arguments.target is None
    return bool(fit)


def carries_lights(scene: Scene, arguments: argparse.Namespace) -> bool:
    """Whether a fit moves the lights with the view (Scene.fitted(carry_lights=True)): for a mesh
    file given on its own, whose light is the default one (no --light), which lights the default
    view; a scene file's lights, and --light, stay where they are."""
    return is_bare_mesh_file(scene) and not arguments.light


def plane_overrides(arguments: argparse.Namespace) -> dict:
    """The command line's ``--near`` / ``--far`` as camera fields ({} when neither is given)."""
    return {key: value for key, value in (("near", arguments.near), ("far", arguments.far)) if value is not None}


# --- common options ------------------------------------------------------------------------------


def positive_int(text: str) -> int:
    """An argparse type: a whole number >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {value}")
    return value


def add_progress(parser: argparse.ArgumentParser) -> None:
    """``--no-progress``: no progress bar on stderr (see :func:`progress`)."""
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def add_json(parser: argparse.ArgumentParser, help: str = "print the report as JSON") -> None:
    """``--json``: the report as JSON on stdout (which also turns the progress bar off)."""
    parser.add_argument("--json", action="store_true", help=help)


def add_jobs(parser: argparse.ArgumentParser, help: str = "render on N processes") -> None:
    """``--jobs N``: N >= 1 worker processes."""
    parser.add_argument("--jobs", type=positive_int, default=1, metavar="N", help=help)


def progress_enabled(arguments: argparse.Namespace) -> bool:
    """Progress is shown unless ``--no-progress``, or ``--json`` where the command has it."""
    return not getattr(arguments, "no_progress", False) and not getattr(arguments, "json", False)


def progress(arguments: argparse.Namespace, total: int, label: str) -> ProgressBar:
    """The command's progress bar on stderr: off with ``--no-progress``, and with ``--json``
    where the command has it."""
    return ProgressBar(total, enabled=progress_enabled(arguments), label=label)


def elapsed(arguments: argparse.Namespace, label: str) -> Elapsed:
    """The elapsed time of one long operation on stderr (a terminal), after the first second;
    off as :func:`progress` is."""
    return Elapsed(label, enabled=progress_enabled(arguments))


def print_json(document) -> None:
    """``--json``'s output: one JSON document on stdout (sorted keys, non-finite numbers as
    strings, numpy values as Python's)."""
    import json
    import sys

    from ..compare import json_ready

    json.dump(json_ready(document), sys.stdout, indent=2, sort_keys=True, allow_nan=False)
    sys.stdout.write("\n")
