"""What both backends start from, below them both: stage 1 for a mesh or several objects
(:func:`vertex_output`, :func:`objects_vertex_output`; GL's shared mode draws these clip
coordinates), the check of clip-space input (:func:`validate_clip_faces`), the info entries of a
render's depth buffer (:func:`depth_info`), the GL input modes (:func:`check_gl_mode`), and the
registry of backends other than numpy
(:func:`register_backend`, which :mod:`softraster.gl` calls for "gl").

:mod:`softraster.pipeline` (the numpy backend and ``sr.render``, the front door) and
:mod:`softraster.gl` (the GL backend) both import this module and neither imports the other.
"""

from __future__ import annotations

import numpy as np

from .camera import Camera
from .conventions import validate_size
from .depth_buffer import STANDARD, DepthSetup, depth_setup
from .errors import ParameterError
from .mesh import Mesh
from .validate import check_camera, check_mesh_and_camera, validated_model
from .vertex import VertexOutput, vertex_stage

#: The GL backend's input modes: "full" (GL's vertex shader transforms the mesh) or "shared" (GL
#: draws softraster's clip coordinates, :func:`vertex_output`).
GL_MODES = ("full", "shared")
#: The mode a comparison with GL uses unless told (softraster compare, explain --gl, the viewer):
#: "shared", in which coverage and depth are bit-exact; the GL renderer itself defaults to "full".
DEFAULT_GL_MODE = "shared"


def check_gl_mode(mode, name: str = "mode") -> str:
    """``mode`` if it is one of :data:`GL_MODES`, else ParameterError naming ``name``: the one check
    of a GL input mode (``sr.render``'s gl_mode, whatever the backend; the GL renderer, softraster
    compare, the viewer)."""
    if not isinstance(mode, str) or mode not in GL_MODES:
        raise ParameterError(name, f"one of {', '.join(GL_MODES)}", mode)
    return mode


def vertex_output_unchecked(mesh: Mesh, camera: Camera, size: tuple[int, int], model: np.ndarray,
                   setup: DepthSetup = STANDARD) -> VertexOutput:
    """Stage 1 on checked inputs (size a (W, H) tuple, model a (4, 4) array): what
    :func:`vertex_output` computes after its checks, and what both backends start from."""
    width, height = size
    return vertex_stage(
        mesh.positions, mesh.normals, model, camera.view_matrix(), setup.projection_matrix(camera, width / height)
    )


def vertex_output(mesh: Mesh, camera: Camera, size, model=None, depth_mode: str = "standard") -> VertexOutput:
    """Stage 1 for a mesh and camera: clip coordinates (V, 4) float32 and world varyings.
    depth_mode: "standard" uses the camera's projection, the reversed modes
    :func:`softraster.depth.perspective_reversed` (:class:`softraster.depth_buffer.DepthSetup`)."""
    check_mesh_and_camera(mesh, camera)
    setup = depth_setup("float32", depth_mode)
    return vertex_output_unchecked(mesh, camera, validate_size(size), validated_model(model), setup)


def objects_vertex_output(objects, camera: Camera, size, depth_mode: str = "standard") -> VertexOutput:
    """Stage 1 for several objects (:class:`softraster.objects.Object`): each object's vertices
    through its own model matrix, concatenated in draw order (V = the sum of their vertices)."""
    check_camera(camera)
    setup = depth_setup("float32", depth_mode)
    size = validate_size(size)
    parts = [vertex_output_unchecked(o.mesh, camera, size, o.model, setup) for o in objects]
    return VertexOutput(clip=np.concatenate([p.clip for p in parts]),
                        world_position=np.concatenate([p.world_position for p in parts]),
                        world_normal=np.concatenate([p.world_normal for p in parts]))


def validate_clip_faces(clip, faces) -> tuple[np.ndarray, np.ndarray]:
    """clip as (V, 4) float32 and faces as (F, 3) int64 indices into it, else ParameterError."""
    try:
        clip = np.asarray(clip, dtype=np.float32)
    except (TypeError, ValueError):
        raise ParameterError("clip", "an array of numbers of shape (V, 4)") from None
    if clip.ndim != 2 or clip.shape[1] != 4 or clip.shape[0] == 0:
        raise ParameterError("clip", "an array of shape (V, 4) with V >= 1", getattr(clip, "shape", None))
    faces_in = np.asarray(faces)
    if faces_in.ndim != 2 or faces_in.shape[1] != 3 or faces_in.shape[0] == 0:
        raise ParameterError("faces", "an array of shape (F, 3) with F >= 1", faces_in.shape)
    if not np.issubdtype(faces_in.dtype, np.integer):
        raise ParameterError("faces", "integer vertex indices", faces_in.dtype.name)
    faces = faces_in.astype(np.int64)
    if faces.min() < 0 or faces.max() >= clip.shape[0]:
        raise ParameterError("faces", f"indices in [0, {clip.shape[0] - 1}]", (int(faces.min()), int(faces.max())))
    return clip, faces


def clip_coordinates(mesh: Mesh, camera: Camera, size, model=None) -> np.ndarray:
    """(V, 4) float32: gl_Position of every vertex, exactly what the clipper consumes."""
    return vertex_output(mesh, camera, size, model).clip


def depth_info(setup: DepthSetup) -> dict:
    """The info entries of a render's depth buffer: none for the default (float32, standard)."""
    return {} if setup.standard else {"depth_format": setup.format, "depth_mode": setup.mode}


#: The renderers besides this numpy pipeline, by backend name: ``renderer(mesh, settings, mode=gl_mode)``
#: with a :class:`softraster.settings.RenderSettings`. :mod:`softraster.gl` adds "gl" when it is
#: imported -- ``import softraster`` does -- so :mod:`softraster.pipeline`, which dispatches to
#: them, and the GL backend sit beside each other and import neither way.
OTHER_BACKENDS: dict = {}


def register_backend(name: str, renderer) -> None:
    """Make ``render(..., backend=name)`` call ``renderer(mesh, settings, mode=gl_mode)`` (what
    softraster.gl does for "gl")."""
    OTHER_BACKENDS[name] = renderer
