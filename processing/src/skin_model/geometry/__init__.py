"""Cameras, meshes and visibility."""
