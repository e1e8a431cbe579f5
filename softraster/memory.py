"""Fresh memory for a frame's big arrays (issue 12): the framebuffer's images, new every frame.

Made one by one with ``np.empty``, the images of a 1024 x 1024 frame (16, 12, 8 and 4 MB) are
below glibc's mmap threshold once it has risen (it follows the largest block freed, up to
32 MiB): the allocator serves them from its heap and trims the heap when they are freed, so
every frame faults them in again, 4 KiB at a time (on this project's 2-core VM about 6,000
faults a Spot frame, 10 to 15 % of it). :func:`frame_arrays` asks for one block instead: above
32 MiB the allocator maps it fresh, numpy advises the kernel to back blocks of 4 MiB or more
with 2 MiB pages (``madvise(MADV_HUGEPAGE)``, where the kernel has transparent huge pages), and
the arrays start on a 2 MiB boundary, so a frame faults in a few large pages.

The numbers in the arrays are what they would be anyway: only where they live changes.
"""

from __future__ import annotations

import numpy as np

#: Bytes of a large page (x86-64 and arm64 Linux's transparent huge pages).
LARGE_PAGE = 1 << 21
#: Blocks of at least this many bytes are laid out on large pages (numpy advises huge pages from 4 MiB).
LARGE_FROM = 1 << 22
#: Each array of a block starts on a multiple of this many bytes (a cache line).
ALIGN = 64


def frame_arrays(kinds) -> list[np.ndarray]:
    """Uninitialised C-contiguous arrays, one per ``(shape, dtype)`` of ``kinds``, as views of
    one block of memory (a view keeps the whole block alive), each starting on :data:`ALIGN`
    bytes; a block of :data:`LARGE_FROM` bytes or more starts on a :data:`LARGE_PAGE` boundary
    (the module docstring)."""
    kinds = [(tuple(int(n) for n in shape), np.dtype(dtype)) for shape, dtype in kinds]
    sizes = [int(np.prod(shape, dtype=np.int64)) * dtype.itemsize for shape, dtype in kinds]
    offsets = [0]
    for size in sizes:
        offsets.append(offsets[-1] + -(-size // ALIGN) * ALIGN)
    total = offsets[-1]
    large = total >= LARGE_FROM
    block = np.empty(total + (LARGE_PAGE if large else ALIGN), np.uint8)
    start = -block.ctypes.data % (LARGE_PAGE if large else ALIGN)
    return [block[start + offset:start + offset + size].view(dtype).reshape(shape)
            for (shape, dtype), offset, size in zip(kinds, offsets, sizes)]
