"""Build the dataset folder from verified grasp records: split, annotate, converse, write.

Deterministic: the same grasps file, seed and code give the same rows (and, with the same
pyarrow, the same bytes). Every file is written atomically; stale shards of an earlier build
(another shard count) are removed after the new ones are in place.
"""

from __future__ import annotations

import hashlib
import json
import logging
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from graspopt.dataset.splits import SPLITS, split_objects
from graspopt.dataset.tables import (
    CONVERSATION_SCHEMA, CONVERSATION_SHARD_ROWS, GRASP_SCHEMA, GRASP_SHARD_ROWS, DatasetError,
    conversation_row, grasp_row, write_shards)
from graspopt.fileio import atomic_write
from graspopt.record import GraspRecord, RecordError, read_records, record_to_dict, validate_record

LOG = logging.getLogger("graspopt.dataset")
DATASET_FORMAT = "graspopt.dataset/1"
PER_GRASP_CONVERSATIONS = 8
# `graspopt.conversation` knows "train" and "test" (held-out objects); val objects are held out too.
CONVERSATION_SPLIT = {"train": "train", "val": "test", "test": "test"}
# Test gets every grasp twice: with the training phrasings and with the held-out ones.
PHRASINGS = {"train": ("seen",), "val": ("seen",), "test": ("seen", "heldout")}


@dataclass
class BuildReport:
    """What a build read, skipped and wrote.

    Attributes:
        read: records parsed from the grasps file.
        skipped: reason -> count (``bad line``, ``not verified``, ``invalid for hand``, ...).
        grasps: hand -> split -> rows written.
        conversations: split -> rows written.
        files: every file written, relative to the dataset folder.
    """

    read: int = 0
    skipped: dict[str, int] = field(default_factory=dict)
    grasps: dict[str, dict[str, int]] = field(default_factory=dict)
    conversations: dict[str, int] = field(default_factory=dict)
    files: list[str] = field(default_factory=list)


def _passed(record: GraspRecord) -> bool:
    verification = record.metrics.get("verification")
    return isinstance(verification, dict) and verification.get("passed") is True


def read_verified(grasps_path: Path, report: BuildReport) -> list[GraspRecord]:
    """The passing, valid records of a JSONL file; everything else is counted in ``report.skipped``."""
    from graspopt import hands

    try:
        parsed, errors = read_records(grasps_path)
    except RecordError as error:
        raise DatasetError(str(error)) from None
    skipped = Counter()
    skipped["bad line"] += len(errors)
    for line, message in errors:
        LOG.warning("%s:%d: skipped: %s", grasps_path, line, message)
    report.read = len(parsed)
    specs: dict[str, Any] = {}
    kept, seen_ids = [], set()
    for index, (line, record) in enumerate(parsed):
        if not _passed(record):
            skipped["not verified"] += 1
            continue
        if record.object.id is None:
            skipped["object is a mesh path, not a library id"] += 1
            continue
        try:
            if record.hand not in specs:
                specs[record.hand] = hands.load_hand_spec(record.hand)
            validate_record(record, specs[record.hand])
        except (RecordError, ValueError) as error:
            LOG.warning("%s:%d: skipped: %s", grasps_path, line, error)
            skipped["invalid for its hand"] += 1
            continue
        if not record.record_id:
            digest = hashlib.sha256(json.dumps(record_to_dict(record), sort_keys=True).encode()).hexdigest()[:12]
            record = record.with_updates(record_id=f"{record.hand}-{record.object.id}-{digest}")
        if record.record_id in seen_ids:
            raise DatasetError(f"{grasps_path}:{line}: duplicate record id '{record.record_id}'")
        seen_ids.add(record.record_id)
        kept.append(record)
    report.skipped = {k: v for k, v in sorted(skipped.items()) if v}
    return kept


def object_entries(object_ids: list[str]) -> dict[str, dict[str, Any]]:
    """objects.jsonl entries (id, category, seed, part_names, extent_m, mass_kg) from the library."""
    from graspopt import objects

    entries = {}
    for object_id in sorted(object_ids):
        try:
            obj = objects.load_object(object_id)
        except (ValueError, FileNotFoundError) as error:
            raise DatasetError(f"cannot load object '{object_id}': {error}") from None
        entries[object_id] = {
            "id": obj.object_id, "category": obj.category, "seed": obj.seed, "part_names": list(obj.part_names),
            "extent_m": [float(x) for x in obj.extent_m], "mass_kg": float(obj.mass_kg),
        }
    return entries


def _annotations(records: list[GraspRecord], objects_info: dict) -> dict[str, tuple[str, str | None]]:
    """record id -> (detailed, general) annotation text (`graspopt.annotate`, from contact_details)."""
    from graspopt import hands
    from graspopt.annotate import annotate, describe_detailed, describe_general

    fingers = {hand: tuple(hands.load_hand_spec(hand).fingers) for hand in {r.hand for r in records}}
    result = {}
    for record in records:
        annotation = annotate(record_to_dict(record), objects_info[record.object.id]["category"],
                              hand_fingers=fingers[record.hand])
        result[record.record_id] = (describe_detailed(annotation), describe_general(annotation))
    return result


def _write_tables(out: Path, records: list[GraspRecord], split_of: dict[str, str], objects_info: dict,
                  seed: int, report: BuildReport, rows_per_shard: int) -> list[Path]:
    from graspopt import hands
    from graspopt.conversation import make_conversations

    annotations = _annotations(records, objects_info)
    written: list[Path] = []
    for hand in sorted({r.hand for r in records}):
        joint_names = hands.load_hand_spec(hand).joint_names
        report.grasps[hand] = {}
        for split in SPLITS:
            chosen = sorted((r for r in records if r.hand == hand and split_of[r.object.id] == split),
                            key=lambda r: (r.object.id, r.record_id))
            rows = [grasp_row(r, joint_names, objects_info[r.object.id]["category"], split,
                              *annotations[r.record_id]) for r in chosen]
            written += write_shards(out / "grasps" / hand, split, rows, GRASP_SCHEMA, rows_per_shard)
            report.grasps[hand][split] = len(rows)
    fingers = {hand: tuple(hands.load_hand_spec(hand).fingers) for hand in {r.hand for r in records}}
    for split in SPLITS:
        chosen = [record_to_dict(r) for r in sorted((r for r in records if split_of[r.object.id] == split),
                                                     key=lambda r: r.record_id)]
        split_objects_info = {k: v for k, v in objects_info.items() if v["split"] == split}
        conversations = []
        for phrasing in PHRASINGS[split]:
            made = make_conversations(chosen, split_objects_info, seed=seed, split=CONVERSATION_SPLIT[split],
                                      per_grasp=PER_GRASP_CONVERSATIONS, phrasing=phrasing, hand_fingers=fingers)
            if phrasing == "heldout":  # the same records again, with other templates: keep ids unique
                made = [{**c, "id": f"{c['id']}-heldout"} for c in made]
            conversations += made
        rows = sorted((conversation_row(c) for c in conversations), key=lambda row: row["id"])
        if len({row["id"] for row in rows}) != len(rows):
            raise DatasetError(f"make_conversations returned duplicate ids in split '{split}'")
        written += write_shards(out / "conversations", split, rows, CONVERSATION_SCHEMA,
                                rows_per_shard * CONVERSATION_SHARD_ROWS // GRASP_SHARD_ROWS)
        report.conversations[split] = len(rows)
    return written


def _remove_stale(out: Path, written: list[Path]) -> None:
    keep = {p.resolve() for p in written}
    for folder in (out / "grasps", out / "conversations"):
        for path in folder.rglob("*.parquet"):
            if path.resolve() not in keep:
                LOG.info("removing stale shard %s", path)
                path.unlink()
        for sub in sorted(folder.glob("*/"), reverse=True):
            if sub.is_dir() and not any(sub.iterdir()):
                sub.rmdir()


def build_dataset(grasps_path: str | Path, out: str | Path, seed: int = 0, name: str | None = None,
                  build_commands: list[str] | None = None, rows_per_shard: int = GRASP_SHARD_ROWS,
                  all_objects: list[str] | None = None) -> BuildReport:
    """Build a dataset folder from a JSONL of verified grasp records.

    Args:
        grasps_path: `graspopt.synthesize`'s ``grasps.jsonl`` (or any records with
            ``metrics.verification``); non-passing and invalid records are skipped and counted.
        out: the dataset folder (created; files of an earlier build are replaced).
        seed: seed of the object split and of the conversations.
        name: pretty name for the card (default: the folder's name).
        build_commands: the commands to quote in the card's "how it was built".
        rows_per_shard: grasp rows per Parquet shard.
        all_objects: every object the build was asked for (a config's object list). The split is
            drawn over these, so an object keeps its split however far a (resumed) build has got;
            objects without verified grasps are then left out of the files. Default: the records'.

    Returns:
        The `BuildReport`.
    """
    from graspopt.dataset.card import write_card

    grasps_path, out = Path(grasps_path), Path(out)
    if not grasps_path.is_file():
        raise DatasetError(f"grasp file not found: {grasps_path}")
    report = BuildReport()
    records = read_verified(grasps_path, report)
    if not records:
        raise DatasetError(f"{grasps_path}: no verified grasps to build from (skipped: {report.skipped})")
    present = sorted({r.object.id for r in records})
    universe = sorted(set(all_objects or ()) | set(present))
    categories = {k: v["category"] for k, v in object_entries(universe).items()}
    split_of = {object_id: split for split, ids in split_objects(categories.items(), seed).items() for object_id in ids}
    splits = {split: [i for i in present if split_of[i] == split] for split in SPLITS}
    objects_info = object_entries(present)
    for object_id, entry in objects_info.items():
        entry["split"] = split_of[object_id]
    written = _write_tables(out, records, split_of, objects_info, seed, report, rows_per_shard)
    for split, ids in splits.items():
        written.append(atomic_write(out / "splits" / f"{split}.txt", "".join(f"{i}\n" for i in ids)))
    written.append(atomic_write(out / "objects.jsonl",
                                "".join(json.dumps(objects_info[k]) + "\n" for k in sorted(objects_info))))
    info = {"format": DATASET_FORMAT, "seed": seed, "source": grasps_path.name,
            "source_sha256": hashlib.sha256(grasps_path.read_bytes()).hexdigest(), "read": report.read,
            "skipped": report.skipped, "grasps": report.grasps, "conversations": report.conversations}
    written.append(atomic_write(out / "build_info.json", json.dumps(info, indent=2) + "\n"))
    _remove_stale(out, written)
    pretty = name or out.name.replace("multigraspset", "Multi-GraspSet").replace("_", "-")
    written.append(write_card(out, pretty, build_commands or [
        f"python -m graspopt.dataset build --grasps {grasps_path} --out {out} --seed {seed}"]))
    report.files = sorted(str(p.relative_to(out)) for p in written)
    return report
