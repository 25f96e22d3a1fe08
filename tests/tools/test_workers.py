"""Worker processes: one pool serves every batch of a build."""

import os

from gem3d.tools.workers import LocalPool


def test_a_local_pool_keeps_its_processes_for_every_batch():
    events = []
    with LocalPool(2, events.append) as pool:
        first = set(pool.run(os.getpid, [()] * 6))
        second = set(pool.run(os.getpid, [()] * 6))
    assert os.getpid() not in first and 1 <= len(first) <= 2
    assert second <= first  # no new processes: imports and first calls are paid once
    assert events == []


def test_a_local_pool_pins_one_thread_and_restores_the_environment():
    before = os.environ.get("OMP_NUM_THREADS")
    with LocalPool(1, lambda event: None) as pool:
        (seen,) = pool.run(os.getenv, [("OMP_NUM_THREADS",)])
    assert seen == "1"
    assert os.environ.get("OMP_NUM_THREADS") == before
