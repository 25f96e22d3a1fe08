"""Fault injection, crafted files (#24, items 5-11): `gem3d` run as a user would, on files made
to mislead it. Each probe: the exit code, one line on stderr, no traceback, nothing left
behind where the output would go, and the input unchanged."""

import json
import os
from pathlib import Path

import h5py
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from probe import digest, run

from gem3d.dataset.content_id import compute_content_id
from gem3d.dataset.schema import SPEC_GROUP, current_schema

V = "videos/S01_anger"
COARSE = f"/{V}/coarse"


def craft(example, edit) -> Path:
    """A copy of the example database, changed by `edit(h5 file, its folder)`."""
    path = example(name="db.h5")
    with h5py.File(path, "r+") as f:
        edit(f, path.parent)
    return path


def probe(args, watch: Path, inputs: list[Path], *, code: int = 1, cwd: Path | None = None):
    """Run gem3d ARGS and assert a clean failure that changed none of `inputs`."""
    before = {p: digest(p) for p in inputs}
    result = run(args, watch, cwd=cwd)
    if table := os.environ.get("GEM3D_PROBE_TABLE"):  # a row of the suite's table
        with open(table, "a", encoding="utf-8") as fh:
            row = [" ".join(str(a) for a in args[:2]), str(result.code), str(len(result.lines))]
            line = result.lines[0] if result.lines else ""
            fh.write(json.dumps([*row, sorted(result.left_behind), line]) + "\n")
    result.assert_clean_failure(code)
    assert {p: digest(p) for p in inputs} == before
    return result


def system_file(folder: Path, size: int = 1 << 16) -> Path:
    """Bytes standing for a system file a crafted file points at."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "system.bin"
    path.write_bytes(np.random.default_rng(0).bytes(size))
    return path


def external_storage(name: str):
    def edit(f: h5py.File, _: Path) -> None:
        data = f[COARSE][()]
        del f[COARSE]
        f.create_dataset(
            COARSE, shape=data.shape, dtype=data.dtype, external=[(name, 0, data.nbytes)]
        )

    return edit


# -- 7: no data from outside the file ----------------------------------------------------


def test_external_storage_with_a_relative_name_is_never_read(example, tmp_path):
    """HDF5 resolves it against the working directory: run from there, nothing is read."""
    elsewhere = tmp_path / "elsewhere"
    system_file(elsewhere)
    db = craft(example, external_storage("system.bin"))
    for args in (
        ["validate", db],
        ["info", db],
        ["export", "mesh", db, "--video", "S01_anger", "--resolution", "coarse", "-o", "m.ply"],
    ):
        p = probe(args, elsewhere, [db, elsewhere / "system.bin"], cwd=elsewhere)
        assert "external storage in 'system.bin'" in p.stdout + p.stderr
    assert not (elsewhere / "m.ply").exists()


def test_external_storage_with_an_absolute_name(example, tmp_path):
    target = system_file(tmp_path / "outside")
    db = craft(example, external_storage(str(target)))
    p = probe(["validate", db], db.parent, [db, target])
    assert f"{COARSE}: error: external storage in '{target}'" in p.stdout


@pytest.mark.parametrize("name", ["../outside.h5", "side.h5"])
def test_external_links_out_of_the_folder_or_to_nothing(example, tmp_path, name):
    """`side.h5` is not in the folder: HDF5 would look for it in the working directory."""
    db = craft(example, lambda f, _: f.__setitem__(f"{V}/link", h5py.ExternalLink(name, "/x")))
    p = probe(["validate", db], db.parent, [db])
    assert f"/{V}/link: error: external link to {name}:/x" in p.stdout
    if name == "side.h5":
        probe(["export", "mesh", db, "--model", "-o", "m.ply"], db.parent, [db])


def test_a_virtual_dataset_reading_another_file(example, tmp_path):
    def edit(f: h5py.File, folder: Path) -> None:
        data = f[COARSE][()]
        with h5py.File(folder / "side.h5", "w") as side:
            side["coarse"] = data
        del f[COARSE]
        layout = h5py.VirtualLayout(shape=data.shape, dtype=data.dtype)
        layout[...] = h5py.VirtualSource("side.h5", "coarse", shape=data.shape)
        f.create_virtual_dataset(COARSE, layout)

    db = craft(example, edit)
    p = probe(["validate", db], db.parent, [db, db.parent / "side.h5"])
    assert "virtual dataset reads 'side.h5'" in p.stdout
    args = ["export", "mesh", db, "--video", "S01_anger", "--resolution", "coarse", "-o", "m.ply"]
    p = probe(args, db.parent, [db])
    assert "refusing to read outside the file" in p.lines[0]


# -- 5, 6: the schema gem3d ships, the content id recomputed -------------------------------


def test_an_edited_cached_schema_does_not_make_nan_valid(example):
    def edit(f: h5py.File, _: Path) -> None:
        version = f.attrs["gem3d_schema_version"]
        name = f"{SPEC_GROUP}/{version}"
        text = f[name][()].decode().replace('"finite": true', '"finite": false')
        del f[name]
        f.create_dataset(name, data=text, dtype=h5py.string_dtype())
        f[COARSE][0, 0, 0] = np.nan

    db = craft(example, edit)
    p = probe(["validate", db], db.parent, [db])
    assert f"{COARSE}: error: contains NaN" in p.stdout


def test_a_version_gem3d_does_not_ship_is_checked_against_its_cache_saying_so(example):
    def edit(f: h5py.File, _: Path) -> None:
        text = json.loads(f[f"{SPEC_GROUP}/{current_schema().version}"][()].decode())
        text["version"] = "1.99.0"
        del f[SPEC_GROUP]
        f.require_group(SPEC_GROUP)["1.99.0"] = json.dumps(text)
        f.attrs["gem3d_schema_version"] = "1.99.0"
        f.attrs["content_id"] = compute_content_id(f)

    db = craft(example, edit)
    result = run(["validate", db], db.parent)
    assert result.code == 0, result.stderr
    assert "schema 1.99.0 is not shipped with this gem3d" in result.stdout
    assert "checked against the copy cached in the file" in result.stdout


def test_a_stale_content_id_after_a_data_edit(example):
    def edit(f: h5py.File, _: Path) -> None:
        f[COARSE][0, 0, 0] += 1.0

    db = craft(example, edit)
    for args in (["validate", db], ["validate", "--strict", db]):
        p = probe(args, db.parent, [db])
        assert "/@content_id: error: stored sha256:" in p.stdout
        assert "the file changed after it was written" in p.stdout


def test_info_refuses_a_file_failing_its_quick_check(example):
    db = craft(example, lambda f, _: f.__delitem__(f"{V}/pose/rotation"))
    p = probe(["info", db], db.parent, [db])
    assert p.stdout == ""  # no stored content id passed off as current
    assert p.lines[0] == (
        f"Error: {db}:/{V}/pose/rotation: fails a quick check: missing required dataset "
        f"(gem3d validate {db} lists all)"
    )


# -- 10, 11: export and curate say where ---------------------------------------------------


def _coarse(kind: str):
    def edit(f: h5py.File, _: Path) -> None:
        data = f[COARSE][()]
        del f[COARSE]
        if kind == "int64":
            f[COARSE] = data.astype(np.int64)
        elif kind == "nan":
            data[0, 3] = np.nan
            f[COARSE] = data

    return edit


@pytest.mark.parametrize(
    ("kind", "reason"),
    [
        ("missing", "missing dataset"),
        ("int64", "dtype int64, expected float32"),
        ("nan", "contains NaN or inf at frame 0"),
    ],
)
def test_export_mesh_checks_what_it_reads(example, kind, reason):
    db = craft(example, _coarse(kind))
    args = ["export", "mesh", db, "--video", "S01_anger", "--resolution", "coarse", "-o", "m.ply"]
    p = probe(args, db.parent, [db])
    assert p.lines[0] == f"Error: {db}:{COARSE}: {reason}"


def test_curate_names_a_damaged_chunk(example):
    db = example(name="db.h5")
    with h5py.File(db, "r") as f:
        chunk = f[COARSE].id.get_chunk_info(0)
    with open(db, "r+b") as fh:
        fh.seek(chunk.byte_offset + 5)
        byte = fh.read(1)[0]
        fh.seek(chunk.byte_offset + 5)
        fh.write(bytes([byte ^ 0xFF]))
    p = probe(["curate", "drop-video", db, "S02_anger", "-o", "out.h5"], db.parent, [db])
    assert p.lines[0].startswith(f"Error: {db}:{COARSE}: unreadable data: checksum mismatch")


def test_curate_split_names_the_file_and_the_option(example):
    db = example(name="db.h5")
    args = ["curate", "split", db, "--name", "x", "--holdout", "S99", "-o", "out.h5"]
    p = probe(args, db.parent, [db])
    assert p.lines[0] == f"Error: {db}:/subjects: --holdout S99: unknown test subject 'S99'"


# -- 8: publish takes companions by plain name in the folder -------------------------------


@pytest.mark.parametrize("how", ["dotdot", "absolute", "symlink"])
def test_publish_refuses_a_companion_out_of_the_folder(example, example_dir, tmp_path, how):
    outside = tmp_path / "outside"
    outside.mkdir()
    captures = outside / "x.h5"
    captures.write_bytes((example_dir / "captures.h5").read_bytes())
    db = example(name="db.h5")
    name = {"dotdot": "../outside/x.h5", "absolute": str(captures), "symlink": "x.h5"}[how]
    if how == "symlink":
        (db.parent / "x.h5").symlink_to(captures)
    with h5py.File(db, "r+") as f:
        f.attrs["raw_companion"] = name
        f.attrs["content_id"] = compute_content_id(f)
    p = probe(["publish", db, tmp_path / "pub"], tmp_path, [db, captures])
    assert p.lines[0].startswith(f"Error: {db}:/@raw_companion: raw companion {name!r}")


def test_verify_refuses_a_manifest_naming_a_file_out_of_the_folder(example, tmp_path):
    pub = tmp_path / "pub"
    assert run(["publish", example(name="db.h5"), pub], tmp_path).code == 0
    outside = tmp_path / "x.bin"
    outside.write_bytes(b"x")
    manifest = json.loads((pub / "manifest.json").read_text())
    manifest["files"].append({"name": "../x.bin", "bytes": 1, "sha256": digest(outside)})
    (pub / "manifest.json").write_text(json.dumps(manifest))
    p = probe(["-q", "verify", pub], pub, [pub / "manifest.json", outside])
    assert "lists '../x.bin', not a plain file of the folder" in p.lines[0]


# -- 9: names, hypothesis-generated, at the command line -----------------------------------

NOT_IDS = st.one_of(
    st.sampled_from(["", "a/b", "..", ".", "-x", "a b", "S01\n"]),
    st.text(st.characters(blacklist_characters="\0", blacklist_categories=("Cs",)), max_size=8),
).filter(lambda n: not n[:1].isascii() or not n[:1].isalnum() or not n.isascii() or
         any(not (c.isalnum() or c in "_.-") for c in n))  # fmt: skip


@settings(max_examples=3, deadline=None)
@given(name=NOT_IDS)
def test_curate_refuses_a_name_that_is_not_an_id(example_dir, tmp_path_factory, name):
    folder = tmp_path_factory.mktemp("names")
    db = folder / "db.h5"
    db.write_bytes((example_dir / "database.h5").read_bytes())
    for args in (
        ["curate", "rename-subject", "-o", folder / "out.h5", db, "S01", "--", name],
        ["curate", "split", db, "--loso", "-o", folder / "out.h5", "--name", name],
    ):
        p = probe(args, folder, [db])
        assert "id" in p.lines[0] and str(db) in p.lines[0]
