"""Retrieval baseline: the stored grasp of the most similar training object, aligned to the query.

`build_index` describes every object of a dataset split by a rotation-invariant shape descriptor
computed from its point cloud only (a D2 histogram of pairwise distances, normalised by the
cloud's RMS radius, plus its sorted PCA extents in metres); no category, id or generator
parameter enters it. `retrieve` ranks the training objects by descriptor distance, picks among
the nearest ones' grasps for the requested hand the one whose dataset annotation (finger -> part,
``GraspRecord.contacts``) best matches the request, aligns the training cloud to the query cloud
(centroid + PCA frame, its 4 proper sign flips, each refined by ICP, best by Chamfer distance)
and moves the grasp's wrist with that alignment. The records it returns are proposals in the
query's frame, ready for `graspopt.refine.refine_record`, like the language model's.

Frames: ``T`` is a training object's frame O, ``Q`` the query cloud's frame O (metres). The
alignment maps ``p_Q = s * R_QT @ (p_T - c_T) + t_Q`` (``s`` an isotropic size ratio, 1 when
scaling is off). Records come back in the query cloud's source frame S (``cloud.origin_S`` added,
as `llm_frontend.generate.propose` does).
"""

from __future__ import annotations

import hashlib
import logging
import os
import pickle
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.distance import pdist

from graspopt.record import GraspRecord, InstructionTarget, ObjectRef, part_matches, placed_contacts
from llm_frontend.pointcloud import CloudError, ObjectCloud, check_points

LOG = logging.getLogger(__name__)
# Bump when an index built from the same files would come out different for another reason than
# this module's or the point-cloud module's source (both are in the cache key already).
INDEX_CACHE_FORMAT = 1
# The 4 proper (determinant +1) sign flips of a PCA frame's axes.
PCA_FLIPS = tuple(np.diag(d) for d in ((1, 1, 1), (1, -1, -1), (-1, 1, -1), (-1, -1, 1)))
MATCH_TIERS = ("full", "partial", "any")  # how well a retrieved grasp's annotation fits the request


class RetrievalError(ValueError):
    """A retrieval request or index that cannot be served; the message says what to change."""


@dataclass(frozen=True)
class DescriptorConfig:
    """Attributes:
    d2_bins: bins of the D2 histogram.
    d2_max: upper edge of the last bin, in RMS radii (pairwise distances beyond it fall in it).
    extent_weight: weight of the log-extent term against the histogram's L1 term.
    """

    d2_bins: int = 32
    d2_max: float = 4.0
    extent_weight: float = 1.0


@dataclass(frozen=True)
class AlignConfig:
    """Attributes:
    icp_iterations: point-to-point ICP steps after each of the 4 PCA starts (0: PCA only).
    fit_scale: fit an isotropic size ratio (RMS radius of the query over the training cloud's).
    """

    icp_iterations: int = 10
    fit_scale: bool = True


@dataclass(frozen=True)
class RetrieveConfig:
    """Attributes:
    neighbours: how many nearest training objects (by descriptor) offer grasps.
    align: how the training cloud is aligned to the query.
    """

    neighbours: int = 5
    align: AlignConfig = field(default_factory=AlignConfig)


@dataclass(frozen=True)
class Descriptor:
    """``d2`` (bins,) histogram summing to 1; ``extents_m`` (3,) PCA extents, largest first."""

    d2: np.ndarray
    extents_m: np.ndarray


@dataclass(frozen=True)
class IndexedGrasp:
    """A stored grasp and its annotation ``fingers`` (finger -> part, palm included when it touches)."""

    record: GraspRecord
    fingers: Mapping[str, str]


@dataclass(frozen=True)
class IndexedObject:
    """One training object: its cloud (frame T), descriptor and grasps by hand."""

    object_id: str
    cloud: ObjectCloud
    descriptor: Descriptor
    grasps: Mapping[str, tuple[IndexedGrasp, ...]]


@dataclass(frozen=True)
class RetrievalIndex:
    objects: tuple[IndexedObject, ...]
    num_points: int
    config: DescriptorConfig = DescriptorConfig()

    @property
    def hands(self) -> tuple[str, ...]:
        return tuple(sorted({hand for obj in self.objects for hand, grasps in obj.grasps.items() if grasps}))


@dataclass(frozen=True)
class Alignment:
    """``p_Q = scale * rotation @ (p_T - centre_T) + translation_Q``; ``residual_m`` the symmetric
    mean nearest-neighbour (Chamfer, unsquared) distance after alignment."""

    rotation: np.ndarray
    scale: float
    centre_T: np.ndarray
    translation_Q: np.ndarray
    residual_m: float

    def apply(self, points_T: np.ndarray) -> np.ndarray:
        return self.scale * (np.asarray(points_T) - self.centre_T) @ self.rotation.T + self.translation_Q


# ----------------------------------------------------------------------------- descriptor


def _pca_frame(centred: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(axes (3, 3) as columns, largest variance first, determinant +1; variances (3,))."""
    variances, axes = np.linalg.eigh(centred.T @ centred / len(centred))
    order = np.argsort(variances)[::-1]
    axes = axes[:, order]
    if np.linalg.det(axes) < 0:
        axes[:, 2] *= -1
    return axes, variances[order]


def describe(points: np.ndarray, config: DescriptorConfig = DescriptorConfig()) -> Descriptor:
    """The rotation-invariant descriptor of an (N, 3) cloud in metres (uses every pair of points)."""
    centred = points - points.mean(axis=0)
    rms = float(np.sqrt(np.mean(np.sum(centred**2, axis=1))))
    distances = np.minimum(pdist(centred) / rms, config.d2_max * (1 - 1e-9))
    histogram, _ = np.histogram(distances, bins=config.d2_bins, range=(0.0, config.d2_max))
    axes, _ = _pca_frame(centred)
    projected = centred @ axes
    extents = np.sort(projected.max(axis=0) - projected.min(axis=0))[::-1]
    return Descriptor(histogram / histogram.sum(), extents)


def descriptor_distance(a: Descriptor, b: Descriptor, config: DescriptorConfig = DescriptorConfig()) -> float:
    """L1 distance of the D2 histograms plus ``extent_weight`` x L2 distance of the log extents."""
    floor = 1e-4  # m: a flat object's smallest extent stays finite in log
    log_a, log_b = np.log(np.maximum(a.extents_m, floor)), np.log(np.maximum(b.extents_m, floor))
    return float(np.abs(a.d2 - b.d2).sum() + config.extent_weight * np.linalg.norm(log_a - log_b))


# ----------------------------------------------------------------------------- alignment


def chamfer_m(a: np.ndarray, b: np.ndarray, tree_b: cKDTree | None = None) -> float:
    """Symmetric mean nearest-neighbour distance (m) between two (N, 3) clouds."""
    tree_b = tree_b if tree_b is not None else cKDTree(b)
    return 0.5 * float(tree_b.query(a)[0].mean() + cKDTree(a).query(b)[0].mean())


def _kabsch(source: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R, t) minimising sum |R source_i + t - target_i|^2, R proper."""
    mean_s, mean_t = source.mean(axis=0), target.mean(axis=0)
    u, _, vt = np.linalg.svd((source - mean_s).T @ (target - mean_t))
    flip = np.diag([1.0, 1.0, np.sign(np.linalg.det(vt.T @ u.T)) or 1.0])
    rotation = vt.T @ flip @ u.T
    return rotation, mean_t - rotation @ mean_s


def align(points_T: np.ndarray, points_Q: np.ndarray, config: AlignConfig = AlignConfig()) -> Alignment:
    """The best of 4 PCA-frame alignments of ``points_T`` onto ``points_Q``, each refined by ICP.

    Args:
        points_T: (N, 3) the training cloud, metres, frame T.
        points_Q: (M, 3) the query cloud, metres, frame Q.
        config: ICP steps and whether to fit an isotropic size ratio.
    """
    centre_T, centre_Q = points_T.mean(axis=0), points_Q.mean(axis=0)
    centred_T, centred_Q = points_T - centre_T, points_Q - centre_Q
    scale = 1.0
    if config.fit_scale:
        scale = float(np.sqrt(np.mean(np.sum(centred_Q**2, axis=1)) / np.mean(np.sum(centred_T**2, axis=1))))
    scaled_T = scale * centred_T
    axes_T, _ = _pca_frame(centred_T)
    axes_Q, _ = _pca_frame(centred_Q)
    tree_Q = cKDTree(points_Q)
    best: Alignment | None = None
    for flip in PCA_FLIPS:
        rotation, translation = axes_Q @ flip @ axes_T.T, centre_Q
        for _ in range(config.icp_iterations):
            moved = scaled_T @ rotation.T + translation
            _, nearest = tree_Q.query(moved)
            rotation, translation = _kabsch(scaled_T, points_Q[nearest])
        residual = chamfer_m(scaled_T @ rotation.T + translation, points_Q, tree_Q)
        if best is None or residual < best.residual_m:
            best = Alignment(rotation, scale, centre_T, translation, residual)
    return best


def move_grasp(record: GraspRecord, alignment: Alignment) -> tuple[np.ndarray, np.ndarray]:
    """The wrist pose ``X_QH`` (position_m, quaternion_wxyz) of a training grasp moved by ``alignment``.

    The orientation is rotated. The position keeps the hand rigid around its contacts: the contact
    centroid (from ``contact_details``; the cloud centre if there are none) goes where the scaled
    alignment maps it (onto the query's surface), and the wrist keeps its metric offset from it,
    rotated (a hand does not scale with the object, so scaling the whole wrist position would
    move it into or away from a larger or smaller object by (s - 1) x its standoff).
    """
    from pydrake.math import RigidTransform, RotationMatrix

    from graspopt.record import pose_fields

    X_TH = record.X_OH()
    points = [d["point_O"] for d in record.contact_details if d.get("point_O") is not None]
    anchor_T = np.mean(points, axis=0) if points else alignment.centre_T
    position_Q = alignment.apply(anchor_T) + alignment.rotation @ (X_TH.translation() - anchor_T)
    R_QH = RotationMatrix(alignment.rotation).multiply(X_TH.rotation())
    return pose_fields(RigidTransform(R_QH, position_Q))


# ----------------------------------------------------------------------------- index


def index_object(object_id: str, cloud: ObjectCloud, records: Sequence[GraspRecord],
                 config: DescriptorConfig = DescriptorConfig()) -> IndexedObject:
    """One index entry: ``cloud`` (frame T) described, ``records`` grouped by hand with their
    annotations (the dataset's ``contacts``, else `graspopt.annotate.annotate` of the contact details)."""
    from graspopt.annotate import annotate

    grouped: dict[str, list[IndexedGrasp]] = {}
    for record in records:
        fingers = dict(record.contacts) or annotate(record, "", hand_fingers=()).detailed
        grouped.setdefault(record.hand, []).append(IndexedGrasp(record, fingers))
    return IndexedObject(object_id, cloud, describe(cloud.points_O, config),
                         {hand: tuple(grasps) for hand, grasps in sorted(grouped.items())})


def build_index(dataset_dir, split: str = "train", num_points: int = 1024, seed: int = 0,
                config: DescriptorConfig = DescriptorConfig()) -> RetrievalIndex:
    """The retrieval index of every object with grasps in ``split`` of a Multi-GraspSet folder.

    Clouds are ``num_points`` area-uniform surface samples (`pointcloud.cloud_from_object`, seed
    ``seed``), the same as the front end's evaluation uses for its queries.

    Raises:
        graspopt.dataset.DatasetError: not a dataset folder, or an unknown split.
        RetrievalError: the split has no grasps.
    """
    from graspopt.dataset import load_records
    from graspopt.objects import load_object
    from llm_frontend.pointcloud import cloud_from_object

    by_object: dict[str, list[GraspRecord]] = {}
    for record in load_records(dataset_dir, split=split):
        by_object.setdefault(record.object.ref, []).append(record)
    if not by_object:
        raise RetrievalError(f"{dataset_dir}: split '{split}' has no grasps to retrieve from")
    entries = tuple(index_object(object_id, cloud_from_object(load_object(object_id), num_points, seed), records,
                                 config) for object_id, records in sorted(by_object.items()))
    return RetrievalIndex(entries, num_points, config)


def index_cache_key(dataset_dir, split: str, num_points: int, seed: int, config: DescriptorConfig) -> str:
    """sha256 (hex) of what `build_index` reads and how: every file of the dataset folder except
    its ``build/`` (path and bytes), the arguments, and the source of this module and of
    `llm_frontend.pointcloud`, so a changed dataset or changed code never reads a stale index."""
    from llm_frontend import pointcloud

    root = Path(dataset_dir)
    digest = hashlib.sha256(repr((INDEX_CACHE_FORMAT, split, num_points, seed, config)).encode())
    for module in (__file__, pointcloud.__file__):
        digest.update(Path(module).read_bytes())
    for path in sorted(p for p in root.rglob("*") if p.is_file() and "build" not in p.relative_to(root).parts[:1]):
        digest.update(str(path.relative_to(root)).encode() + b"\0")
        digest.update(hashlib.sha256(path.read_bytes()).digest())
    return digest.hexdigest()


def cached_index(dataset_dir, split: str = "train", num_points: int = 1024, seed: int = 0,
                 config: DescriptorConfig = DescriptorConfig(), cache_dir=None) -> RetrievalIndex:
    """`build_index`, kept on disk: the first call for a dataset builds it (about 7 s for the
    mini's train split) and writes it to ``cache_dir`` (default `graspopt.objects.importer.cache_root()`
    / retrieval; written to a temporary file and renamed), later calls read it (well under a
    second). The file is named by `index_cache_key`; an unreadable file is rebuilt. It is a pickle:
    only this user's own cache folder is read.
    """
    from graspopt.objects.importer import cache_root

    folder = Path(cache_dir) if cache_dir is not None else cache_root() / "retrieval"
    path = folder / f"index-{index_cache_key(dataset_dir, split, num_points, seed, config)[:32]}.pkl"
    if path.is_file():
        try:
            index = pickle.loads(path.read_bytes())
            if isinstance(index, RetrievalIndex):
                return index
        except Exception as error:  # a truncated or foreign file: rebuild it
            LOG.warning("retrieval cache %s unreadable (%s); rebuilding it", path, error)
    index = build_index(dataset_dir, split, num_points, seed, config)
    temporary = None
    try:
        folder.mkdir(parents=True, exist_ok=True)
        handle, temporary = tempfile.mkstemp(dir=folder, prefix=path.name, suffix=".tmp")
        with os.fdopen(handle, "wb") as stream:
            pickle.dump(index, stream, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(temporary, path)
    except OSError as error:  # a read-only cache costs the rebuild next time, nothing else
        LOG.warning("could not write the retrieval cache %s: %s", path, error)
        if temporary is not None:
            Path(temporary).unlink(missing_ok=True)
    return index


# ----------------------------------------------------------------------------- retrieval


def match(fingers: Mapping[str, str], part: str | None, contacts: Mapping[str, str] | None,
          excluded: Sequence[str] = ()) -> tuple[str, float]:
    """(tier, share) of how a grasp annotated ``fingers`` answers a request.

    High level (``contacts``): "full" when every instructed finger touches its part, "partial"
    with the share that do. Mid level (``part``): "full" when every contact (palm included, as
    refinement's acceptance counts them) is on the part, "partial" with the share that are.
    "any" otherwise (and for a request without part, contacts or ``excluded`` parts). A grasp
    with a contact on an ``excluded`` part is "any" (refinement would have to move it off);
    without part or contacts, one with none on them is "full".
    """
    if set(fingers.values()) & set(excluded):
        return "any", 0.0
    if contacts:
        share = float(np.mean([part_matches(p, fingers.get(f)) for f, p in contacts.items()]))
    elif part:
        share = float(np.mean([p == part for p in fingers.values()])) if fingers else 0.0
    else:
        return ("full", 1.0) if excluded and fingers else ("any", 0.0)
    return ("full" if share == 1.0 else "partial" if share > 0 else "any"), share


def _check_request(index: RetrievalIndex, cloud, hand: str, contacts: Mapping[str, str] | None, num: int):
    """The query points (frame Q) and the hand's spec; every problem as a `RetrievalError`."""
    from graspopt import hands

    if not index.objects:
        raise RetrievalError("the retrieval index is empty")
    points = getattr(cloud, "points_O", cloud)
    try:
        points = check_points(points, "query point cloud")
    except CloudError as error:
        raise RetrievalError(str(error)) from None
    known = hands.list_hands()
    if hand not in known:
        raise RetrievalError(f"unknown hand '{hand}'; known hands: {', '.join(known)}")
    if hand not in index.hands:
        raise RetrievalError(f"the index has no grasps for hand '{hand}'; it has grasps for {', '.join(index.hands)}")
    spec = hands.load_hand_spec(hand)
    unknown = sorted(set(contacts or {}) - {*spec.fingers, "palm"})
    if unknown:
        raise RetrievalError(f"hand '{hand}' has no finger {', '.join(unknown)}; its fingers: {', '.join(spec.fingers)}")
    if num < 1:
        raise RetrievalError(f"num must be at least 1, got {num}")
    return points, spec


def retrieve(index: RetrievalIndex, cloud, hand: str, part: str | None = None,
             contacts: Mapping[str, str] | None = None, object_ref: ObjectRef | None = None, num: int = 1,
             seed: int = 0, config: RetrieveConfig = RetrieveConfig(),
             excluded_parts: Sequence[str] = (), other_parts: Sequence[str] = (),
             idle_fingers: Sequence[str] = ()) -> list[GraspRecord]:
    """Up to ``num`` grasp proposals for ``hand`` on ``cloud``, retrieved and aligned (best first).

    Candidates are the grasps for ``hand`` of the ``config.neighbours`` training objects nearest
    by descriptor; they are ordered by how well their annotation matches the request (`match`:
    full, then partial by share, then any grasp of the hand; one touching an excluded part
    last), then by neighbour rank, then by a
    permutation drawn with ``seed``. The provenance states the match reached.

    Args:
        index: from `build_index`.
        cloud: the query `pointcloud.ObjectCloud` (or an (N, 3) array of points in metres, frame Q).
        hand: registry hand name.
        part: the instructed part (mid level); recorded in the records' ``instruction_target`` so
            that refinement keeps every contact on it.
        contacts: instructed finger -> part contacts (high level); they become the records' contacts.
        object_ref: the object the records name (default: an empty reference; set it to refine).
        num: how many proposals (fewer when the neighbours hold fewer grasps of the hand).
        seed: orders equally good candidates.
        config: neighbours and alignment settings.
        excluded_parts: parts the instruction says to keep off (recorded in ``instruction_target``).
        other_parts: the further parts a mid-level instruction asks for after ``part`` (recorded
            in ``instruction_target``: refinement may then hold with them too).
        idle_fingers: fingers the instruction keeps off the object (recorded in ``instruction_target``).

    Raises:
        RetrievalError: empty or invalid cloud, unknown hand or finger, no grasps of the hand in
            the index, num < 1.
    """
    points_Q, spec = _check_request(index, cloud, hand, contacts, num)
    query = describe(points_Q, index.config)
    candidates = sorted((descriptor_distance(query, obj.descriptor, index.config), rank, obj)
                        for rank, obj in enumerate(index.objects) if obj.grasps.get(hand))[:config.neighbours]
    rng = np.random.default_rng(seed)
    ranked = []
    for rank, (distance, _, obj) in enumerate(candidates):
        for grasp, tie in zip(obj.grasps[hand], rng.permutation(len(obj.grasps[hand]))):
            tier, share = match(grasp.fingers, part, contacts, excluded_parts)
            ranked.append(((MATCH_TIERS.index(tier), -share, rank, int(tie)), tier, distance, obj, grasp))
    ranked.sort(key=lambda item: item[0])
    target = InstructionTarget(part, contacts or {}, tuple(excluded_parts), tuple(other_parts),
                               tuple(idle_fingers)).on_hand(spec.fingers)
    origin_S = np.asarray(getattr(cloud, "origin_S", np.zeros(3)), float)
    alignments: dict[str, Alignment] = {}
    out = []
    for k, (_, tier, distance, obj, grasp) in enumerate(ranked[:num]):
        if obj.object_id not in alignments:
            alignments[obj.object_id] = align(obj.cloud.points_O, points_Q, config.align)
        alignment = alignments[obj.object_id]
        position, quaternion = move_grasp(grasp.record, alignment)
        out.append(GraspRecord(
            hand=hand, object=object_ref or ObjectRef(), position_m=position + origin_S,
            quaternion_wxyz=quaternion, joints=dict(grasp.record.joints),
            contacts=placed_contacts(target.contacts), source="retrieval", record_id=f"retrieval-{hand}-{seed}-{k:02d}",
            instruction_target=target,
            provenance={"retrieved_object": obj.object_id,
                        "retrieved_grasp": grasp.record.record_id, "retrieved_contacts": dict(grasp.fingers),
                        "match": tier, "descriptor_distance": distance,
                        "alignment_residual_m": alignment.residual_m, "alignment_scale": alignment.scale,
                        "seed": seed}))
    return out


def instructed_proposals(index: RetrievalIndex, cloud, hand: str, parsed, object_ref: ObjectRef | None = None,
                         num: int = 1, seed: int = 0, config: RetrieveConfig = RetrieveConfig()) -> list[GraspRecord]:
    """`retrieve` for a parsed instruction: up to ``num`` aligned training grasps for ``hand``,
    each carrying the instruction's targets as the language model's proposals carry them (the
    finger -> part contacts the hand has, the instructed part and the excluded parts), so that
    refinement keeps the same contacts.

    Args:
        parsed: the `llm_frontend.instruction.ParsedInstruction` of the request.
        (the rest as `retrieve`)

    Raises:
        RetrievalError: as `retrieve`.
    """
    return retrieve(index, cloud, hand, part=parsed.part, contacts=dict(parsed.contacts) or None,
                    object_ref=object_ref, num=num, seed=seed, config=config, excluded_parts=parsed.excluded_parts,
                    other_parts=parsed.parts_mentioned, idle_fingers=parsed.idle_fingers)
