"""A session named on the command line: its folder, or its uid (or a unique prefix) in the store.

``dome process SESSION`` and ``dome fiber measure --session SESSION`` take
either; a uid is looked up in the catalog of ``--store`` (else
``$DOME_STORE``, else ``./store``).
"""

from __future__ import annotations

from pathlib import Path

from dome_formats.session import MANIFEST_FILE
from dome_host.errors import UsageError


def session_folder_of(ref: str | Path, store: Path) -> Path:
    """``ref`` itself when it is a session folder, else the folder of the store's session it names."""
    folder = Path(ref)
    if (folder / MANIFEST_FILE).is_file():
        return folder
    if not (Path(store) / "catalog.sqlite").exists() and not Path(store).is_dir():
        raise UsageError(f"{ref} is not a session folder (no {MANIFEST_FILE}) and there is no "
                         f"store at {store} to look it up in; nothing was written",
                         hint="give the session's folder, or its uid with --store")
    from dome_host.catalog import Catalog
    catalog = Catalog(store)
    catalog.sync()
    return Path(catalog.find_session(str(ref))["folder"])
