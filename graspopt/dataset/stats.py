"""Dataset statistics (the seed paper's Table 1 and finer counts) and seeded re-verification."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from graspopt.dataset.splits import SPLITS
from graspopt.dataset.tables import load_conversations, load_grasp_rows, read_objects, row_to_record


def dataset_stats(dataset_dir: str | Path) -> dict[str, Any]:
    """Counts of a dataset folder: totals, grasps per hand and split, conversations per split,
    level and type, objects per split."""
    rows = load_grasp_rows(dataset_dir)
    conversations = load_conversations(dataset_dir)
    objects = read_objects(dataset_dir)
    per_hand: dict[str, dict[str, int]] = {}
    for row in rows:
        per_hand.setdefault(row["hand"], {s: 0 for s in SPLITS})[row["split"]] += 1
    return {
        "hands": len(per_hand),
        "objects": len({row["object_id"] for row in rows}),
        "categories": len({row["category"] for row in rows}),
        "grasps": len(rows),
        "conversations": len(conversations),
        "objects_per_split": dict(Counter(e.get("split", "?") for e in objects.values())),
        "grasps_per_hand": dict(sorted(per_hand.items())),
        "conversations_per_split": dict(Counter(c["split"] for c in conversations)),
        "conversations_per_level": dict(sorted(Counter(c["level"] or "none" for c in conversations).items())),
        "conversations_per_type": dict(sorted(Counter(c["type"] for c in conversations).items())),
    }


def _table(header: list[str], body: list[list[Any]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(v) for v in row) + " |" for row in body]
    return lines


def format_stats(stats: dict[str, Any]) -> str:
    """Markdown tables: Table 1 (hands, objects, grasps, conversations), grasps per hand and split,
    conversations per split, level and type."""
    lines = _table(["Hands", "Objects", "Categories", "Grasps", "Conversations"],
                   [[stats["hands"], stats["objects"], stats["categories"], stats["grasps"], stats["conversations"]]])
    lines += [""] + _table(["hand", *SPLITS, "total"],
                           [[hand, *(c[s] for s in SPLITS), sum(c.values())]
                            for hand, c in stats["grasps_per_hand"].items()]
                           + [["objects", *(stats["objects_per_split"].get(s, 0) for s in SPLITS), stats["objects"]]])
    lines += [""] + _table(["conversations", *SPLITS, "total"],
                           [["all", *(stats["conversations_per_split"].get(s, 0) for s in SPLITS), stats["conversations"]]])
    lines += [""] + _table(["level", "conversations"], [[k, v] for k, v in stats["conversations_per_level"].items()])
    lines += [""] + _table(["type", "conversations"], [[k, v] for k, v in stats["conversations_per_type"].items()])
    return "\n".join(lines)


def reverify(dataset_dir: str | Path, num: int, seed: int = 0, progress: bool = False) -> dict[str, Any]:
    """Re-run the stored verification protocol (and any further ones the grasp passed,
    ``metrics.also_verified``) on a seeded sample of stored grasps.

    Args:
        dataset_dir: the dataset folder.
        num: sample size (capped at the number of grasps); the sample is
            ``default_rng(seed).choice`` over all rows ordered by (hand, split, record id).
        seed: sample seed.

    Raises:
        ValueError: ``num`` is negative or not an integer.

    Returns:
        {"checked": n, "reproduced": k, "mismatches": [{record_id, hand, object_id, protocol, stored,
        now, reason}, ...]} (a grasp counts once, at its first protocol that does not reproduce).
    """
    from graspopt.scenecache import get_scene_cache

    if isinstance(num, bool) or not isinstance(num, (int, np.integer)) or num < 0:
        raise ValueError(f"the number of grasps to re-verify (--reverify) must be a non-negative integer, got {num!r}")
    rows = sorted(load_grasp_rows(dataset_dir), key=lambda r: (r["hand"], r["split"], r["record_id"]))
    num = min(int(num), len(rows))
    picks = sorted(np.random.default_rng(seed).choice(len(rows), size=num, replace=False).tolist()) if num else []
    mismatches = []
    for index in picks:
        record = row_to_record(rows[index])
        stored = record.metrics.get("verification", {})
        bench = get_scene_cache(record.hand, record.object)
        checks = [stored, *record.metrics.get("also_verified", {}).values()]  # also: SynthesisConfig.also_protocols
        for check in checks:
            result = bench.verifier(check.get("protocol", "lift")).verify(record.X_OH(), bench.spec.joint_vector(record.joints))
            if bool(result.passed) != bool(check.get("passed")):
                mismatches.append({"record_id": record.record_id, "hand": record.hand, "object_id": record.object.ref,
                                   "protocol": check.get("protocol", "lift"), "stored": bool(check.get("passed")),
                                   "now": bool(result.passed), "reason": result.reason})
                break
    return {"checked": num, "reproduced": num - len(mismatches), "mismatches": mismatches}


def format_reverify(result: dict[str, Any]) -> str:
    lines = [f"re-verified {result['checked']} stored grasps: {result['reproduced']} reproduce their stored result"]
    lines += [f"  mismatch: {json.dumps(m)}" for m in result["mismatches"]]
    return "\n".join(lines)


def remeasure_penetration(dataset_dir: str | Path, progress: bool = False) -> list[dict[str, Any]]:
    """Two-sided penetration (`graspopt.metrics.Penetration`) of every stored grasp, measured
    again from its stored record: [{record_id, hand, object_id, hand_in_object_cm,
    object_in_hand_cm, penetration_cm}, ...] in (hand, split, record id) order."""
    from tqdm import tqdm

    from graspopt import metrics
    from graspopt.hands import HandKinematics, load_hand_spec
    rows = sorted(load_grasp_rows(dataset_dir), key=lambda r: (r["hand"], r["split"], r["record_id"]))
    kinematics: dict[str, HandKinematics] = {}
    meshes: dict[str, Any] = {}
    out = []
    for row in tqdm(rows, desc="penetration", unit="grasp", disable=not progress):
        record = row_to_record(row)
        if record.hand not in kinematics:
            kinematics[record.hand] = HandKinematics(load_hand_spec(record.hand))
        if record.object.ref not in meshes:
            meshes[record.object.ref] = record.object.load().mesh
        hand = kinematics[record.hand]
        penetration = metrics.grasp_penetration(hand, record.X_OH(), hand.spec.joint_vector(record.joints),
                                                meshes[record.object.ref])
        out.append({"record_id": record.record_id, "hand": record.hand, "object_id": record.object.ref,
                    "hand_in_object_cm": penetration.hand_in_object_cm,
                    "object_in_hand_cm": penetration.object_in_hand_cm, "penetration_cm": penetration.cm})
    return out


def format_penetration(measured: list[dict[str, Any]], limit_cm: float) -> str:
    """Per hand: grasps, median / 99th percentile / max of each side (cm), and how many exceed the limit."""
    header = ["hand", "grasps", "hand-in-object median / p99 / max cm", "object-in-hand median / p99 / max cm",
              f"over {limit_cm:g} cm"]
    body = []
    for hand in sorted({m["hand"] for m in measured}) + ["all"]:
        group = [m for m in measured if hand == "all" or m["hand"] == hand]
        cells = []
        for side in ("hand_in_object_cm", "object_in_hand_cm"):
            values = np.array([m[side] for m in group])
            cells.append(f"{np.median(values):.3f} / {np.percentile(values, 99):.3f} / {values.max():.3f}")
        body.append([hand, len(group), *cells, sum(m["penetration_cm"] > limit_cm for m in group)])
    return "\n".join(_table(header, body))
