"""Normals (Weyrich 2006, Sec. 5.1): photometric stereo per camera, blending, Nehab correction,
refined positions, per-view micro-normals."""

from .micro import blend_micro_normals, micro_normals
from .nehab import RefinedPositions, correct_normals, refine_positions
from .photometric import PhotometricNormals, camera_starts, photometric_normals
from .smooth import blend_normals, smooth_vertex_values, vertex_adjacency

__all__ = ["PhotometricNormals", "RefinedPositions", "blend_micro_normals", "blend_normals",
           "camera_starts", "correct_normals", "micro_normals", "photometric_normals",
           "refine_positions", "smooth_vertex_values", "vertex_adjacency"]
