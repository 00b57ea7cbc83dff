"""Hand-written phrasings answered end to end, scored by what a careful human means.

    python benchmarks/phrasing_requests.py [--workers 2] [--out RESULTS.jsonl]

`benchmarks/phrasings.py` scores how the parser reads the held-out phrasing set
(`benchmarks/phrasings/heldout_s23.jsonl`: 100 instructions written by a helper session with the
reading a careful human means, before the parser ran). This benchmark answers every one of them
that names a hand and is not meant to be refused, as ``generate --refine`` would: the shipped
model decodes best-of-8 at T 0.8 once, on a fresh library instance of the case's category
(seed 10,000 + the case's line number: an object in no dataset split), then best-of-N refines and
verifies (lazy order, search pass, no retrieval fallback) under two readings of the instruction,
on the very same proposals:

- ``parser at e0a32a5``: the instruction targets as the parser read them before session 23
  (stored in `benchmarks/phrasings/readings/heldout_s23_e0a32a5.jsonl`; a refusal then delivers
  nothing);
- ``parser now``: as ``generate`` reads the instruction at this commit.

Both are scored against the *expected* reading, not the parsed one: delivered (a grasp verified by
``lift``); meant = it touches the expected part, makes every expected finger contact (a finger
"on any part" must touch), touches none of the expected parts to keep off, and no expected idle
finger touches; intent = delivered, meant and penetration <= 0.1 cm. Intervals are Wilson 95 %.
With ``--out`` each request's result is appended when it finishes and a rerun skips those there.

    python benchmarks/phrasing_requests.py --synthesis-fallback RESULTS.jsonl [--workers 2]

adds ``parser now + synthesis fallback`` to stored results: where the parser-now reading
delivered nothing, the synthesis fallback of ``generate --fallback synthesis`` runs on the
request's object and best-of-N refines and verifies what it offers (`with_synthesis_fallback`).
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from request_runs import answer_both_ways, benchmark_main  # noqa: E402

from graspopt.cli import run_main  # noqa: E402

READINGS = ("parser at e0a32a5", "parser now")
HERE = Path(__file__).resolve().parent / "phrasings"
CASES = HERE / "heldout_s23.jsonl"
OLD_READINGS = HERE / "readings" / "heldout_s23_e0a32a5.jsonl"
FIRST_SEED = 10_000  # library instances past every dataset build's seeds


def requests(dataset: Path, split: str, seed: int) -> list[dict]:
    """One request per held-out case that names a hand and is not a refusal (``dataset`` and
    ``split`` are not used: the objects are fresh library instances)."""
    from graspopt import objects

    old = [json.loads(line)["reading"] for line in OLD_READINGS.read_text().splitlines() if line.strip()]
    out = []
    for index, line in enumerate(CASES.read_text().splitlines()):
        case = json.loads(line)
        expect = case["expect"]
        if "refuse" in expect or not expect.get("hand"):
            continue
        obj = objects.make_object(case["object"], FIRST_SEED + index)
        out.append({"key": f"{index:03d}|{obj.object_id}", "object": obj.object_id, "hand": expect["hand"],
                    "instruction": case["text"], "expect": expect, "old": old[index], "seed": seed + index})
    return out


def _as_read_at(reading: dict):
    """The proposals' instruction targets replaced by a stored reading (None: it was refused)."""
    from graspopt import hands
    from graspopt.record import InstructionTarget, placed_contacts

    if "error" in reading:
        return lambda records: []

    def replace(records):
        out = []
        for record in records:
            target = InstructionTarget(reading["part"], reading["contacts"], tuple(reading["excluded_parts"]),
                                       tuple(reading["other_parts"]), tuple(reading["idle_fingers"])
                                       ).on_hand(hands.load_hand_spec(record.hand).fingers)
            out.append(record.with_updates(instruction_target=target, contacts=placed_contacts(target.contacts)))
        return out
    return replace


def _score(best, request: dict) -> dict:
    from graspopt.acceptance import MAX_PENETRATION_CM
    from llm_frontend.evaluate import contacts_made, meets_instruction

    if best is None or not best.verified:
        return {"delivered": False, "meant": False, "intent": False, "pen_cm": None}
    data, expect = best.results[0], request["expect"]
    made, _ = contacts_made(data)
    meant = (meets_instruction(data, expect["part"], _any_part(expect["contacts"]), tuple(expect["excluded"]))
             and not any(made.get(finger) for finger in expect["idle"]))
    pen = float(data["metrics"]["penetration_cm"])
    return {"delivered": True, "meant": meant, "intent": meant and pen <= MAX_PENETRATION_CM, "pen_cm": pen}


def _any_part(contacts: dict[str, str]) -> dict[str, str]:
    from graspopt.record import ANY_PART

    return {finger: ANY_PART if part == "*" else part for finger, part in contacts.items()}


def run_one(request: dict) -> dict:
    """Both readings of one request on the same decoded proposals; a request the parser now refuses
    delivers nothing under that reading."""
    from llm_frontend.instruction import InstructionError

    old = _as_read_at(request["old"])
    try:
        return answer_both_ways(request, {READINGS[0]: old, READINGS[1]: list}, _score)
    except InstructionError as error:
        failed = _score(None, request)
        return {**request, "read_as": f"refused: {error}", "excluded": [],
                "readings": {name: {**failed, "s": 0.0} for name in READINGS}}


def with_synthesis_fallback(row: dict) -> dict:
    """``generate --refine --fallback synthesis`` on a stored result: when the parser-now reading
    delivered nothing, the synthesis fallback's grasps (`llm_frontend.generate.synthesis_fallback`
    on the request's object, with the request's reading) go through best-of-N and are scored the
    same way; otherwise the stored score stands (a fallback runs only when nothing verified)."""
    from graspopt import hands
    from llm_frontend.best_of_n import BestOfNConfig, best_of_n
    from llm_frontend.generate import synthesis_fallback
    from llm_frontend.instruction import InstructionError, parse_instruction
    from graspopt.workbench import get_workbench

    now = row["readings"][READINGS[1]]
    if now["delivered"]:
        return {**row, "fallback": {**now, "ran": False}}
    obj = get_workbench(row["hand"], row["object"]).object
    specs = {h: hands.load_hand_spec(h) for h in hands.list_hands()}
    try:
        parsed = parse_instruction(row["instruction"], hands=specs, part_names=obj.part_names, category=obj.category)
    except InstructionError:
        return {**row, "fallback": {**now, "ran": False}}
    started = time.perf_counter()
    offered = synthesis_fallback(row["hand"], row["object"], parsed, row["seed"])()
    # as `best_of_n.after_fallback` runs a fallback's records: one pass, each searched at once
    best = best_of_n(offered, replace(BestOfNConfig(), search_proposals=0, rounds=1)) if offered else None
    return {**row, "fallback": {**_score(best, row), "ran": True, "s": time.perf_counter() - started}}


def fallback_main(results_path: str, workers: int) -> int:
    """The ``--synthesis-fallback RESULTS`` table: the stored readings and parser now + fallback."""
    from common import git_commit
    from request_runs import rate, run_requests

    rows = [json.loads(line) for line in Path(results_path).read_text().splitlines() if line.strip()]
    started = time.perf_counter()
    done, _ = run_requests(rows, with_synthesis_fallback, workers, None)
    for row in done:
        row["readings"]["parser now + synthesis fallback"] = row["fallback"]
    names = [*READINGS, "parser now + synthesis fallback"]
    ran = sum(row["fallback"]["ran"] for row in done)
    print(f"# phrasing_requests --synthesis-fallback: commit {git_commit()}, {len(done)} stored requests of "
          f"{results_path}; the fallback ran on the {ran} that delivered nothing; {time.perf_counter() - started:.0f} s "
          f"on {workers} workers")
    print("| hand | reading | requests | delivered (lift) | as meant | intent |")
    print("|---|---|---|---|---|---|")
    for hand in [*sorted({r["hand"] for r in done}), "all"]:
        group = [r for r in done if hand in (r["hand"], "all")]
        for name in names:
            cells = " | ".join(rate(group, name, key) for key in ("delivered", "meant", "intent"))
            print(f"| {hand} | {name} | {len(group)} | {cells} |")
    return 0


@run_main
def main(argv: list[str] | None = None) -> int:
    if argv is None:
        argv = sys.argv[1:]
    if argv[:1] == ["--synthesis-fallback"]:
        workers = int(argv[argv.index("--workers") + 1]) if "--workers" in argv else 2
        return fallback_main(argv[1], workers)
    return benchmark_main(argv, name="phrasing_requests", description=__doc__, requests=requests, run_one=run_one,
                          readings=READINGS, empty="held-out cases", unit="one per held-out case naming a hand",
                          columns={"delivered": "delivered (lift)", "meant": "as meant", "intent": "intent"},
                          paired_keys=("meant", "intent"))


if __name__ == "__main__":
    sys.exit(main())
