"""The Parquet tables of the dataset: grasp rows <-> records, conversation rows, sharded files.

Files are written whole and atomically (`graspopt.fileio.atomic_write`); shards are named
``<split>-<k:05d>-of-<n:05d>.parquet`` as the Hugging Face Hub expects.
"""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any, Iterable

import pyarrow as pa
import pyarrow.parquet as pq

from graspopt.fileio import atomic_write
from graspopt.record import GraspRecord, ObjectRef, _jsonable

GRASP_SHARD_ROWS = 2000
CONVERSATION_SHARD_ROWS = 20000


class DatasetError(ValueError):
    """A user-facing problem with a dataset folder or its inputs (missing file, unknown hand, ...)."""


def _json(value: Any) -> str:
    return json.dumps(_jsonable(value), sort_keys=True)


GRASP_SCHEMA = pa.schema([
    ("record_id", pa.string()),
    ("hand", pa.string()),
    ("object_id", pa.string()),
    ("category", pa.string()),
    ("split", pa.string()),
    ("position_m", pa.list_(pa.float64(), 3)),
    ("quaternion_wxyz", pa.list_(pa.float64(), 4)),
    ("joints", pa.list_(pa.float64())),
    ("joint_names", pa.list_(pa.string())),
    ("contacts_json", pa.string()),
    ("contact_details_json", pa.string()),
    ("detailed_annotation", pa.string()),
    ("general_annotation", pa.string()),
    ("source", pa.string()),
    ("metrics_json", pa.string()),
    ("provenance_json", pa.string()),
])

CONVERSATION_SCHEMA = pa.schema([
    ("id", pa.string()),
    ("type", pa.string()),
    ("level", pa.string()),
    ("levels", pa.list_(pa.string())),
    ("object_id", pa.string()),
    ("hand", pa.string()),
    ("grasp_ids", pa.list_(pa.string())),
    ("heldout_phrasing", pa.bool_()),
    ("conversations_json", pa.string()),
])


def grasp_row(record: GraspRecord, joint_names: tuple[str, ...], category: str, split: str,
              detailed: str, general: str | None) -> dict[str, Any]:
    """One Parquet row of a record. Assumes: the record was validated against its hand spec."""
    return {
        "record_id": record.record_id,
        "hand": record.hand,
        "object_id": record.object.ref,
        "category": category,
        "split": split,
        "position_m": [float(x) for x in record.position_m],
        "quaternion_wxyz": [float(x) for x in record.quaternion_wxyz],
        "joints": [float(record.joints[name]) for name in joint_names],
        "joint_names": list(joint_names),
        "contacts_json": _json(record.contacts),
        "contact_details_json": _json(record.contact_details),
        "detailed_annotation": detailed,
        "general_annotation": general,
        "source": record.source,
        "metrics_json": _json(record.metrics),
        "provenance_json": _json(record.provenance),
    }


def row_to_record(row: dict[str, Any]) -> GraspRecord:
    """The `GraspRecord` of a grasp row (inverse of `grasp_row`, up to the annotation columns)."""
    import numpy as np

    return GraspRecord(
        hand=row["hand"],
        object=ObjectRef(id=row["object_id"]),
        position_m=np.asarray(row["position_m"], float),
        quaternion_wxyz=np.asarray(row["quaternion_wxyz"], float),
        joints=dict(zip(row["joint_names"], (float(v) for v in row["joints"]))),
        contacts=json.loads(row["contacts_json"]),
        contact_details=json.loads(row["contact_details_json"]),
        source=row.get("source") or "unknown",
        metrics=json.loads(row["metrics_json"]),
        provenance=json.loads(row["provenance_json"]),
        record_id=row["record_id"],
    )


def conversation_row(conversation: dict[str, Any]) -> dict[str, Any]:
    """One Parquet row of a LLaVA-style conversation dict (`graspopt.conversation`); ``level`` and
    ``hand`` are null for conversations without a grasp (captions)."""
    hand = conversation.get("hand")
    if isinstance(hand, (list, tuple)):
        hand = ",".join(str(h) for h in hand)
    level = conversation.get("level")
    return {
        "id": str(conversation["id"]),
        "type": str(conversation["type"]),
        "level": None if level is None else str(level),  # None: no grasp asked (caption)
        "levels": [str(v) for v in conversation.get("levels", [] if level is None else [level])],
        "object_id": str(conversation["object_id"]),
        "hand": None if hand is None else str(hand),
        "grasp_ids": [str(g) for g in conversation["grasp_ids"]],
        "heldout_phrasing": bool(conversation.get("heldout_phrasing", False)),
        "conversations_json": json.dumps(_jsonable(conversation["conversations"]), ensure_ascii=False),
    }


def _parquet_bytes(rows: list[dict[str, Any]], schema: pa.Schema) -> bytes:
    table = pa.Table.from_pylist(rows, schema=schema)
    buffer = io.BytesIO()
    pq.write_table(table, buffer, compression="zstd")
    return buffer.getvalue()


def write_shards(folder: Path, split: str, rows: list[dict[str, Any]], schema: pa.Schema,
                 rows_per_shard: int) -> list[Path]:
    """Write ``rows`` as ``folder/<split>-0000K-of-0000N.parquet``; no file for no rows (the
    `datasets` Parquet reader refuses zero-row files, so the card lists only non-empty splits)."""
    count = -(-len(rows) // rows_per_shard)
    paths = []
    for k in range(count):
        path = folder / f"{split}-{k:05d}-of-{count:05d}.parquet"
        atomic_write(path, _parquet_bytes(rows[k * rows_per_shard:(k + 1) * rows_per_shard], schema))
        paths.append(path)
    return paths


def _read_rows(files: Iterable[Path]) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    for path in sorted(files):
        rows.extend(pq.read_table(path).to_pylist())
    return rows


def dataset_hands(dataset_dir: str | Path) -> list[str]:
    """Hands that have a grasp config in the dataset folder, sorted."""
    dataset_dir = Path(dataset_dir)
    if not (dataset_dir / "grasps").is_dir():
        raise DatasetError(f"not a dataset folder (no grasps/): {dataset_dir}")
    return sorted(p.name for p in (dataset_dir / "grasps").iterdir() if p.is_dir())


def _check_split(split: str | None) -> None:
    from graspopt.dataset.splits import SPLITS

    if split is not None and split not in SPLITS:
        raise DatasetError(f"unknown split '{split}'; known: {', '.join(SPLITS)}")


def load_grasp_rows(dataset_dir: str | Path, hand: str | None = None, split: str | None = None) -> list[dict]:
    """The grasp rows (dicts of the Parquet columns), hands in sorted order, shards in file order."""
    _check_split(split)
    hands = dataset_hands(dataset_dir)
    if hand is not None and hand not in hands:
        raise DatasetError(f"hand '{hand}' is not in {dataset_dir}; its hands: {', '.join(hands)}")
    pattern = f"{split}-*.parquet" if split else "*.parquet"
    files = [f for h in ([hand] if hand else hands) for f in (Path(dataset_dir) / "grasps" / h).glob(pattern)]
    return _read_rows(files)


def load_records(dataset_dir: str | Path, hand: str | None = None, split: str | None = None) -> list[GraspRecord]:
    """The grasps of a dataset folder as records.

    Args:
        dataset_dir: the folder `build_dataset` wrote.
        hand: only this hand (None: all).
        split: only this split ("train", "val", "test"; None: all).
    """
    return [row_to_record(row) for row in load_grasp_rows(dataset_dir, hand, split)]


def load_conversations(dataset_dir: str | Path, split: str | None = None) -> list[dict[str, Any]]:
    """The conversation rows, with ``split`` (from the file name) and ``conversations`` (decoded
    from ``conversations_json``) added."""
    _check_split(split)
    folder = Path(dataset_dir) / "conversations"
    if not folder.is_dir():
        raise DatasetError(f"not a dataset folder (no conversations/): {dataset_dir}")
    from graspopt.dataset.splits import SPLITS

    rows = []
    for name in ([split] if split else SPLITS):
        for row in _read_rows(folder.glob(f"{name}-*.parquet")):
            row["split"] = name
            row["conversations"] = json.loads(row["conversations_json"])
            rows.append(row)
    return rows


def read_objects(dataset_dir: str | Path) -> dict[str, dict[str, Any]]:
    """``objects.jsonl`` as object id -> {id, category, seed, part_names, extent_m, mass_kg, split}."""
    path = Path(dataset_dir) / "objects.jsonl"
    if not path.is_file():
        raise DatasetError(f"not a dataset folder (no objects.jsonl): {dataset_dir}")
    entries = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    return {entry["id"]: entry for entry in entries}
