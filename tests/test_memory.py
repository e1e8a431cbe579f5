"""softraster.memory: a frame's arrays as views of one block (issue 12). The layout is the module's
promise (aligned, disjoint, C-contiguous, of the asked shapes and dtypes), and a render's images
in that block behave as arrays of their own."""

from __future__ import annotations

import numpy as np
import pytest

import softraster as sr
from softraster.memory import ALIGN, LARGE_FROM, LARGE_PAGE, frame_arrays

KINDS = [((7, 5, 4), np.float32), ((7, 5, 3), np.float32), ((7, 5), np.float32), ((7, 5), np.int64),
         ((7, 5), np.uint32), ((0,), np.float64), ((3,), np.uint8)]


def _address(array: np.ndarray) -> int:
    return array.__array_interface__["data"][0]


@pytest.mark.parametrize("scale", [1, 4000])  # a small block, and one of more than LARGE_FROM bytes
def test_frame_arrays_are_aligned_disjoint_and_as_asked(scale):
    kinds = [((shape[0] * scale,) + shape[1:], dtype) for shape, dtype in KINDS]
    arrays = frame_arrays(kinds)
    total = sum(a.nbytes for a in arrays)
    assert (total >= LARGE_FROM) == (scale > 1), total
    spans = []
    for array, (shape, dtype) in zip(arrays, kinds):
        assert array.shape == shape and array.dtype == dtype and array.flags.c_contiguous and array.flags.writeable
        if array.nbytes:  # (an empty array has no memory to place)
            assert array.flags.aligned and _address(array) % ALIGN == 0
            spans.append((_address(array), _address(array) + array.nbytes))
    if scale > 1:
        assert _address(arrays[0]) % LARGE_PAGE == 0
    spans.sort()
    assert all(end <= start for (_, end), (start, _) in zip(spans, spans[1:]))  # no two overlap
    for number, array in enumerate(arrays):  # each written alone: the others keep their bytes
        array.view(np.uint8)[...] = number + 1
    for number, array in enumerate(arrays):
        assert np.all(array.view(np.uint8) == number + 1)


def test_a_renders_images_are_independent_arrays():
    fb = sr.render(sr.primitives.icosphere(2), sr.Camera(eye=(0.0, 0.0, 3.0)), (64, 48), "phong")
    before = {name: array.copy() for name, array in fb.arrays().items()}
    for name, array in fb.arrays().items():
        assert array.flags.c_contiguous and array.flags.aligned, name
    fb.color[...] = 7.0  # one image overwritten: the others unchanged
    for name, array in fb.arrays().items():
        if name != "color":
            assert array.tobytes() == before[name].tobytes(), name
    fb.triangle_id[...] = 3
    assert fb.bary.tobytes() == before["bary"].tobytes() and fb.depth.tobytes() == before["depth"].tobytes()
