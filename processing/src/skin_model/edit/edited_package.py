"""The edited face model written as a package of the same format as the one it was made from.

An edit's result is a face model package like any ``dome process`` writes
(:mod:`skin_model.model.face_model`): the EXR maps, ``subsurface.json`` and
``model.json``, plus the source's region map ``regions.exr`` when it has one,
copied byte for byte (an edit never moves regions).  Anything that reads a
face model, ``dome render`` and ``dome stats build`` included, reads the
edited one the same way, so before and after renders are ``dome render`` on
the two packages.  The albedo previews ``preview_before.png`` and
``preview_after.png`` are written beside them.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from skin_model.edit.preview import write_previews
from skin_model.edit.region_map import REGION_MAP_FILE
from skin_model.model.face_model import FaceModel, write_face_model

__all__ = ["write_edited_package"]


def write_edited_package(out, source_folder, source: FaceModel, edited: FaceModel) -> Path:
    """Write ``edited`` (made from the package in ``source_folder``) into the new folder ``out``.

    Raises
    ------
    FileExistsError
        ``out`` exists (an edit never overwrites).
    """
    out = write_face_model(out, edited)
    regions = Path(source_folder) / REGION_MAP_FILE
    if regions.is_file():
        shutil.copyfile(regions, out / REGION_MAP_FILE)
    write_previews(out, source.albedo, edited.albedo)
    return out
