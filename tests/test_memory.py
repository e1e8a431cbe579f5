"""softraster.memory: a frame's arrays as views of one block (issue 12). The layout is the module's
promise (aligned, disjoint, C-contiguous, of the asked shapes and dtypes), and a render's images
in that block behave as arrays of their own."""

from __future__ import annotations

import numpy as np
import pytest

import softraster as sr
from softraster import memory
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
            same = array.tobytes() == before[name].tobytes()
            assert same, name
    fb.triangle_id[...] = 3
    same = fb.bary.tobytes() == before["bary"].tobytes() and fb.depth.tobytes() == before["depth"].tobytes()
    assert same


def _block_address(arrays) -> int:
    return min(_address(array) for array in arrays if array.nbytes)


KIND = [((256, 256, 4), np.float32), ((256, 256), np.int64)]  # 1.5 MiB: a tracked block


def test_a_block_nothing_uses_is_handed_out_again_and_one_in_use_never(monkeypatch):
    monkeypatch.setattr(memory, "_tracked", [])
    first = frame_arrays(KIND)
    address = _block_address(first)
    del first
    again = frame_arrays(KIND)
    assert _block_address(again) == address  # recycled
    for keep in (lambda a: a[1], lambda a: a[0][3:9, ::2], lambda a: memoryview(a[1]),
                 lambda a: np.frombuffer(memoryview(a[0]).cast("B"), np.uint8)):
        kept = keep(again)  # any array, view or buffer of the block keeps it in use
        del again
        other = frame_arrays(KIND)
        assert _block_address(other) != address
        del other, kept
        again = frame_arrays(KIND)
        assert _block_address(again) == address  # free once that is gone
    assert frame_arrays([((256, 256, 4), np.float32)])[0].ctypes.data != address  # another size: a new block


def test_recycling_is_bounded_and_makes_room(monkeypatch):
    monkeypatch.setattr(memory, "_tracked", [])
    monkeypatch.setattr(memory, "RECYCLE_BYTES", 4 << 20)
    kept = [frame_arrays(KIND) for _ in range(4)]  # 1.5 MiB each: two tracked, two not
    assert memory.recycled_bytes() <= memory.RECYCLE_BYTES and len(memory._tracked) == 2
    del kept
    wide = frame_arrays([((512, 512, 4), np.float32)])  # 4 MiB + a large page: bigger than the bound
    assert len(memory._tracked) == 2 and memory.recycled_bytes() <= memory.RECYCLE_BYTES
    del wide
    other = frame_arrays([((300, 300, 4), np.float32)])  # 1.4 MiB: the oldest unused block makes room
    assert memory.recycled_bytes() <= memory.RECYCLE_BYTES
    assert any(block.size == _block_size([((300, 300, 4), np.float32)]) for block in memory._tracked)
    del other
    monkeypatch.setattr(memory, "COUNTED", False)  # no reference counts: every block is new, none tracked
    tracked = list(memory._tracked)
    for _ in range(3):
        assert not any(np.shares_memory(frame_arrays(KIND)[0], block) for block in tracked)
    assert len(memory._tracked) == len(tracked)


def _block_size(kinds) -> int:
    total = sum(-(-int(np.prod(shape)) * np.dtype(dtype).itemsize // ALIGN) * ALIGN for shape, dtype in kinds)
    return total + (LARGE_PAGE if total >= LARGE_FROM else ALIGN)


CASES = [("phong", "float32", "standard"), ("gouraud", "unorm24", "standard"), ("flat", "unorm16", "reversed"),
         ("depth", "float32", "reversed_infinite"), ("normals", "float32", "standard")]


@pytest.mark.parametrize("shading, depth_format, depth_mode", CASES)
def test_recycled_memory_never_shows_in_a_render(monkeypatch, shading, depth_format, depth_mode):
    """Every block a render may get is filled with a bit pattern first (NaN floats, odd ints):
    the render is byte for byte the one made in new memory, one mesh or several objects."""
    camera = sr.Camera(eye=(0.4, 0.3, 2.2), near=0.5)
    size = (160, 128)
    meshes = [sr.primitives.icosphere(2), [sr.Object(sr.primitives.torus()),
                                           sr.Object(sr.primitives.cube(), sr.model_matrix(translate=(0.6, 0, 0)))]]
    for mesh in meshes:
        monkeypatch.setattr(memory, "RECYCLE_BYTES", 0)
        expected = sr.render(mesh, camera, size, shading, depth_format=depth_format, depth_mode=depth_mode)
        monkeypatch.setattr(memory, "RECYCLE_BYTES", 1 << 27)
        monkeypatch.setattr(memory, "_tracked", [])
        for _ in range(2):  # the first render fills the pool; the second gets its poisoned blocks
            sr.render(mesh, camera, size, shading, depth_format=depth_format, depth_mode=depth_mode)
            for block in memory._tracked:
                block[...] = 0xFF
            del block  # (the loop's name would keep the last one in use)
            got = sr.render(mesh, camera, size, shading, depth_format=depth_format, depth_mode=depth_mode)
            assert any(np.shares_memory(got.color, block) for block in memory._tracked)  # a recycled block
            assert got.arrays().keys() == expected.arrays().keys()
            for name, array in expected.arrays().items():
                same = array.tobytes() == got.arrays()[name].tobytes()  # a bool: a failure reports at once
                assert same, name
            del got
