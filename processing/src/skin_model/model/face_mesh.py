"""The geometry of a face model package: the mesh the maps were baked on, with its UVs.

``mesh.npz`` in the package holds what a renderer needs to put the maps on a
surface seen by a dome camera:

=================  ==========================================================
``vertices_mm``    (V, 3) float64, positions in the dome's mm frame
``faces``          (F, 3) int64, counter-clockwise seen from outside
``uv``             (V, 2) float32, texture coordinates of the maps: ``u``
                   along columns, ``v`` along rows, texel ``(row, col)``
                   has its centre at ``((col + 0.5) / W, (row + 0.5) / H)``
``source_vertex``  (V,) int64, the processed mesh's vertex each one copies
``region``         (V,) int64, face region label per vertex (-1: none)
=================  ==========================================================

The processing atlas gives texture coordinates per face *corner* (a vertex
on a chart seam has one per chart); :func:`face_mesh_from_atlas` splits
such vertices, one copy per distinct (vertex, uv), so that every vertex has
one uv and ``source_vertex`` leads back to the processed mesh (and to
``vertex_params.npz`` of the run).

:func:`read_face_mesh` checks every array's shape, type and range and
refuses anything else, naming the file and the array.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["FaceMesh", "MESH_FILE", "face_mesh_from_atlas", "read_face_mesh", "write_face_mesh"]

MESH_FILE = "mesh.npz"
_KEYS = ("vertices_mm", "faces", "uv", "source_vertex", "region")


@dataclass(frozen=True)
class FaceMesh:
    """A triangle mesh with one texture coordinate per vertex (see the module docstring)."""

    vertices_mm: np.ndarray
    faces: np.ndarray
    uv: np.ndarray
    source_vertex: np.ndarray
    region: np.ndarray

    def __post_init__(self):
        v = np.ascontiguousarray(self.vertices_mm, np.float64)
        f = np.ascontiguousarray(self.faces, np.int64)
        uv = np.ascontiguousarray(self.uv, np.float32)
        src = np.ascontiguousarray(self.source_vertex, np.int64)
        reg = np.ascontiguousarray(self.region, np.int64)
        V = len(v)
        problems = []
        if v.ndim != 2 or v.shape[1] != 3 or not np.all(np.isfinite(v)):
            problems.append(f"vertices_mm must be finite (V, 3), got {v.shape}")
        if f.ndim != 2 or f.shape[1] != 3 or (f.size and (f.min() < 0 or f.max() >= V)):
            problems.append(f"faces must be (F, 3) indices into {V} vertices")
        if uv.shape != (V, 2) or not np.all(np.isfinite(uv)) or (uv.size and (uv.min() < 0 or uv.max() > 1)):
            problems.append(f"uv must be (V, 2) = ({V}, 2) in [0, 1], got {uv.shape}")
        if src.shape != (V,) or reg.shape != (V,):
            problems.append(f"source_vertex and region must be ({V},), got {src.shape} and {reg.shape}")
        if problems:
            raise ValueError("; ".join(problems))
        for name, a in (("vertices_mm", v), ("faces", f), ("uv", uv), ("source_vertex", src),
                        ("region", reg)):
            object.__setattr__(self, name, a)

    def face_normals(self) -> np.ndarray:
        """Unit geometric normals (F, 3) (zero for degenerate faces)."""
        v, f = self.vertices_mm, self.faces
        n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        length = np.linalg.norm(n, axis=1, keepdims=True)
        return n / np.where(length > 0, length, 1.0)

    def is_planar(self, tol_deg: float = 0.5) -> bool:
        """True when every face normal is within ``tol_deg`` of the first: no part can shadow another."""
        n = self.face_normals()
        n = n[np.linalg.norm(n, axis=1) > 0]
        return bool(len(n) == 0 or np.all(n @ n[0] >= np.cos(np.radians(tol_deg))))


def face_mesh_from_atlas(vertices_mm: np.ndarray, faces: np.ndarray, corner_uv: np.ndarray,
                         region: np.ndarray | None = None) -> FaceMesh:
    """One vertex per distinct (vertex, uv) of a per-corner atlas.

    Parameters
    ----------
    vertices_mm : ndarray of shape (V, 3)
    faces : ndarray of shape (F, 3)
    corner_uv : ndarray of shape (F, 3, 2)
        The atlas's texture coordinate of each face corner (``atlas.npz`` ``uv``).
    region : ndarray of shape (V,), optional
        Region label per vertex; default all -1 (no region).
    """
    faces = np.asarray(faces, np.int64)
    corner_uv = np.asarray(corner_uv, np.float32)
    if corner_uv.shape != faces.shape + (2,):
        raise ValueError(f"corner uv must be {faces.shape + (2,)}, got {corner_uv.shape}")
    key = np.concatenate([faces.reshape(-1, 1).astype(np.float64),
                          corner_uv.reshape(-1, 2).astype(np.float64)], axis=1)
    unique, inverse = np.unique(key, axis=0, return_inverse=True)
    src = unique[:, 0].astype(np.int64)
    labels = np.full(len(vertices_mm), -1, np.int64) if region is None else np.asarray(region, np.int64)
    return FaceMesh(np.asarray(vertices_mm, np.float64)[src], inverse.reshape(faces.shape),
                    unique[:, 1:].astype(np.float32), src, labels[src])


def write_face_mesh(folder, mesh: FaceMesh) -> Path:
    """``folder/mesh.npz`` (never overwritten)."""
    path = Path(folder) / MESH_FILE
    if path.exists():
        raise FileExistsError(f"{path} exists: a face model's mesh is never overwritten")
    np.savez_compressed(path, **{k: getattr(mesh, k) for k in _KEYS})
    return path


def read_face_mesh(folder) -> FaceMesh:
    """The mesh of ``folder/mesh.npz``; ValueError naming what is wrong, nothing half-read."""
    path = Path(folder) / MESH_FILE
    with np.load(path, allow_pickle=False) as z:
        if set(z.files) != set(_KEYS):
            raise ValueError(f"{path}: arrays {sorted(z.files)}, expected {sorted(_KEYS)}")
        arrays = {k: z[k] for k in _KEYS}
    kinds = {"vertices_mm": "f", "faces": "i", "uv": "f", "source_vertex": "i", "region": "i"}
    for k, kind in kinds.items():
        if arrays[k].dtype.kind != kind:
            raise ValueError(f"{path}: {k} is {arrays[k].dtype}, expected {'float' if kind == 'f' else 'integer'}")
    try:
        return FaceMesh(**arrays)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from exc
