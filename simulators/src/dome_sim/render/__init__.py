"""Renderers of the simulated scenes: radiance images per camera and LED."""
