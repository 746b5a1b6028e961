"""The simulated day's report, Fig. 7: the face model rendered against the session's photograph.

:func:`skin_model.render.session_compare.compare_session` renders the run's
package with spatially varying Torrance-Sparrow, Blinn-Phong and uniform
Torrance-Sparrow under the most frontal camera and an LED 25 degrees from it,
and compares each with the HDR frame per face region.  Processing labels no
regions itself, so here the head's true regions (``truth/face/mesh.npz``) are
put on the package's texels, nearest true vertex per package vertex; nothing
is written into the package.
"""

from __future__ import annotations

import base64
import html
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from skin_model.model import read_face_model
from skin_model.model.face_mesh import FaceMesh
from skin_model.render.compare import region_texture
from skin_model.render.session_compare import compare_session

__all__ = ["true_region_texture", "fig7_html"]


def true_region_texture(model, truth_face: Path) -> np.ndarray:
    """The head's true region of each texel of ``model``'s maps (nearest true vertex), -1 outside."""
    truth = np.load(Path(truth_face) / "mesh.npz")
    nearest = cKDTree(truth["vertices_mm"]).query(model.mesh.vertices_mm)[1]
    m = model.mesh
    labelled = FaceMesh(m.vertices_mm, m.faces, m.uv, m.source_vertex, truth["labels"][nearest])
    return region_texture(labelled, model.shape[0])


def _png_uri(path: Path) -> str:
    return "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def fig7_html(session_path: Path, derivatives: Path, region_names: dict, truth_face: Path) -> str:
    """The report's section: table and images, or a sentence saying why there is none."""
    package = Path(derivatives) / "face_model"
    if not (package / "model.json").exists():
        return "<h2>Renders against the photograph (Fig. 7)</h2><p>No face model package in this run.</p>"
    model = read_face_model(package)
    if model.mesh is None:
        return ("<h2>Renders against the photograph (Fig. 7)</h2><p>The package has no mesh "
                "(face-model/1): not rendered.</p>")
    out = Path(derivatives) / "fig7"
    k = 1
    while out.exists():                       # a report written again keeps the earlier renders
        out, k = Path(derivatives) / f"fig7.{k}", k + 1
    doc = compare_session(session_path, out, package=package, regions=true_region_texture(model, truth_face),
                          region_names=region_names)
    brdfs = list(doc["rows"])
    head = "".join(f"<th>{b} bias</th><th>{b} rel. RMS</th><th>{b} highlights</th>" for b in brdfs)
    by = {b: {r["region"]: r for r in doc["rows"][b]} for b in brdfs}
    body = []
    for region in [r["region"] for r in doc["rows"][brdfs[0]]]:
        cells = "".join(f"<td>{100 * by[b][region]['bias']:+.1f} %</td><td>{100 * by[b][region]['rel_rms']:.1f} %</td>"
                        f"<td>{100 * by[b][region]['highlight_rel_rms']:.1f} %</td>" for b in brdfs)
        body.append(f"<tr><td>{html.escape(str(region))}</td><td>{by[brdfs[0]][region]['pixels']}</td>{cells}</tr>")
    figs = "".join(f"<figure><img src='{_png_uri(out / (name + '.png'))}' width=240><figcaption>{cap}</figcaption>"
                   "</figure>" for name, cap in [("photo", "photograph (HDR)")] +
                   [(f"render_{b}", b) for b in brdfs])
    return (f"<h2>Renders against the photograph (Fig. 7)</h2><p>Camera {html.escape(doc['camera'])}, "
            f"{html.escape(doc['light'])}; ts: spatially varying Torrance-Sparrow, bp: Blinn-Phong, uniform-ts: "
            f"uniform Torrance-Sparrow (docs/rendering.md). Per region: bias of the sum, relative RMS pixel by "
            f"pixel, and over the brightest 10 % of the photograph.</p><table><tr><th>region</th><th>pixels</th>"
            f"{head}</tr>{''.join(body)}</table>{figs}")
