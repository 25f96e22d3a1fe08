import h5py
import pytest

from gem3d.dataset import open_file, validate
from gem3d.dataset.schema import (
    EXPRESSIONS,
    SPEC_GROUP,
    DatasetSpec,
    GroupSpec,
    Schema,
    current_schema,
    parse_version,
    shipped_schema,
)


def walk(spec: GroupSpec):
    yield spec
    yield from spec.datasets
    for g in spec.groups:
        yield from walk(g)


def test_current_schema_loads_and_round_trips_json():
    schema = current_schema()
    assert schema.version == "1.5.0" and schema.major == 1
    assert set(schema.kinds) == {"subjects", "captures", "database", "model", "edit"}
    again = Schema.from_json(schema.to_json())
    assert again.root == schema.root


def test_every_member_is_documented_and_typed():
    schema = current_schema()
    for spec in walk(schema.root):
        assert spec.doc.strip(), f"{spec.name} has no doc"
        for attr in spec.attributes:
            assert attr.doc.strip() and attr.dtype, f"{spec.name}@{attr.name}"
        if isinstance(spec, DatasetSpec):
            assert spec.dtype
            for dim in spec.shape:
                if isinstance(dim, str) and dim != "*":
                    assert dim.removesuffix("+1") in schema.dimensions, (spec.name, dim)
            if spec.index_into:
                assert spec.index_into in schema.dimensions


def test_dimension_scopes_name_wildcards():
    schema = current_schema()
    wildcards = {s.name[1:-1] for s in walk(schema.root) if s.name.startswith("{")}
    for dim in schema.dimensions.values():
        assert dim.scope == "file" or dim.scope in wildcards, dim


def test_lookup_binds_wildcards():
    chain, scope = current_schema().lookup("/videos/S01_anger/pose/rotation")
    assert scope == {"video": "S01_anger"}
    assert chain[-1].name == "rotation" and chain[-1].shape == ("T", 3, 3)
    assert current_schema().lookup("/nonsense/x") is None


def test_ground_truth_and_specs_are_outside_the_content_id():
    schema = current_schema()
    assert not schema.in_identity("/videos/V/ground_truth/coarse")
    assert not schema.in_identity("/specifications/gem3d/1.3.0")
    assert schema.in_identity("/videos/V/coarse")


def test_expression_enum_is_the_fixed_order():
    assert current_schema().enums["expression"] == EXPRESSIONS


@pytest.mark.parametrize("text", ["1.0", "x.1.2", "1.0.0.0", ""])
def test_parse_version_rejects_malformed(text):
    with pytest.raises(ValueError):
        parse_version(text)


def test_optional_if_takes_one_name_or_a_list():
    texture = current_schema().lookup("/videos/V/texture")[0][-1]
    assert texture.optional_if == ("direct", "scanned")
    assert not texture.is_required("database", {"scanned": True})
    assert texture.is_required("database", {"direct": False})
    labels = current_schema().lookup("/videos/V/labels")[0][-1]
    assert labels.optional_if == ("labels_withheld",)


@pytest.mark.parametrize("version", ["1.0.0", "1.1.0"])
def test_files_of_older_minor_versions_still_open_and_validate(example, version):
    """1.1.0 only added optional members and 1.2.0 the `model` kind: a database written with
    an older minor version reads and validates."""
    old = shipped_schema(version).document  # every released minor version ships in schemas/
    assert old["version"] == version and "model" not in old["kinds"]
    p = example()
    with h5py.File(p, "r+") as f:
        del f[SPEC_GROUP]
        f.require_group(SPEC_GROUP).create_dataset(
            version, data=Schema.from_document(old).to_json(), dtype=h5py.string_dtype()
        )
        f.attrs["gem3d_schema_version"] = version
    assert validate(p) == [] and validate(p, against="current") == []
    with open_file(p) as f:
        assert f.schema_version == version and len(f.videos) == 4


def test_every_released_minor_version_ships():
    """The last document of each minor version in the history of gem3d-1.yaml ships in
    schemas/ (validate checks a file against it, not against the copy the file caches)."""
    for version in ("1.0.0", "1.1.0", "1.2.0", "1.3.0", "1.4.0", current_schema().version):
        schema = shipped_schema(version)
        assert schema is not None and schema.version == version
    assert shipped_schema("1.99.0") is None and shipped_schema("not a version") is None
