"""The visibility result of the pipeline, before shading (PyTorch3D's ``Fragments``), and
stage 5 for the visible pixels (:func:`interpolate_fragments`).

Reference twin of the interpolation: ``softraster/reference/interpolate.py``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .conventions import image_as_window_rows, pixel_centres, window_pixels_to_image
from .depth_buffer import KeyBuffer, Visible
from .interpolate import edge_planes, no_negative_zeros, original_barycentric_rows, perspective_planes, unclamped_where_clamped
from .triangle_setup import SetupTriangles


@dataclass(frozen=True)
class Fragments:
    """One entry per visible pixel: ``face[n]`` is the mesh face seen at window pixel
    ``pixel[n]``, with perspective-correct barycentrics ``bary[n]`` of that face's three
    vertices (also for clipped faces) and window depth ``depth[n]``.

    size: (W, H).
    pixel (N,) int64: window index ``j * W + i``, column i, row j counted from the *bottom*.
    face (N,) int64: index into mesh.faces.
    bary (N, 3) float64: sum 1, no negative zeros; ``attribute = sum_k bary[n, k] * attribute[faces[face[n], k]]``;
        stored component-major (``bary.T`` C-contiguous) by :func:`interpolate_fragments`.
    depth (N,) float32: window depth in [0, 1]: gl_FragCoord.z clamped to the depth range, the
        value the depth test compared.
    front_facing (N,) bool: gl_FrontFacing.
    depth_code (N,) uint32 or None: the stored codes of a unorm depth buffer (None for float32).
    fragcoord_z (N,) float32 or None: gl_FragCoord.z itself, where the clamp changed it (outside
        [0, 1] at a few extrapolated pixels: :func:`softraster.interpolate.fragcoord_depth`);
        None when it is ``depth`` everywhere. :attr:`frag_z` gives it either way.
    dense images come from :meth:`image` (row 0 = top, as every softraster output).
    """

    size: tuple[int, int]
    pixel: np.ndarray
    face: np.ndarray
    bary: np.ndarray
    depth: np.ndarray
    front_facing: np.ndarray
    depth_code: np.ndarray | None = None
    fragcoord_z: np.ndarray | None = None

    @property
    def count(self) -> int:
        return int(self.pixel.size)

    @property
    def frag_z(self) -> np.ndarray:
        """(N,) float32 gl_FragCoord.z, unclamped: what the report's depth programs read."""
        return self.depth if self.fragcoord_z is None else self.fragcoord_z

    def subset(self, selected) -> "Fragments":
        """The fragments ``selected`` (a slice, or (M,) indices or mask) of these, every field taken alike."""
        optional = lambda values: None if values is None else values[selected]  # noqa: E731
        return Fragments(self.size, self.pixel[selected], self.face[selected], self.bary[selected], self.depth[selected],
                         self.front_facing[selected], optional(self.depth_code), optional(self.fragcoord_z))

    def image(self, values: np.ndarray, fill, dtype=None, out: np.ndarray | None = None) -> np.ndarray:
        """Scatter per-fragment values (N, ...) into an (H, W, ...) image, ``fill`` elsewhere
        (or into ``out``, an image already filled, at this subset's pixels). Values broadcast
        to a pixel as in numpy's assignment (an (N, 1) gray fills every channel)."""
        width, height = self.size
        values = np.asarray(values)
        if out is None:
            out = filled_image(self.size, fill, dtype or values.dtype, values.shape[1:])
        if not out.flags.c_contiguous:  # no flat view of it: index rows and columns
            rows, columns = np.divmod(self.image_pixel, width)
            out[rows, columns] = values
            return out
        flat = out.reshape((height * width,) + out.shape[2:])  # a view
        whole = values.shape[1:] == out.shape[2:] and _whole_pixels(out.dtype, out.shape[2:])
        if whole:  # whole pixels as opaque items: one copy each (only for values of exactly a pixel's shape)
            flat, values = pixel_items(flat), pixel_items(_pixel_major(values, out.dtype))
        covered = self.__dict__.get("_covered")  # (H, W) window order, set by in_band: pixel = flatnonzero(covered)
        if covered is not None and values.ndim and values.shape[0] == self.count:
            # every pixel of the band, ascending: a boolean assignment into the rows in window order
            # (row 0 at the bottom), 1.5 to 3 times faster than scattering by index (issue 12)
            image_as_window_rows(flat.reshape((height, width) + flat.shape[1:]))[covered] = values
            return out
        cached = self.__dict__.get("image_pixel")
        if cached is None and self.count <= SHADING_BLOCK:  # a piece: its image index once, for every image it fills
            cached = self.__dict__["image_pixel"] = window_pixels_to_image(self.pixel, self.size)
        if values.ndim == 0 or values.shape[0] != self.count:  # a broadcast value: all pixels at once
            flat[self.image_pixel] = values
            return out
        for start in range(0, self.count, SHADING_BLOCK):  # block by block: no index array of the whole frame
            part = slice(start, start + SHADING_BLOCK)
            index = cached[part] if cached is not None else window_pixels_to_image(self.pixel[part], self.size)
            flat[index] = values[part]
        return out

    def in_band(self, row0: int, row1: int) -> "Fragments":
        """These fragments, all inside the window rows [row0, row1), as fragments of that band
        alone (size (W, row1 - row0), pixel indices from the band's bottom row): what they
        scatter into the band ``image[window_band_to_image(row0, row1, H)]`` of a whole (H, W, ...) image
        (:func:`softraster.conventions.window_band_to_image`)."""
        width, _ = self.size
        band = Fragments((width, row1 - row0), self.pixel - row0 * width, self.face, self.bary, self.depth,
                         self.front_facing, self.depth_code, self.fragcoord_z)
        known = self.__dict__.get("_band")  # (row0, row1, covered) of a piece decoded from those rows
        if known is not None and known[:2] == (row0, row1) and known[2].shape == (row1 - row0, width):
            band.__dict__["_covered"] = known[2]  # its pixels are exactly the True entries: image() assigns by mask
        return band

    @functools.cached_property
    def image_pixel(self) -> np.ndarray:
        """(N,) int64: the flat image index (row 0 at the top) of each fragment's pixel."""
        return window_pixels_to_image(self.pixel, self.size)

    def chunks(self, size: int | None = None):
        """The fragments in consecutive pieces of at most ``size`` (default :data:`SHADING_BLOCK`),
        each a Fragments, to bound the memory of shading."""
        size = size or SHADING_BLOCK
        for start in range(0, max(self.count, 1), size):
            part = slice(start, start + size)
            piece = self.subset(part)
            if "image_pixel" in self.__dict__:  # already computed for the whole: shared, else each piece its own
                piece.__dict__["image_pixel"] = self.image_pixel[part]
            yield piece


def _whole_pixels(dtype, pixel_shape: tuple) -> bool:
    """Whether pixels of ``pixel_shape`` (several numbers) and ``dtype`` (numeric) are copied as
    one opaque item each (:func:`pixel_items`)."""
    return len(pixel_shape) > 0 and int(np.prod(pixel_shape)) > 0 and np.dtype(dtype).kind in "biuf"


def _pixel_major(values: np.ndarray, dtype) -> np.ndarray:
    """``values`` (M, ...) as a C-contiguous array of ``dtype`` (numpy's casting, the same numbers).
    An (M, C) array stored otherwise (the component-major barycentrics, a shader's transposed
    (C, M) colours) is copied channel by channel, each a contiguous read: 1.6-1.8 times faster than
    one cast and a transposing copy (issue 12, fourth round)."""
    if values.flags.c_contiguous and values.dtype == dtype:
        return values
    if values.ndim != 2:
        return np.ascontiguousarray(values.astype(dtype, copy=False))
    result = np.empty(values.shape, dtype)
    for channel in range(values.shape[1]):  # a few channels, each a whole column
        result[:, channel] = values[:, channel]
    return result


def pixel_items(array: np.ndarray) -> np.ndarray:
    """A C-contiguous array (M, ...) viewed as (M,) opaque items, one per row, so that numpy
    scatters whole pixels (one copy of, e.g., 12 or 16 bytes) rather than number by number."""
    rows = np.ascontiguousarray(array).reshape(array.shape[0], int(np.prod(array.shape[1:])))
    return rows.view(np.dtype((np.void, rows.shape[1] * rows.itemsize))).reshape(array.shape[0])


def filled_image(size: tuple[int, int], fill, dtype, channels: tuple = ()) -> np.ndarray:
    """An (H, W, *channels) array of ``dtype`` with every pixel equal to ``fill`` (a scalar or
    an array of shape ``channels``)."""
    width, height = size
    numbers = _pixel_numbers(fill, dtype, channels)
    if not numbers.view(np.uint8).any():  # all bits zero: memory the system hands out zeroed, nothing to write
        return np.zeros((height, width) + tuple(channels), dtype)
    return fill_image(np.empty((height, width) + tuple(channels), dtype), fill)


def _pixel_numbers(fill, dtype, channels: tuple) -> np.ndarray:
    """The numbers of one pixel of ``fill`` (a scalar or an array of shape ``channels``), flat."""
    pixel = np.empty(tuple(channels), dtype)
    pixel[...] = fill
    return pixel.reshape(-1)


def fill_image(image: np.ndarray, fill) -> np.ndarray:
    """Set every pixel of ``image`` (H, W, *channels), C-contiguous, to ``fill`` (a scalar or an
    array of shape ``channels``), in place, and return it."""
    numbers = _pixel_numbers(fill, image.dtype, image.shape[2:])
    flat = image.reshape(-1)  # a view
    if flat.size == 0:
        return image
    bits = numbers.view(f"u{numbers.itemsize}")
    if (bits == bits[0]).all():
        flat.fill(numbers[0])  # every number the same bits (a gray, zeros): one fill
        return image
    flat[:numbers.size] = numbers  # one pixel, then doubling copies of what is filled (contiguous, no per-item copies)
    done = numbers.size
    while done < flat.size:
        step = min(done, flat.size - done)
        flat[done:done + step] = flat[:step]
        done += step
    return image


#: Visible pixels interpolated per block: 2^15 keeps each float64 temporary (256 KiB) and the
#: handful alive at once inside a core's L2 cache (2 MiB here); 2^20 streamed every one of
#: ~150 array operations through memory (issue 12: 1.5-1.7x on the whole frame, same output).
INTERPOLATION_BLOCK = 1 << 15
#: Visible pixels shaded per block (:meth:`Fragments.chunks`), cache-sized for the same reason.
SHADING_BLOCK = 1 << 15


def interpolation_table(triangles: SetupTriangles) -> np.ndarray:
    """(11, T) float64, once per frame: rows 3k, 3k + 1, 3k + 2 the perspective plane of corner k
    (c_k, dx_k, dy_k: :func:`~softraster.interpolate.perspective_planes` of
    :func:`~softraster.interpolate.edge_planes`), rows 9 and 10 the planes' origin x, y. The
    per-triangle numbers :func:`interpolate_block` gathers for each visible pixel, in one gather."""
    planes, origin = edge_planes(triangles.window[:, :, :2])
    table = np.empty((11, planes.shape[0]))
    perspective_planes(planes, triangles.inv_w, out=table[:9].reshape(3, 3, planes.shape[0]).transpose(2, 0, 1))  # (T, 3, 3) view
    table[9:] = origin.T
    return table


def interpolate_fragments(visible: Visible, triangles: SetupTriangles, size: tuple[int, int]) -> Fragments:
    """Stage 5 for the visible pixels: barycentrics of the winning triangle, mapped to its face.

    Block by block over the visible pixels; returns Fragments with N = visible.pixel.size.
    (:func:`fragment_blocks` gives the same fragments as consecutive pieces, never the whole
    frame's barycentrics at once.)
    """
    bary = np.empty((3, visible.pixel.size)).T  # component-major, as the interpolation makes it and the shaders read it
    table = interpolation_table(triangles)
    for start in range(0, visible.pixel.size, INTERPOLATION_BLOCK):
        interpolate_block(visible, triangles, size, slice(start, start + INTERPOLATION_BLOCK), bary[start:], table)
    return Fragments(
        size=size,
        pixel=visible.pixel,
        face=triangles.face[visible.triangle],
        bary=bary,
        depth=visible.depth,
        front_facing=triangles.front_facing[visible.triangle],
        depth_code=visible.code,
        fragcoord_z=unclamped_where_clamped(visible.depth, triangles.depth_plane, visible.triangle, visible.pixel, size[0]),
    )


def interpolate_block(visible: Visible, triangles: SetupTriangles, size: tuple[int, int], part: slice,
                      out: np.ndarray, table: np.ndarray | None = None) -> np.ndarray:
    """Stage 5 for the visible pixels ``part`` (a slice of them, M pixels): their (M, 3) float64
    barycentrics written into ``out[:M]`` (and returned), no negative zeros. ``out`` must be
    component-major (``out.T`` C-contiguous); ``table``: :func:`interpolation_table` of the
    triangles (made here when not given).

    The operations of :func:`~softraster.interpolate.plane_barycentrics` on the triangles'
    perspective planes, then ``original_barycentrics`` (:func:`~softraster.interpolate.original_barycentric_rows`)
    and ``no_negative_zeros`` (the readable forms, which the reference pipeline calls), number for
    number in the same order, done in place on one gather of the triangles' table."""
    width, _ = size
    if table is None:
        table = interpolation_table(triangles)
    winner, pixel = visible.triangle[part], visible.pixel[part]
    out = out[:winner.size]
    planes = np.take(table, winner, axis=1)  # (11, M): c0 dx0 dy0 c1 dx1 dy1 c2 dx2 dy2 ox oy
    dx, dy = pixel_centres(pixel, width)  # float64 centres
    dx -= planes[9]  # relative to the planes' origin: exact
    dy -= planes[10]
    rows = out.T  # (3, M) view: the result is built in place
    for k in range(3):  # q_k = (c_k + dx_k dx) + dy_k dy
        np.multiply(planes[3 * k + 1], dx, out=rows[k])
        rows[k] += planes[3 * k]
        planes[3 * k + 2] *= dy
        rows[k] += planes[3 * k + 2]
    total = np.add(rows[0], rows[1], out=dx)  # dx is scratch from here on
    total += rows[2]
    with np.errstate(divide="ignore", invalid="ignore"):  # a zero sum (a degenerate fragment): inf or NaN
        np.divide(1.0, total, out=total)  # one reciprocal per pixel
        rows *= total  # lambda_k = q_k / sum_j q_j
    if triangles.any_clipped:  # pieces of clipped faces: barycentrics of the face
        piece = np.flatnonzero(np.take(triangles.piece, winner))
        if piece.size:  # component-major, as the rows are: (3, n) and (3, 3, n) gathers, no transposing copies
            weight_rows = np.take(triangles.weight_rows, np.take(winner, piece), axis=2)
            face_rows = original_barycentric_rows(np.take(rows, piece, axis=1), weight_rows)
            for k in range(3):  # a row at a time: 1.5 times faster than one (3, n) fancy assignment
                rows[k, piece] = face_rows[k]
    no_negative_zeros(out)  # whether or not a face was clipped
    return out


@dataclass(frozen=True)
class PendingFragments:
    """A piece of :func:`fragment_blocks` not interpolated yet (``lazy=True``): the visible pixels
    ``start`` to ``start + count``; calling it interpolates them and returns their Fragments, so that
    the pieces of a frame can be made in any order, or by several threads at once. ``rows``: the
    band of window rows [row0, row1) whose visible pixels the piece holds, all of them (pieces
    decoded from a KeyBuffer), else None."""

    start: int
    count: int
    make: object  # () -> Fragments
    rows: tuple[int, int] | None = None  # (row0, row1): the piece is every visible pixel of these window rows

    def __call__(self) -> Fragments:
        return self.make()


def fragment_blocks(visible: Visible | KeyBuffer, triangles: SetupTriangles, size: tuple[int, int],
                    block: int | None = None, lazy: bool = False):
    """Stage 5 piece by piece: the Fragments of :func:`interpolate_fragments` as consecutive
    pieces of at most ``block`` (default :data:`SHADING_BLOCK`) visible pixels, each interpolated
    when it is reached (what :meth:`Fragments.chunks` yields, bit for bit, without the whole
    frame's (N, 3) float64 barycentrics). One empty piece when nothing is visible.
    visible: the :class:`~softraster.depth_buffer.Visible` winners, or the
    :class:`~softraster.depth_buffer.KeyBuffer` they are decoded from, then band by band as each
    piece is made (never the whole frame's winners; the same fragments in the same order): the
    pieces are bands of whole window rows (:meth:`KeyBuffer.ranges`, named in
    ``PendingFragments.rows``), so they may hold fewer than ``block``, or up to a row's W when
    ``block`` is smaller than that.
    lazy: yield :class:`PendingFragments` instead, each interpolated when called."""
    block = block or SHADING_BLOCK
    table = interpolation_table(triangles)
    front_facing = triangles.front_facing  # (T,), once per frame

    def piece(winners: Visible, part: slice) -> Fragments:
        winner = winners.triangle[part]
        bary = interpolate_block(winners, triangles, size, part, np.empty((3, winner.size)).T, table)
        depth, pixel = winners.depth[part], winners.pixel[part]
        return Fragments(size, pixel, triangles.face[winner], bary, depth, front_facing[winner],
                         None if winners.code is None else winners.code[part],
                         unclamped_where_clamped(depth, triangles.depth_plane, winner, pixel, size[0]))

    def decoded(row0: int, row1: int) -> Fragments:  # the rows [row0, row1) of a KeyBuffer
        winners, covered = visible.band(row0, row1)
        fragments = piece(winners, slice(None))
        fragments.__dict__["_band"] = (row0, row1, covered)  # what in_band(row0, row1) writes by mask
        return fragments

    if isinstance(visible, KeyBuffer):
        pieces = [(first, count, functools.partial(decoded, row0, row1), (row0, row1))
                  for row0, row1, first, count in visible.ranges(max(block, size[0]))]
    else:
        pieces = [(start, max(0, min(block, visible.pixel.size - start)),
                   functools.partial(piece, visible, slice(start, start + block)), None)
                  for start in range(0, max(visible.pixel.size, 1), block)]
    for start, count, make, rows in pieces:
        yield PendingFragments(start, count, make, rows) if lazy else make()
