"""The structured-light scanner's view of a subject: the clean mesh with the
defects a real scan leaves.

The paper's operators crop the scan, fix non-manifold issues and degenerate
triangles, and Loop-subdivide it, which also removes noise (Section 5).  The
simulated scan carries each of those defects on purpose, in a known place, so
that processing's mesh clean-up can be tested against a report of what was
planted:

- noise: Gaussian displacement along the normal (``noise_mm``) and a smaller
  one in the tangent plane;
- degenerate triangles: zero-area faces with a repeated vertex, and vertices
  that coincide with a neighbour (so their faces have zero area);
- a small hole: faces removed within ``hole_radius_mm`` of a point beside the
  nose, where the projectors' light grazes;
- a non-manifold edge: a fin triangle on an interior edge, so that edge is
  shared by three faces.

References
----------
Weyrich et al. 2006, Section 5 (scanner output, about 40,000 triangles,
cleaned by hand).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dome_sim.subjects.head import vertex_normals


@dataclass
class ScannedMesh:
    """A scan: vertices (V', 3) mm, faces (F', 3), and a report of the planted defects."""

    vertices_mm: np.ndarray
    faces: np.ndarray
    defects: dict = field(default_factory=dict)


def scan(vertices_mm: np.ndarray, faces: np.ndarray, rng: np.random.Generator,
         noise_mm: float = 0.12, n_degenerate: int = 4, n_coincident: int = 2,
         hole_centre_mm: tuple[float, float, float] | None = None, hole_radius_mm: float = 3.0,
         n_fins: int = 1) -> ScannedMesh:
    """The scanner's mesh of the clean surface ``vertices_mm`` (V, 3), ``faces`` (F, 3)."""
    v = vertices_mm.copy()
    n = vertex_normals(vertices_mm, faces)
    v += n * rng.normal(0.0, noise_mm, (len(v), 1))
    v += rng.normal(0.0, noise_mm / 3.0, v.shape)
    f = faces.copy()
    report: dict = {"noise_mm": noise_mm}

    front = np.flatnonzero(vertices_mm[:, 2] > 0.6 * vertices_mm[:, 2].max())
    if hole_centre_mm is None:                       # beside the nose: the projectors graze there
        tip = vertices_mm[np.argmax(vertices_mm[:, 2])]
        hole_centre_mm = (tip[0] + 14.0, tip[1] + 6.0, tip[2] - 14.0)
        hole_centre_mm = tuple(vertices_mm[np.argmin(np.linalg.norm(vertices_mm - np.asarray(hole_centre_mm), axis=1))])
    centroids = vertices_mm[f].mean(axis=1)
    in_hole = np.linalg.norm(centroids - np.asarray(hole_centre_mm), axis=1) < hole_radius_mm
    report["hole"] = {"centre_mm": [float(x) for x in hole_centre_mm], "radius_mm": hole_radius_mm,
                      "faces_removed": int(in_hole.sum())}
    f = f[~in_hole]

    coincident = []
    for k in rng.choice(len(f), n_coincident, replace=False):
        a, b = int(f[k, 0]), int(f[k, 1])
        v[b] = v[a]                                   # two vertices at one point: zero-area faces
        coincident.append([a, b])
    report["coincident_vertices"] = coincident

    picks = rng.choice(len(f), n_degenerate, replace=False)
    degenerate = np.stack([f[picks, 0], f[picks, 1], f[picks, 1]], axis=1)
    report["degenerate_faces"] = list(range(len(f), len(f) + n_degenerate))
    f = np.concatenate([f, degenerate])

    fins, new_vertices = [], []
    for a in rng.choice(front, n_fins, replace=False):
        touching = np.flatnonzero(np.any(f[: len(faces)] == a, axis=1))
        tri = f[touching[0]]
        b = int(tri[(list(tri).index(a) + 1) % 3])
        apex = 0.5 * (v[a] + v[b]) + 2.0 * n[a]
        new_vertices.append(apex)
        fins.append({"edge": [int(a), b], "face": len(f) + len(fins), "apex_vertex": len(v) + len(fins)})
    if fins:
        base = len(v)
        v = np.concatenate([v, np.asarray(new_vertices)])
        fin_faces = np.array([[fin["edge"][1], fin["edge"][0], base + i] for i, fin in enumerate(fins)])
        f = np.concatenate([f, fin_faces])
    report["non_manifold_fins"] = fins
    return ScannedMesh(v, f.astype(np.int64), report)
