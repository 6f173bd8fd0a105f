#!/usr/bin/env python3
"""Drop the non-finite vertices of a binary PLY triangle mesh, and the faces using them.

MeshLab's RIMLS marching cubes can emit NaN vertices (meshlab issue #411), which pipewall's mesh
reader rejects. Usage: drop_nonfinite.py IN.ply OUT.ply; prints a JSON line with the counts. OUT is
written only when IN has a non-finite vertex (it prints "written": false otherwise).
Handles what meshlabserver writes: binary little endian, float/double vertex properties, faces as
`list uchar int` triangles.
"""
import json
import math
import re
import struct
import sys

SIZES = {"float": ("f", 4), "float32": ("f", 4), "double": ("d", 8), "float64": ("d", 8)}


def main(src, dst):
    data = open(src, "rb").read()
    end = data.index(b"end_header") + len(b"end_header")
    end = data.index(b"\n", end) + 1
    header = data[:end].decode("ascii")
    if "format binary_little_endian" not in header:
        sys.exit(f"{src}: only binary little-endian PLY is handled")
    elements = re.findall(r"element (\w+) (\d+)\n((?:property [^\n]*\n)*)", header)
    names = [e[0] for e in elements]
    if names != ["vertex", "face"]:
        sys.exit(f"{src}: expected elements vertex, face; got {names}")
    vertex_props = re.findall(r"property (\w+) (\w+)", elements[0][2])
    if any(t not in SIZES for t, _ in vertex_props):
        sys.exit(f"{src}: unsupported vertex property types {vertex_props}")
    if elements[1][2].split() != ["property", "list", "uchar", "int", "vertex_indices"]:
        sys.exit(f"{src}: faces must be `list uchar int vertex_indices`")
    n_vertices, n_faces = int(elements[0][1]), int(elements[1][1])
    vertex_format = "<" + "".join(SIZES[t][0] for t, _ in vertex_props)
    stride = struct.calcsize(vertex_format)
    xyz = [i for i, (_, name) in enumerate(vertex_props) if name in ("x", "y", "z")]

    vertex_bytes = data[end:end + n_vertices * stride]
    face_bytes = data[end + n_vertices * stride:]
    if len(face_bytes) != n_faces * 13:
        sys.exit(f"{src}: faces are not all triangles")
    new_index = []
    kept = 0
    for v in struct.iter_unpack(vertex_format, vertex_bytes):
        if all(math.isfinite(v[i]) for i in xyz):
            new_index.append(kept)
            kept += 1
        else:
            new_index.append(-1)
    report = {"file": src, "vertices": n_vertices, "faces": n_faces,
              "nonfinite_vertices": n_vertices - kept, "dropped_faces": 0, "written": False}
    if kept == n_vertices:
        print(json.dumps(report))
        return
    faces = bytearray()
    pack = struct.Struct("<Biii").pack
    for count, a, b, c in struct.iter_unpack("<Biii", face_bytes):
        ia, ib, ic = new_index[a], new_index[b], new_index[c]
        if count != 3:
            sys.exit(f"{src}: faces are not all triangles")
        if min(ia, ib, ic) < 0:
            report["dropped_faces"] += 1
        else:
            faces += pack(3, ia, ib, ic)
    vertices = b"".join(vertex_bytes[i * stride:(i + 1) * stride]
                        for i in range(n_vertices) if new_index[i] >= 0)
    n_kept_faces = n_faces - report["dropped_faces"]
    new_header = header.replace(f"element vertex {n_vertices}\n", f"element vertex {kept}\n")
    new_header = new_header.replace(f"element face {n_faces}\n", f"element face {n_kept_faces}\n")
    with open(dst, "wb") as f:
        f.write(new_header.encode("ascii") + vertices + bytes(faces))
    report["written"] = True
    report["output"] = dst
    print(json.dumps(report))


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
