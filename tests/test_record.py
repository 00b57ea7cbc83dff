"""The grasp record: JSON round trip, flat vector round trip, and clear errors on bad input."""

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from graspopt import hands
from graspopt.record import (
    ANY_PART,
    GraspRecord,
    InstructionTarget,
    ObjectRef,
    RecordError,
    part_matches,
    placed_contacts,
    read_records,
    record_from_dict,
    record_to_dict,
    record_to_vector,
    validate_record,
    vector_to_record,
    write_records,
)


@pytest.fixture(scope="module")
def panda():
    return hands.load_hand_spec("panda")


def panda_record(**overrides) -> dict:
    data = {
        "hand": "panda",
        "object": "can-s0-d4bcc473",
        "X_OH": {"position_m": [0.1, 0.0, 0.0], "quaternion_wxyz": [0.7071068, 0.0, -0.7071068, 0.0]},
        "joints": {"panda_finger_joint1": 0.03, "panda_finger_joint2": 0.03},
        "contacts": {"left": "body", "right": "body"},
        "instruction": "pick up the can from the side",
        "source": "manual",
        "provenance": {"seed": 3},
    }
    data.update(overrides)
    return data


def test_json_round_trip_keeps_every_field():
    record = record_from_dict(panda_record())
    again = record_from_dict(json.loads(json.dumps(record_to_dict(record))))
    assert record_to_dict(again) == record_to_dict(record)
    assert again.object == ObjectRef(id="can-s0-d4bcc473")
    assert again.contacts == {"left": "body", "right": "body"}


def test_the_instruction_target_round_trips_through_json_and_is_validated(panda):
    target = InstructionTarget(part="body", contacts={"left": "body"}, excluded_parts=("rim", "base"))
    record = record_from_dict(panda_record()).with_updates(instruction_target=target)
    data = json.loads(json.dumps(record_to_dict(record)))
    assert data["instruction_target"] == {"part": "body", "contacts": {"left": "body"}, "excluded_parts": ["rim", "base"]}
    assert record_from_dict(data).instruction_target == target
    assert "instruction_target" not in record_to_dict(record_from_dict(panda_record()))  # optional
    validate_record(record, panda, ("body", "rim", "base"))
    with pytest.raises(RecordError, match=r"instruction_target.excluded_parts\[1\]: the object has no part 'base'"):
        validate_record(record, panda, ("body", "rim"))
    with pytest.raises(RecordError, match=r"instruction_target.contacts.thumb: hand 'panda' has no finger 'thumb'"):
        validate_record(record.with_updates(instruction_target=InstructionTarget(contacts={"thumb": "body"})), panda)
    with pytest.raises(RecordError, match="instruction_target.excluded_parts must be a list"):
        record_from_dict({**data, "instruction_target": {"excluded_parts": "rim"}})


def test_a_finger_on_any_part_is_a_valid_target_but_never_a_records_own_contact(panda):
    target = InstructionTarget(contacts={"left": ANY_PART, "right": "rim"})
    record = record_from_dict(panda_record()).with_updates(instruction_target=target)
    validate_record(record, panda, ("body", "rim"))
    assert record_from_dict(json.loads(json.dumps(record_to_dict(record)))).instruction_target == target
    assert placed_contacts(target.contacts) == {"right": "rim"}
    with pytest.raises(RecordError, match=r"contacts.left: the object has no part '\*'"):
        validate_record(record.with_updates(contacts={"left": ANY_PART}), panda, ("body", "rim"))
    assert part_matches(ANY_PART, "body") and part_matches("body", "body")
    assert not part_matches(ANY_PART, None) and not part_matches("rim", "body")


def test_idle_fingers_are_kept_read_back_checked_and_never_a_contact(panda):
    target = InstructionTarget(contacts={"left": "body"}, idle_fingers=("right", "left"))
    assert target.idle_fingers == ("right",)  # a finger asked to touch is not idle
    record = record_from_dict(panda_record()).with_updates(instruction_target=target)
    data = json.loads(json.dumps(record_to_dict(record)))
    assert data["instruction_target"]["idle_fingers"] == ["right"]
    assert record_from_dict(data).instruction_target == target
    assert "idle_fingers" not in InstructionTarget("body").to_json()  # none: written as before
    with pytest.raises(RecordError, match=r"instruction_target.idle_fingers\[0\]: hand 'panda' has no finger 'thumb'"):
        validate_record(record.with_updates(instruction_target=InstructionTarget(idle_fingers=("thumb",))), panda)
    with pytest.raises(RecordError, match="idle_fingers must be a list of finger names"):
        record_from_dict({**data, "instruction_target": {"idle_fingers": "right"}})


def test_a_target_on_a_hand_keeps_only_that_hands_fingers(panda):
    parsed_before_the_hand = InstructionTarget("body", {"thumb": ANY_PART, "left": "body"}, idle_fingers=("right", "index"))
    assert parsed_before_the_hand.on_hand(panda.fingers) == InstructionTarget("body", {"left": "body"},
                                                                              idle_fingers=("right",))


def test_the_further_parts_of_a_mid_level_instruction_are_kept_and_read_back(panda):
    several = InstructionTarget(part="body", other_parts=("body", "rim", "rim"))  # repeats and the part dropped
    assert several.other_parts == ("rim",) and several.parts == ("body", "rim")
    assert InstructionTarget(other_parts=("rim",)).parts == ()  # no part asked: no further parts either
    record = record_from_dict(panda_record()).with_updates(instruction_target=several)
    data = json.loads(json.dumps(record_to_dict(record)))
    assert data["instruction_target"]["other_parts"] == ["rim"]
    assert record_from_dict(data).instruction_target == several
    assert "other_parts" not in record_to_dict(record.with_updates(instruction_target=InstructionTarget("body")))[
        "instruction_target"]  # one part: written as before
    with pytest.raises(RecordError, match=r"instruction_target.other_parts\[0\]: the object has no part 'rim'"):
        validate_record(record, panda, ("body",))
    with pytest.raises(RecordError, match="other_parts must be a list of part names, after a part"):
        record_from_dict({**data, "instruction_target": {"part": None, "other_parts": ["rim"]}})


def test_a_record_with_its_targets_in_provenance_reads_back_into_the_typed_field():
    """Records written before `InstructionTarget` kept the targets in provenance keys."""
    old = panda_record(provenance={"instructed_part": "body", "excluded_parts": ["rim"], "seed": 3})
    record = record_from_dict(old)
    assert record.instruction_target == InstructionTarget("body", {"left": "body", "right": "body"}, ("rim",))
    assert record.provenance == {"seed": 3}  # moved, not duplicated
    again = record_from_dict(json.loads(json.dumps(record_to_dict(record))))
    assert again.instruction_target == record.instruction_target and again.provenance == {"seed": 3}
    assert record_from_dict(panda_record(provenance={"instructed_part": None})).instruction_target == InstructionTarget(
        None, {"left": "body", "right": "body"}, ())
    assert record_from_dict(panda_record()).instruction_target is None


def test_vector_round_trip_in_spec_order(panda):
    record = record_from_dict(panda_record())
    vector = record_to_vector(record, panda)
    assert vector.shape == (7 + panda.num_joints,)
    back = vector_to_record(vector, panda, record.object)
    np.testing.assert_allclose(record_to_vector(back, panda), vector, atol=1e-7)


def test_vector_to_record_normalises_the_quaternion_and_fixes_its_sign(panda):
    vector = np.array([0, 0, 0.1, -2.0, 0, 0, 0, 0.01, 0.01])
    record = vector_to_record(vector, panda, ObjectRef(id="x"))
    np.testing.assert_allclose(record.quaternion_wxyz, [1, 0, 0, 0])


@pytest.mark.parametrize(
    "joints, message",
    [
        ({"panda_finger_joint1": 0.03, "panda_finger_joint2": 0.03, "thumb": 0.1}, "unknown joints"),
        ({"panda_finger_joint1": 0.03}, "missing joints"),
        ({"panda_finger_joint1": 0.09, "panda_finger_joint2": 0.03}, "outside its limits"),
    ],
)
def test_bad_joints_are_refused_with_the_reason(panda, joints, message):
    with pytest.raises(RecordError, match=message):
        validate_record(record_from_dict(panda_record(joints=joints)), panda)


def test_non_unit_quaternion_is_refused(panda):
    bad = panda_record(X_OH={"position_m": [0, 0, 0], "quaternion_wxyz": [1, 1, 0, 0]})
    with pytest.raises(RecordError, match="unit quaternion"):
        validate_record(record_from_dict(bad), panda)


def test_nan_is_refused():
    bad = panda_record(X_OH={"position_m": [0, math.nan, 0], "quaternion_wxyz": [1, 0, 0, 0]})
    with pytest.raises(RecordError, match="NaN"):
        record_from_dict(bad)
    with pytest.raises(RecordError, match="NaN"):
        vector_to_record(np.full(9, np.nan), hands.load_hand_spec("panda"), ObjectRef(id="x"))


def test_missing_field_names_the_field():
    data = panda_record()
    del data["X_OH"]
    with pytest.raises(RecordError, match="X_OH"):
        record_from_dict(data)


def test_read_records_reports_bad_lines_with_their_numbers(tmp_path):
    path = tmp_path / "grasps.jsonl"
    good = json.dumps(panda_record())
    path.write_text("\n".join([good, "{not json", "", json.dumps({"hand": "panda"}), good]) + "\n")
    records, errors = read_records(path)
    assert [line for line, _ in records] == [1, 5]
    assert [line for line, _ in errors] == [2, 4]
    assert "invalid JSON" in errors[0][1] and "missing the required field" in errors[1][1]


# (field, a value of the wrong type, the start of the message naming the field and the type expected).
# Lists of pairs and one-character strings are here because ``dict()`` / ``list()`` would take them.
WRONG_TYPES = [
    ("contacts", "left:body", r"contacts must be an object mapping finger -> part name, got str 'left:body'"),
    ("contacts", [["left", "body"]], r"contacts must be an object mapping finger -> part name, got list"),
    ("contacts", {"left": 3}, r"contacts.left must be a part name \(a string\), got int 3"),
    ("metrics", "x", r"metrics must be an object of measured values .*, got str 'x'"),
    ("metrics", [["epsilon", 0.1]], r"metrics must be an object of measured values .*, got list"),
    ("provenance", "x", r"provenance must be an object .*, got str 'x'"),
    ("provenance", [["seed", 3]], r"provenance must be an object .*, got list"),
    ("contact_details", "x", r"contact_details must be a list of objects .*, got str 'x'"),
    ("contact_details", {"link": "panda_leftfinger"}, r"contact_details must be a list of objects .*, got dict"),
    ("contact_details", [{"finger": "left"}, "x"], r"contact_details\[1\] must be an object .*, got str 'x'"),
    ("instruction", 3, r"instruction must be a string or null, got int 3"),
]


@pytest.mark.parametrize("key, value, message", WRONG_TYPES, ids=[f"{k}-{type(v).__name__}" for k, v, _ in WRONG_TYPES])
def test_an_optional_field_of_the_wrong_type_is_a_record_error_naming_it(key, value, message):
    with pytest.raises(RecordError, match=message):
        record_from_dict(panda_record(**{key: value}))


def test_absent_or_null_optional_fields_read_as_empty():
    record = record_from_dict(panda_record(contacts=None, contact_details=None, metrics=None, provenance=None,
                                           instruction=None))
    assert (record.contacts, record.contact_details, record.metrics, record.provenance) == ({}, [], {}, {})
    assert record.instruction is None


def test_read_records_skips_a_line_with_a_wrong_typed_field_and_keeps_the_rest(tmp_path):
    path = tmp_path / "grasps.jsonl"
    lines = [panda_record(), panda_record(contacts="left:body"), panda_record(metrics="x"), panda_record()]
    path.write_text("".join(json.dumps(line) + "\n" for line in lines))
    records, errors = read_records(path)
    assert [line for line, _ in records] == [1, 4]
    assert [(line, message.split(" must ")[0]) for line, message in errors] == [(2, "contacts"), (3, "metrics")]


def test_verify_reports_each_wrong_typed_record_on_its_line_without_a_traceback(tmp_path, capsys):
    from graspopt import verify

    path, out = tmp_path / "bad.jsonl", tmp_path / "out.jsonl"
    path.write_text(json.dumps(panda_record(contacts="left:body")) + "\n" + json.dumps(panda_record(provenance="x")) + "\n")
    assert verify.main([str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "bad.jsonl:1: skipped: contacts must be an object mapping finger -> part name" in err
    assert "bad.jsonl:2: skipped: provenance must be an object" in err
    assert "error: no valid grasp records" in err and "Traceback" not in err and not out.exists()


def test_a_binary_grasp_file_is_a_record_error_saying_it_is_not_utf8_text(tmp_path):
    path = tmp_path / "cloud.npy"
    path.write_bytes(b"\x93NUMPY\x01\x00v\x00{'descr': '<f8', 'fortran_order': False, 'shape': (3,), }\n" + bytes(24))
    with pytest.raises(RecordError, match=f"^not a UTF-8 text JSONL file: {re.escape(str(path))}$"):
        read_records(path)


def test_a_folder_given_as_the_grasp_file_is_called_a_folder(tmp_path):
    with pytest.raises(RecordError, match=r"is a folder; a JSONL file of grasp records is expected$"):
        read_records(tmp_path)
    (tmp_path / "grasps.jsonl").write_text(json.dumps(panda_record()) + "\n")  # a synthesis --out folder
    with pytest.raises(RecordError, match=rf"is a folder; .* \(did you mean {re.escape(str(tmp_path / 'grasps.jsonl'))}\?\)"):
        read_records(tmp_path)


def test_write_records_is_atomic_and_leaves_no_temporary_files(tmp_path):
    path = tmp_path / "out" / "grasps.jsonl"
    write_records(path, [record_from_dict(panda_record())])
    assert [p.name for p in path.parent.iterdir()] == ["grasps.jsonl"]
    assert len(read_records(path)[0]) == 1


def test_a_stored_pose_reads_back_bit_for_bit_through_json():
    from pydrake.common.eigen_geometry import Quaternion
    from pydrake.math import RigidTransform

    from graspopt.record import ObjectRef, pose_fields, pose_from_fields, record_from_dict, record_to_dict, stored_pose

    rng = np.random.default_rng(0)
    drifted = 0
    for _ in range(2000):
        q = rng.normal(size=4)
        X = RigidTransform(Quaternion(q / np.linalg.norm(q)), rng.uniform(-0.3, 0.3, 3))
        X_read, position, quaternion = stored_pose(X)
        record = GraspRecord(hand="panda", object=ObjectRef(id="can"), position_m=position,
                             quaternion_wxyz=quaternion, joints={"panda_finger_joint1": 0.02})
        back = record_from_dict(json.loads(json.dumps(record_to_dict(record))))
        assert np.array_equal(back.X_OH().GetAsMatrix34(), X_read.GetAsMatrix34())
        # Recomputing the fields from X_read (what the code once did) does not always read back.
        drifted += not np.array_equal(pose_from_fields(*pose_fields(X_read)).GetAsMatrix34(), X_read.GetAsMatrix34())
    assert drifted > 0


def test_contacts_naming_a_finger_the_hand_lacks_are_refused_listing_its_fingers(panda):
    record = record_from_dict(panda_record(contacts={"panda_leftfinger": "body"}))
    with pytest.raises(RecordError, match=r"contacts.panda_leftfinger: hand 'panda' has no finger "
                                          r"'panda_leftfinger'; its fingers: left, right, palm"):
        validate_record(record, panda)


def test_contacts_naming_a_part_the_object_lacks_are_refused_listing_its_parts(panda):
    parts = ("body", "rim", "base", "handle")
    validate_record(record_from_dict(panda_record(contacts={"left": "rim", "palm": "body"})), panda, parts)
    with pytest.raises(RecordError, match=r"contacts.left: the object has no part 'spout'; its parts: body, rim"):
        validate_record(record_from_dict(panda_record(contacts={"left": "spout"})), panda, parts)
    details = [{"link": "panda_leftfinger", "finger": "left", "part": "lid"}]
    with pytest.raises(RecordError, match=r"contact_details\[0\]: the object has no part 'lid'"):
        validate_record(record_from_dict(panda_record(contacts={}, contact_details=details)), panda, parts)


def test_verify_reports_an_unknown_contact_finger_on_its_line(tmp_path, capsys):
    from graspopt import verify

    path = tmp_path / "bad.jsonl"
    lines = (Path(__file__).parent / "fixtures" / "grasps" / "barrett_can.jsonl").read_text().splitlines()
    data = json.loads(lines[0])
    data["contacts"] = {"panda_leftfinger": "body"}
    path.write_text(json.dumps(data) + "\n")
    verify.main([str(path), "--out", str(tmp_path / "out.jsonl"), "--quiet"])
    err = capsys.readouterr().err
    assert "bad.jsonl:1: skipped: contacts.panda_leftfinger: hand 'barrett' has no finger 'panda_leftfinger'" in err


def test_an_imported_object_reference_round_trips_and_a_missing_source_names_its_hash(tmp_path):
    from graspopt.objects import ObjectError

    reference = {"id": "mesh-1a2b3c4d", "path": str(tmp_path / "gone"), "scale": 1.0, "sha256": "ab" * 32,
                 "import": {"coacd_threshold": 0.05, "repair": False}}
    record = record_from_dict(panda_record(object=reference))
    assert record.object.ref == str(tmp_path / "gone")
    assert record_to_dict(record)["object"] == reference
    with pytest.raises(ObjectError, match=r"object mesh-1a2b3c4d \(content sha256 abababababab\) was loaded from "
                                          r".*gone, which no longer exists"):
        record.object.load()
    with pytest.raises(RecordError, match="object.sha256"):
        record_from_dict(panda_record(object={**reference, "sha256": "short"}))
