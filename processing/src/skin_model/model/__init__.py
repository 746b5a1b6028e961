"""The face model: modulation texture (Eq. 7), subsurface parameters, files.

* :mod:`.modulation` -- M(x) = alpha(x) / alpha_avg, sigma_a and sigma_s'
  from alpha_avg and sigma_tr_avg (Sec. 5.4) or from measured fits;
* :mod:`.face_model` -- :class:`FaceModel` and its EXR + JSON folder.

References
----------
.. [1] T. Weyrich et al., "Analysis of Human Faces using a
   Measurement-Based Skin Reflectance Model", SIGGRAPH 2006, Sec. 4, Eq. 7.
"""

from skin_model.model.face_model import SCHEMA, FaceModel, read_face_model, write_face_model
from skin_model.model.modulation import (
    SubsurfaceParameters,
    average_albedo,
    modulated_rd,
    modulation_texture,
    subsurface_from_albedo,
    subsurface_from_fits,
)

__all__ = [
    "SCHEMA",
    "FaceModel",
    "SubsurfaceParameters",
    "average_albedo",
    "modulated_rd",
    "modulation_texture",
    "read_face_model",
    "subsurface_from_albedo",
    "subsurface_from_fits",
    "write_face_model",
]
