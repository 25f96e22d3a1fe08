"""Protocols drawn on a database: folds of subjects, recorded with its content id."""

from __future__ import annotations

import pytest

from gem3d.dataset import GemFile
from gem3d.eval.protocols import Protocol, ProtocolError, protocol


def test_loso_kfold_and_stored_splits(direct_db):
    with GemFile(direct_db) as f:
        loso, two = protocol(f, "loso"), protocol(f, "kfold-2")
        stored = protocol(f, "split:loso")
        content_id = f.content_id
    assert loso.database_content_id == content_id
    assert [test for _, test in loso.folds.values()] == [["S01"], ["S02"], ["S03"]]
    assert sorted(s for _, test in two.folds.values() for s in test) == ["S01", "S02", "S03"]
    assert stored.folds == loso.folds and stored.name == "split:loso"
    assert loso.test_subjects() == {"S01": "fold0", "S02": "fold1", "S03": "fold2"}
    back = Protocol.from_dict(loso.to_dict())
    assert back == loso and back.differences(loso) == []
    assert two.differences(loso) == ["name", "folds"]


@pytest.mark.parametrize(
    ("name", "message"),
    [("lopo", "unknown protocol"), ("kfold-7", "k must be between"), ("split:x", "no split")],
)
def test_bad_protocols_say_why(direct_db, name, message):
    with GemFile(direct_db) as f, pytest.raises(Exception, match=message):
        protocol(f, name)


def test_a_subject_both_training_and_tested_is_refused():
    with pytest.raises(ProtocolError, match="S01 both trains and is tested"):
        Protocol("bad", {"fold0": (["S01", "S02"], ["S01"])}, "")
