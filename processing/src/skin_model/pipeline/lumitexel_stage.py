"""Stage 2 of ``dome process``: the session's frames as lumitexels, on the calibration in force.

The session is opened (every planned frame stored, a calibration and a scan
recorded), its calibration set opened and checked against it
(:mod:`skin_model.pipeline.calibration_set`), and every (camera, LED)
bracket turned into radiance by the set's radiometry
(:mod:`skin_model.radiometry`: black level, response, saturation, flat
field, colour matrix), HDR-merged and divided by the LED's irradiance
(Weyrich 2006, Eq. 8) into a chunked lumitexel store in the run's folder.
"""

from __future__ import annotations

import time
from pathlib import Path

from dome_formats.session import MANIFEST_FILE

from skin_model.io.session import Session, SessionDataError
from skin_model.pipeline.calibration_set import check_covers_session, open_calibration
from skin_model.pipeline.lumitexels import write_lumitexels


def open_session(session_path) -> tuple[Session, Path, Path]:
    """The session, its calibration folder and its scan; :class:`SessionDataError` says what is missing."""
    session = Session.open(session_path)
    man = session.manifest
    missing = session.missing()
    if missing:
        raise SessionDataError(
            f"the session is missing {len(missing)} frames (first: camera {missing[0][0]}, "
            f"step {missing[0][1]}); nothing was processed")
    try:
        calib = session.path / man["calibration"]["folder"]
        scan = session.path / man["scan"]
    except KeyError as exc:
        raise SessionDataError(f"{MANIFEST_FILE} has no {exc.args[0]} entry; nothing was processed") from exc
    return session, calib, scan


def lumitexel_stage(session: Session, calib_folder, mesh, partial: Path, chunk_vertices: int,
                    progress=print):
    """The lumitexel store in ``partial`` (created here), the stage's seconds and its warnings.

    Raises
    ------
    CalibrationError
        When the set lacks its radiometry or does not cover the session;
        nothing is written then.
    """
    t = time.perf_counter()
    calib = open_calibration(calib_folder)
    warnings = check_covers_session(calib, session)
    for w in warnings:
        progress(f"  warning: {w}")
    progress(f"  lumitexels: {len(mesh.vertices)} vertices x {len(session.cameras)} cameras x "
             f"{len(session.leds)} LEDs; radiometry of {calib.folder.name}")
    partial.mkdir(parents=True)
    store = write_lumitexels(session, calib.cameras, calib.levels, calib.lights, mesh,
                             partial / "lumitexels.zarr", chunk_vertices=chunk_vertices, radiance=calib.radiance)
    return store, time.perf_counter() - t, warnings
