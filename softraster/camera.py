"""The camera: where it stands, where it looks, and its perspective frustum."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ParameterError
from .transforms import finite_vector, look_at, perspective, validate_projection


@dataclass(frozen=True)
class Camera:
    """A perspective camera, as the report's viewer had.

    eye, target, up: 3-vectors in world space (finite; up not parallel to target - eye).
    fov_y: *vertical* field of view in degrees, 0 < fov_y < 180 (the report says horizontal: erratum 2).
    near, far: distances of the clipping planes, 0 < near < far.
    The aspect ratio is not stored: it is W / H of the framebuffer each render uses.
    Invalid values raise ``ParameterError`` naming the field.
    """

    eye: tuple = (0.0, 0.0, 5.0)
    target: tuple = (0.0, 0.0, 0.0)
    up: tuple = (0.0, 1.0, 0.0)
    fov_y: float = 45.0
    near: float = 1.5
    far: float = 20.0

    def __post_init__(self):
        for name in ("eye", "target", "up"):
            object.__setattr__(self, name, tuple(float(v) for v in finite_vector(name, getattr(self, name))))
        fov_y, _, near, far = validate_projection(self.fov_y, 1.0, self.near, self.far)
        for name, value in (("fov_y", fov_y), ("near", near), ("far", far)):
            object.__setattr__(self, name, value)
        look_at(self.eye, self.target, self.up)  # raises for eye == target or a parallel up

    def view_matrix(self) -> np.ndarray:
        """V (4, 4) float64, HMM_LookAt_RH(eye, target, up)."""
        return look_at(self.eye, self.target, self.up)

    def projection_matrix(self, aspect: float) -> np.ndarray:
        """P (4, 4) float64, HMM_Perspective(fov_y, aspect, near, far)."""
        return perspective(self.fov_y, aspect, self.near, self.far)

    def replace(self, **changes) -> "Camera":
        """A copy with some fields changed (validated again)."""
        fields = dict(eye=self.eye, target=self.target, up=self.up, fov_y=self.fov_y, near=self.near, far=self.far)
        unknown = sorted(set(changes) - set(fields))
        if unknown:
            raise ParameterError(f"Camera.replace({unknown[0]}=...)", f"a field of Camera: {', '.join(fields)}", unknown[0])
        fields.update(changes)
        return Camera(**fields)
