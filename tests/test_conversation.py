"""The conversation grammar: levels, types, format, determinism and the held-out phrasing protocol."""

import json
import re
from pathlib import Path

import pytest

from graspopt import hands
from graspopt.annotate import annotate, category_phrases, finger_phrases, hand_phrases, part_phrases
from graspopt.conversation import (
    LEVELS, TEMPLATES, Template, _check_slots, make_conversations, template_inventory)
from llm_frontend.constants import GRASP_PLACEHOLDER, POINT_CLOUD_TOKEN, hand_token

FIXTURES = Path(__file__).parent / "fixtures"
MUG = {"category": "mug", "part_names": ["body", "rim", "base", "handle"], "extent_m": [0.125, 0.087, 0.088]}
HAMMER = {"category": "hammer", "part_names": ["grip", "handle", "head", "face", "claw"],
          "extent_m": [0.30, 0.11, 0.03]}
OBJECTS = {"mug-s0-00000000": MUG, "hammer-s1-11111111": HAMMER}


def contact(finger, part, link=None):
    return {"link": link or f"{finger}_link", "finger": finger, "part": part, "point_O": [0, 0, 0],
            "normal_O": [0, 0, 1], "distance_m": 0.0}


def grasp(record_id, hand, object_id, pairs):
    return {"id": record_id, "hand": hand, "object": {"id": object_id},
            "contact_details": [contact(finger, part) for finger, part in pairs]}


def dataset():
    return [
        grasp("allegro-mug-0", "allegro", "mug-s0-00000000", [("thumb", "handle"), ("index", "handle"), ("middle", "body")]),
        grasp("allegro-mug-1", "allegro", "mug-s0-00000000", [("thumb", "body"), ("index", "body"), ("ring", "body")]),
        grasp("shadow-mug-0", "shadow", "mug-s0-00000000", [("thumb", "rim"), ("index", "rim"), ("little", "rim")]),
        grasp("barrett-mug-0", "barrett", "mug-s0-00000000", [("finger_1", "body"), ("finger_2", "body"), ("finger_3", "handle")]),
        grasp("jaco-hammer-0", "jaco", "hammer-s1-11111111", [("finger_1", "handle"), ("finger_2", "handle")]),
        grasp("panda-mug-0", "panda", "mug-s0-00000000", [("left", "rim"), ("right", "rim")]),
        grasp("panda-hammer-0", "panda", "hammer-s1-11111111", [("left", "grip"), ("right", "grip")]),
    ]


@pytest.fixture(scope="module")
def train():
    return make_conversations(dataset(), OBJECTS, seed=7, split="train")


def annotation_of(record):
    return annotate(record, OBJECTS[record["object"]["id"]]["category"])


def mentions(text, phrases):
    return any(re.search(rf"\b{re.escape(p)}\b", text, flags=re.IGNORECASE) for p in phrases)


def test_dexterous_hands_get_all_three_levels(train):
    for hand in ("allegro", "shadow", "barrett", "jaco"):
        levels = {c["level"] for c in train if c["type"] == "single_round" and c["hand"] == hand}
        assert levels == set(LEVELS), hand


def test_two_finger_grippers_get_no_high_level_whatever_their_name(train):
    panda = [c for c in train if "panda" in ([c["hand"]] if isinstance(c["hand"], str) else c["hand"] or [])]
    assert panda and {c["level"] for c in panda if c["type"] == "single_round"} == {"low", "mid"}
    assert all("high" not in c["levels"] for c in panda if c["hand"] == "panda")
    # A fixture hand with two fingers (not in the registry, not named panda) is treated the same way.
    spec = hands.load_hand_spec("twofinger", extra_dirs=(FIXTURES / "hands",))
    record = grasp("twofinger-mug-0", "twofinger", "mug-s0-00000000", [("left", "body"), ("right", "body")])
    conversations = make_conversations([record], OBJECTS, seed=0, split="train",
                                       hand_fingers={"twofinger": tuple(spec.fingers)})
    assert {level for c in conversations for level in c["levels"]} == {"low", "mid"}


def test_every_assistant_turn_names_the_hand_with_one_placeholder_per_grasp(train):
    hand_of = {r["id"]: r["hand"] for r in dataset()}
    for conversation in train:
        answers = [t["value"] for t in conversation["conversations"] if t["from"] == "gpt"]
        grasp_answers = [a for a in answers if GRASP_PLACEHOLDER in a]
        assert len(grasp_answers) == len(conversation["grasp_ids"])
        for answer, grasp_id in zip(grasp_answers, conversation["grasp_ids"]):
            assert answer.count(GRASP_PLACEHOLDER) == 1
            assert hand_token(hand_of[grasp_id]) in answer
        assert sum(a.count(GRASP_PLACEHOLDER) for a in answers) == len(conversation["grasp_ids"])


def test_only_the_first_human_turn_carries_the_point_cloud(train):
    for conversation in train:
        turns = conversation["conversations"]
        assert [t["from"] for t in turns] == ["human", "gpt"] * (len(turns) // 2)
        assert turns[0]["value"].startswith(POINT_CLOUD_TOKEN + "\n")
        assert sum(t["value"].count(POINT_CLOUD_TOKEN) for t in turns) == 1


def test_same_seed_same_output_and_another_seed_differs(train):
    assert make_conversations(dataset(), OBJECTS, seed=7, split="train") == train
    assert make_conversations(dataset(), OBJECTS, seed=8, split="train") != train


def test_adding_records_leaves_other_objects_conversations_alone(train):
    extra = grasp("allegro-cup-0", "allegro", "cup-s0-22222222", [("thumb", "rim"), ("index", "rim")])
    objects = {**OBJECTS, "cup-s0-22222222": {"category": "cup", "part_names": ["body", "rim", "base"],
                                              "extent_m": [0.08, 0.08, 0.1]}}
    more = make_conversations([extra, *dataset()], objects, seed=7, split="train")
    assert [c for c in more if c["object_id"] != "cup-s0-22222222"] == train


def test_heldout_templates_never_appear_in_train(train):
    heldout = {t.template_id for items in TEMPLATES.values() for t in items if t.heldout}
    used = {tid for c in train for tid in c["template_ids"]}
    assert used and not used & heldout
    assert not any(c["heldout_phrasing"] for c in train)


def test_test_split_can_use_only_heldout_phrasing():
    heldout = {t.template_id for items in TEMPLATES.values() for t in items if t.heldout}
    test = make_conversations(dataset(), OBJECTS, seed=7, split="test", phrasing="heldout")
    assert all(c["heldout_phrasing"] for c in test)
    assert {tid for c in test for tid in c["template_ids"]} <= heldout
    seen = make_conversations(dataset(), OBJECTS, seed=7, split="test", phrasing="seen")
    assert not {tid for c in seen for tid in c["template_ids"]} & heldout
    with pytest.raises(ValueError, match="test split only"):
        make_conversations(dataset(), OBJECTS, seed=7, split="train", phrasing="heldout")


def test_each_level_has_thirty_templates_and_a_fifth_held_out():
    inventory = template_inventory()
    for level in LEVELS:
        total = inventory[level]["train"] + inventory[level]["heldout"]
        assert total >= 30
        assert inventory[level]["heldout"] >= 0.2 * total
        assert inventory[level]["train"] >= 0.7 * total


def test_templates_whose_slots_do_not_fit_their_level_are_refused():
    bad = Template("mid-0", "mid", "Grasp {obj} with {hand}.", False)
    with pytest.raises(ValueError, match="do not fit"):
        _check_slots("mid", bad.text, bad.slots)
    with pytest.raises(ValueError, match="do not fit"):
        _check_slots("low", "Grasp the {part} of {obj} with {hand}.", frozenset({"part", "obj", "hand"}))


def test_instructions_name_the_hand_and_mid_high_name_the_parts_and_fingers(train):
    records = {r["id"]: r for r in dataset()}
    for conversation in train:
        if conversation["type"] != "single_round":
            continue
        record = records[conversation["grasp_ids"][0]]
        annotation, info = annotation_of(record), OBJECTS[record["object"]["id"]]
        text = conversation["conversations"][0]["value"]
        assert mentions(text, hand_phrases(record["hand"]))
        if conversation["level"] in ("mid", "high"):
            for part in annotation.fingers_by_part:
                assert mentions(text, part_phrases(part, info["part_names"], info["category"])), (part, text)
        if conversation["level"] == "high":
            for finger in annotation.detailed:
                assert mentions(text, finger_phrases(finger)), (finger, text)
        if conversation["level"] == "low":  # (an object noun such as "cup with a handle" may name a part)
            for noun in sorted(category_phrases(info["category"]), key=len, reverse=True):
                text = text.replace(noun, "")
            assert not any(mentions(text, part_phrases(p, info["part_names"], info["category"]))
                           for p in annotation.fingers_by_part), text


def test_about_eight_conversations_per_grasp(train):
    assert len(train) == 8 * len(dataset())
    assert len(make_conversations(dataset(), OBJECTS, seed=7, split="train", per_grasp=3)) == 3 * len(dataset())


def test_all_four_conversation_types_occur_and_multi_round_grasp_spans_grasps(train):
    assert {c["type"] for c in train} == {"single_round", "multi_round_mix", "multi_round_grasp", "caption"}
    for conversation in (c for c in train if c["type"] == "multi_round_grasp"):
        assert len(conversation["grasp_ids"]) >= 2
        assert isinstance(conversation["hand"], list) and len(conversation["hand"]) == len(conversation["grasp_ids"])
        assert len(set(conversation["grasp_ids"])) == len(conversation["grasp_ids"])


def test_caption_answers_state_category_parts_and_size(train):
    captions = [c for c in train if c["type"] == "caption" and c["object_id"] == "mug-s0-00000000"]
    assert captions
    for caption in captions:
        answer = caption["conversations"][1]["value"]
        assert "mug" in answer and "handle" in answer and "13" in answer and "9" in answer


def test_conversations_are_json_and_unknown_objects_are_reported(train):
    assert json.loads(json.dumps(train)) == train
    assert len({c["id"] for c in train}) == len(train)
    with pytest.raises(KeyError, match="objects_info"):
        make_conversations(dataset(), {}, seed=0, split="train")


def test_special_tokens_are_spelled_in_one_place():
    from llm_frontend.constants import IGNORE_INDEX, NUM_BINS, bin_token

    assert (GRASP_PLACEHOLDER, POINT_CLOUD_TOKEN, IGNORE_INDEX, NUM_BINS) == ("<grasp>", "<point_cloud>", -100, 384)
    assert hand_token("allegro") == "<hand_allegro>"
    assert [bin_token(0), bin_token(NUM_BINS - 1)] == ["<bin_0>", "<bin_383>"]
    for bad in (-1, NUM_BINS, 1.5, True):
        with pytest.raises(ValueError):
            bin_token(bad)
    with pytest.raises(ValueError):
        hand_token("Allegro Hand")
