"""The surface reflection of a render: a specular lobe on the micro-normal of the view.

Weyrich 2006, Eq. 6, first line: ``int fs(x_o, omega_o, omega_i) L (N . omega_i)``
for one point source is ``fs E_micro``, with the lobe of the face model's
parameter maps evaluated on the micro-normal:

* ``"ts"``: Torrance-Sparrow, Eqs. 12-13 (:func:`skin_model.brdf.torrance_sparrow`), maps ``rho_s``, ``m``;
* ``"bp"``: Blinn-Phong, Eq. 11 (:func:`skin_model.brdf.blinn_phong`), maps ``rho_s``, ``exponent``;
* ``"uniform-ts"``: Torrance-Sparrow with the spatially uniform fit of the run (Fig. 7, right).

Micro-normals are view dependent (Sec. 5.1: from each camera's highlights).
:func:`view_micro_normals` takes the package's per-camera maps: a render from a
dome camera uses that camera's own map; any other viewpoint blends the two
cameras nearest in direction (seen from the face's centre) with weights
inversely proportional to their angles.  Texels a camera did not see fall
back to the blended micro-normal map, and texels without any micro-normal
(processing saw no highlight there: NaN) to the normal map's normal.

References
----------
.. [Weyrich 2006] T. Weyrich et al., ACM TOG 25(3), 2006, Eqs. 6, 11-13, Sec. 5.1.
"""

from __future__ import annotations

import numpy as np

from skin_model.brdf import blinn_phong, torrance_sparrow

__all__ = ["BRDF_CHOICES", "lobe_parameters", "specular_brdf", "view_micro_normals"]

BRDF_CHOICES = ("ts", "bp", "uniform-ts")
_SAME_VIEW_DEG = 0.5


def view_micro_normals(model, view_dir: np.ndarray, camera_dirs: dict) -> tuple[np.ndarray, dict]:
    """The micro-normal map (H, W, 3) for a view from unit direction ``view_dir`` (3,).

    ``camera_dirs`` maps camera names to unit directions from the face's centre to each camera.
    Returns the map and the weights used per camera (empty: the blended map).
    """
    views = {c: d for c, d in camera_dirs.items() if c in model.micro_normal_views}
    if not views:
        return model.micro_normal, {}
    ang = {c: float(np.degrees(np.arccos(np.clip(np.dot(d, view_dir), -1, 1)))) for c, d in views.items()}
    near = sorted(ang, key=ang.get)[:2]
    if ang[near[0]] < _SAME_VIEW_DEG or len(near) == 1:
        weights = {near[0]: 1.0}
    else:
        inv = np.array([1.0 / ang[c] for c in near])
        weights = dict(zip(near, (inv / inv.sum()).tolist()))
    acc = np.zeros(model.micro_normal.shape)
    wsum = np.zeros(model.micro_normal.shape[:2] + (1,))
    for c, w in weights.items():
        m = model.micro_normal_views[c]
        ok = np.all(np.isfinite(m), axis=-1, keepdims=True)
        acc += np.where(ok, m, 0.0) * w
        wsum += ok * w
    blended = np.where(wsum > 0, acc / np.maximum(wsum, 1e-12), model.micro_normal)
    blended /= np.maximum(np.linalg.norm(blended, axis=-1, keepdims=True), 1e-12)
    return blended.astype(np.float32), weights


def lobe_parameters(model, brdf: str) -> tuple[str, dict]:
    """The lobe (``"ts"`` or ``"bp"``) and its parameter maps or constants for a ``brdf`` choice.

    Raises
    ------
    ValueError
        The package lacks the maps or the uniform fit the choice needs.
    """
    if brdf not in BRDF_CHOICES:
        raise ValueError(f"brdf must be one of {BRDF_CHOICES}, got {brdf!r}")
    if brdf == "uniform-ts":
        u = model.uniform_brdf.get("torrance_sparrow")
        if not u:
            raise ValueError("this face model has no uniform Torrance-Sparrow fit (uniform_brdf in model.json); "
                             "it was written before the package kept one: process the session again")
        return "ts", {"rho_s": float(u["rho_s"]), "m": float(u["m"])}
    name = {"ts": "torrance_sparrow", "bp": "blinn_phong"}[brdf]
    maps = model.brdf if model.brdf_model == name else model.other_brdfs.get(name)
    shape_key = "m" if brdf == "ts" else "exponent"
    if not maps or "rho_s" not in maps or shape_key not in maps:
        have = [model.brdf_model, *model.other_brdfs]
        raise ValueError(f"this face model has no {name} maps (rho_s, {shape_key}); it has {have}")
    return brdf, {"rho_s": maps["rho_s"], shape_key: maps[shape_key]}


def specular_brdf(lobe: str, n: np.ndarray, wi: np.ndarray, wo: np.ndarray, rho_s, shape, eta: float) -> np.ndarray:
    """``fs`` (N,) of the lobe at unit micro-normals ``n``, light ``wi`` and view ``wo`` (N, 3)."""
    rho = np.broadcast_to(np.asarray(rho_s, float), (len(n),))
    shp = np.broadcast_to(np.asarray(shape, float), (len(n),))
    if lobe == "ts":
        return torrance_sparrow(n, wi, wo, rho, shp, eta)      # Weyrich 2006, Eqs. 12-13
    return blinn_phong(n, wi, wo, rho, shp)                    # Weyrich 2006, Eq. 11
