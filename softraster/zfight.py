"""Z-fighting predicted: which of several overlapping surfaces a depth buffer format keeps at
each pixel, computed from the exact geometry rather than by the pipeline.

For every object of a scene and every pixel centre it covers, the eye-space ray through the
centre is intersected, in float64, with the plane of the object's face seen there; that gives
the exact eye depth d, the exact window depth (:func:`softraster.depth.window_depth`, or
:func:`softraster.depth.reversed_window_depth` for reversed Z) and the value a buffer of the
format stores for it (:func:`softraster.depth.encode`, round to nearest). The predicted winner
at a pixel is the object whose stored value passes the depth test first in draw order: the
least (greatest for reversed Z), the first listed on a tie. The pipeline evaluates the depth in
float32 (the depth plane of llvmpipe); the two agree except where the exact depth lies within
float32 rounding of a code boundary (measured in tests/test_zfight.py).

The *boundary* of the fight, the curve a figure draws: where the two nearest surfaces at a
pixel, ``delta = d2 - d1`` apart along the view axis, are exactly one resolution apart,
``softraster.depth.resolution(d1) = delta``; beyond it (ratio = resolution / delta > 1) the two
may store the same value and, when the nearer is drawn second, it wins only sometimes: in a share
of about delta / resolution of the pixels (the two values fall in one bucket of the format with
probability 1 - delta / resolution). For unorm16 that is what renders show (tests/test_zfight.py);
for unorm24 and float32 far from the camera the float32 arithmetic of the pipeline, whose depth
steps there are as fine as the buffer's, adds its own error and the shares differ.

Which face covers a pixel comes from a float32 render of each object on its own (coverage, not
depth, is what it contributes; coverage is checked against GL elsewhere).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import depth as D
from .depth_test import depth_setup
from .errors import ParameterError
from .objects import Object, as_objects

#: softraster.depth format names of the buffer formats and modes.
_FORMAT_MODEL = {("float32", False): "float32", ("float32", True): "reversed_float32",
                 ("unorm24", False): "unorm24", ("unorm24", True): "unorm24",
                 ("unorm16", False): "unorm16", ("unorm16", True): "unorm16"}


@dataclass(frozen=True)
class Prediction:
    """The predicted depth test of a scene, image arrays (row 0 at the top).

    distance (K, H, W) float64: exact eye depth of object k at each pixel, inf where it is absent.
    stored (K, H, W) float64: the value the buffer stores for it (a code, or a float32 value), NaN absent.
    winner (H, W) int64: the object kept, -1 where none covers the pixel.
    separation (H, W) float64: d2 - d1 of the two nearest surfaces (inf where fewer than two).
    resolution (H, W) float64: the format's resolution at d1 (softraster.depth.resolution).
    ratio (H, W) float64: resolution / separation (> 1: the two may store the same value).
    """

    distance: np.ndarray
    stored: np.ndarray
    winner: np.ndarray
    separation: np.ndarray
    resolution: np.ndarray
    ratio: np.ndarray

    def beyond(self) -> np.ndarray:
        """(H, W) bool: pixels beyond the predicted boundary, ratio > 1 (the two nearest surfaces
        may store the same value there)."""
        with np.errstate(invalid="ignore"):
            return self.ratio > 1.0

    def boundary(self) -> np.ndarray:
        """(H, W) bool: the outline of :meth:`beyond`, its pixels with a 4-neighbour outside it
        (or on the image's edge): the predicted boundary of the fight, as a figure draws it."""
        inside = self.beyond()
        padded = np.pad(inside, 1, constant_values=False)
        interior = padded[:-2, 1:-1] & padded[2:, 1:-1] & padded[1:-1, :-2] & padded[1:-1, 2:]
        return inside & ~interior


def _eye_rays(camera, size) -> np.ndarray:
    """(H, W, 3) float64: for each pixel centre (image rows, row 0 at the top) the eye-space
    point at eye depth 1 on its ray, (x_ndc aspect / c, y_ndc / c, -1) with c = 1 / tan(fov / 2)
    (the first two rows of the perspective and reversed projections)."""
    width, height = size
    c = 1.0 / np.tan(np.radians(camera.fov_y) / 2.0)
    x_ndc = 2.0 * (np.arange(width) + 0.5) / width - 1.0
    y_ndc = 2.0 * (np.arange(height) + 0.5) / height - 1.0
    x = np.broadcast_to(x_ndc[None, :] * (width / height) / c, (height, width))
    y = np.broadcast_to(y_ndc[::-1, None] / c, (height, width))  # image row 0 is the top
    return np.stack([x, y, -np.ones((height, width))], axis=-1)


def exact_distances(item: Object, camera, size, face_id: np.ndarray) -> np.ndarray:
    """(H, W) float64 exact eye depth of ``item``'s face ``face_id`` (H, W) int64 (-1: absent,
    giving inf) at each pixel centre: the ray through the centre meets the face's plane."""
    view = camera.view_matrix() @ item.model
    homogeneous = np.concatenate([item.mesh.positions, np.ones((item.mesh.positions.shape[0], 1))], axis=1)
    eye = (homogeneous @ view.T)[:, :3]
    corners = eye[item.mesh.faces]  # (F, 3, 3)
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    offset = np.einsum("fc,fc->f", normal, corners[:, 0])
    rays = _eye_rays(camera, size)
    distance = np.full(face_id.shape, np.inf)
    covered = face_id >= 0
    face = face_id[covered]
    with np.errstate(divide="ignore", invalid="ignore"):
        distance[covered] = offset[face] / np.einsum("nc,nc->n", normal[face], rays[covered])
    return distance


def predict(objects, camera, size, depth_format: str = "float32", depth_mode: str = "standard") -> Prediction:
    """The predicted depth test of ``objects`` (a list of softraster.Object) in a buffer of
    ``depth_format`` tested as ``depth_mode`` (see the module docstring)."""
    from .pipeline import render

    items = as_objects(objects)
    if items is None:
        raise ParameterError("objects", "a non-empty list of softraster.Object", type(objects).__name__)
    setup = depth_setup(depth_format, depth_mode)
    n, f = camera.near, camera.far
    distances, stored = [], []
    for item in items:
        alone = render(item.mesh, camera, size, "depth", item.model, item.cull, depth_mode=setup.mode)
        d = exact_distances(item, camera, size, alone.triangle_id)
        present = np.isfinite(d)
        if setup.reversed:
            window = D.reversed_window_depth(np.where(present, d, n), n, f, infinite=setup.infinite)
        else:
            window = D.window_depth(np.where(present, d, n), n, f)
        value = D.encode(window, setup.format, "exact").astype(np.float64)
        distances.append(d)
        stored.append(np.where(present, value, np.nan))
    distance, stored = np.stack(distances), np.stack(stored)
    present = np.isfinite(distance)
    order = -stored if setup.reversed else stored
    order = np.where(present, order, np.inf)
    winner = np.argmin(order, axis=0)  # the first of equal values: draw order
    winner[~present.any(axis=0)] = -1
    nearest = np.sort(distance, axis=0)
    d1 = nearest[0]
    d2 = nearest[1] if nearest.shape[0] > 1 else np.full(d1.shape, np.inf)
    two = np.isfinite(d1) & np.isfinite(d2)
    with np.errstate(invalid="ignore"):  # inf - inf where no surface: not used
        separation = np.where(two, d2 - d1, np.inf)
    model = _FORMAT_MODEL[(setup.format, setup.reversed)]
    projection = "perspective"
    resolution = np.full(d1.shape, np.nan)
    if two.any():
        if setup.infinite:  # the reversed infinite mapping r = n / d: its bucket width in distance
            r = D.reversed_window_depth(d1[two], n, f, infinite=True)
            quantum = D.quantum(1.0 - r, "reversed_float32") if setup.bits is None else np.full(r.shape, 1.0 / setup.top_code)
            resolution[two] = quantum * d1[two] ** 2 / n
        else:
            resolution[two] = D.resolution(np.clip(d1[two], n, f), n, f, model, projection)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(two, resolution / separation, np.nan)
    return Prediction(distance=distance, stored=stored, winner=winner, separation=separation,
                      resolution=resolution, ratio=ratio)
