"""Texture maps: push-pull interpolation, baking per-vertex values through the atlas, EXR IO."""

from .exr import read_exr, write_exr
from .pushpull import push_pull
from .bake import bake_vertex_values, rasterize_atlas

__all__ = ["bake_vertex_values", "push_pull", "rasterize_atlas", "read_exr", "write_exr"]
