"""How often the instruction parser reads a hand-written phrasing as a careful human means it.

    python benchmarks/phrasings.py                      # both stored sets
    python benchmarks/phrasings.py --set benchmarks/phrasings/heldout_s23.jsonl --failures

Each line of a set is ``{"text", "object" (a library category), "expect"}``. ``expect`` is either
``{"refuse": "error"}`` (the parser must raise `InstructionError`), ``{"refuse": "error or note"}``
(it must raise or give a note), or the reading: ``hand``, ``part`` (the first part asked for),
``contacts`` (finger -> part, "*" for any part), ``excluded`` and ``idle`` (sorted), plus optional
``note`` (a substring one of the notes must contain) and ``parts`` (every part asked for, in order).
A case is read as meant when all of them match.

The sets (session 23), each written by a helper session from its own reading of the task, with the
expectations written before the parser ran:

- ``review_s23.jsonl`` (154): an adversarial review. The parser was then changed for the patterns
  it found, so it is in-sample for the parser from session 23 on.
- ``heldout_s23.jsonl`` (100): written afterwards, without sight of the review set, the test
  fixtures or the docs, and scored on the parser before and after the session's first changes.
  Its failures then led to a few more words (so from then on it is in-sample as well).

Prints the commit, and per set: n, read as meant with a Wilson 95 % interval, and the rate per
hand named. Pure CPU, a few seconds.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.common import git_commit, rate_with_interval, table  # noqa: E402
from graspopt import hands as hand_registry, objects  # noqa: E402
from graspopt.record import ANY_PART  # noqa: E402
from llm_frontend.instruction import InstructionError, parse_instruction  # noqa: E402

SETS = sorted((Path(__file__).parent / "phrasings").glob("*.jsonl"))


def reading(text: str, category: str, hands, parts) -> dict:
    """What the parser makes of ``text`` for a library object of ``category``: the fields a case
    expects, or {"error": message}."""
    try:
        parsed = parse_instruction(text, hands=hands, part_names=parts[category], category=category)
    except InstructionError as error:
        return {"error": str(error)}
    return {"hand": parsed.hand, "part": parsed.part, "parts": list(parsed.parts_mentioned),
            "contacts": {f: "*" if p == ANY_PART else p for f, p in parsed.contacts.items()},
            "excluded": sorted(parsed.excluded_parts), "idle": sorted(parsed.idle_fingers),
            "notes": list(parsed.notes), "summary": parsed.summary()}


def read_as_meant(expect: dict, got: dict) -> bool:
    if "refuse" in expect:
        return "error" in got or (expect["refuse"] == "error or note" and bool(got["notes"]))
    if "error" in got:
        return False
    same = all(got[key] == expect[key] for key in ("hand", "part", "contacts", "excluded", "idle"))
    if "parts" in expect:
        same = same and got["parts"] == expect["parts"]
    if "note" in expect:
        same = same and any(expect["note"] in note for note in got["notes"])
    return same


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--set", type=Path, action="append", help="a phrasing set (.jsonl); default: every stored set")
    parser.add_argument("--failures", action="store_true", help="also list every case not read as meant")
    args = parser.parse_args(argv)
    hands = {name: hand_registry.load_hand_spec(name) for name in hand_registry.list_hands()}
    parts = {entry["name"]: tuple(entry["parts"]) for entry in objects.category_info()}
    print(f"# phrasings: commit {git_commit()}")
    rows, failures = [], []
    for path in args.set or SETS:
        cases = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
        by_hand = defaultdict(lambda: [0, 0])
        right = 0
        for case in cases:
            got = reading(case["text"], case["object"], hands, parts)
            ok = read_as_meant(case["expect"], got)
            right += ok
            tally = by_hand[case["expect"].get("hand") or ("refusal" if "refuse" in case["expect"] else "none named")]
            tally[0] += ok
            tally[1] += 1
            if not ok:
                failures.append((path.name, case, got))
        hands_column = ", ".join(f"{hand} {ok}/{n}" for hand, (ok, n) in sorted(by_hand.items()))
        rows.append([path.name, len(cases), rate_with_interval(right, len(cases)), hands_column])
    print(table(["set", "n", "read as meant [95% CI]", "by hand expected (right/n)"], rows))
    if args.failures:
        for name, case, got in failures:
            shown = got.get("error") or f"{got['summary']} | notes: {got['notes']}"
            print(f"- {name}: {case['text']!r} ({case['object']})\n    expected {case['expect']}\n    got      {shown}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
