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

import sys
import zlib
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from request_runs import answer_both_ways, benchmark_main  # noqa: E402

from graspopt.cli import run_main  # noqa: E402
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


def _misread(results: list[dict]) -> str:
    misread = [r["key"] for r in results if r["excluded"] != [r["part"]]]
    return f"; {len(misread)} read with another exclusion than asked{': ' + ', '.join(misread) if misread else ''}"


@run_main
def main(argv: list[str] | None = None) -> int:
    return benchmark_main(argv, name="keep_off_requests", description=__doc__, requests=requests, run_one=run_one,
                          readings=READINGS, empty="objects with two parts or more", note=_misread,
                          columns={"delivered": "delivered (lift)", "kept_off": "kept off the part", "intent": "intent"},
                          paired_keys=("delivered", "intent"))


if __name__ == "__main__":
    sys.exit(main())
