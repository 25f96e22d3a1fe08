"""Worker processes: one pool serves every batch of a build."""

import multiprocessing as mp
import os

from gem3d.tools.build.workers import LocalPool


def children() -> set[int]:
    return {process.pid for process in mp.active_children()}


def test_a_local_pool_keeps_its_processes_for_every_batch():
    events, before = [], children()
    with LocalPool(2, events.append) as pool:
        first = set(pool.run(os.getpid, [()] * 6))
        spawned = children() - before
        second = set(pool.run(os.getpid, [()] * 6))
        after = children() - before
    assert 1 <= len(spawned) <= 2 and first | second <= spawned  # a busy worker may run all
    assert after == spawned  # no new processes: imports and first calls are paid once
    assert events == []


def test_a_local_pool_pins_one_thread_and_restores_the_environment():
    before = os.environ.get("OMP_NUM_THREADS")
    with LocalPool(1, lambda event: None) as pool:
        (seen,) = pool.run(os.getenv, [("OMP_NUM_THREADS",)])
    assert seen == "1"
    assert os.environ.get("OMP_NUM_THREADS") == before
