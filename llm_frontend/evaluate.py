"""Score a trained front end on a dataset split, as in the seed paper's tables.

    python -m llm_frontend.evaluate --model runs/graspllm-tiny/model --split test --per-cell 10

For sampled single-round conversations of the split (by hand x instruction level, seen and
held-out phrasings alike), the model answers greedily; each proposal is scored as it is and after
the Drake post-solver (`--refine`):

* ``CD``: Chamfer distance (cm, unsquared) between 512 hand-surface samples of the proposal and of
  the dataset grasp the conversation was written from (grasp intention);
* ``Pen``: maximum penetration (cm), two-sided (hand into object, object into hand);
* ``Suc``: share passing the simulated lift test (`graspopt.verification`, protocol ``lift``);
* ``Part``: share whose contacts include the instructed part (mid and high levels);
* ``Fingers``: share of instructed finger -> part contacts the grasp makes (high level);
* ``Intent``: share that pass the lift, touch the instructed part and fingers and penetrate at
  most 0.1 cm;
* ``Refined``: share of refinements that met the post-solver's own acceptance. A request whose
  refinement failed counts as a failure in every refined column (no CD/Pen), never as its
  unrefined proposal.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import time
from pathlib import Path
from typing import Any, Collection, Sequence

import numpy as np

from graspopt.acceptance import MAX_PENETRATION_CM
from graspopt.cli import UserError, check_output_path, existing_dir, positive_int, run_main
from graspopt.dataset.splits import SPLITS
from graspopt.record import part_matches

LOG = logging.getLogger("llm_frontend.evaluate")
LEVELS = ("low", "mid", "high")



def is_request(row: dict) -> bool:
    """Is this conversation row one the evaluation scores (single round, a known level)?"""
    return row["type"] == "single_round" and row["level"] in LEVELS


def sample_rows(rows: Sequence[dict], per_cell: int, seed: int, hands: Sequence[str] | None = None) -> list[dict]:
    """Up to ``per_cell`` single-round rows per (hand, level), drawn with a seeded generator."""
    cells: dict[tuple[str, str], list[dict]] = {}
    for row in rows:
        if is_request(row) and (not hands or row["hand"] in hands):
            cells.setdefault((row["hand"], row["level"]), []).append(row)
    rng = np.random.default_rng(seed)
    chosen = []
    for key in sorted(cells):
        group = cells[key]
        chosen += [group[i] for i in sorted(rng.permutation(len(group))[:per_cell])]
    return chosen


def check_hands(requested: Sequence[str] | None, available: Collection[str], reason: str) -> None:
    """Refuse ``--hand`` names outside ``available``; None or [] (every hand) passes.

    Names match exactly, as in the hand registry (`graspopt.hands.load_hand_spec`, ``synthesize
    --hand``): 'Allegro' is not 'allegro'.

    Args:
        requested: the ``--hand`` values.
        available: the hands allowed here (the registry's, the model's, or those with requests).
        reason: what a refused name is, e.g. "unknown hand; known hands".

    Raises:
        UserError: ``--hand NAME[, NAME]: <reason>: <available, comma separated>``.
    """
    refused = [hand for hand in dict.fromkeys(requested or ()) if hand not in available]
    if refused:
        raise UserError(f"--hand {', '.join(refused)}: {reason}: {', '.join(sorted(available)) or 'none'}")


def hand_points(record) -> np.ndarray:
    """The point set CD compares: the hand's surface samples (`HandKinematics.sample_surface_points`,
    metres, object frame) at a grasp record's wrist pose and joints."""
    from graspopt.workbench import get_workbench

    bench = get_workbench(record.hand, record.object)
    return bench.kinematics.sample_surface_points(record.X_OH(), bench.spec.joint_vector(record.joints))


def grasp_score(data: dict, reference, instructed_part: str | None, instructed: dict[str, str]) -> dict[str, Any]:
    """CD / Pen / Suc / Part / Fingers of one grasp (JSON record with metrics) against its reference record."""
    from graspopt.metrics import chamfer_distance_cm
    from graspopt.record import record_from_dict

    metrics = data.get("metrics", {})
    score = {"cd_cm": chamfer_distance_cm(hand_points(record_from_dict(data)), hand_points(reference), squared=False),
             "pen_cm": float(metrics.get("penetration_cm", np.nan)),
             "suc": bool(metrics.get("verification", {}).get("passed", False)),
             **instruction_scores(data, instructed_part, instructed)}
    if "refine" in metrics:
        score["refine_success"] = bool(metrics["refine"]["success"])
    score["intent"] = intent_success(score)
    return score


def contacts_made(data: dict) -> tuple[dict[str, set[str]], set[str]]:
    """(finger -> every part it touches, parts touched) of a grasp's contacts, from a JSON
    record: refine stores them on the record, verify in its metrics; the palm counts as a finger.
    A finger that touches two parts makes a contact with each, as the acceptance rule reads it
    (`graspopt.metrics.contacts_match`)."""
    details = data.get("contact_details") or data.get("metrics", {}).get("contact_details") or []
    made: dict[str, set[str]] = {}
    for detail in details:
        if detail.get("finger"):
            made.setdefault(detail["finger"], set()).add(detail["part"])
    return made, {d["part"] for d in details}


def instruction_scores(data: dict, instructed_part: str | None, instructed: dict[str, str],
                       excluded: Sequence[str] = ()) -> dict[str, Any]:
    """``part``: does the grasp touch the instructed part (only when one is instructed);
    ``fingers``: the share of instructed finger -> part contacts it makes (only when some are);
    ``kept_off``: does it touch none of the ``excluded`` parts, with any link (only when some are)."""
    made, parts = contacts_made(data)
    score: dict[str, Any] = {}
    if instructed_part:
        score["part"] = instructed_part in parts
    if instructed:
        score["fingers"] = float(np.mean([any(part_matches(p, touched) for touched in made.get(f, ()))
                                          for f, p in instructed.items()]))
    if excluded:
        score["kept_off"] = not parts & set(excluded)
    return score


def _meets(score: dict[str, Any]) -> bool:
    return bool(score.get("part", True) and score.get("fingers", 1.0) == 1.0 and score.get("kept_off", True))


def meets_instruction(data: dict, instructed_part: str | None, instructed: dict[str, str],
                      excluded: Sequence[str] = ()) -> bool:
    """The static half of intent-success: touches the instructed part, makes every instructed
    contact and touches no excluded part (no simulation)."""
    return _meets(instruction_scores(data, instructed_part, instructed, excluded))


def intent_success(score: dict[str, Any], max_penetration_cm: float = MAX_PENETRATION_CM) -> bool:
    """Passed the lift, touches the instructed part and every instructed finger's part, keeps off
    the excluded parts, and penetrates at most ``max_penetration_cm``."""
    return bool(score["suc"] and _meets(score) and score["pen_cm"] is not None
                and score["pen_cm"] <= max_penetration_cm)


def failed_refinement_score(instructed_part: str | None, instructed: dict[str, str]) -> dict[str, Any]:
    """The score of a request whose refinement failed: nothing was delivered, so it fails every
    test and has no CD or Pen (the unrefined proposal is never scored in its place)."""
    score: dict[str, Any] = {"cd_cm": None, "pen_cm": None, "suc": False, "refine_success": False, "intent": False}
    if instructed_part:
        score["part"] = False
    if instructed:
        score["fingers"] = 0.0
    return score


def evaluate(bundle, dataset: str | Path, split: str, per_cell: int, seed: int, refine: bool,
             progress: bool = True, hands_filter: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """Per-conversation results: hand, level, held-out phrasing, and scores ``raw`` (and ``refined``).

    Raises:
        UserError: a ``hands_filter`` hand the bundle was not trained for or without single-round
            requests in ``split``, or no such request at all (checked before any proposal).
    """
    from tqdm import tqdm

    from graspopt import hands
    from graspopt.dataset import load_conversations, load_records
    from graspopt.record import ObjectRef, record_to_dict
    from graspopt.refine import refine_one
    from graspopt.verify import verify_one
    from graspopt.workbench import get_workbench
    from llm_frontend.generate import GenerateRequest, propose
    from llm_frontend.instruction import parse_instruction
    from llm_frontend.pointcloud import cloud_from_object

    check_hands(hands_filter, bundle.hands, "the model was not trained for it; it knows")
    conversations = load_conversations(dataset, split=split)
    check_hands(hands_filter, {row["hand"] for row in conversations if is_request(row)},
                f"no single-round {split} requests for it in {dataset}; hands with some")
    rows = sample_rows(conversations, per_cell, seed, hands_filter)
    if not rows:  # nothing to score: a user error (exit 2), not an empty table
        raise UserError(f"no single-round {split} requests in {dataset}")
    records = {r.record_id: r for r in load_records(dataset, split=split)}
    specs = {h: hands.load_hand_spec(h) for h in bundle.hands}
    clouds: dict[str, Any] = {}
    results = []
    for row in tqdm(rows, desc=f"evaluate {split}", unit="request", disable=not progress):
        reference = records[row["grasp_ids"][0]]
        obj = get_workbench(row["hand"], row["object_id"]).object  # loaded once per process, shared with scoring
        if row["object_id"] not in clouds:
            clouds[row["object_id"]] = cloud_from_object(obj, bundle.num_points, seed)
        instruction = row["conversations"][0]["value"]
        parsed = parse_instruction(instruction, hands=specs, part_names=obj.part_names, category=obj.category)
        started = time.perf_counter()
        (proposal,) = propose(bundle, clouds[row["object_id"]], GenerateRequest(instruction, hand=row["hand"]),
                              ObjectRef(id=obj.object_id), parsed)
        decode_s = time.perf_counter() - started
        _, raw, error = verify_one((0, record_to_dict(proposal), "lift", ()))
        if raw is None:
            raise RuntimeError(f"{row['id']}: verification failed to run: {error}")
        entry = {"conversation": row["id"], "hand": row["hand"], "level": row["level"],
                 "heldout_phrasing": bool(row["heldout_phrasing"]), "decode_s": decode_s,
                 "raw": grasp_score(raw, reference, parsed.part if row["level"] != "low" else None, parsed.contacts)}
        if refine:
            _, refined, error = refine_one((0, record_to_dict(proposal), "lift", ()))
            part = parsed.part if row["level"] != "low" else None
            if refined is None:
                entry["refine_error"] = error
                entry["refined"] = failed_refinement_score(part, parsed.contacts)
            else:
                entry["refine_s"] = refined["metrics"]["refine"]["time_s"]
                entry["refined"] = (grasp_score(refined, reference, part, parsed.contacts)
                                    if refined["metrics"]["refine"]["success"]
                                    else failed_refinement_score(part, parsed.contacts))
        results.append(entry)
    return results


def _mean(values) -> str:
    values = [float(v) for v in values if v is not None and np.isfinite(float(v))]
    return f"{np.mean(values):.3f}" if values else "-"


def _share(values) -> str:
    values = [float(v) for v in values if v is not None]
    return f"{100 * np.mean(values):.0f}%" if values else "-"


def table(results: list[dict], stage: str, group_by: str) -> str:
    """Markdown table of mean scores for ``stage`` ('raw' or 'refined') grouped by 'hand' or 'level'."""
    header = [group_by, "n", "CD cm", "Pen cm", "Suc", "Part", "Fingers", "Intent"] + (["Refined"] if stage == "refined" else [])
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    keys = sorted({r[group_by] for r in results}, key=lambda k: LEVELS.index(k) if k in LEVELS else k)
    for key in keys + ["all"]:
        group = [r[stage] for r in results if stage in r and (key == "all" or r[group_by] == key)]
        if not group:
            continue
        lines.append("| " + " | ".join([str(key), str(len(group)), _mean(g["cd_cm"] for g in group),
                                        _mean(g["pen_cm"] for g in group), _share(g["suc"] for g in group),
                                        _share(g.get("part") for g in group), _share(g.get("fingers") for g in group),
                                        _share(g.get("intent") for g in group)]
                                       + ([_share(g.get("refine_success") for g in group)] if stage == "refined" else []))
                     + " |")
    return "\n".join(lines)


@run_main
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m llm_frontend.evaluate", description=__doc__.split("\n\n")[0],
                                     epilog=__doc__.split("\n\n", 2)[2], formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", type=existing_dir, required=True, help="a trained bundle folder")
    parser.add_argument("--dataset", type=existing_dir, default=Path("data/multigraspset_mini"),
                        help="Multi-GraspSet folder")
    parser.add_argument("--split", default="test", choices=SPLITS, help="dataset split to score (default test)")
    parser.add_argument("--per-cell", type=positive_int, default=10, help="conversations per (hand, level)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--hand", action="append", help="only this hand (repeatable; default: all)")
    parser.add_argument("--refine", action="store_true", help="also score the proposals after the Drake post-solver")
    parser.add_argument("--out", type=Path, help="write per-conversation results as JSON here")
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    if args.out is not None:
        check_output_path(args.out, "file")
    for folder in ("grasps", "conversations"):  # before the model loads
        if not (args.dataset / folder).is_dir():
            raise UserError(f"--dataset {args.dataset}: not a Multi-GraspSet folder (no {folder}/); build one "
                            "with `python -m graspopt.dataset build`")
    from graspopt import hands

    check_hands(args.hand, hands.list_hands(), "unknown hand; known hands")  # before the model loads
    logging.basicConfig(level=logging.WARNING)
    from graspopt.dataset import DatasetError
    from graspopt.fileio import atomic_write
    from llm_frontend.bundle import BundleError, load_bundle

    try:
        bundle = load_bundle(args.model)
        started = time.perf_counter()
        results = evaluate(bundle, args.dataset, args.split, args.per_cell, args.seed, args.refine, not args.quiet,
                           args.hand)
    except (BundleError, DatasetError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    elapsed = time.perf_counter() - started
    if args.out:
        atomic_write(args.out, json.dumps(results, indent=1))
    from graspopt.provenance import git_commit

    print(f"# llm_frontend.evaluate at commit {git_commit()}: {args.model}, {args.dataset} split {args.split}, "
          f"{len(results)} single-round "
          f"requests (<= {args.per_cell} per hand x level, seed {args.seed}); {elapsed:.0f} s on {os.cpu_count()} cores")
    for stage in ("raw", "refined") if args.refine else ("raw",):
        for group_by in ("hand", "level"):
            print(f"\n{stage} proposals by {group_by}:\n" + table(results, stage, group_by))
    decode = [r["decode_s"] for r in results]
    refine = [r["refine_s"] for r in results if "refine_s" in r]
    print(f"\nmedian decode {np.median(decode):.3f} s per grasp" + (f", median refine {np.median(refine):.3f} s" if refine else ""))
    seen = [r for r in results if not r["heldout_phrasing"]]
    unseen = [r for r in results if r["heldout_phrasing"]]
    for name, group in (("seen phrasings", seen), ("held-out phrasings", unseen)):
        if group:
            stage = "refined" if args.refine else "raw"
            print(f"\n{stage} proposals, {name}:\n" + table(group, stage, "level"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
