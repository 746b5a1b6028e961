"""Choosing, per face region, the simplest specular model the data support.

The paper fits Blinn-Phong (Eq. 11) and Torrance-Sparrow (Eq. 12) per
lumitexel and compares them, and the spatially uniform Torrance-Sparrow
model, by rendering (Weyrich 2006, Sec. 5.3, Fig. 7).  Without a render,
the same question is asked of the Eq. 14 residuals with a parsimony
penalty: the Bayesian information criterion of a Gaussian error model,

    BIC = N ln(RSS / N) + k ln N,

with ``N`` the samples, ``RSS = sum (rms_v^2 n_v)`` the residual sum of
squares of Eq. 14 and ``k`` the free parameters: 2 for a uniform lobe over
the region, 2 per lumitexel for a per-lumitexel lobe.  The lowest BIC wins;
a difference above 10 is "very strong" evidence (Kass and Raftery 1995),
and the reason is recorded with the numbers behind it.  Every candidate is
scored on the same lumitexels and samples.

References
----------
.. [Weyrich 2006] T. Weyrich et al., ACM TOG 25(3), 2006, Sec. 5.3.
.. [Schwarz 1978] G. Schwarz, "Estimating the dimension of a model",
   Ann. Statist. 6(2), 1978.
.. [Kass 1995] R. Kass, A. Raftery, "Bayes factors", JASA 90(430), 1995.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

STRONG_EVIDENCE = 10.0


def bic(rss: float, n_samples: int, n_params: int) -> float:
    """Bayesian information criterion of a least-squares fit with Gaussian errors."""
    if n_samples <= 0 or not math.isfinite(rss):
        return math.inf
    return n_samples * math.log(max(rss, 1e-300) / n_samples) + n_params * math.log(n_samples)


@dataclass
class Candidate:
    """One model's fit to a region: residual sum of squares, samples, parameters."""

    name: str
    rss: float
    n_samples: int
    n_params: int

    @property
    def bic(self) -> float:
        return bic(self.rss, self.n_samples, self.n_params)

    @property
    def rms(self) -> float:
        return math.sqrt(self.rss / self.n_samples) if self.n_samples else math.nan


@dataclass
class ModelChoice:
    """The chosen model of a region and why."""

    region: str
    chosen: str
    bic: dict
    rms: dict
    n_params: dict
    n_samples: int
    lumitexels: int
    reason: str

    def as_dict(self) -> dict:
        return asdict(self)


def per_lumitexel_candidate(name: str, rms: np.ndarray, n_samples: np.ndarray) -> Candidate:
    """A per-lumitexel model (2 parameters each) from its Eq. 14 rms and sample counts (L,)."""
    rms, n = np.asarray(rms, float), np.asarray(n_samples, float)
    return Candidate(name, float(np.sum(rms**2 * n)), int(n.sum()), 2 * len(rms))


def choose(region: str, candidates: list[Candidate], lumitexels: int) -> ModelChoice:
    """Pick the candidate with the lowest BIC and say why.

    Parameters
    ----------
    region : str
    candidates : list of Candidate
        Scored on the same samples (their ``n_samples`` should agree).
    lumitexels : int
        Lumitexels the candidates were scored on (for the record).
    """
    scored = sorted(candidates, key=lambda c: c.bic)
    best = scored[0]
    if len(scored) > 1 and math.isfinite(scored[1].bic):
        second = scored[1]
        delta = second.bic - best.bic
        strength = "very strong" if delta > STRONG_EVIDENCE else "weak"
        reason = (f"{best.name} has the lowest BIC ({best.bic:.1f}), {delta:.1f} below {second.name} "
                  f"({strength} evidence): rms {best.rms:.4g} with {best.n_params} parameters "
                  f"against {second.rms:.4g} with {second.n_params}, on {best.n_samples} samples of "
                  f"{lumitexels} lumitexels")
    else:
        reason = f"{best.name} is the only model with a finite score"
    return ModelChoice(region, best.name, {c.name: c.bic for c in candidates},
                       {c.name: c.rms for c in candidates},
                       {c.name: c.n_params for c in candidates}, best.n_samples, lumitexels, reason)
