"""What a render returns: colour, depth, triangle id and barycentrics per pixel."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import ParameterError
from .image_io import png_bytes


#: Pixels a band of :meth:`Framebuffer.covers_any` (2^14: 16 rows of a 1024-wide frame).
COVERS_ANY_PIXELS = 1 << 14

#: The arrays of a Framebuffer: name -> (their shape after (H, W), the dtype kinds taken, in words).
#: object_id and depth_code may also be None (:func:`check_arrays`).
ARRAY_RULES = {"depth": ((), "iuf", "real numbers"), "color": ((4,), "iuf", "real numbers"),
               "triangle_id": ((), "iu", "integers"), "bary": ((3,), "iuf", "real numbers"),
               "object_id": ((), "iu", "integers"), "depth_code": ((), "iu", "integers")}


def check_arrays(arrays: dict) -> None:
    """ParameterError naming ``framebuffer.<name>`` unless each of ``arrays`` ({name: value} of
    :data:`ARRAY_RULES`' names; object_id and depth_code may be None or left out) is a numpy array
    of its rule's dtype and of shape (H, W) + its rule's, (H, W) the shape of ``depth``: the one
    check of a Framebuffer's arrays (its construction). Shapes and dtypes only: no pass over the
    pixels, no copy."""
    depth = arrays.get("depth")
    height_width = depth.shape if isinstance(depth, np.ndarray) and depth.ndim == 2 else None
    others = {value.shape[:2] for name, value in arrays.items()  # (H, W) of the others, each of its rule's rank
              if name != "depth" and name in ARRAY_RULES and isinstance(value, np.ndarray)
              and value.ndim == 2 + len(ARRAY_RULES[name][0])}
    if height_width is not None and len(others) == 1 and height_width not in others and len(arrays) > 2:
        (shared,) = others  # every other array agrees: depth is the one of another size
        raise ParameterError("framebuffer.depth", f"an (H, W) numpy array of real numbers (H, W = {shared[0]}, "
                             f"{shared[1]}: the other arrays' shape)", f"an array of {depth.dtype} of shape {depth.shape}")
    for name, (trailing, kinds, words) in ARRAY_RULES.items():
        value = arrays.get(name)
        if value is None and name in ("object_id", "depth_code"):
            continue
        shape = "(H, W" + "".join(f", {n}" for n in trailing) + ")"
        expected = f"an {shape} numpy array of {words}" + (
            f" (H, W = {height_width[0]}, {height_width[1]}: depth's shape)" if height_width and name != "depth" else "")
        if not isinstance(value, np.ndarray):
            raise ParameterError(f"framebuffer.{name}", expected, type(value).__name__)
        if value.dtype.kind not in kinds or (height_width is None and name == "depth") or (
                height_width is not None and value.shape != height_width + trailing):
            raise ParameterError(f"framebuffer.{name}", expected, f"an array of {value.dtype} of shape {value.shape}")


@dataclass(frozen=True)
class Framebuffer:
    """The result of :func:`softraster.render`, on either backend. Row 0 is the top of the image.

    color (H, W, 4) float32: linear RGBA, unclamped; ``background`` where nothing was drawn.
    depth (H, W) float32: the depth buffer's value as a window depth in [0, 1]: for a float32
        buffer the stored gl_FragCoord.z, for a unorm buffer ``code / (2^b - 1)`` (rounded once to
        float32); the clear value where nothing was drawn (1.0, or 0.0 for reversed Z).
    triangle_id (H, W) int64: index into mesh.faces (of its own object's mesh in a scene of several
        objects); -1 where nothing was drawn.
    bary (H, W, 3) float32: perspective-correct barycentrics of the face's vertices; 0 where empty.
    info: backend, renderer string, warnings and counts (``depth_format``, ``depth_mode`` and,
        for several objects, ``objects``, when not the defaults).
    object_id (H, W) int64: index of the object drawn (0 for a one-mesh render); -1 where empty.
        Filled in from triangle_id when not given.
    depth_code (H, W) uint32 or None: the stored codes of a unorm depth buffer (unorm24, unorm16;
        the clear code where empty); None for a float32 buffer, whose codes are ``depth`` itself.
    """

    color: np.ndarray
    depth: np.ndarray
    triangle_id: np.ndarray
    bary: np.ndarray
    info: dict = field(default_factory=dict, compare=False)
    object_id: np.ndarray | None = field(default=None, compare=False)
    depth_code: np.ndarray | None = field(default=None, compare=False)

    def __post_init__(self):
        check_arrays({"color": self.color, "depth": self.depth, "triangle_id": self.triangle_id, "bary": self.bary,
                      "object_id": self.__dict__.get("_object_id"), "depth_code": self.depth_code})  # (not made)
        if not isinstance(self.info, dict):
            raise ParameterError("framebuffer.info", "a dict (backend, renderer, warnings, counts)",
                                 type(self.info).__name__)

    @property
    def size(self) -> tuple[int, int]:
        height, width = self.depth.shape
        return width, height

    @property
    def coverage(self) -> np.ndarray:
        """(H, W) bool: where a triangle was drawn."""
        return self.triangle_id >= 0

    def covers_any(self) -> bool:
        """Whether a triangle was drawn anywhere (``coverage.any()``), looked for in bands of rows
        from the middle row outwards: a frame that shows something is usually decided in its first
        band, without a pass over the whole image (every render asks: the warning of an empty one)."""
        ids = self.triangle_id  # (H, W)
        rows, width = ids.shape
        band = max(1, COVERS_ANY_PIXELS // max(width, 1))
        for start in sorted(range(0, rows, band), key=lambda first: abs(first + band // 2 - rows // 2)):
            if (ids[start:start + band] >= 0).any():
                return True
        return False

    def arrays(self) -> dict[str, np.ndarray]:
        """The arrays by name (what ``--save-arrays`` writes): color, depth, triangle_id, bary;
        object_id too for a render of several objects (info["objects"]), and depth_code for a
        unorm depth buffer (so a one-mesh float32 render writes exactly the four it always did)."""
        arrays = {"color": self.color, "depth": self.depth, "triangle_id": self.triangle_id, "bary": self.bary}
        if self.info.get("objects") is not None:
            arrays["object_id"] = self.object_id
        if self.depth_code is not None:
            arrays["depth_code"] = self.depth_code
        return arrays

    def _repr_png_(self) -> bytes:
        """The colour as PNG bytes, 8-bit RGBA exactly as :func:`softraster.save_png` writes it:
        how a Jupyter notebook shows a Framebuffer."""
        return png_bytes(self.color)


def _get_object_id(self) -> np.ndarray:
    """(H, W) int64 object index, -1 where empty; for a one-mesh render made on first access from
    triangle_id (0 where covered), so that a render that never asks costs no extra (H, W) array."""
    value = self.__dict__.get("_object_id")
    if value is None:
        value = np.minimum(self.triangle_id, 0, dtype=np.int64)  # -1 stays -1, a face index becomes 0: one array, no temporaries
        self.__dict__["_object_id"] = value
    return value


def _set_object_id(self, value) -> None:  # the dataclass __init__ (frozen: through object.__setattr__)
    self.__dict__["_object_id"] = value


Framebuffer.object_id = property(_get_object_id, _set_object_id, doc="(H, W) int64 object index, -1 where empty.")
