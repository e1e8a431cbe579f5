"""Mesh files: what load_mesh reads (OBJ, OFF, PLY, STL: the arrays, written by hand here) and
the one MeshError, naming the file (and the line) and what was expected, of every bad file."""

from __future__ import annotations

import gzip
import os
import re
import struct
import warnings

import numpy as np
import pytest

import softraster as sr

SQUARE = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
TRIANGLE = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]


def write(tmp_path, name: str, content) -> str:
    path = tmp_path / name
    path.write_bytes(content if isinstance(content, bytes) else content.encode("utf-8"))
    return str(path)


def error_of(path, *fragments: str) -> str:
    """The message of the MeshError load_mesh raises for ``path``: it names the file, holds every
    fragment, is one line, and says nothing of trimesh's or numpy's insides."""
    with pytest.raises(sr.MeshError) as caught:
        sr.load_mesh(path)
    message = str(caught.value)
    assert message.startswith(str(path)), message
    for fragment in fragments:
        assert fragment in message, (fragment, message)
    assert "\n" not in message
    for inside in ("ValueError", "IndexError", "KeyError", "NotImplementedError", "unpack", "reshape"):
        assert inside not in message, message
    return message


def loaded(path, **expected):
    mesh = sr.load_mesh(path)
    for name, value in expected.items():
        np.testing.assert_array_equal(getattr(mesh, name), np.asarray(value, dtype=getattr(mesh, name).dtype),
                                      err_msg=name)
    return mesh


# --- OBJ: what is read ---------------------------------------------------------------------------

def test_obj_with_a_byte_order_mark_keeps_its_first_vertex(tmp_path):
    path = write(tmp_path, "bom.obj", b"\xef\xbb\xbfv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    loaded(path, positions=TRIANGLE, faces=[[0, 1, 2]])


@pytest.mark.parametrize("lines", [
    "v 0 0 0\nv 1 0 0\nv 0 1 0\n",
    "v 0 0 0 1\nv 1 0 0 1.0\nv 0 1 0 1\n",  # w = 1
    "v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 0 1 0 0 0 1\n",  # vertex colours
    "v 0 0 0 1 0 0 1\nv 1 0 0 0 1 0 0.5\nv 0 1 0 0 0 1 1\n",  # vertex colours with alpha
    "v 0 0 0 2\nv 1 0 0 0\nv 0 1 0 1\n",  # w != 1: it weighs only curves' control points, ignored
])
def test_obj_vertices_of_3_4_6_and_7_values(tmp_path, lines):
    loaded(write(tmp_path, "v.obj", lines + "f 1 2 3\n"), positions=TRIANGLE, faces=[[0, 1, 2]])


@pytest.mark.parametrize("record, fragment", [
    ("v 0 0 0 1 2 3 4 5", "8 values; expected 3 (x y z), 4 (x y z w), 6 (x y z r g b) or 7 (x y z r g b a)"),
    ("v 0 0", "2 values; expected 3 (x y z)"),
    ("v 0 0 0 1 2", "5 values"),
    ("v 1_0 0 0", "'1_0' is not a number"),
    ("v 0 zero 0", "'zero' is not a number"),
    ("vn 0 0", "2 values; expected 3 (x y z)"),
    ("vn 0 0 1 0", "4 values; expected 3 (x y z)"),
    ("vt", "0 values; expected 1 to 3 (u [v [w]])"),
    ("vt 0 0 0 0", "4 values; expected 1 to 3"),
])
def test_obj_records_of_the_wrong_size_name_the_line_and_the_counts(tmp_path, record, fragment):
    path = write(tmp_path, "bad.obj", f"v 0 0 0\nv 1 0 0\n{record}\nv 0 1 0\nf 1 2 3\n")
    error_of(path, f"bad.obj:3: malformed '{record.split()[0]}' record {record!r}: {fragment}")


@pytest.mark.parametrize("face, fragment", [
    ("f 1 2 4", "index 4 out of range for the positions (3 'v' records before this line)"),
    ("f 1 2 -4", "index -4 out of range for the positions"),
    ("f 1 2 0", "index 0 out of range for the positions (3 'v' records before this line); OBJ indices start at 1"),
    ("f 1/1 2/1 3/1", "index 1 out of range for the texture coordinates (0 'vt' records before this line)"),
    ("f 1//1 2//1 3//1", "index 1 out of range for the normals (0 'vn' records before this line)"),
    ("f 1/1/1 2/1/1 3/1/1", "index 1 out of range for the texture coordinates"),
])
def test_obj_bad_indices_say_which_kind_of_index(tmp_path, face, fragment):
    error_of(write(tmp_path, "index.obj", f"v 0 0 0\nv 1 0 0\nv 0 1 0\n{face}\n"), f"index.obj:4: {fragment}")


def test_obj_texture_and_normal_index_counts_are_their_own(tmp_path):
    path = write(tmp_path, "vt.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1/1/1 2/1/1 3/2/1\n")
    error_of(path, "vt.obj:6: index 2 out of range for the texture coordinates (1 'vt' record before this line)")


@pytest.mark.parametrize("corner", ["1/", "1//", "/1", "1/1/1/1", "1.5", "x"])
def test_obj_malformed_face_corners(tmp_path, corner):
    path = write(tmp_path, "corner.obj", f"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf {corner} 2 3\n")
    error_of(path, "corner.obj:6: malformed 'f' record", f"corner {corner!r}")


def test_obj_negative_indices_count_back_from_the_last_vertex_so_far(tmp_path):
    path = write(tmp_path, "neg.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf -4 -3 -2 -1\nv 5 5 5\nf -5 -1 -2\n")
    loaded(path, positions=SQUARE + [(5, 5, 5)], faces=[[0, 1, 2], [0, 2, 3], [0, 4, 3]])


@pytest.mark.parametrize("corner", ["{}", "{}/1", "{}/1/1", "{}//1"])
def test_obj_negative_indices_without_the_first_vertex_in_every_corner_form(tmp_path, corner):
    """f -3 -2 -1 of 4 vertices is vertices 1, 2, 3 (0-based): no index is -4 here, so a reader
    that takes -1 for 'the last' by another rule is caught (the test above names -4 and -5, whose
    fall-back path reads them right). Every corner form of the fast reader."""
    face = " ".join(corner.format(i) for i in (-3, -2, -1))
    path = write(tmp_path, "neg3.obj", f"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf {face}\n")
    mesh = sr.load_mesh(path)  # (unused vertices may be dropped: the corners are what is read)
    np.testing.assert_array_equal(mesh.positions[mesh.faces], [[SQUARE[1], SQUARE[2], SQUARE[3]]])


def test_obj_polygons_fan_in_file_order_with_every_corner_form(tmp_path):
    path = write(tmp_path, "forms.obj",
                 "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nvt 0 0\nvt 1 0\nvn 0 0 1\n"
                 "f 1/1 2/2 3/1 4/2\nf 2 5 3\nf 1/1/1 2/2/1 3/1/1\nf 1//1 3//1 4//1 5//1 2//1\n")
    with pytest.warns(sr.SoftrasterWarning, match="the file's normals are not used: 2 of 4 faces name none"):
        loaded(path, positions=SQUARE + [(2, 0, 0)],
               faces=[[0, 1, 2], [0, 2, 3], [1, 4, 2], [0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1]])


def test_obj_file_normals_are_kept_when_every_corner_names_one(tmp_path):
    path = write(tmp_path, "normals.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nvn 0 0 -1\nf 1//2 2//2 3//2\n")
    loaded(path, positions=TRIANGLE, faces=[[0, 1, 2]], normals=[(0, 0, -1)] * 3)


def test_obj_normals_named_by_only_some_faces_are_dropped_with_a_warning(tmp_path):
    path = write(tmp_path, "some.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 -1\nf 1//1 2//1 3//1\nf 1 2 3\n")
    with pytest.warns(sr.SoftrasterWarning, match=r"some.obj: the file's normals are not used: 1 of 2 faces name "
                                                    r"none \(first at line 6\)"):
        mesh = sr.load_mesh(path)
    np.testing.assert_array_equal(mesh.normals, [(0, 0, 1)] * 3)  # computed: counter-clockwise faces +z


def test_obj_nan_file_normals_are_kept_as_given(tmp_path):
    # the Mesh takes non-finite normals (the shaders use the ambient term for them); the reader keeps them
    mesh = sr.load_mesh(write(tmp_path, "nan.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn nan 0 1\nf 1//1 2//1 3//1\n"))
    assert np.isnan(mesh.normals[:, 0]).all() and (mesh.normals[:, 2] == 1).all()


def test_obj_statements_that_change_no_triangle_are_ignored(tmp_path):
    path = write(tmp_path, "misc.obj", "mtllib m.mtl\no thing\ng group\ns 1\nusemtl red\nv 0 0 0\nv 1 0 0\n"
                                       "v 0 1 0\nvt 0 0\nvp 0.5\ns off\nf 1/1 2/1 3/1\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        loaded(path, positions=TRIANGLE, faces=[[0, 1, 2]])


def test_obj_lines_and_points_are_ignored_with_a_warning(tmp_path):
    path = write(tmp_path, "lines.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2\nl 2 3\np 1\nf 1 2 3\n")
    with pytest.warns(sr.SoftrasterWarning, match=r"lines.obj: ignored 2 line records \('l', first at line 4\), "
                                                    r"1 point record \('p', first at line 6\)"):
        loaded(path, positions=TRIANGLE, faces=[[0, 1, 2]])


def test_obj_only_lines_has_no_faces(tmp_path):
    error_of(write(tmp_path, "only_lines.obj", "v 0 0 0\nv 1 0 0\nl 1 2\np 1\n"),
             "no faces ('f' records) found; softraster draws the polygons of 'f' records; its 'l', 'p' records are "
             "not drawn")


@pytest.mark.parametrize("content", [
    b"v 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nf 1 2 3\r\n",  # CRLF
    b"v 0 0 0\rv 1 0 0\rv 0 1 0\rf 1 2 3\r",  # CR
    b"v\t0\t0\t0\nv  1 0 0   \nv 0 1 0\t\nf 1\t2 3 \n",  # tabs, trailing whitespace
    b"v 0 0 0 # origin\nv 1 0 0#x\nv 0 1 0\n   # indented comment\nf 1 2 3 # a face\n",  # comments after values
    b"# caf\xe9 (Latin-1)\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3 # na\xefve\n",  # Latin-1 bytes in comments
    b"v 0 0 0\nv 1 0 \\\n 0\nv 0 1 0\nf 1 2 \\\n3\n",  # continuation lines
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3",  # no final newline
])
def test_obj_line_ends_whitespace_and_comments(tmp_path, content):
    loaded(write(tmp_path, "text.obj", content), positions=TRIANGLE, faces=[[0, 1, 2]])


def test_obj_latin1_byte_in_a_value_is_named(tmp_path):
    error_of(write(tmp_path, "latin.obj", b"v 0 0 0\nv 1 0 0\xe9\nv 0 1 0\nf 1 2 3\n"),
             "latin.obj:2: malformed 'v' record", "not UTF-8")


def test_obj_unknown_statement_is_ignored_with_one_warning(tmp_path):
    """A statement OBJ does not define (an exporter's own, or a misspelt 'V'): the triangles are
    read, and one warning names the statements, their count and first line."""
    path = write(tmp_path, "unknown.obj", "v 0 0 0\nv 1 0 0\nV 1 1 1\nv 0 1 0\nvc 1 0 0\nvc 0 1 0\nf 1 2 3\n")
    with pytest.warns(sr.SoftrasterWarning) as record:
        loaded(path, positions=TRIANGLE, faces=[[0, 1, 2]])
    messages = [str(w.message) for w in record]
    assert len(messages) == 1 and "'V' (1 line, first at line 3)" in messages[0], messages
    assert "'vc' (2 lines, first at line 5)" in messages[0], messages


def test_obj_garbage_record_is_refused_with_its_line(tmp_path):
    error_of(write(tmp_path, "garbage.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n@@ 1 1 1\nf 1 2 3\n"),
             "garbage.obj:4: unknown OBJ record '@@'; expected v, vt, vn, f")


@pytest.mark.parametrize("name, content, fragment", [
    ("empty.obj", b"", "is empty (0 bytes); expected an OBJ file"),
    ("comments.obj", b"# nothing\n\n# here\n", "no vertices ('v' records) found"),
    ("points.obj", b"v 0 0 0\n", "no faces ('f' records) found"),
    ("gzip.obj", gzip.compress(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"), "is gzip-compressed data, not a text OBJ "
                                                                         "file; decompress it first (gunzip)"),
    ("binary.obj", b"v 0 0 0\n\x00\x01\x02", "is not a text file (a NUL byte at offset 8)"),
    ("short_face.obj", b"v 0 0 0\nv 1 0 0\nf 1 2\n", ":3: a face needs at least 3 corners, got 2"),
])
def test_obj_bad_files(tmp_path, name, content, fragment):
    error_of(write(tmp_path, name, content), fragment)


# --- paths that are not mesh files -----------------------------------------------------------------

def test_a_device_is_not_a_regular_file():
    with pytest.raises(sr.MeshError, match=r"^/dev/null: is a character device, not a regular file; expected a "
                                           r"mesh file$"):
        sr.load_mesh("/dev/null")


def test_a_fifo_and_a_broken_link_are_named(tmp_path):
    fifo = tmp_path / "pipe.obj"
    os.mkfifo(fifo)
    error_of(fifo, "is a named pipe (FIFO), not a regular file")  # and does not block reading it
    link = tmp_path / "link.obj"
    link.symlink_to(tmp_path / "gone.obj")
    error_of(link, "is a broken symbolic link", "gone.obj")


def test_a_folder_is_still_a_folder(tmp_path):
    folder = tmp_path / "folder.obj"
    folder.mkdir()
    with pytest.raises(sr.MeshError, match="folder.obj: is a folder, not a mesh file"):
        sr.load_mesh(folder)


@pytest.mark.parametrize("name, fragment", [
    ("mesh", "has no extension, which names no mesh format; expected one of: "),
    ("mesh.foo", "has the extension '.foo', which names no mesh format; expected one of: "),
    ("mesh.obj.gz", "has the extension '.gz', which names no mesh format; a compressed file: decompress it first"),
])
def test_unknown_extensions_list_the_formats(tmp_path, name, fragment):
    message = error_of(write(tmp_path, name, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"), fragment)
    assert all(f".{e}" in message.split("expected one of: ")[1] for e in ("obj", "off", "ply", "stl", "glb"))


@pytest.mark.parametrize("name, content, fragment", [
    ("bad.glb", b"garbage", "cannot be read as a binary glTF 2.0 (.glb) file: the file is malformed or truncated"),
    ("empty.glb", b"", "is empty (0 bytes); expected a binary glTF 2.0 (.glb) file"),
    ("gzip.glb", gzip.compress(b"glTF"), "is gzip-compressed data"),
])
def test_formats_read_by_trimesh_fail_with_one_clear_error(tmp_path, name, content, fragment):
    error_of(write(tmp_path, name, content), fragment)


# --- OFF ---------------------------------------------------------------------------------------------

def test_off_polygons_comments_and_colours(tmp_path):
    path = write(tmp_path, "square.off", "OFF\n# a comment\n5 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n2 0 0 # last\n"
                                         "4 0 1 2 3\n3 1 4 2 255 0 0\n")
    loaded(path, positions=SQUARE + [(2, 0, 0)], faces=[[0, 1, 2], [0, 2, 3], [1, 4, 2]])


def test_off_counts_on_the_header_line_colour_and_normal_variants(tmp_path):
    loaded(write(tmp_path, "one.off", "OFF 3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"), positions=TRIANGLE,
           faces=[[0, 1, 2]])
    loaded(write(tmp_path, "c.off", "COFF\n3 1 0\n0 0 0 1 0 0 1\n1 0 0 0 1 0 1\n0 1 0 0 0 1 1\n3 0 1 2\n"),
           positions=TRIANGLE, faces=[[0, 1, 2]])
    loaded(write(tmp_path, "n.off", "NOFF\n3 1 0\n0 0 0 0 0 -1\n1 0 0 0 0 -1\n0 1 0 0 0 -1\n3 0 1 2\n"),
           positions=TRIANGLE, faces=[[0, 1, 2]], normals=[(0, 0, -1)] * 3)
    loaded(write(tmp_path, "bom.off", b"\xef\xbb\xbfOFF\r\n3 1\r\n0 0 0\r\n1 0 0\r\n0 1 0\r\n3 0 1 2\r\n"),
           positions=TRIANGLE, faces=[[0, 1, 2]])


@pytest.mark.parametrize("content, fragment", [
    ("", "is empty (0 bytes); expected an OFF file"),
    ("# only a comment\n", "has only comments and blank lines; expected an OFF file"),
    ("OFF\n", "ends after the header; expected the counts 'vertex_count face_count edge_count'"),
    ("OFF\n3 x 0\n", ":2: expected the counts 'vertex_count face_count edge_count'"),
    ("PLY\n3 1 0\n", ":1: expected the OFF header keyword"),
    ("OFF\n3 1 0\n0 0 0\n1 0 0\n", "ends after 2 of the 3 vertices its counts (line 2) declare"),
    ("OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "ends after the vertices and 1 of the 2 faces"),
    ("OFF\n3 1 0\n0 0 0\n1 0\n0 1 0\n3 0 1 2\n", ":4: vertex 2 of 3: 2 values; expected 3 or 6 or 7 values"),
    ("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 5\n", ":6: face 1 of 1: vertex index 5 out of range (the file has "
                                                  "3 vertices, indices 0..2)"),
    ("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n2 0 1\n", ":6: face 1 of 1: 2 corners; a face needs at least 3"),
    ("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1\n", ":6: face 1 of 1: 2 values after the corner count 3"),
    ("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 2\n", ":7: more lines than the counts (line 2) declare"),
    ("OFF\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n", ":2: declares 3 vertices and 0 faces"),
    ("4OFF\n3 1 0\n", ":1: '4OFF': vertices of 4 or n dimensions are not read"),
])
def test_off_bad_files(tmp_path, content, fragment):
    error_of(write(tmp_path, "bad.off", content), fragment)


# --- PLY ---------------------------------------------------------------------------------------------

PLY_POSITIONS = SQUARE + [(2, 0, 0)]
PLY_POLYGONS = [(0, 1, 2, 3), (1, 4, 2)]
PLY_FACES = [[0, 1, 2], [0, 2, 3], [1, 4, 2]]


def ply_header(encoding: str, vertices: int = 5, faces: int = 2, extra: str = "") -> str:
    return (f"ply\nformat {encoding} 1.0\ncomment hand-written\nelement vertex {vertices}\nproperty float x\n"
            f"property float y\nproperty float z\nproperty float nx\nproperty float ny\nproperty float nz\n"
            f"element face {faces}\nproperty list uchar int vertex_indices\n{extra}end_header\n")


def ply_ascii(vertices: int = 5, faces: int = 2, body: str | None = None) -> str:
    rows = [f"{x} {y} {z} 0 0 -1" for x, y, z in PLY_POSITIONS] + ["4 0 1 2 3", "3 1 4 2"]
    return ply_header("ascii", vertices, faces) + (body if body is not None else "\n".join(rows) + "\n")


def ply_binary(order: str, polygons=PLY_POLYGONS) -> bytes:
    encoding = {"<": "binary_little_endian", ">": "binary_big_endian"}[order]
    body = b"".join(struct.pack(order + "6f", x, y, z, 0, 0, -1) for x, y, z in PLY_POSITIONS)
    body += b"".join(struct.pack(f"{order}B{len(p)}i", len(p), *p) for p in polygons)
    return ply_header(encoding, faces=len(polygons)).encode() + body


def test_ply_ascii_polygons_fan_in_file_order_with_the_file_normals(tmp_path):
    loaded(write(tmp_path, "a.ply", ply_ascii()), positions=PLY_POSITIONS, faces=PLY_FACES,
           normals=[(0, 0, -1)] * 5)
    crlf_bom = b"\xef\xbb\xbf" + ply_ascii().replace("\n", "\r\n").encode()
    loaded(write(tmp_path, "crlf.ply", crlf_bom), positions=PLY_POSITIONS, faces=PLY_FACES)


def test_ply_ascii_float_properties_are_rounded_to_float32_as_a_binary_file_stores_them(tmp_path):
    body = "0.1 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0 1\n3 0 1 2\n"
    mesh = loaded(write(tmp_path, "f.ply", ply_ascii(3, 1, body)), faces=[[0, 1, 2]])
    assert mesh.positions[0, 0] == float(np.float32(0.1))


@pytest.mark.parametrize("order", ["<", ">"])
def test_ply_binary_both_byte_orders(tmp_path, order):
    loaded(write(tmp_path, "b.ply", ply_binary(order)), positions=PLY_POSITIONS, faces=PLY_FACES,
           normals=[(0, 0, -1)] * 5)
    triangles = [(0, 1, 2), (1, 4, 2)]  # every list of one length: read as one array
    loaded(write(tmp_path, "t.ply", ply_binary(order, triangles)), faces=triangles)


def _ply_float_indices(order: str, polygons, code: str) -> bytes:
    """ply_binary with the index lists stored as floats ("f" float32 or "d" float64)."""
    encoding = {"<": "binary_little_endian", ">": "binary_big_endian"}[order]
    body = b"".join(struct.pack(order + "6f", x, y, z, 0, 0, -1) for x, y, z in PLY_POSITIONS)
    body += b"".join(struct.pack(f"{order}B{len(p)}{code}", len(p), *p) for p in polygons)
    kind = {"f": "float", "d": "double"}[code]
    return ply_header(encoding, faces=len(polygons)).replace("list uchar int", f"list uchar {kind}").encode() + body


@pytest.mark.parametrize("code", ["f", "d"])
@pytest.mark.parametrize("polygons, fragment", [
    ([(0, 1, 2, 3), (1, 4, 2.7)], "face 2 of 2: vertex index 2.7 is not a whole number"),  # a list of rows
    ([(0, 1, 2), (1, 4, 2.5)], "face 2 of 2: vertex index 2.5 is not a whole number"),  # one array
    ([(0, 1, float("nan")), (1, 4, 2)], "face 1 of 2: vertex index nan is not a whole number"),
    ([(0, 1, 2), (float("-inf"), 4, 2)], "face 2 of 2: vertex index -inf is not a whole number"),
    ([(0, 1, 2), (1, 1e30, 2)], "face 2 of 2: vertex index 1e+30 out of range (the file has 5 vertices"),
])
def test_ply_binary_float_indices_must_be_whole_numbers(tmp_path, polygons, fragment, code):
    """A binary PLY whose vertex_indices are floats: 2.7 was cast to 2 silently (the ASCII reader
    refuses '2.7'), NaN and 1e30 were shown as -9223372036854775808. Whole floats are read."""
    with pytest.raises(sr.MeshError, match=re.escape(fragment)):
        sr.load_mesh(write(tmp_path, "f.ply", _ply_float_indices("<", polygons, code)))
    loaded(write(tmp_path, "whole.ply", _ply_float_indices(">", PLY_POLYGONS, code)), faces=PLY_FACES)


def test_ply_other_elements_and_properties_are_skipped(tmp_path):
    header = ("ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty double x\nproperty uchar red\n"
              "property double y\nproperty double z\nelement face 1\nproperty uchar flags\n"
              "property list uchar uint vertex_index\nelement edge 2\nproperty list ushort int ends\nend_header\n")
    body = b"".join(struct.pack("<dBdd", x, 7, y, z) for x, y, z in TRIANGLE)
    body += struct.pack("<BB3I", 1, 3, 0, 1, 2) + struct.pack("<H2i", 2, 0, 1) + struct.pack("<H3i", 3, 0, 1, 2)
    loaded(write(tmp_path, "skip.ply", header.encode() + body), positions=TRIANGLE, faces=[[0, 1, 2]])


@pytest.mark.parametrize("vertices, faces, body, fragment", [
    (5, 3, None, "the data ends in face 3 of the 3 that the header declares (line 11: 'element face 3')"),
    (5, 1, None, "a.ply:20: data after the elements the header declares ('element vertex 5', 'element face 1')"),
    (6, 2, None, "a.ply:19: vertex 6 of 6: 5 values; expected 6 (x y z nx ny nz)"),
    (4, 2, None, "a.ply:18: face 1 of 2: 6 values; expected 3 (vertex_indices[], each list its length then"),
    (5, 2, "", "the data ends in vertex 1 of the 5 that the header declares (line 4: 'element vertex 5')"),
    (1, 1, "0 0 zero 0 0 1\n3 0 0 0\n", "a.ply:14: vertex 1: property 'z' is 'zero', not a number"),
    (3, 1, "0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0 1\n3 0 1 3\n", "a.ply:17: face 1 of 1: vertex index 3 out of "
                                                              "range (the file has 3 vertices, indices 0..2)"),
    (3, 1, "0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0 1\n2 0 1\n", "a.ply:17: face 1 of 1: 2 corners; a face needs at "
                                                            "least 3"),
    (3, 1, "0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0 1\nx 0 1 2\n", "a.ply:17: face 1 of 1: expected the length of "
                                                              "list 'vertex_indices'"),
])
def test_ply_ascii_counts_that_do_not_match_the_data(tmp_path, vertices, faces, body, fragment):
    error_of(write(tmp_path, "a.ply", ply_ascii(vertices, faces, body)), fragment)


def test_ply_binary_truncated_or_longer_than_declared(tmp_path):
    data = ply_binary("<")
    error_of(write(tmp_path, "short.ply", data[:-3]), "the binary data ends in face 2 of the 2 that the header "
                                                     "declares (line 11: 'element face 2')")
    error_of(write(tmp_path, "long.ply", data + b"\0" * 7), "7 bytes after the elements the header declares")
    error_of(write(tmp_path, "five.ply", data.replace(b"element vertex 5", b"element vertex 9")),
             "the binary data ends in")


@pytest.mark.parametrize("content, fragment", [
    (b"", "is empty (0 bytes); expected a PLY file"),
    (b"ply\n", "the PLY header has no 'end_header' line"),
    (b"not a ply\n", "is not a PLY file: expected 'ply' on its first line"),
    (gzip.compress(b"ply\n"), "is gzip-compressed data, not a PLY file"),
    (b"ply\nformat text 1.0\nend_header\n", "t.ply:2: unexpected PLY header line 'format text 1.0'"),
    (b"ply\nelement vertex 3\nproperty float x\nend_header\n", "the PLY header has no 'format' line"),
    (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
     b"0 0 0\n", "declares no 'face' element"),
    (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nelement face 0\n"
     b"property list uchar int vertex_indices\nend_header\n", "has no x, y and z properties"),
])
def test_ply_bad_headers(tmp_path, content, fragment):
    error_of(write(tmp_path, "t.ply", content), fragment)


# --- STL ---------------------------------------------------------------------------------------------

def stl_binary(triangles, header: bytes = b"binary STL written by a test") -> bytes:
    return header.ljust(80, b" ") + struct.pack("<I", len(triangles)) + b"".join(
        struct.pack("<12fH", 0, 0, 1, *np.ravel(t), 0) for t in triangles)


STL_ASCII = """solid hand
  facet normal 0 0 1
    outer loop
      vertex 0 0 0
      vertex 1 0 0
      vertex 0 1 0
    endloop
  endfacet
  FACET NORMAL 0 0 1
    OUTER LOOP
      VERTEX 1 0 0
      VERTEX 1 1 0
      VERTEX 0 1 0
    ENDLOOP
  ENDFACET
endsolid hand
"""


def test_stl_binary_and_ascii(tmp_path):
    second = [(1, 0, 0), (1, 1, 0), (0, 1, 0)]
    corners = TRIANGLE + second
    faces = [[0, 1, 2], [3, 4, 5]]
    loaded(write(tmp_path, "b.stl", stl_binary([TRIANGLE, second])), positions=corners, faces=faces)
    # a binary STL whose header starts with 'solid' (as some exporters write) is still binary
    loaded(write(tmp_path, "s.stl", stl_binary([TRIANGLE, second], b"solid x")), positions=corners, faces=faces)
    loaded(write(tmp_path, "a.stl", STL_ASCII), positions=corners, faces=faces)
    loaded(write(tmp_path, "crlf.stl", STL_ASCII.replace("\n", "\r\n")), positions=corners, faces=faces)
    loaded(write(tmp_path, "bom.stl", b"\xef\xbb\xbf" + STL_ASCII.encode()), positions=corners, faces=faces)


@pytest.mark.parametrize("content, fragment", [
    (STL_ASCII[:STL_ASCII.index("  FACET")], "ends (line 8) before the solid is complete; expected 'facet normal "
                                             "nx ny nz' or 'endsolid'"),
    (STL_ASCII[:STL_ASCII.index("    endloop")], "ends (line 6) before the solid is complete; expected 'vertex x y "
                                                "z' or 'endloop'"),
    (STL_ASCII.replace("vertex 1 0 0\n", "vertex 1 0\n", 1), "a.stl:5: 'vertex' with 2 values; expected 3 (x y z)"),
    (STL_ASCII.replace("vertex 1 0 0\n", "vertex 1 x 0\n", 1), "a.stl:5: 'x' is not a number"),
    (STL_ASCII.replace("      vertex 0 1 0\n", "", 1), "a.stl:6: a facet of 2 vertices; expected 3"),
    (STL_ASCII.replace("outer loop", "outer", 1), "a.stl:3: expected 'outer loop', got 'outer'"),
    ("solid empty\nendsolid empty\n", "contains no triangle faces (an ASCII STL without a 'facet')"),
])
def test_stl_ascii_bad_files(tmp_path, content, fragment):
    error_of(write(tmp_path, "a.stl", content), fragment)


@pytest.mark.parametrize("cut, fragment", [
    (lambda data: data[:84], "where the file holds 0 whole triangles (truncated, or not an STL)"),  # after the header
    (lambda data: data + bytes(60), "holds 3 whole triangles and 10 bytes (bytes after the last triangle, or not an"),
    (lambda data: data[:-1], "declares 2 triangles (184 bytes) where the file holds 1 whole triangle and 49 bytes"),
    (lambda data: data[:80] + struct.pack("<I", 0), "contains no triangle faces (its binary STL header declares 0 "
                                                    "triangles)"),
    (lambda data: data[:50], "is 50 bytes, too short for a binary STL"),
    (lambda data: b"", "is empty (0 bytes); expected an STL file"),
    (lambda data: gzip.compress(data), "is gzip-compressed data, not an STL file"),
])
def test_stl_binary_bad_files(tmp_path, cut, fragment):
    error_of(write(tmp_path, "b.stl", cut(stl_binary([TRIANGLE, TRIANGLE]))), fragment)


def test_stl_shorter_than_a_header_is_never_read_as_binary(tmp_path):
    """Every length below the 84-byte header, text and binary bytes alike, is refused by name: a
    file shorter than the header has no triangle count (a 34-byte file once passed for a binary
    STL of -1 triangles, 84 + 50 * -1 bytes, and numpy's frombuffer raised)."""
    rng = np.random.default_rng(5)
    for size in range(1, 84):
        for data in (b"x" * size, rng.integers(0, 256, size, dtype=np.uint8).tobytes()):
            path = write(tmp_path, "short.stl", data)
            with pytest.raises(sr.MeshError, match=f"is {size} byte"):
                sr.load_mesh(path)


def test_trimesh_exports_read_the_same_as_trimesh_read_them(tmp_path):
    import trimesh

    sphere = trimesh.creation.icosphere(1)
    for name, options in (("s.stl", {}), ("sa.stl", {"file_type": "stl_ascii"}), ("s.ply", {}),
                          ("sa.ply", {"encoding": "ascii"}), ("s.off", {}), ("s.obj", {})):
        sphere.export(tmp_path / name, **options)
        reference = trimesh.load(tmp_path / name, process=False, force="mesh")
        mesh = sr.load_mesh(tmp_path / name)
        np.testing.assert_allclose(mesh.positions, reference.vertices, atol=1e-6, err_msg=name)
        np.testing.assert_array_equal(mesh.faces, reference.faces, err_msg=name)


def test_ply_ascii_lists_before_the_coordinates_and_integer_coordinates(tmp_path):
    header = ("ply\nformat ascii 1.0\nelement vertex 3\nproperty list uchar float weights\nproperty int x\n"
              "property int y\nproperty int z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n")
    rows = "2 0.5 0.5 0 0 0\n0 1 0 0\n1 9 0 1 0\n3 0 1 2\n"
    loaded(write(tmp_path, "lists.ply", header + rows), positions=TRIANGLE, faces=[[0, 1, 2]])
    error_of(write(tmp_path, "half.ply", header + rows.replace("0 1 0 0", "0 1.5 0 0")),
             "half.ply:12: vertex 2: property 'x' is '1.5'; expected a whole number that fits its declared type")


def test_ply_an_element_declared_twice(tmp_path):
    error_of(write(tmp_path, "twice.ply", ply_header("ascii", extra="element vertex 2\n")),
             "twice.ply:13: a second element 'vertex' (the first at line 4); expected each element once")


@pytest.mark.parametrize("facet", ["facet normal -1.#IND00e+000 -1.#IND00e+000 -1.#IND00e+000", "facet",
                                   "facet normal 0 0 1"])
def test_ascii_stl_facet_normals_are_not_read(tmp_path, facet):
    """The facet normal is not used (vertex normals come from the faces): MSVC's NaN text, or no
    normal at all, reads as well as a plain one."""
    text = f"solid t\n{facet}\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n"
    loaded(write(tmp_path, "t.stl", text), positions=TRIANGLE, faces=[[0, 1, 2]])


# --- round five of planted bugs: the survivors' tests ---------------------------------------------


@pytest.mark.parametrize("face", ["-3 -2/-1 -1/-1/-1", "-3 -2 -1\u00a0", "-3/-1 -2 -1//-1"])
def test_obj_negative_indices_in_faces_the_fast_reader_leaves_to_the_careful_one(tmp_path, face):
    """Faces that mix corner forms (v, v/vt, v/vt/vn in one record) or whose line is not plain ASCII
    (a no-break space) are read corner by corner (mesh._obj_face), and there too f -3 -2 -1 of 4
    vertices is vertices 1, 2, 3 (0-based: -1 is the last vertex so far), by hand."""
    path = write(tmp_path, "mixed.obj", f"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf {face}\n")
    mesh = sr.load_mesh(path)
    np.testing.assert_array_equal(mesh.positions[mesh.faces], [[SQUARE[1], SQUARE[2], SQUARE[3]]])


# --- archives ----------------------------------------------------------------------------------------

TRIANGLE_OBJ = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"


def _zip(path, members: dict):
    import zipfile

    with zipfile.ZipFile(path, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    return str(path)


def _tar(path, members: dict, mode: str):
    import io
    import tarfile

    with tarfile.open(path, mode) as archive:
        for name, data in members.items():
            info = tarfile.TarInfo(name)
            info.size = len(data)
            archive.addfile(info, io.BytesIO(data))
    return str(path)


@pytest.mark.parametrize("make", [
    lambda d: _zip(d / "m.zip", {"m.obj": TRIANGLE_OBJ}),
    lambda d: _zip(d / "m.zip", {"sub/m.obj": TRIANGLE_OBJ, "README.txt": b"not a mesh"}),
    lambda d: _tar(d / "m.tar.gz", {"m.obj": TRIANGLE_OBJ}, "w:gz"),
    lambda d: _tar(d / "m.tar.bz2", {"m.obj": TRIANGLE_OBJ}, "w:bz2"),
    lambda d: write(d, "m.obj.bz2", __import__("bz2").compress(TRIANGLE_OBJ)),
], ids=["zip", "zip-folder", "tar.gz", "tar.bz2", "obj.bz2"])
def test_the_one_mesh_of_an_archive_is_read_by_softrasters_own_reader(tmp_path, make):
    path = make(tmp_path)
    mesh = sr.load_mesh(path)
    assert mesh.faces.tolist() == [[0, 1, 2]] and mesh.name == os.path.basename(path)


def _damaged_zip(path):
    """A zip whose one member's deflate stream is damaged (zlib.error, once a traceback)."""
    import zipfile

    rng = np.random.default_rng(0)
    body = "".join(f"v {x:.9f} {y:.9f} {z:.9f}\n" for x, y, z in rng.random((200, 3))).encode()
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("m.obj", body + b"f 1 2 3\n")  # a few kB of deflate stream
    data = bytearray(pathlib_bytes(path))
    start = data.find(b"m.obj") + len("m.obj")  # the local header's name; the deflate stream follows it
    for k in range(start + 4, start + 40):
        data[k] ^= 0x5A
    with open(path, "wb") as stream:
        stream.write(bytes(data))
    return str(path)


def pathlib_bytes(path) -> bytes:
    with open(path, "rb") as stream:
        return stream.read()


def test_macos_resource_forks_in_an_archive_are_not_meshes(tmp_path):
    """Finder's Compress adds __MACOSX/._m.obj beside m.obj: it was counted as a second mesh."""
    path = _zip(tmp_path / "mac.zip", {"m.obj": TRIANGLE_OBJ, "__MACOSX/._m.obj": b"\x00\x05\x16\x07 resource fork",
                                       "sub/._x.obj": b"\x00"})
    assert sr.load_mesh(path).faces.tolist() == [[0, 1, 2]]


@pytest.mark.parametrize("make, fragment", [
    # trimesh read these: index 0 became a degenerate face, a bad index "no triangle faces"
    (lambda d: _zip(d / "z.zip", {"m.obj": b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n"}),
     "z.zip/m.obj:4: index 0 out of range for the positions (3 'v' records before this line); OBJ indices start at 1"),
    (lambda d: _zip(d / "z.zip", {"m.obj": TRIANGLE_OBJ + b"f 1 2 9\n"}), "z.zip/m.obj:5: index 9 out of range"),
    (lambda d: _tar(d / "t.tar.gz", {"m.obj": b""}, "w:gz"), "t.tar.gz/m.obj: is empty (0 bytes); expected an OBJ file"),
    (lambda d: _zip(d / "two.zip", {"a.obj": TRIANGLE_OBJ, "b.ply": b"ply"}),
     "two.zip: holds 2 mesh files (a.obj, b.ply); expected an archive of one mesh"),
    (lambda d: write(d, "suz.bz2", __import__("bz2").compress(TRIANGLE_OBJ)),
     "suz.bz2: a bzip2-compressed file whose name ('suz' inside) names no mesh format; expected NAME.obj.bz2"),
    (lambda d: write(d, "bad.obj.bz2", b"BZh9garbage"), "bad.obj.bz2: cannot be read as a bzip2-compressed mesh file"),
    (lambda d: write(d, "fake.zip", b"not a zip archive at all"), "fake.zip: cannot be read as a zip archive of mesh files"),
    (lambda d: _damaged_zip(d / "damaged.zip"), "damaged.zip: cannot be read as a zip archive of mesh files ("),
    (lambda d: write(d, "damaged.tar.gz", __import__("gzip").compress(b"x" * 600)[:40]),
     "damaged.tar.gz: cannot be read as a gzip-compressed tar archive of mesh files"),
    # trimesh said only "contains no triangle faces" of these
    (lambda d: _zip(d / "docs.zip", {"readme.txt": b"hello", "__MACOSX/._readme.txt": b"\x00"}),
     "docs.zip: holds no mesh file (1 file: readme.txt); expected an archive of one mesh (.obj, .ply, .stl, .off"),
    (lambda d: _zip(d / "empty.zip", {}), "empty.zip: holds no files; expected an archive of one mesh"),
    (lambda d: _tar(d / "notes.tar.bz2", {"a.txt": b"a", "b.md": b"b"}, "w:bz2"),
     "notes.tar.bz2: holds no mesh file (2 files: a.txt, b.md); expected an archive of one mesh"),
], ids=["obj-index-0", "obj-bad-index", "empty-member", "two-meshes", "bz2-no-inner-format", "bad-bz2", "not-zip",
        "damaged-deflate", "damaged-tar.gz", "no-mesh-member", "empty-zip", "no-mesh-tar"])
def test_archives_are_checked_as_their_mesh_is(tmp_path, make, fragment):
    with pytest.raises(sr.MeshError, match=re.escape(fragment)):
        sr.load_mesh(make(tmp_path))


def test_an_archive_of_a_format_only_trimesh_knows_is_left_to_trimesh(tmp_path):
    """The check for an archive without a mesh does not refuse a member of trimesh's other formats
    (COLLADA here): trimesh reads it, or says why not."""
    path = _zip(tmp_path / "scene.zip", {"m.dae": b"<COLLADA>not really</COLLADA>", "readme.txt": b"hi"})
    with pytest.raises(sr.MeshError) as caught:
        sr.load_mesh(path)
    assert "holds no mesh file" not in str(caught.value) and str(caught.value).startswith(path + ": ")
