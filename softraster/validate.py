"""The checks of a render's inputs that every entry point shares: the render record
(:class:`softraster.settings.RenderSettings`, which sr.render, render_gl and scenes build), the
numpy pipeline, the GL backend and the readable reference pipeline (:mod:`softraster.reference`).
Each returns the value in the form the stages use, or raises
:class:`~softraster.errors.ParameterError` naming the parameter and what was expected.

The size is checked by :func:`softraster.conventions.validate_size`, a cull mode by
:func:`softraster.triangle_setup.validate_cull`, a depth format and mode by
:func:`softraster.depth_buffer.depth_setup` (each next to the rule it feeds).
"""

from __future__ import annotations

import numpy as np

from .camera import Camera
from .conventions import real_array
from .errors import ParameterError
from .mesh import Mesh
from .transforms import model_matrix


def validated_model(model, name: str = "model") -> np.ndarray:
    """A model matrix as (4, 4) float64: None is the identity; anything but a finite 4x4 matrix
    is a ParameterError naming ``name`` (``model``, an Object's ``object.model``) and, for a
    non-finite entry, the entry and its value (not the shape, which is right)."""
    if model is None:
        return model_matrix()
    if isinstance(model, dict):  # model_params (translate, rotate_deg, scale): the matrix is made from them
        raise ParameterError(name, "a finite 4x4 matrix of numbers, not a dict (from translate, rotate_deg, scale: "
                             "sr.model_matrix(**params))", sorted(model, key=str))
    matrix = real_array(name, model, "a finite 4x4 matrix of numbers")
    if matrix.shape != (4, 4):
        raise ParameterError(name, f"a finite 4x4 matrix, got one of shape {matrix.shape}")
    finite = np.isfinite(matrix)
    if not np.all(finite):  # the offending entry, not the shape (which is right)
        row, column = (int(i) for i in np.argwhere(~finite)[0])
        raise ParameterError(name, f"a finite 4x4 matrix, got {matrix[row, column]} at {name}[{row}][{column}] "
                             f"({int(np.count_nonzero(~finite))} of 16 entries not finite)")
    return matrix


def check_camera(camera) -> None:
    """ParameterError unless ``camera`` is a :class:`softraster.Camera`."""
    if not isinstance(camera, Camera):
        raise ParameterError("camera", "a softraster.Camera", type(camera).__name__)


def check_mesh_and_camera(mesh, camera) -> None:
    """ParameterError unless ``mesh`` is a :class:`softraster.Mesh` and ``camera`` a Camera."""
    if not isinstance(mesh, Mesh):
        raise ParameterError("mesh", "a softraster.Mesh (see sr.load_mesh)", type(mesh).__name__)
    check_camera(camera)


def background_color(background) -> np.ndarray:
    """RGB or RGBA of finite numbers -> (4,) float32 (alpha 1 for RGB); ParameterError naming
    ``background`` otherwise (real numbers: not strings or bools, :func:`real_array`)."""
    expected = "an RGB or RGBA colour of finite numbers"
    with np.errstate(over="ignore", invalid="ignore"):  # beyond float32: inf, refused below
        color = real_array("background", background, expected).astype(np.float32)
    if color.shape == (3,):
        color = np.append(color, np.float32(1.0))
    if color.shape != (4,) or not np.all(np.isfinite(color)):
        raise ParameterError("background", expected, background)
    return color


def check_object_arguments(model, cull, material) -> None:
    """With a list of objects the per-render model, cull and material must stay unset: each
    Object has its own (ParameterError otherwise)."""
    for name, value, unset in (("model", model, None), ("cull", cull, "none"), ("material", material, None)):
        if not (value is unset or (isinstance(value, str) and value == unset)):
            raise ParameterError(name, f"left unset when rendering a list of objects (each sr.Object has its own {name})",
                                 value)
