"""Training on a --direct database: the model file, held-out subjects, the commands."""

from __future__ import annotations

import shutil

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from gem3d.dataset import GemFile, validate
from gem3d.dataset.schema import EXPRESSIONS
from gem3d.tools.cli.main import cli
from gem3d.tools.manifold.local_deformation import local_meshes, neutral_meshes
from gem3d.tools.manifold.model_file import read_model, write_model
from gem3d.tools.manifold.training import OwnDeformation, TrainingParams, coarse_transfer, train

PARAMS = TrainingParams(length=20, n_clusters=12, n_components=20, n_neighbors=8)


@pytest.fixture(scope="module")
def trained(direct_db):
    with GemFile(direct_db) as f:
        return train(f, ["S01", "S02"], PARAMS)


def test_training_learns_the_papers_pieces(trained):
    assert trained.subjects == ["S01", "S02"] and trained.held_out == ["S03"]
    assert len(trained.videos) == 12 and all(not v.startswith("S03") for v in trained.videos)
    n = 12 * PARAMS.length
    assert trained.embedding.embedding_.shape == (n, 6)
    assert trained.embedding.points_.shape == (n, 20)
    assert trained.reference.any(axis=0).all()  # every expression has apex frames
    assert (trained.embedding.embedding_[trained.reference] == 0).all()
    em = trained.expression_model
    np.testing.assert_allclose(em.expression_transition_.sum(axis=1), 1)
    # an apex point is nearer its own expression's apex set than any other's
    apex = trained.point_intensity > 0.95
    own = trained.embedding.embedding_[apex].argmin(axis=1)
    assert np.mean(own == trained.point_expression[apex]) > 0.95


def test_the_model_file_validates_and_reads_back(trained, direct_db, tmp_path):
    out = tmp_path / "model.h5"
    with GemFile(direct_db) as f:
        write_model(out, trained, f)
    assert validate(out) == []
    back = read_model(out)
    assert back.params == PARAMS and back.videos == trained.videos
    np.testing.assert_array_equal(back.embedding.embedding_, trained.embedding.embedding_)
    probe = np.random.default_rng(0).normal(0, 2, (5, trained.standard_coarse.size))
    np.testing.assert_allclose(
        back.embedding.transform(probe), trained.embedding.transform(probe), rtol=1e-12
    )
    for attr in ("cluster_transition_", "expression_transition_", "sigma_"):
        np.testing.assert_array_equal(
            getattr(back.expression_model, attr), getattr(trained.expression_model, attr)
        )
    with GemFile(direct_db) as f, GemFile(out) as m:
        assert m.attrs["source_ids"] == [f.content_id]
        assert m["training"].attrs["database_content_id"] == f.content_id


def tree(path) -> dict[str, object]:
    """Every dataset's values and every attribute of a file, by path."""
    found: dict[str, object] = {}
    with h5py.File(path) as h5:

        def visit(name, obj):
            for key, value in obj.attrs.items():
                found[f"{name}@{key}"] = value
            if isinstance(obj, h5py.Dataset):
                found[name] = obj[()]

        h5.visititems(visit)
        for key, value in h5.attrs.items():
            found[f"@{key}"] = value
    return found


def test_held_out_subjects_never_reach_training(direct_db, tmp_path):
    """The held-out subject's every array filled with NaN: the model is the same."""
    poisoned = tmp_path / "poisoned.h5"
    shutil.copy(direct_db, poisoned)
    with h5py.File(poisoned, "r+") as h5:
        groups = [h5["subjects/S03"]] + [
            h5[f"videos/{v}"] for v in h5["videos"] if v.startswith("S03")
        ]

        def fill(name, obj):
            if isinstance(obj, h5py.Dataset) and obj.dtype.kind == "f":
                obj[...] = np.full(obj.shape, np.nan, obj.dtype)

        for group in groups:
            group.visititems(fill)
    models = []
    for db in (direct_db, poisoned):
        out = tmp_path / f"model-{db.stem}.h5"
        with GemFile(db) as f:
            write_model(out, train(f, ["S01", "S02"], PARAMS), f)
        models.append(tree(out))
    a, b = models
    assert a.keys() == b.keys()
    ignored = {"@content_id", "@source_ids", "@created", "training@database_content_id"}
    differ = [k for k in a if k not in ignored and not np.array_equal(a[k], b[k])]
    assert differ == [] and "training@database_content_id" in a


def run(*args, code=0):
    result = CliRunner().invoke(cli, [str(a) for a in args])
    assert result.exit_code == code, result.output
    return result


def test_train_and_plot_commands(direct_db, tmp_path):
    model = tmp_path / "model.h5"
    result = run("train", direct_db, "--holdout", "S03", "-o", model, "--length", 20,
                 "--clusters", 12)  # fmt: skip
    assert "training on 2 subjects" in result.stderr
    with GemFile(model) as m:
        assert list(m["training/subjects"][()]) == ["S01", "S02"]
    described = run("info", model).stdout
    assert "trained on      S01, S02 (held out: S03)" in described and "12 clusters" in described
    run("plot", "manifold", model, "-o", tmp_path / "manifold.png")
    assert (tmp_path / "manifold.png").stat().st_size > 10_000
    split = tmp_path / "split.h5"
    run("train", direct_db, "--split", "loso", "--fold", "fold2", "-o", split, "--length", 20,
        "--clusters", 12)  # fmt: skip
    with GemFile(split) as m:
        assert m["training"].attrs["fold"] == "fold2"
        assert list(m["training/held_out"][()]) == ["S03"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--holdout", "S09"], "no subject 'S09'"),
        (["--split", "loso", "--fold", "fold9"], "no fold 'fold9'"),
        ([], "give either --split"),
        (["--holdout", "S03", "--clusters", "1"], "n_clusters"),
    ],
)
def test_bad_training_input_is_one_line(direct_db, tmp_path, args, message):
    out = tmp_path / "m.h5"
    result = run("train", direct_db, "-o", out, "--length", 20, *args, code=2 if not args or
                 "S09" in args else 1)  # fmt: skip
    lines = [line for line in result.stderr.strip().splitlines() if line.startswith("Error")]
    assert len(lines) == 1 and message in lines[0] and not out.exists()


def test_plot_refuses_unknown_axes(trained, direct_db, tmp_path):
    out = tmp_path / "model.h5"
    with GemFile(direct_db) as f:
        write_model(out, trained, f)
    result = run("plot", "manifold", out, "-o", tmp_path / "p.png", "--axes", "anger,joy,fear",
                 code=2)  # fmt: skip
    assert "joy" in result.stderr and set(EXPRESSIONS) > {"anger"}


def test_the_ablations_train_and_read_back(direct_db, tmp_path):
    """Euclidean distance and no transfer (each subject's own deformation) are parameters."""
    params = TrainingParams(length=20, n_clusters=12, n_components=20, n_neighbors=8,
                            metric="euclidean", transfer=False)  # fmt: skip
    with GemFile(direct_db) as f:
        trained = train(f, ["S01", "S02"], params)
        write_model(tmp_path / "m.h5", trained, f)
        frames = local_meshes(f.video("S01_anger"), "coarse")
        neutral = neutral_meshes(f, "S01")[0]
    assert trained.solver == "none"
    own = coarse_transfer(neutral, trained.standard_coarse, params)
    assert isinstance(own, OwnDeformation)
    np.testing.assert_allclose(own.transform(frames), trained.standard_coarse + frames - neutral)
    back = read_model(tmp_path / "m.h5")
    assert back.params == params and back.embedding.metric == "euclidean"
    vectors = (frames - neutral).reshape(len(frames), -1)  # the feature: own deformation
    np.testing.assert_allclose(back.embedding.transform(vectors),
                               trained.embedding.transform(vectors), rtol=1e-10)  # fmt: skip
