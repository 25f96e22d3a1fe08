"""Worker processes for independent jobs: one BLAS/OpenMP/numba thread each, local or on Dask.

This module imports nothing heavy at the top, so that a spawned worker pins its thread pools
(environment variables read when numpy, BLAS and numba load) before anything loads them.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Iterator, Sequence
from typing import Any

THREAD_VARIABLES = (
    "OMP_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "MKL_NUM_THREADS",
    "NUMBA_NUM_THREADS",
)
DASK_MISSING = (
    "--scheduler needs Dask: pip install 'gem3d[dask]' (or: pip install dask distributed)"
)


PROBE_TIMEOUT_S = 120.0


class ClusterError(RuntimeError):
    """The workers can't run the jobs (one line saying why)."""


class MissingExtra(ClusterError):
    """An optional dependency is not installed; the message says how to install it."""


def pin_threads(queue: Any = None) -> None:
    """Limit this process to one BLAS/OpenMP/numba thread (a worker's initializer).

    `queue`, when given, becomes this worker's progress channel (see `report`).
    """
    for name in THREAD_VARIABLES:
        os.environ[name] = "1"
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    except ImportError:  # pragma: no cover - threadpoolctl ships with scikit-learn
        pass
    global _QUEUE
    _QUEUE = queue


_QUEUE: Any = None
_LOCAL = threading.local()  # a Dask job's channel: its worker runs jobs in threads


class _Direct:
    """A progress channel within this process: `put` calls the listener."""

    def __init__(self, listener: Callable[[tuple], None]) -> None:
        self.put = listener


def run_inline(
    fn: Callable[..., Any], jobs: Sequence[tuple], on_event: Callable[[tuple], None]
) -> Iterator[Any]:
    """Run `fn(*job)` for each job in this process, one after the other (one worker)."""
    global _QUEUE
    saved, _QUEUE = _QUEUE, _Direct(on_event)
    try:
        for job in jobs:
            yield fn(*job)
    finally:
        _QUEUE = saved


def report(event: tuple) -> None:
    """Send a progress event to the parent process (or the Dask client), if it listens."""
    channel = getattr(_LOCAL, "channel", None) or _QUEUE
    if channel is not None:
        channel.put(event)


def run_local(
    fn: Callable[..., Any],
    jobs: Sequence[tuple],
    workers: int,
    on_event: Callable[[tuple], None],
) -> Iterator[Any]:
    """Run `fn(*job)` for each job in `workers` spawned processes; yield results as they finish.

    Parameters
    ----------
    fn : picklable callable, run in the workers
    jobs : sequence of argument tuples (paths and small values, never open files)
    workers : number of processes (>= 1)
    on_event : called in this process with each event a worker sends through `report`
    """
    import multiprocessing as mp
    import queue as queue_module
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    ctx = mp.get_context("spawn")
    events = ctx.Queue()
    saved = {name: os.environ.get(name) for name in THREAD_VARIABLES}
    os.environ.update({name: "1" for name in THREAD_VARIABLES})  # inherited by spawned workers
    try:
        with ProcessPoolExecutor(
            workers, mp_context=ctx, initializer=pin_threads, initargs=(events,)
        ) as pool:
            pending = {pool.submit(fn, *job) for job in jobs}
            try:
                while pending:
                    done, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
                    _drain(events, on_event, queue_module.Empty)
                    for future in done:
                        yield future.result()
            finally:
                for future in pending:
                    future.cancel()
            _drain(events, on_event, queue_module.Empty)
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def _drain(events: Any, on_event: Callable[[tuple], None], empty: type) -> None:
    while True:
        try:
            on_event(events.get_nowait())
        except empty:
            return


def require_dask() -> Any:
    """The `dask.distributed` module, or MissingExtra with one line saying how to install it."""
    try:
        import dask.distributed
    except ImportError:
        raise MissingExtra(DASK_MISSING) from None
    return dask.distributed


def _loads(fn: Callable[..., Any], job: tuple) -> bool:
    """Nothing: a job's function and arguments reached a worker and unpickled there."""
    return True


def _plain(event: tuple) -> list:
    """An event as msgpack takes it (numpy scalars as Python numbers)."""
    return [x.item() if hasattr(x, "item") else x for x in event]


def _on_dask(fn: Callable[..., Any], job: tuple, topic: str | None) -> Any:
    """`fn(*job)` on a Dask worker, its progress events logged under `topic` (the client
    subscribes to it; the worker sends them before the job's result, so they arrive first)."""
    if topic is None:
        return fn(*job)
    from distributed import get_worker

    worker = get_worker()
    _LOCAL.channel = _Direct(lambda event: worker.log_event(topic, _plain(event)))
    try:
        return fn(*job)
    finally:
        _LOCAL.channel = None


_FINISHED = object()  # marks a finished future in run_dask's inbox


def run_dask(
    fn: Callable[..., Any],
    jobs: Sequence[tuple],
    address: str,
    on_event: Callable[[tuple], None] | None = None,
) -> Iterator[Any]:
    """Run `fn(*job)` for each job on the Dask cluster at `address`; yield results as they finish.

    `on_event`, when given, is called in this thread with each event a job sends through
    `report`, as it comes (the workers log them under a topic of this run's own, which the
    client subscribes to); a job's events all come before its result is yielded.

    Raises
    ------
    MissingExtra
        with one line saying how to install Dask, when it is missing.
    ClusterError
        when the workers can't unpickle the jobs.
    """
    import queue as queue_module
    import uuid

    distributed = require_dask()
    inbox: queue_module.Queue = queue_module.Queue()  # events and finished futures, in order
    topic = f"gem3d-progress-{uuid.uuid4().hex}" if on_event is not None else None
    with distributed.Client(address) as client:
        client.run(pin_threads)
        if jobs:  # a job Dask can't unpickle on a worker would hang: try one first
            probe = client.submit(_loads, fn, jobs[0], pure=False)
            try:
                probe.result(timeout=PROBE_TIMEOUT_S)
            except TimeoutError:
                raise ClusterError(
                    f"the Dask workers at {address} could not load the job within "
                    f"{PROBE_TIMEOUT_S:.0f} s (are gem3d and its dependencies installed there?)"
                ) from None
        if topic is not None:  # handled in the client's event loop, before the results
            client.subscribe_topic(topic, lambda record: inbox.put(tuple(record[1])))
        futures = [client.submit(_on_dask, fn, job, topic, pure=False) for job in jobs]
        for future in futures:
            future.add_done_callback(lambda f: inbox.put((_FINISHED, f)))
        try:
            remaining = len(futures)
            while remaining:
                try:
                    item = inbox.get(timeout=1.0)
                except queue_module.Empty:
                    continue
                if item[0] is _FINISHED:
                    remaining -= 1
                    yield item[1].result()
                elif on_event is not None:
                    on_event(item)
        finally:
            client.cancel(futures)
            if topic is not None:
                client.unsubscribe_topic(topic)
