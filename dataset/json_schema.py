"""JSON documents checked against the JSON Schemas gem3d ships in `schemas/` (jsonschema)."""

from __future__ import annotations

import json
import os
from functools import cache
from importlib import resources
from typing import Any


@cache
def shipped_schema(name: str) -> dict[str, Any]:
    """A JSON Schema of `schemas/` by file name."""
    return json.loads(resources.files("gem3d.schemas").joinpath(name).read_text("utf-8"))


def schema_error(doc: Any, schema: str) -> str | None:
    """The most telling way `doc` breaks the shipped `schema`, as ``where: what``; None
    where it conforms."""
    import jsonschema

    error = jsonschema.exceptions.best_match(
        jsonschema.Draft202012Validator(shipped_schema(schema)).iter_errors(doc)
    )
    if error is None:
        return None
    where = "/".join(str(p) for p in error.absolute_path) or "the top level"
    return f"{where}: {error.message}"


class JsonDocumentError(ValueError):
    """A JSON file that cannot be read or breaks its schema (one line naming the file)."""


def read_checked(path: str | os.PathLike, schema: str, what: str) -> Any:
    """The JSON document at `path`, checked against the shipped `schema`; `what` names
    the kind of document in the message of a file that is not one."""
    try:
        with open(path, encoding="utf-8") as fh:
            doc = json.load(fh)
    except (OSError, ValueError) as exc:
        raise JsonDocumentError(f"{path}: not a readable JSON file ({exc})") from None
    error = schema_error(doc, schema)
    if error is not None:
        raise JsonDocumentError(f"{path}: not {what}: {error}")
    return doc
