"""Loop subdivision of the cleaned scan, to a target vertex count.

Weyrich 2006, Sec. 5: "The cleaned mesh is refined using Loop-subdivision
[Loop 1987] to obtain a high-resolution mesh with about 700,000 to 900,000
vertices."  One Loop step splits every triangle into four and places

* a new edge vertex at ``3/8 (a + b) + 1/8 (c + d)`` (``c, d`` opposite the
  edge), or at the midpoint ``1/2 (a + b)`` on a boundary edge;
* an old interior vertex of valence ``n`` at ``(1 - n beta) v + beta sum``
  with ``beta = (5/8 - (3/8 + 1/4 cos(2 pi / n))^2) / n`` (Loop 1987);
* an old boundary vertex at ``3/4 v + 1/8 (b0 + b1)`` (its two boundary
  neighbours), the cubic B-spline rule that keeps borders smooth and
  fixed-in-the-limit; corners (more than two boundary edges) stay put.

A full step quadruples the faces, so 40k triangles give 80k, 320k or
1.28M vertices and none of them is in the paper's range.  To reach a
target, :func:`subdivide_to` takes full steps while they stay below the
target, then one *partial* step: the faces of highest priority (default:
the largest) are split 1-to-4 and the split is closed red-green (a face
with two split edges is split fully; a face with one is split in two), so
the mesh stays conforming.  Old vertices move by the Loop rule only where
all their edges were split; elsewhere they stay, a standard compromise of
adaptive Loop schemes that leaves a slight kink at the transition.

Every step is a handful of NumPy passes over the edge list (``np.unique``
of edge keys, ``np.bincount`` sums), O(F log F) in time and O(F) in memory.

References
----------
.. [Loop 1987] C. Loop, "Smooth subdivision surfaces based on triangles",
   MSc thesis, University of Utah, 1987.
.. [Zorin 2000] D. Zorin, P. Schroeder, "Subdivision for modeling and
   animation", SIGGRAPH 2000 course notes (boundary rules).
.. [Weyrich 2006] T. Weyrich et al., ACM TOG 25(3), 2006, Sec. 5.
"""

from __future__ import annotations

import numpy as np

from skin_model.errors import MeshError
from skin_model.geometry.clean import check_mesh, edge_topology, face_areas
from skin_model.geometry.mesh import Mesh


def _sum_at(index: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """``out[index[i]] += values[i]`` for (N, 3) values, via bincount (fast)."""
    return np.stack([np.bincount(index, values[:, k], minlength=n) for k in range(3)], axis=1)


def _loop_points(v: np.ndarray, f: np.ndarray):
    """Loop edge points (E, 3), new positions of old vertices (V, 3), edges, face_edges."""
    V = len(v)
    edges, fe, count = edge_topology(f, V)
    E = len(edges)
    boundary = count == 1
    # opposite corner of half-edge (f, k) is corner k + 2
    opp = _sum_at(fe.ravel(), v[np.roll(f, -2, axis=1).ravel()], E)
    mid = v[edges[:, 0]] + v[edges[:, 1]]
    edge_pts = np.where(boundary[:, None], 0.5 * mid, 0.375 * mid + 0.125 * opp)   # Loop 1987
    ends = edges.ravel()
    valence = np.bincount(ends, minlength=V).astype(np.float64)
    nb_sum = _sum_at(ends, v[edges[:, ::-1].ravel()], V)
    n = np.maximum(valence, 3.0)
    beta = (0.625 - (0.375 + 0.25 * np.cos(2.0 * np.pi / n)) ** 2) / n                # Loop 1987
    new_v = (1.0 - valence * beta)[:, None] * v + beta[:, None] * nb_sum
    b_ends = edges[boundary].ravel()
    b_count = np.bincount(b_ends, minlength=V)
    b_sum = _sum_at(b_ends, v[edges[boundary][:, ::-1].ravel()], V)
    on_b = b_count == 2
    new_v[on_b] = 0.75 * v[on_b] + 0.125 * b_sum[on_b]                                 # boundary rule
    new_v[b_count > 2] = v[b_count > 2]                                                # corners
    return edge_pts, new_v, edges, fe


def loop_step(mesh: Mesh) -> Mesh:
    """One full Loop subdivision step: (V, F) -> (V + E, 4 F)."""
    v, f = np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64)
    edge_pts, new_v, _, fe = _loop_points(v, f)
    m = len(v) + fe                                                     # (F, 3) edge-vertex ids
    a, b, c = f[:, 0], f[:, 1], f[:, 2]
    m0, m1, m2 = m[:, 0], m[:, 1], m[:, 2]                              # on (a,b), (b,c), (c,a)
    faces = np.concatenate([np.stack(t, axis=1) for t in
                            ((a, m0, m2), (b, m1, m0), (c, m2, m1), (m0, m1, m2))])
    return Mesh(np.concatenate([new_v, edge_pts]), faces)


def partial_loop_step(mesh: Mesh, n_new_vertices: int, priority: np.ndarray | None = None) -> Mesh:
    """Split about ``n_new_vertices`` edges: the highest-priority faces 1-to-4, closed red-green.

    Parameters
    ----------
    mesh : Mesh
    n_new_vertices : int
        Edge vertices to insert (the closure may add a few more).
    priority : ndarray of shape (F,), optional
        Faces with larger values are split first; default: face area.
    """
    v, f = np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64)
    edge_pts, new_v, edges, fe = _loop_points(v, f)
    E = len(edges)
    prio = face_areas(v, f) if priority is None else np.asarray(priority, float)
    rank = np.empty(len(f), np.int64)
    rank[np.argsort(-prio, kind="stable")] = np.arange(len(f))
    first_rank = np.full(E, len(f), np.int64)
    np.minimum.at(first_rank, fe.ravel(), np.repeat(rank, 3))
    cutoff = np.sort(first_rank)[min(max(int(n_new_vertices), 0), E) - 1] if n_new_vertices > 0 else -1
    split = first_rank <= cutoff
    while True:                                                          # red-green closure
        n_split = split[fe].sum(axis=1)
        two = n_split == 2
        if not two.any():
            break
        split[fe[two].ravel()] = True
    n_split = split[fe].sum(axis=1)
    # vertices all of whose edges are split move by the Loop vertex rule
    ends = edges.ravel()
    all_split = np.bincount(ends, minlength=len(v)) == np.bincount(ends, np.repeat(split, 2),
                                                                   minlength=len(v))
    pos = np.where(all_split[:, None], new_v, v)
    new_id = np.full(E, -1, np.int64)
    new_id[split] = len(v) + np.arange(int(split.sum()))
    m = new_id[fe]
    a, b, c = f[:, 0], f[:, 1], f[:, 2]
    red = n_split == 3
    out = [f[n_split == 0]]
    r = red
    out += [np.stack(t, axis=1) for t in ((a[r], m[r, 0], m[r, 2]), (b[r], m[r, 1], m[r, 0]),
                                          (c[r], m[r, 2], m[r, 1]), (m[r, 0], m[r, 1], m[r, 2]))]
    for k in range(3):                                                   # green: edge k split
        g = (n_split == 1) & (m[:, k] >= 0)
        p, q, o = f[g, k], f[g, (k + 1) % 3], f[g, (k + 2) % 3]
        out += [np.stack([p, m[g, k], o], axis=1), np.stack([m[g, k], q, o], axis=1)]
    return Mesh(np.concatenate([pos, edge_pts[split]]), np.concatenate(out))


def subdivide_to(mesh: Mesh, target_vertices: int, priority=None, progress=None) -> Mesh:
    """Loop-subdivide until the mesh has about ``target_vertices`` vertices.

    Full steps are taken while the next one stays at or below the target;
    a partial step (see :func:`partial_loop_step`) makes up the rest.

    Parameters
    ----------
    mesh : Mesh
        A cleaned, edge-manifold mesh (:func:`skin_model.geometry.clean.clean_mesh`).
    target_vertices : int
        The paper's meshes have 700,000 to 900,000.
    priority : callable, optional
        ``priority(mesh) -> (F,)`` for the partial step (default: face area).
    progress : callable, optional
        Called with a line of text after every step.

    Returns
    -------
    Mesh
    """
    check_mesh(mesh, "the mesh to subdivide")
    _, _, count = edge_topology(np.asarray(mesh.faces), len(mesh.vertices))
    if np.any(count > 2):
        raise MeshError(f"the mesh has {int(np.sum(count > 2))} non-manifold edges; clean it "
                        f"(skin_model.geometry.clean.clean_mesh) before subdividing")
    while True:
        _, _, count = edge_topology(np.asarray(mesh.faces), len(mesh.vertices))
        n_next = len(mesh.vertices) + len(count)
        if n_next > target_vertices:
            break
        mesh = loop_step(mesh)
        if progress:
            progress(f"Loop step: {len(mesh.vertices)} vertices, {len(mesh.faces)} faces")
    missing = target_vertices - len(mesh.vertices)
    if missing > 0:
        prio = None if priority is None else priority(mesh)
        mesh = partial_loop_step(mesh, missing, prio)
        if progress:
            progress(f"partial Loop step: {len(mesh.vertices)} vertices, {len(mesh.faces)} faces")
    return mesh
