"""The photometric-stereo kernel as it was before issue 12's rewrite: the reference its test compares with.

One (vertex, camera) at a time with per-call arrays, ``np.argsort`` for the
trimming and ``np.median`` for the IRLS scale; the product kernel
(:func:`skin_model.normals.photometric.ps_kernel`) computes the same fit with
per-vertex scratch buffers, a partial selection and the view terms once per
camera.  Only tests import this module.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from skin_model.brdf.fresnel import fresnel_scalar


@njit
def _solve3(m, r):
    """Solve the symmetric 3x3 system ``m g = r`` by Cramer's rule; NaN if near-singular."""
    c00 = m[1, 1] * m[2, 2] - m[1, 2] * m[2, 1]
    c01 = m[1, 2] * m[2, 0] - m[1, 0] * m[2, 2]
    c02 = m[1, 0] * m[2, 1] - m[1, 1] * m[2, 0]
    det = m[0, 0] * c00 + m[0, 1] * c01 + m[0, 2] * c02
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    g = np.full(3, np.nan)
    if not det > 1e-9 * tr * tr * tr:
        return g
    c11 = m[0, 0] * m[2, 2] - m[0, 2] * m[2, 0]
    c12 = m[0, 1] * m[2, 0] - m[0, 0] * m[2, 1]
    c22 = m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0]
    g[0] = (c00 * r[0] + c01 * r[1] + c02 * r[2]) / det
    g[1] = (c01 * r[0] + c11 * r[1] + c12 * r[2]) / det
    g[2] = (c02 * r[0] + c12 * r[1] + c22 * r[2]) / det
    return g


@njit
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit
def _ps_one(n_mesh, nref, wi, wo, fr, s, e, eta, trim_low, trim_high, n_iter, min_samples,
            cos_h_max, cos_max, res_out):
    """One vertex and camera: robust Lambertian fit with Ft and the cones taken at ``nref``.

    Returns ``g`` (3,) (NaN if declined); ``res_out`` gets (rms, used).
    """
    K = e - s
    b = np.empty(K)
    idx = np.empty(K, np.int64)
    in_lobe = np.zeros(K, np.bool_)
    cnt = 0
    n_out = 0
    for k in range(s, e):                                      # scalar arithmetic: no per-sample arrays
        ix, iy, iz = wi[k, 0], wi[k, 1], wi[k, 2]
        if not (np.isfinite(fr[k]) and np.isfinite(ix)):
            continue
        ox, oy, oz = wo[k, 0], wo[k, 1], wo[k, 2]
        ci = nref[0] * ix + nref[1] * iy + nref[2] * iz
        co = nref[0] * ox + nref[1] * oy + nref[2] * oz
        if ci <= cos_max or co <= cos_max:                     # grazing: Eq. 14's 80 degree rule
            continue
        hx, hy, hz = ix + ox, iy + oy, iz + oz
        lobe = (nref[0] * hx + nref[1] * hy + nref[2] * hz) / np.sqrt(hx * hx + hy * hy + hz * hz) > cos_h_max
        ft = (1.0 - fresnel_scalar(min(ci, 1.0), eta)) * (1.0 - fresnel_scalar(min(co, 1.0), eta))
        b[cnt] = fr[k] * (n_mesh[0] * ix + n_mesh[1] * iy + n_mesh[2] * iz) / ft   # Eq. 8 over the mesh cosine
        idx[cnt] = k
        in_lobe[cnt] = lobe
        n_out += 0 if lobe else 1
        cnt += 1
    g = np.full(3, np.nan)
    res_out[0], res_out[1] = np.nan, 0.0
    if n_out >= 2 * min_samples:                               # set the specular lobe aside
        m = 0
        for j in range(cnt):
            if not in_lobe[j]:
                b[m], idx[m] = b[j], idx[j]
                m += 1
        cnt = m
    if cnt < min_samples:
        return g
    order = np.argsort(b[:cnt])                                # Barsky 2001: drop shadow / highlight
    lo, hi = int(trim_low * cnt), cnt - int(trim_high * cnt)
    if hi - lo < min_samples:
        return g
    keep = order[lo:hi]
    nk = hi - lo
    w = np.ones(nk)
    res = np.empty(nk)
    absres = np.empty(nk)
    mat = np.zeros((3, 3))
    r = np.zeros(3)
    for it in range(n_iter + 1):
        m00 = m01 = m02 = m11 = m12 = m22 = r0 = r1 = r2 = 0.0
        for j in range(nk):
            k = idx[keep[j]]
            x, y, z = wi[k, 0], wi[k, 1], wi[k, 2]
            wj = w[j]
            wb = wj * b[keep[j]]
            r0 += wb * x
            r1 += wb * y
            r2 += wb * z
            m00 += wj * x * x
            m01 += wj * x * y
            m02 += wj * x * z
            m11 += wj * y * y
            m12 += wj * y * z
            m22 += wj * z * z
        mat[0, 0], mat[0, 1], mat[0, 2] = m00, m01, m02
        mat[1, 0], mat[1, 1], mat[1, 2] = m01, m11, m12
        mat[2, 0], mat[2, 1], mat[2, 2] = m02, m12, m22
        r[0], r[1], r[2] = r0, r1, r2
        g = _solve3(mat, r)
        if not np.isfinite(g[0]):
            return g
        for j in range(nk):
            k = idx[keep[j]]
            res[j] = b[keep[j]] - (g[0] * wi[k, 0] + g[1] * wi[k, 1] + g[2] * wi[k, 2])
            absres[j] = abs(res[j])
        scale = 1.4826 * np.median(absres) + 1e-12
        used, ssq, mean_b = 0, 0.0, 0.0
        for j in range(nk):                                    # Tukey biweight, c = 4.685
            u = res[j] / (4.685 * scale)
            w[j] = (1.0 - u * u) ** 2 if abs(u) < 1.0 else 0.0
            if w[j] > 0.01:
                used += 1
                ssq += res[j] * res[j]
                mean_b += b[keep[j]]
        res_out[0] = np.sqrt(ssq / max(used, 1)) / (mean_b / max(used, 1) + 1e-30)
        res_out[1] = used
    return g


@njit(parallel=True)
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
        res = np.zeros(2)
        j = offsets[v]
        e_v = offsets[v + 1]
        for c in range(n_cameras):
            s = j
            while j < e_v and camera[j] == c:
                j += 1
            e = j
            if e == s:
                continue
            out_view[v, c, :] = wo[s, :]
            nref = n[v].copy()
            for outer in range(n_outer):                       # re-take Ft and cones at the estimate
                g = _ps_one(n[v], nref, wi, wo, fr, s, e, eta, trim_low, trim_high, n_iter,
                            min_samples, cos_h_max, cos_max, res)
                norm = np.sqrt(_dot(g, g))
                if not (np.isfinite(norm) and norm > 0.0):
                    break
                nref = g / norm
                out_n[v, c, :] = nref
                out_a[v, c] = np.pi * norm
                out_rms[v, c] = res[0]
                out_used[v, c] = int(res[1])
