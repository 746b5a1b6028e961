"""A synthetic face with its ground truth: mesh, scan, maps, and export.

``make_face`` assembles the head geometry, the region labels, the
Torrance-Sparrow parameters per region, the albedo and micro-geometry
textures, the subsurface coefficients and (optionally) head motion into a
:class:`FaceSubject`; ``FaceSubject.save_truth`` writes all of it as npz
arrays and a JSON description.

Truth files (``save_truth(directory)``):

- ``subject.json``: parameters, region table, subject averages, units, and the
  scan's defect report;
- ``mesh.npz``: clean ``vertices_mm`` (V, 3), ``faces`` (F, 3), ``uv`` (V, 2),
  ``normals`` (V, 3), ``labels`` (V,), and the scan's ``scan_vertices_mm``,
  ``scan_faces``;
- ``vertex_truth.npz``: ``albedo`` (V, 3), ``rho_s`` (V,), ``m`` (V,),
  ``sigma_tr_per_mm``, ``sigma_a_per_mm``, ``sigma_s_prime_per_mm`` (V, 3),
  ``micro_normals`` (V, 3);
- ``maps.npz``: ``albedo`` (T, T, 3), ``micro_height_mm`` (T, T),
  ``micro_slopes`` (T, T, 2), ``labels`` (T, T), ``rho_s``, ``m`` (T, T),
  ``normal_map`` (T, T, 3) world-space micro-normals at t = 0.

References
----------
Weyrich et al. 2006, Sections 4-5 and 7.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from scipy.ndimage import gaussian_filter, map_coordinates

from dome_sim.subjects import maps, regions, subsurface
from dome_sim.subjects.head import AXES_MM, head_geometry
from dome_sim.subjects.mesh import MeshSubject
from dome_sim.subjects.motion import HeadMotion
from dome_sim.subjects.scanner import ScannedMesh, scan

SIGMA_TR_AVG_PER_MM = (0.5508, 0.9791, 1.5497)     # Weyrich 2006, Section 5.4


@dataclass
class SubjectParams:
    """What distinguishes one synthetic subject; drawn by :mod:`dome_sim.population`."""

    subject_id: str = "S000"
    skin_type: int = 3                     # Fitzpatrick II..VI (I grouped with II)
    gender: str = "M"
    age_years: float = 30.0
    albedo_rgb: tuple[float, float, float] = (0.42, 0.30, 0.24)
    sigma_tr_sites_per_mm: tuple = ((0.5443, 0.9831, 1.5499),        # forehead, cheek, neck: Table 1
                                    (0.5572, 0.9751, 1.5494),
                                    (0.6911, 1.2488, 1.9159))
    region_ts: tuple = tuple(tuple(r) for r in regions.region_means())
    feature_scale: float = 1.0
    axes_mm: tuple[float, float, float] = AXES_MM
    n_freckles: int = 250
    n_moles: int = 6
    eta: float = 1.38


@dataclass
class FaceSubject:
    params: SubjectParams
    mesh: MeshSubject
    labels: np.ndarray
    micro_height_mm: np.ndarray
    sigma_a_per_mm: np.ndarray
    sigma_s_prime_per_mm: np.ndarray
    seed: int
    scan: ScannedMesh = field(repr=False)

    def grid_to_texture(self, values: np.ndarray, size: int) -> np.ndarray:
        """Per-vertex ``values`` (V,) or (V, C) resampled to a (T, T[, C]) texture."""
        rows, cols = self.mesh.grid_shape
        t = (np.arange(size) + 0.5) / size
        rr, cc = np.meshgrid(t * (rows - 1), t * (cols - 1), indexing="ij")
        vals = values.reshape(rows, cols, -1)
        out = np.stack([map_coordinates(vals[..., c], [rr, cc], order=1, mode="nearest")
                        for c in range(vals.shape[-1])], axis=-1)
        return out[..., 0] if values.ndim == 1 else out

    def subject_averages(self) -> dict:
        """Per-subject averages the paper reports: albedo, sigma_tr_avg (forehead, cheek), sigma_a, sigma_s'."""
        alb = self.mesh.albedo[self.labels > 0].mean(axis=0)
        sites = np.asarray(self.params.sigma_tr_sites_per_mm)
        tr_avg = sites[:2].mean(axis=0)
        sa, ss = subsurface.scattering_from_albedo(alb, tr_avg, self.params.eta)
        return {"albedo_avg": alb.tolist(), "sigma_tr_avg_per_mm": tr_avg.tolist(),
                "sigma_a_per_mm": sa.tolist(), "sigma_s_prime_per_mm": ss.tolist()}

    def truth_json(self) -> dict:
        return {"kind": "face", "seed": self.seed, "params": asdict(self.params),
                "regions": {str(k): v for k, v in regions.REGION_NAMES.items()},
                "region_ts_rho_s_m": np.asarray(self.params.region_ts).tolist(),
                "brdf": "alpha/pi Ft Ft + rho_s/pi D G F / (cos_i cos_o), Weyrich 2006 Eqs. 10, 12-13",
                "averages": self.subject_averages(), "scan_defects": self.scan.defects,
                "motion": None if self.mesh.motion is None else asdict(self.mesh.motion),
                "units": {"lengths": "mm", "sigma": "1/mm"},
                "conventions": {"frame": "head centre at origin, face along +z, y up",
                                "uv": "u = (phi - phi_min)/range, v = (theta_max - theta)/range; "
                                      "texture row = v, column = u"},
                "files": ["mesh.npz", "vertex_truth.npz", "maps.npz"]}

    def save_truth(self, directory: str | Path) -> Path:
        """Write the truth files (see the module docstring) into ``directory``; returns it."""
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        m = self.mesh
        size = m.albedo_texture.shape[0]
        np.savez_compressed(d / "mesh.npz", vertices_mm=m.vertices_mm, faces=m.faces, uv=m.uv,
                            normals=m.normals, labels=self.labels,
                            scan_vertices_mm=self.scan.vertices_mm, scan_faces=self.scan.faces)
        np.savez_compressed(d / "vertex_truth.npz", albedo=m.albedo, rho_s=m.rho_s, m=m.m,
                            sigma_tr_per_mm=m.sigma_tr_per_mm, sigma_a_per_mm=self.sigma_a_per_mm,
                            sigma_s_prime_per_mm=self.sigma_s_prime_per_mm,
                            micro_normals=m.micro_normals(m.uv, m.normals, m.tangent_u, m.tangent_v))
        frame = [self.grid_to_texture(a, size) for a in (m.normals, m.tangent_u, m.tangent_v)]
        tex_uv = np.stack(np.meshgrid((np.arange(size) + 0.5) / size, (np.arange(size) + 0.5) / size),
                          axis=-1).reshape(-1, 2)
        normal_map = m.micro_normals(tex_uv, *(f.reshape(-1, 3) for f in frame)).reshape(size, size, 3)
        np.savez_compressed(d / "maps.npz", albedo=m.albedo_texture.astype(np.float32),
                            micro_height_mm=self.micro_height_mm.astype(np.float32),
                            micro_slopes=m.micro_slopes.astype(np.float32),
                            labels=regions.region_labels(maps.texel_face_xy_mm(size).reshape(-1, 2)).reshape(size, size),
                            rho_s=self.grid_to_texture(m.rho_s, size).astype(np.float32),
                            m=self.grid_to_texture(m.m, size).astype(np.float32),
                            normal_map=normal_map.astype(np.float32))
        with open(d / "subject.json", "w") as fh:
            json.dump(self.truth_json(), fh, indent=2)
        return d


def make_face(seed: int = 0, params: SubjectParams | None = None, texture_px: int = 512,
              grid: tuple[int, int] = (126, 161), motion: bool = False) -> FaceSubject:
    """A seeded synthetic face; ``grid`` = (rows, cols) of the mesh (126 x 161 is 40,000 triangles)."""
    p = params or SubjectParams()
    rng = np.random.default_rng([seed, 0xFACE])
    geo = head_geometry(*grid, feature_scale=p.feature_scale, axes_mm=p.axes_mm)
    labels = regions.region_labels(geo.face_xy_mm)
    labels_tex = regions.region_labels(maps.texel_face_xy_mm(texture_px).reshape(-1, 2)).reshape(texture_px, texture_px)
    albedo_tex, _ = maps.albedo_map(rng, texture_px, np.asarray(p.albedo_rgb), labels_tex, p.n_freckles, p.n_moles)
    height = maps.micro_height_map(rng, texture_px, labels_tex, p.age_years)
    ts = np.asarray(p.region_ts, float)[labels]                                  # (V, 2)
    ts = np.stack([gaussian_filter(ts[:, k].reshape(grid), 1.5, mode="nearest").ravel() for k in range(2)], 1)
    ts *= 1.0 + 0.04 * np.stack([gaussian_filter(rng.normal(size=grid), 3.0).ravel() * 3.0 for _ in range(2)], 1)
    albedo_v = maps.sample_texture(albedo_tex, geo.uv)
    sigma_tr = subsurface.site_weights(geo.face_xy_mm) @ np.asarray(p.sigma_tr_sites_per_mm, float)
    sigma_a, sigma_s_prime = subsurface.scattering_from_albedo(albedo_v, sigma_tr, p.eta)
    mesh = MeshSubject(vertices_mm=geo.vertices_mm, faces=geo.faces, uv=geo.uv, albedo=albedo_v,
                       rho_s=np.clip(ts[:, 0], 0.01, None), m=np.clip(ts[:, 1], 0.05, None), eta=p.eta,
                       albedo_texture=albedo_tex, micro_slopes=maps.height_slopes(height),
                       grid_shape=grid, sigma_tr_per_mm=sigma_tr,
                       motion=HeadMotion(seed=seed) if motion else None, name=p.subject_id)
    scanned = scan(geo.vertices_mm, geo.faces, np.random.default_rng([seed, 0x5CA7]))
    return FaceSubject(p, mesh, labels, height, sigma_a, sigma_s_prime, seed, scanned)
