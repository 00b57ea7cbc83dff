"""Synthesis benchmark: per hand over library categories, how many attempts give verified grasps, at what cost.

    python benchmarks/synthesis.py [--categories 10] [--num 3] [--workers 2] [--out benchmarks/out/synthesis]

For each hand and each of the first N categories (instance seed 0) it runs `graspopt.synthesize`
(resumable: a second run reuses the shards) and reports attempts, verified grasps, yield, the median
over objects of CPU seconds per verified grasp (all attempts' CPU time, verification included),
the largest penetration of a kept grasp, the median Ferrari-Canny epsilon, and how many of the
objects' parts were touched by a kept grasp.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import median, table  # noqa: E402

from graspopt import hands, objects  # noqa: E402
from graspopt.synthesize import SynthesisConfig, synthesize  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--categories", type=int, default=10)
    parser.add_argument("--num", type=int, default=3, help="verified grasps wanted per (hand, object)")
    parser.add_argument("--attempts-per-batch", type=int, default=8)
    parser.add_argument("--max-batches", type=int, default=2)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--hands", default="all")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/out/synthesis"))
    args = parser.parse_args()
    hand_names = hands.list_hands() if args.hands == "all" else args.hands.split(",")
    categories = objects.list_categories()[: args.categories]
    refs = [objects.make_object(category, 0).object_id for category in categories]
    config = SynthesisConfig(attempts_per_batch=args.attempts_per_batch, max_batches=args.max_batches)
    summary = synthesize(hand_names, refs, args.num, 0, args.out, config, workers=args.workers)
    grasps = [json.loads(line) for line in (args.out / "grasps.jsonl").read_text().splitlines() if line]
    rows = []
    for hand in hand_names:
        stats = [row for row in summary["rows"] if row["hand"] == hand]
        attempts = sum(row["attempts"] for row in stats)
        verified = sum(row["verified"] for row in stats)
        per_grasp = [row["cpu_s"] / row["verified"] for row in stats if row["verified"]]
        kept = [g for g in grasps if g["hand"] == hand]
        parts_touched = {(g["object"]["id"], part) for g in kept for part in g.get("contacts", {}).values()}
        parts_total = sum(len(objects.load_object(ref).part_names) for ref in refs)
        rows.append([
            hand, len(refs), attempts, verified, f"{100 * verified / max(1, attempts):.1f}%",
            median(per_grasp), max((g["metrics"]["penetration_cm"] for g in kept), default=float("nan")),
            median([g["metrics"]["epsilon"] for g in kept]), f"{len(parts_touched)}/{parts_total}",
        ])
    print(f"# synthesis: categories {', '.join(categories)}; seed 0; {args.attempts_per_batch} attempts x "
          f"<= {args.max_batches} batches per (hand, object); {args.workers} workers; {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.1f}")
    print(table(["hand", "objects", "attempts", "verified", "yield", "median CPU s / verified grasp",
                 "max pen cm", "median epsilon", "parts touched"], rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
