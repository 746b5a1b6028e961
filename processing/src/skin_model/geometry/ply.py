"""Stanford PLY meshes (ascii and binary little-endian), and reading any scanner mesh.

Face scanners (the paper's 3QTech / 3dMD system among them) export OBJ or
PLY.  This reader takes the vertex positions and the triangle (or polygon)
lists of a PLY file and ignores every other property and element; polygons
are fan-triangulated as in :func:`skin_model.geometry.mesh.read_obj`.
Binary big-endian files are refused with a message (no scanner we know
writes them; convert with any mesh tool).

References
----------
.. [Turk 1994] G. Turk, "The PLY polygon file format", Stanford, 1994.
.. [Weyrich 2006] T. Weyrich et al., "Analysis of Human Faces using a
   Measurement-Based Skin Reflectance Model", ACM TOG 25(3), 2006, Sec. 5.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from skin_model.errors import MeshError
from skin_model.geometry.mesh import Mesh, read_obj

_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
          "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
          "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}


def _header(data: bytes, path) -> tuple[str, list, int]:
    """Format, elements ``[(name, count, [(prop, type | (count_t, item_t))])]`` and body offset."""
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise MeshError(f"{path} is not a PLY file (no 'ply' magic or no end_header)")
    body = data.index(b"\n", end) + 1
    fmt, elements = None, []
    for line in data[:end].decode("ascii", "replace").splitlines()[1:]:
        parts = line.split()
        if not parts or parts[0] in ("comment", "obj_info"):
            continue
        if parts[0] == "format":
            fmt = parts[1]
        elif parts[0] == "element":
            elements.append((parts[1], int(parts[2]), []))
        elif parts[0] == "property" and elements:
            if parts[1] == "list":
                elements[-1][2].append((parts[4], (_TYPES[parts[2]], _TYPES[parts[3]])))
            else:
                elements[-1][2].append((parts[2], _TYPES[parts[1]]))
    if fmt not in ("ascii", "binary_little_endian"):
        raise MeshError(f"{path}: PLY format {fmt!r} is not supported (use ascii or "
                        f"binary_little_endian)")
    return fmt, elements, body


def _faces_from_lists(lists: list) -> np.ndarray:
    tris = []
    for idx in lists:
        if len(idx) < 3:
            raise MeshError("a PLY face needs at least 3 vertices")
        for k in range(1, len(idx) - 1):
            tris.append((idx[0], idx[k], idx[k + 1]))
    return np.asarray(tris, dtype=np.int64).reshape(-1, 3)


def _read_binary(data: bytes, elements: list, offset: int, path):
    verts = faces = None
    for name, count, props in elements:
        lists = [p for p in props if isinstance(p[1], tuple)]
        if not lists:
            dt = np.dtype([(p, "<" + t) for p, t in props])
            arr = np.frombuffer(data, dtype=dt, count=count, offset=offset)
            offset += dt.itemsize * count
            if name == "vertex":
                verts = np.stack([arr[a].astype(np.float64) for a in ("x", "y", "z")], axis=1)
            continue
        if name != "face" or len(props) != 1:
            raise MeshError(f"{path}: element {name!r} with list properties is not supported")
        count_t, item_t = props[0][1]
        ct, it = np.dtype("<" + count_t), np.dtype("<" + item_t)
        first = int(np.frombuffer(data, ct, 1, offset)[0]) if count else 3
        # fast path: every face has the same number of corners (triangle meshes)
        dt = np.dtype([("n", ct), ("i", it, (first,))])
        if offset + dt.itemsize * count <= len(data):
            arr = np.frombuffer(data, dtype=dt, count=count, offset=offset)
            if np.all(arr["n"] == first):
                idx = arr["i"].astype(np.int64)
                faces = idx if first == 3 else _faces_from_lists(idx.tolist())
                offset += dt.itemsize * count
                continue
        lists_out = []
        for _ in range(count):
            n = int(np.frombuffer(data, ct, 1, offset)[0])
            offset += ct.itemsize
            lists_out.append(np.frombuffer(data, it, n, offset).astype(np.int64).tolist())
            offset += it.itemsize * n
        faces = _faces_from_lists(lists_out)
    return verts, faces


def _read_ascii(data: bytes, elements: list, offset: int, path):
    lines = iter(data[offset:].decode("ascii", "replace").split("\n"))
    verts = faces = None
    for name, count, props in elements:
        rows = [next(lines).split() for _ in range(count)]
        if name == "vertex":
            col = {p: k for k, (p, _) in enumerate(props)}
            try:
                verts = np.array([[float(r[col[a]]) for a in ("x", "y", "z")] for r in rows])
            except (KeyError, IndexError, ValueError) as exc:
                raise MeshError(f"{path}: cannot read vertex positions ({exc})") from exc
            verts = verts.reshape(-1, 3)
        elif name == "face":
            faces = _faces_from_lists([[int(x) for x in r[1:1 + int(r[0])]] for r in rows])
    return verts, faces


def read_ply(path) -> Mesh:
    """Read vertex positions and faces of a PLY file.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    Mesh
        ``vertices`` (V, 3) float64, ``faces`` (F, 3) int64.

    Raises
    ------
    MeshError
        Unreadable file, unsupported format, no vertices or faces, or face
        indices naming missing vertices.
    """
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise MeshError(f"cannot read mesh {path}: {exc.strerror}") from exc
    fmt, elements, offset = _header(data, path)
    reader = _read_ascii if fmt == "ascii" else _read_binary
    try:
        verts, faces = reader(data, elements, offset, path)
    except (StopIteration, ValueError) as exc:
        raise MeshError(f"{path}: the file ends before its header says ({exc})") from exc
    if verts is None or len(verts) == 0:
        raise MeshError(f"mesh {path} has no vertices")
    if faces is None or len(faces) == 0:
        raise MeshError(f"mesh {path} has no faces")
    if faces.min() < 0 or faces.max() >= len(verts):
        raise MeshError(f"mesh {path} has faces that name missing vertices")
    return Mesh(verts, faces)


def write_ply(path, mesh: Mesh, binary: bool = True) -> None:
    """Write a triangle mesh as PLY (binary little-endian by default; float32 positions)."""
    v = np.asarray(mesh.vertices, dtype="<f4")
    f = np.asarray(mesh.faces)
    head = ("ply\nformat {} 1.0\ncomment facedome mesh\nelement vertex {}\nproperty float x\n"
            "property float y\nproperty float z\nelement face {}\n"
            "property list uchar int vertex_indices\nend_header\n").format(
        "binary_little_endian" if binary else "ascii", len(v), len(f))
    with open(path, "wb") as fh:
        fh.write(head.encode("ascii"))
        if binary:
            rec = np.empty(len(f), dtype=[("n", "u1"), ("i", "<i4", (3,))])
            rec["n"], rec["i"] = 3, f
            fh.write(v.tobytes())
            fh.write(rec.tobytes())
        else:
            fh.write("".join(f"{x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in v).encode())
            fh.write("".join(f"3 {a} {b} {c}\n" for a, b, c in f).encode())


def read_mesh(path) -> Mesh:
    """Read a scanner mesh by its suffix: ``.obj`` or ``.ply``."""
    suffix = Path(path).suffix.lower()
    if suffix == ".obj":
        return read_obj(Path(path))
    if suffix == ".ply":
        return read_ply(path)
    raise MeshError(f"mesh {path}: unknown format {suffix!r} (expected .obj or .ply)")
