"""A triangle-mesh subject with per-vertex and texture materials: what the
mesh renderer draws.  Faces, calibration targets and test patches are all
``MeshSubject``s.

Materials: diffuse albedo (per vertex, or a texture over UV), the
Torrance-Sparrow rho_s and m per vertex, the index of refraction, and
optionally micro-geometry slopes over UV.  ``diffuse_model`` is ``"fresnel"``
for skin (alpha / pi Ft(wi) Ft(wo), Weyrich 2006, Eq. 10) or ``"lambert"``
for a reflectance standard (rho / pi).  A gridded mesh (``grid_shape``) also
supports the texture-space effects (subsurface blur, interreflection).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dome_sim.subjects.head import grid_faces, grid_spacing_mm, grid_tangents, vertex_normals
from dome_sim.subjects.maps import sample_texture
from dome_sim.subjects.motion import HeadMotion


@dataclass
class MeshSubject:
    """Geometry (V vertices, F faces) and materials; lengths in mm.

    Attributes
    ----------
    vertices_mm : ndarray of shape (V, 3)
    faces : ndarray of shape (F, 3), counter-clockwise from outside
    uv : ndarray of shape (V, 2)
    albedo : ndarray of shape (V, 3), per-vertex diffuse albedo
    rho_s, m : ndarray of shape (V,)
    albedo_texture : ndarray of shape (T, T, 3) or None, overrides ``albedo`` per pixel
    micro_slopes : ndarray of shape (T, T, 2) or None, (dh/du_mm, dh/dv_mm)
    grid_shape : (rows, cols) or None
    sigma_tr_per_mm : ndarray of shape (V, 3) or None
    """

    vertices_mm: np.ndarray
    faces: np.ndarray
    uv: np.ndarray
    albedo: np.ndarray
    rho_s: np.ndarray
    m: np.ndarray
    eta: float = 1.38
    diffuse_model: str = "fresnel"
    albedo_texture: np.ndarray | None = None
    micro_slopes: np.ndarray | None = None
    grid_shape: tuple[int, int] | None = None
    sigma_tr_per_mm: np.ndarray | None = None
    motion: HeadMotion | None = None
    name: str = "mesh"
    normals: np.ndarray = field(init=False)
    tangent_u: np.ndarray = field(init=False)
    tangent_v: np.ndarray = field(init=False)

    def __post_init__(self):
        if self.diffuse_model not in ("fresnel", "lambert"):
            raise ValueError(f"diffuse_model must be 'fresnel' or 'lambert', not {self.diffuse_model!r}")
        self.normals = vertex_normals(self.vertices_mm, self.faces)
        if self.grid_shape is not None:
            self.tangent_u, self.tangent_v = grid_tangents(self.vertices_mm, self.grid_shape)
        else:
            ref = np.where(np.abs(self.normals[:, :1]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
            tu = ref - np.sum(ref * self.normals, axis=1, keepdims=True) * self.normals
            self.tangent_u = tu / np.linalg.norm(tu, axis=1, keepdims=True)
            self.tangent_v = np.cross(self.normals, self.tangent_u)

    @property
    def n_triangles(self) -> int:
        return len(self.faces)

    def grid_spacing_mm(self) -> tuple[float, float]:
        """Median vertex spacing along u and v of a gridded mesh, mm."""
        if self.grid_shape is None:
            raise ValueError(f"{self.name} is not a gridded mesh: texture-space effects need one")
        return grid_spacing_mm(self.vertices_mm, self.grid_shape)

    def micro_normals(self, uv: np.ndarray, normals: np.ndarray, t_u: np.ndarray,
                      t_v: np.ndarray) -> np.ndarray:
        """Micro-normals (N, 3) at ``uv`` (N, 2) from smooth normals and tangents (N, 3)."""
        if self.micro_slopes is None:
            return normals
        s = sample_texture(self.micro_slopes, uv)
        n = normals - s[:, :1] * t_u - s[:, 1:] * t_v
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    def posed(self, t_s: float | None) -> tuple[np.ndarray, np.ndarray]:
        """Vertices (V, 3) and normals (V, 3) at time ``t_s`` (unmoved when no motion or ``t_s`` is None)."""
        if self.motion is None or t_s is None:
            return self.vertices_mm, self.normals
        return self.motion.apply(self.vertices_mm, t_s, self.normals)


def plane_patch(size_mm: float = 200.0, n: int = 41, albedo=(0.8, 0.8, 0.8), rho_s: float = 0.0,
                m: float = 0.3, centre_mm=(0.0, 0.0, 0.0), diffuse_model: str = "lambert",
                name: str = "plane") -> MeshSubject:
    """A flat square (``n`` x ``n`` vertices) facing +z, centred at ``centre_mm``."""
    s = np.linspace(-size_mm / 2, size_mm / 2, n)
    xx, yy = np.meshgrid(s, s[::-1])
    verts = np.stack([xx, yy, np.zeros_like(xx)], axis=-1).reshape(-1, 3) + np.asarray(centre_mm, float)
    uu, vv = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    nv = n * n
    return MeshSubject(vertices_mm=verts, faces=grid_faces(n, n),
                       uv=np.stack([uu, vv], axis=-1).reshape(-1, 2),
                       albedo=np.tile(np.asarray(albedo, float), (nv, 1)),
                       rho_s=np.full(nv, rho_s), m=np.full(nv, m), diffuse_model=diffuse_model,
                       grid_shape=(n, n), name=name)


def fluorilon_patch(reflectance: float = 0.99, size_mm: float = 260.0) -> MeshSubject:
    """The daily calibration's Lambertian standard as a mesh at the head position."""
    return plane_patch(size_mm, 33, (reflectance,) * 3, diffuse_model="lambert", name="fluorilon")
