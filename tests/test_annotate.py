"""Contact annotation: finger -> part from per-link contacts, and its canonical English."""

import json
from pathlib import Path

import pytest

from graspopt import hands
from graspopt.annotate import (
    annotate, describe_detailed, describe_general, finger_phrases, hand_phrases, part_phrases)

FIXTURES = Path(__file__).parent / "fixtures"
ALLEGRO_FINGERS = ("index", "middle", "ring", "thumb")


def contact(link, finger, part, distance_m=0.0):
    return {"link": link, "finger": finger, "part": part, "point_O": [0.0, 0.0, 0.0],
            "normal_O": [0.0, 0.0, 1.0], "distance_m": distance_m}


def record(hand, contacts):
    return {"hand": hand, "contact_details": contacts}


def test_finger_takes_the_part_with_most_contact_links():
    grasp = record("allegro", [contact("link_1", "index", "body"), contact("link_2", "index", "handle"),
                               contact("link_3", "index", "handle")])
    assert annotate(grasp, "mug", hand_fingers=ALLEGRO_FINGERS).detailed == {"index": "handle"}


def test_a_tie_goes_to_the_nearest_contact():
    grasp = record("allegro", [contact("link_2", "index", "body", 0.0008), contact("link_3", "index", "rim", -0.0002)])
    assert annotate(grasp, "mug", hand_fingers=ALLEGRO_FINGERS).detailed == {"index": "rim"}


def test_general_annotation_only_when_all_fingers_share_a_part():
    shared = record("allegro", [contact("link_3", "index", "handle"), contact("link_7", "middle", "handle"),
                                contact("link_15", "thumb", "handle"), contact("hand_root", "palm", "body")])
    annotation = annotate(shared, "mug", hand_fingers=ALLEGRO_FINGERS)
    assert annotation.general == "handle"
    assert annotation.num_fingers == 3
    assert annotation.fingers_by_part == {"handle": ("thumb", "index", "middle")}
    assert "palm" not in annotation.detailed

    split = record("allegro", [contact("link_3", "index", "handle"), contact("link_15", "thumb", "body")])
    annotation = annotate(split, "mug", hand_fingers=ALLEGRO_FINGERS)
    assert annotation.general is None
    assert describe_general(annotation) is None
    assert annotation.fingers_by_part == {"body": ("thumb",), "handle": ("index",)}


def test_the_palm_counts_only_when_nothing_else_touches():
    annotation = annotate(record("allegro", [contact("hand_root", "palm", "body")]), "mug", hand_fingers=ALLEGRO_FINGERS)
    assert annotation.detailed == {"palm": "body"}
    assert annotation.num_fingers == 0
    assert describe_detailed(annotation) == "palm on the body of the mug"


def test_describe_detailed_groups_fingers_by_part_in_canonical_order():
    grasp = record("allegro", [contact("link_7", "middle", "body"), contact("link_3", "index", "handle"),
                               contact("link_15", "thumb", "handle")])
    annotation = annotate(grasp, "mug", hand_fingers=ALLEGRO_FINGERS)
    assert describe_detailed(annotation) == "thumb and index finger on the handle and middle finger on the body of the mug"
    three = record("allegro", [contact("link_7", "middle", "handle"), contact("link_3", "index", "handle"),
                               contact("link_15", "thumb", "handle")])
    annotation = annotate(three, "mug", hand_fingers=ALLEGRO_FINGERS)
    assert describe_detailed(annotation) == "thumb, index and middle finger on the handle of the mug"
    assert describe_general(annotation) == "three fingers grasp the handle of the mug"


def test_a_two_finger_gripper_is_described_by_its_pads():
    spec = hands.load_hand_spec("twofinger", extra_dirs=(FIXTURES / "hands",))
    both = record("twofinger", [contact("left_link", "left", "rim"), contact("right_link", "right", "rim")])
    annotation = annotate(both, "mug", hand_fingers=tuple(spec.fingers))
    assert annotation.two_pad
    assert describe_detailed(annotation) == "both pads on the rim of the mug"
    assert describe_general(annotation) == "both pads grasp the rim of the mug"
    apart = record("twofinger", [contact("left_link", "left", "rim"), contact("right_link", "right", "body")])
    assert describe_detailed(annotate(apart, "mug", hand_fingers=tuple(spec.fingers))) == (
        "left pad on the rim and right pad on the body of the mug")


def test_numbered_fingers_read_as_finger_n_on_a_real_record():
    data = json.loads((FIXTURES / "grasps" / "barrett_can.jsonl").read_text().splitlines()[0])
    annotation = annotate(data, "can")  # finger names from the barrett spec in the registry
    assert annotation.detailed == data["contacts"]
    assert not annotation.two_pad
    assert describe_detailed(annotation) == "finger 1 on the lid, finger 2 on the body and finger 3 on the base of the can"


def test_annotate_accepts_a_grasp_record_object():
    from graspopt.record import record_from_dict

    data = json.loads((FIXTURES / "grasps" / "barrett_can.jsonl").read_text().splitlines()[0])
    assert annotate(record_from_dict(data), "can") == annotate(data, "can")


def test_a_contact_without_a_part_is_reported():
    with pytest.raises(ValueError, match="part"):
        annotate(record("allegro", [{"link": "link_3", "finger": "index"}]), "mug", hand_fingers=ALLEGRO_FINGERS)


def test_part_synonyms_never_name_another_part_of_the_object():
    assert "grip" in part_phrases("handle", ("body", "rim", "base", "handle"), "mug")
    assert "grip" not in part_phrases("handle", ("grip", "handle", "head", "face", "claw"), "hammer")
    assert part_phrases("handle", (), "mug")[0] == "handle"


def test_names_are_derived_from_the_hand_spec_names():
    assert hand_phrases("allegro")[0] == "the Allegro hand"
    assert "a Barrett hand" in hand_phrases("barrett")
    assert hand_phrases("newhand")[0] == "the Newhand hand"  # a hand with no synonym entry still gets names
    assert finger_phrases("finger_2") == ("finger 2", "second finger")
    assert finger_phrases("left", two_pad=True)[0] == "left pad"
    assert "forefinger" in finger_phrases("index")
