"""A build's bytes do not depend on what runs it: this process, two local workers, or Dask.

Real registration (the consensus neutral included: one subject's two videos) of the tiny
captures; the databases must have the same content id and every dataset and attribute the
same bytes (but the creation time).
"""

from pathlib import Path

import h5py
import numpy as np
import pytest
from threadpoolctl import threadpool_info, threadpool_limits

from gem3d.tools.build.database import BuildReport, build
from gem3d.tools.build.workers import job_runner

VIDEOS = ["S01_anger", "S01_happiness"]  # one subject's two: its consensus neutral too
UNTRACKED = {("/", "created")}  # (object, attribute) that differ between two builds


def blas_threads() -> list[int]:
    """This process's BLAS thread counts, one per loaded BLAS library."""
    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


def contents(path: Path) -> dict[str, object]:
    """Every dataset's dtype, shape and bytes, and every attribute, by HDF5 path."""
    out: dict[str, object] = {}
    with h5py.File(path, "r") as f:

        def visit(name: str, node: h5py.HLObject) -> None:
            out[f"{name}@attrs"] = {
                k: _bytes(v) for k, v in node.attrs.items() if (f"/{name}", k) not in UNTRACKED
            }
            if isinstance(node, h5py.Dataset):
                out[name] = _bytes(node[()])

        visit("", f)
        f.visititems(visit)
    return out


def _bytes(value: object) -> object:
    array = np.asarray(value)
    if array.dtype.kind == "O":
        return array.dtype.str, array.shape, array.tolist()
    return array.dtype.str, array.shape, array.tobytes()


def assert_same_database(a: BuildReport, b: BuildReport) -> None:
    assert a.content_id == b.content_id
    left, right = contents(a.output), contents(b.output)
    assert left.keys() == right.keys()
    differ = sorted(name for name in left if left[name] != right[name])
    assert differ == [], f"{len(differ)} differ: {differ[:5]}"


@pytest.fixture(scope="module")
def captures(tiny_captures) -> Path:
    return tiny_captures(3, VIDEOS) / "captures.h5"


@pytest.fixture(scope="module")
def inline(captures, tmp_path_factory) -> tuple[BuildReport, list[int], list[list[int]]]:
    """The one-worker build, run with two BLAS threads asked of this process (a library
    user's setting): the report, the threads after it, and the threads as each video began."""
    during: list[list[int]] = []

    def sink(event: tuple) -> None:
        if event[0] == "video":
            during.append(blas_threads())

    with threadpool_limits(2):
        report = build(captures, tmp_path_factory.mktemp("w1") / "db.h5", events=sink)
        after = blas_threads()
    return report, after, during


def test_one_worker_pins_blas_within_and_restores_it(inline):
    with threadpool_limits(2):
        asked = blas_threads()
    _, after, during = inline
    assert len(during) == len(VIDEOS) and all(set(n) == {1} for n in during)
    assert after == asked  # the user's process is not left pinned


def test_job_runner_inline_restores_the_limits():
    with threadpool_limits(2):
        before = blas_threads()
        with job_runner(None, 1, lambda event: None) as run:
            (seen,) = run(blas_threads, [()])
        assert set(seen) == {1} and blas_threads() == before


def test_one_and_two_workers_give_the_same_bytes(inline, captures, tmp_path):
    report = build(captures, tmp_path / "db.h5", workers_count=2)
    assert sorted(report.built) == VIDEOS
    assert_same_database(inline[0], report)


def test_a_dask_cluster_gives_the_same_bytes(inline, captures, tmp_path):
    distributed = pytest.importorskip("distributed", reason="Dask is not installed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
    ) as cluster:
        report = build(captures, tmp_path / "db.h5", scheduler=cluster.scheduler_address)
    assert_same_database(inline[0], report)
