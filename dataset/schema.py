"""The gem3d schema as data: loading, the spec tree, and looking up the spec of an HDF5 path.

The schema is a versioned YAML document in the `gem3d.schemas` package: `gem3d-1.yaml` is the
version this gem3d writes, `gem3d-MAJOR.MINOR.PATCH.yaml` every earlier released one. A copy (as
JSON) is cached in every file, but a file is checked against the shipped document of its version
(a cached copy can be edited); the cache serves only for a version this gem3d does not ship.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from typing import Any

import yaml

SCHEMA_NAME = "gem3d"
SPEC_GROUP = "/specifications/gem3d"
EXPRESSIONS: tuple[str, ...] = ("anger", "disgust", "fear", "sadness", "happiness", "surprise")
#: the id grammar of schema versions whose document predates its `ids` entry (the same rule)
ID_PATTERN = "[A-Za-z0-9][A-Za-z0-9_.-]*"


def parse_version(text: str) -> tuple[int, int, int]:
    """Split 'MAJOR.MINOR.PATCH' into integers; raise ValueError on anything else."""
    parts = str(text).split(".")
    if len(parts) != 3 or not all(p.isdigit() for p in parts):
        raise ValueError(f"not a schema version (MAJOR.MINOR.PATCH): {text!r}")
    return int(parts[0]), int(parts[1]), int(parts[2])


def is_wildcard(name: str) -> bool:
    """A spec member named '{something}' stands for any number of members."""
    return name.startswith("{") and name.endswith("}")


@dataclass(frozen=True)
class Storage:
    """How a writer lays a dataset out in HDF5."""

    chunk: str = "frame"  # 'frame' (one leading index per chunk), 'rows' (ragged) or 'none'
    compression: str = "gzip"
    fletcher32: bool = True


@dataclass(frozen=True)
class Member:
    """What attributes, datasets and groups of the spec have in common."""

    name: str
    doc: str
    required: bool = True
    kinds: tuple[str, ...] | None = None
    required_in: tuple[str, ...] | None = None
    optional_if: tuple[str, ...] = ()  # any of these true attributes of the parent relaxes it
    identity: bool = True

    def applies_to(self, kind: str) -> bool:
        return self.kinds is None or kind in self.kinds

    def is_required(self, kind: str, parent_attrs: Any) -> bool:
        """Whether the member must exist in a file of `kind`, given its parent's attributes."""
        if not self.applies_to(kind):
            return False
        if any(bool(parent_attrs.get(name, False)) for name in self.optional_if):
            return False
        if self.required_in is not None:
            return kind in self.required_in
        return self.required


@dataclass(frozen=True)
class AttributeSpec(Member):
    dtype: str = "str"
    shape: tuple[str | int, ...] | None = None
    enum: tuple[str, ...] | None = None
    ref: str | None = None
    units: str | None = None


@dataclass(frozen=True)
class DatasetSpec(Member):
    dtype: str = "float32"
    shape: tuple[str | int, ...] = ()
    units: str | None = None
    frame: str | None = None
    finite: bool = False
    index_into: str | None = None
    offsets_of: str | None = None
    enum: tuple[str, ...] | None = None
    ref: str | None = None
    storage: Storage = field(default_factory=Storage)
    attributes: tuple[AttributeSpec, ...] = ()


@dataclass(frozen=True)
class GroupSpec(Member):
    attributes: tuple[AttributeSpec, ...] = ()
    datasets: tuple[DatasetSpec, ...] = ()
    groups: tuple[GroupSpec, ...] = ()

    def member(self, name: str) -> DatasetSpec | GroupSpec | None:
        """The spec of a member called `name`: a literal match first, then a wildcard."""
        members = (*self.datasets, *self.groups)
        for spec in members:
            if spec.name == name:
                return spec
        for spec in members:
            if is_wildcard(spec.name):
                return spec
        return None


@dataclass(frozen=True)
class Dimension:
    name: str
    scope: str
    doc: str


@dataclass(frozen=True)
class Schema:
    """One version of the gem3d schema."""

    version: str
    doc: str
    kinds: dict[str, str]
    enums: dict[str, tuple[str, ...]]
    dimensions: dict[str, Dimension]
    root: GroupSpec
    document: dict = field(repr=False, compare=False, default_factory=dict)
    id_pattern: str = ID_PATTERN

    def id_problem(self, name: object) -> str | None:
        """Why `name` is not an id of this schema's grammar (None: it is one)."""
        if not isinstance(name, str):
            return f"{name!r} is not a text id"
        if not name:
            return "an empty id"
        if re.fullmatch(self.id_pattern, name) is None:
            return (
                f"{name!r} is not an id (ASCII letters, digits, '_', '-', '.', starting with a "
                "letter or digit)"
            )
        return None

    @property
    def major(self) -> int:
        return parse_version(self.version)[0]

    def to_json(self) -> str:
        """The schema document as JSON, as cached in files."""
        return json.dumps(self.document, sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> Schema:
        return cls.from_document(json.loads(text))

    @classmethod
    def from_document(cls, doc: dict) -> Schema:
        if doc.get("name") != SCHEMA_NAME:
            raise ValueError(f"not a gem3d schema document (name={doc.get('name')!r})")
        parse_version(doc["version"])
        enums = {k: tuple(v) for k, v in doc["enums"].items()}
        storage = {k: Storage(**v) for k, v in doc["storage"].items()}
        root = _group(doc["root"] | {"name": "/"}, enums, storage)
        return cls(
            version=doc["version"],
            doc=doc["doc"],
            kinds={k: v["doc"] for k, v in doc["kinds"].items()},
            enums=enums,
            dimensions={
                k: Dimension(k, v["scope"], v["doc"]) for k, v in doc["dimensions"].items()
            },
            root=root,
            document=doc,
            id_pattern=_id_pattern(doc),
        )

    def lookup(self, path: str) -> tuple[list[GroupSpec | DatasetSpec], dict[str, str]] | None:
        """Specs along an absolute HDF5 path and the wildcard values it binds.

        Returns None when some component of the path is not in the schema.
        """
        node: GroupSpec | DatasetSpec = self.root
        chain: list[GroupSpec | DatasetSpec] = [node]
        scope: dict[str, str] = {}
        for part in [p for p in path.split("/") if p]:
            if not isinstance(node, GroupSpec):
                return None
            spec = node.member(part)
            if spec is None:
                return None
            if is_wildcard(spec.name):
                scope[spec.name[1:-1]] = part
            node = spec
            chain.append(node)
        return chain, scope

    def in_identity(self, path: str) -> bool:
        """Whether an object at `path` counts towards the content id."""
        found = self.lookup(path)
        if found is None:
            return True
        return all(spec.identity for spec in found[0])

    def attribute(self, path: str, name: str) -> AttributeSpec | None:
        found = self.lookup(path)
        if found is None:
            return None
        for spec in found[0][-1].attributes:
            if spec.name == name:
                return spec
        return None


def _id_pattern(doc: dict) -> str:
    """The document's id grammar (a regular expression), ValueError if it does not compile."""
    pattern = str((doc.get("ids") or {}).get("pattern", ID_PATTERN))
    try:
        re.compile(pattern)
    except re.error as exc:
        raise ValueError(f"ids.pattern is not a regular expression ({exc})") from None
    return pattern


def _common(d: dict) -> dict:
    return {
        "name": d["name"],
        "doc": d.get("doc", ""),
        "required": d.get("required", True),
        "kinds": tuple(d["kinds"]) if "kinds" in d else None,
        "required_in": tuple(d["required_in"]) if "required_in" in d else None,
        "optional_if": _names(d.get("optional_if")),
        "identity": d.get("identity", True),
    }


def _names(value: Any) -> tuple[str, ...]:
    """`optional_if`: one attribute name or a list of them."""
    if value is None:
        return ()
    return (value,) if isinstance(value, str) else tuple(str(v) for v in value)


def _enum(value: Any, enums: dict[str, tuple[str, ...]]) -> tuple[str, ...] | None:
    if value is None:
        return None
    if isinstance(value, str):
        return enums[value]
    return tuple(value)


def _shape(value: Any) -> tuple[str | int, ...]:
    return tuple(v if isinstance(v, int) else str(v) for v in value)


def _attribute(d: dict, enums: dict) -> AttributeSpec:
    return AttributeSpec(
        **_common(d),
        dtype=d["dtype"],
        shape=_shape(d["shape"]) if "shape" in d else None,
        enum=_enum(d.get("enum"), enums),
        ref=d.get("ref"),
        units=d.get("units"),
    )


def _dataset(d: dict, enums: dict, storage: dict[str, Storage]) -> DatasetSpec:
    return DatasetSpec(
        **_common(d),
        dtype=d["dtype"],
        shape=_shape(d.get("shape", [])),
        units=d.get("units"),
        frame=d.get("frame"),
        finite=d.get("finite", False),
        index_into=d.get("index_into"),
        offsets_of=d.get("offsets_of"),
        enum=_enum(d.get("enum"), enums),
        ref=d.get("ref"),
        storage=storage[d["storage"]] if "storage" in d else Storage(chunk="none"),
        attributes=tuple(_attribute(a, enums) for a in d.get("attributes", [])),
    )


def _group(d: dict, enums: dict, storage: dict[str, Storage]) -> GroupSpec:
    return GroupSpec(
        **_common(d),
        attributes=tuple(_attribute(a, enums) for a in d.get("attributes", [])),
        datasets=tuple(_dataset(x, enums, storage) for x in d.get("datasets", [])),
        groups=tuple(_group(x, enums, storage) for x in d.get("groups", [])),
    )


def _shipped_document(name: str) -> Schema | None:
    resource = resources.files("gem3d.schemas").joinpath(name)
    if not resource.is_file():
        return None
    return Schema.from_document(yaml.safe_load(resource.read_text("utf-8")))


@cache
def current_schema() -> Schema:
    """The schema this version of gem3d writes."""
    schema = _shipped_document("gem3d-1.yaml")
    assert schema is not None, "gem3d-1.yaml is missing from the gem3d.schemas package"
    return schema


@cache
def shipped_schema(version: str) -> Schema | None:
    """The document of schema `version` as shipped with gem3d (None: not shipped)."""
    current = current_schema()
    if version == current.version:
        return current
    try:
        parse_version(version)
    except ValueError:
        return None
    schema = _shipped_document(f"gem3d-{version}.yaml")
    return schema if schema is not None and schema.version == version else None


def check_id(name: object, what: str) -> str:
    """`name` if it is an id of the current schema's grammar; ValueError naming `what` if not."""
    problem = current_schema().id_problem(name)
    if problem is not None:
        raise ValueError(f"bad {what} id: {problem}")
    return str(name)
