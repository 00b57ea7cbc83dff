"""Shared helpers for the benchmarks: candidate grasps from the grasp program, a Wilson interval,
the git commit, a table printer, the front-end benchmarks' request options."""

from __future__ import annotations

import math
import statistics
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout's packages, not an installed copy

import graspopt  # noqa: F401,E402  (Drake's parser before coacd)
from graspopt.provenance import git_commit  # noqa: F401,E402  (re-exported for the benchmarks)
from graspopt.attempt import BatchTask, run_batch
from graspopt.synthesize import SynthesisConfig
from graspopt.workbench import get_workbench


def candidate_grasps(hand: str, object_ref: str, count: int, seed: int = 0, attempts_per_batch: int = 8):
    """Up to ``count`` grasps that reached verification (passing or not): (X_OH, q, passed) tuples.

    They are what the verifier sees in practice: projected, penetration-free, force-closure-tested
    proposals of the grasp program.
    """
    bench = get_workbench(hand, object_ref)
    verifier = bench.verifier("lift")
    captured = []
    original = verifier.verify

    def capture(X_OH, q):
        result = original(X_OH, q)
        captured.append((X_OH, np.array(q), result.passed))
        return result

    verifier.verify = capture
    try:
        batch = 0
        while len(captured) < count and batch < 12:
            config = SynthesisConfig(attempts_per_batch=attempts_per_batch)
            run_batch(BatchTask(hand, object_ref, batch, seed, config))
            batch += 1
    finally:
        verifier.verify = original
    return captured[:count]


def median(values) -> float:
    values = [v for v in values if v == v]
    return statistics.median(values) if values else float("nan")


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score interval (95 % by default) of a success rate ``successes / n``, as fractions."""
    if n == 0:
        return float("nan"), float("nan")
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def rate_with_interval(successes: int, n: int) -> str:
    """``"k/n = 12.0% [7.1, 19.6]"``: a success rate with its 95 % Wilson interval in percent."""
    if n == 0:
        return "0/0"
    low, high = wilson_interval(successes, n)
    return f"{successes}/{n} = {100 * successes / n:.1f}% [{100 * low:.1f}, {100 * high:.1f}]"


def add_request_arguments(parser, split: str = "test", per_cell: int = 3) -> None:
    """The options that pick a front-end benchmark's model and requests (as the front-end table
    samples them): --model (the shipped one), --dataset, --split, --per-cell, --seed."""
    from graspopt.cli import existing_dir, positive_int
    from llm_frontend.generate import SHIPPED_MODEL, SHIPPED_DATASET

    parser.add_argument("--model", type=existing_dir, default=SHIPPED_MODEL, help="LM bundle folder")
    parser.add_argument("--dataset", type=existing_dir, default=SHIPPED_DATASET)
    parser.add_argument("--split", default=split, choices=("train", "val", "test"))
    parser.add_argument("--per-cell", type=positive_int, default=per_cell, help="requests per (hand, level)")
    parser.add_argument("--seed", type=int, default=0)


def table(header: list[str], rows: list[list]) -> str:
    """A Markdown table (the benchmarks' output goes into docs/benchmarks.md as printed)."""
    def cell(value):
        if isinstance(value, float):
            return f"{value:.3f}" if abs(value) < 100 else f"{value:.0f}"
        return str(value)

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)
