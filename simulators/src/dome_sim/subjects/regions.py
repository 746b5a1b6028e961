"""The paper's 10 face regions and their Torrance-Sparrow parameters.

Weyrich 2006, Section 7 names regions 1 (mustache), 2 (forehead),
3 (eyebrows), 4 (eyelids), 6 (nose), 7 (cheeks), 8 (lips), 9 (chin) and
10 (beard).  Region 5 is shown in Figure 15 but not named in the text; we
take it to be the skin below the eyes (infraorbital), between eyelids and
cheeks, and call it ``under_eye``.  Label 0 is every other vertex (temples,
sides of the head, neck); the paper's regions do not cover the whole face
either.

The (rho_s, m) means and per-subject standard deviations below are this
simulator's choice, not values read off Figure 15; they keep the paper's
orderings: the highest rho_s on nose, eyebrows, eyelids, lips and forehead
(nose and forehead from sebum), the smallest m on the nose, small variance
on forehead, eyelids, nose and cheeks, large variance on lips (the largest),
mustache, eyebrows, chin and beard.

References
----------
Weyrich et al. 2006, Section 7 and Figure 15.
"""

from __future__ import annotations

import numpy as np

REGION_NAMES = {0: "other", 1: "mustache", 2: "forehead", 3: "eyebrows", 4: "eyelids",
                5: "under_eye", 6: "nose", 7: "cheeks", 8: "lips", 9: "chin", 10: "beard"}

# region: (rho_s mean, m mean, rho_s sd, m sd, rho_s-m correlation), Torrance-Sparrow of Eqs. 12-13
REGION_TS = {
    0: (0.26, 0.40, 0.03, 0.03, 0.0),
    1: (0.28, 0.44, 0.07, 0.07, 0.3),
    2: (0.40, 0.35, 0.03, 0.02, -0.2),
    3: (0.42, 0.41, 0.07, 0.07, 0.3),
    4: (0.41, 0.34, 0.03, 0.02, -0.2),
    5: (0.32, 0.36, 0.04, 0.03, 0.0),
    6: (0.48, 0.27, 0.03, 0.02, -0.3),
    7: (0.30, 0.38, 0.03, 0.02, 0.0),
    8: (0.41, 0.33, 0.10, 0.08, 0.5),
    9: (0.31, 0.40, 0.06, 0.06, 0.2),
    10: (0.25, 0.45, 0.07, 0.07, 0.3),
}

# label, then (x_mm, y_mm, half-width, half-height) ellipses in face coordinates; the first hit wins
_REGION_SHAPES = (
    (8, ((0.0, -27.0, 17.0, 8.0),)),
    (6, ((0.0, 8.0, 10.0, 20.0), (-10.0, -3.0, 7.0, 6.0), (10.0, -3.0, 7.0, 6.0))),
    (1, ((0.0, -16.0, 20.0, 5.0),)),
    (3, ((-30.0, 31.0, 17.0, 5.0), (30.0, 31.0, 17.0, 5.0))),
    (4, ((-31.0, 19.0, 12.0, 7.0), (31.0, 19.0, 12.0, 7.0))),
    (5, ((-31.0, 6.0, 13.0, 6.0), (31.0, 6.0, 13.0, 6.0))),
    (2, ((0.0, 55.0, 55.0, 20.0),)),
    (9, ((0.0, -52.0, 20.0, 15.0),)),
    (10, ((-38.0, -45.0, 22.0, 22.0), (38.0, -45.0, 22.0, 22.0))),
    (7, ((-40.0, -8.0, 20.0, 16.0), (40.0, -8.0, 20.0, 16.0))),
)


def region_labels(face_xy_mm: np.ndarray) -> np.ndarray:
    """Region label (V,) int8 in 0..10 of each point given in face coordinates (V, 2), mm."""
    x, y = face_xy_mm[:, 0], face_xy_mm[:, 1]
    labels = np.zeros(len(face_xy_mm), np.int8)
    free = np.ones(len(face_xy_mm), bool)
    for label, shapes in _REGION_SHAPES:
        inside = np.zeros_like(free)
        for x0, y0, a, b in shapes:
            inside |= ((x - x0) / a) ** 2 + ((y - y0) / b) ** 2 <= 1.0
        labels[free & inside] = label
        free &= ~inside
    return labels


def region_means() -> np.ndarray:
    """Default (rho_s, m) per region label, shape (11, 2)."""
    return np.array([REGION_TS[k][:2] for k in range(11)])


def draw_region_ts(rng: np.random.Generator, shift: np.ndarray | None = None) -> np.ndarray:
    """One subject's (rho_s, m) per region (11, 2), drawn around :data:`REGION_TS`.

    ``shift`` (11, 2) or (2,) is added to the means first (skin type, gender, age effects).
    """
    out = np.empty((11, 2))
    for k in range(11):
        rs, m, sr, sm, corr = REGION_TS[k]
        cov = np.array([[sr * sr, corr * sr * sm], [corr * sr * sm, sm * sm]])
        out[k] = rng.multivariate_normal([rs, m], cov)
    if shift is not None:
        out += shift
    out[:, 0] = np.clip(out[:, 0], 0.02, 1.5)
    out[:, 1] = np.clip(out[:, 1], 0.08, 0.8)
    return out
