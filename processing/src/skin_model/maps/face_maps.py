"""The face's texture maps: atlas, baking and EXR files of one processing run.

Weyrich 2006, Sec. 4: per-vertex data "densely interpolated using push-pull
interpolation into texture maps of 2048x2048 resolution".  One EXR per
quantity group, float32, named channels:

========================  ===============================================
``albedo.exr``            ``albedo.R``, ``albedo.G``, ``albedo.B`` (Eq. 9)
``specular.exr``          ``ts.rho_s``, ``ts.m`` (Eq. 12), ``bp.rho_s``,
                          ``bp.exponent`` (Eq. 11), after neighbour filling
``normals.exr``           ``normal.X/Y/Z``: the corrected diffuse normals
``micro_normals.exr``     ``micro.X/Y/Z`` (blended) and ``<camera>.X/Y/Z``
                          per view (Sec. 5.1)
========================  ===============================================

Normals are world-space unit vectors (mm frame of ``data-formats.md``).
``atlas.npz`` holds the per-corner ``uv`` (F, 3, 2) and ``chart`` (F,) so
maps can be re-baked and the mesh textured.

References
----------
.. [Weyrich 2006] T. Weyrich et al., ACM TOG 25(3), 2006, Secs. 4, 5.1-5.3.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from skin_model.geometry.atlas import build_atlas
from skin_model.geometry.mesh import Mesh
from skin_model.maps.bake import bake_vertex_values, rasterize_atlas
from skin_model.maps.exr import write_exr


def write_face_maps(folder, mesh: Mesh, groups: dict, size: int = 2048, attributes=None) -> dict:
    """Build the atlas, bake every group of per-vertex channels and write one EXR per group.

    Parameters
    ----------
    folder : str or Path
        Output folder (exists).
    mesh : Mesh
    groups : dict of str -> dict of str -> ndarray of shape (V,)
        ``{"albedo": {"albedo.R": ..., ...}, ...}``; each group becomes
        ``<group>.exr``.
    size : int, default 2048
    attributes : dict, optional
        Header attributes written into every file.

    Returns
    -------
    dict
        ``files``, ``size``, ``charts``, ``coverage``, ``texels_per_mm``, ``seconds``.
    """
    t0 = time.perf_counter()
    folder = Path(folder)
    atlas = build_atlas(mesh, size=size)
    raster = rasterize_atlas(atlas)
    # uncompressed: zlib took 0.5 s at 100k vertices for a 5 MB saving (docs/performance.md)
    np.savez(folder / "atlas.npz", uv=atlas.uv.astype(np.float32), chart=atlas.chart,
             faces=np.asarray(mesh.faces))
    files = []
    for group, channels in groups.items():
        names = list(channels)
        stack = np.stack([np.asarray(channels[n], dtype=np.float64) for n in names], axis=1)
        image = bake_vertex_values(mesh.faces, raster, stack)
        attrs = {"facedome_quantity": group, "facedome_map_size": str(size), **(attributes or {})}
        write_exr(folder / f"{group}.exr", {n: image[..., k] for k, n in enumerate(names)}, attrs)
        files.append(f"{group}.exr")
    return {"files": files, "size": int(size), "charts": int(atlas.n_charts),
            "coverage": raster.coverage, "texels_per_mm": float(atlas.texels_per_mm),
            "seconds": time.perf_counter() - t0}
