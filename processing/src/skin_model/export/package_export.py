"""``dome export``'s work: a face model package (and, for Mitsuba, its calibration set) to one format."""

from __future__ import annotations

from pathlib import Path

from skin_model.model import read_face_model

__all__ = ["FORMATS", "export_package"]

FORMATS = ("usd", "mitsuba", "gltf")


def export_package(package, to: str, out, calibration=None) -> dict:
    """Write the face model at ``package`` as ``to`` into the new folder ``out``.

    Parameters
    ----------
    package : folder of a face model package (``dome process`` writes ``derivatives/<run>/face_model``)
    to : one of :data:`FORMATS`
    out : folder to create (never overwritten)
    calibration : folder with ``cameras.json`` and ``lights.json``; the Mitsuba scene needs it for
        its sensors and emitters

    Returns
    -------
    dict: the export's summary (also ``out/export.json``), with ``out`` added.

    Raises
    ------
    ValueError
        Unknown format, a package without a mesh, or Mitsuba without a calibration set.
    FileExistsError
        ``out`` exists.
    """
    if to not in FORMATS:
        raise ValueError(f"unknown export format {to!r}; choose one of {', '.join(FORMATS)}")
    out = Path(out)
    if out.exists():
        raise FileExistsError(f"{out} exists; an export never overwrites")
    if to == "mitsuba" and calibration is None:
        raise ValueError("a Mitsuba export places the dome's cameras and LEDs: name the calibration set "
                         "(the folder with cameras.json and lights.json)")
    model = read_face_model(package)
    if model.mesh is None:
        raise ValueError(f"the face model at {package} has no mesh.npz (schema face-model/1): "
                         "process the session again to export it")
    if to == "mitsuba":
        from skin_model.export.mitsuba_scene import write_mitsuba_scene
        from skin_model.render.dome_view import read_render_calibration
        cameras, lights = read_render_calibration(calibration)
        doc = write_mitsuba_scene(model, out, cameras, lights)
    elif to == "gltf":
        from skin_model.export.gltf import write_gltf
        doc = write_gltf(model, out)
    else:
        from skin_model.export.usd_materialx import write_usd_materialx
        doc = write_usd_materialx(model, out)
    return {**doc, "out": str(out)}
