"""Scenes of several objects: :class:`Object` (a mesh with its model matrix, material and cull
mode) and their concatenation into one face list for the pipeline.

GL draws several objects with one draw call each, in order; within a frame the depth test
keeps, at equal stored depth, the fragment drawn first. softraster draws them in one pass: the
objects' faces are concatenated in draw order (:func:`combine`), so that a face's index in the
combined list is its draw order and the depth test's tie rule (the lower index wins) is GL's
across objects too. ``Framebuffer.triangle_id`` is then mapped back to the face index within
its object and ``Framebuffer.object_id`` says which object (:func:`split_faces`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ParameterError
from .lighting import Material, checked_material
from .mesh import Mesh
from .triangle_setup import validate_cull
from .validate import validated_model


@dataclass(frozen=True)
class Object:
    """One object of a scene: ``mesh`` (a softraster.Mesh), ``model`` (4, 4) float64 (default
    identity; see :func:`softraster.model_matrix`), ``material`` (a softraster.Material, default
    ``Material()``) and ``cull`` ("none", "back" or "front"). Invalid values raise
    ParameterError naming the field (``object[k].model`` when part of a list)."""

    mesh: Mesh
    model: object = None
    material: object = None
    cull: str = "none"

    def __post_init__(self):
        if not isinstance(self.mesh, Mesh):
            raise ParameterError("object.mesh", "a softraster.Mesh (see sr.load_mesh)", type(self.mesh).__name__)
        # the one check of a model matrix (softraster.validate): a NaN entry is named with its value
        matrix = np.eye(4) if self.model is None else validated_model(self.model, "object.model")
        object.__setattr__(self, "model", matrix)
        if self.material is None:
            object.__setattr__(self, "material", Material())
        else:
            checked_material("object.material", self.material)
        try:
            validate_cull(self.cull)
        except ParameterError:
            raise ParameterError("object.cull", "one of none, back, front", self.cull) from None


def as_objects(source, name: str = "mesh") -> tuple[Object, ...] | None:
    """The objects of ``source`` when it is an Object or a non-empty list/tuple of them; None
    when it is something else (a single Mesh: the one-mesh form). A list holding anything but
    Objects, or an empty one, is a ParameterError naming ``name`` (``mesh``: sr.render's argument)."""
    if isinstance(source, Object):
        return (source,)
    if isinstance(source, (list, tuple)):
        if not source:
            raise ParameterError(name, "a softraster.Mesh or a non-empty list of softraster.Object"
                                 if name == "mesh" else "a non-empty list of softraster.Object", "[]")
        for index, item in enumerate(source):
            if not isinstance(item, Object):
                raise ParameterError(f"{name}[{index}]", "a softraster.Object (sr.Object(mesh, model, material, cull))",
                                     type(item).__name__)
        return tuple(source)
    return None


@dataclass(frozen=True)
class Combined:
    """Objects concatenated in draw order.

    faces (F, 3) int64: every object's faces, indices into the concatenated vertices;
    face_offset (K + 1,) int64: object k owns combined faces face_offset[k] .. face_offset[k+1] - 1;
    vertex_offset (K + 1,) int64: the same for vertices;
    cull (F,) str array: each face's object's cull mode.
    """

    faces: np.ndarray
    face_offset: np.ndarray
    vertex_offset: np.ndarray
    cull: np.ndarray

    def object_of(self, face: np.ndarray) -> np.ndarray:
        """(N,) int64 combined face indices -> (N,) int64 object index."""
        return np.searchsorted(self.face_offset, face, side="right") - 1


def combine(objects: tuple[Object, ...]) -> Combined:
    """Concatenate the objects' faces in draw order (see the module docstring). objects: an
    Object or a non-empty list of them (:func:`as_objects`; ParameterError otherwise)."""
    given, objects = objects, as_objects(objects)
    if objects is None:
        raise ParameterError("objects", "a softraster.Object or a non-empty list of them", type(given).__name__)
    vertex_counts = np.array([o.mesh.positions.shape[0] for o in objects], np.int64)
    face_counts = np.array([o.mesh.faces.shape[0] for o in objects], np.int64)
    vertex_offset = np.concatenate([[0], np.cumsum(vertex_counts)])
    face_offset = np.concatenate([[0], np.cumsum(face_counts)])
    faces = np.concatenate([o.mesh.faces + vertex_offset[k] for k, o in enumerate(objects)])
    cull = np.repeat(np.array([o.cull for o in objects]), face_counts)
    return Combined(faces=faces, face_offset=face_offset, vertex_offset=vertex_offset, cull=cull)


def split_faces(combined_id: np.ndarray, combined: Combined) -> tuple[np.ndarray, np.ndarray]:
    """A (H, W) int64 image of combined face indices (-1 empty) -> (triangle_id, object_id), both
    (H, W) int64: the face index within its object and the object's index, -1 where empty.
    ParameterError for ``combined`` not a :class:`Combined` or ``combined_id`` not a numpy array of
    integers, or holding an index outside [-1, F - 1] (F = the combined faces; one min and max pass:
    an index past the last face would be given to the last object, silently)."""
    if not isinstance(combined, Combined):
        raise ParameterError("combined", "a softraster.objects.Combined (objects.combine(objects))", type(combined).__name__)
    if not isinstance(combined_id, np.ndarray) or combined_id.dtype.kind not in "iu":
        raise ParameterError("combined_id", "a numpy array of integer face indices (-1 empty)",
                             f"an array of {combined_id.dtype}" if isinstance(combined_id, np.ndarray)
                             else type(combined_id).__name__)
    if combined_id.size:
        low, high, total = int(combined_id.min()), int(combined_id.max()), int(combined.face_offset[-1])
        if low < -1 or high >= total:
            raise ParameterError("combined_id",
                                 f"face indices in [0, {total - 1}], or -1 where empty (found {low}..{high})")
    covered = combined_id >= 0
    object_id = np.full(combined_id.shape, -1, np.int64)
    triangle_id = np.full(combined_id.shape, -1, np.int64)
    which = combined.object_of(combined_id[covered])
    object_id[covered] = which
    triangle_id[covered] = combined_id[covered] - combined.face_offset[which]
    return triangle_id, object_id
