"""Ground-truth texture maps of a face: albedo with freckles and moles, and
micro-geometry (pores, fine wrinkles) as a height field and its slopes.

Maps are square (T, T) images over the head's UV square (row = v, column =
u; see :mod:`dome_sim.subjects.head`).  A texel spans about 300 mm / T on the
face, so T = 1024 resolves 0.3 mm: pores and fine wrinkles live at a few
texels, well above the 40k-triangle mesh's 1.6 mm but below what it can
carry, which is why the paper needs micro-normals for the highlights.

The micro-geometry is a height field h (mm) whose slopes (dh/du_mm,
dh/dv_mm) perturb the smooth normal: n_micro = normalise(n - s_u t_u - s_v t_v)
with t_u, t_v the unit surface tangents.

References
----------
Weyrich et al. 2006, Sections 5.1 (micro-normals for pores and fine
wrinkles) and 5.2 (albedo maps, freckles and moles in Figs. 1 and 17).
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter, map_coordinates

from dome_sim.subjects.head import PHI_RANGE_DEG, R0_MM, THETA_RANGE_DEG

TEXTURE_SPAN_MM = (np.radians(PHI_RANGE_DEG[1] - PHI_RANGE_DEG[0]) * R0_MM,
                   np.radians(THETA_RANGE_DEG[1] - THETA_RANGE_DEG[0]) * R0_MM)   # (u, v)


def texel_face_xy_mm(size: int) -> np.ndarray:
    """Face coordinates (T, T, 2) of each texel centre, mm (x grows with u, y falls with v)."""
    u = (np.arange(size) + 0.5) / size
    x = np.radians(PHI_RANGE_DEG[0] + u * (PHI_RANGE_DEG[1] - PHI_RANGE_DEG[0])) * R0_MM
    y = np.radians(THETA_RANGE_DEG[1] - u * (THETA_RANGE_DEG[1] - THETA_RANGE_DEG[0])) * R0_MM
    xx, yy = np.meshgrid(x, y)
    return np.stack([xx, yy], axis=-1)


def _smooth_noise(rng: np.random.Generator, size: int, sigma_px: float) -> np.ndarray:
    """Zero-mean, unit-variance smooth noise (T, T)."""
    n = gaussian_filter(rng.normal(size=(size, size)), sigma_px, mode="wrap")
    return n / max(n.std(), 1e-12)


def _spots(rng: np.random.Generator, size: int, count: int, sigma_px: tuple[float, float],
           where: np.ndarray | None = None) -> np.ndarray:
    """Sum (T, T) of ``count`` Gaussian spots of peak 1 with radii drawn in ``sigma_px``."""
    out = np.zeros((size, size))
    if count <= 0:
        return out
    if where is not None:
        p = where.ravel() / where.sum()
        idx = rng.choice(size * size, count, p=p)
        rows, cols = np.divmod(idx, size)
    else:
        rows, cols = rng.integers(0, size, count), rng.integers(0, size, count)
    for r, c, s in zip(rows, cols, rng.uniform(*sigma_px, count)):
        h = int(np.ceil(3 * s))
        r0, r1, c0, c1 = max(r - h, 0), min(r + h + 1, size), max(c - h, 0), min(c + h + 1, size)
        yy, xx = np.mgrid[r0:r1, c0:c1]
        out[r0:r1, c0:c1] = np.maximum(out[r0:r1, c0:c1],
                                       np.exp(-0.5 * ((yy - r) ** 2 + (xx - c) ** 2) / s**2))
    return out


def albedo_map(rng: np.random.Generator, size: int, base_rgb: np.ndarray, labels_tex: np.ndarray,
               n_freckles: int = 250, n_moles: int = 6) -> tuple[np.ndarray, dict]:
    """Diffuse albedo (T, T, 3) in (0, 1) and a record of the spots drawn.

    ``labels_tex`` (T, T) are region labels per texel (lips redder, eyebrows darker).
    """
    alb = np.broadcast_to(np.asarray(base_rgb, float), (size, size, 3)).copy()
    alb *= 1.0 + 0.05 * _smooth_noise(rng, size, size / 40)[..., None]        # blotchiness
    redness = (labels_tex == 8) * 1.0 + (labels_tex == 7) * 0.25
    redness = gaussian_filter(redness, size / 200)
    alb *= 1.0 + redness[..., None] * np.array([0.04, -0.22, -0.16])
    brows = gaussian_filter((labels_tex == 3) * 1.0, size / 300)
    alb *= 1.0 - 0.55 * brows[..., None]
    px_per_mm = size / TEXTURE_SPAN_MM[0]
    freckles = _spots(rng, size, n_freckles, (0.4 * px_per_mm, 1.0 * px_per_mm),
                      where=0.2 + np.isin(labels_tex, (6, 7, 5)))
    alb *= 1.0 - freckles[..., None] * np.array([0.18, 0.25, 0.30])
    moles = _spots(rng, size, n_moles, (1.2 * px_per_mm, 2.2 * px_per_mm))
    alb *= 1.0 - moles[..., None] * np.array([0.55, 0.62, 0.65])
    return np.clip(alb, 0.01, 0.95), {"n_freckles": n_freckles, "n_moles": n_moles}


def micro_height_map(rng: np.random.Generator, size: int, labels_tex: np.ndarray,
                     age_years: float = 30.0) -> np.ndarray:
    """Micro-geometry height field (T, T) in mm: pores, fine wrinkles, fine noise; none on the lips."""
    px_per_mm = size / TEXTURE_SPAN_MM[0]
    texel_mm = 1.0 / px_per_mm
    xy = texel_face_xy_mm(size)
    density = 0.5 + 1.5 * np.isin(labels_tex, (6, 7, 2))                       # pores: nose, cheeks, forehead
    # pores: 0.15-0.3 mm dimples, never narrower than the texels can carry; depth 0.12 x radius
    radius_px = (max(0.15 * px_per_mm, 0.7), max(0.3 * px_per_mm, 1.0))
    rate = density / density.mean() / (12.0 * radius_px[1] ** 2)              # pores per texel
    pores = np.zeros((size, size))
    for sigma_px in radius_px:                                                 # two pore sizes, half each
        impulses = rng.poisson(0.5 * rate).astype(float)
        pores += gaussian_filter(impulses, sigma_px, mode="wrap") * (2 * np.pi * sigma_px**2)
    h = -0.12 * np.mean(radius_px) * texel_mm * pores
    h += 0.03 * texel_mm * _smooth_noise(rng, size, 0.6)
    wrinkle_depth = 0.03 + 0.0015 * max(age_years - 20.0, 0.0)
    forehead = np.exp(-0.5 * ((xy[..., 1] - 50.0) / 10.0) ** 2) * np.exp(-0.5 * (xy[..., 0] / 35.0) ** 2)
    h -= wrinkle_depth * forehead * np.cos(2 * np.pi * xy[..., 1] / 4.5 + 0.3 * _smooth_noise(rng, size, size / 30))
    for side in (-1.0, 1.0):                                                   # crow's feet
        dx, dy = xy[..., 0] - side * 46.0, xy[..., 1] - 18.0
        ang, rad = np.arctan2(dy, side * dx), np.hypot(dx, dy)
        h -= wrinkle_depth * np.cos(ang * 9.0) * np.exp(-0.5 * ((rad - 8.0) / 5.0) ** 2)
    return h * (1.0 - gaussian_filter((labels_tex == 8) * 1.0, 2.0))


def height_slopes(height_mm: np.ndarray) -> np.ndarray:
    """Slopes (T, T, 2) = (dh/du_mm, dh/dv_mm) of a height map over the UV square."""
    size = height_mm.shape[0]
    du_mm, dv_mm = TEXTURE_SPAN_MM[0] / size, TEXTURE_SPAN_MM[1] / size
    g_v, g_u = np.gradient(height_mm)
    return np.stack([g_u / du_mm, g_v / dv_mm], axis=-1)


def sample_texture(tex: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear samples (N, C) of a texture (T, T, C) at ``uv`` (N, 2) in [0, 1]."""
    size = tex.shape[0]
    coords = np.stack([uv[:, 1] * size - 0.5, uv[:, 0] * size - 0.5])
    return np.stack([map_coordinates(tex[..., c], coords, order=1, mode="nearest")
                     for c in range(tex.shape[2])], axis=-1)
