"""``dome process SESSION``: run the reflectance pipeline on a stored session.

A session that cannot be read (not a session folder, a corrupted ledger
line, a truncated chunk) ends with exit 2 or 3 and a sentence saying what
was wrong; the pipeline's ``.partial`` output folder of the failed run is
removed, so nothing half-made is left beside the session, which is never
changed.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from dome_host.errors import DomeError, UsageError

# What reading a damaged session raises (JSON, zarr, the codecs, the file system); a TypeError or
# an AttributeError is a bug and stays an internal error with its traceback.
DATA_ERRORS = (OSError, ValueError, KeyError, IndexError, RuntimeError, EOFError)


def register(nouns) -> None:
    parser = nouns.add_parser("process", help="fit the skin model to a captured session")
    parser.add_argument("session", help="path of a session folder in the store")
    parser.add_argument("--scheduler", metavar="ADDRESS", default=None,
                        help="Dask scheduler (tcp://host:port) to run the vertex chunks on; "
                             "default: in this process")
    parser.add_argument("--chunk-vertices", type=int, default=4096,
                        help="vertices per chunk of the lumitexel store (default 4096)")
    parser.add_argument("--target-vertices", type=int, default=None,
                        help="Loop-subdivide the scan to about this many vertices (paper: 700k-900k)")
    parser.add_argument("--map-size", type=int, default=2048, help="texture map size (default 2048)")
    parser.set_defaults(handler=_process)


def session_folder(ref: str) -> Path:
    """``ref`` as a session folder that names its calibration set; UsageError or DomeError otherwise."""
    folder = Path(ref)
    manifest_path = folder / "session.json"
    if not manifest_path.is_file():
        raise UsageError(f"{ref} is not a session folder (no session.json); nothing was written",
                         hint="give the session's folder, e.g. store/sub-S0042/ses-...; "
                              "'dome session show UID' prints it")
    try:
        manifest = json.loads(manifest_path.read_text())
    except (OSError, ValueError) as exc:
        raise DomeError(f"the manifest {manifest_path} cannot be read: {exc}; nothing was written",
                        hint="check the session with 'dome session validate'") from exc
    if not (manifest.get("calibration") or {}).get("folder"):
        raise DomeError(f"the session {folder} names no calibration set, so it cannot be processed; "
                        "nothing was written", hint="capture after 'dome calibrate daily'")
    return folder


def _partials(folder: Path) -> set[Path]:
    derivatives = folder / "derivatives"
    return set(derivatives.glob("*.partial")) if derivatives.is_dir() else set()


def _process(args):
    from skin_model.errors import ProcessingError
    from skin_model.pipeline.process import process_session
    folder = session_folder(args.session)
    before = _partials(folder)
    try:
        summary = process_session(folder, progress=print, scheduler=args.scheduler,
                                  chunk_vertices=args.chunk_vertices, target_vertices=args.target_vertices,
                                  map_size=args.map_size)
    except BaseException as exc:
        for partial in _partials(folder) - before:       # this run's half-made output
            shutil.rmtree(partial, ignore_errors=True)
        if isinstance(exc, DATA_ERRORS) and not isinstance(exc, ProcessingError):
            raise DomeError(f"the session {folder} cannot be processed: {type(exc).__name__}: {exc}; "
                            "nothing was written and the session is unchanged",
                            hint="check it with 'dome session validate'; resume it if frames are "
                                 "missing, or report the folder if it is damaged") from exc
        raise
    print(f"results in {summary['output']}")
    return summary
