"""The report's lens table: each camera's calibrated distortion at the frame corners, against the truth.

The calibrated figure is what processing projects through (``dist`` of the
calibration set's cameras.json, :meth:`skin_model.geometry.camera.PinholeCamera.corner_displacement_px`);
the true one is the simulated lens (:mod:`dome_sim.lens`, ``truth/ground_truth.json``).
The error is the largest difference of the two displacements over the four
corners, in pixels of the session's frame.
"""

from __future__ import annotations

import html

import numpy as np

from skin_model.geometry.camera import PinholeCamera


def lens_rows(calibrated: dict[str, dict], true_cameras: list[dict]) -> list[dict]:
    """Per camera: largest corner displacement calibrated and true (px) and their largest difference."""
    rows = []
    for t in true_cameras:
        if t["name"] not in calibrated:
            continue
        cal = PinholeCamera.from_json(calibrated[t["name"]]).corner_displacement_px()
        f, c = float(t["focal_px"]), ((t["width"] - 1) / 2, (t["height"] - 1) / 2)
        true = PinholeCamera(t["name"], np.array([[f, 0, c[0]], [0, f, c[1]], [0, 0, 1.0]]), np.eye(3),
                             np.zeros(3), t["width"], t["height"], t.get("dist")).corner_displacement_px()
        rows.append({"camera": t["name"], "calibrated_px": float(np.linalg.norm(cal, axis=1).max()),
                     "true_px": float(np.linalg.norm(true, axis=1).max()),
                     "error_px": float(np.linalg.norm(cal - true, axis=1).max()), "width": int(t["width"])})
    return rows


def lens_html(rows: list[dict]) -> str:
    """The table, with the worst error scaled to the 1300 px frame of the paper's cameras."""
    if not rows:
        return ""
    body = "\n".join(f"<tr><td>{html.escape(r['camera'])}</td><td>{r['calibrated_px']:.2f}</td>"
                     f"<td>{r['true_px']:.2f}</td><td>{r['error_px']:.3f}</td></tr>" for r in rows)
    worst = max(r["error_px"] for r in rows)
    width = rows[0]["width"]
    return (f"<h2>Lens distortion at the frame corners</h2><p>Largest displacement by each camera's lens "
            f"at the four corners of its {width} px frame, as calibrated (what processing projects "
            f"through) and as simulated; worst error {worst:.3f} px ({worst * 1300 / width:.2f} px "
            f"scaled to 1300 px).</p><table><tr><th>camera</th><th>calibrated, px</th><th>true, px</th>"
            f"<th>error, px</th></tr>{body}</table>")
