#!/usr/bin/env python3
"""Writes the small mesh fixtures in tests/data/ and the bad-file corpus in
tests/data/bad/. The files are committed; this script documents how each was
made and regenerates them byte for byte (run it from anywhere).

Good fixtures share one shape where they can: a unit square pyramid (5
vertices, a quad base and 4 sides = 6 triangles after fan triangulation), so
the tests can compare every variant against one expected mesh.
"""
import base64
import bz2
import gzip
import json
import os
import random
import struct

HERE = os.path.dirname(os.path.abspath(__file__))
BAD = os.path.join(HERE, "bad")

# The pyramid: base quad 0-1-2-3 (wound downwards), apex 4.
PV = [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (1.0, 1.0, 0.0), (0.0, 1.0, 0.0), (0.5, 0.5, 1.0)]
PF = [(0, 3, 2, 1), (0, 1, 4), (1, 2, 4), (2, 3, 4), (3, 0, 4)]
PC = [(255, 0, 0, 255), (0, 255, 0, 255), (0, 0, 255, 128), (255, 255, 0, 255), (10, 20, 30, 40)]


def write(path, data):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    mode = "wb" if isinstance(data, (bytes, bytearray)) else "w"
    with open(path, mode, newline="" if mode == "w" else None) as f:
        f.write(data)


def good(name, data):
    write(os.path.join(HERE, name), data)


def bad(name, data):
    write(os.path.join(BAD, name), data)


# ---------------------------------------------------------------- PLY

def ply_header(fmt, elements, comments=()):
    h = ["ply", "format %s 1.0" % fmt]
    h += ["comment " + c for c in comments]
    h.append("obj_info fixture")
    for name, count, props in elements:
        h.append("element %s %d" % (name, count))
        h += ["property " + p for p in props]
    h.append("end_header")
    return ("\n".join(h) + "\n").encode()


def pyramid_ply_binary(endian):
    """Odd types everywhere: x float, y double, z float64 via 'float64',
    nx/ny/nz as float32, an ignored int16 'quality', colour as uint8, an
    'edge' element between vertex and face with a list property, face
    indices as list uint32 int32 named vertex_index plus a trailing
    per-face uchar."""
    e = "<" if endian == "le" else ">"
    fmt = "binary_little_endian" if endian == "le" else "binary_big_endian"
    vprops = ["float x", "double y", "float64 z", "int16 quality", "float32 nx", "float32 ny", "float32 nz",
              "uint8 red", "uint8 green", "uint8 blue", "uchar alpha"]
    eprops = ["int vertex1", "int vertex2", "list uchar float weights"]
    fprops = ["list uint32 int32 vertex_index", "uchar flags"]
    edges = [(0, 1), (1, 2), (2, 3)]
    out = bytearray(ply_header(fmt, [("vertex", 5, vprops), ("edge", 3, eprops), ("face", 5, fprops)],
                               ["odd property types, an extra element"]))
    for i, (x, y, z) in enumerate(PV):
        out += struct.pack(e + "fddh", x, y, z, -7)
        out += struct.pack(e + "fff", 0.0, 0.0, 1.0 if i == 4 else -1.0)
        out += bytes(PC[i])
    for a, b in edges:
        out += struct.pack(e + "iiB", a, b, 2) + struct.pack(e + "ff", 0.5, 0.25)
    for f in PF:
        out += struct.pack(e + "I", len(f)) + struct.pack(e + "%di" % len(f), *f) + bytes([9])
    return bytes(out)


def pyramid_ply_ascii():
    vprops = ["double x", "double y", "double z", "float nx", "float ny", "float nz", "uchar red",
              "uchar green", "uchar blue", "uchar alpha", "int id"]
    out = ply_header("ascii", [("vertex", 5, vprops), ("edge", 2, ["int vertex1", "int vertex2"]),
                               ("face", 5, ["list uchar int vertex_indices", "uchar red", "int label"])],
                     ["a comment", "another comment"]).decode()
    for i, (x, y, z) in enumerate(PV):
        out += "%r %r %r 0 0 %s %d %d %d %d %d\n" % (x, y, z, "1" if i == 4 else "-1", *PC[i], i)
    out += "0 1\n1 2\n"
    for f in PF:
        out += "%d %s 255 -1\n" % (len(f), " ".join(map(str, f)))
    return out


def gen_ply():
    good("pyramid_le.ply", pyramid_ply_binary("le"))
    good("pyramid_be.ply", pyramid_ply_binary("be"))
    good("pyramid_ascii.ply", pyramid_ply_ascii())
    # Texture coordinates as s/t, short and ushort types, vertex_indices with
    # uint8 indices, no faces element at all in a point cloud.
    h = ply_header("binary_little_endian", [("vertex", 3, ["short x", "ushort y", "char z", "float s", "float t"]),
                                              ("face", 1, ["list uchar uchar vertex_indices"])])
    body = b"".join(struct.pack("<hHbff", *v) for v in [(0, 0, 0, 0.0, 0.0), (2, 0, 0, 1.0, 0.0), (0, 2, -1, 0.0, 1.0)])
    good("int_types.ply", h + body + bytes([3, 0, 1, 2]))
    good("points_only.ply", ply_header("ascii", [("vertex", 2, ["float x", "float y", "float z"])]).decode() +
         "1 2 3\n4 5 6\n")
    good("crlf_ascii.ply", "ply\r\nformat ascii 1.0\r\nelement vertex 3\r\nproperty float x\r\nproperty float y\r\n"
         "property float z\r\nelement face 1\r\nproperty list uchar int vertex_indices\r\nend_header\r\n"
         "0 0 0\r\n1 0 0\r\n0 1 0\r\n3 0 1 2\r\n")

    tri3 = ["float x", "float y", "float z"]
    flist = ["list uchar int vertex_indices"]
    ok_body = struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0) + bytes([3]) + struct.pack("<3i", 0, 1, 2)
    hdr = ply_header("binary_little_endian", [("vertex", 3, tri3), ("face", 1, flist)])
    bad("truncated_vertices.ply", hdr + ok_body[:20])
    bad("truncated_faces.ply", hdr + ok_body[:36 + 6])
    bad("absurd_vertex_count.ply", ply_header("binary_little_endian", [("vertex", 10 ** 12, tri3), ("face", 1, flist)]) + ok_body)
    bad("absurd_face_count.ply", ply_header("binary_little_endian", [("vertex", 3, tri3), ("face", 10 ** 12, flist)]) + ok_body)
    bad("absurd_ascii_count.ply", ply_header("ascii", [("vertex", 4000000000, tri3)]).decode() + "0 0 0\n")
    bad("too_many_vertices.ply", ply_header("binary_little_endian", [("vertex", 2 ** 33, ["uchar x", "uchar y", "uchar z"])]) + bytes(64))
    bad("absurd_list_length.ply", hdr + ok_body[:36] + bytes([255]) + struct.pack("<3i", 0, 1, 2))
    nan_hdr = ply_header("ascii", [("vertex", 3, tri3), ("face", 1, flist)]).decode()
    bad("nan_ascii.ply", nan_hdr + "0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n")
    bad("inf_ascii.ply", nan_hdr + "0 0 0\n1 0 0\n0 1 -inf\n3 0 1 2\n")
    bad("nan_binary.ply", hdr + struct.pack("<9f", 0, 0, 0, float("nan"), 0, 0, 0, 1, 0) + ok_body[36:])
    bad("inf_binary_be.ply", ply_header("binary_big_endian", [("vertex", 3, tri3), ("face", 1, flist)]) +
        struct.pack(">9f", 0, 0, 0, 1, 0, 0, 0, float("inf"), 0) + bytes([3]) + struct.pack(">3i", 0, 1, 2))
    bad("nan_normal.ply", ply_header("ascii", [("vertex", 3, tri3 + ["float nx", "float ny", "float nz"]), ("face", 1, flist)]).decode() +
        "0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 nan 0 1\n3 0 1 2\n")
    bad("index_out_of_range.ply", hdr + ok_body[:37] + struct.pack("<3i", 0, 1, 99))
    bad("index_out_of_range_ascii.ply", nan_hdr + "0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n")
    # An index equal to the vertex count: the first value past the end (an
    # off-by-one in the check lets it through), in each binary face path.
    bad("index_equal_count.ply", hdr + ok_body[:37] + struct.pack("<3i", 0, 3, 2))
    bad("index_equal_count_be.ply",
        ply_header("binary_big_endian", [("vertex", 3, tri3), ("face", 1, ["list uchar uint vertex_indices"])]) +
        struct.pack(">9f", 0, 0, 0, 1, 0, 0, 0, 1, 0) + bytes([3]) + struct.pack(">3I", 0, 1, 3))
    bad("index_equal_count_uchar.ply",
        ply_header("binary_little_endian", [("vertex", 3, tri3), ("face", 1, ["list uchar uchar vertex_indices"])]) +
        struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0) + bytes([3, 3, 1, 2]))
    bad("negative_index.ply", hdr + ok_body[:37] + struct.pack("<3i", 0, -1, 2))
    bad("negative_index_ascii.ply", nan_hdr + "0 0 0\n1 0 0\n0 1 0\n3 0 -2 1\n")
    bad("two_corner_face.ply", hdr + ok_body[:36] + bytes([2]) + struct.pack("<2i", 0, 1) + bytes(16))
    # Compressed input has no exact size, so truncation is found while reading.
    bad("truncated_vertices.ply.gz", gzip.compress(hdr + ok_body[:20], mtime=0))
    bad("truncated_faces.ply.gz", gzip.compress(hdr + ok_body[:36 + 6], mtime=0))
    bad("absurd_vertex_count.ply.bz2", bz2.compress(ply_header("binary_little_endian", [("vertex", 10 ** 12, tri3)]) + ok_body))
    bad("unknown_format.ply", b"ply\nformat binary_middle_endian 1.0\nelement vertex 0\nend_header\n")
    bad("unknown_type.ply", b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float128 x\nend_header\n0\n")
    bad("unknown_keyword.ply", b"ply\nformat ascii 1.0\nelemnt vertex 1\nend_header\n")
    bad("float_index_list.ply", ply_header("ascii", [("vertex", 3, tri3), ("face", 1, ["list uchar float vertex_indices"])]).decode() +
        "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    bad("bad_magic.ply", b"plx\nformat ascii 1.0\nelement vertex 0\nend_header\n")
    bad("no_end_header.ply", b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n")
    bad("no_format.ply", b"ply\nelement vertex 0\nend_header\n")
    bad("no_vertex_element.ply", b"ply\nformat ascii 1.0\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n")
    bad("missing_z.ply", b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n0 0\n")
    bad("garbage_number.ply", nan_hdr + "0 0 0\n1 0 0\n0 1 zero\n3 0 1 2\n")
    bad("truncated_ascii.ply", nan_hdr + "0 0 0\n1 0 0\n0 1")
    bad("empty.ply", b"")


# ---------------------------------------------------------------- OBJ

def gen_obj():
    # Quads, negative (relative) indices, comments, groups and other ignored
    # statements.
    good("pyramid_relative.obj",
         "# pyramid with relative indices\nmtllib none.mtl\no pyramid\ng base\n"
         + "".join("v %r %r %r\n" % v for v in PV[:4])
         + "usemtl a\ns 1\nf -4 -1 -2 -3\nv 0.5 0.5 1.0\ng sides\n"
         "f -5 -4 -1\nf -4 -3 -1\nf -3 -2 -1\nf -2 -5 -1\nl 1 2\np 3\n")
    # v/vt/vn where one position takes two different uvs: vertex 1 splits.
    good("split_uv.obj",
         "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\n"
         "vt 0 0\nvt 1 0\nvt 0 1\nvt 1 1\nvt 0.5 0.5\n"
         "vn 0 0 1\n"
         "f 1/1/1 2/2/1 3/3/1\nf 2/5/1 4/4/1 3/3/1\n")
    good("normals_only.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nvn 0 0 -1\nf 1//1 2//1 3//2\n")
    good("uv_only.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n")
    good("colors.obj", "v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 0 1 0 0 0 1\nf 1 2 3\n")
    good("mixed_attrs.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvt 0 0\nf 1/1 2/1 3/1\nf 2 4 3\n")
    good("forward_ref.obj", "f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 0\n")
    good("crlf.obj", "v 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nf 1 2 3\r\n")

    tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\n"
    bad("nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n")
    bad("inf.obj", "v 0 0 0\nv 1 0 0\nv 0 inf 0\nf 1 2 3\n")
    bad("nan_normal.obj", tri + "vn 0 nan 1\nf 1//1 2//1 3//1\n")
    bad("index_out_of_range.obj", tri + "f 1 2 4\n")
    bad("forward_out_of_range.obj", "f 1 2 5\n" + tri)
    bad("uv_out_of_range.obj", tri + "vt 0 0\nf 1/1 2/2 3/1\n")
    bad("relative_below_first.obj", tri + "f -1 -2 -4\n")
    bad("zero_index.obj", tri + "f 0 1 2\n")
    bad("two_corners.obj", tri + "f 1 2\n")
    bad("garbage_number.obj", "v 0 0 0\nv 1 O 0\nv 0 1 0\nf 1 2 3\n")
    bad("garbage_index.obj", tri + "f 1 2 x\n")
    bad("unknown_statement.obj", tri + "face 1 2 3\n")
    bad("short_vertex.obj", "v 0 0\n")
    bad("empty.obj", b"")


# ---------------------------------------------------------------- OFF

def gen_off():
    body = "".join("%r %r %r\n" % v for v in PV) + "".join("%d %s\n" % (len(f), " ".join(map(str, f))) for f in PF)
    good("pyramid.off", "OFF\n# a comment\n5 5 8\n\n" + body)
    good("pyramid_counts_inline.off", "OFF 5 5 8\n" + body)
    # COFF with integer RGBA, and a per-face colour after the indices.
    coff = "COFF\n5 5 0\n" + "".join("%r %r %r %d %d %d %d\n" % (*v, *PC[i]) for i, v in enumerate(PV))
    coff += "".join("%d %s 255 0 0\n" % (len(f), " ".join(map(str, f))) for f in PF)
    good("pyramid_coff_int.off", coff)
    # COFF with float RGB (3 values).
    coff = "COFF\n5 5 0\n" + "".join("%r %r %r %r %r %r\n" % (*v, PC[i][0] / 255, PC[i][1] / 255, PC[i][2] / 255)
                                     for i, v in enumerate(PV))
    coff += "".join("%d %s\n" % (len(f), " ".join(map(str, f))) for f in PF)
    good("pyramid_coff_float.off", coff)
    noff = "NOFF\n5 5 0\n" + "".join("%r %r %r 0 0 %d\n" % (*v, 1 if i == 4 else -1) for i, v in enumerate(PV))
    noff += "".join("%d %s\n" % (len(f), " ".join(map(str, f))) for f in PF)
    good("pyramid_noff.off", noff)
    cnoff = "CNOFF\n5 5 0\n" + "".join("%r %r %r 0 0 %d %d %d %d %d\n" % (*v, 1 if i == 4 else -1, *PC[i])
                                       for i, v in enumerate(PV))
    cnoff += "".join("%d %s\n" % (len(f), " ".join(map(str, f))) for f in PF)
    good("pyramid_cnoff.off", cnoff)

    tri = "0 0 0\n1 0 0\n0 1 0\n"
    bad("nan.off", "OFF\n3 1 0\n0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n")
    bad("inf.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 1e999\n3 0 1 2\n")
    bad("index_out_of_range.off", "OFF\n3 1 0\n" + tri + "3 0 1 3\n")
    bad("negative_index.off", "OFF\n3 1 0\n" + tri + "3 0 -1 2\n")
    bad("absurd_count.off", "OFF\n4000000000 1 0\n" + tri + "3 0 1 2\n")
    bad("truncated_vertices.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n")
    bad("truncated_faces.off", "OFF\n3 2 0\n" + tri + "3 0 1 2\n")
    bad("short_face.off", "OFF\n3 1 0\n" + tri + "3 0 1\n")
    bad("two_corners.off", "OFF\n3 1 0\n" + tri + "2 0 1\n")
    bad("bad_keyword.off", "OFX\n3 1 0\n" + tri + "3 0 1 2\n")
    bad("garbage_number.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 one 0\n3 0 1 2\n")
    bad("bad_colour_count.off", "COFF\n3 1 0\n0 0 0 1 1\n1 0 0 1 1\n0 1 0 1 1\n3 0 1 2\n")
    bad("no_counts.off", "OFF\n")
    bad("empty.off", b"")


# ---------------------------------------------------------------- STL

def stl_binary(tris, header=b"fixture"):
    out = bytearray(header.ljust(80, b" ")[:80]) + struct.pack("<I", len(tris))
    for t in tris:
        out += struct.pack("<3f", 0, 0, 0) + b"".join(struct.pack("<3f", *v) for v in t) + b"\0\0"
    return bytes(out)


def pyramid_soup():
    tris = []
    for f in PF:
        for j in range(1, len(f) - 1):
            tris.append((PV[f[0]], PV[f[j]], PV[f[j + 1]]))
    return tris


def stl_ascii(tris, name="pyramid"):
    out = "solid %s\n" % name
    for t in tris:
        out += "  facet normal 0 0 0\n    outer loop\n"
        out += "".join("      vertex %r %r %r\n" % v for v in t)
        out += "    endloop\n  endfacet\n"
    return out + "endsolid %s\n" % name


def gen_stl():
    soup = pyramid_soup()
    # A binary file whose header starts with "solid", as many exporters write.
    # One corner uses -0.0, which welds with +0.0.
    neg = [tuple(tuple(-0.0 if (c == 0.0 and k == 0 and i == 1) else c for c in v) for i, v in enumerate(t))
           if k == 0 else t for k, t in enumerate(soup)]
    good("pyramid_binary.stl", stl_binary(neg, b"solid pyramid (binary, despite the word)"))
    good("pyramid_ascii.stl", stl_ascii(soup))
    good("pyramid_upper.stl", stl_ascii(soup).upper().replace("E+", "e+"))
    # Two solids in one ascii file.
    good("two_solids.stl", stl_ascii(soup[:3], "a") + stl_ascii(soup[3:], "b"))

    one = [((0, 0, 0), (1, 0, 0), (0, 1, 0))]
    bad("nan_binary.stl", stl_binary([((0, 0, 0), (float("nan"), 0, 0), (0, 1, 0))]))
    bad("inf_ascii.stl", stl_ascii([((0, 0, 0), (1, 0, 0), (0, float("inf"), 0))]).replace("inf", "inf"))
    bad("truncated_binary.stl", stl_binary(one * 4)[:84 + 50 * 3 + 20])
    bad("count_too_big.stl", stl_binary(one)[:80] + struct.pack("<I", 0xFFFFFFFF) + stl_binary(one)[84:])
    # 84 + 50 n for n = 2^31 + 1 is 134 modulo 2^32, this file's size: only
    # a size check done in 64 bits refuses it.
    bad("count_wraps_to_size.stl", stl_binary(one)[:80] + struct.pack("<I", 2 ** 31 + 1) + stl_binary(one)[84:])
    bad("truncated_ascii.stl", stl_ascii(one)[:60])
    bad("ascii_garbage.stl", stl_ascii(one).replace("vertex 1 ", "vertex one "))
    bad("ascii_two_vertices.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nendloop\nendfacet\nendsolid x\n")
    bad("ascii_bad_keyword.stl", "solid x\nfacet normal 0 0 1\nouter loops\n")
    bad("tiny.stl", b"\x01\x02\x03")
    bad("empty.stl", b"")


# ---------------------------------------------------------------- glTF

def gltf_doc(buffer_uri=None, buf_len=None, extra_accessor=None, indices_bytes=None):
    """A pyramid with positions, normals, uvs, colours (normalized ubyte
    vec4), indices as ushort, instanced by two nodes: one translated, one
    scaled by -1 in x (a mirror: winding flips), under a parent node."""
    pos = b"".join(struct.pack("<3f", *v) for v in PV)
    nrm = b"".join(struct.pack("<3f", 0, 0, 1) for _ in PV)
    uv = b"".join(struct.pack("<2f", v[0], v[1]) for v in PV)
    col = b"".join(bytes(c) for c in PC)
    tris = []
    for f in PF:
        for j in range(1, len(f) - 1):
            tris += [f[0], f[j], f[j + 1]]
    idx = indices_bytes if indices_bytes is not None else struct.pack("<%dH" % len(tris), *tris)
    idx += b"\0" * ((4 - len(idx) % 4) % 4)
    # A triangle strip of 4 vertices (2 triangles) reusing the positions.
    strip = struct.pack("<4H", 0, 1, 3, 2)
    blob = pos + nrm + uv + col + idx + strip
    views = [
        {"buffer": 0, "byteOffset": 0, "byteLength": len(pos)},
        {"buffer": 0, "byteOffset": len(pos), "byteLength": len(nrm)},
        {"buffer": 0, "byteOffset": len(pos) + len(nrm), "byteLength": len(uv)},
        {"buffer": 0, "byteOffset": len(pos) + len(nrm) + len(uv), "byteLength": len(col)},
        {"buffer": 0, "byteOffset": len(pos) + len(nrm) + len(uv) + len(col), "byteLength": len(idx)},
        {"buffer": 0, "byteOffset": len(blob) - len(strip), "byteLength": len(strip)},
    ]
    accessors = [
        {"bufferView": 0, "componentType": 5126, "count": 5, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 1]},
        {"bufferView": 1, "componentType": 5126, "count": 5, "type": "VEC3"},
        {"bufferView": 2, "componentType": 5126, "count": 5, "type": "VEC2"},
        {"bufferView": 3, "componentType": 5121, "normalized": True, "count": 5, "type": "VEC4"},
        {"bufferView": 4, "componentType": 5123, "count": len(tris), "type": "SCALAR"},
        {"bufferView": 5, "componentType": 5123, "count": 4, "type": "SCALAR"},
    ]
    if extra_accessor:
        accessors[extra_accessor[0]].update(extra_accessor[1])
    attrs = {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2, "COLOR_0": 3}
    doc = {
        "asset": {"version": "2.0", "generator": "quadcell make_fixtures.py"},
        "scene": 0,
        "scenes": [{"nodes": [0]}, {"nodes": [3]}],
        "nodes": [
            {"children": [1, 2], "translation": [0, 0, 10]},
            {"mesh": 0, "translation": [5, 0, 0]},
            {"mesh": 0, "scale": [-1, 1, 1]},
            {"mesh": 1},  # only in scene 1: not the default, not read
        ],
        "meshes": [
            {"primitives": [{"attributes": attrs, "indices": 4, "mode": 4},
                            {"attributes": attrs, "indices": 5, "mode": 5},
                            {"attributes": {"POSITION": 0}, "mode": 1}]},  # lines: skipped
            {"primitives": [{"attributes": attrs, "indices": 4}]},
        ],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": buf_len if buf_len is not None else len(blob)}],
    }
    if buffer_uri is not None:
        doc["buffers"][0]["uri"] = buffer_uri
    return doc, blob


def glb(doc, blob):
    js = json.dumps(doc, separators=(",", ":")).encode()
    js += b" " * ((4 - len(js) % 4) % 4)
    blob = blob + b"\0" * ((4 - len(blob) % 4) % 4)
    body = struct.pack("<I4s", len(js), b"JSON") + js + struct.pack("<I4s", len(blob), b"BIN\0") + blob
    return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body


def gen_gltf():
    doc, blob = gltf_doc()
    good("pyramid.glb", glb(doc, blob))
    doc, blob = gltf_doc(buffer_uri="data:application/octet-stream;base64," + base64.b64encode(blob).decode())
    good("pyramid_embedded.gltf", json.dumps(doc, indent=1))
    doc, blob = gltf_doc(buffer_uri="pyramid_external.bin")
    good("pyramid_external.gltf", json.dumps(doc, indent=1))
    good("pyramid_external.bin", blob)

    doc, blob = gltf_doc(extra_accessor=(0, {"count": 500}))
    bad("accessor_past_buffer.glb", glb(doc, blob))
    doc, blob = gltf_doc(extra_accessor=(1, {"byteOffset": 40}))
    bad("accessor_offset_past_view.glb", glb(doc, blob))
    # The last element ends 4 bytes past its 60-byte view (less than one
    # element): the bound must count the last element's own size.
    doc, blob = gltf_doc(extra_accessor=(0, {"byteOffset": 4}))
    bad("accessor_end_past_view.glb", glb(doc, blob))
    doc, blob = gltf_doc()
    doc["bufferViews"][0]["byteLength"] = 100000
    bad("view_past_buffer.glb", glb(doc, blob))
    doc, blob = gltf_doc(indices_bytes=struct.pack("<6H", 0, 1, 2, 0, 2, 77))
    doc["accessors"][4]["count"] = 6
    bad("index_out_of_range.glb", glb(doc, blob))
    doc, blob = gltf_doc()
    doc["nodes"][1]["children"] = [0]
    bad("node_cycle.glb", glb(doc, blob))
    doc, blob = gltf_doc()
    doc["accessors"][0]["bufferView"] = 42
    bad("bad_buffer_view.glb", glb(doc, blob))
    bad("nan_position.glb", glb(*gltf_doc()).replace(struct.pack("<3f", 1.0, 1.0, 0.0), struct.pack("<3f", 1.0, float("nan"), 0.0), 1))
    bad("bad_magic.glb", b"glTX" + glb(*gltf_doc())[4:])
    bad("truncated.glb", glb(*gltf_doc())[:200])
    bad("bad_json.gltf", '{"asset": {"version": "2.0"}, "meshes": [')
    bad("not_json.gltf", "this is not json\n")
    doc, blob = gltf_doc(buffer_uri="missing.bin")
    bad("missing_buffer.gltf", json.dumps(doc))
    bad("empty.glb", b"")
    bad("empty.gltf", b"")


# ---------------------------------------------------------------- compressed, garbage, extensions

def gen_misc():
    rng = random.Random(20240613)
    noise = bytes(rng.randrange(256) for _ in range(2048))
    for ext in ("ply", "obj", "off", "stl", "glb", "gltf"):
        bad("garbage." + ext, noise)
    bad("not_gzip.ply.gz", b"ply\nformat ascii 1.0\nthis is plain text with a .gz name\n")
    bad("not_bzip2.obj.bz2", b"v 0 0 0\nv 1 0 0\n")
    full = gzip.compress(pyramid_ply_ascii().encode(), mtime=0)
    bad("truncated.ply.gz", full[: len(full) // 2])
    bad("gzip_of_garbage.off.gz", gzip.compress(noise, mtime=0))
    bad("gzip_of_nothing.stl.gz", gzip.compress(b"", mtime=0))
    bad("unknown_extension.xyz", "v 0 0 0\n")


if __name__ == "__main__":
    gen_ply()
    gen_obj()
    gen_off()
    gen_stl()
    gen_gltf()
    gen_misc()
