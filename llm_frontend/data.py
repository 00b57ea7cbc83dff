"""Training examples for the front end: dataset conversations as token ids, labels and point clouds.

One `Example` per conversation row of a Multi-GraspSet folder (`graspopt.dataset`): its token ids
and labels (`tokenizer.encode_conversation`, grasps as bins of the codec, positions in the frame
of the object's full cloud) and the id of its object, whose point cloud
(`pointcloud.cloud_from_object`, seeded) is shared by all its conversations. A batch can show an
example on another cloud of its object (a partial view, `pointcloud.partial_view_cloud`) and turned
about z; its bins are then re-encoded in that cloud's frame (`augmented`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Mapping, Sequence

import numpy as np

from llm_frontend.constants import IGNORE_INDEX
from llm_frontend.pointcloud import ObjectCloud, cloud_from_object, partial_view_cloud
from llm_frontend.codec import CloudFrame, GraspCodec, rotate_about_z, to_bins, to_frame, yaw_matrix
from llm_frontend.tokenizer import SpecialIds, encode_conversation


@dataclass(frozen=True)
class Example:
    """One conversation ready for the model: ``input_ids``/``labels`` (T,), its object and kind.

    ``grasps`` holds (hand, grasp values with the anchor's position in metres in O) of the conversation's
    grasps in order of appearance, so that an augmented copy (`augmented`) can re-bin them.
    """

    conversation_id: str
    object_id: str
    hand: str
    type: str
    level: str
    input_ids: tuple[int, ...]
    labels: tuple[int, ...]
    grasps: tuple[tuple[str, tuple[float, ...]], ...] = ()


def augmented(example: Example, codec: GraspCodec, ids: SpecialIds, frame: CloudFrame,
              angle_rad: float = 0.0) -> tuple[list[int], list[int]]:
    """``(input_ids, labels)`` of the example shown on a cloud of frame ``frame`` (its object's full
    cloud or a partial view) turned by ``angle_rad`` about z: every grasp's bin tokens re-encoded
    from its values in that frame (`codec.to_frame`), turned (`codec.rotate_about_z`)."""
    new_bins = [ids.bins[int(b)] for hand, values in example.grasps
                for b in to_bins(rotate_about_z(to_frame(np.array(values), frame, codec.position_frame), angle_rad),
                                 codec.bounds[hand], codec.num_bins)]
    input_ids, labels = list(example.input_ids), list(example.labels)
    positions = [i for i, token in enumerate(input_ids) if ids.bin_of(token) is not None]
    if len(positions) != len(new_bins):
        raise ValueError(f"{example.conversation_id}: {len(positions)} bin tokens but {len(new_bins)} grasp values")
    for position, token in zip(positions, new_bins):
        input_ids[position] = token
        labels[position] = token if labels[position] != IGNORE_INDEX else IGNORE_INDEX
    return input_ids, labels


@dataclass(frozen=True)
class ExampleFilter:
    """Which conversations to train on. ``None`` keeps every value."""

    types: tuple[str, ...] | None = None
    levels: tuple[str, ...] | None = None
    hands: tuple[str, ...] | None = None
    include_heldout_phrasing: bool = False

    def keeps(self, row: Mapping) -> bool:
        return ((self.types is None or row["type"] in self.types)
                and (self.levels is None or row["level"] in self.levels)
                and (self.hands is None or row["hand"] in self.hands)
                and (self.include_heldout_phrasing or not row["heldout_phrasing"]))


def object_clouds(object_ids: Iterable[str], num_points: int, seed: int = 0, progress: bool = False) -> dict[str, ObjectCloud]:
    """Seeded point clouds of library objects, by id (each object regenerated from its id)."""
    from tqdm import tqdm

    from graspopt.objects import load_object

    ids = sorted(set(object_ids))
    return {object_id: cloud_from_object(load_object(object_id), num_points, seed)
            for object_id in tqdm(ids, desc="point clouds", unit="object", disable=not progress)}


def object_views(object_ids: Iterable[str], num_points: int, seed: int, count: int,
                 progress: bool = False) -> dict[str, list[ObjectCloud]]:
    """``count`` single-view partial clouds of each library object, by id (view k of an object is
    seeded by (seed, k); `pointcloud.partial_view_cloud`)."""
    from tqdm import tqdm

    from graspopt.objects import load_object

    ids = sorted(set(object_ids))
    out = {}
    for object_id in tqdm(ids, desc="partial views", unit="object", disable=not progress):
        obj = load_object(object_id)
        out[object_id] = [partial_view_cloud(obj, num_points, seed * 1000 + k) for k in range(count)]
    return out


def make_examples(rows: Sequence[Mapping], records_by_id: Mapping, specs: Mapping, codec: GraspCodec, tokenizer,
                  ids: SpecialIds, clouds: Mapping[str, ObjectCloud], keep: ExampleFilter = ExampleFilter(),
                  max_length: int | None = None) -> list[Example]:
    """Examples of the conversation rows ``keep`` accepts (rows as `load_conversations` gives them).

    Conversations longer than ``max_length`` tokens (before the point features are spliced in) are
    dropped rather than cut, so that no grasp loses its last bins.
    """
    examples = []
    for row in rows:
        if not keep.keeps(row):
            continue
        grasps = [records_by_id[g] for g in row["grasp_ids"]]
        cloud = clouds[row["object_id"]]
        bins = [codec.encode(record, specs[record.hand], cloud.frame) for record in grasps]
        input_ids, labels = encode_conversation(row["conversations"], bins, tokenizer, ids, cloud.radius_m)
        if max_length is not None and len(input_ids) > max_length:
            continue
        values = tuple((r.hand, tuple(codec.raw_values(r, specs[r.hand]).tolist())) for r in grasps)
        examples.append(Example(row["id"], row["object_id"], row["hand"], row["type"], row["level"],
                                tuple(input_ids), tuple(labels), values))
    return examples


def turn_points(points: np.ndarray, angle_rad: float) -> np.ndarray:
    """(N, 3) points turned by ``angle_rad`` about z (same dtype)."""
    return points @ yaw_matrix(angle_rad).T.astype(points.dtype)


def collate(examples: Sequence[Example], clouds: Mapping[str, ObjectCloud], pad_id: int,
            angles_rad: Sequence[float] | None = None, codec: GraspCodec | None = None, ids: SpecialIds | None = None,
            views: Sequence[ObjectCloud | None] | None = None):
    """A right-padded batch: dict of torch tensors input_ids, attention_mask, labels (B, T) and
    points (B, N, 3) (normalised to the unit sphere).

    With ``angles_rad`` (one per example, with ``codec`` and ``ids``) each example's object and
    grasps are turned about z by its angle (yaw augmentation). With ``views`` (one cloud or None
    per example) an example is shown on that cloud of its object instead of ``clouds``' one
    (partial-view augmentation; same number of points), its grasps re-encoded in its frame.
    """
    import torch

    length = max(len(e.input_ids) for e in examples)
    input_ids = torch.full((len(examples), length), pad_id, dtype=torch.long)
    labels = torch.full((len(examples), length), IGNORE_INDEX, dtype=torch.long)
    mask = torch.zeros((len(examples), length), dtype=torch.long)
    points = []
    for row, example in enumerate(examples):
        tokens, targets = example.input_ids, example.labels
        view = views[row] if views is not None else None
        shown = view if view is not None else clouds[example.object_id]
        cloud = shown.normalised
        if angles_rad is not None or view is not None:
            angle = float(angles_rad[row]) if angles_rad is not None else 0.0
            tokens, targets = augmented(example, codec, ids, shown.frame, angle)
            cloud = turn_points(cloud, angle)
        n = len(tokens)
        input_ids[row, :n] = torch.tensor(tokens)
        labels[row, :n] = torch.tensor(targets)
        mask[row, :n] = 1
        points.append(cloud)
    return {"input_ids": input_ids, "attention_mask": mask, "labels": labels,
            "points": torch.from_numpy(np.stack(points).astype(np.float32))}


def epoch_order(num_examples: int, seed: int, stage: int, epoch: int) -> np.ndarray:
    """The example order of one epoch: a permutation that depends only on (seed, stage, epoch)."""
    return np.random.default_rng([seed, stage, epoch]).permutation(num_examples)
