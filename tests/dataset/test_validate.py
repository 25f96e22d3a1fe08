"""One test per violation class: the validator names the HDF5 path and the reason."""

import importlib
import os
import stat

import h5py
import numpy as np

from gem3d.dataset import Severity, validate, validate_isolated

V = "/videos/S01_anger"


def errors(path, **kw):
    return [i for i in validate(path, **kw) if i.severity is Severity.ERROR]


def assert_caught(path, where, reason, **kw):
    found = errors(path, **kw)
    assert any(i.path == where and reason in i.reason for i in found), found


def edit(path, fn):
    with h5py.File(path, "r+") as f:
        fn(f)
    return path


def test_missing_required_dataset(example):
    p = edit(example(), lambda f: f.__delitem__(f"{V}/pose/rotation"))
    assert_caught(p, f"{V}/pose/rotation", "missing required dataset")


def test_missing_required_group(example):
    p = edit(example(), lambda f: f.__delitem__("model"))
    assert_caught(p, "/model", "missing required group")


def test_missing_required_attribute(example):
    p = edit(example(), lambda f: f[V].attrs.__delitem__("fps"))
    assert_caught(p, f"{V}@fps", "missing required attribute")


def replace(f, path, data):
    del f[path]
    f.create_dataset(path, data=data)


def test_wrong_dtype(example):
    p = edit(
        example(), lambda f: replace(f, f"{V}/coarse", f[f"{V}/coarse"][()].astype(np.float64))
    )
    assert_caught(p, f"{V}/coarse", "dtype float64, expected float32")


def test_wrong_shape(example):
    p = edit(example(), lambda f: replace(f, f"{V}/coarse", f[f"{V}/coarse"][:, :, :2]))
    assert_caught(p, f"{V}/coarse", "a dimension is 2, expected 3")


def test_inconsistent_named_dimension(example):
    p = edit(example(), lambda f: replace(f, f"{V}/dense", f[f"{V}/dense"][:-1]))
    assert_caught(p, f"{V}/dense", "dimension T = 3 here but 4")


def test_file_wide_dimension_ties_model_and_videos(example):
    p = edit(example(), lambda f: replace(f, f"{V}/coarse", f[f"{V}/coarse"][:, :-1]))
    assert_caught(p, f"{V}/coarse", "dimension V = 15 here but 16")


def test_nan_in_vertices(example):
    def put_nan(f):
        f[f"{V}/coarse"][2, 3, 1] = np.nan

    assert_caught(edit(example(), put_nan), f"{V}/coarse", "NaN or inf (first at index 2)")


def test_unknown_expression_name(example):
    p = edit(example(), lambda f: f[V].attrs.__setitem__("expression", "angry"))
    assert_caught(p, f"{V}@expression", "unknown value 'angry'")


def test_broken_reference(example):
    p = edit(example(), lambda f: f[V].attrs.__setitem__("subject", "S99"))
    assert_caught(p, f"{V}@subject", "refers to 'S99', which is not in /subjects")


def test_split_names_unknown_subject(example):
    p = edit(
        example(),
        lambda f: replace(f, "/splits/holdout/fold0/test", np.array(["S77"], dtype=object)),
    )
    assert_caught(p, "/splits/holdout/fold0/test", "refers to 'S77'")


def test_index_out_of_range(example):
    def bad_face(f):
        f["model/coarse/faces"][0, 0] = 99

    assert_caught(edit(example(), bad_face), "/model/coarse/faces", "index out of range [0, 16)")


def test_ragged_offsets_inconsistent(example):
    def bad(f):
        f[f"{V}/range/offsets"][-1] += 5

    assert_caught(edit(example(), bad), f"{V}/range/offsets", "offsets end at")


def test_unknown_reason_code(example):
    def bad(f):
        f[f"{V}/flags/reason"][1] = 200

    assert_caught(edit(example(), bad), f"{V}/flags/reason", "outside the 11 known codes")


def test_wrong_attribute_type(example):
    p = edit(example(), lambda f: f[V].attrs.__setitem__("fps", "thirty"))
    assert_caught(p, f"{V}@fps", "not of type float64")


def test_bad_member_id(example):
    p = edit(example(), lambda f: f.move(V, "/videos/bad id!"))
    assert_caught(p, "/videos/bad id!", "bad id")


def test_unknown_items_are_warnings(example):
    p = edit(example(), lambda f: f.create_dataset(f"{V}/extra", data=[1]))
    found = validate(p)
    assert [(i.path, i.severity) for i in found] == [(f"{V}/extra", Severity.WARNING)]


def test_item_of_another_kind_is_a_warning(example):
    p = edit(
        example("captures"),
        lambda f: f.create_dataset(f"{V}/texture", data=np.zeros((4, 24, 32, 3), np.uint8)),
    )
    assert any("not part of a 'captures' file" in i.reason for i in validate(p))


def test_wrong_kind_attribute(example):
    p = edit(example(), lambda f: f.attrs.__setitem__("gem3d_kind", "spreadsheet"))
    assert_caught(p, "/@gem3d_kind", "unknown file kind")


def test_newer_major_version(example):
    p = edit(example(), lambda f: f.attrs.__setitem__("gem3d_schema_version", "2.0.0"))
    assert_caught(p, "/", "newer than this gem3d reads")


def test_missing_cached_schema_falls_back_to_current(example):
    """Checked against the shipped schema by default, the missing cache is one missing group;
    asked for the cached copy, validate says it is missing and uses the current schema."""
    p = edit(example(), lambda f: f.__delitem__("specifications"))
    found = [(i.path, i.reason) for i in errors(p)]
    assert found == [("/specifications", "missing required group")]
    found = errors(p, against="cached")
    assert "cached schema document is missing" in found[0].reason
    assert [i.path for i in found[1:]] == ["/specifications"]


def test_changed_bytes_caught_by_checksum(example):
    p = example()
    with h5py.File(p, "r") as f:
        info = f[f"{V}/texture"].id.get_chunk_info(0)
    with open(p, "r+b") as fh:
        fh.seek(info.byte_offset + 10)
        byte = fh.read(1)
        fh.seek(info.byte_offset + 10)
        fh.write(bytes([byte[0] ^ 0xFF]))
    assert_caught(p, f"{V}/texture", "checksum mismatch")
    assert not any(i.path == f"{V}/texture" for i in validate(p, check_data=False))


def test_not_hdf5_and_truncated(tmp_path, example):
    junk = tmp_path / "junk.h5"
    junk.write_text("hello")
    assert_caught(junk, "/", "not an HDF5 file")
    p = example()
    size = os.path.getsize(p)
    with open(p, "r+b") as fh:
        fh.truncate(size // 2)
    assert_caught(p, "/", "truncated or corrupt")
    assert_caught(tmp_path / "missing.h5", "/", "no such file")


def test_external_link_out_of_folder(example, tmp_path):
    outside = tmp_path.parent / f"{tmp_path.name}-outside.h5"
    with h5py.File(outside, "w") as g:
        g["x"] = 1
    p = edit(example(), lambda f: f.__setitem__(f"{V}/link", h5py.ExternalLink(str(outside), "/x")))
    assert_caught(p, f"{V}/link", "external link")
    inside = tmp_path / "side.h5"
    with h5py.File(inside, "w") as g:
        g["x"] = 1
    q = edit(
        example(name="q.h5"),
        lambda f: f.__setitem__(f"{V}/link", h5py.ExternalLink("side.h5", "/x")),
    )
    assert not errors(q) and any("external link" in i.reason for i in validate(q))


def test_virtual_dataset_and_external_storage_out_of_folder(example, tmp_path):
    src = tmp_path.parent / f"{tmp_path.name}-src.h5"
    with h5py.File(src, "w") as g:
        g["x"] = np.arange(4.0)

    def add(f):
        layout = h5py.VirtualLayout(shape=(4,), dtype="f8")
        layout[:] = h5py.VirtualSource(str(src), "x", shape=(4,))
        f.create_virtual_dataset(f"{V}/vds", layout)
        raw = tmp_path.parent / f"{tmp_path.name}-raw.bin"
        raw.write_bytes(b"\0" * 32)
        f.create_dataset(f"{V}/ext", shape=(4,), dtype="f8", external=[(str(raw), 0, 32)])

    p = edit(example(), add)
    assert_caught(p, f"{V}/vds", "virtual dataset")
    assert_caught(p, f"{V}/ext", "external storage")


def test_isolated_validation_matches_and_survives_a_crash(example, tmp_path, monkeypatch):
    p = edit(example(), lambda f: f[V].attrs.__setitem__("expression", "angry"))
    assert validate_isolated(p) == validate(p)
    crasher = tmp_path / "crash.sh"
    crasher.write_text("#!/bin/sh\nkill -SEGV $$\n")
    crasher.chmod(crasher.stat().st_mode | stat.S_IEXEC)
    monkeypatch.setattr(
        importlib.import_module("gem3d.dataset.validate").sys, "executable", str(crasher)
    )
    found = validate_isolated(p)
    assert len(found) == 1 and "crashed" in found[0].reason and "signal 11" in found[0].reason
