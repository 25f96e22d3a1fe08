"""Worker processes for independent jobs: one BLAS/OpenMP/numba thread each, local or on Dask.

This module imports nothing heavy at the top, so that a spawned worker pins its thread pools
(environment variables read when numpy, BLAS and numba load) before anything loads them.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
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


def _limit_threads() -> None:
    """One BLAS/OpenMP/numba thread from now on in this process (OpenMP: in this thread):
    a BLAS product or reduction split over threads sums in another order and rounds
    differently, so a build's bytes would depend on how many threads a library chose."""
    for name in THREAD_VARIABLES:
        os.environ[name] = "1"
    from threadpoolctl import threadpool_limits  # a dependency of scikit-learn

    threadpool_limits(1)


def pin_threads(queue: Any = None) -> None:
    """Limit this process to one BLAS/OpenMP/numba thread (a worker's initializer).

    `queue`, when given, becomes this worker's progress channel (see `report`).
    """
    _limit_threads()
    global _QUEUE
    _QUEUE = queue


@contextmanager
def single_threaded() -> Iterator[None]:
    """One BLAS/OpenMP thread in this process (OpenMP: in this thread) within the context,
    the earlier limits restored after it: the arithmetic a build does in the calling process
    (every video with one worker; the consensus neutrals always) rounds as a worker's does,
    and a library user's process is not left pinned."""
    from threadpoolctl import threadpool_limits  # a dependency of scikit-learn

    with threadpool_limits(1):
        yield


def local_worker(queue: Any) -> None:
    """A local pool's initializer: `pin_threads`, and stop cleanly on signals (the parent
    stops its workers: SIGINT ignored, SIGTERM ends at once, leaving no temporary file)."""
    pin_threads(queue)
    from gem3d.dataset import interrupts

    interrupts.install_worker()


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


class LocalPool:
    """`workers` spawned processes that run every batch of jobs given them (`run`), so that a
    worker pays its imports and first calls once per build, not once per batch; a context
    manager (the processes end with it)."""

    def __init__(self, workers: int, on_event: Callable[[tuple], None]) -> None:
        self.workers, self.on_event = workers, on_event
        self._pool: Any = None

    def __enter__(self) -> LocalPool:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        ctx = mp.get_context("spawn")
        self._events = ctx.Queue()
        self._saved = {name: os.environ.get(name) for name in THREAD_VARIABLES}
        os.environ.update({name: "1" for name in THREAD_VARIABLES})  # inherited by workers
        self._pool = ProcessPoolExecutor(
            self.workers, mp_context=ctx, initializer=local_worker, initargs=(self._events,)
        )
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            if exc[0] is not None:  # interrupted or failed: stop the videos still running
                for process in list(getattr(self._pool, "_processes", {}).values()):
                    process.terminate()
            self._pool.shutdown(wait=True, cancel_futures=True)
        finally:
            for name, value in self._saved.items():
                if value is None:
                    os.environ.pop(name, None)
                else:
                    os.environ[name] = value

    def run(self, fn: Callable[..., Any], jobs: Sequence[tuple]) -> Iterator[Any]:
        """Run `fn(*job)` for each job (picklable: paths and small values, never open
        files); yield the results as they finish, and pass on the workers' events (`report`)
        to `on_event` in this process as they come."""
        import queue as queue_module
        from concurrent.futures import FIRST_COMPLETED, wait

        from gem3d.dataset import interrupts

        with interrupts.spawning():  # submitting starts the workers
            pending = {self._pool.submit(fn, *job) for job in jobs}
        try:
            while pending:
                done, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
                _drain(self._events, self.on_event, queue_module.Empty)
                for future in done:
                    yield future.result()
        finally:
            for future in pending:
                future.cancel()
        _drain(self._events, self.on_event, queue_module.Empty)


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
    # here too: OpenMP's limit is per thread, and a worker may join after `run_dask` pinned
    _limit_threads()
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


@contextmanager
def job_runner(
    scheduler: str | None, workers: int, on_event: Callable[[tuple], None]
) -> Iterator[Callable[..., Iterator[Any]]]:
    """``run(fn, jobs)``: the jobs' results as they finish, on the Dask cluster at
    `scheduler`, inline (one worker) or in `workers` processes (the same ones for every batch
    run within the context). Inline, this process runs with one BLAS/OpenMP thread within
    the context, as a worker does (`single_threaded`): the results are the same bytes
    whichever runs them."""
    if scheduler is not None:
        yield lambda fn, jobs: run_dask(fn, jobs, scheduler, on_event)
    elif workers == 1:
        with single_threaded():
            yield lambda fn, jobs: run_inline(fn, jobs, on_event)
    else:
        with LocalPool(workers, on_event) as pool:
            yield pool.run
