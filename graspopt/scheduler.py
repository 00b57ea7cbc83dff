"""Where work runs: one function over many tasks, in this process, on local processes or on Ray.

The multiprocessing and Ray adapters of the package live here and nowhere else. Workers receive
plain, picklable tasks and build their own Drake machinery on first use (pydrake objects do not
cross processes). `run_tasks` yields results as they finish (synthesis writes one shard per
batch); `map_in_order` keeps the input order (`graspopt.batch`, per-record verify and refine).
Nothing here knows what a task means: the function decides, so a task gives the same result on
any backend.
"""

from __future__ import annotations

import gc
import multiprocessing
import sys
from pathlib import Path
from typing import Callable, Iterable, Iterator, Literal, TypeVar

Task = TypeVar("Task")
Output = TypeVar("Output")
BACKENDS = ("local", "ray")
Backend = Literal["local", "ray"]


def map_in_order(function: Callable[[Task], Output], tasks: list[Task], workers: int = 1,
                 chunksize: int = 1) -> Iterator[Output]:
    """``function`` over ``tasks`` in their order: in this process, or on ``workers`` spawned
    processes (``function`` must then be importable by name, its tasks picklable)."""
    if workers <= 1:
        yield from map(function, tasks)
        return
    # Collect this thread's cyclic garbage (pydrake objects of earlier work among it) now: left
    # for later, a collection may run on the pool's result thread, and a Drake object destroyed
    # there has aborted the process.
    gc.collect()
    with multiprocessing.get_context("spawn").Pool(workers) as pool:
        yield from pool.imap(function, tasks, chunksize=chunksize)


_AHEAD: Callable | None = None  # map_ahead's function, inherited by its forked workers


def _call_ahead(task):
    return _AHEAD(task)


def can_fork() -> bool:
    """Whether `map_ahead` can run on forked workers here (Linux; elsewhere forking a process
    that has loaded pydrake or torch is not safe)."""
    return sys.platform.startswith("linux") and "fork" in multiprocessing.get_all_start_methods()


def map_ahead(function: Callable[[Task], Output], tasks: list[Task], workers: int = 1) -> Iterator[Output]:
    """``function`` over ``tasks`` in their order, with up to ``workers`` tasks computed ahead
    of the consumer, on processes forked from this one when ``workers`` > 1.

    The workers inherit this process's memory as it is at the call (its warm Drake caches, the
    caller's data), so ``function`` may be a closure and tasks need not carry what it reads; only
    the results cross back (they must pickle). Meant for a speculative search that stops at the
    first good result: close the iterator (``contextlib.closing``) to stop, and the work still
    running is terminated. The results arrive in task order; they are those of
    ``map(function, tasks)`` when ``function``'s result depends only on its task (each worker
    starts from this process's state, not from the previous task's). In this process when
    ``workers`` <= 1, there is one task, or the platform cannot fork (`can_fork`).
    """
    global _AHEAD
    if workers <= 1 or len(tasks) <= 1 or not can_fork():
        yield from map(function, tasks)
        return
    if _AHEAD is not None:
        raise RuntimeError("map_ahead does not nest: a forked worker cannot fork workers of its own here")
    # As in map_in_order, no Drake object may be collected on the pool's result thread: here the
    # cyclic collector is off while the pool runs (a gc.collect() first would cost ~0.3 s in a
    # process that has loaded torch and pydrake) and back on in the workers.
    collecting = gc.isenabled()
    gc.disable()
    _AHEAD = function
    try:
        with multiprocessing.get_context("fork").Pool(min(workers, len(tasks)), initializer=gc.enable) as pool:
            yield from pool.imap(_call_ahead, tasks)
    finally:
        _AHEAD = None
        if collecting:
            gc.enable()


def run_tasks(function: Callable[[Task], Output], tasks: list[Task], workers: int = 1, backend: Backend = "local",
              address: str | None = None) -> Iterable[tuple[Task, Output]]:
    """Yield ``(task, function(task))`` as tasks finish: on local processes (in task order) or on
    Ray (in completion order; ``address`` joins a running cluster, else a local one with
    ``workers`` CPUs is started)."""
    if backend == "ray":
        yield from _run_on_ray(function, tasks, workers, address)
        return
    if backend != "local":
        raise ValueError(f"unknown backend {backend!r}; known: {', '.join(BACKENDS)}")
    yield from zip(tasks, map_in_order(function, tasks, workers))


def _run_on_ray(function, tasks, workers: int, address: str | None):
    import ray

    if not ray.is_initialized():
        ray.init(address=address, num_cpus=None if address else workers, include_dashboard=False,
                 log_to_driver=False, ignore_reinit_error=True)
    remote = ray.remote(function)
    pending = {remote.remote(task): task for task in tasks}
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        for reference in done:
            yield pending.pop(reference), ray.get(reference)


def shard_path(out: Path, task) -> Path:
    """Where a synthesis batch's shard lives: ``out/shards/<hand>/<object ref, / as _>/batch_NNNN.json``
    (``task``: a `graspopt.attempt.BatchTask`)."""
    safe = task.object_ref.replace("/", "_")
    return out / "shards" / task.hand / safe / f"batch_{task.batch:04d}.json"
