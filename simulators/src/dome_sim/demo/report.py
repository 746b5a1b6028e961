"""The demo's report: what was captured, what was recovered, against the truth.

Only the simulator knows the truth, so the comparison lives here, not in
processing.  Tolerances shown are the foundation's acceptance figures
(albedo and rho_s within 5 %, m within 10 %).
"""

from __future__ import annotations

import html
import json
from pathlib import Path

import numpy as np

from skin_model.hdr import merge_hdr
from skin_model.io.session import Session
from dome_sim.demo.png import data_uri, tonemap

TOLERANCES = {"albedo": 0.05, "rho_s": 0.05, "m": 0.10}


def compare(summary: dict, truth: dict) -> list[dict]:
    rows = []
    for c, name in enumerate("rgb"):
        rows.append({"quantity": f"albedo ({name})", "true": truth["albedo"][c],
                     "recovered": summary["albedo_median"][c], "tol": TOLERANCES["albedo"]})
    uni = summary["uniform_torrance_sparrow"]
    rows.append({"quantity": "rho_s (uniform fit)", "true": truth["rho_s"], "recovered": uni["rho_s"],
                 "tol": TOLERANCES["rho_s"]})
    rows.append({"quantity": "m (uniform fit)", "true": truth["m"], "recovered": uni["m"],
                 "tol": TOLERANCES["m"]})
    pv = summary["per_vertex_median"]
    if pv["rho_s"] is not None:
        rows.append({"quantity": "rho_s (per-vertex median)", "true": truth["rho_s"],
                     "recovered": pv["rho_s"], "tol": None})
        rows.append({"quantity": "m (per-vertex median)", "true": truth["m"], "recovered": pv["m"],
                     "tol": None})
    for r in rows:
        r["rel_error"] = (r["recovered"] - r["true"]) / r["true"]
        r["pass"] = None if r["tol"] is None else abs(r["rel_error"]) <= r["tol"]
    return rows


def _albedo_view(params: dict, cam_doc: dict, size: int) -> np.ndarray:
    """Splat the per-vertex albedo into a camera's view (nearest vertex per pixel, front-most)."""
    K, R, t = (np.asarray(cam_doc[k], float) for k in ("K", "R", "t_mm"))
    v = params["vertices"] @ R.T + t
    uv = v[:, :2] / v[:, 2:3] * np.diag(K)[:2] + K[:2, 2]
    img = np.zeros((cam_doc["height"], cam_doc["width"], 3))
    depth = np.full(img.shape[:2], np.inf)
    ok = np.all(np.isfinite(params["albedo"]), axis=1)
    for (u, w), z, a in zip(np.rint(uv[ok]).astype(int), v[ok, 2], params["albedo"][ok]):
        for du in (-2, -1, 0, 1, 2):          # icosphere vertices are up to ~2 px apart here
            for dv in (-2, -1, 0, 1, 2):
                x, y = u + du, w + dv
                if 0 <= x < img.shape[1] and 0 <= y < img.shape[0] and z < depth[y, x]:
                    depth[y, x], img[y, x] = z, a
    return (255 * np.clip(img, 0, 1) ** (1 / 2.2)).astype(np.uint8)


def _row_html(r: dict) -> str:
    tol = "" if r["tol"] is None else f"{r['tol']:.0%}"
    if r["pass"] is None:
        verdict, cls = "-", ""
    else:
        verdict, cls = ("pass", "ok") if r["pass"] else ("FAIL", "bad")
    return (f"<tr><td>{html.escape(r['quantity'])}</td><td>{r['true']:.4f}</td>"
            f"<td>{r['recovered']:.4f}</td><td>{r['rel_error']:+.2%}</td><td>{tol}</td>"
            f"<td class='{cls}'>{verdict}</td></tr>")


def _subsurface_html(derivatives: Path, truth: dict) -> str:
    path = derivatives / "subsurface.json"
    if not path.exists():
        return "<h2>Subsurface</h2><p>No fiber measurement in this session.</p>"
    sub = json.loads(path.read_text())
    rows = []
    for site, models in sub["sites"].items():
        skin = truth.get("fiber_skin", {}).get(site, {})
        sa, ssp = np.asarray(skin.get("sigma_a", np.nan)), np.asarray(skin.get("sigma_s_prime", np.nan))
        true_st = np.broadcast_to(np.sqrt(3 * sa * (sa + ssp)), (3,))     # Weyrich 2006, Eq. 15
        rows.append(f"<tr><td>{html.escape(site)}</td><td>truth (Monte Carlo medium)</td>"
                    + "".join(f"<td>{v:.4f}</td>" for v in true_st) + "<td></td>" * 3 + "</tr>")
        for model, st in models.items():
            cells = "".join(f"<td>{v:.4f}</td>" for v in st)
            bias = "".join(f"<td>{(v - t) / t:+.1%}</td>" for v, t in zip(st, true_st))
            rows.append(f"<tr><td>{html.escape(site)}</td><td>{html.escape(model)}</td>{cells}{bias}</tr>")
    truth_row = ""
    derived = "".join(f"<tr><td>{name}</td>" + "".join(f"<td>{v:.4f}</td>" for v in sub[key]) + "</tr>"
                      for name, key in (("alpha_avg", "alpha_avg"), ("sigma_tr used (mm^-1)", "sigma_tr"),
                                        ("sigma_a (mm^-1)", "sigma_a"), ("sigma_s' (mm^-1)", "sigma_s_prime")))
    return f"""<h2>Subsurface</h2>
<p>sigma_tr (mm^-1) at each fiber site from the classic dipole and from photon beam diffusion (pbd), fitted to
R(r) of the simulated head, whose skin profile comes from an independent Monte Carlo transport. The dipole's
low bias is the known limitation of the diffusion dipole (docs/subsurface.md).</p>
<table><tr><th>site</th><th>model</th><th>r</th><th>g</th><th>b</th><th>bias r</th><th>bias g</th><th>bias b</th></tr>
{''.join(rows)}{truth_row}</table>
<p>The face model's spatially uniform scattering parameters come from the average albedo by inverting Eq. 16
at sigma_tr = {sub['sigma_tr_source']} average (Sec. 5.4); this subject's own forehead/cheek mean was
{', '.join(f'{v:.4f}' for v in sub['sigma_tr_subject_forehead_cheek'])} mm^-1 ({sub['model']}).</p>
<table><tr><th></th><th>r</th><th>g</th><th>b</th></tr>{derived}</table>
<p>The complete face model (albedo, normal, micro-normal and BRDF maps as EXR, the modulation texture M of
Eq. 7, subsurface parameters and provenance as JSON) is in <code>{html.escape(str(derivatives / "face_model"))}</code>;
<code>skin_model.model.read_face_model</code> reads it.</p>"""


def write_report(path: Path, session_path: Path, derivatives: Path, subject, rig) -> Path:
    summary = json.loads((derivatives / "summary.json").read_text())
    rows = compare(summary, subject.truth())
    (derivatives / "truth_comparison.json").write_text(json.dumps(rows, indent=2, default=bool))
    session = Session.open(session_path)
    images = []
    cams_doc = {c["name"]: c for c in rig.cameras_json()["cameras"]}
    for cam in session.cameras:
        led = session.leds[len(session.leds) // 3]
        frames, exposures_s = session.exposure_stack(cam, led)
        black, sat = cams_doc[cam]["black_level"], cams_doc[cam]["saturation"]
        long_raw = frames[-1].astype(float)
        sat_overlay = np.where((frames[-1] >= sat).any(axis=-1, keepdims=True),
                               np.array([255, 0, 0]), tonemap(long_raw - black)).astype(np.uint8)
        hdr = merge_hdr(frames, exposures_s, black, sat)
        images.append((cam, led, data_uri(sat_overlay), data_uri(tonemap(hdr))))
    params = dict(np.load(derivatives / "vertex_params.npz"))
    albedo_img = data_uri(_albedo_view(params, cams_doc[session.cameras[0]], rig.cameras[0].width))
    ok_all = all(r["pass"] for r in rows if r["pass"] is not None)
    table = "\n".join(_row_html(r) for r in rows)
    figs = "\n".join(
        f"<figure><img src='{raw}' width=240><img src='{hdr}' width=240><figcaption>{cam}, LED {led}: "
        f"long exposure raw (saturated pixels red) and merged HDR</figcaption></figure>"
        for cam, led, raw, hdr in images)
    t = summary["timings_s"]
    doc = f"""<!doctype html><html><head><meta charset="utf-8"><title>facedome demo report</title>
<style>body{{font-family:sans-serif;max-width:1000px;margin:2em auto}} td,th{{padding:4px 10px;text-align:right}}
td:first-child{{text-align:left}} .ok{{color:#070}} .bad{{color:#b00;font-weight:bold}} figure{{display:inline-block}}</style>
</head><body><h1>facedome demo: simulated capture to fitted model</h1>
<p>Verdict: <b class="{'ok' if ok_all else 'bad'}">{'all recovered parameters within tolerance' if ok_all else 'some parameters outside tolerance'}</b></p>
<p>Session <code>{html.escape(str(session_path))}</code>: {len(session.cameras)} cameras, {len(session.leds)} LEDs,
{len(session.steps)} controller steps. {summary['usable_vertices']} of {summary['vertices']} vertices usable,
median {summary['samples_per_vertex_median']:.0f} BRDF samples per lumitexel.</p>
<h2>Recovered against true parameters</h2>
<table><tr><th>quantity</th><th>true</th><th>recovered</th><th>error</th><th>tolerance</th><th></th></tr>{table}</table>
<p>Albedo is the median over vertices of Eq. 9's stable minimum; rho_s and m come from the spatially uniform
Torrance-Sparrow fit of Eq. 14 over all lumitexels (the per-vertex fits are shown for reference: a single vertex
sees few highlights with {len(session.leds)} LEDs).</p>
<h2>Images</h2>{figs}
<figure><img src="{albedo_img}" width=240><figcaption>recovered per-vertex albedo, seen from {session.cameras[0]}</figcaption></figure>
{_subsurface_html(derivatives, json.loads((session_path / "truth" / "ground_truth.json").read_text()))}
<h2>Timings</h2><p>lumitexels {t['lumitexels_s']:.2f} s, albedo {t['albedo_s']:.2f} s, BRDF fits {t['brdf_s']:.2f} s,
processing total {t['total_s']:.2f} s.</p>
</body></html>"""
    path = Path(path)
    path.write_text(doc)
    return path
