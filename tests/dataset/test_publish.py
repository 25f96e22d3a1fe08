import json

import pytest

from gem3d.dataset import GemFileError, open_file, validate
from gem3d.dataset.publish import publish, verify


def test_publish_and_verify(example, tmp_path):
    db = example()
    manifest = json.loads(publish(db, tmp_path / "pub").read_text())
    assert {e["name"] for e in manifest["files"]} == {"database.h5", "DATASHEET.md"}
    with open_file(db) as f:
        assert manifest["database_content_id"] == f.content_id
    assert verify(tmp_path / "pub") == []
    sheet = (tmp_path / "pub" / "DATASHEET.md").read_text()
    assert "2 subjects, 4 videos, 16 frames" in sheet and "| S01 |" in sheet


def test_verify_catches_changes(example, tmp_path):
    publish(example(), tmp_path / "pub")
    (tmp_path / "pub" / "DATASHEET.md").write_text("edited")
    (tmp_path / "pub" / "stray.txt").write_text("x")
    problems = verify(tmp_path / "pub")
    assert any("DATASHEET.md" in p for p in problems) and any(
        "not in the manifest" in p for p in problems
    )
    assert "unreadable manifest" in verify(tmp_path)[0]


def test_withheld_labels(example, tmp_path):
    key = tmp_path / "key.json"
    publish(example(), tmp_path / "pub", withhold="holdout", key_path=key)
    published = tmp_path / "pub" / "database.h5"
    assert validate(published) == [] and verify(tmp_path / "pub") == []
    with open_file(published) as f:
        hidden = [v for v in f.videos.values() if v.subject == "S02"]
        hidden_ids = {v.id for v in hidden}
        assert hidden and all(v.attrs.get("labels_withheld") for v in hidden)
        assert all(
            "expression" not in v.attrs and "labels" not in v and "ground_truth" not in v
            for v in hidden
        )
        kept = [v for v in f.videos.values() if v.subject == "S01"]
        assert all("labels" in v and v.expression for v in kept)
    answers = json.loads(key.read_text())
    assert answers["split"] == "holdout" and set(answers["videos"]) == hidden_ids
    assert answers["videos"]["S02_anger"]["expression"] == "anger"


def test_publish_refuses_bad_input(example, tmp_path):
    with pytest.raises(GemFileError, match="no split 'nope'"):
        publish(example(), tmp_path / "a", withhold="nope", key_path=tmp_path / "k.json")
    with pytest.raises(GemFileError, match="this needs a 'database' file"):
        publish(example("captures"), tmp_path / "b")
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_publish_and_verify_report_every_byte_they_hash(example, tmp_path):
    calls = []
    manifest = json.loads(
        publish(
            example(), tmp_path / "pub", progress=lambda n, total: calls.append((n, total))
        ).read_text()
    )
    size = sum(e["bytes"] for e in manifest["files"])
    assert calls and sum(n for n, _ in calls) == size
    assert {total for _, total in calls} == {size}
    again = []
    assert verify(tmp_path / "pub", progress=lambda n, total: again.append((n, total))) == []
    assert sum(n for n, _ in again) == size and {t for _, t in again} == {size}
