"""What is generated from the declarations: the JSON Schema file and the docs tables.

``python -m dome_formats.generate`` rewrites ``formats/schema/session.schema.json``
and the generated tables of ``docs/data-formats.md`` (between the markers
``<!-- generated: NAME -->`` and ``<!-- end generated -->``); the tests in
``formats/tests`` fail when either differs from the declaration.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

from dome_formats.calibration import CALIBRATION_FILES, RADIOMETRY_DOC
from dome_formats.declare import Document, json_schema, markdown_table
from dome_formats.motion import MOTION
from dome_formats.session import DOCUMENTS, LEDGER_LINE, MANIFEST, RAW_LAYOUT, SCHEMA_ID

REPO = Path(__file__).resolve().parents[3]
SCHEMA_PATH = REPO / "formats" / "schema" / "session.schema.json"
DOCS_PATH = REPO / "docs" / "data-formats.md"
MARKER = re.compile(r"(<!-- generated: (?P<name>[a-z_]+) -->\n)(.*?)(<!-- end generated -->)", re.S)


def session_schema() -> dict:
    """The JSON Schema of the session folder's documents."""
    return json_schema(DOCUMENTS, SCHEMA_ID, "The documents of a facedome session folder")


def schema_text() -> str:
    return json.dumps(session_schema(), indent=2) + "\n"


def _tables() -> dict[str, str]:
    """Generated table text by marker name: the manifest, its parts, each ledger line."""
    docs: dict[str, Document] = {}

    def walk(doc: Document) -> None:
        docs.setdefault(doc.name, doc)
        for f in doc.fields:
            if isinstance(f.of, Document):
                walk(f.of)

    walk(MANIFEST)
    walk(MOTION)
    for option in LEDGER_LINE.options:
        walk(option)
    walk(RADIOMETRY_DOC)
    out = {}
    for name, doc in docs.items():
        out[name] = f"**{doc.name}**: {doc.title}\n\n{markdown_table(doc)}\n"
    rows = ["| file | schema | what it holds |", "| --- | --- | --- |"]
    rows += [f"| `{f.name}` | `{f.schema}` | {f.meaning} |" for f in CALIBRATION_FILES]
    out["calibration_files"] = "\n".join(rows) + "\n"
    out["raw_zarr"] = "| | raw.zarr |\n| --- | --- |\n" + "".join(f"| {k} | {v} |\n" for k, v in RAW_LAYOUT)
    return out


def docs_text(current: str) -> str:
    """``current`` (the docs page) with every generated table replaced by the declaration's."""
    tables = _tables()

    def fill(m: re.Match) -> str:
        name = m.group("name")
        if name not in tables:
            raise KeyError(f"docs/data-formats.md asks for table {name!r}, which no document declares")
        return m.group(1) + tables[name] + m.group(4)

    return MARKER.sub(fill, current)


def main() -> int:
    SCHEMA_PATH.parent.mkdir(parents=True, exist_ok=True)
    SCHEMA_PATH.write_text(schema_text())
    DOCS_PATH.write_text(docs_text(DOCS_PATH.read_text()))
    print(f"wrote {SCHEMA_PATH.relative_to(REPO)} and the tables of {DOCS_PATH.relative_to(REPO)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
