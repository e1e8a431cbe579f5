"""Memory for a frame's big arrays (issue 12): the framebuffer's images and the depth test's
buffer of keys, which every frame needs anew.

Made with plain ``np.empty``, the images of a 1024 x 1024 frame (16, 12, 8 and 4 MB) sit below
glibc's mmap threshold once it has risen (it follows the largest block freed, up to 32 MiB):
the allocator serves them from its heap and trims the heap when they are freed, so every frame
faulted them in again, 4 KiB at a time, each page zeroed by the kernel first (on this
project's 2-core VM 4,800 to 6,200 faults a Spot frame, 15 to 25 % of it). So
:func:`frame_arrays` gives each array a block of its own that

* starts on a 2 MiB boundary from 4 MiB (numpy advises the kernel to back blocks of 4 MiB or
  more with 2 MiB pages, ``madvise(MADV_HUGEPAGE)``, where it has transparent huge pages), and
* is recycled: up to :data:`RECYCLE_BYTES` of blocks are tracked, and a tracked block that
  nothing uses any more (no array, view or buffer made from it is alive: its reference count is
  the pool's own) is handed to the next array of that size instead of new memory. A kept image
  keeps its own block (only its own); a dropped framebuffer lends its blocks to the next render
  (the benchmarks' loops, the viewer, golden checks). At most RECYCLE_BYTES stay allocated
  after every framebuffer is dropped. (CPython only: the check is ``sys.getrefcount``;
  elsewhere every block is new.)

The arrays are views of their blocks, so they do not own their data (``ndarray.resize`` refuses
them; everything else an array does, they do). The numbers in them are the same either way:
every frame writes every pixel of its images and clears its buffer of keys, so nothing of an
earlier frame can show.
"""

from __future__ import annotations

import os
import sys
import sysconfig
import threading

import numpy as np

from .errors import ParameterError

#: Bytes of a large page (x86-64 and arm64 Linux's transparent huge pages).
LARGE_PAGE = 1 << 21
#: Blocks of at least this many bytes are laid out on large pages (numpy advises huge pages from 4 MiB).
LARGE_FROM = 1 << 22
#: Each array of a block starts on a multiple of this many bytes (a cache line).
ALIGN = 64
#: Most bytes of blocks tracked for recycling (in use or not); 0 turns recycling off. 128 MiB: the
#: images of two 1024 x 1024 frames (48 MiB each with their alignment: the one kept while the next
#: renders) and a key buffer (10 MiB).
RECYCLE_BYTES = 1 << 27

#: Whether reference counts tell when a block is unused (CPython with the GIL).
COUNTED = sys.implementation.name == "cpython" and not sysconfig.get_config_var("Py_GIL_DISABLED")

_lock = threading.Lock()
_tracked: list[np.ndarray] = []  # blocks that may be recycled, oldest first


def _new_lock_in_child() -> None:
    """After fork(): a lock of the child's own (another thread of the parent may have held it)."""
    global _lock
    _lock = threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_new_lock_in_child)


def _references(blocks: list, index: int) -> int:
    """The reference count of ``blocks[index]`` as seen from here (the list's and the call's)."""
    return sys.getrefcount(blocks[index])


#: What :func:`_references` reports for a block that only its list holds.
_UNUSED = _references([np.empty(0, np.uint8)], 0)


#: The block :func:`warm_allocator` allocates and frees: 16 MiB, half glibc's largest dynamic mmap
#: threshold (a block of 32 MiB less a page measured too large here: its mapping passes the limit).
WARM_BYTES = 1 << 24
_warm = []  # [True] once warm_allocator has run


def warm_allocator() -> None:
    """Allocate and free one untouched block of :data:`WARM_BYTES`, once per process.

    glibc's malloc raises its mmap threshold to the size of a mapped block when that block is
    freed (up to 32 MiB; its heap-trim threshold to twice that): a program that has freed a big
    array serves smaller blocks from its heap, reused without page faults (measured: ten 768 KiB
    arrays made and filled, 1,900 faults before, none after). A render that
    recycles its big blocks (:func:`frame_arrays`) frees none, so the threshold would stay at
    its start (128 KiB) and every temporary of 128 KiB or more (a shading piece's float64 rows:
    256 KiB) would be a fresh mapping, faulted in anew every time (about 20,000 faults a Spot
    Phong frame, 1.2 times its time). This puts the allocator in the state of any program that
    freed a 16 MiB array; no page of the block is touched. (Other allocators: a block allocated
    and freed.)"""
    if not _warm:
        _warm.append(True)
        np.empty(WARM_BYTES, np.uint8)  # dropped at once: freed


def _block(nbytes: int) -> np.ndarray:
    """An uninitialised uint8 block of ``nbytes``: a tracked one nothing uses any more, else new
    (tracked when it fits in :data:`RECYCLE_BYTES`, after dropping unused tracked ones of other
    sizes, oldest first, to make room)."""
    if not COUNTED or nbytes > RECYCLE_BYTES:
        return np.empty(nbytes, np.uint8)
    warm_allocator()
    with _lock:
        unused = [k for k in range(len(_tracked)) if _references(_tracked, k) == _UNUSED]
        for k in unused:
            if _tracked[k].size == nbytes:  # the same frame size again: its old block
                block = _tracked.pop(k)
                _tracked.append(block)  # now the newest
                return block
        held = _make_room(unused, nbytes)
        block = np.empty(nbytes, np.uint8)
        if held + nbytes <= RECYCLE_BYTES:
            _tracked.append(block)
        return block


def _make_room(unused: list, nbytes: int) -> int:
    """Drop unused tracked blocks, oldest first, until ``nbytes`` more fit in :data:`RECYCLE_BYTES`
    (under the lock; ``unused``: their indices, ascending). Returns the bytes still tracked."""
    held = sum(block.size for block in _tracked)
    gone = []
    for k in unused:
        if held + nbytes <= RECYCLE_BYTES:
            break
        held -= _tracked[k].size
        gone.append(k)
    for k in reversed(gone):
        del _tracked[k]
    return held


def recycled_bytes() -> int:
    """Bytes of the blocks tracked for recycling now (in use or not)."""
    with _lock:
        return sum(block.size for block in _tracked)


def frame_arrays(kinds) -> list[np.ndarray]:
    """Uninitialised C-contiguous arrays, one per ``(shape, dtype)`` of ``kinds``, each the view of
    a block of its own (the module docstring: recycled where it can be, its old bytes there until
    written) that starts on :data:`ALIGN` bytes, or on a :data:`LARGE_PAGE` boundary from
    :data:`LARGE_FROM` bytes. A shape with a negative or non-integer size is a ParameterError."""
    arrays = []
    for shape, dtype in kinds:
        if not all(isinstance(n, (int, np.integer)) and not isinstance(n, bool) and n >= 0 for n in shape):
            raise ParameterError("shape", "sizes that are integers of at least 0", tuple(shape))
        shape, dtype = tuple(int(n) for n in shape), np.dtype(dtype)
        size = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
        align = LARGE_PAGE if size >= LARGE_FROM else ALIGN
        block = _block(size + align)
        start = -block.ctypes.data % align
        arrays.append(block[start:start + size].view(dtype).reshape(shape))
    return arrays
