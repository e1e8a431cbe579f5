"""What a render returns: colour, depth, triangle id and barycentrics per pixel."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Framebuffer:
    """The result of :func:`softraster.render`, on either backend. Row 0 is the top of the image.

    color (H, W, 4) float32: linear RGBA, unclamped; ``background`` where nothing was drawn.
    depth (H, W) float32: window depth in [0, 1] (gl_FragCoord.z); 1.0 where nothing was drawn.
    triangle_id (H, W) int64: index into mesh.faces; -1 where nothing was drawn.
    bary (H, W, 3) float32: perspective-correct barycentrics of the face's vertices; 0 where empty.
    info: backend, renderer string, warnings and counts.
    """

    color: np.ndarray
    depth: np.ndarray
    triangle_id: np.ndarray
    bary: np.ndarray
    info: dict = field(default_factory=dict, compare=False)

    @property
    def size(self) -> tuple[int, int]:
        height, width = self.depth.shape
        return width, height

    @property
    def coverage(self) -> np.ndarray:
        """(H, W) bool: where a triangle was drawn."""
        return self.triangle_id >= 0

    def arrays(self) -> dict[str, np.ndarray]:
        """The four arrays by name (what ``--save-arrays`` writes)."""
        return {"color": self.color, "depth": self.depth, "triangle_id": self.triangle_id, "bary": self.bary}

    def _repr_png_(self) -> bytes:
        """The colour as PNG bytes, 8-bit RGBA exactly as :func:`softraster.save_png` writes it:
        how a Jupyter notebook shows a Framebuffer."""
        from .image_io import png_bytes

        return png_bytes(self.color)
