"""Submissions checked and rescored: tampering found, a withheld copy scored from its key."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from gem3d.dataset import GemFile
from gem3d.dataset.publish import publish
from gem3d.eval.baselines import NearestNeighbour
from gem3d.eval.check import pairs_of, problems, read_key, rescore
from gem3d.eval.protocols import protocol
from gem3d.eval.results_file import read_results
from gem3d.eval.run import run_protocol
from gem3d.tools.cli.main import cli


def run(*args, code=0):
    result = CliRunner().invoke(cli, [str(a) for a in args])
    assert result.exit_code == code, result.output
    return result


@pytest.fixture(scope="module")
def held_out(direct_db, tmp_path_factory):
    """The database with a holdout split (S03 tested), and nn-raw's results on it."""
    folder = tmp_path_factory.mktemp("holdout")
    db = folder / "db.h5"
    run("curate", "split", direct_db, "--name", "heldout", "--holdout", "S03", "-o", db)
    with GemFile(db) as f:
        drawn = protocol(f, "split:heldout")
    run_protocol(db, NearestNeighbour(), "nn-raw", drawn, folder / "nn.json")
    return db, folder / "nn.json"


def test_a_complete_submission_has_no_problems_and_rescores(held_out):
    db, path = held_out
    results = read_results(path)
    with GemFile(db) as f:
        assert problems(results, f) == []
        scores = rescore(pairs_of(results, f), n_resamples=200)
    assert scores.overall["n_videos"] == 6 and set(scores.subjects) == {"S03"}
    low, high = scores.intervals["frame_accuracy"]
    assert low <= scores.overall["frame_accuracy"] <= high


def tampered(path, tmp_path, change) -> object:
    doc = json.loads(path.read_text())
    change(doc)
    out = tmp_path / "tampered.json"
    out.write_text(json.dumps(doc))
    return read_results(out)


@pytest.mark.parametrize(
    ("change", "found"),
    [
        (lambda d: d["videos"].pop("S03_fear"), "1 held-out videos missing (first S03_fear)"),
        (lambda d: d["protocol"].update(database_content_id="sha256:0"), "made on database"),
        (lambda d: d["videos"]["S03_fear"]["posterior"].pop(), "posterior of shape"),
        (lambda d: d["videos"]["S03_fear"].update(fold="fold9"), "fold differs"),
        (lambda d: d["videos"]["S03_fear"]["posterior"][0].append("x"), "not a table of numbers"),
        (lambda d: d["videos"]["S03_fear"]["posterior"][1].__setitem__(0, 2.0), "outside [0, 1]"),
        (
            lambda d: d["protocol"]["folds"]["fold0"].update(train=["S01", "S03"], test=["S02"]),
            "not protocol",
        ),
    ],
)
def test_tampered_submissions_are_caught(held_out, tmp_path, change, found):
    db, path = held_out
    with GemFile(db) as f:
        assert any(found in p for p in problems(tampered(path, tmp_path, change), f))


def test_a_copy_with_withheld_labels_is_scored_from_its_key(held_out, tmp_path):
    db, path = held_out
    key = tmp_path / "answers.json"
    manifest = publish(db, tmp_path / "pub", withhold="heldout", key_path=key)
    copy = manifest.parent / db.name
    with GemFile(copy) as f:
        assert f.video("S03_anger").attrs.get("labels_withheld")
        drawn = protocol(f, "split:heldout")
    submitted = run_protocol(copy, NearestNeighbour(), "nn-raw", drawn, tmp_path / "sub.json")
    assert submitted.protocol.database_content_id == json.loads(manifest.read_text())[
        "database_content_id"]  # fmt: skip
    with GemFile(copy) as f:
        assert problems(submitted, f) == []
        from_key = rescore(pairs_of(submitted, f, read_key(key)), n_resamples=100).overall
    with GemFile(db) as f:
        original = rescore(pairs_of(read_results(path), f), n_resamples=100).overall
    # the same method, scored from the key instead of the labels (NaN: no transition videos)
    assert from_key.keys() == original.keys()
    assert all(np.isclose(from_key[k], original[k], equal_nan=True) for k in original)
    refused = run("eval", "check", tmp_path / "sub.json", "--db", copy, code=1)
    assert "not in the answer key (--key)" in refused.stderr
    scored = run("eval", "check", tmp_path / "sub.json", "--db", copy, "--key", key)
    assert "| 1 | nn-raw |" in scored.stdout
