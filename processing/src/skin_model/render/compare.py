"""Renders against the photograph, per face region: the comparison of Weyrich 2006, Fig. 7.

Fig. 7 sets three renders of one face beside the photograph taken under the
same camera and light: the spatially varying Torrance-Sparrow model, the
spatially varying Blinn-Phong model and a spatially uniform Torrance-Sparrow
model.  Here each render is compared with the photograph (the HDR-merged,
radiometrically linear frame of that camera and LED, in the same units) over
the pixels both see, per face region:

* ``bias``: ``sum(render) / sum(photo) - 1`` over the region's pixels (all channels);
* ``rel_rms``: ``sqrt(mean((render - photo)^2)) / mean(photo)``, pixel by pixel;
* ``highlight_rel_rms``: the same over the region's brightest 10 % of photo
  pixels, where the specular lobe decides.

The region of a pixel is the label of the texel it sees (the package's
``regions.exr``, or the mesh's per-vertex labels put on the texel grid by
:func:`region_texture`).

References
----------
.. [Weyrich 2006] T. Weyrich et al., ACM TOG 25(3), 2006, Fig. 7 and Sec. 6.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from skin_model.geometry.atlas import Atlas
from skin_model.maps.bake import rasterize_atlas
from skin_model.render.renderer import render_face

__all__ = ["FIG7_BRDFS", "region_texture", "pixel_regions", "region_errors", "compare_brdfs",
           "write_comparison", "comparison_markdown"]

FIG7_BRDFS = ("ts", "bp", "uniform-ts")
_LABELS = {"ts": "spatially varying Torrance-Sparrow", "bp": "spatially varying Blinn-Phong",
           "uniform-ts": "uniform Torrance-Sparrow"}
HIGHLIGHT_FRACTION = 0.10


def region_texture(mesh, size: int) -> np.ndarray:
    """Per-texel region (size, size) int32 from the mesh's per-vertex labels: the nearest corner's; -1 outside."""
    atlas = Atlas(uv=mesh.uv[mesh.faces].astype(np.float64), chart=np.zeros(len(mesh.faces), np.int64),
                  n_charts=1, texels_per_mm=0.0, size=int(size))
    raster = rasterize_atlas(atlas)
    out = np.full((size, size), -1, np.int32)
    inside = raster.face_id >= 0
    corner = np.argmax(raster.bary[inside], axis=1)
    out[inside] = mesh.region[mesh.faces[raster.face_id[inside], corner]]
    return out


def pixel_regions(uv: np.ndarray, covered: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """Region (H, W) of the texel each covered pixel sees (nearest texel), -1 elsewhere."""
    S_h, S_w = labels.shape
    out = np.full(covered.shape, -1, np.int32)
    u, v = uv[covered, 0], uv[covered, 1]
    col = np.clip((u * S_w).astype(np.int64), 0, S_w - 1)
    row = np.clip((v * S_h).astype(np.int64), 0, S_h - 1)
    out[covered] = labels[row, col]
    return out


def region_errors(image: np.ndarray, photo: np.ndarray, regions: np.ndarray, names: dict,
                  usable: np.ndarray) -> list[dict]:
    """Rows ``{region, pixels, bias, rel_rms, highlight_rel_rms}`` per region present, and ``all``."""
    rows = []
    labels = sorted(int(r) for r in np.unique(regions[usable]) if r >= 0)
    for name, mask in [(names.get(r, str(r)), usable & (regions == r)) for r in labels] + \
            [("all", usable & (regions >= 0))]:
        n = int(mask.sum())
        if n == 0:
            continue
        R, P = image[mask].astype(np.float64), photo[mask].astype(np.float64)
        mean_p = float(P.mean())
        bright = P.mean(axis=1) >= np.quantile(P.mean(axis=1), 1.0 - HIGHLIGHT_FRACTION)
        rows.append({"region": name, "pixels": n,
                     "bias": float(R.sum() / P.sum() - 1.0) if P.sum() > 0 else None,
                     "rel_rms": float(np.sqrt(np.mean((R - P) ** 2)) / mean_p) if mean_p > 0 else None,
                     "highlight_rel_rms": float(np.sqrt(np.mean((R[bright] - P[bright]) ** 2))
                                                / max(float(P[bright].mean()), 1e-300))})
    return rows


def compare_brdfs(model, scene, photo: np.ndarray, labels: np.ndarray, names: dict,
                  brdfs=FIG7_BRDFS) -> dict:
    """Fig. 7: ``scene`` rendered with each BRDF choice and compared with ``photo`` (H, W, 3) per region.

    Parameters
    ----------
    model : FaceModel with a mesh
    scene : RenderScene of the photograph's camera and LED (the size of ``photo``)
    photo : ndarray of shape (H, W, 3), linear HDR, the camera's units; NaN where unusable
    labels : ndarray of int, shape (S, S), region per texel
    names : dict of int -> str

    Returns
    -------
    dict : ``camera``, ``light``, ``rows`` (brdf -> region rows), ``seconds`` (brdf -> s), ``renders``
        (brdf -> Render, not JSON) and ``usable_pixels``.
    """
    if photo.shape[:2] != (scene.camera.height, scene.camera.width):
        raise ValueError(f"the photograph is {photo.shape[:2]}, the scene's camera "
                         f"{(scene.camera.height, scene.camera.width)}: render at the photograph's size")
    out = {"camera": scene.camera.name, "light": scene.lights[0].name, "rows": {}, "seconds": {}, "renders": {}}
    usable = None
    for brdf in brdfs:
        t = time.perf_counter()
        r = render_face(model, scene.with_(brdf=brdf))
        out["seconds"][brdf] = time.perf_counter() - t
        if usable is None:
            usable = r.covered & np.all(np.isfinite(photo), axis=-1)
            regions = pixel_regions(r.uv, r.covered, labels)
        out["rows"][brdf] = region_errors(r.image, photo, regions, names, usable)
        out["renders"][brdf] = r
    out["usable_pixels"] = int(usable.sum())
    return out


def comparison_markdown(result: dict) -> str:
    """The Fig. 7 table as Markdown: one row per region, bias and RMS per BRDF."""
    brdfs = list(result["rows"])
    head = "| region | pixels | " + " | ".join(f"{b} bias | {b} rel. RMS | {b} highlights" for b in brdfs) + " |"
    sep = "| --- | ---: | " + " | ".join("---: | ---: | ---:" for _ in brdfs) + " |"
    by = {b: {r["region"]: r for r in result["rows"][b]} for b in brdfs}
    lines = [f"Camera {result['camera']}, light {result['light']}; " +
             "; ".join(f"{b}: {_LABELS[b]}" for b in brdfs if b in _LABELS) + ".", "", head, sep]
    pct = lambda x: "-" if x is None else f"{100 * x:+.1f} %"  # noqa: E731
    for region in [r["region"] for r in result["rows"][brdfs[0]]]:
        cells = []
        for b in brdfs:
            r = by[b][region]
            cells.append(f"{pct(r['bias'])} | {100 * r['rel_rms']:.1f} % | {100 * r['highlight_rel_rms']:.1f} %")
        lines.append(f"| {region} | {by[brdfs[0]][region]['pixels']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_comparison(folder, result: dict, extra: dict | None = None) -> tuple[Path, Path]:
    """``compare.json`` and ``compare.md`` in ``folder`` (created; files never overwritten)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    js, md = folder / "compare.json", folder / "compare.md"
    for p in (js, md):
        if p.exists():
            raise FileExistsError(f"{p} exists: a comparison is never overwritten; choose another --out")
    doc = {k: v for k, v in result.items() if k != "renders"}
    doc.update(extra or {})
    js.write_text(json.dumps(doc, indent=2))
    md.write_text(comparison_markdown(result))
    return js, md
