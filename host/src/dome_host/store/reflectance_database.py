"""A store's processed subjects gathered into reflectance-database records (``dome stats build``).

For each subject of the catalog the newest face model among its sessions
(``derivatives/*/face_model/``) is taken, with its region map if it has
one.  What is known of the subject comes from the session that face model
was processed from:

- its manifest's ``subject_at_capture`` (condition, age, gender, skin type,
  recorded by ``dome capture run`` or the daemon);
- where the session does not record a fact, the catalog's subject row;
- a condition recorded nowhere is ``normal``, as the database defines it.

Where the session and the catalog disagree, the session is used and a note
says so.  The fiber sites' sigma_tr come from the face model's provenance
(the subsurface stage's ``sites``, for the profile model it used).
"""

from __future__ import annotations

from pathlib import Path

from dome_formats.ledger import SessionFormatError, read_manifest
from dome_formats.subject import parse_gender, parse_skin_type, skin_type_text
from dome_host.catalog import Catalog

__all__ = ["collect_records", "newest_face_model", "subject_facts", "fiber_sites"]

FACTS = ("condition", "age_years", "gender", "skin_type")


def newest_face_model(session_folder: Path) -> Path | None:
    """The newest ``derivatives/*/face_model/`` of a session, or None."""
    models = sorted(Path(session_folder).glob("derivatives/*/face_model/model.json"))
    return models[-1].parent if models else None


def _catalog_facts(row: dict) -> dict:
    """The catalog's subject row in the database's terms (skin type as 1-6, gender F/M)."""
    out = {"condition": None, "age_years": row.get("age_years"), "gender": None, "skin_type": None}
    if row.get("gender") not in (None, ""):
        out["gender"] = parse_gender(row["gender"])
    if row.get("skin_type") not in (None, ""):
        out["skin_type"] = parse_skin_type(row["skin_type"])
    return out


def _shown(name: str, value) -> str:
    return skin_type_text(value) if name == "skin_type" and value is not None else str(value)


def subject_facts(session_folder: Path, catalog_row: dict) -> tuple[dict, list[str]]:
    """Condition, age, gender and skin type of the subject of a session, and notes on conflicts.

    Raises
    ------
    ValueError
        A catalog value that is not a gender or a Fitzpatrick skin type (named).
    """
    try:
        recorded = read_manifest(session_folder).get("subject_at_capture") or {}
    except SessionFormatError:
        recorded = {}
    catalog = _catalog_facts(catalog_row)
    facts, notes = {}, []
    for name in FACTS:
        mine, theirs = recorded.get(name), catalog[name]
        facts[name] = mine if mine is not None else theirs
        if mine is not None and theirs is not None and mine != theirs:
            notes.append(f"{catalog_row['id']}: the session records {name.replace('_', ' ')} "
                         f"{_shown(name, mine)}, the catalog {_shown(name, theirs)}; the session's is used")
    facts["condition"] = facts["condition"] or "normal"
    return facts, notes


def fiber_sites(provenance: dict) -> dict:
    """sigma_tr per fiber site (mm^-1) from a face model's provenance.

    The subsurface stage records ``subsurface.sites`` as site -> profile model
    -> (r, g, b); the model its face model used is ``subsurface.model``.  An
    older ``fiber_sigma_tr_per_mm`` (site -> (r, g, b)) is read as it is.
    """
    sub = provenance.get("subsurface") or {}
    sites, model = sub.get("sites") or {}, sub.get("model")
    out = {site: fits[model] for site, fits in sites.items()
           if isinstance(fits, dict) and model in fits}
    return out or dict(provenance.get("fiber_sigma_tr_per_mm") or {})


def collect_records(store) -> tuple[list, list[str], list[str]]:
    """The database records of every processed subject of ``store``.

    Returns
    -------
    records : list of skin_model.stats.database.SubjectRecord
    skipped : list of str
        Subjects with no processed session, one line each.
    notes : list of str
        Facts on which a session and the catalog disagree.
    """
    from skin_model.edit.region_map import read_region_map
    from skin_model.model.face_model import read_face_model
    from skin_model.stats.database import record_from_face_model

    store = Path(store)
    catalog = Catalog(store)
    records, skipped, notes = [], [], []
    for subject in catalog.subjects():
        folders = [store / s["path"] for s in reversed(catalog.sessions(subject=subject["id"]))]
        model_dir = next((m for m in map(newest_face_model, folders) if m is not None), None)
        if model_dir is None:
            skipped.append(f"{subject['id']}: no processed session")
            continue
        model = read_face_model(model_dir)
        try:
            regions = read_region_map(model_dir, model.shape)
        except FileNotFoundError:
            regions = None
        facts, said = subject_facts(model_dir.parents[2], subject)
        notes += said
        records.append(record_from_face_model(
            model, regions, subject=subject["id"], **facts,
            sigma_tr_sites=fiber_sites(model.provenance)))
    return records, skipped, notes
