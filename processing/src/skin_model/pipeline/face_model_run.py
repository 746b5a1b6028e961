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

import datetime as dt
import json
import shutil
from pathlib import Path

import numpy as np

from skin_model.model.assemble import write_face_model_package
from skin_model.pipeline.process import PIPELINE, process_session
from skin_model.pipeline.run_folder import PARTIAL_SUFFIX, clear_stale_partials, commit, session_lock
from skin_model.pipeline.subsurface import subsurface_stage


def process_to_face_model(session_path, progress=print, profile_model: str = "pbd", wait: bool = False,
                          **options) -> dict:
    """Process one session and write its face model package; returns the summary.

    Parameters
    ----------
    session_path : str or Path, a session folder
    progress : callable, one line of text per stage
    profile_model : {"pbd", "pbd_mc", "dipole"}, the fiber sites' profile fit whose sigma_tr is reported
    wait : bool, default False
        When another run holds the session's lock, wait for it (True) or raise
        :class:`skin_model.pipeline.run_folder.RunBusy` naming it (False).
    **options : passed to :func:`process_session` (scheduler, chunk_vertices, map_size, ...)

    Returns
    -------
    dict : the processing summary plus ``face_model`` (the package folder), ``subsurface``
        (sigma_tr per measured site and model, sigma_tr used, sigma_a and sigma_s' per channel)
        and ``stale_partials_removed`` (the ``.partial`` folders of killed runs this run removed)

    The whole run, the package included, is written under ``<run>.partial`` and renamed
    last, holding the session's run lock (:mod:`skin_model.pipeline.run_folder`).
    """
    derivatives = Path(session_path) / "derivatives"
    folder = derivatives / f"{PIPELINE}-{dt.datetime.now(dt.timezone.utc):%Y%m%dT%H%M%S%fZ}"
    with session_lock(derivatives, folder.name, wait=wait, progress=progress) as previous:
        removed = clear_stale_partials(derivatives, previous, progress)
        progress(f"  run {folder.name}: " + ("started clean after removing "
                                             f"{len(removed)} stopped run(s)" if removed else "started"))
        partial = folder.with_name(folder.name + PARTIAL_SUFFIX)
        try:
            result = _run(session_path, folder, partial, progress, profile_model, options)
        except BaseException:                # an error or Ctrl-C: this run's half-made folder goes
            shutil.rmtree(partial, ignore_errors=True)
            raise
        commit(partial, folder)
    result["stale_partials_removed"] = removed
    if result["face_model"]:
        progress(f"  face model package: {result['face_model']}")
    return result


def _run(session_path, folder: Path, partial: Path, progress, profile_model: str, options: dict) -> dict:
    """The pipeline, then the subsurface stage and the package, all into ``partial``."""
    summary = process_session(session_path, out=folder, progress=progress, rename=False, **options)
    result = {**summary, "face_model": None, "subsurface": None}
    if summary["albedo_median"] is not None:
        progress("  subsurface: sigma_tr per fiber site, Eq. 16 inverted at sigma_tr_avg")
        subsurface = subsurface_stage(session_path, np.asarray(summary["albedo_median"]), model=profile_model)
        (partial / "subsurface.json").write_text(json.dumps(subsurface, indent=2))
        package = write_face_model_package(partial, subsurface)
        result.update(face_model=str(folder / package.relative_to(partial)), subsurface=subsurface)
    return result
