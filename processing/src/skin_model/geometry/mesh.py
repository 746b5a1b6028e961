"""Triangle meshes: reading the scanner's output and the per-vertex quantities we need."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from skin_model.errors import MeshError


@dataclass
class Mesh:
    vertices: np.ndarray     # (V, 3) float64, mm
    faces: np.ndarray        # (F, 3) int64, counter-clockwise seen from outside

    def vertex_normals(self) -> np.ndarray:
        """Area-weighted vertex normals (V, 3), unit length."""
        v, f = self.vertices, self.faces
        fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        n = np.zeros_like(v)
        for k in range(3):
            np.add.at(n, f[:, k], fn)
        length = np.linalg.norm(n, axis=1, keepdims=True)
        return n / np.where(length > 0, length, 1.0)

    def mean_edge_mm(self) -> float:
        v, f = self.vertices, self.faces
        return float(np.mean(np.linalg.norm(v[f[:, 0]] - v[f[:, 1]], axis=1)))


def read_obj(path: Path) -> Mesh:
    """Read vertices and triangular faces of a Wavefront OBJ file."""
    verts, faces = [], []
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise MeshError(f"cannot read mesh {path}: {exc.strerror}") from exc
    for lineno, line in enumerate(text.splitlines(), 1):
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "v":
            verts.append([float(x) for x in parts[1:4]])
        elif parts[0] == "f":
            idx = [int(p.split("/")[0]) for p in parts[1:]]
            if len(idx) < 3:
                raise MeshError(f"{path}:{lineno}: a face needs at least 3 vertices")
            for k in range(1, len(idx) - 1):          # fan-triangulate polygons
                faces.append([idx[0], idx[k], idx[k + 1]])
    if not verts:
        raise MeshError(f"mesh {path} has no vertices")
    if not faces:
        raise MeshError(f"mesh {path} has no faces")
    f = np.asarray(faces, dtype=np.int64)
    f = np.where(f > 0, f - 1, len(verts) + f)        # OBJ is 1-based; negative is relative
    if f.min() < 0 or f.max() >= len(verts):
        raise MeshError(f"mesh {path} has faces that name missing vertices")
    return Mesh(np.asarray(verts, float), f)


def write_obj(path: Path, mesh: Mesh) -> None:
    with open(path, "w") as fh:
        fh.write("# facedome mesh\n")
        for x, y, z in mesh.vertices:
            fh.write(f"v {x:.6f} {y:.6f} {z:.6f}\n")
        for a, b, c in mesh.faces + 1:
            fh.write(f"f {a} {b} {c}\n")
