"""softraster.memory: a frame's arrays, each in a block of its own, recycled once nothing uses it
(issue 12). The layout is the module's promise (aligned, disjoint, C-contiguous, of the asked
shapes and dtypes), a block is handed out again only when no array, view or buffer of it is
alive, and no byte of a recycled block shows in a render."""

from __future__ import annotations

import numpy as np
import pytest

import softraster as sr
from softraster import memory
from softraster.errors import ParameterError
from softraster.memory import ALIGN, LARGE_FROM, LARGE_PAGE, frame_arrays

KINDS = [((7, 5, 4), np.float32), ((7, 5, 3), np.float32), ((7, 5), np.float32), ((7, 5), np.int64),
         ((7, 5), np.uint32), ((0,), np.float64), ((3,), np.uint8)]


def _address(array: np.ndarray) -> int:
    return array.__array_interface__["data"][0]


@pytest.mark.parametrize("scale", [1, 8000])  # small arrays, and some of more than LARGE_FROM bytes
def test_frame_arrays_are_aligned_disjoint_and_as_asked(scale):
    kinds = [((shape[0] * scale,) + shape[1:], dtype) for shape, dtype in KINDS]
    arrays = frame_arrays(kinds)
    assert any(a.nbytes >= LARGE_FROM for a in arrays) == (scale > 1)
    spans = []
    for array, (shape, dtype) in zip(arrays, kinds):
        assert array.shape == shape and array.dtype == dtype and array.flags.c_contiguous and array.flags.writeable
        if array.nbytes:  # (an empty array has no memory to place)
            assert array.flags.aligned and _address(array) % (LARGE_PAGE if array.nbytes >= LARGE_FROM else ALIGN) == 0
            spans.append((_address(array), _address(array) + array.nbytes))
            assert array.base is not None and array.base.nbytes < array.nbytes + LARGE_PAGE + ALIGN  # its own block
    spans.sort()
    assert all(end <= start for (_, end), (start, _) in zip(spans, spans[1:]))  # no two overlap
    for number, array in enumerate(arrays):  # each written alone: the others keep their bytes
        array.view(np.uint8)[...] = number + 1
    for number, array in enumerate(arrays):
        assert np.all(array.view(np.uint8) == number + 1)


@pytest.mark.parametrize("shape", [(2, -3), (2.0, 3), (True, 3)])
def test_bad_shapes_are_refused(shape):
    with pytest.raises(ParameterError, match="shape"):
        frame_arrays([(shape, np.float32)])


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


def test_a_kept_image_keeps_only_its_own_block():
    fb = sr.render(sr.primitives.icosphere(2), sr.Camera(eye=(0.0, 0.0, 3.0)), (512, 512), "depth")
    depth = fb.depth
    del fb
    assert depth.base.nbytes <= depth.nbytes + LARGE_PAGE + ALIGN  # not the colour's, ids' and barycentrics' too


KIND = [((256, 256, 4), np.float32), ((256, 256), np.int64)]  # 1 MiB and 0.5 MiB: tracked blocks


def test_a_block_nothing_uses_is_handed_out_again_and_one_in_use_never(monkeypatch):
    monkeypatch.setattr(memory, "_tracked", [])
    first = frame_arrays(KIND)
    addresses = [_address(a) for a in first]
    del first
    again = frame_arrays(KIND)
    assert [_address(a) for a in again] == addresses  # recycled, each its own block
    for keep in (lambda a: a[1], lambda a: a[1][3:9, ::2], lambda a: memoryview(a[1]),
                 lambda a: np.frombuffer(memoryview(a[1]).cast("B"), np.uint8), lambda a: a[1].reshape(-1)[None]):
        kept = keep(again)  # any array, view or buffer of the int64 array keeps its block in use
        del again
        other = frame_arrays(KIND)
        assert _address(other[0]) == addresses[0] and _address(other[1]) != addresses[1]
        del other, kept
        again = frame_arrays(KIND)
        assert [_address(a) for a in again] == addresses  # free once that is gone
    del again
    wide = frame_arrays([((256, 256, 8), np.float32)])[0]  # another size: a new block
    assert _address(wide) not in addresses


def test_recycling_is_bounded_and_makes_room(monkeypatch):
    monkeypatch.setattr(memory, "_tracked", [])
    monkeypatch.setattr(memory, "RECYCLE_BYTES", 4 << 20)
    kept = [frame_arrays(KIND) for _ in range(4)]  # 1.5 MiB a pair: some tracked, the rest not
    tracked = len(memory._tracked)
    assert memory.recycled_bytes() <= memory.RECYCLE_BYTES and 0 < tracked < 8
    del kept
    wide = frame_arrays([((512, 512, 4), np.float32)])  # 4 MiB and a large page: more than the bound
    assert len(memory._tracked) == tracked and memory.recycled_bytes() <= memory.RECYCLE_BYTES
    del wide
    other = frame_arrays([((300, 300, 4), np.float32)])[0]  # 1.4 MiB: unused blocks dropped, oldest first
    assert memory.recycled_bytes() <= memory.RECYCLE_BYTES
    assert any(np.shares_memory(other, block) for block in memory._tracked)
    del other
    monkeypatch.setattr(memory, "COUNTED", False)  # no reference counts: every block is new, none tracked
    tracked = list(memory._tracked)
    for _ in range(3):
        assert not any(np.shares_memory(frame_arrays(KIND)[0], block) for block in tracked)
    assert len(memory._tracked) == len(tracked)


CASES = [("phong", "float32", "standard"), ("gouraud", "unorm24", "standard"), ("flat", "unorm16", "reversed"),
         ("depth", "float32", "reversed_infinite"), ("normals", "float32", "standard")]


@pytest.mark.parametrize("shading, depth_format, depth_mode", CASES)
def test_recycled_memory_never_shows_in_a_render(monkeypatch, shading, depth_format, depth_mode):
    """Every block a render may get is filled with a bit pattern first (0xFF: NaN floats and -1
    ids, the empty pixel's id; 0x5A: none of the fills): the render is byte for byte the one
    made without recycling, one mesh or several objects."""
    camera = sr.Camera(eye=(0.4, 0.3, 2.2), near=0.5)
    size = (160, 128)
    meshes = [sr.primitives.icosphere(2), [sr.Object(sr.primitives.torus()),
                                           sr.Object(sr.primitives.cube(), sr.model_matrix(translate=(0.6, 0, 0)))]]
    for mesh in meshes:
        monkeypatch.setattr(memory, "RECYCLE_BYTES", 0)
        expected = sr.render(mesh, camera, size, shading, depth_format=depth_format, depth_mode=depth_mode)
        monkeypatch.setattr(memory, "RECYCLE_BYTES", 1 << 27)
        monkeypatch.setattr(memory, "_tracked", [])
        for poison in (0xFF, 0x5A):  # NaN floats and -1 ids; odd bit patterns in every dtype
            sr.render(mesh, camera, size, shading, depth_format=depth_format, depth_mode=depth_mode)  # fills the pool
            for block in memory._tracked:
                block[...] = poison
            del block  # (the loop's name would keep the last one in use)
            got = sr.render(mesh, camera, size, shading, depth_format=depth_format, depth_mode=depth_mode)
            assert any(np.shares_memory(got.color, block) for block in memory._tracked)  # a recycled block
            assert got.arrays().keys() == expected.arrays().keys()
            for name, array in expected.arrays().items():
                same = array.tobytes() == got.arrays()[name].tobytes()  # a bool: a failure reports at once
                assert same, name
            del got


def test_a_free_block_of_another_size_is_not_handed_to_a_smaller_array(monkeypatch):
    """memory.frame_arrays: a tracked block nothing uses is handed to the next array *of that
    size* (the next frame of the same size gets its old memory back); a smaller frame gets blocks
    of its own size, so that a kept small image never pins a big frame's block (the module's
    promise: a kept image keeps its own block, only its own) and the big frame that follows finds
    its blocks free again."""
    monkeypatch.setattr(memory, "_tracked", [])
    big_kind = [((512, 512, 4), np.float32)]   # 4 MiB: on large pages
    small_kind = [((64, 64, 4), np.float32)]   # 64 KiB
    big = frame_arrays(big_kind)[0]
    big_address = _address(big)
    del big
    small = frame_arrays(small_kind)[0]
    assert small.base.nbytes <= small.nbytes + ALIGN  # a block of its own size, not the free 4 MiB one
    again = frame_arrays(big_kind)[0]
    assert _address(again) == big_address  # the big frame's block waited for a frame of its size
    assert again.base.nbytes <= again.nbytes + LARGE_PAGE
    del small, again


def test_a_small_frame_after_a_big_one_keeps_small_blocks(monkeypatch):
    """The same through sr.render: after a 512 x 512 frame is dropped, a kept 64 x 48 frame's
    images hold blocks of about their own size (not the big frame's)."""
    monkeypatch.setattr(memory, "_tracked", [])
    camera = sr.Camera(eye=(0.0, 0.0, 3.0))
    mesh = sr.primitives.icosphere(1)
    big = sr.render(mesh, camera, (512, 512), "depth")
    del big
    small = sr.render(mesh, camera, (64, 48), "depth")
    for image in (small.color, small.depth, small.bary):
        assert image.base is not None
        assert image.base.nbytes <= image.nbytes + LARGE_PAGE + ALIGN
