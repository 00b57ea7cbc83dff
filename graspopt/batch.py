"""Run a per-record function over a JSONL file of grasp records, on one or several processes.

Shared by `graspopt.verify` and `graspopt.refine`: bad lines are reported with their line number
and skipped (never dropped silently), results keep the input order.
"""

from __future__ import annotations

import multiprocessing
import sys
from pathlib import Path
from typing import Callable

from tqdm import tqdm

from graspopt.record import read_records, record_to_dict

# worker(task) -> (line number, output record dict or None, error message or None), where
# task = (line number, record dict, *extra).
Worker = Callable[[tuple], tuple[int, dict | None, str | None]]


def map_records(path: Path, worker: Worker, extra: tuple, workers: int = 1, desc: str = "grasps",
                progress: bool = True) -> tuple[list[dict], list[tuple[int, str]]]:
    """Apply ``worker`` to every record of ``path``; returns (results, errors sorted by line).

    Raises:
        RecordError: the file does not exist.
    """
    records, errors = read_records(path)
    tasks = [(line, record_to_dict(record), *extra) for line, record in records]
    if workers > 1:
        with multiprocessing.get_context("spawn").Pool(workers) as pool:
            outcomes = list(tqdm(pool.imap(worker, tasks, chunksize=2), total=len(tasks), desc=desc,
                                 unit="grasp", disable=not progress))
    else:
        outcomes = list(tqdm(map(worker, tasks), total=len(tasks), desc=desc, unit="grasp", disable=not progress))
    results = []
    for line, output, error in outcomes:
        if error is not None:
            errors.append((line, error))
        else:
            results.append(output)
    return results, sorted(errors)


def report_skipped(path: Path, errors: list[tuple[int, str]]) -> None:
    for line, message in errors:
        print(f"{path}:{line}: skipped: {message}", file=sys.stderr)
