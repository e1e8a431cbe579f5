"""The visibility result of the pipeline, before shading (PyTorch3D's ``Fragments``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .conventions import window_rows_to_image
from .depth_test import Visible
from .interpolate import original_barycentrics, perspective_barycentrics, screen_barycentrics
from .triangle_setup import SetupTriangles


@dataclass(frozen=True)
class Fragments:
    """One entry per visible pixel: ``face[n]`` is the mesh face seen at window pixel
    ``pixel[n]``, with perspective-correct barycentrics ``bary[n]`` of that face's three
    vertices (also for clipped faces) and window depth ``depth[n]``.

    size: (W, H).
    pixel (N,) int64: window index ``j * W + i``, column i, row j counted from the *bottom*.
    face (N,) int64: index into mesh.faces.
    bary (N, 3) float64: sum 1; ``attribute = sum_k bary[n, k] * attribute[faces[face[n], k]]``.
    depth (N,) float32: window depth (gl_FragCoord.z) in [0, 1].
    front_facing (N,) bool: gl_FrontFacing.
    dense images come from :meth:`image` (row 0 = top, as every softraster output).
    """

    size: tuple[int, int]
    pixel: np.ndarray
    face: np.ndarray
    bary: np.ndarray
    depth: np.ndarray
    front_facing: np.ndarray

    @property
    def count(self) -> int:
        return int(self.pixel.size)

    def image(self, values: np.ndarray, fill, dtype=None) -> np.ndarray:
        """Scatter per-fragment values (N, ...) into an (H, W, ...) image, ``fill`` elsewhere."""
        width, height = self.size
        values = np.asarray(values)
        dtype = dtype or values.dtype
        window = np.empty((height * width,) + values.shape[1:], dtype=dtype)
        window[...] = fill
        window[self.pixel] = values
        return window_rows_to_image(window.reshape((height, width) + values.shape[1:]))


def interpolate_fragments(visible: Visible, triangles: SetupTriangles, size: tuple[int, int]) -> Fragments:
    """Stage 5 for the visible pixels: barycentrics of the winning triangle, mapped to its face."""
    width, _ = size
    winner = visible.triangle
    screen = screen_barycentrics(triangles.window[winner][..., :2], visible.pixel % width, visible.pixel // width)
    perspective = perspective_barycentrics(screen, triangles.inv_w[winner])
    bary = perspective if triangles.weights is None else original_barycentrics(perspective, triangles.weights[winner])
    return Fragments(
        size=size,
        pixel=visible.pixel,
        face=triangles.face[winner],
        bary=bary,
        depth=visible.depth,
        front_facing=triangles.orientation[winner] > 0,
    )
