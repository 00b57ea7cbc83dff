"""What the request benchmarks share (`finger_requests.py`, `keep_off_requests.py`,
`phrasing_requests.py`): a request
answered under two readings on the very same decoded proposals, run on worker processes,
resumable from a JSONL file, and tabulated with Wilson 95 % intervals.

A request is a dict with at least ``key``, ``object``, ``hand``, ``instruction`` and ``seed``. A
reading is a function of the decoded proposals (`graspopt.record.GraspRecord`s) returning the
proposals best-of-N is run on; a scorer turns best-of-N's `Delivered` answer into a dict of
booleans (and ``pen_cm``).
"""

from __future__ import annotations

import argparse
import functools
import json
import time
from pathlib import Path
from typing import Callable, Sequence

from common import git_commit, median, wilson_interval

from graspopt.cli import UserError, positive_int

MODEL = Path(__file__).resolve().parents[1] / "models" / "graspllm" / "tiny-centre-mini"
DATASET = Path(__file__).resolve().parents[1] / "data" / "multigraspset_mini"


@functools.lru_cache(maxsize=1)
def shipped_bundle():
    """The shipped model, loaded once per worker process."""
    import torch

    from llm_frontend.bundle import load_bundle

    torch.set_num_threads(1)
    return load_bundle(MODEL)


def answer_both_ways(request: dict, readings: dict[str, Callable], score: Callable) -> dict:
    """Decode the request once (the shipped model, ``generate``'s best-of-8 at T 0.8), then run
    best-of-N (lazy, search pass, no fallback) on each reading of the proposals; returns the
    request with ``read_as`` (how the parser read it), ``excluded`` and ``readings``: reading ->
    score(best, request) plus ``s`` (wall seconds of that best-of-N)."""
    from graspopt import hands
    from graspopt.record import ObjectRef
    from graspopt.workbench import get_workbench
    from llm_frontend import pointcloud
    from llm_frontend.best_of_n import BestOfNConfig, best_of_rounds
    from llm_frontend.generate import GenerateRequest, propose
    from llm_frontend.instruction import parse_instruction

    bundle = shipped_bundle()
    obj = get_workbench(request["hand"], request["object"]).object
    specs = {h: hands.load_hand_spec(h) for h in bundle.hands}
    parsed = parse_instruction(request["instruction"], hands=specs, part_names=obj.part_names, category=obj.category)
    cloud = pointcloud.cloud_from_object(obj, bundle.num_points, request["seed"])
    lm_request = GenerateRequest(request["instruction"], hand=request["hand"], num=8, temperature=0.8,
                                 seed=request["seed"])
    records = propose(bundle, cloud, lm_request, ObjectRef(id=request["object"]), parsed)
    result = {**request, "read_as": parsed.summary(), "excluded": list(parsed.excluded_parts), "readings": {}}
    for name, reading in readings.items():
        started = time.perf_counter()
        proposals = reading(records)  # none: the reading refuses the request, and ``score`` gets None
        best = best_of_rounds(proposals, None, BestOfNConfig()) if proposals else None
        result["readings"][name] = {**score(best, request), "s": time.perf_counter() - started}
    return result


def run_requests(todo: Sequence[dict], run_one: Callable[[dict], dict], workers: int, out: str | None) -> tuple[list[dict], int]:
    """Every request's result, in ``todo``'s order, and how many were run now. With ``out`` the
    results already there are read back (a rerun resumes) and each new one is appended as one
    whole line when it finishes."""
    done: dict[str, dict] = {}
    if out and Path(out).is_file():
        for line in Path(out).read_text().splitlines():
            if line.strip():
                row = json.loads(line)
                done[row["key"]] = row
    pending = [r for r in todo if r["key"] not in done]
    if pending:
        from multiprocessing import get_context

        from tqdm import tqdm

        with get_context("spawn").Pool(workers) as pool:
            for row in tqdm(pool.imap_unordered(run_one, pending), total=len(pending), desc="requests"):
                done[row["key"]] = row
                if out:
                    with open(out, "a") as handle:
                        handle.write(json.dumps(row) + "\n")
    return [done[r["key"]] for r in todo], len(pending)


def rate(results: Sequence[dict], reading: str, key: str) -> str:
    """``"k/n = p % [low, high]"`` of ``key`` under ``reading`` (Wilson 95 %)."""
    hits = sum(bool(r["readings"][reading][key]) for r in results)
    low, high = wilson_interval(hits, len(results))
    return f"{hits}/{len(results)} = {100 * hits / len(results):.0f} % [{100 * low:.0f}, {100 * high:.0f}]"


def table(results: Sequence[dict], readings: Sequence[str], columns: dict[str, str]) -> str:
    """Per hand and overall, one row per reading: requests, each of ``columns`` (score key ->
    header) as a rate, the median best-of-N seconds."""
    lines = ["| hand | reading | requests | " + " | ".join(columns.values()) + " | median s |",
             "|---|---|---|" + "---|" * len(columns) + "---|"]
    groups = [(hand, [r for r in results if r["hand"] == hand]) for hand in sorted({r["hand"] for r in results})]
    for hand, group in [*groups, ("all", list(results))]:
        for reading in readings:
            seconds = median([r["readings"][reading]["s"] for r in group])
            cells = " | ".join(rate(group, reading, key) for key in columns)
            lines.append(f"| {hand} | {reading} | {len(group)} | {cells} | {seconds:.1f} |")
    return "\n".join(lines)


def paired(results: Sequence[dict], readings: Sequence[str], key: str) -> str:
    """How many requests meet ``key`` only under the first reading, only under the second."""
    first = sum(bool(r["readings"][readings[0]][key]) and not r["readings"][readings[1]][key] for r in results)
    second = sum(bool(r["readings"][readings[1]][key]) and not r["readings"][readings[0]][key] for r in results)
    return f"{key}: {first} only under '{readings[0]}', {second} only under '{readings[1]}'"


def benchmark_main(argv: list[str] | None, *, name: str, description: str, requests: Callable, run_one: Callable,
                   readings: Sequence[str], columns: dict[str, str], empty: str,
                   note: Callable[[list[dict]], str] = lambda results: "", paired_keys: Sequence[str] = (),
                   unit: str = "one per object x hand") -> int:
    """The command line of a request benchmark: --split, --seed, --workers, --out; then
    ``requests(DATASET, split, seed)`` run by `run_requests`, a header line naming the commit,
    model, split and run (plus ``note(results)``), the `table` of ``columns`` and, for each of
    ``paired_keys``, the `paired` counts (``unit``: what one request is, for the header)."""
    parser = argparse.ArgumentParser(description=description, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--split", default="test", choices=("train", "val", "test"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=positive_int, default=2, help="processes, one request each at a time")
    parser.add_argument("--out", help="per-request results (JSONL), appended as they finish; a rerun resumes")
    args = parser.parse_args(argv)
    todo = requests(DATASET, args.split, args.seed)
    if not todo:
        raise UserError(f"the {args.split} split has no {empty}")
    started = time.perf_counter()
    results, ran = run_requests(todo, run_one, args.workers, args.out)
    print(f"# {name}: commit {git_commit()}, model {MODEL.name}, {DATASET.name} split {args.split}, "
          f"{len(results)} requests ({unit}), seed {args.seed}, best-of-8 at T 0.8 (lazy, search), "
          f"no fallback; {time.perf_counter() - started:.0f} s for {ran} new on {args.workers} workers{note(results)}")
    print(table(results, readings, columns))
    if paired_keys:
        print("\npaired: " + "; ".join(paired(results, readings, key) for key in paired_keys))
    return 0
