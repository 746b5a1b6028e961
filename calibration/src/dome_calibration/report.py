"""The QC page: one self-contained HTML file with PNG plots embedded, built from the store alone.

Plots (drawn with OpenCV, encoded as PNG, embedded as data URIs):

* LED residual map: every LED at its direction (azimuth, elevation) coloured by
  its beam-fit residual, flagged LEDs ringed in red;
* drift over days: each LED's on-axis intensity over its first calibrated value;
* response curves: each camera's flat-field bracket means against exposure,
  with the fitted response.
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path

import cv2
import numpy as np

from dome_formats.calibration import LIGHTS
from dome_calibration.drift import DRIFT_THRESHOLD, drift_history
from dome_calibration.radiometry import CameraRadiometry
from dome_calibration.store import calibration_sets, calibration_status, read_cameras_doc, read_qc
from skin_model.io.calibration import LightCalibration

W, H, PAD = 640, 360, 48


def _png_uri(img: np.ndarray) -> str:
    ok, buf = cv2.imencode(".png", img)
    return "data:image/png;base64," + base64.b64encode(buf.tobytes()).decode()


class Plot:
    """A white canvas (H, W, 3) BGR with a data-to-pixel mapping and axis labels."""

    def __init__(self, xlim, ylim, xlabel: str, ylabel: str, title: str):
        self.img = np.full((H, W, 3), 255, np.uint8)
        self.xlim, self.ylim = xlim, ylim
        cv2.rectangle(self.img, (PAD, PAD // 2), (W - PAD // 2, H - PAD), (0, 0, 0), 1)
        self.text(title, (PAD, 16), 0.45)
        self.text(xlabel, (W // 2 - 60, H - 10), 0.4)
        self.text(ylabel, (PAD + 6, PAD // 2 + 16), 0.4, (90, 90, 90))
        for v, (x, y) in ((xlim[0], (PAD, H - PAD + 14)), (xlim[1], (W - PAD - 20, H - PAD + 14)),
                          (ylim[0], (2, H - PAD)), (ylim[1], (2, PAD // 2 + 10))):
            self.text(f"{v:.3g}", (x, y), 0.35)

    def px(self, x, y):
        x = PAD + (np.asarray(x, float) - self.xlim[0]) / (self.xlim[1] - self.xlim[0]) * (W - 1.5 * PAD)
        y = H - PAD - (np.asarray(y, float) - self.ylim[0]) / (self.ylim[1] - self.ylim[0]) * (H - 1.5 * PAD)
        return np.column_stack([x, y]).astype(np.int32)

    def line(self, x, y, colour, thickness=1):
        p = self.px(x, y)
        ok = np.all(np.abs(p) < 10 * W, axis=1)
        if ok.sum() > 1:
            cv2.polylines(self.img, [p[ok]], False, colour, thickness, cv2.LINE_AA)

    def dot(self, x, y, colour, r=4, thickness=-1):
        for p in self.px(x, y):
            cv2.circle(self.img, tuple(int(v) for v in p), r, colour, thickness, cv2.LINE_AA)

    def text(self, s, at, scale=0.4, colour=(0, 0, 0)):
        cv2.putText(self.img, s, at, cv2.FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv2.LINE_AA)


def _colour(v: float, vmax: float):
    """Blue (0) to red (vmax) in BGR."""
    t = float(np.clip(v / vmax, 0, 1))
    return (int(255 * (1 - t)), int(80 * (1 - abs(2 * t - 1))), int(255 * t))


def residual_map(lights: LightCalibration, qc: dict) -> np.ndarray:
    res = {int(k): v for k, v in qc.get("led_residual_rms", {}).items()}
    flagged = {int(l) for l, _ in qc.get("flagged_leds", [])}
    vmax = max(max(res.values(), default=0.01), 0.005)
    p = Plot((-90, 90), (-40, 90), "azimuth (deg)", "elevation (deg)",
             f"LED beam-fit residual rms (red = {vmax:.2%}); flagged ringed")
    for l, pos in lights.positions_mm.items():
        az = np.degrees(np.arctan2(pos[0], pos[2]))
        el = np.degrees(np.arcsin(pos[1] / np.linalg.norm(pos)))
        p.dot([az], [el], _colour(res.get(l, 0.0), vmax), 5)
        if l in flagged:
            p.dot([az], [el], (0, 0, 255), 9, 2)
    return p.img


def drift_plot(sets: list[LightCalibration]) -> np.ndarray:
    times, series = drift_history(sets)
    n = len(times)
    vals = np.array([v for s in series.values() for v in s if np.isfinite(v)] or [1.0])
    lo, hi = min(vals.min(), 1 - 2 * DRIFT_THRESHOLD), max(vals.max(), 1 + 2 * DRIFT_THRESHOLD)
    p = Plot((0, max(n - 1, 1)), (lo, hi), "calibration set (oldest first)", "I / first I",
             f"LED drift over {n} sets (grey: +-{DRIFT_THRESHOLD:.0%}, red: flagged)")
    for band in (1 - DRIFT_THRESHOLD, 1 + DRIFT_THRESHOLD):
        p.line([0, max(n - 1, 1)], [band, band], (160, 160, 160))
    for l, s in series.items():
        colour = (0, 0, 255) if np.nanmax(np.abs(np.asarray(s) - 1)) > DRIFT_THRESHOLD else (180, 120, 40)
        p.line(np.arange(n), s, colour)
        p.dot(np.arange(n), s, colour, 2)
    return p.img


def response_plot(cams: list[dict], curves: dict) -> np.ndarray:
    p = Plot((-4.5, -1), (0, 4200), "log10 exposure (s)", "DN above black",
             "flat-field bracket (dots) and fitted response (lines)")
    for i, c in enumerate(cams):
        if "radiometry" not in c or c["name"] not in curves:
            continue
        radio = CameraRadiometry.from_json(c["radiometry"])
        curve = curves[c["name"]]
        t = np.asarray(curve["exposure_s"])
        y = np.asarray(curve["mean_dn"]).mean(axis=1)
        used = np.asarray(curve["used"])
        colour = tuple(int(v) for v in cv2.applyColorMap(np.uint8([[int(255 * i / max(len(cams) - 1, 1))]]),
                                                         cv2.COLORMAP_JET)[0, 0])
        slope = np.median(y[used][:4] / t[used][:4])
        tt = np.geomspace(t.min(), t.max(), 100)
        p.line(np.log10(tt), np.minimum(radio.response(slope * tt), radio.usable_max_dn), colour)
        p.dot(np.log10(t), y, colour, 2)
    return p.img


def write_report(store_root: Path, out: Path | None = None) -> Path:
    """``<store>/calibration/report-<set>.html`` (or ``out``) for the set in force; returns the path."""
    sets = calibration_sets(store_root)
    if not sets:
        raise FileNotFoundError(f"no calibration set in {store_root}: run `dome calibrate daily`")
    folder = sets[-1]
    qc = read_qc(folder)
    cams = read_cameras_doc(folder)["cameras"]
    lights_all = [LightCalibration.read(s / LIGHTS.name) for s in sets]
    status = calibration_status(store_root)
    rows = "".join(f"<tr><td>{html.escape(s['name'])}</td><td class={'ok' if s['ok'] else 'bad'}>"
                   f"{'PASS' if s['ok'] else 'FAIL'}</td><td>{html.escape('; '.join(s['reasons']))}"
                   + "".join(f"<br><i>warning: {html.escape(w)}</i>" for w in s["warnings"])
                   + "</td></tr>" for s in qc.get("steps", []))
    cam_rows = "".join(f"<tr><td>{c['name']}</td><td>{c.get('reprojection_rms_px', float('nan')):.3f}</td>"
                       f"<td>{c.get('radiometry', {}).get('linearity_error', float('nan')):.2%}</td>"
                       f"<td>{c['saturation']}</td><td>{'yes' if 'colour_matrix' in c else 'no'}</td></tr>"
                       for c in cams)
    failed = sorted(p.name for p in (Path(store_root) / "calibration").iterdir() if p.name.endswith("-failed"))
    figs = [("LED residual map", residual_map(lights_all[-1], qc)), ("Drift over days", drift_plot(lights_all)),
            ("Camera response", response_plot(cams, qc.get("radiometry_qc", {})))]
    body = (f"<h1>Calibration QC: {folder.name}</h1><p class={'ok' if status else 'bad'}>status: "
            f"<b>{status.state}</b> &mdash; {html.escape('; '.join(status.reasons))}</p>"
            f"<h2>Steps</h2><table><tr><th>step</th><th>verdict</th><th>checks</th></tr>{rows}</table>"
            f"<h2>Cameras</h2><table><tr><th>camera</th><th>reprojection rms (px)</th><th>raw non-linearity</th>"
            f"<th>usable max (DN)</th><th>colour matrix</th></tr>{cam_rows}</table>"
            + "".join(f"<h2>{t}</h2><img src='{_png_uri(img)}' alt='{t}'>" for t, img in figs)
            + (f"<h2>Failed runs</h2><p>{', '.join(failed)}</p>" if failed else ""))
    page = ("<!doctype html><html><head><meta charset='utf-8'><title>facedome calibration QC</title>"
            "<style>body{font-family:sans-serif;margin:2em}td,th{border:1px solid #ccc;padding:4px}"
            "table{border-collapse:collapse}.ok{color:#070}.bad{color:#b00}</style></head><body>"
            f"{body}</body></html>")
    out = Path(out) if out else Path(store_root) / "calibration" / f"report-{folder.name}.html"
    out.write_text(page)
    return out
