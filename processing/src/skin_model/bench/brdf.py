"""``dome bench brdf``: the closed-form 1-D fit against per-lumitexel SLSQP.

Both fitters minimise the same Eq. 14 (Weyrich 2006) under the same bounds
on the same synthetic lumitexels (known ``rho_s, m``, noise, missing
samples), in the same run. Two SciPy peers are timed:

* ``slsqp``: the paper's procedure, ``scipy.optimize.minimize(method=
  "SLSQP")`` over ``(rho_s, m)`` with the lobe evaluated from the sample
  directions at every call (vectorised NumPy);
* ``slsqp_pre``: the same, with every ``(rho_s, m)``-independent factor
  precomputed once per lumitexel, so the objective is three array
  operations. This separates the gain of precomputation from the gain of
  the closed-form ``rho_s`` and the 1-D search.

Both start at ``m = 0.3`` with ``rho_s`` the least-squares value there.
SciPy runs on a subset (``--scipy-lumitexels``) to keep the bench short;
errors are compared on that subset only, and the output says so. numba
compilation is excluded (one warm-up call first), ours is the median of
three runs, SciPy is timed once; the thread count is printed.
``--against REV`` adds an earlier commit's ``fit_brdf`` timed beside today's
on the same inputs (:mod:`skin_model.bench.against`).

References
----------
.. [Weyrich 2006] T. Weyrich et al., "Analysis of Human Faces using a
   Measurement-Based Skin Reflectance Model", ACM TOG 25(3), 2006.
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

FACE_LUMITEXELS = 800_000
M_START = 0.3


def add_arguments(parser) -> None:
    """Add the bench's options to an argparse parser."""
    parser.add_argument("--lumitexels", type=int, default=2000, help="lumitexels to fit (default 2000)")
    parser.add_argument("--samples", type=int, default=900, help="samples per lumitexel (default 900)")
    parser.add_argument("--seed", type=int, default=0, help="random seed of the synthetic data")
    parser.add_argument("--scipy-lumitexels", type=int, default=200,
                        help="lumitexels given to the SciPy peers (default 200, a subset)")
    parser.add_argument("--against", metavar="REV", default=None,
                        help="also time REV's fit_brdf (a git revision of this checkout) beside today's, each "
                             "in its own process on the same inputs, alternating, and print the paired ratio")
    parser.add_argument("--against-rounds", type=int, default=3,
                        help="alternating rounds of --against (default 3; each times 3 calls per tree)")


def _ts_numpy(n, wi, wo, eta):
    """Torrance-Sparrow factors ``(A, t)`` of one lumitexel, plain NumPy (peer code)."""
    from ..brdf.fresnel import fresnel_reflectance

    cos_i = wi @ n
    cos_o = wo @ n
    h = wi + wo
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    cos_d = np.clip(h @ n, 1e-12, 1.0)
    cos_h = np.clip(np.einsum("kc,kc->k", wo, h), 1e-12, 1.0)
    g = np.minimum(1.0, np.minimum(2 * cos_d * cos_o / cos_h, 2 * cos_d * cos_i / cos_h))
    p = g * fresnel_reflectance(cos_h, eta) / (np.pi * cos_d**4 * cos_i * cos_o)
    return p * cos_i, (1.0 - cos_d**2) / cos_d**2


def _slsqp(n, wi, wo, fs, eta, cos_max, precompute):
    """Per-lumitexel SLSQP of Eq. 14; returns ``(rho_s, m)`` of shape (V,)."""
    from scipy.optimize import minimize

    rho = np.full(len(fs), np.nan)
    m = np.full(len(fs), np.nan)
    for v in range(len(fs)):
        cos_i, cos_o = wi[v] @ n[v], wo[v] @ n[v]
        keep = np.isfinite(fs[v]) & (cos_i >= cos_max) & (cos_o >= cos_max)  # Eq. 14 weight
        wi_v, wo_v = wi[v][keep], wo[v][keep]
        y = fs[v][keep] * cos_i[keep]
        a_pre, t_pre = _ts_numpy(n[v], wi_v, wo_v, eta)

        def model(p, a_pre=a_pre, t_pre=t_pre, wi_v=wi_v, wo_v=wo_v, nv=n[v]):
            a, t = (a_pre, t_pre) if precompute else _ts_numpy(nv, wi_v, wo_v, eta)
            return p[0] * a * np.exp(-t / p[1] ** 2) / p[1] ** 2

        def error(p, y=y):
            return np.sqrt(np.mean((y - model(p)) ** 2))  # Weyrich 2006, Eq. 14

        unit = model((1.0, M_START))
        start = (max(float(y @ unit / (unit @ unit)), 0.0), M_START)
        res = minimize(error, start, method="SLSQP", bounds=[(0.0, None), (0.01, 2.0)])
        rho[v], m[v] = res.x
    return rho, m


def _errors(rho, m, truth_rho, truth_m):
    """Per-lumitexel relative parameter error ``sqrt((e_rho^2 + e_m^2) / 2)``."""
    e_rho = rho / truth_rho - 1.0
    e_m = m / truth_m - 1.0
    return np.sqrt(0.5 * (e_rho**2 + e_m**2)), np.abs(e_rho), np.abs(e_m)


def run(args) -> dict:
    """Run the benchmark; print a table and return the figures as a dict."""
    import numba

    from ..fit import fit_brdf
    from .synthetic import make_lumitexels

    eta, cos_max = 1.38, np.cos(np.radians(80.0))
    data = make_lumitexels(args.lumitexels, args.samples, rng=args.seed)
    fit_brdf(data.n[:4], data.wi[:4], data.wo[:4], data.fs[:4])  # warm-up: compile / load cache
    times = []
    for _ in range(3):  # median of three runs: the machine may be shared
        t0 = time.perf_counter()
        ours = fit_brdf(data.n, data.wi, data.wo, data.fs, eta=eta)
        times.append(time.perf_counter() - t0)
    t_ours = float(np.median(times))
    rate = args.lumitexels / t_ours

    sub = slice(0, min(args.scipy_lumitexels, args.lumitexels))
    n_sub = sub.stop
    peers = {}
    for name, pre in (("slsqp", False), ("slsqp_pre", True)):
        t0 = time.perf_counter()
        rho, m = _slsqp(data.n[sub], data.wi[sub], data.wo[sub], data.fs[sub], eta, cos_max, pre)
        peers[name] = (time.perf_counter() - t0) / n_sub, rho, m

    truth = data.rho_s[sub], data.shape_param[sub]
    e_ours, er_ours, em_ours = _errors(ours.rho_s[sub], ours.m[sub], *truth)
    rows = [("fit_brdf (numba)", t_ours / args.lumitexels, er_ours, em_ours, e_ours)]
    for name, (t_per, rho, m) in peers.items():
        rows.append((name, t_per, *_errors(rho, m, *truth)[1:], _errors(rho, m, *truth)[0]))

    def med(x):
        return float(np.nanmedian(x))

    t_scipy, e_scipy = peers["slsqp"][0], _errors(peers["slsqp"][1], peers["slsqp"][2], *truth)[0]
    e_pre = _errors(peers["slsqp_pre"][1], peers["slsqp_pre"][2], *truth)[0]
    result = {
        "lumitexels": args.lumitexels,
        "samples": args.samples,
        "scipy_lumitexels": n_sub,
        "threads": numba.get_num_threads(),
        "cpu_count": os.cpu_count(),
        "seconds_ours": t_ours,
        "lumitexels_per_s": rate,
        "implied_s_for_800k": FACE_LUMITEXELS / rate,
        "scipy_s_per_lumitexel": t_scipy,
        "scipy_pre_s_per_lumitexel": peers["slsqp_pre"][0],
        "speedup_vs_scipy": t_scipy * rate,
        "speedup_vs_scipy_precomputed": peers["slsqp_pre"][0] * rate,
        "error_ours": med(e_ours),
        "error_scipy": med(e_scipy),
        "error_ratio_vs_scipy": med(e_ours) / med(e_scipy),
        "error_ratio_vs_scipy_precomputed": med(e_ours) / med(e_pre),
        "status_counts": ours.counts(),
    }
    out = sys.stderr if getattr(args, "json", False) else sys.stdout
    print(f"BRDF fit bench: {args.lumitexels} synthetic lumitexels x {args.samples} samples, "
          f"Torrance-Sparrow, numba threads {result['threads']} of {result['cpu_count']} CPUs", file=out)
    print(f"SciPy peers timed and compared on the first {n_sub} lumitexels only (a subset).", file=out)
    print(f"{'method':<18}{'ms/lumitexel':>13}{'med |drho|/rho':>16}{'med |dm|/m':>12}{'med err':>10}", file=out)
    for name, t_per, er, em, e in rows:
        print(f"{name:<18}{1e3 * t_per:>13.4f}{med(er):>16.4f}{med(em):>12.4f}{med(e):>10.4f}", file=out)
    print(f"speedup vs slsqp {result['speedup_vs_scipy']:.0f}x, vs slsqp_pre "
          f"{result['speedup_vs_scipy_precomputed']:.0f}x; error ratio (ours/slsqp) "
          f"{result['error_ratio_vs_scipy']:.3f}; {rate:.0f} lumitexels/s, "
          f"{result['implied_s_for_800k']:.0f} s for {FACE_LUMITEXELS:,} lumitexels", file=out)
    if getattr(args, "against", None):
        result["against"] = _against(args, data, eta, out)
    return result


def _against(args, data, eta, out) -> dict:
    """``--against REV``: REV's fitter and today's, paired (:mod:`skin_model.bench.against`)."""
    from .against import paired

    pair = paired(args.against, data, eta, rounds=args.against_rounds)
    print(f"against {pair['rev']} ({pair['commit'][:10]}), {pair['rounds']} alternating rounds in fresh processes: "
          f"{pair['lumitexels_per_s_rev']:.0f} -> {pair['lumitexels_per_s_today']:.0f} lumitexels/s, "
          f"today {pair['speedup_vs_rev']:.2f}x REV in wall time, {pair['speedup_vs_rev_cpu']:.2f}x in CPU time; "
          f"rho_s differs by at most {pair['rho_s_max_rel_diff']:.1e} (relative)", file=out)
    return pair
