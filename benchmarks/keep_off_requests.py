"""Requests that keep the hand off a part ("pick up the knife without touching the blade"), read two ways.

    python benchmarks/keep_off_requests.py [--split test] [--workers 2] [--out RESULTS.jsonl]

Until this benchmark's commit an excluded part was only warned about: refinement and acceptance
did not know of it, and ``generate`` printed "warning: ... touches the excluded blade" under
the grasp it returned. Now no link of the hand may touch an excluded part: refinement never
targets it, opens fingers that touch it, keeps every hand geometry near it clear of it in the
projection, and acceptance refuses a grasp that touches it. This benchmark measures both
readings on the very same proposals: for every object of the split with two parts or more and
every hand, one request naming the hand, the object and one part to keep off, drawn per request
with one of several phrasings (seeded), decoded once by the shipped model (``generate``'s
best-of-8 at T 0.8, its lazy order and search pass; no retrieval fallback), then

- ``exclusion ignored``: the proposals' instruction targets without the excluded parts (the old reading);
- ``kept off``: as ``generate`` now reads the request.

Both are scored by what the user asked: delivered (a grasp verified by ``lift``), kept off (no
contact of any link on the excluded part, `llm_frontend.evaluate.instruction_scores`), and
intent = delivered, kept off and penetration <= 0.1 cm. Intervals are Wilson 95 %. With
``--out`` each request's result is appended when it finishes and a rerun skips the requests
already there.
"""

from __future__ import annotations

import argparse
import sys
import time
import zlib
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import git_commit  # noqa: E402
from request_runs import MODEL, answer_both_ways, paired, run_requests, table  # noqa: E402

from graspopt.cli import UserError, positive_int, run_main  # noqa: E402

DATASET = Path(__file__).resolve().parents[1] / "data" / "multigraspset_mini"
READINGS = ("exclusion ignored", "kept off")
# Ways a user keeps the hand off a part, none of them a conversation template of the dataset.
PHRASINGS = (
    "Use {hand} to pick up the {object} without touching the {part}.",
    "With {hand}, grasp the {object} but not by the {part}.",
    "{hand}: hold the {object}, keep your fingers off the {part}.",
    "Grab the {object} with {hand} and avoid the {part}.",
    "Take the {object} using {hand}; do not touch the {part}.",
)


def requests(dataset: Path, split: str, seed: int) -> list[dict]:
    """One request per (object of the split with two parts or more, hand): the part to keep off
    and the phrasing drawn with a generator seeded by (seed, object, hand)."""
    import numpy as np

    from graspopt import hands
    from graspopt.annotate import category_phrases, hand_phrases, part_phrases
    from graspopt.dataset import read_objects

    out = []
    for object_id, entry in sorted(read_objects(dataset).items()):
        parts = list(entry["part_names"])
        if entry["split"] != split or len(parts) < 2:
            continue
        for hand in hands.list_hands():
            rng = np.random.default_rng([seed, zlib.crc32(object_id.encode()), zlib.crc32(hand.encode())])
            part = parts[int(rng.integers(len(parts)))]
            phrasing = PHRASINGS[int(rng.integers(len(PHRASINGS)))]
            text = phrasing.format(hand=hand_phrases(hand)[0], object=category_phrases(entry["category"])[0],
                                   part=part_phrases(part, parts, entry["category"])[0])
            out.append({"key": f"{object_id}|{hand}", "object": object_id, "hand": hand, "part": part,
                        "instruction": text[0].upper() + text[1:],
                        "seed": seed ^ zlib.crc32(f"{object_id}|{hand}".encode())})
    return out


def _ignoring_exclusion(record):
    """The proposal as refinement read it before this benchmark's commit: no excluded parts."""
    from graspopt.record import InstructionTarget

    target = record.instruction_target or InstructionTarget()
    return record.with_updates(instruction_target=InstructionTarget(
        target.part, target.contacts, (), target.other_parts, target.idle_fingers))


def _score(best, request: dict) -> dict:
    from graspopt.acceptance import MAX_PENETRATION_CM
    from llm_frontend.evaluate import instruction_scores

    if not best.verified:
        return {"delivered": False, "kept_off": False, "intent": False, "pen_cm": None}
    data = best.results[0]
    kept_off = instruction_scores(data, None, {}, (request["part"],))["kept_off"]
    pen = float(data["metrics"]["penetration_cm"])
    return {"delivered": True, "kept_off": kept_off, "intent": kept_off and pen <= MAX_PENETRATION_CM, "pen_cm": pen}


def run_one(request: dict) -> dict:
    """Both readings of one request on the same decoded proposals."""
    readings = {READINGS[0]: lambda records: [_ignoring_exclusion(r) for r in records], READINGS[1]: list}
    return answer_both_ways(request, readings, _score)


@run_main
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--split", default="test", choices=("train", "val", "test"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=positive_int, default=2, help="processes, one request each at a time")
    parser.add_argument("--out", help="per-request results (JSONL), appended as they finish; a rerun resumes")
    args = parser.parse_args(argv)
    todo = requests(DATASET, args.split, args.seed)
    if not todo:
        raise UserError(f"the {args.split} split has no objects with two parts or more")
    started = time.perf_counter()
    results, ran = run_requests(todo, run_one, args.workers, args.out)
    misread = [r["key"] for r in results if r["excluded"] != [r["part"]]]
    print(f"# keep_off_requests: commit {git_commit()}, model {MODEL.name}, {DATASET.name} split {args.split}, "
          f"{len(results)} requests (one per object x hand), seed {args.seed}, best-of-8 at T 0.8 (lazy, search), "
          f"no fallback; {time.perf_counter() - started:.0f} s for {ran} new on {args.workers} workers; "
          f"{len(misread)} read with another exclusion than asked{': ' + ', '.join(misread) if misread else ''}")
    print(table(results, READINGS, {"delivered": "delivered (lift)", "kept_off": "kept off the part",
                                    "intent": "intent"}))
    print("\npaired: " + "; ".join(paired(results, READINGS, key) for key in ("delivered", "intent")))
    return 0


if __name__ == "__main__":
    sys.exit(main())
