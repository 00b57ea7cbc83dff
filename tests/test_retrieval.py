"""The retrieval baseline: descriptor index, alignment, grasps moved to the query, clear errors."""

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from graspopt.dataset import load_records, read_objects
from graspopt.objects import load_object
from graspopt.record import ANY_PART, ObjectRef
from llm_frontend.pointcloud import ObjectCloud, cloud_from_object
from llm_frontend.retrieval import (AlignConfig, DescriptorConfig, RetrievalError, RetrievalIndex, align, build_index,
                                    cached_index, describe, descriptor_distance, index_cache_key, index_object,
                                    instructed_proposals, match, retrieve)

DATASET = Path(__file__).parents[1] / "data" / "multigraspset_mini"
OBJECTS = ("hammer-s1-0e67c441", "mug-s2-5543091c", "bottle-s0-3c9aa94e")


@pytest.fixture(scope="module")
def records():
    """Training records of the three test objects, by object id."""
    by_object = {object_id: [] for object_id in OBJECTS}
    for record in load_records(DATASET, split="train"):
        if record.object.ref in by_object:
            by_object[record.object.ref].append(record)
    return by_object


@pytest.fixture(scope="module")
def clouds():
    return {object_id: cloud_from_object(load_object(object_id), 1024, 0) for object_id in OBJECTS}


@pytest.fixture(scope="module")
def index(records, clouds):
    return RetrievalIndex(tuple(index_object(o, clouds[o], records[o]) for o in OBJECTS), 1024)


def _rotated_copy(cloud: ObjectCloud, rotation: np.ndarray, shift: np.ndarray, scale: float = 1.0) -> ObjectCloud:
    points = scale * cloud.points_O @ rotation.T + shift
    return ObjectCloud(points, float(np.linalg.norm(points, axis=1).max()), np.zeros(3))


def _moved_records(records, rotation: np.ndarray, shift: np.ndarray, scale: float = 1.0):
    """The records on the copy ``p' = scale * R p + shift``: wrist rotated, contacts mapped, the
    wrist at its unscaled offset from the mapped contact centroid."""
    from pydrake.math import RigidTransform, RotationMatrix

    from graspopt.record import pose_fields

    out = []
    for record in records:
        X = record.X_OH()
        anchor = np.mean([d["point_O"] for d in record.contact_details], axis=0)
        position = scale * rotation @ anchor + shift + rotation @ (X.translation() - anchor)
        p, q = pose_fields(RigidTransform(RotationMatrix(rotation).multiply(X.rotation()), position))
        details = [{**d, "point_O": list(scale * rotation @ np.asarray(d["point_O"]) + shift)}
                   for d in record.contact_details]
        out.append(record.with_updates(position_m=p, quaternion_wxyz=q, contact_details=details))
    return out


def test_alignment_recovers_a_random_rotation_of_the_same_cloud(clouds):
    points = clouds["hammer-s1-0e67c441"].points_O
    rotation = Rotation.random(random_state=7).as_matrix()
    target = points @ rotation.T + np.array([0.02, -0.01, 0.03])
    alignment = align(points, target)
    assert alignment.residual_m < 1e-3
    assert np.abs(alignment.apply(points) - target).max() < 1e-3  # point for point, not just the same shape
    assert alignment.scale == pytest.approx(1.0)


def test_alignment_fits_the_size_ratio_of_a_scaled_copy(clouds):
    points = clouds["mug-s2-5543091c"].points_O
    rotation = Rotation.random(random_state=3).as_matrix()
    alignment = align(points, 1.3 * points @ rotation.T)
    assert alignment.scale == pytest.approx(1.3)
    assert alignment.residual_m < 1e-3
    assert align(points, 1.3 * points @ rotation.T, AlignConfig(fit_scale=False)).scale == 1.0


def test_descriptor_ignores_rotation_and_tells_objects_apart(clouds):
    hammer, mug = clouds["hammer-s1-0e67c441"].points_O, clouds["mug-s2-5543091c"].points_O
    rotated = hammer @ Rotation.random(random_state=1).as_matrix().T
    assert descriptor_distance(describe(hammer), describe(rotated)) < 1e-9
    assert descriptor_distance(describe(hammer), describe(mug)) > 0.1


def test_retrieval_from_an_index_holding_the_query_returns_that_object(index):
    for object_id in OBJECTS:
        query = cloud_from_object(load_object(object_id), 1024, seed=5)  # another sampling of its surface
        (record,) = retrieve(index, query, "allegro", object_ref=ObjectRef(id=object_id))
        assert record.provenance["retrieved_object"] == object_id
        assert record.provenance["alignment_residual_m"] < 0.004
        assert record.object == ObjectRef(id=object_id) and record.source == "retrieval"


@pytest.mark.parametrize("scale", [1.0, 1.25])
def test_a_grasp_retrieved_from_a_moved_copy_maps_back_to_its_original_pose(records, clouds, scale):
    object_id = "hammer-s1-0e67c441"
    rotation, shift = Rotation.random(random_state=11).as_matrix(), np.array([0.03, 0.01, -0.02])
    originals = [r for r in records[object_id] if r.hand == "jaco"][:1]
    copy = index_object("copy", _rotated_copy(clouds[object_id], rotation, shift, scale),
                        _moved_records(originals, rotation, shift, scale))
    query = ObjectCloud(clouds[object_id].points_O, clouds[object_id].radius_m, np.zeros(3))
    (back,) = retrieve(RetrievalIndex((copy,), 1024), query, "jaco")
    assert back.provenance["retrieved_grasp"] == originals[0].record_id
    assert back.provenance["alignment_scale"] == pytest.approx(1 / scale)
    assert np.linalg.norm(back.position_m - originals[0].position_m) < 1e-3
    assert abs(float(np.dot(back.quaternion_wxyz, originals[0].quaternion_wxyz))) > np.cos(0.5e-3)
    assert back.joints == originals[0].joints


def test_a_mid_level_request_gets_a_grasp_on_that_part_and_says_so(index, records):
    hammer = "hammer-s1-0e67c441"
    on_handle = {r.record_id for r in records[hammer] if r.hand == "panda" and set(r.contacts.values()) == {"handle"}}
    assert on_handle, "fixture: the hammer has panda grasps with both pads on the handle"
    query = cloud_from_object(load_object(hammer), 1024, seed=2)
    retrieved = retrieve(index, query, "panda", part="handle", num=len(on_handle) + 1)
    assert {r.provenance["retrieved_grasp"] for r in retrieved[:-1]} == on_handle
    assert [r.provenance["match"] for r in retrieved] == ["full"] * len(on_handle) + ["partial"]
    assert retrieved[0].instruction_target.part == "handle" and not retrieved[0].contacts
    (fallback,) = retrieve(index, query, "panda", part="no_such_part")
    assert fallback.provenance["match"] == "any" and fallback.provenance["retrieved_object"] == hammer


def test_proposals_for_a_parsed_instruction_carry_its_part_contacts_and_exclusions(index):
    from llm_frontend.instruction import ParsedInstruction

    mug = "mug-s2-5543091c"
    query = cloud_from_object(load_object(mug), 1024, seed=5)
    parsed = ParsedInstruction(hand="shadow", part="body", contacts={"thumb": "body", "index": "body"},
                               parts_mentioned=("body",), level="high", excluded_parts=("handle",))
    proposals = instructed_proposals(index, query, "shadow", parsed, ObjectRef(id=mug), num=2, seed=1)
    assert len(proposals) == 2 and all(r.source == "retrieval" and r.object.ref == mug for r in proposals)
    for record in proposals:
        assert record.contacts == {"thumb": "body", "index": "body"}
        target = record.instruction_target
        assert (target.part, dict(target.contacts), tuple(target.excluded_parts)) == (
            "body", {"thumb": "body", "index": "body"}, ("handle",))
    plain = retrieve(index, query, "shadow", part="body", contacts={"thumb": "body", "index": "body"}, num=2, seed=1)
    assert [r.provenance["retrieved_grasp"] for r in plain] == [r.provenance["retrieved_grasp"] for r in proposals]


def test_a_high_level_request_keeps_its_contacts_and_reports_partial_matches():
    fingers = {"thumb": "handle", "index": "body", "palm": "body"}
    assert match(fingers, None, {"thumb": "handle", "index": "body"}) == ("full", 1.0)
    assert match(fingers, None, {"thumb": "handle", "index": "handle"}) == ("partial", 0.5)
    assert match(fingers, "body", None) == ("partial", pytest.approx(2 / 3))
    assert match({"thumb": "body", "index": "body"}, "body", None) == ("full", 1.0)
    assert match(fingers, "rim", None) == ("any", 0.0)
    assert match(fingers, None, {"thumb": ANY_PART, "index": ANY_PART}) == ("full", 1.0)
    assert match(fingers, None, {"thumb": ANY_PART, "middle": ANY_PART}) == ("partial", 0.5)
    # A grasp touching a part the request keeps off ranks with any grasp; without it, it is a full match.
    assert match(fingers, None, None, excluded=("rim",)) == ("full", 1.0)
    assert match(fingers, None, {"thumb": "handle", "index": "body"}, excluded=("body",)) == ("any", 0.0)
    assert match(fingers, "body", None, excluded=("handle",)) == ("any", 0.0)


def test_a_request_keeping_off_a_part_retrieves_grasps_that_do_not_touch_it(index):
    mug = "mug-s2-5543091c"
    query = cloud_from_object(load_object(mug), 1024, seed=5)
    plain = retrieve(index, query, "shadow", num=4, seed=1)
    touched = {part for record in plain for part in record.provenance["retrieved_contacts"].values()}
    kept_off = retrieve(index, query, "shadow", num=4, seed=1, excluded_parts=sorted(touched)[:1])
    assert all(sorted(touched)[0] not in r.provenance["retrieved_contacts"].values() for r in kept_off)
    assert [r.provenance["match"] for r in kept_off] == ["full"] * 4


def test_retrieval_is_deterministic_for_a_seed(index, clouds):
    first = retrieve(index, clouds["bottle-s0-3c9aa94e"], "shadow", num=4, seed=3)
    again = retrieve(index, clouds["bottle-s0-3c9aa94e"], "shadow", num=4, seed=3)
    assert [r.provenance["retrieved_grasp"] for r in first] == [r.provenance["retrieved_grasp"] for r in again]
    assert all(np.array_equal(a.position_m, b.position_m) for a, b in zip(first, again))
    assert len({r.provenance["retrieved_grasp"] for r in first}) == 4


def test_bad_requests_raise_a_clear_error(index, records, clouds):
    cloud = clouds["mug-s2-5543091c"]
    with pytest.raises(RetrievalError, match="empty"):
        retrieve(index, np.zeros((0, 3)), "allegro")
    with pytest.raises(RetrievalError, match="unknown hand 'robotiq'"):
        retrieve(index, cloud, "robotiq")
    only_allegro = RetrievalIndex((index_object("mug", cloud, [r for r in records["mug-s2-5543091c"]
                                                              if r.hand == "allegro"]),), 1024)
    with pytest.raises(RetrievalError, match="no grasps for hand 'panda'"):
        retrieve(only_allegro, cloud, "panda")
    with pytest.raises(RetrievalError, match="no finger pinky"):
        retrieve(index, cloud, "allegro", contacts={"pinky": "handle"})
    with pytest.raises(RetrievalError, match="num"):
        retrieve(index, cloud, "allegro", num=0)


def test_build_index_covers_every_object_of_the_split_with_its_annotations():
    index = build_index(DATASET, split="val", num_points=256)
    val = {o for o, entry in read_objects(DATASET).items() if entry["split"] == "val"}
    assert {o.object_id for o in index.objects} <= val and len(index.objects) >= len(val) - 1
    grasps = [g for o in index.objects for hand_grasps in o.grasps.values() for g in hand_grasps]
    assert len(grasps) == len(load_records(DATASET, split="val"))
    assert all(g.fingers == g.record.contacts for g in grasps)
    assert all(o.cloud.points_O.shape == (256, 3) for o in index.objects)


def test_the_disk_cached_index_equals_a_fresh_build_and_a_broken_cache_file_is_rebuilt(tmp_path):
    fresh = build_index(DATASET, split="val", num_points=256)
    first = cached_index(DATASET, split="val", num_points=256, cache_dir=tmp_path)
    files = list(tmp_path.glob("index-*.pkl"))
    assert len(files) == 1 and not list(tmp_path.glob("*.tmp"))
    again = cached_index(DATASET, split="val", num_points=256, cache_dir=tmp_path)
    for index in (first, again):
        assert [o.object_id for o in index.objects] == [o.object_id for o in fresh.objects]
        assert all(np.array_equal(a.cloud.points_O, b.cloud.points_O) and np.array_equal(a.descriptor.d2, b.descriptor.d2)
                   for a, b in zip(index.objects, fresh.objects))
        assert [g.record.record_id for o in index.objects for gs in o.grasps.values() for g in gs] == \
               [g.record.record_id for o in fresh.objects for gs in o.grasps.values() for g in gs]
    files[0].write_bytes(b"not a pickle")
    rebuilt = cached_index(DATASET, split="val", num_points=256, cache_dir=tmp_path)
    assert [o.object_id for o in rebuilt.objects] == [o.object_id for o in fresh.objects]
    assert files[0].read_bytes() != b"not a pickle"


def test_the_cache_key_changes_with_the_dataset_files_and_the_arguments(tmp_path):
    (tmp_path / "splits").mkdir()
    (tmp_path / "splits" / "train.txt").write_text("a\n")
    (tmp_path / "build").mkdir()
    key = index_cache_key(tmp_path, "train", 1024, 0, DescriptorConfig())
    (tmp_path / "build" / "shard.json").write_text("{}")  # the synthesis build is not what the index reads
    assert index_cache_key(tmp_path, "train", 1024, 0, DescriptorConfig()) == key
    assert index_cache_key(tmp_path, "val", 1024, 0, DescriptorConfig()) != key
    assert index_cache_key(tmp_path, "train", 512, 0, DescriptorConfig()) != key
    assert index_cache_key(tmp_path, "train", 1024, 1, DescriptorConfig()) != key
    (tmp_path / "splits" / "train.txt").write_text("b\n")
    assert index_cache_key(tmp_path, "train", 1024, 0, DescriptorConfig()) != key
