"""Training examples: conversations as ids with their grasps, yaw augmentation, batches."""

import numpy as np
import pytest

import graspopt  # noqa: F401
from graspopt import hands
from graspopt.objects import make_object
from llm_frontend import codec as C
from llm_frontend import tokenizer as T
from llm_frontend.constants import IGNORE_INDEX
from llm_frontend.data import ExampleFilter, augmented, collate, make_examples, turn_points
from llm_frontend.pointcloud import cloud_from_object
from tests.test_llm_tokenizer import random_record


@pytest.fixture(scope="module")
def setup():
    specs = {h: hands.load_hand_spec(h) for h in ("barrett", "panda")}
    mug = make_object("mug", 0)
    rng = np.random.default_rng(3)
    records = {f"g{i}": random_record(specs[h], rng, mug.object_id).with_updates(record_id=f"g{i}")
               for i, h in enumerate(("barrett", "panda", "barrett"))}
    codec = C.fit_codec(records.values(), specs, yaw_invariant=True)
    tokenizer = T.train_text_tokenizer(["USER: grasp the mug", "ASSISTANT: Here it is:"] * 10, specs, vocab_size=300)
    ids = T.special_ids(tokenizer, specs)
    clouds = {mug.object_id: cloud_from_object(mug, 64, 0)}
    rows = [
        {"id": "c0", "object_id": mug.object_id, "hand": "barrett", "type": "single_round", "level": "low",
         "heldout_phrasing": False, "grasp_ids": ["g0"],
         "conversations": [{"from": "human", "value": "<point_cloud>\ngrasp the mug"},
                           {"from": "gpt", "value": "Here it is: <hand_barrett> <grasp>"}]},
        {"id": "c1", "object_id": mug.object_id, "hand": "panda", "type": "multi_round_grasp", "level": "low",
         "heldout_phrasing": False, "grasp_ids": ["g1", "g2"],
         "conversations": [{"from": "human", "value": "<point_cloud>\ngrasp the mug"},
                           {"from": "gpt", "value": "<hand_panda> <grasp>"},
                           {"from": "human", "value": "and with the barrett?"},
                           {"from": "gpt", "value": "<hand_barrett> <grasp>"}]},
        {"id": "c2", "object_id": mug.object_id, "hand": "panda", "type": "single_round", "level": "low",
         "heldout_phrasing": True, "grasp_ids": ["g1"],
         "conversations": [{"from": "human", "value": "<point_cloud>\ngrasp it"},
                           {"from": "gpt", "value": "<hand_panda> <grasp>"}]},
    ]
    examples = make_examples(rows, records, specs, codec, tokenizer, ids, clouds)
    return specs, records, codec, tokenizer, ids, clouds, rows, examples


def test_held_out_phrasings_stay_out_unless_asked_for(setup):
    *_, rows, examples = setup
    assert [e.conversation_id for e in examples] == ["c0", "c1"]
    specs, records, codec, tokenizer, ids, clouds = setup[:6]
    every = make_examples(rows, records, specs, codec, tokenizer, ids, clouds, ExampleFilter(include_heldout_phrasing=True))
    assert len(every) == 3


def test_a_turned_example_carries_the_bins_of_the_turned_grasps_in_order(setup):
    specs, records, codec, tokenizer, ids, clouds, rows, examples = setup
    example = examples[1]  # panda then barrett in one dialogue
    frame = clouds[example.object_id].frame
    same_ids, same_labels = augmented(example, codec, ids, frame, 0.0)
    assert same_ids == list(example.input_ids) and same_labels == list(example.labels)
    angle = 1.1
    input_ids, labels = augmented(example, codec, ids, frame, angle)
    bins = [ids.bin_of(t) for t in input_ids if ids.bin_of(t) is not None]
    expected = np.concatenate([codec.encode(C.record_from_values(
        C.rotate_about_z(C.grasp_values(records[g], specs[records[g].hand]), angle), specs[records[g].hand],
        records[g].object), specs[records[g].hand]) for g in ("g1", "g2")])
    assert np.abs(np.array(bins) - expected).max() <= 1  # re-encoding a decoded grasp may move one bin
    assert all(l == IGNORE_INDEX or l == t for t, l in zip(input_ids, labels))
    assert [t for t, l in zip(input_ids, labels) if l == IGNORE_INDEX] == \
           [t for t, l in zip(example.input_ids, example.labels) if l == IGNORE_INDEX]  # prompts untouched


def test_batches_pad_right_and_turn_the_points_with_the_grasps(setup):
    specs, records, codec, tokenizer, ids, clouds, rows, examples = setup
    batch = collate(examples, clouds, ids.pad)
    assert batch["input_ids"].shape == batch["labels"].shape == batch["attention_mask"].shape
    assert batch["attention_mask"][0].sum() == len(examples[0].input_ids)
    assert batch["points"].shape == (2, 64, 3)
    turned_batch = collate(examples, clouds, ids.pad, [0.5, 2.0], codec, ids)
    cloud = clouds[examples[1].object_id].normalised
    assert np.allclose(turned_batch["points"][1].numpy(), turn_points(cloud, 2.0), atol=1e-6)
    assert np.allclose(np.linalg.norm(turned_batch["points"][1].numpy(), axis=1), np.linalg.norm(cloud, axis=1), atol=1e-6)


def test_an_example_shown_on_a_partial_view_carries_the_bins_of_its_grasps_in_that_views_frame(setup):
    from llm_frontend.pointcloud import partial_view_cloud

    specs, records, _, tokenizer, ids, clouds, rows, _ = setup
    mug = make_object("mug", 0)
    view = partial_view_cloud(mug, 64, seed=2)
    frames = {mug.object_id: [clouds[mug.object_id].frame, view.frame]}
    codec = C.fit_codec(records.values(), specs, yaw_invariant=True, position_frame="cloud", frames=frames)
    example = make_examples(rows, records, specs, codec, tokenizer, ids, clouds)[1]
    batch = collate([example], clouds, ids.pad, [0.0], codec, ids, views=[view])
    assert np.allclose(batch["points"][0].numpy(), view.normalised, atol=1e-6)
    bins = [ids.bin_of(int(t)) for t in batch["input_ids"][0] if ids.bin_of(int(t)) is not None]
    n = codec.num_values("panda")
    for grasp_id, chunk in (("g1", bins[:n]), ("g2", bins[n:])):
        record = records[grasp_id]
        back = codec.decode(record.hand, np.array(chunk), specs[record.hand], record.object, view.frame)
        bounds = codec.bounds[record.hand]
        half_m = (bounds.upper[:3] - bounds.lower[:3]) / (2 * codec.num_bins) * view.radius_m
        assert np.all(np.abs(back.position_m - record.position_m) <= half_m + 1e-9)
