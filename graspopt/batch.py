"""Run a per-record function over a JSONL file of grasp records, on one or several processes.

Shared by `graspopt.verify` and `graspopt.refine`: bad lines are reported with their line number
and skipped (never dropped silently), results keep the input order.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Callable

from tqdm import tqdm

from graspopt.cli import UserError
from graspopt.record import read_records, record_to_dict, write_records
from graspopt.scheduler import map_in_order

# worker(task) -> (line number, output record dict or None, error message or None), where
# task = (line number, record dict, *extra).
Worker = Callable[[tuple], tuple[int, dict | None, str | None]]


def map_records(path: Path, worker: Worker, extra: tuple, workers: int = 1, desc: str = "grasps",
                progress: bool = True) -> tuple[list[dict], list[tuple[int, str]]]:
    """Apply ``worker`` to every record of ``path``; returns (results, errors sorted by line).

    Raises:
        RecordError: the file does not exist.
        UserError: the file holds no grasp record (empty, or every line is bad); the bad lines
            are reported first (`report_skipped`).
    """
    records, errors = read_records(path)
    if not records:
        report_skipped(path, errors)
        raise UserError(no_records_message(path, errors))
    tasks = [(line, record_to_dict(record), *extra) for line, record in records]
    outcomes = list(tqdm(map_in_order(worker, tasks, workers, chunksize=2), total=len(tasks), desc=desc,
                         unit="grasp", disable=not progress))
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


def no_records_message(path: Path, errors: list[tuple[int, str]]) -> str:
    """The one-line reason a file gave nothing to work on."""
    if not errors:
        return f"no grasp records in {path} (the file is empty)"
    return f"no valid grasp records in {path}: all {len(errors)} lines were skipped"


def write_results(out: Path, results: list[dict], errors: list[tuple[int, str]], path: Path) -> Path:
    """Report the skipped lines of ``path`` and write ``results`` to ``out`` (atomically).

    Raises:
        UserError: no record could be processed; nothing is written (exit code 2, not an empty file).
    """
    report_skipped(path, errors)
    if not results:
        raise UserError(no_records_message(path, errors))
    return write_records(out, results)
