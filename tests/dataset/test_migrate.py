import h5py
import pytest

from gem3d.dataset import GemFileError, migrate, open_file, validate
from gem3d.dataset.curate import copy_tree
from gem3d.dataset.schema import current_schema


def test_old_major_is_refused_with_a_pointer_to_migration(example):
    p = example()
    with h5py.File(p, "r+") as f:
        f.attrs["gem3d_schema_version"] = "0.9.0"
    with pytest.raises(GemFileError, match="migrate it first"):
        open_file(p)


def test_registered_migration_upgrades_to_a_valid_file(example, tmp_path, monkeypatch):
    p = example()
    with h5py.File(p, "r+") as f:
        f.attrs["gem3d_schema_version"] = "0.9.0"
        f.move("videos", "clips")  # pretend major 0 called videos 'clips'

    def from_0(old, out):
        copy_tree(old, out.h5, {"/clips"})
        old.copy(old["clips"], out.h5, name="videos")

    monkeypatch.setitem(migrate.MIGRATIONS, 0, from_0)
    new = tmp_path / "new.h5"
    content_id = migrate.upgrade(p, new)
    assert validate(new) == []
    with open_file(new) as f:
        assert f.schema_version == current_schema().version and f.content_id == content_id
        assert len(f.videos) == 4


def test_no_migration_registered(example, tmp_path):
    p = example()
    with h5py.File(p, "r+") as f:
        f.attrs["gem3d_schema_version"] = "0.1.0"
    with pytest.raises(GemFileError, match="no migration"):
        migrate.upgrade(p, tmp_path / "x.h5")
    with pytest.raises(GemFileError, match="nothing to migrate"):
        migrate.upgrade(example(name="current.h5"), tmp_path / "y.h5")


@pytest.mark.parametrize(
    ("version", "added"),
    [
        ("1.3.0", ("frame_reason", "implausible_landmarks")),
        ("1.4.0", ("neutral_source", "neutral_scan")),
    ],
)
def test_a_file_of_an_older_minor_version_migrates_to_the_current(
    example, tmp_path, version, added
):
    """1.4.0 only adds the frame reason implausible_landmarks, 1.5.0 the neutral source
    neutral_scan: a file of an older minor version is valid as it is, and its migration
    copies it whole under the current version and schema."""
    from gem3d.dataset.schema import SPEC_GROUP, Schema, shipped_schema

    p = example()
    old = shipped_schema(version)
    enum, value = added
    assert value not in old.enums[enum] and value in current_schema().enums[enum]
    with h5py.File(p, "r+") as f:
        del f[SPEC_GROUP]
        f.require_group(SPEC_GROUP).create_dataset(
            version, data=Schema.from_document(old.document).to_json(), dtype=h5py.string_dtype()
        )
        f.attrs["gem3d_schema_version"] = version
    assert validate(p) == []
    new = tmp_path / "new.h5"
    content_id = migrate.upgrade(p, new)
    assert validate(new) == []
    with open_file(p) as before, open_file(new) as after:
        assert after.schema_version == current_schema().version == "1.5.0"
        assert after.content_id == content_id and list(after.videos) == list(before.videos)
        for vid in before.videos:
            path = f"videos/{vid}/coarse"
            assert (before.h5[path][()] == after.h5[path][()]).all()
    with pytest.raises(GemFileError, match="nothing to migrate"):
        migrate.upgrade(new, tmp_path / "again.h5")
