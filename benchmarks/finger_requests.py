"""Requests that name fingers but no part ("grasp the mug with thumb and middle finger"), read two ways.

    python benchmarks/finger_requests.py [--split test] [--workers 2] [--out RESULTS.jsonl]

Until 44d308c the parser dropped fingers named without a part: such a request was a low-level
one, and whatever grasp best-of-N verified first was returned. Since then each named finger must
touch the object, on any part (`graspopt.record.ANY_PART`), through refinement's targets and
acceptance. This benchmark measures both readings on the very same proposals: for every object
of the split and every hand, one request "Use the <hand> to grasp the <object> with <finger A>
and <finger B>." (the thumb and another finger, or two fingers of a hand without a thumb, drawn
per request, seeded), decoded once by the shipped model
(``generate``'s best-of-8 at T 0.8, its lazy order and search pass; no retrieval fallback), then

- ``fingers ignored``: the proposals' instruction targets without the finger contacts (the old reading);
- ``fingers on any part``: as ``generate`` now reads the request.

Both are scored by what the user asked: delivered (a grasp verified by ``lift``), both fingers
touching (the acceptance rule's contact reading), and intent = delivered, both fingers touching
and penetration <= 0.1 cm. Intervals are Wilson 95 %. With ``--out`` each request's result is
appended when it finishes and a rerun skips the requests already there.
"""

from __future__ import annotations

import sys
import zlib
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from request_runs import answer_both_ways, benchmark_main  # noqa: E402

from graspopt.cli import run_main  # noqa: E402
READINGS = ("fingers ignored", "fingers on any part")


def requests(dataset: Path, split: str, seed: int) -> list[dict]:
    """One request per (object of the split, hand): the thumb and one other finger (a hand without
    a thumb: two fingers) drawn with a generator seeded by (seed, object, hand), named as the
    conversations name them (`graspopt.annotate`)."""
    import numpy as np

    from graspopt import hands
    from graspopt.annotate import category_phrases, finger_phrases, hand_phrases
    from graspopt.dataset import read_objects

    out = []
    for object_id, entry in sorted(read_objects(dataset).items()):
        if entry["split"] != split:
            continue
        for hand in hands.list_hands():
            spec = hands.load_hand_spec(hand)
            rng = np.random.default_rng([seed, zlib.crc32(object_id.encode()), zlib.crc32(hand.encode())])
            names = list(spec.fingers)
            if "thumb" in names:  # an opposed pair, as a user would name it: the thumb and another finger
                others = [f for f in names if f != "thumb"]
                fingers = ["thumb", others[int(rng.integers(len(others)))]]
            else:
                fingers = [names[i] for i in sorted(rng.choice(len(names), 2, replace=False))]
            two_pad = len(spec.fingers) == 2
            names = [finger_phrases(f, two_pad=two_pad)[0] for f in fingers]
            text = (f"Use {hand_phrases(hand)[0]} to grasp the {category_phrases(entry['category'])[0]} "
                    f"with {names[0]} and {names[1]}.")
            out.append({"key": f"{object_id}|{hand}", "object": object_id, "hand": hand, "fingers": fingers,
                        "instruction": text, "seed": seed ^ zlib.crc32(f"{object_id}|{hand}".encode())})
    return out


def _without_fingers(record):
    """The proposal as the parser read the request before 44d308c: no finger contacts at all."""
    from graspopt.record import InstructionTarget

    target = record.instruction_target or InstructionTarget()
    return record.with_updates(contacts={}, instruction_target=InstructionTarget(
        target.part, {}, target.excluded_parts, target.other_parts))


def _score(best, fingers: list[str]) -> dict:
    from graspopt.acceptance import MAX_PENETRATION_CM
    from graspopt.record import ANY_PART
    from llm_frontend.evaluate import instruction_scores

    if not best.verified:
        return {"delivered": False, "fingers": False, "intent": False, "pen_cm": None}
    data = best.results[0]
    touched = instruction_scores(data, None, {f: ANY_PART for f in fingers})["fingers"] == 1.0
    pen = float(data["metrics"]["penetration_cm"])
    return {"delivered": True, "fingers": touched, "intent": touched and pen <= MAX_PENETRATION_CM, "pen_cm": pen}


def run_one(request: dict) -> dict:
    """Both readings of one request on the same decoded proposals."""
    readings = {READINGS[0]: lambda records: [_without_fingers(r) for r in records], READINGS[1]: list}
    return answer_both_ways(request, readings, lambda best, req: _score(best, req["fingers"]))


@run_main
def main(argv: list[str] | None = None) -> int:
    return benchmark_main(argv, name="finger_requests", description=__doc__, requests=requests, run_one=run_one,
                          readings=READINGS, empty="objects",
                          columns={"delivered": "delivered (lift)", "fingers": "both fingers touch", "intent": "intent"})


if __name__ == "__main__":
    sys.exit(main())
