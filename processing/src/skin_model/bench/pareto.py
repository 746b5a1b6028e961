"""The Pareto front of settings measured for time and error, and its plot as a small SVG.

A setting is *dominated* when another is no slower and no less accurate in
every error and strictly better in one; the front is the settings no other
dominates.  Ties (equal time and equal errors) dominate neither way, so
both stay on the front.
"""

from __future__ import annotations

from html import escape

import numpy as np

__all__ = ["pareto_front", "front_svg"]


def pareto_front(times, errors) -> np.ndarray:
    """Boolean mask (N,) of the non-dominated settings.

    Parameters
    ----------
    times : array_like of shape (N,)
        Cost of each setting (seconds); smaller is better.
    errors : array_like of shape (N,) or (N, K)
        One or K errors per setting; smaller is better.  NaN counts as worse
        than any number (a setting without a value cannot win on it).
    """
    t = np.asarray(times, float)
    e = np.asarray(errors, float)
    e = e[:, None] if e.ndim == 1 else e
    if t.ndim != 1 or e.ndim != 2 or len(e) != len(t):
        raise ValueError(f"times (N,) and errors (N,) or (N, K) must agree, got {t.shape} and {e.shape}")
    cost = np.column_stack([t, e])
    cost = np.where(np.isnan(cost), np.inf, cost)
    no_worse = np.all(cost[:, None, :] <= cost[None, :, :], axis=2)       # [j, i]: j no worse than i
    better = np.any(cost[:, None, :] < cost[None, :, :], axis=2)
    dominated = np.any(no_worse & better, axis=0)
    return ~dominated


def front_svg(names, times, errors, on_front, title: str, xlabel: str, ylabel: str,
              width: int = 560, height: int = 380) -> str:
    """Error against time (log axes), the front joined and highlighted, every point labelled."""
    t = np.asarray(times, float)
    e = np.asarray(errors, float)
    good = np.isfinite(t) & np.isfinite(e) & (t > 0) & (e > 0)
    pad_l, pad_r, pad_t, pad_b = 56, 16, 28, 44
    lt, le = np.log10(t[good]), np.log10(e[good])
    x0, x1 = np.floor(lt.min() * 2) / 2, np.ceil(lt.max() * 2) / 2 + 1e-9
    y0, y1 = np.floor(le.min() * 2) / 2, np.ceil(le.max() * 2) / 2 + 1e-9

    def px(v):
        return pad_l + (np.log10(v) - x0) / (x1 - x0) * (width - pad_l - pad_r)

    def py(v):
        return height - pad_b - (np.log10(v) - y0) / (y1 - y0) * (height - pad_t - pad_b)

    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
           f'viewBox="0 0 {width} {height}" font-family="sans-serif" font-size="10">',
           f'<rect width="{width}" height="{height}" fill="white"/>',
           f'<text x="{width / 2}" y="16" text-anchor="middle" font-size="12">{escape(title)}</text>',
           f'<rect x="{pad_l}" y="{pad_t}" width="{width - pad_l - pad_r}" height="{height - pad_t - pad_b}" '
           'fill="none" stroke="black"/>',
           f'<text x="{width / 2}" y="{height - 8}" text-anchor="middle">{escape(xlabel)}</text>',
           f'<text x="14" y="{height / 2}" text-anchor="middle" transform="rotate(-90 14 {height / 2})">'
           f'{escape(ylabel)}</text>']
    for k in range(int(np.floor(x0)), int(np.ceil(x1)) + 1):
        for m in (1, 2, 5):
            v = m * 10.0**k
            if x0 <= np.log10(v) <= x1:
                out.append(f'<line x1="{px(v):.1f}" y1="{height - pad_b}" x2="{px(v):.1f}" '
                           f'y2="{height - pad_b + 4}" stroke="black"/>'
                           f'<text x="{px(v):.1f}" y="{height - pad_b + 14}" text-anchor="middle">{v:g}</text>')
    for k in range(int(np.floor(y0)), int(np.ceil(y1)) + 1):
        for m in (1, 2, 5):
            v = m * 10.0**k
            if y0 <= np.log10(v) <= y1:
                out.append(f'<line x1="{pad_l - 4}" y1="{py(v):.1f}" x2="{pad_l}" y2="{py(v):.1f}" '
                           f'stroke="black"/><text x="{pad_l - 6}" y="{py(v) + 3:.1f}" '
                           f'text-anchor="end">{v:g}</text>')
    front = [i for i in np.argsort(t) if on_front[i] and good[i]]
    if len(front) > 1:
        pts = " ".join(f"{px(t[i]):.1f},{py(e[i]):.1f}" for i in front)
        out.append(f'<polyline points="{pts}" fill="none" stroke="#c0392b" stroke-width="1.5"/>')
    for i in np.nonzero(good)[0]:
        colour, r = ("#c0392b", 4.5) if on_front[i] else ("#7f8c8d", 3.0)
        out.append(f'<circle cx="{px(t[i]):.1f}" cy="{py(e[i]):.1f}" r="{r}" fill="{colour}"/>'
                   f'<text x="{px(t[i]) + 6:.1f}" y="{py(e[i]) - 4:.1f}" fill="{colour}">'
                   f'{escape(str(names[i]))}</text>')
    out.append("</svg>")
    return "\n".join(out) + "\n"
