"""The dataset commands through click's CliRunner, good and bad input."""

import json

import h5py
import pytest
from click.testing import CliRunner

from gem3d.dataset import open_file, validate
from gem3d.dataset.content_id import compute_content_id
from gem3d.tools.cli.main import cli


def run(*args, code=0):
    result = CliRunner().invoke(cli, [str(a) for a in args])
    assert result.exit_code == code, result.output
    return result


def one_line_error(result):
    lines = [line for line in result.stderr.strip().splitlines() if line]
    assert len(lines) == 1 and lines[0].startswith("Error: ") and "Traceback" not in result.output
    return lines[0]


def test_validate_good_and_bad(example):
    ok = run("validate", example())
    assert "valid (0 errors" in ok.output
    p = example(name="bad.h5")
    with h5py.File(p, "r+") as f:
        f["videos/S01_anger"].attrs["expression"] = "angry"
        f["videos/S01_anger/coarse"][0, 0, 0] = float("nan")
    bad = run("validate", p, code=1)
    assert "videos/S01_anger@expression: error: unknown value 'angry'" in bad.output
    assert "videos/S01_anger/coarse: error: contains NaN" in bad.output
    as_json = json.loads(run("validate", "--json", p, code=1).stdout)
    assert {i["severity"] for i in as_json} == {"error"}


def test_validate_strict_warnings(example):
    """A member the schema does not know is a warning (in a file written with it: its content
    id counts it); added after writing, the stale content id is an error."""
    p = example()
    with h5py.File(p, "r+") as f:
        f["extra"] = 1
    assert "/@content_id: error: stored sha256:" in run("validate", p, code=1).output
    with h5py.File(p, "r+") as f:
        f.attrs["content_id"] = compute_content_id(f)
    run("validate", p)
    run("validate", "--strict", p, code=1)


def test_validate_non_hdf5(tmp_path):
    junk = tmp_path / "x.h5"
    junk.write_bytes(b"\x89HDF junk")
    result = run("validate", junk, code=1)
    assert "not an HDF5 file" in result.output


def test_info(example):
    out = run("info", example()).stdout
    assert "kind            database" in out and "content id      sha256:" in out
    assert "S01" in out and "anger" in out
    assert "neutrals        first_frame 2" in out  # where each subject's neutral comes from
    data = json.loads(run("info", "--json", example("captures")).stdout)
    assert data["kind"] == "captures" and data["videos"] == 4 and data["neutrals"] == {}


@pytest.mark.parametrize(
    "args, message",
    [
        (["info", "{junk}"], "not an HDF5 file"),
        (["info", "{missing}"], "no such file"),
        (
            ["curate", "split", "{captures}", "--name", "x", "--loso", "-o", "{out}"],
            "this needs a 'database' file",
        ),
        (["curate", "drop-video", "{db}", "nope", "-o", "{out}"], "no video 'nope'"),
        (["curate", "drop-subject", "{db}", "S09", "-o", "{out}"], "no subject 'S09'"),
        (
            ["curate", "rename-subject", "{db}", "S01", "S02", "-o", "{out}"],
            "duplicate subject id 'S02'",
        ),
        (["curate", "drop-video", "{db}", "S01_anger", "-o", "{db}"], "pass --in-place"),
        (
            ["export", "mesh", "{db}", "--video", "S01_anger", "--frame", "99", "-o", "{out}.ply"],
            "no frame 99",
        ),
        (
            ["export", "mesh", "{captures}", "--model", "-o", "{out}.ply"],
            "this needs a 'subjects' or 'database'",
        ),
        (["export", "texture", "{db}", "--subject", "S09", "-o", "{out}.png"], "no subject 'S09'"),
        (["publish", "{db}", "{pub}", "--withhold-labels", "holdout"], "needs --key FILE"),
        (["verify", "{pub}"], "unreadable manifest"),
    ],
)
def test_bad_input_is_one_clear_line(example, tmp_path, args, message):
    (tmp_path / "junk.h5").write_text("not hdf5")
    names = {
        "junk": tmp_path / "junk.h5",
        "missing": tmp_path / "missing.h5",
        "db": example(),
        "captures": example("captures"),
        "out": tmp_path / "out",
        "pub": tmp_path / "pub",
    }
    before = names["db"].read_bytes()
    result = run(*[a.format(**names) for a in args], code=1)
    line = one_line_error(result)
    assert message in line, line
    assert names["db"].read_bytes() == before
    assert not (tmp_path / "out").exists() and not list(tmp_path.glob(".*partial"))


def test_curate_commands(example, tmp_path):
    db = example()
    run("curate", "drop-video", db, "S01_anger", "-o", tmp_path / "a.h5")
    run("curate", "rename-subject", tmp_path / "a.h5", "S02", "P2", "--in-place")
    run(
        "curate",
        "split",
        tmp_path / "a.h5",
        "--name",
        "k2",
        "--kfold",
        "2",
        "--seed",
        "3",
        "--in-place",
    )
    run("curate", "split", tmp_path / "a.h5", "--name", "ho", "--holdout", "P2", "--in-place")
    run("curate", "split", tmp_path / "a.h5", "--name", "loso", "--loso", "--in-place")
    run("curate", "drop-subject", tmp_path / "a.h5", "S01", "-o", tmp_path / "b.h5")
    run("validate", tmp_path / "b.h5")
    with open_file(tmp_path / "a.h5") as f:
        assert (
            sorted(f["splits"]) == ["ho", "holdout", "k2", "loso"] and "S01_anger" not in f.videos
        )
        assert f["splits/k2"].attrs["seed"] == 3
    with open_file(tmp_path / "b.h5") as f:
        assert set(f.subjects) == {"P2"} and "splits" in f
    usage = run(
        "curate",
        "split",
        db,
        "--name",
        "x",
        "--loso",
        "--kfold",
        "2",
        "-o",
        tmp_path / "c.h5",
        code=2,
    )
    assert "exactly one of" in usage.output
    assert "give -o/--output" in run("curate", "drop-video", db, "S01_anger", code=2).output


def test_merge_command(tmp_path):
    from gem3d.dataset.example import write_example

    write_example(tmp_path / "a.h5", n_subjects=1, seed=1)
    write_example(tmp_path / "b.h5", n_subjects=1, seed=2)
    result = run(
        "curate", "merge", tmp_path / "a.h5", tmp_path / "b.h5", "-o", tmp_path / "m.h5", code=1
    )
    assert "duplicate subject id 'S01'" in one_line_error(result)
    run("curate", "rename-subject", tmp_path / "b.h5", "S01", "S02", "--in-place")
    with h5py.File(tmp_path / "b.h5", "r+") as f:
        for v in list(f["videos"]):
            f.move(f"videos/{v}", f"videos/b_{v}")
    run("curate", "merge", tmp_path / "a.h5", tmp_path / "b.h5", "-o", tmp_path / "m.h5")
    run("validate", tmp_path / "m.h5")


def test_export_commands(example, tmp_path):
    db, subjects, captures = example(), example("subjects"), example("captures")
    run(
        "export",
        "mesh",
        db,
        "--video",
        "S01_anger",
        "--frame",
        "2",
        "--resolution",
        "coarse",
        "-o",
        tmp_path / "a.ply",
    )
    run("export", "mesh", db, "--video", "S01_anger", "--local", "-o", tmp_path / "b.obj")
    run("export", "mesh", subjects, "--subject", "S01", "-o", tmp_path / "c.ply")
    run("export", "mesh", db, "--model", "-o", tmp_path / "d.obj")
    run("export", "texture", db, "--video", "S01_anger", "--frame", "1", "-o", tmp_path / "t.png")
    run("export", "texture", subjects, "--subject", "S02", "-o", tmp_path / "albedo.png")
    run(
        "export",
        "texture",
        captures,
        "--video",
        "S01_anger",
        "--field",
        "complement",
        "-o",
        tmp_path / "f.png",
    )
    for name in ("a.ply", "b.obj", "c.ply", "d.obj", "t.png", "albedo.png", "f.png"):
        assert (tmp_path / name).stat().st_size > 0
    assert "f 1" in (tmp_path / "d.obj").read_text() or "f " in (tmp_path / "d.obj").read_text()


def test_publish_and_verify_commands(example, tmp_path):
    db = example()
    published = run("publish", db, tmp_path / "pub", "--license", "CC-BY-4.0")
    assert "CC-BY-4.0" in (tmp_path / "pub" / "DATASHEET.md").read_text()
    verified = run("verify", tmp_path / "pub")
    for result in (published, verified):  # the checksums' progress bar, on stderr
        assert "checksums" in result.stderr and "100%" in result.stderr
    run(
        "publish",
        db,
        tmp_path / "hidden",
        "--withhold-labels",
        "holdout",
        "--key",
        tmp_path / "key.json",
    )
    run("verify", tmp_path / "hidden")
    with open(tmp_path / "pub" / "database.h5", "r+b") as fh:
        fh.seek(-100, 2)
        fh.write(b"x")
    result = run("verify", tmp_path / "pub", code=1)
    assert "sha256 differs" in result.output


def test_demo(tmp_path, monkeypatch):
    from dataclasses import replace

    from gem3d.eval.methods import METHODS
    from gem3d.tools.cli import demo
    from gem3d.tools.synth import population

    monkeypatch.setitem(
        population.PRESETS,
        "quick",
        replace(population.PRESETS["quick"], n_subjects=2, texture_size=128),
    )
    # the paper's method and one baseline (each method's own tests cover the others)
    monkeypatch.setattr(demo, "METHODS", {k: METHODS[k] for k in ("gem3d", "nn-raw")})
    result = run("demo", "--out", tmp_path / "demo")
    assert "kind            database" in result.stdout and "1-NN local deformation" in result.stdout
    assert (
        "valid" in result.stderr
        and (tmp_path / "demo" / "contact-sheet.png").stat().st_size > 10_000
        and (tmp_path / "demo" / "registered-fit.png").stat().st_size > 10_000
    )
    # the manifold trained on the database built from captures, one subject held out
    assert "trained" in result.stdout and "(S02 held out)" in result.stdout
    assert validate(tmp_path / "demo" / "model.h5") == []
    assert (tmp_path / "demo" / "manifold.png").stat().st_size > 10_000
    assert "edited S02_" in result.stdout and "F fired on" in result.stdout
    edit = tmp_path / "demo" / "edit"
    assert validate(edit / "edit.h5") == [] and (edit / "edit.gif").stat().st_size > 10_000
    # the evaluation: both methods over two one-subject folds (a one-subject manifold's graph
    # falls apart and is joined), ranked, and a report
    assert "Leaderboard, leave-one-subject-out" in result.stdout and "| nn-raw |" in result.stdout
    assert "| gem3d |" in result.stdout
    assert (tmp_path / "demo" / "report" / "index.html").exists()
    assert (tmp_path / "demo" / "leaderboard.html").exists()
    # its edits are scored against the truth of the subjects file it was built from
    out = tmp_path / "demo"
    submission = [out / "results" / "gem3d.json", "--db", out / "database.h5", "--json"]
    editing = json.loads(run("eval", "check", *submission, "--subjects", out / "subjects.h5")
                         .stdout)["editing"]  # fmt: skip
    assert editing["trigger_videos"] == 2 and editing["outside_identical"] == 1.0
    assert json.loads(run("eval", "check", *submission).stdout)["editing"] is None
    wrong = run("eval", "check", *submission, "--subjects", out / "captures.h5", code=1)
    assert "captures" in one_line_error(wrong)


def test_interrupted_curation_command_leaves_input_and_no_output(example, tmp_path, monkeypatch):
    db = example()
    before = db.read_bytes()
    real_copy = h5py.Group.copy

    def copy_then_fail(self, source, dest, name=None, **kwargs):
        if str(name).startswith("S01_"):  # midway through copying the videos
            raise OSError("disk full")
        return real_copy(self, source, dest, name=name, **kwargs)

    monkeypatch.setattr(h5py.Group, "copy", copy_then_fail)
    result = CliRunner().invoke(cli, ["curate", "drop-subject", str(db), "S02", "--in-place"])
    assert result.exit_code != 0
    result = CliRunner().invoke(
        cli, ["curate", "drop-video", str(db), "S01_anger", "-o", str(tmp_path / "o.h5")]
    )
    assert result.exit_code != 0
    assert db.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == [db.name]
