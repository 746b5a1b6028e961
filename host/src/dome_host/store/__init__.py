"""The session store: one folder per session, a JSON manifest, raw frames as Zarr."""
