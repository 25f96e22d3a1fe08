"""Running a method through a protocol: the results file, resuming, worker counts."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from gem3d.dataset import GemFile
from gem3d.dataset.errors import GemFileError
from gem3d.eval import methods
from gem3d.eval.baselines import NearestNeighbour
from gem3d.eval.protocols import protocol
from gem3d.eval.results_file import read_results
from gem3d.eval.run import parts_folder, run_protocol
from gem3d.tools.cli.main import cli


class Killed(RuntimeError):
    pass


class DiesOnS02(NearestNeighbour):
    """nn-raw, killed while fitting the fold that holds S02 out."""

    name = "dies-on-s02"

    def fit(self, f, subjects):
        if "S02" not in subjects:
            raise Killed("killed mid-fold")
        return super().fit(f, subjects)


def loso(db):
    with GemFile(db) as f:
        return protocol(f, "loso")


def test_a_run_writes_every_held_out_videos_posterior(direct_db, tmp_path):
    out = tmp_path / "nn.json"
    results = run_protocol(direct_db, NearestNeighbour(), "nn-raw", loso(direct_db), out)
    back = read_results(out)
    with GemFile(direct_db) as f:
        assert sorted(back.videos) == sorted(f.videos)  # loso: every video is held out once
        assert back.protocol.database_content_id == f.content_id
    assert back.method["name"] == "nn-raw" and back.method["parameters"]["eps"] == 0.05
    assert back.videos["S02_fear"]["fold"] == "fold1"
    np.testing.assert_allclose(back.posterior("S02_fear"), results.posterior("S02_fear"), atol=1e-6)
    assert set(back.timing) == {"fold0", "fold1", "fold2"}
    assert not parts_folder(out).exists()


def test_a_killed_fold_is_redone_on_resume_and_the_others_kept(direct_db, tmp_path, monkeypatch):
    monkeypatch.setitem(methods.METHODS, "dies-on-s02", DiesOnS02)
    out, clean = tmp_path / "r.json", tmp_path / "clean.json"
    with pytest.raises(Killed):
        run_protocol(direct_db, DiesOnS02(), "dies-on-s02", loso(direct_db), out)
    parts = parts_folder(out)
    assert sorted(p.name for p in parts.glob("*.json")) == ["fold0.json"] and not out.exists()
    with pytest.raises(GemFileError, match="pass --resume"):
        run_protocol(direct_db, DiesOnS02(), "dies-on-s02", loso(direct_db), out)
    with pytest.raises(GemFileError, match="parameters differs"):
        run_protocol(direct_db, DiesOnS02(eps=0.1), "dies-on-s02", loso(direct_db), out,
                     resume=True)  # fmt: skip
    kept = (parts / "fold0.json").stat().st_mtime_ns
    monkeypatch.setattr(DiesOnS02, "fit", NearestNeighbour.fit)  # the fault is gone
    events = []
    run_protocol(direct_db, DiesOnS02(), "dies-on-s02", loso(direct_db), out, resume=True,
                 on_event=events.append)  # fmt: skip
    assert ("reused", "fold0") in events and ("fit", "fold0") not in events
    assert ("fit", "fold1") in events and kept > 0
    run_protocol(direct_db, NearestNeighbour(), "nn-raw", loso(direct_db), clean)
    a, b = read_results(out), read_results(clean)
    assert all(np.array_equal(a.posterior(v), b.posterior(v)) for v in b.videos)


def test_two_workers_give_the_same_results_as_one(direct_db, tmp_path):
    one, two = tmp_path / "one.json", tmp_path / "two.json"
    run_protocol(direct_db, NearestNeighbour(), "nn-raw", loso(direct_db), one)
    run_protocol(direct_db, NearestNeighbour(), "nn-raw", loso(direct_db), two, workers_count=2)
    a, b = json.loads(one.read_text())["videos"], json.loads(two.read_text())["videos"]
    assert a == b


def run(*args, code=0):
    result = CliRunner().invoke(cli, [str(a) for a in args])
    assert result.exit_code == code, result.output
    return result


def test_run_check_and_leaderboard_commands(direct_db, tmp_path):
    nn, pca = tmp_path / "nn.json", tmp_path / "pca.json"
    assert "3 folds" in run("eval", "run", direct_db, "--method", "nn-raw", "-o", nn).stdout
    run("eval", "run", direct_db, "--method", "pca-linear", "--param", "n_components=10",
        "-o", pca)  # fmt: skip
    assert read_results(pca).method["parameters"]["n_components"] == 10
    checked = run("eval", "check", nn, "--db", direct_db, "--json").stdout
    assert 0 <= json.loads(checked)["overall"]["frame_accuracy"] <= 1
    board = run("eval", "leaderboard", nn, pca, "--db", direct_db).stdout.splitlines()
    assert board[0].startswith("| rank | method | frame acc.") and len(board[:4]) == 4
    assert "Paired bootstrap over subjects (95% intervals):" in board
    csv = run("eval", "leaderboard", nn, pca, "--db", direct_db, "--csv").stdout
    assert csv.startswith("rank,method,protocol")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--method", "svm"], "unknown method 'svm'"),
        (["--method", "nn-raw", "--protocol", "lopo"], "unknown protocol"),
        (["--method", "nn-raw", "--param", "k=1"], "unknown parameter 'k'"),
    ],
)
def test_bad_runs_are_one_line_and_write_nothing(direct_db, tmp_path, args, message):
    out = tmp_path / "r.json"
    result = run("eval", "run", direct_db, *args, "-o", out, code=2)
    errors = [line for line in result.stderr.splitlines() if line.startswith("Error")]
    assert len(errors) == 1 and message in errors[0] and not out.exists()


def test_folds_on_a_dask_cluster_give_the_same_results(direct_db, tmp_path):
    distributed = pytest.importorskip("distributed")
    local, remote = tmp_path / "local.json", tmp_path / "dask.json"
    run_protocol(direct_db, NearestNeighbour(), "nn-raw", loso(direct_db), local)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
    ) as cluster:
        events = []
        run_protocol(direct_db, NearestNeighbour(), "nn-raw", loso(direct_db), remote,
                     scheduler=cluster.scheduler_address, on_event=events.append)  # fmt: skip
    assert json.loads(local.read_text())["videos"] == json.loads(remote.read_text())["videos"]
    assert sorted(e[1] for e in events if e[0] == "done") == ["fold0", "fold1", "fold2"]
