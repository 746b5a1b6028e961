"""The analysis of Section 7 over a reflectance database: Tables 1-2 and Figs. 14-16.

- Table 1: mean and variance of sigma_tr per fiber site; sigma_tr_avg.
- Table 2: subjects per Fitzpatrick skin type and gender.
- Fig. 14: sigma_a against sigma_s' per channel, by skin type, gender and age.
- Fig. 15: per region, the PCA ellipse of the Torrance-Sparrow (rho_s, m)
  samples of all subjects pooled.
- Fig. 16: CCA of the regional average parameters (rho_s and m in each
  region: a 2R x N block) against skin type, gender (0 = M, 1 = F) and age,
  with the principal correlations, the direct correlation of each variable,
  and a bootstrap interval for the first.

Subjects lacking a region, or a demographic, are left out of the CCA and
counted in ``excluded``.

References
----------
.. [1] T. Weyrich et al., SIGGRAPH 2006, Sec. 7, Tables 1-2, Figs. 14-16.
"""

from __future__ import annotations

import numpy as np

from skin_model.stats.cca import bootstrap_first, canonical_correlation, direct_correlations
from skin_model.stats.ellipses import pca_ellipse
from skin_model.stats.tables import sigma_tr_average, sigma_tr_table, skin_type_table

__all__ = ["analyse", "regional_matrix"]

CCA_VARIABLES = ("skin_type", "gender", "age_years")


def _rho(params: dict) -> float:
    keys = [k for k in params if k == "rho_s" or k.startswith("rho_s.")]
    return float(np.mean([params[k]["median"] for k in keys])) if keys else np.nan


def regional_matrix(records: list) -> tuple[np.ndarray, np.ndarray, list, list]:
    """(X, Y, subjects, regions): X the regional (rho_s, m) medians, shape (N, 2R), Y the
    variables of :data:`CCA_VARIABLES`, shape (N, 3), over the subjects that have all."""
    regions = sorted({k for r in records for k in r.regions}, key=int)
    xs, ys, who = [], [], []
    for r in records:
        row = []
        for reg in regions:
            p = r.regions.get(reg, {})
            row += [_rho(p), p.get("m", {}).get("median", np.nan)]
        y = [r.skin_type, None if r.gender is None else float(r.gender == "F"), r.age_years]
        if np.all(np.isfinite(row)) and None not in y:
            xs.append(row)
            ys.append(y)
            who.append(r.subject)
    return np.asarray(xs, np.float64), np.asarray(ys, np.float64), who, regions


def analyse(records: list, n_boot: int = 1000, rng=None) -> dict:
    """Every table and figure's numbers (JSON types)."""
    rng = rng if rng is not None else np.random.default_rng(0)
    sites = [r.sigma_tr_sites for r in records if r.sigma_tr_sites]
    table1 = sigma_tr_table(sites) if sites else {}
    avg = sigma_tr_average(sites).tolist() if any("forehead" in s or "cheek" in s
                                                  for s in sites) else None
    demo = [{"subject": r.subject, "skin_type": r.skin_type, "gender": r.gender}
            for r in records if r.skin_type is not None and r.gender is not None]
    fig14 = [{"subject": r.subject, "skin_type": r.skin_type, "gender": r.gender,
              "age_years": r.age_years, "sigma_a": r.sigma_a, "sigma_s_prime": r.sigma_s_prime}
             for r in records if r.sigma_a is not None]
    fig15 = {}
    for reg in sorted({k for r in records for k in r.samples}, key=int):
        pts = [p for r in records for p in r.samples.get(reg, [])]
        try:
            fig15[reg] = pca_ellipse(np.asarray(pts)).to_dict()
        except ValueError:
            continue
    x, y, who, regions = regional_matrix(records)
    fig16 = {"subjects": len(who), "excluded": len(records) - len(who), "regions": regions}
    if len(who) >= 5:
        keep = np.ptp(y, axis=0) > 0
        if keep.any():
            res = canonical_correlation(x, y[:, keep])
            est, lo, hi = bootstrap_first(x, y[:, keep], n_boot=n_boot, rng=rng)
            direct = dict(zip(np.asarray(CCA_VARIABLES)[keep].tolist(),
                              direct_correlations(x, y[:, keep]).tolist()))
            fig16.update(principal=res.correlations.tolist(), first_interval_95=[lo, hi],
                         direct=direct, scores=res.x_scores[:, :2].tolist(), subject_ids=who,
                         variables=np.asarray(CCA_VARIABLES)[keep].tolist())
    return {"subjects": len(records), "table1_sigma_tr": table1, "sigma_tr_avg": avg,
            "table2_skin_types": skin_type_table(demo) if demo else {},
            "fig14_scattering": fig14, "fig15_ellipses": fig15, "fig16_cca": fig16}
