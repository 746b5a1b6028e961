"""Combining the scanner's positions with the photometric normals (Nehab et al. 2005).

Weyrich 2006, Sec. 5.1 uses both halves of Nehab et al. 2005:

1. **Normal correction** (Nehab 2005, Sec. 3): photometric normals are
   precise in their high frequencies but biased at low frequencies (light
   calibration, interreflection, non-Lambertian skin), while the scanner's
   mesh is right at low frequencies.  Both normal fields are Gaussian-
   smoothed over the mesh; at each vertex the rotation that takes the
   smoothed photometric normal onto the smoothed mesh normal is applied to
   the photometric normal.  The result keeps the mesh's low and the
   photometric normals' high frequencies.
2. **Position optimisation** (Nehab 2005, Sec. 4): vertex positions that
   agree with the corrected normals, from one sparse linear least-squares
   problem ``lam E_p + (1 - lam) E_n``.  ``E_p`` is the squared motion of
   each vertex; ``E_n`` the squared projection of every mesh edge
   ``P_j - P_i`` onto the normal ``(N_i + N_j) / |N_i + N_j|`` (which makes
   the edge a tangent; the mid-edge normal is exactly orthogonal to the
   chord of a sphere, so a curved surface is not flattened).  As Nehab does
   for range images (motion along the line of sight), each vertex moves
   along one direction, here its mesh normal: one unknown per vertex, a
   symmetric positive definite (V, V) system with ~7 non-zeros a row,
   solved by preconditioned conjugate gradients.

References
----------
.. [Nehab 2005] D. Nehab, S. Rusinkiewicz, J. Davis, R. Ramamoorthi,
   "Efficiently combining positions and normals for precise 3D geometry",
   ACM TOG 24(3) (SIGGRAPH 2005).
.. [Weyrich 2006] T. Weyrich et al., ACM TOG 25(3), 2006, Sec. 5.1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix, diags
from scipy.sparse.linalg import LinearOperator, cg

from skin_model.geometry.clean import edge_topology
from skin_model.geometry.mesh import Mesh
from skin_model.normals.smooth import normalize, smooth_vertex_values


def rotate_onto(a: np.ndarray, b: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Apply to ``x`` (N, 3) the smallest rotation taking unit ``a`` onto unit ``b`` (Rodrigues)."""
    k = np.cross(a, b)
    s = np.linalg.norm(k, axis=1, keepdims=True)
    c = np.sum(a * b, axis=1, keepdims=True)
    khat = k / np.where(s > 1e-15, s, 1.0)
    kx = np.cross(khat, x)
    kd = np.sum(khat * x, axis=1, keepdims=True)
    return x * c + kx * s + khat * kd * (1.0 - c)


def correct_normals(avg, mesh_normals: np.ndarray, photo_normals: np.ndarray,
                    sigma_edges: float = 4.0) -> np.ndarray:
    """Nehab 2005, Sec. 3: the mesh's low frequencies, the photometric normals' high ones.

    Parameters
    ----------
    avg : csr_matrix of shape (V, V)
        Neighbour averaging (:func:`skin_model.normals.smooth.vertex_adjacency`).
    mesh_normals, photo_normals : ndarray of shape (V, 3)
        Unit normals; NaN photometric normals are replaced by the mesh's.
    sigma_edges : float, default 4
        Width of the Gaussian separating low from high frequencies, in edge
        lengths.

    Returns
    -------
    ndarray of shape (V, 3), unit.
    """
    p = np.where(np.isfinite(photo_normals[:, :1]), photo_normals, mesh_normals)
    s_m = normalize(smooth_vertex_values(avg, mesh_normals, sigma_edges))
    s_p = normalize(smooth_vertex_values(avg, p, sigma_edges))
    ok = np.all(np.isfinite(s_m) & np.isfinite(s_p), axis=1)
    out = mesh_normals.copy()
    out[ok] = rotate_onto(s_p[ok], s_m[ok], p[ok])                       # Nehab 2005, Sec. 3
    return normalize(out)


@dataclass
class RefinedPositions:
    """Result of :func:`refine_positions`.

    Attributes
    ----------
    mesh : Mesh
        The mesh with moved vertices (same faces).
    displacement_mm : ndarray of shape (V,)
        Signed motion along each vertex's mesh normal.
    iterations : int
        Conjugate-gradient iterations.
    converged : bool
    normal_error_before, normal_error_after : float
        rms of the edge-normal projection ``E_n`` per edge, mm.
    """

    mesh: Mesh
    displacement_mm: np.ndarray
    iterations: int
    converged: bool
    normal_error_before: float
    normal_error_after: float


def refine_positions(mesh: Mesh, normals: np.ndarray, lam: float = 0.05,
                     mesh_normals: np.ndarray | None = None, rtol: float = 1e-6,
                     maxiter: int = 2000) -> RefinedPositions:
    """Nehab 2005, Sec. 4: move vertices along their mesh normals to agree with ``normals``.

    Parameters
    ----------
    mesh : Mesh
    normals : ndarray of shape (V, 3)
        Target (corrected) unit normals.
    lam : float, default 0.05
        Weight of the position term (Nehab's lambda); smaller trusts the
        normals more.
    mesh_normals : ndarray of shape (V, 3), optional
        Directions of motion (default: the mesh's vertex normals).
    rtol, maxiter : conjugate-gradient tolerance and iteration cap.
    """
    p0 = np.asarray(mesh.vertices, float)
    V = len(p0)
    m = mesh.vertex_normals() if mesh_normals is None else np.asarray(mesh_normals, float)
    n_t = np.where(np.isfinite(normals[:, :1]), normals, m)
    edges, _, _ = edge_topology(np.asarray(mesh.faces), V)
    i, j = edges[:, 0], edges[:, 1]
    n_e = normalize(n_t[i] + n_t[j])
    n_e = np.where(np.isfinite(n_e[:, :1]), n_e, m[i])
    # residual of edge e: n_e . (p0_j - p0_i) + d_j (n_e . m_j) - d_i (n_e . m_i)   (Nehab 2005, Sec. 4)
    r0 = np.sum(n_e * (p0[j] - p0[i]), axis=1)
    a_j = np.sum(n_e * m[j], axis=1)
    a_i = -np.sum(n_e * m[i], axis=1)
    E = len(edges)
    rows = np.r_[np.arange(E), np.arange(E)]
    A = coo_matrix((np.r_[a_i, a_j], (rows, np.r_[i, j])), shape=(E, V)).tocsr()
    w_n = 1.0 - lam
    H = (w_n * (A.T @ A) + lam * diags(np.ones(V))).tocsr()             # Nehab 2005, Sec. 4
    rhs = -w_n * (A.T @ r0)
    inv_diag = 1.0 / H.diagonal()
    pre = LinearOperator((V, V), matvec=lambda x: inv_diag * x)
    count = [0]

    def tick(_):
        count[0] += 1

    d, info = cg(H, rhs, rtol=rtol, maxiter=maxiter, M=pre, callback=tick)
    p = p0 + d[:, None] * m
    after = r0 + A @ d
    return RefinedPositions(Mesh(p, np.asarray(mesh.faces)), d, count[0], info == 0,
                            float(np.sqrt(np.mean(r0**2))), float(np.sqrt(np.mean(after**2))))
