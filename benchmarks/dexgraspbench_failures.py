"""Why kept `lift` grasps fail `dexgraspbench`, and what the lift's own record predicts of it.

    python -m graspopt.verify RUN/grasps.jsonl --protocol dexgraspbench --out DGB.jsonl --workers 2
    python benchmarks/dexgraspbench_failures.py RUN/grasps.jsonl DGB.jsonl

Reads the kept grasps of a synthesis run (each passed `lift`) and the same grasps re-verified
with `dexgraspbench`, joined by record id. Prints the `dexgraspbench` pass count per hand, its
failures by reason (a squeeze failure — "pushed away while squeezing", "no contact after
squeeze" — is what `dexgraspbench-squeeze` detects alone), and for margins (metres, degrees) on
the object's largest motion over the lift's load phases (what `SynthesisConfig.keep_within`
tests): how many grasps a filter would keep and how many of those pass `dexgraspbench`, with and
without the squeeze filter. The filters are read off stored results, so the same data both
chooses and scores them: an in-sample estimate, to be checked by a synthesis run.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter, defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import git_commit, rate_with_interval, table  # noqa: E402

from graspopt.record import read_records  # noqa: E402

SQUEEZE_FAILURES = ("pushed away while squeezing", "no contact after squeeze")
MARGINS = ((None, None), (0.01, 10.0), (0.0075, 7.5), (0.005, 15.0), (0.01, 5.0))


def joined(kept_path: Path, dgb_path: Path) -> list[dict]:
    """One row per grasp in both files: hand, the lift's largest motion (m, deg), the dgb verdict."""
    lift = {record.record_id: record.metrics["verification"] for _, record in read_records(kept_path)[0]}
    rows = []
    for _, record in read_records(dgb_path)[0]:
        stored = lift.get(record.record_id)
        if stored is None or not stored["passed"]:
            continue
        dgb = record.metrics["verification"]
        rows.append({
            "hand": record.hand, "passed": dgb["passed"], "reason": dgb["reason"].split(" (")[0],
            "translation_m": max((p["max_translation_m"] for p in stored["phases"]), default=0.0),
            "rotation_deg": max((p["max_rotation_deg"] for p in stored["phases"]), default=0.0),
        })
    return rows


def kept_by(rows: list[dict], margin: tuple[float | None, float | None], squeeze: bool) -> list[dict]:
    translation, rotation = margin
    return [row for row in rows
            if (translation is None or (row["translation_m"] <= translation and row["rotation_deg"] <= rotation))
            and not (squeeze and row["reason"] in SQUEEZE_FAILURES)]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("kept", type=Path, help="grasps.jsonl of a synthesis run (kept grasps, lift results stored)")
    parser.add_argument("dgb", type=Path, help="the same grasps re-verified with --protocol dexgraspbench")
    args = parser.parse_args()
    for path in (args.kept, args.dgb):
        if not path.is_file():
            parser.error(f"no such file: {path}")
    rows = joined(args.kept, args.dgb)
    if not rows:
        parser.error("no grasp id is in both files with a passing lift result")
    hands = sorted({row["hand"] for row in rows})
    print(f"# dexgraspbench_failures: commit {git_commit()}, {args.kept} x {args.dgb}, {len(rows)} kept grasps")
    print(table(["hand", "kept", "pass dexgraspbench [95% CI]", "squeeze failures"],
                [[hand, sum(r["hand"] == hand for r in rows),
                  rate_with_interval(sum(r["passed"] for r in rows if r["hand"] == hand), sum(r["hand"] == hand for r in rows)),
                  sum(r["reason"] in SQUEEZE_FAILURES for r in rows if r["hand"] == hand)] for hand in hands]))
    print()
    print(table(["dexgraspbench failure", "grasps"], [[reason, count] for reason, count in
                                                      Counter(r["reason"] for r in rows if not r["passed"]).most_common()]))
    print()
    header = ["filter", "kept of all", "pass dexgraspbench [95% CI]", *(f"{hand}: kept, pass" for hand in hands)]
    lines = []
    for squeeze in (False, True):
        for margin in MARGINS:
            kept = kept_by(rows, margin, squeeze)
            by_hand = defaultdict(list)
            for row in kept:
                by_hand[row["hand"]].append(row)
            name = ("squeeze" if squeeze else "none") if margin[0] is None else \
                f"{'squeeze + ' if squeeze else ''}within {margin[0] * 100:g} cm, {margin[1]:g} deg"
            lines.append([name, f"{len(kept)}/{len(rows)}", rate_with_interval(sum(r["passed"] for r in kept), len(kept)),
                          *(f"{len(by_hand[h])}, {sum(r['passed'] for r in by_hand[h])}" for h in hands)])
    print(table(header, lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
