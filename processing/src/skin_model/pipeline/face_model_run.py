"""A session to its face model package: the reflectance pipeline, the subsurface stage, the package.

The one function both ``dome process SESSION`` and the simulated day
(``dome demo``) call, so that the two write the same package:
:func:`skin_model.pipeline.process.process_session` (HDR, lumitexels, albedo
by Eq. 9, Torrance-Sparrow per vertex by Eqs. 12-14, normals, maps), then
:func:`skin_model.pipeline.subsurface.subsurface_stage` (sigma_tr of every
fiber site measured into the session, beside the population average
sigma_tr_avg that Eq. 16 is inverted at), then
:func:`skin_model.model.assemble.write_face_model_package` into
``derivatives/<run>/face_model/``.

References
----------
Weyrich et al. 2006, Sections 5.1-5.4, Eqs. 9, 12-16.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from skin_model.model.assemble import write_face_model_package
from skin_model.pipeline.process import process_session
from skin_model.pipeline.subsurface import subsurface_stage


def process_to_face_model(session_path, progress=print, profile_model: str = "pbd", **options) -> dict:
    """Process one session and write its face model package; returns the summary.

    Parameters
    ----------
    session_path : str or Path, a session folder
    progress : callable, one line of text per stage
    profile_model : {"pbd", "pbd_mc", "dipole"}, the fiber sites' profile fit whose sigma_tr is reported
    **options : passed to :func:`process_session` (scheduler, chunk_vertices, map_size, ...)

    Returns
    -------
    dict : the processing summary plus ``face_model`` (the package folder) and ``subsurface``
        (sigma_tr per measured site and model, sigma_tr used, sigma_a and sigma_s' per channel)
    """
    summary = process_session(session_path, progress=progress, **options)
    derivatives = Path(summary["output"])
    if summary["albedo_median"] is None:
        return {**summary, "face_model": None, "subsurface": None}
    progress("  subsurface: sigma_tr per fiber site, Eq. 16 inverted at sigma_tr_avg")
    subsurface = subsurface_stage(session_path, np.asarray(summary["albedo_median"]), model=profile_model)
    (derivatives / "subsurface.json").write_text(json.dumps(subsurface, indent=2))
    package = write_face_model_package(derivatives, subsurface)
    progress(f"  face model package: {package}")
    return {**summary, "face_model": str(package), "subsurface": subsurface}
