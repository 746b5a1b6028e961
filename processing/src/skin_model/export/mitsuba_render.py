"""Render an exported Mitsuba scene under one dome camera and LED, in the units of ``dome render``.

This is the outside judge of :mod:`skin_model.render`: it reads only what
:func:`skin_model.export.mitsuba_scene.write_mitsuba_scene` wrote (the XML,
the PLY, the EXR textures, ``export.json``) and lets Mitsuba 3 do the
visibility, shadows and shading.  The sensor can be resampled to another
width: the field of view and the principal point (a fraction of the film in
Mitsuba) are kept, as :func:`skin_model.render.scene.scaled_camera` keeps them.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from skin_model.export.mitsuba_scene import use_mitsuba

__all__ = ["render_mitsuba_view"]


def render_mitsuba_view(folder, camera: str, led: int, width: int | None = None, spp: int = 16,
                        seed: int = 0) -> np.ndarray:
    """The exported face seen by ``camera`` under LED ``led``: (H, W, 3) float64, HDR units of ``camera``.

    Raises
    ------
    KeyError
        The export has no scene for ``led`` or no sensor ``camera``.
    """
    mi = use_mitsuba()
    folder = Path(folder)
    doc = json.loads((folder / "export.json").read_text())
    if str(led) not in doc["scenes"]:
        raise KeyError(f"the Mitsuba export in {folder} has no scene for LED {led} (it has {sorted(doc['scenes'])})")
    if camera not in doc["sensors"]:
        raise KeyError(f"the Mitsuba export in {folder} has no sensor {camera!r} (it has {doc['sensors']})")
    scene = mi.load_file(str(folder / doc["scenes"][str(led)]))
    sensors = scene.sensors()
    if len(sensors) != len(doc["sensors"]):
        raise ValueError(f"{folder}: the scene has {len(sensors)} sensors where export.json names "
                         f"{len(doc['sensors'])}; export the model again")
    sensor = sensors[doc["sensors"].index(camera)]      # Mitsuba keeps the file's order; its XML keeps no ids
    if width is not None:
        params = mi.traverse(sensor)
        w, h = params["film.size"]
        params["film.size"] = mi.ScalarVector2u(int(width), max(1, int(round(h * int(width) / w))))
        params.update()
    image = mi.render(scene, sensor=sensor, spp=int(spp), seed=int(seed))
    return np.array(image, dtype=np.float64)[..., :3] * float(doc["camera_gain"][camera])
