"""Retrieval + refine baseline on the test objects: retrieve a training grasp, refine it, verify it.

    python benchmarks/retrieval.py --objects 10 --per-cell 1 [--no-scale] [--out results.json]

For each test object and hand, ``--per-cell`` mid-level single-round conversations of the test
split are drawn (seeded); the instruction is parsed for the part (as `llm_frontend.evaluate`
does), `llm_frontend.retrieval.retrieve` proposes one grasp from the training index, and
`graspopt.refine.refine_record` refines it and verifies it by the lift. Reported per hand:
refinement success, lift pass, part hit (the refined grasp touches the instructed part),
intent-success, the retrieved match tier, whether the retrieved object shares the query's
category (evaluation only: retrieval never sees categories), and time per request. A failed
refinement counts as a failure in every column.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import git_commit, median, table  # noqa: E402

from graspopt.dataset import load_conversations, load_records, read_objects  # noqa: E402
from graspopt.record import ObjectRef, record_to_dict  # noqa: E402
from graspopt.refine import RefineConfig, refine_record  # noqa: E402
from graspopt.workbench import get_workbench  # noqa: E402
from llm_frontend.evaluate import failed_refinement_score, grasp_score  # noqa: E402
from llm_frontend.instruction import parse_instruction  # noqa: E402
from llm_frontend.pointcloud import cloud_from_object  # noqa: E402
from llm_frontend.retrieval import AlignConfig, RetrieveConfig, build_index, retrieve  # noqa: E402


def requests(dataset: Path, num_objects: int, per_cell: int, seed: int) -> list[dict]:
    """Mid-level single-round test conversations: ``per_cell`` per (object, hand), first ``num_objects`` objects."""
    rows = [r for r in load_conversations(dataset, split="test") if r["type"] == "single_round" and r["level"] == "mid"]
    objects = sorted({r["object_id"] for r in rows})[:num_objects]
    rng = np.random.default_rng(seed)
    chosen = []
    for object_id in objects:
        for hand in sorted({r["hand"] for r in rows if r["object_id"] == object_id}):
            cell = [r for r in rows if r["object_id"] == object_id and r["hand"] == hand]
            chosen += [cell[i] for i in sorted(rng.permutation(len(cell))[:per_cell])]
    return chosen


def run(dataset: Path, rows: list[dict], config: RetrieveConfig, seed: int) -> list[dict]:
    from graspopt import hands

    started = time.perf_counter()
    index = build_index(dataset, "train", seed=seed)
    print(f"index: {len(index.objects)} training objects in {time.perf_counter() - started:.1f} s", flush=True)
    references = {r.record_id: r for r in load_records(dataset, split="test")}
    info = read_objects(dataset)
    specs = {h: hands.load_hand_spec(h) for h in hands.list_hands()}
    results = []
    for number, row in enumerate(rows):
        bench = get_workbench(row["hand"], row["object_id"])
        cloud = cloud_from_object(bench.object, index.num_points, seed)
        parsed = parse_instruction(row["conversations"][0]["value"], hands=specs, part_names=bench.object.part_names,
                                   category=bench.object.category)
        started = time.perf_counter()
        (proposal,) = retrieve(index, cloud, row["hand"], part=parsed.part, object_ref=ObjectRef(id=row["object_id"]),
                               seed=seed, config=config)
        retrieve_s = time.perf_counter() - started
        refined = refine_record(proposal, bench, RefineConfig(), "lift")
        total_s = time.perf_counter() - started
        data = record_to_dict(refined)
        success = bool(refined.metrics["refine"]["success"])
        reference = references[row["grasp_ids"][0]]
        score = (grasp_score(data, reference, parsed.part, {}) if success
                 else failed_refinement_score(parsed.part, {}))
        retrieved = proposal.provenance["retrieved_object"]
        results.append({"conversation": row["id"], "hand": row["hand"], "object": row["object_id"], "part": parsed.part,
                        "retrieved_object": retrieved, "match": proposal.provenance["match"],
                        "same_category": info[retrieved]["category"] == info[row["object_id"]]["category"],
                        "residual_mm": 1000 * proposal.provenance["alignment_residual_m"],
                        "retrieve_s": retrieve_s, "request_s": total_s,
                        "refine_reason": refined.metrics["refine"]["reason"], **score})
        print(f"[{number + 1}/{len(rows)}] {row['object_id']} {row['hand']} part={parsed.part} "
              f"<- {retrieved} ({proposal.provenance['match']}) refined={success} lift={score['suc']} "
              f"part_hit={score.get('part')} {total_s:.1f} s", flush=True)
    return results


def _share(values) -> str:
    values = [float(v) for v in values]
    return f"{100 * np.mean(values):.0f}%" if values else "-"


def summary(results: list[dict]) -> str:
    rows = []
    for hand in sorted({r["hand"] for r in results}) + ["all"]:
        group = [r for r in results if hand == "all" or r["hand"] == hand]
        rows.append([hand, len(group), _share(r["refine_success"] for r in group), _share(r["suc"] for r in group),
                     _share(r["part"] for r in group), _share(r["intent"] for r in group),
                     _share(r["match"] == "full" for r in group), _share(r["same_category"] for r in group),
                     f"{median([r['residual_mm'] for r in group]):.1f}",
                     f"{median([r['retrieve_s'] for r in group]):.2f}", f"{median([r['request_s'] for r in group]):.1f}"])
    return table(["hand", "n", "refined", "lift", "part hit", "intent", "full match", "same cat.", "residual mm",
                  "retrieve s", "request s"], rows)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__.split("\n\n", 2)[1],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dataset", type=Path, default=Path("data/multigraspset_mini"))
    parser.add_argument("--objects", type=int, default=10, help="test objects (sorted by id)")
    parser.add_argument("--per-cell", type=int, default=1, help="mid-level requests per (object, hand)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-scale", action="store_true", help="rigid alignment (no size ratio)")
    parser.add_argument("--out", type=Path, help="per-request results as JSON")
    args = parser.parse_args(argv)
    config = RetrieveConfig(align=AlignConfig(fit_scale=not args.no_scale))
    started = time.perf_counter()
    results = run(args.dataset, requests(args.dataset, args.objects, args.per_cell, args.seed), config, args.seed)
    print(f"\n# benchmarks/retrieval.py at commit {git_commit()}: {len(results)} mid-level test requests, "
          f"seed {args.seed}, fit_scale {not args.no_scale}; {time.perf_counter() - started:.0f} s on {os.cpu_count()} cores\n")
    print(summary(results))
    if args.out:
        from graspopt.fileio import atomic_write

        atomic_write(args.out, json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
