"""Synthetic subjects with ground truth: a code-generated head mesh, its scan,
material maps over the paper's 10 face regions, subsurface coefficients and
head motion (see ``docs/simulators.md``)."""

from dome_sim.subjects.face import FaceSubject, SubjectParams, make_face
from dome_sim.subjects.mesh import MeshSubject, fluorilon_patch, plane_patch
from dome_sim.subjects.motion import HeadMotion

__all__ = ["FaceSubject", "SubjectParams", "make_face", "MeshSubject", "plane_patch",
           "fluorilon_patch", "HeadMotion"]
