"""The schema as a Markdown reference: every group, dataset and attribute a newcomer meets."""

from __future__ import annotations

from .schema import AttributeSpec, DatasetSpec, GroupSpec, Schema, current_schema


def _shape(spec: DatasetSpec) -> str:
    return "(" + ", ".join(str(d) for d in spec.shape) + ")" if spec.shape else "scalar"


def _where(spec) -> str:
    notes = []
    if spec.kinds:
        notes.append("in " + "/".join(spec.kinds))
    if spec.required_in:
        notes.append("required in " + "/".join(spec.required_in))
    elif not spec.required:
        notes.append("optional")
    if spec.optional_if:
        notes.append("optional if " + " or ".join(f"@{name}" for name in spec.optional_if))
    if not spec.identity:
        notes.append("not in the content id")
    return "; ".join(notes)


def _note(parts: list[str]) -> str:
    parts = [p for p in parts if p]
    return f" ({'; '.join(parts)})" if parts else ""


def _attr_row(path: str, a: AttributeSpec) -> str:
    extra = [
        x
        for x in (
            a.units and f"{a.units}",
            a.enum and "one of " + ", ".join(a.enum),
            a.ref and f"a member of {a.ref}",
            _where(a),
        )
        if x
    ]
    return f"| `{path}@{a.name}` | attribute | {a.dtype} | | {a.doc}{_note(extra)} |"


def _rows(spec: GroupSpec, path: str) -> list[str]:
    rows = [f"| `{path or '/'}` | group | | | {spec.doc}{_note([_where(spec)])} |"]
    rows += [_attr_row(path or "/", a) for a in spec.attributes]
    for d in spec.datasets:
        p = f"{path}/{d.name}"
        extra = [
            x
            for x in (
                d.units,
                d.frame and f"frame {d.frame}",
                d.index_into and f"indexes {d.index_into}",
                d.enum and "codes: " + ", ".join(f"{i} {n}" for i, n in enumerate(d.enum)),
                d.ref and f"members of {d.ref}",
                d.finite and "finite",
                _where(d),
            )
            if x
        ]
        rows.append(f"| `{p}` | dataset | {d.dtype} | {_shape(d)} | {d.doc}{_note(extra)} |")
        rows += [_attr_row(p, a) for a in d.attributes]
    for g in spec.groups:
        rows += _rows(g, f"{path}/{g.name}")
    return rows


def schema_markdown(schema: Schema | None = None) -> str:
    """The whole schema as Markdown: kinds, dimensions, enums, then every member."""
    s = schema or current_schema()
    out = [
        f"# gem3d file schema {s.version}",
        "",
        s.doc,
        "",
        "Generated from `gem3d-1.yaml`; "
        "read that file's header for the conventions (frames, units, storage).",
        "",
        "## File kinds",
        "",
    ]
    out += [f"- **{k}**: {doc}" for k, doc in s.kinds.items()]
    ids = s.document.get("ids", {})
    out += ["", "## Ids", "", f"Pattern (the whole name): `{s.id_pattern}`.", ""]
    out += [ids["doc"], ""] if ids.get("doc") else []
    out += ["## Dimensions", "", "| name | scope | meaning |", "|---|---|---|"]
    out += [f"| {d.name} | {d.scope} | {d.doc} |" for d in s.dimensions.values()]
    out += ["", "## Enumerations", ""]
    out += [
        f"- **{k}**: "
        + ", ".join(f"{i} {v}" if k == "frame_reason" else v for i, v in enumerate(vals))
        for k, vals in s.enums.items()
    ]
    out += [
        "",
        "## Members",
        "",
        "| path | what | dtype | shape | description |",
        "|---|---|---|---|---|",
    ]
    out += _rows(s.root, "")
    return "\n".join(out) + "\n"
