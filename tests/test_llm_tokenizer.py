"""The front end's tokenizer: grasps as per-hand bin tokens, conversations as ids and labels."""

import numpy as np
import pytest

import graspopt  # noqa: F401
from graspopt import hands
from graspopt.record import ObjectRef, vector_to_record
from llm_frontend import codec as C
from llm_frontend import tokenizer as T
from llm_frontend.constants import IGNORE_INDEX, NUM_BINS

HANDS = ("allegro", "barrett", "panda")


@pytest.fixture(scope="module")
def specs():
    return {name: hands.load_hand_spec(name) for name in HANDS}


def random_record(spec, rng, object_id="mug-s0-test"):
    """A valid record with a random wrist pose (within 0.2 m) and joints inside their limits."""
    quaternion = rng.normal(size=4)
    quaternion /= np.linalg.norm(quaternion)
    q_ind = rng.uniform(spec.lower, spec.upper)[[spec.joint_names.index(n) for n in spec.independent_joint_names]]
    q = np.clip(spec.expand(q_ind), spec.lower, spec.upper)
    vector = np.concatenate([rng.uniform(-0.2, 0.2, 3), quaternion, q])
    return vector_to_record(vector, spec, ObjectRef(object_id), record_id=f"{spec.name}-{rng.integers(1e9)}")


@pytest.fixture(scope="module")
def records(specs):
    rng = np.random.default_rng(0)
    return [random_record(specs[name], rng) for name in HANDS for _ in range(40)]


@pytest.fixture(scope="module")
def codec(records, specs):
    return C.fit_codec(records, specs)


@pytest.fixture(scope="module")
def text_tokenizer(specs):
    corpus = ["USER: How should the Allegro hand grasp the mug by its handle?",
              "ASSISTANT: Here is a grasp for the Allegro hand:", "USER: Caption this point cloud.",
              "ASSISTANT: It is a mug. It has a handle and a body."] * 20
    return T.train_text_tokenizer(corpus, specs, vocab_size=400)


def test_six_d_rotation_round_trips_and_projects_noise_to_a_rotation():
    rng = np.random.default_rng(1)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    R = q * np.sign(np.linalg.det(q))
    assert np.allclose(C.rotation_from_6d(C.rotation_to_6d(R)), R, atol=1e-12)
    noisy = C.rotation_from_6d(C.rotation_to_6d(R) + rng.normal(scale=0.01, size=6))
    assert np.allclose(noisy.T @ noisy, np.eye(3), atol=1e-12) and np.isclose(np.linalg.det(noisy), 1.0)
    parallel = C.rotation_from_6d([1, 0, 0, 2, 0, 0])  # degenerate answers still decode to a rotation
    assert np.allclose(parallel.T @ parallel, np.eye(3), atol=1e-12) and np.allclose(parallel[:, 0], [1, 0, 0])
    with pytest.raises(T.TokenizerError, match="zero first column"):
        C.rotation_from_6d([0, 0, 0, 1, 0, 0])


def test_grasp_values_are_wrist_position_rotation_and_independent_joints(specs, records):
    spec = specs["barrett"]
    record = next(r for r in records if r.hand == "barrett")
    values = C.grasp_values(record, spec)
    assert C.value_names(spec)[:3] == ("x_m", "y_m", "z_m")
    assert values.shape == (9 + spec.num_independent,) and spec.num_independent < spec.num_joints
    assert np.allclose(values[:3], record.position_m)


def test_bins_round_trip_within_half_a_bin(codec, specs, records):
    for record in records:
        spec = specs[record.hand]
        bins = codec.encode(record, spec)
        assert bins.dtype == np.int64 and bins.min() >= 0 and bins.max() < NUM_BINS
        back = codec.decode(record.hand, bins, spec, record.object)
        bounds = codec.bounds[record.hand]
        half_width = (bounds.upper - bounds.lower) / (2 * NUM_BINS)
        assert np.all(np.abs(back.position_m - record.position_m) <= half_width[:3] + 1e-12)
        R, R_back = record.X_OH().rotation().matrix(), back.X_OH().rotation().matrix()
        assert np.degrees(np.arccos(np.clip((np.trace(R.T @ R_back) - 1) / 2, -1, 1))) < 1.0
        joints = np.array([back.joints[n] - record.joints[n] for n in spec.independent_joint_names])
        assert np.all(np.abs(joints) <= half_width[9:] + 1e-9)


def test_bounds_cover_the_data_stay_inside_joint_limits_and_survive_json(codec, specs, records):
    for hand in HANDS:
        bounds, spec = codec.bounds[hand], specs[hand]
        values = np.array([C.grasp_values(r, spec) for r in records if r.hand == hand])
        assert np.all(values >= bounds.lower) and np.all(values <= bounds.upper)
        ind = [spec.joint_names.index(n) for n in spec.independent_joint_names]
        assert np.all(bounds.lower[9:] >= spec.lower[ind]) and np.all(bounds.upper[9:] <= spec.upper[ind])
    again = C.GraspCodec.from_json(codec.to_json())
    assert all(np.array_equal(again.bounds[h].lower, codec.bounds[h].lower) for h in HANDS)


def test_values_outside_the_bounds_clip_to_the_end_bins_and_nan_is_refused(codec):
    bounds = codec.bounds["panda"]
    far = bounds.upper + 10.0
    assert np.all(C.to_bins(far, bounds) == NUM_BINS - 1)
    assert np.all(C.to_bins(bounds.lower - 10.0, bounds) == 0)
    with pytest.raises(T.TokenizerError, match="NaN"):
        C.to_bins(np.full(bounds.lower.shape, np.nan), bounds)
    with pytest.raises(T.TokenizerError, match="integers"):
        C.from_bins(np.full(bounds.lower.shape, NUM_BINS), bounds)


def test_a_hand_without_data_gets_joint_limit_bounds_and_unknown_hands_are_named(specs):
    codec = C.fit_codec([], specs)
    spec = specs["panda"]
    assert np.allclose(codec.bounds["panda"].upper[9:], spec.upper[:1])
    with pytest.raises(T.TokenizerError, match="no bounds for hand 'shadow'"):
        codec.num_values("shadow")


def test_scale_tokens_are_log_spaced_and_clip_at_the_range_ends():
    assert T.scale_bin(0.001) == 0 and T.scale_bin(5.0) == T.NUM_SCALE_BINS - 1
    assert T.scale_bin(0.02) < T.scale_bin(0.05) < T.scale_bin(0.2)
    assert T.scale_token(0.1) == f"<scale_{T.scale_bin(0.1)}>"
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(T.TokenizerError, match="positive"):
            T.scale_bin(bad)


def test_trained_tokenizer_has_every_special_token_once_and_reads_unseen_words(text_tokenizer, specs):
    ids = T.special_ids(text_tokenizer, specs)
    assert len(set(ids.bins)) == NUM_BINS and len(set(ids.hands.values())) == len(HANDS)
    pieces = text_tokenizer("Grip the zxqv teapot spout", add_special_tokens=False)["input_ids"]
    assert text_tokenizer.unk_token_id not in pieces
    assert text_tokenizer.decode(pieces) == "Grip the zxqv teapot spout"


def test_a_tokenizer_without_the_special_tokens_is_refused(specs):
    from tokenizers import Tokenizer, models
    from transformers import PreTrainedTokenizerFast

    plain = PreTrainedTokenizerFast(tokenizer_object=Tokenizer(models.WordLevel({"<unk>": 0, "</s>": 1}, "<unk>")),
                                    unk_token="<unk>", eos_token="</s>")
    with pytest.raises(T.TokenizerError, match="add_special_tokens"):
        T.special_ids(plain, specs)


def test_conversation_labels_cover_exactly_the_assistant_answers(text_tokenizer, specs, codec, records):
    ids = T.special_ids(text_tokenizer, specs)
    record = next(r for r in records if r.hand == "allegro")
    bins = codec.encode(record, specs["allegro"])
    turns = [{"from": "human", "value": "<point_cloud>\nCaption this point cloud."},
             {"from": "gpt", "value": "It is a mug."},
             {"from": "human", "value": "How should the Allegro hand grasp the mug by its handle?"},
             {"from": "gpt", "value": "Here is a grasp for the Allegro hand: <hand_allegro> <grasp>"}]
    input_ids, labels = T.encode_conversation(turns, [bins], text_tokenizer, ids, radius_m=0.06)
    assert len(input_ids) == len(labels) and input_ids.count(ids.point_cloud) == 1
    assert input_ids[input_ids.index(ids.point_cloud) + 1] == ids.scales[T.scale_bin(0.06)]
    labelled = [t for t, l in zip(input_ids, labels) if l != IGNORE_INDEX]
    assert all(l in (IGNORE_INDEX, t) for t, l in zip(input_ids, labels))
    first_answer = labelled[:labelled.index(ids.eos)]
    assert text_tokenizer.decode(first_answer).strip() == "It is a mug."
    assert labelled.count(ids.eos) == 2  # each answer ends with eos
    hand_at = labelled.index(ids.hands["allegro"])
    assert [ids.bin_of(t) for t in labelled[hand_at + 1:hand_at + 1 + bins.size]] == bins.tolist()
    decoded = T.parse_answer(labelled, ids, codec)
    assert decoded[0] == "allegro" and np.array_equal(decoded[1], bins)
    prompt = text_tokenizer.decode([t for t, l in zip(input_ids, labels) if l == IGNORE_INDEX])
    assert "Caption this point cloud." in prompt and "by its handle?" in prompt and "Here is" not in prompt


@pytest.mark.parametrize("turns, message", [
    ([{"from": "gpt", "value": "hi"}], "starts with a human turn"),
    ([{"from": "human", "value": "no points here"}], "point cloud token"),
    ([{"from": "human", "value": "<point_cloud> x"}, {"from": "robot", "value": "y"}], "unknown turn role"),
    ([{"from": "human", "value": "<point_cloud> x"}, {"from": "gpt", "value": "<hand_panda> <grasp> <grasp>"}],
     "more grasp placeholders"),
])
def test_malformed_conversations_are_refused_with_the_reason(text_tokenizer, specs, codec, turns, message):
    ids = T.special_ids(text_tokenizer, specs)
    bins = np.zeros(codec.num_values("panda"), dtype=np.int64)
    with pytest.raises(T.TokenizerError, match=message):
        T.encode_conversation(turns, [bins], text_tokenizer, ids, radius_m=0.05)


def test_constraint_forces_hand_then_exact_bin_count_then_eos(text_tokenizer, specs, codec):
    ids = T.special_ids(text_tokenizer, specs)
    constraint = T.grasp_constraint(text_tokenizer, ids, codec, hands=["barrett"], max_text=3)
    start = set(constraint([]))
    assert ids.hands["barrett"] in start and ids.hands["allegro"] not in start and not start & set(ids.bins)
    assert constraint([5, 6, 7]) == [ids.hands["barrett"]]  # text budget spent: the hand now
    generated = [ids.hands["barrett"]]
    for _ in range(codec.num_values("barrett")):
        assert constraint(generated) == list(ids.bins)
        generated.append(ids.bins[3])
    assert constraint(generated) == [ids.eos]
    with pytest.raises(T.TokenizerError, match="not known"):
        T.grasp_constraint(text_tokenizer, ids, codec, hands=["jaco"])


def test_incomplete_answers_are_reported(text_tokenizer, specs, codec):
    ids = T.special_ids(text_tokenizer, specs)
    with pytest.raises(T.TokenizerError, match="no hand token"):
        T.parse_answer([ids.bins[0]], ids, codec)
    with pytest.raises(T.TokenizerError, match="of 10 bins"):
        T.parse_answer([ids.hands["panda"], ids.bins[0]], ids, codec)


def test_turning_values_about_z_turns_the_wrist_pose_and_keeps_the_joints(specs, records):
    from pydrake.math import RigidTransform, RotationMatrix

    record = next(r for r in records if r.hand == "allegro")
    spec = specs["allegro"]
    angle = 0.7
    turned = C.record_from_values(C.rotate_about_z(C.grasp_values(record, spec), angle), spec, record.object)
    expected = RigidTransform(RotationMatrix.MakeZRotation(angle), np.zeros(3)) @ record.X_OH()
    assert np.allclose(turned.X_OH().GetAsMatrix4(), expected.GetAsMatrix4(), atol=1e-9)
    assert all(np.isclose(turned.joints[n], record.joints[n]) for n in spec.joint_names)


def test_yaw_invariant_bounds_cover_the_data_turned_by_any_angle(specs, records):
    codec = C.fit_codec(records, specs, yaw_invariant=True)
    for hand in HANDS:
        bounds, spec = codec.bounds[hand], specs[hand]
        for record in (r for r in records if r.hand == hand):
            for angle in np.linspace(0, 2 * np.pi, 13):
                values = C.rotate_about_z(C.grasp_values(record, spec), angle)
                assert np.all(values >= bounds.lower - 1e-12) and np.all(values <= bounds.upper + 1e-12)
        assert np.isclose(bounds.lower[0], -bounds.upper[0]) and np.isclose(bounds.upper[0], bounds.upper[1])
