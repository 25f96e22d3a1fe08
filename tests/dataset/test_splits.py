import pytest

from gem3d.dataset import splits

SUBJECTS = ["S01", "S02", "S03", "S04", "S05"]


def covers(folds):
    tests = [s for _, test in folds.values() for s in test]
    return sorted(tests) == SUBJECTS and all(not set(tr) & set(te) for tr, te in folds.values())


def test_holdout():
    folds = splits.holdout(SUBJECTS, ["S02", "S04"])
    assert folds == {"fold0": (["S01", "S03", "S05"], ["S02", "S04"])}
    with pytest.raises(ValueError, match="unknown test subject"):
        splits.holdout(SUBJECTS, ["S09"])
    with pytest.raises(ValueError):
        splits.holdout(SUBJECTS, SUBJECTS)


def test_leave_one_subject_out():
    folds = splits.leave_one_subject_out(SUBJECTS)
    assert len(folds) == 5 and covers(folds)
    assert all(len(test) == 1 and len(train) == 4 for train, test in folds.values())


def test_kfold_is_seeded_and_balanced():
    a, b = splits.kfold(SUBJECTS, 2, seed=7), splits.kfold(SUBJECTS, 2, seed=7)
    assert a == b and covers(a)
    assert sorted(len(t) for _, t in a.values()) == [2, 3]
    assert any(splits.kfold(SUBJECTS, 2, seed=s) != a for s in range(8, 20))
    with pytest.raises(ValueError):
        splits.kfold(SUBJECTS, 6, seed=0)
