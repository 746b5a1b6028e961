"""Mitsuba 3 as the judge of ``dome render``: the same package, camera and LED through both, compared.

:func:`judge_view` exports the package as a Mitsuba scene (with the lobe's
micro-normals of the view ``dome render`` would use for that camera, so both
read the same maps), renders it with Mitsuba (:mod:`.mitsuba_render`) and
with :func:`skin_model.render.render_face` through the scene ``dome render``
builds (:func:`skin_model.render.scene.scene_for_dome`), and compares them
over the face's inner pixels (those whose eight neighbours are face too: a
silhouette pixel is partly background in Mitsuba's box filter and wholly
face in ``dome render``'s centre sample).  Figures: ``bias`` = sum(dome) /
sum(Mitsuba) - 1, ``rel_rms`` = RMS(dome - Mitsuba) / mean(Mitsuba), and the
median and 95th percentile of the per-pixel ``|dome - Mitsuba| / mean(Mitsuba)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skin_model.export.mitsuba_render import render_mitsuba_view
from skin_model.export.mitsuba_scene import write_mitsuba_scene
from skin_model.render import render_face
from skin_model.render.dome_view import face_centre
from skin_model.render.scene import scene_for_dome
from skin_model.render.specular import view_micro_normals

__all__ = ["Judgement", "inner_pixels", "judge_view"]


@dataclass(frozen=True)
class Judgement:
    """Both renders (H, W, 3), the pixels compared (H, W) and the figures over them."""

    dome: np.ndarray
    mitsuba: np.ndarray
    inner: np.ndarray
    bias: float
    rel_rms: float
    median_abs_rel: float
    p95_abs_rel: float


def inner_pixels(covered: np.ndarray) -> np.ndarray:
    """Face pixels whose 8 neighbours are face too (H, W) bool."""
    c = np.pad(covered, 1)
    h, w = covered.shape
    return np.all([c[1 + dy:1 + dy + h, 1 + dx:1 + dx + w] for dy in (-1, 0, 1) for dx in (-1, 0, 1)], axis=0)


def judge_view(model, cameras: dict, lights, camera: str, led: int, folder, width: int = 128, spp: int = 16,
               subsurface: bool = False, samples: int = 32) -> Judgement:
    """Render ``model`` under ``camera`` and LED ``led`` with both renderers and compare (module docstring).

    ``folder`` (new) receives the Mitsuba export.  ``subsurface`` turns ``dome render``'s dipole
    pass on (``samples`` per texel); the Mitsuba scene's diffuse is always Eq. 10's local term.
    """
    centre = face_centre(model)
    scene = scene_for_dome(cameras, lights, camera, led, centre, width, subsurface=subsurface,
                           subsurface_samples=samples)
    view_dir = cameras[camera].center_mm - centre
    micro, _ = view_micro_normals(model, view_dir / np.linalg.norm(view_dir), scene.camera_dirs)
    write_mitsuba_scene(model, Path(folder), cameras, lights, micro_normal=micro)
    ours = render_face(model, scene)
    theirs = render_mitsuba_view(folder, camera, led, width=scene.camera.width, spp=spp)
    dome = ours.image.astype(np.float64)               # already times the camera's gain
    inner = inner_pixels(ours.covered)
    a, b = dome[inner], theirs[inner]
    per_pixel = np.abs(a - b).mean(axis=1) / b.mean()
    return Judgement(dome, theirs, inner, float(a.sum() / b.sum() - 1),
                     float(np.sqrt(np.mean((a - b) ** 2)) / b.mean()),
                     float(np.median(per_pixel)), float(np.percentile(per_pixel, 95)))
