"""A small declarative form for the store's documents, and what is generated from it.

A :class:`Document` is a list of :class:`Field` (name, type, unit, meaning);
from it come the JSON Schema (:func:`json_schema`), the tables of
``docs/data-formats.md`` (:func:`markdown_table`) and a checker
(:func:`check`) that validates a document against a generated schema.  The
checker knows exactly the keywords the generator writes (``type``,
``properties``, ``required``, ``additionalProperties``, ``enum``, ``items``,
``oneOf``, ``$ref``): the store needs no JSON Schema library to hold its own
files to their declaration.
"""

from __future__ import annotations

from dataclasses import dataclass, field

# the JSON type of each field kind; "map" is an object with free keys whose values are `of`
_JSON_TYPES = {"string": "string", "integer": "integer", "number": "number", "boolean": "boolean",
               "object": "object", "map": "object", "array": "array", "any": None}


@dataclass(frozen=True)
class Field:
    """One key of a document.

    ``kind`` is one of string, integer, number, boolean, object (a nested
    :class:`Document` in ``of``), map (free keys, values of kind or document
    ``of``), array (elements of kind or document ``of``), any.  ``unit`` is
    the physical unit ("" when the value has none); ``nullable`` admits null.
    """

    name: str
    kind: str
    meaning: str
    unit: str = ""
    required: bool = True
    nullable: bool = False
    enum: tuple = ()
    of: "str | Document | None" = None

    def __post_init__(self):
        if self.kind not in _JSON_TYPES:
            raise ValueError(f"field {self.name}: unknown kind {self.kind!r}")


@dataclass(frozen=True)
class Document:
    """A named JSON object: its fields and whether keys beyond them are allowed."""

    name: str
    title: str
    fields: tuple[Field, ...]
    closed: bool = True
    notes: str = ""

    def field(self, name: str) -> Field:
        return next(f for f in self.fields if f.name == name)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.fields)


@dataclass(frozen=True)
class OneOf:
    """A document that is exactly one of ``options``, told apart by the value of ``key``."""

    name: str
    title: str
    key: str
    options: tuple[Document, ...] = field(default_factory=tuple)


def _ref(doc: Document) -> dict:
    return {"$ref": f"#/$defs/{doc.name}"}


def _value_schema(kind, defs: dict) -> dict:
    if isinstance(kind, Document):
        _add_def(kind, defs)
        return _ref(kind)
    if kind is None:
        return {}
    t = _JSON_TYPES[kind]
    return {"type": t} if t else {}


def _field_schema(f: Field, defs: dict) -> dict:
    if f.kind == "object":
        out = _value_schema(f.of, defs) if f.of is not None else {"type": "object"}
    elif f.kind == "map":
        out = {"type": "object", "additionalProperties": _value_schema(f.of, defs)}
    elif f.kind == "array":
        out = {"type": "array", "items": _value_schema(f.of, defs)}
    else:
        out = _value_schema(f.kind, defs)
    if f.enum:
        out = {**out, "enum": list(f.enum)}
    if f.nullable:
        out = {"oneOf": [out, {"type": "null"}]}
    out = {**out, "description": f.meaning}
    if f.unit:
        out["x-unit"] = f.unit
    return out


def _document_schema(doc: Document, defs: dict) -> dict:
    return {"type": "object", "title": doc.title,
            "properties": {f.name: _field_schema(f, defs) for f in doc.fields},
            "required": [f.name for f in doc.fields if f.required],
            "additionalProperties": not doc.closed}


def _add_def(doc: Document, defs: dict) -> None:
    if doc.name not in defs:
        defs[doc.name] = {}                     # reserve first: a document may be reached twice
        defs[doc.name] = _document_schema(doc, defs)


def json_schema(roots: dict[str, "Document | OneOf"], schema_id: str, title: str) -> dict:
    """One JSON Schema (draft 2020-12) whose ``$defs`` hold every document of ``roots``.

    ``roots`` maps a file name to the document each of its JSON values is
    (for a JSON-lines file: each line).  The schema itself admits any one
    root; validate a file's documents against ``#/$defs/<root name>``.
    """
    defs: dict = {}
    for root in roots.values():
        if isinstance(root, OneOf):
            for option in root.options:
                _add_def(option, defs)
            defs[root.name] = {"title": root.title, "oneOf": [_ref(o) for o in root.options]}
        else:
            _add_def(root, defs)
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "$id": schema_id, "title": title,
            "x-files": {name: f"#/$defs/{root.name}" for name, root in roots.items()},
            "oneOf": [{"$ref": f"#/$defs/{root.name}"} for root in roots.values()],
            "$defs": dict(sorted(defs.items()))}


# ---- checking a document against a generated schema

def check(value, schema: dict, root: dict | None = None, where: str = "$") -> list[str]:
    """Every way ``value`` breaks ``schema`` (a generated one), as 'path: problem' strings."""
    root = root if root is not None else schema
    if "$ref" in schema:
        name = schema["$ref"].rsplit("/", 1)[-1]
        return check(value, root["$defs"][name], root, where)
    if "oneOf" in schema:
        fits = [check(value, option, root, where) for option in schema["oneOf"]]
        if any(not f for f in fits):
            return []
        return [f"{where}: fits none of its {len(fits)} forms ({'; '.join(min(fits, key=len))})"]
    problems = []
    want = schema.get("type")
    if want is not None and not _is_type(value, want):
        return [f"{where}: {type(value).__name__} where {want} is declared"]
    if "enum" in schema and value not in schema["enum"]:
        problems.append(f"{where}: {value!r} is not one of {schema['enum']}")
    if isinstance(value, dict):
        props = schema.get("properties", {})
        problems += [f"{where}: lacks {key!r}" for key in schema.get("required", []) if key not in value]
        extra = schema.get("additionalProperties", True)
        for key, item in value.items():
            if key in props:
                problems += check(item, props[key], root, f"{where}.{key}")
            elif extra is False:
                problems.append(f"{where}: {key!r} is not declared")
            elif isinstance(extra, dict):
                problems += check(item, extra, root, f"{where}.{key}")
    if isinstance(value, list) and "items" in schema:
        for i, item in enumerate(value):
            problems += check(item, schema["items"], root, f"{where}[{i}]")
    return problems


def _is_type(value, want: str) -> bool:
    if want == "integer":
        return isinstance(value, int) and not isinstance(value, bool)
    if want == "number":
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    return isinstance(value, {"string": str, "boolean": bool, "object": dict, "array": list,
                              "null": type(None)}[want])


# ---- the docs table

def markdown_table(doc: Document) -> str:
    """The Markdown table of ``doc``'s fields (key, type, unit, meaning) for docs/data-formats.md."""
    rows = ["| key | type | unit | meaning |", "| --- | --- | --- | --- |"]
    for f in doc.fields:
        rows.append(f"| `{f.name}` | {_kind_text(f)} | {f.unit} | {_meaning_text(f)} |")
    return "\n".join(rows)


def _kind_text(f: Field) -> str:
    inner = f.of.name if isinstance(f.of, Document) else f.of
    text = {"map": f"map of {inner}", "array": f"array of {inner}"}.get(f.kind, f.kind)
    if f.kind == "object" and isinstance(f.of, Document):
        text = f.of.name
    if f.nullable:
        text += " or null"
    return text + ("" if f.required else " (optional)")


def _meaning_text(f: Field) -> str:
    text = f.meaning
    if f.enum:
        text += ": " + ", ".join(f"`{v}`" for v in f.enum)
    return text
