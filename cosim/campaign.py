"""The campaign engine: map seeded, independent tasks to results, locally or on dask.distributed.

A campaign (``robustness``, ``tune``) is data: a list of tasks, each a picklable argument of a
module-level function, each seeded so that its result depends on nothing but the task. The
engine only maps tasks to results and hands each result to the caller as soon as it exists; the
caller keeps (and, for ``tune``, appends to disk) every result. The engine never holds the only
copy of a finished result for longer than it takes to hand it over.

Backends
--------
``scheduler=None`` (the default, no set-up): the local process pool (``fork``: the workers inherit
whatever the parent prepared, such as the compiled testbed and controller) over ``jobs``
processes, or the calling process itself for ``jobs == 1``.

``scheduler="HOST:PORT"`` (or ``tcp://HOST:PORT``): an existing Dask cluster
(``dask scheduler`` / ``dask worker``, or a ``distributed.LocalCluster``). The tasks are
submitted in chunks with a bounded number in flight, and gathered with
``distributed.as_completed``. A worker that dies loses only the chunks it was running or held
unfetched; the scheduler runs them again elsewhere (its ``allowed-failures`` rule), and the
results already handed over are not touched. Each Dask worker builds its own context (design,
generated C, compiled testbed) once per config, on its first task (see the task functions).

Since a task's result depends only on the task, both backends give identical results; the
caller sorts them by task index (``tests/test_campaign.py`` checks this on a real two-process
``LocalCluster``, and that a campaign survives a killed worker).
"""

from __future__ import annotations

import gc
import multiprocessing as mp
import os
import threading
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from pneucascade.errors import UserError

Progress = Callable[[int, int], None]


class SchedulerError(UserError):
    """The Dask scheduler given with ``--scheduler`` cannot be reached."""


def default_jobs() -> int:
    """The local cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


# One task at a time per process: the compiled testbed keeps its CasADi work arrays in static
# memory and a context holds one controller instance, so two threads of one Dask worker must not
# run samples at once (a worker with several threads is correct, just no faster).
_PROCESS_LOCK = threading.Lock()


def _run_chunk(fn: Callable[[Any], Any], chunk: list[tuple[int, Any]]) -> list[tuple[int, Any]]:
    with _PROCESS_LOCK:
        return [(i, fn(task)) for i, task in chunk]


def _chunks(tasks: Sequence[Any], size: int) -> list[list[tuple[int, Any]]]:
    indexed = list(enumerate(tasks))
    return [indexed[i:i + size] for i in range(0, len(indexed), size)]


def connect(scheduler: str, timeout_s: float | None = None):
    """A ``distributed.Client`` on ``scheduler``; raises :class:`SchedulerError` in one line.

    ``timeout_s`` [s] defaults to ``$PNEUCASCADE_CONNECT_TIMEOUT_S`` or 20."""
    from distributed import Client

    if timeout_s is None:
        try:
            timeout_s = float(os.environ.get("PNEUCASCADE_CONNECT_TIMEOUT_S", "20"))
        except ValueError:
            timeout_s = 20.0
    address = scheduler if "://" in scheduler else f"tcp://{scheduler}"
    try:
        return Client(address, timeout=f"{timeout_s:g}s", set_as_default=False)
    except (OSError, TimeoutError, ValueError) as err:
        raise SchedulerError(f"--scheduler {scheduler}: cannot connect to a Dask scheduler there "
                             f"({err.__class__.__name__}); give HOST:PORT of a running `dask scheduler`") from None


def cluster_workers(scheduler: str) -> int:
    """The number of worker threads of the cluster at ``scheduler``."""
    client = connect(scheduler)
    try:
        return sum(client.nthreads().values())
    finally:
        client.close()


def run_tasks(fn: Callable[[Any], Any], tasks: Sequence[Any], *, scheduler: str | None = None, jobs: int = 0,
              chunk: int = 0, progress: Progress | None = None) -> Iterator[tuple[int, Any]]:
    """Yield ``(index, fn(tasks[index]))`` for every task, in the order they finish.

    ``fn`` must be a module-level function and each task picklable. ``jobs``: local processes
    (0: every local core); ignored with ``scheduler``. ``chunk``: tasks per unit of work (0: a
    size that keeps every worker busy with a few units each). ``progress(done, total)`` is called
    after each finished task, from the calling thread, on both backends.
    """
    total = len(tasks)
    if total == 0:
        return
    done = 0
    if scheduler is None:
        jobs = jobs or default_jobs()
        if jobs == 1 or total == 1:
            for i, task in enumerate(tasks):
                yield i, fn(task)
                done += 1
                if progress:
                    progress(done, total)
            return
        size = chunk or max(1, min(8, total // (4 * jobs)))
        method = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
        # the parent's objects out of the collector's reach while the workers fork: a forked
        # worker's collections then do not write to (and copy) every page the parent owns
        gc.freeze()
        try:
            with mp.get_context(method).Pool(jobs) as pool:
                for part in pool.imap_unordered(_Chunk(fn), _chunks(tasks, size)):
                    for item in part:
                        yield item
                        done += 1
                        if progress:
                            progress(done, total)
        finally:
            gc.unfreeze()
        return
    yield from _run_dask(fn, tasks, scheduler, chunk, progress)


class _Chunk:
    """Picklable ``chunk -> [(index, fn(task))]`` for the local pool."""

    def __init__(self, fn: Callable[[Any], Any]) -> None:
        self.fn = fn

    def __call__(self, chunk: list[tuple[int, Any]]) -> list[tuple[int, Any]]:
        return _run_chunk(self.fn, chunk)


def _run_dask(fn: Callable[[Any], Any], tasks: Sequence[Any], scheduler: str, chunk: int,
              progress: Progress | None) -> Iterator[tuple[int, Any]]:
    from distributed import as_completed

    total = len(tasks)
    client = connect(scheduler)
    try:
        workers = max(1, sum(client.nthreads().values()))
        size = chunk or max(1, min(8, total // (4 * workers)))
        pending = _chunks(tasks, size)
        pending.reverse()
        in_flight = 4 * workers          # bounded: a million samples are never all submitted at once
        token = os.urandom(6).hex()      # distinct keys per campaign: a rerun is never served stale

        def submit():
            part = pending.pop()
            return client.submit(_run_chunk, fn, part, key=f"pneucascade-{token}-{part[0][0]}", pure=False)

        futures = as_completed([submit() for _ in range(min(in_flight, len(pending)))], loop=client.loop)
        done = 0
        for fut in futures:
            part = fut.result()
            fut.release()
            if pending:
                futures.add(submit())
            for item in part:
                yield item
                done += 1
                if progress:
                    progress(done, total)
    finally:
        client.close()
