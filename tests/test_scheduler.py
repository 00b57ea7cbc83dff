"""Where work runs: `graspopt.scheduler.map_ahead`, the speculative in-order map on forked workers."""

import os
from contextlib import closing

import pytest

from graspopt.scheduler import can_fork, map_ahead

needs_fork = pytest.mark.skipif(not can_fork(), reason="forked workers: Linux only")


@needs_fork
def test_map_ahead_gives_map_s_results_in_order_from_other_processes_and_takes_closures():
    import time

    offset = 7  # read by the closure in the workers: they inherit this process's memory

    def task(x):
        time.sleep(0.05 * (x % 2))  # odd tasks finish after the next even one: order is kept, not found
        return x + offset, os.getpid()

    results = list(map_ahead(task, list(range(6)), workers=2))
    assert [value for value, _ in results] == [x + 7 for x in range(6)]
    assert os.getpid() not in {pid for _, pid in results}


def test_map_ahead_runs_in_this_process_with_one_worker_or_one_task():
    assert {pid for _, pid in map_ahead(lambda x: (x, os.getpid()), [1, 2, 3], workers=1)} == {os.getpid()}
    assert [pid for _, pid in map_ahead(lambda x: (x, os.getpid()), [1], workers=2)] == [os.getpid()]


@needs_fork
def test_closing_map_ahead_early_stops_the_work_still_running(tmp_path):
    import time

    def task(x):
        if x > 0:
            time.sleep(3)  # still running when the consumer stops
            (tmp_path / f"done-{x}").write_text("")
        return x

    started = time.perf_counter()
    with closing(map_ahead(task, [0, 1, 2], workers=2)) as results:
        assert next(results) == 0
    assert time.perf_counter() - started < 2.5
    time.sleep(3.5)
    assert not list(tmp_path.iterdir())  # the workers were terminated, not left to finish


@needs_fork
def test_a_task_s_error_reaches_the_consumer():
    def task(x):
        if x == 1:
            raise ValueError("bad proposal 1")
        return x

    with pytest.raises(ValueError, match="bad proposal 1"):
        list(map_ahead(task, [0, 1, 2], workers=2))
