"""Figures 14-16 of Weyrich 2006 as self-contained SVG (no plotting library, no network).

Skin type is encoded by grey level (light = II, black = VI), gender by marker
(square = F, circle = M) and age by marker size, as in the paper.
"""

from __future__ import annotations

from html import escape

import numpy as np

__all__ = ["scatter_svg", "ellipses_svg", "fig14_svg", "fig15_svg", "fig16_svg"]

W, H, PAD = 420, 320, 44


def _grey(skin_type) -> str:
    g = int(round(220 - (int(skin_type or 2) - 2) * 52))      # II light ... VI black
    return f"rgb({g},{g},{g})"


def _axes(lo, hi):
    span = np.where(hi > lo, hi - lo, 1.0)
    return lo - 0.05 * span, hi + 0.05 * span


def _frame(title, xlabel, ylabel, xr, yr) -> list[str]:
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" '
           f'viewBox="0 0 {W} {H}" font-family="sans-serif" font-size="11">',
           f'<rect x="{PAD}" y="{PAD / 2}" width="{W - 1.5 * PAD}" height="{H - 1.5 * PAD}" '
           'fill="white" stroke="#888"/>',
           f'<text x="{W / 2}" y="14" text-anchor="middle">{escape(title)}</text>',
           f'<text x="{W / 2}" y="{H - 6}" text-anchor="middle">{escape(xlabel)}</text>',
           f'<text x="12" y="{H / 2}" transform="rotate(-90 12 {H / 2})" '
           f'text-anchor="middle">{escape(ylabel)}</text>']
    for v, anchor in ((xr[0], "start"), (xr[1], "end")):
        x = PAD if anchor == "start" else W - PAD / 2
        out.append(f'<text x="{x}" y="{H - PAD + 14}" text-anchor="{anchor}">{v:.3g}</text>')
    for v, y in ((yr[0], H - PAD), (yr[1], PAD / 2 + 10)):
        out.append(f'<text x="{PAD - 4}" y="{y}" text-anchor="end">{v:.3g}</text>')
    return out


def _map(xr, yr):
    def f(x, y):
        px = PAD + (x - xr[0]) / (xr[1] - xr[0]) * (W - 1.5 * PAD)
        py = H - PAD - (y - yr[0]) / (yr[1] - yr[0]) * (H - 1.5 * PAD)
        return px, py
    return f


def scatter_svg(points, title, xlabel, ylabel) -> str:
    """points: list of dict(x, y, skin_type, gender, age_years)."""
    if not points:
        return f"<p>{escape(title)}: no data</p>"
    xs = np.array([p["x"] for p in points], float)
    ys = np.array([p["y"] for p in points], float)
    xr, yr = _axes(xs.min(), xs.max()), _axes(ys.min(), ys.max())
    to = _map(xr, yr)
    out = _frame(title, xlabel, ylabel, xr, yr)
    for p in points:
        px, py = to(p["x"], p["y"])
        r = 2.5 + 3.0 * min(max(((p.get("age_years") or 30) - 18) / 50, 0), 1)
        fill = _grey(p.get("skin_type"))
        if p.get("gender") == "F":
            out.append(f'<rect x="{px - r:.1f}" y="{py - r:.1f}" width="{2 * r:.1f}" '
                       f'height="{2 * r:.1f}" fill="{fill}" stroke="black" stroke-width="0.5"/>')
        else:
            out.append(f'<circle cx="{px:.1f}" cy="{py:.1f}" r="{r:.1f}" fill="{fill}" '
                       'stroke="black" stroke-width="0.5"/>')
    return "\n".join(out + ["</svg>"])


def ellipses_svg(ellipses: dict, title="Torrance-Sparrow parameters per region (Fig. 15)") -> str:
    """ellipses: region -> Ellipse.to_dict(); 1-sigma outlines with the region label."""
    if not ellipses:
        return f"<p>{escape(title)}: no data</p>"
    outlines = {}
    for reg, e in ellipses.items():
        t = np.linspace(0, 2 * np.pi, 48)
        circle = np.stack([np.cos(t), np.sin(t)], 1) * np.sqrt(e["variances"])
        outlines[reg] = np.asarray(e["mean"]) + circle @ np.asarray(e["axes"]).T
    allp = np.concatenate(list(outlines.values()))
    xr, yr = _axes(allp[:, 0].min(), allp[:, 0].max()), _axes(allp[:, 1].min(), allp[:, 1].max())
    to = _map(xr, yr)
    out = _frame(title, "rho_s", "m", xr, yr)
    for reg, pts in outlines.items():
        path = " ".join(f"{a:.1f},{b:.1f}" for a, b in (to(*p) for p in pts))
        cx, cy = to(*ellipses[reg]["mean"])
        out.append(f'<polygon points="{path}" fill="none" stroke="#335"/>')
        out.append(f'<text x="{cx:.1f}" y="{cy + 4:.1f}" text-anchor="middle">{escape(reg)}</text>')
    return "\n".join(out + ["</svg>"])


def fig14_svg(points: list, channel: int) -> str:
    ch = "rgb"[channel]
    pts = [dict(x=p["sigma_s_prime"][channel], y=p["sigma_a"][channel], **p) for p in points]
    return scatter_svg(pts, f"sigma_a against sigma_s' ({ch}), Fig. 14", "sigma_s' (1/mm)",
                       "sigma_a (1/mm)")


def fig15_svg(ellipses: dict) -> str:
    return ellipses_svg(ellipses)


def fig16_svg(cca: dict, records_by_id: dict) -> str:
    if "scores" not in cca:
        return "<p>CCA: too few subjects with every region and variable</p>"
    pts = []
    for sid, score in zip(cca["subject_ids"], cca["scores"]):
        a, b = (list(score) + [0.0])[:2]
        r = records_by_id[sid]
        pts.append(dict(x=a, y=b, skin_type=r.skin_type, gender=r.gender, age_years=r.age_years))
    return scatter_svg(pts, "Canonical variates of the BRDF parameters (Fig. 16)",
                       "first canonical variate", "second canonical variate")
