"""Photometric stereo per camera from the lumitexel samples (Weyrich 2006, Sec. 5.1).

For the diffuse part of Eq. 10 the BRDF sample of Eq. 8 obeys::

    f_r cos(theta_i, mesh) = alpha / pi Ft(wi) Ft(wo) (n . wi)

because Eq. 8 divided the radiance by the irradiance computed with the
*mesh* normal.  So ``b = f_r cos(theta_i, mesh) / (Ft(wi) Ft(wo))`` is linear
in ``g = alpha / pi n``: ``b = wi . g``, a 3-unknown least-squares problem
per vertex and camera (one camera's samples share ``wo``, so each camera
gives its own normal map, as in the paper).

Skin is not Lambertian: highlights make some samples too bright, attached
and cast shadows (and registration errors at silhouettes) too dark.
Barsky and Petrou 2001 choose, among four lights, the subset consistent
with a Lambertian surface.  With ~150 lights per camera the same idea is a
robust fit: samples in the specular lobe (half-vector within
``highlight_deg`` of the mesh normal) and the brightest ``trim_high`` and
darkest ``trim_low`` fractions of the rest are set aside, then iteratively reweighted least squares
with Tukey's biweight (scale from the median absolute residual) rejects the
remaining inconsistent samples.  ``Ft`` and the cones are first evaluated
with the mesh normal, then again with the estimate (``n_outer`` rounds).

References
----------
.. [Weyrich 2006] T. Weyrich et al., ACM TOG 25(3), 2006, Sec. 5.1.
.. [Barsky 2001] S. Barsky, M. Petrou, "Colour photometric stereo:
   simultaneous reconstruction of local gradient and colour of rough
   textured surfaces", ICCV 2001 (and PAMI 25(10), 2003).
.. [Woodham 1980] R. Woodham, "Photometric method for determining surface
   orientation from multiple images", Opt. Eng. 19(1), 1980.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from skin_model.brdf.fresnel import ETA_SKIN, fresnel_scalar
from skin_model.select import median_inplace


@dataclass
class PhotometricNormals:
    """Per-camera photometric stereo results; NaN where a camera gave no normal.

    Attributes
    ----------
    normals : ndarray of shape (V, C, 3)
        Unit normal per vertex and camera.
    albedo : ndarray of shape (V, C)
        ``pi |g|``, the Lambertian albedo of the grey samples used.
    view : ndarray of shape (V, C, 3)
        Unit direction to the camera.
    rms : ndarray of shape (V, C)
        Robust residual rms of the kept samples relative to their mean ``b``.
    used : ndarray of shape (V, C), int32
        Samples with non-negligible IRLS weight.
    """

    normals: np.ndarray
    albedo: np.ndarray
    view: np.ndarray
    rms: np.ndarray
    used: np.ndarray

    def blend_weights(self) -> np.ndarray:
        """cos(camera, normal) per vertex and camera (V, C), 0 where no normal (Sec. 5.1)."""
        w = np.einsum("vcj,vcj->vc", np.nan_to_num(self.normals), np.nan_to_num(self.view))
        return np.where(np.isfinite(self.normals[..., 0]), np.clip(w, 0.0, 1.0), 0.0)


@njit(cache=True)
def _ps_fit(n_mesh, r0, r1, r2, wi, wo, fr, s, e, eta, trim_low, trim_high, n_iter, min_samples,
            cos_h_max, cos_max, bb, bx, by, bz, lobe, kx, ky, kz, kb, w, res, tmp):
    """One vertex and camera: robust Lambertian fit with Ft and the cones taken at ``(r0, r1, r2)``.

    Visits only samples ``s:e``; the arrays from ``bb`` on are the vertex's
    scratch buffers (at least ``e - s`` long).  Returns ``(ok, g0, g1, g2,
    rms, used)``; ``ok`` is False where the camera gives no normal.
    """
    cnt = 0
    n_out = 0
    px = py = pz = np.nan
    co = 0.0
    ft_o = 0.0
    for k in range(s, e):                                      # scalar arithmetic: no per-sample arrays
        ix, iy, iz = wi[k, 0], wi[k, 1], wi[k, 2]
        if not (np.isfinite(fr[k]) and np.isfinite(ix)):
            continue
        ox, oy, oz = wo[k, 0], wo[k, 1], wo[k, 2]
        if ox != px or oy != py or oz != pz:                   # one camera's samples share wo: once
            co = r0 * ox + r1 * oy + r2 * oz
            ft_o = 1.0 - fresnel_scalar(min(co, 1.0), eta)
            px, py, pz = ox, oy, oz
        ci = r0 * ix + r1 * iy + r2 * iz
        if ci <= cos_max or co <= cos_max:                     # grazing: Eq. 14's 80 degree rule
            continue
        hx, hy, hz = ix + ox, iy + oy, iz + oz
        in_lobe = (r0 * hx + r1 * hy + r2 * hz) / np.sqrt(hx * hx + hy * hy + hz * hz) > cos_h_max
        ft = (1.0 - fresnel_scalar(min(ci, 1.0), eta)) * ft_o
        bb[cnt] = fr[k] * (n_mesh[0] * ix + n_mesh[1] * iy + n_mesh[2] * iz) / ft   # Eq. 8 over the mesh cosine
        bx[cnt], by[cnt], bz[cnt] = ix, iy, iz
        lobe[cnt] = in_lobe
        n_out += 0 if in_lobe else 1
        cnt += 1
    if n_out >= 2 * min_samples:                               # set the specular lobe aside
        m = 0
        for j in range(cnt):
            if not lobe[j]:
                bb[m], bx[m], by[m], bz[m] = bb[j], bx[j], by[j], bz[j]
                m += 1
        cnt = m
    if cnt < min_samples:
        return False, np.nan, np.nan, np.nan, np.nan, 0.0
    lo, hi = int(trim_low * cnt), cnt - int(trim_high * cnt)   # Barsky 2001: drop shadow / highlight
    if hi - lo < min_samples:
        return False, np.nan, np.nan, np.nan, np.nan, 0.0
    order = np.argsort(bb[:cnt])
    nk = hi - lo
    for j in range(nk):                                        # the kept samples, contiguous, by b
        q = order[lo + j]
        kb[j], kx[j], ky[j], kz[j] = bb[q], bx[q], by[q], bz[q]
        w[j] = 1.0
    g0 = g1 = g2 = np.nan
    rms, used = np.nan, 0
    for it in range(n_iter + 1):
        m00 = m01 = m02 = m11 = m12 = m22 = s0 = s1 = s2 = 0.0
        for j in range(nk):
            x, y, z = kx[j], ky[j], kz[j]
            wj = w[j]
            wb = wj * kb[j]
            s0 += wb * x
            s1 += wb * y
            s2 += wb * z
            m00 += wj * x * x
            m01 += wj * x * y
            m02 += wj * x * z
            m11 += wj * y * y
            m12 += wj * y * z
            m22 += wj * z * z
        c00 = m11 * m22 - m12 * m12                            # Cramer's rule on the symmetric 3x3 system
        c01 = m12 * m02 - m01 * m22
        c02 = m01 * m12 - m11 * m02
        det = m00 * c00 + m01 * c01 + m02 * c02
        tr = m00 + m11 + m22
        if not det > 1e-9 * tr * tr * tr:
            return False, np.nan, np.nan, np.nan, np.nan, 0.0
        c11 = m00 * m22 - m02 * m02
        c12 = m01 * m02 - m00 * m12
        c22 = m00 * m11 - m01 * m01
        g0 = (c00 * s0 + c01 * s1 + c02 * s2) / det
        g1 = (c01 * s0 + c11 * s1 + c12 * s2) / det
        g2 = (c02 * s0 + c12 * s1 + c22 * s2) / det
        if not np.isfinite(g0):
            return False, np.nan, np.nan, np.nan, np.nan, 0.0
        for j in range(nk):
            res[j] = kb[j] - (g0 * kx[j] + g1 * ky[j] + g2 * kz[j])
            tmp[j] = abs(res[j])
        scale = 1.4826 * median_inplace(tmp, nk) + 1e-12
        used, ssq, mean_b = 0, 0.0, 0.0
        for j in range(nk):                                    # Tukey biweight, c = 4.685
            u = res[j] / (4.685 * scale)
            w[j] = (1.0 - u * u) ** 2 if abs(u) < 1.0 else 0.0
            if w[j] > 0.01:
                used += 1
                ssq += res[j] * res[j]
                mean_b += kb[j]
        rms = np.sqrt(ssq / max(used, 1)) / (mean_b / max(used, 1) + 1e-30)
    return True, g0, g1, g2, rms, float(used)


@njit(parallel=True, cache=True, nogil=True)
def ps_kernel(offsets, camera, n_cameras, n, wi, wo, fr, eta, trim_low, trim_high, n_iter, min_samples,
              cos_h_max, cos_max, n_outer, out_n, out_a, out_view, out_rms, out_used):
    """Robust photometric stereo of every ragged lumitexel and camera, in parallel over vertices.

    Parameters
    ----------
    offsets : ndarray of shape (V + 1,) int64, vertex ``v``'s samples ``offsets[v]:offsets[v + 1]``
    camera : ndarray of shape (S,) int64, each sample's camera, non-decreasing within a vertex
    n_cameras : int
    n : ndarray of shape (V, 3), mesh normals (Eq. 8's irradiance and the first ``Ft``)
    wi, wo : ndarray of shape (S, 3)
    fr : ndarray of shape (S,), grey samples; non-finite ones are skipped
    eta, trim_low, trim_high, n_iter, min_samples, cos_h_max, cos_max, n_outer
        As :func:`photometric_normals` (cosines of its angles).
    out_n, out_view : ndarray of shape (V, C, 3); out_a, out_rms : (V, C); out_used : (V, C) int32
        Written where a camera gives a normal (``out_view`` wherever it has a sample).
    """
    V = n.shape[0]
    for v in prange(V):
        j = offsets[v]
        e_v = offsets[v + 1]
        K = e_v - j
        bb, bx, by, bz = np.empty(K), np.empty(K), np.empty(K), np.empty(K)      # scratch, once a vertex
        kb, kx, ky, kz = np.empty(K), np.empty(K), np.empty(K), np.empty(K)
        w, res, tmp = np.empty(K), np.empty(K), np.empty(K)
        lobe = np.empty(K, np.bool_)
        n_mesh = n[v]
        for c in range(n_cameras):
            s = j
            while j < e_v and camera[j] == c:
                j += 1
            e = j
            if e == s:
                continue
            out_view[v, c, 0], out_view[v, c, 1], out_view[v, c, 2] = wo[s, 0], wo[s, 1], wo[s, 2]
            r0, r1, r2 = n_mesh[0], n_mesh[1], n_mesh[2]
            for outer in range(n_outer):                       # re-take Ft and cones at the estimate
                ok, g0, g1, g2, rms, used = _ps_fit(n_mesh, r0, r1, r2, wi, wo, fr, s, e, eta, trim_low,
                                                    trim_high, n_iter, min_samples, cos_h_max, cos_max,
                                                    bb, bx, by, bz, lobe, kx, ky, kz, kb, w, res, tmp)
                norm = np.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
                if not (ok and np.isfinite(norm) and norm > 0.0):
                    break
                r0, r1, r2 = g0 / norm, g1 / norm, g2 / norm
                out_n[v, c, 0], out_n[v, c, 1], out_n[v, c, 2] = r0, r1, r2
                out_a[v, c] = np.pi * norm
                out_rms[v, c] = rms
                out_used[v, c] = int(used)


def camera_starts(slots: list) -> tuple[list, np.ndarray]:
    """Cameras in slot order and the offsets (C + 1,) of their contiguous slot ranges."""
    names, starts = [], []
    for k, (cam, _) in enumerate(slots):
        if not names or names[-1] != cam:
            names.append(cam)
            starts.append(k)
    if len(set(names)) != len(names):
        raise ValueError("lumitexel slots must be grouped by camera (camera-major order)")
    return names, np.asarray(starts + [len(slots)], dtype=np.int64)


def photometric_normals(n, wi, wo, fr, cam_start, eta: float = ETA_SKIN, trim_low: float = 0.1,
                        trim_high: float = 0.2, n_iter: int = 3, min_samples: int = 6,
                        highlight_deg: float = 30.0, max_angle_deg: float = 80.0,
                        n_outer: int = 3) -> PhotometricNormals:
    """Robust Lambertian photometric stereo of every vertex, per camera.

    Parameters
    ----------
    n : array_like of shape (V, 3)
        Mesh normals (for Eq. 8's irradiance and ``Ft``).
    wi, wo : array_like of shape (V, K, 3)
        Light and view directions of each sample (NaN where missing).
    fr : array_like of shape (V, K) or (V, K, C)
        BRDF samples of Eq. 8; colour is averaged to grey.
    cam_start : array_like of shape (C + 1,)
        Slot offsets of each camera (:func:`camera_starts`).
    trim_low, trim_high : float, default 0.1, 0.2
        Fractions of darkest and brightest samples set aside per camera.
    n_iter : int, default 3
        IRLS re-weightings after the first least-squares solve.
    min_samples : int, default 6
        Fewer usable samples leave the camera's normal NaN.
    highlight_deg : float, default 30
        Samples whose half-vector lies within this angle of the mesh normal
        are in the specular lobe (for skin's ``m ~ 0.3`` the lobe of Eq. 12
        has fallen below 1% at 30 degrees) and are set aside, if at least
        ``2 min_samples`` others remain.  0 keeps them all.
    max_angle_deg : float, default 80
        Samples with ``theta_i`` or ``theta_o`` beyond this are not used
        (as in Eq. 14: registration is unreliable at grazing angles).
    n_outer : int, default 3
        Fits in sequence, each taking ``Ft`` and the cones at the previous
        estimate instead of the mesh normal.

    Returns
    -------
    PhotometricNormals
    """
    fr = np.asarray(fr, dtype=np.float64)
    grey = fr.mean(axis=-1) if fr.ndim == 3 else fr
    cam_start = np.asarray(cam_start, dtype=np.int64)
    have = np.isfinite(grey) & np.all(np.isfinite(np.asarray(wi, dtype=np.float64)), axis=-1)
    rows, cols = np.nonzero(have)
    offsets = np.zeros(len(grey) + 1, np.int64)
    np.cumsum(have.sum(axis=1), out=offsets[1:])
    camera = np.searchsorted(cam_start, cols, side="right") - 1
    wi, wo = np.asarray(wi, dtype=np.float64), np.asarray(wo, dtype=np.float64)
    return photometric_normals_ragged(offsets, camera, len(cam_start) - 1, n, wi[rows, cols], wo[rows, cols],
                                      grey[rows, cols], eta, trim_low, trim_high, n_iter, min_samples,
                                      highlight_deg, max_angle_deg, n_outer)


def photometric_normals_ragged(offsets, camera, n_cameras: int, n, wi, wo, fr, eta: float = ETA_SKIN,
                               trim_low: float = 0.1, trim_high: float = 0.2, n_iter: int = 3,
                               min_samples: int = 6, highlight_deg: float = 30.0,
                               max_angle_deg: float = 80.0, n_outer: int = 3) -> PhotometricNormals:
    """:func:`photometric_normals` on ragged lumitexels.

    Parameters
    ----------
    offsets : array_like of shape (V + 1,)
    camera : array_like of shape (S,)
        Camera index of each sample, non-decreasing within a vertex (slot order).
    n_cameras : int
    n : array_like of shape (V, 3)
        Mesh normals.
    wi, wo : array_like of shape (S, 3)
    fr : array_like of shape (S,) or (S, C)
        Samples of Eq. 8; colour is averaged to grey.
    eta, trim_low, trim_high, n_iter, min_samples, highlight_deg, max_angle_deg, n_outer
        As :func:`photometric_normals`.

    Returns
    -------
    PhotometricNormals
    """
    fr = np.asarray(fr, dtype=np.float64)
    grey = sum(fr[:, c] for c in range(fr.shape[1])) / fr.shape[1] if fr.ndim == 2 else fr  # = mean, faster
    n = np.ascontiguousarray(n, dtype=np.float64)
    V, C = len(n), int(n_cameras)
    out = PhotometricNormals(np.full((V, C, 3), np.nan), np.full((V, C), np.nan),
                             np.full((V, C, 3), np.nan), np.full((V, C), np.nan),
                             np.zeros((V, C), np.int32))
    ps_kernel(np.ascontiguousarray(offsets, np.int64), np.ascontiguousarray(camera, np.int64), C, n,
              np.ascontiguousarray(wi, np.float64), np.ascontiguousarray(wo, np.float64),
              np.ascontiguousarray(grey), float(eta), float(trim_low), float(trim_high), int(n_iter),
              int(min_samples), float(np.cos(np.radians(highlight_deg))) if highlight_deg > 0 else 2.0,
              float(np.cos(np.radians(max_angle_deg))), int(max(n_outer, 1)), out.normals, out.albedo,
              out.view, out.rms, out.used)
    return out
