"""The population report: ``analysis.json`` and a self-contained ``report.html``."""

from __future__ import annotations

import json
import os
import shutil
from html import escape
from pathlib import Path

from skin_model.stats.figures import fig14_svg, fig15_svg, fig16_svg

__all__ = ["write_stats_report"]

_ROMAN = {2: "I-II", 3: "III", 4: "IV", 5: "V", 6: "VI"}


def _table1(t1: dict, avg) -> str:
    rows = "".join(
        f"<tr><td>{escape(site)}</td><td>{d['n']}</td>"
        + "".join(f"<td>{m:.4f}</td><td>{v:.4f}</td>" for m, v in zip(d["mean"], d["var"]))
        + "</tr>" for site, d in t1.items())
    tail = ("" if avg is None else
            "<p>sigma_tr_avg (forehead and cheek): " + ", ".join(f"{v:.4f}" for v in avg) + " mm^-1</p>")
    return ("<table><tr><th>site</th><th>n</th><th>red mean</th><th>var</th><th>green mean</th>"
            f"<th>var</th><th>blue mean</th><th>var</th></tr>{rows}</table>{tail}")


def _table2(t2: dict) -> str:
    rows = "".join(f"<tr><td>{_ROMAN.get(int(t), t)}</td><td>{c['M']} / {c['F']}</td></tr>"
                   for t, c in t2.items())
    return f"<table><tr><th>skin type</th><th>subjects (M / F)</th></tr>{rows}</table>"


def _cca(c: dict) -> str:
    if "principal" not in c:
        return f"<p>{c['subjects']} subjects with every region and variable: too few for CCA.</p>"
    lo, hi = c["first_interval_95"]
    direct = ", ".join(f"{escape(k)} {v:.3f}" for k, v in c["direct"].items())
    return (f"<p>Over {c['subjects']} subjects ({c['excluded']} left out for a missing region or "
            f"variable), regions {', '.join(c['regions'])}: principal correlations "
            + ", ".join(f"{v:.3f}" for v in c["principal"])
            + f" (the first's 95 % bootstrap interval {lo:.3f}-{hi:.3f}); direct correlations "
              f"{direct}.</p>")


def write_stats_report(folder, result: dict, records: list) -> Path:
    """Write ``analysis.json`` and ``report.html`` into a new ``folder``."""
    folder = Path(folder)
    if folder.exists():
        raise FileExistsError(f"{folder} exists: a report is never overwritten")
    tmp = folder.with_name(f".{folder.name}.partial-{os.getpid()}")
    tmp.mkdir(parents=True)
    try:
        with open(tmp / "analysis.json", "w", encoding="utf-8") as f:
            json.dump(result, f, indent=1)
        by_id = {r.subject: r for r in records}
        figs14 = "".join(fig14_svg(result["fig14_scattering"], c) for c in range(3))
        html = f"""<!doctype html><html><head><meta charset="utf-8">
<title>facedome population statistics</title>
<style>body{{font-family:sans-serif;margin:2em;max-width:1400px}}table{{border-collapse:collapse}}
td,th{{border:1px solid #ccc;padding:3px 8px;text-align:right}}svg{{margin:4px}}</style></head><body>
<h1>Population statistics ({result['subjects']} subjects)</h1>
<p>Weyrich et al. 2006, Section 7. Subjects are pseudonymous codes.</p>
<h2>Table 1: sigma_tr per site (mm^-1)</h2>{_table1(result['table1_sigma_tr'], result['sigma_tr_avg'])}
<h2>Table 2: subjects per skin type</h2>{_table2(result['table2_skin_types'])}
<h2>Figure 14: absorption against reduced scattering</h2>{figs14}
<h2>Figure 15: Torrance-Sparrow parameters per region</h2>{fig15_svg(result['fig15_ellipses'])}
<h2>Figure 16: canonical correlation analysis</h2>{_cca(result['fig16_cca'])}
{fig16_svg(result['fig16_cca'], by_id)}
</body></html>"""
        (tmp / "report.html").write_text(html, encoding="utf-8")
        os.rename(tmp, folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return folder
