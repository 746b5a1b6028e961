"""Reading and writing texture maps as OpenEXR (float32, named channels).

Every HDR image and texture map of the project is OpenEXR (DESIGN, "Real
parts").  Channels are named ``<quantity>.<component>`` (``albedo.R``,
``normal.X``, ``cam03.micro_normal.Z``) so that one file can hold several
quantities and any EXR viewer lists them.  The OpenEXR 3.x binding mutates
the dictionaries it is given, so copies are passed; it has no float64, so
values are written as float32 (never half: the maps feed fits and renders).
The binding starts with OpenEXR's global thread pool off (0 threads, every
block compressed in the caller's thread); :func:`write_exr` turns it on with
one thread per usable core, which ZIP-compresses the blocks in parallel and
writes the same bytes (``test_exr_bytes_do_not_depend_on_threads``).
Row 0 is the top row of the image, texture ``v = 0``.

References
----------
.. [OpenEXR] Academy Software Foundation, OpenEXR file layout and the
   Python binding ``OpenEXR.File`` (3.x).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from skin_model.errors import ProcessingError


def write_exr(path, channels: dict, attributes: dict | None = None) -> Path:
    """Write channels (each an (H, W) array, same shape) to an EXR file, ZIP-compressed.

    Parameters
    ----------
    path : str or Path
        Written to ``path`` via a temporary name, then renamed (never half a file).
    channels : dict of str -> ndarray of shape (H, W)
        Converted to float32.
    attributes : dict of str -> str, optional
        Extra header attributes (provenance: pipeline, quantity, units).

    Returns
    -------
    Path
    """
    import OpenEXR

    if not channels:
        raise ProcessingError(f"no channels to write to {path}")
    shapes = {np.shape(a) for a in channels.values()}
    if len(shapes) != 1 or len(next(iter(shapes))) != 2:
        raise ProcessingError(f"EXR channels for {path} must share one (H, W) shape, got {shapes}")
    data = {str(k): np.ascontiguousarray(a, dtype=np.float32) for k, a in channels.items()}
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    header.update({str(k): str(v) for k, v in (attributes or {}).items()})
    path = Path(path)
    tmp = path.with_name(path.name + ".part")
    _use_cores(OpenEXR)
    OpenEXR.File(dict(header), dict(data)).write(str(tmp))
    tmp.replace(path)
    return path


def _use_cores(OpenEXR) -> None:
    """OpenEXR's global thread pool at one thread per usable core, unless someone set it larger."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    if OpenEXR.global_thread_count() < cores:
        OpenEXR.set_global_thread_count(cores)


def read_exr(path) -> tuple[dict, dict]:
    """Channels ``{name: (H, W) float32}`` and the header of an EXR file."""
    import OpenEXR

    _use_cores(OpenEXR)
    try:
        with OpenEXR.File(str(path), separate_channels=True) as f:
            channels = {k: np.array(c.pixels, dtype=np.float32) for k, c in f.channels().items()}
            header = dict(f.header())
    except Exception as exc:   # the binding raises plain RuntimeError for unreadable files
        raise ProcessingError(f"cannot read EXR {path}: {exc}") from exc
    return channels, header


def image_channels(prefix: str, image: np.ndarray, names: str | tuple = "RGB") -> dict:
    """Split an (H, W, C) image into ``{prefix.name: (H, W)}`` channels."""
    image = np.asarray(image)
    if image.ndim == 2:
        return {prefix: image}
    if image.shape[-1] != len(names):
        raise ProcessingError(f"{prefix}: {image.shape[-1]} channels but names {names!r}")
    return {f"{prefix}.{n}": image[..., k] for k, n in enumerate(names)}
