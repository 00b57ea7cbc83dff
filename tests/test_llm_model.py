"""GraspLLM: point encoder, point-token splicing, loss alignment, cached/constrained decoding, checkpoints."""

import json

import pytest
import torch
import torch.nn.functional as F
from safetensors.torch import load_file, save_file

from llm_frontend.constants import IGNORE_INDEX
from llm_frontend.encoder import PointEncoder, PointEncoderConfig, farthest_point_sample
from llm_frontend.model import (
    GraspLLM, create_tiny_lm, load_pretrained_lm, resize_for_tokenizer, set_trainable, splice_point_features)

# A toy vocabulary standing in for the tokenizer's: specials, hand tokens, bin tokens, words.
PAD, BOS, EOS, POINT = 0, 1, 2, 3
HANDS = [4, 5]
BINS = list(range(6, 22))
VOCAB = 64
ENCODER = PointEncoderConfig(num_groups=8, group_size=8, width=32, depth=1, heads=2)
G = ENCODER.num_groups


def tiny_lm(seed=0):
    return create_tiny_lm(VOCAB, hidden_size=32, num_layers=2, num_heads=2, intermediate_size=64,
                          max_position_embeddings=128, seed=seed, pad_token_id=PAD, bos_token_id=BOS,
                          eos_token_id=EOS)


def tiny_model(seed=0):
    return GraspLLM.create(tiny_lm(seed), POINT, ENCODER, seed=seed)


def unit_sphere_points(batch=1, count=64, seed=0):
    points = torch.randn(batch, count, 3, generator=torch.Generator().manual_seed(seed))
    points = points - points.mean(dim=1, keepdim=True)
    return points / points.norm(dim=-1).amax(dim=1)[:, None, None]


# prompt "<s> w w <point_cloud> w" then answer "<hand> bin bin bin </s>"
PROMPT = [BOS, 30, 31, POINT, 32]
ANSWER = [HANDS[0], BINS[3], BINS[7], BINS[1], EOS]


def answer_batch():
    """Two right-padded rows whose labels supervise only the answer tokens."""
    rows = [PROMPT + ANSWER, [BOS, POINT, 40] + [HANDS[1], BINS[0], EOS]]
    length = max(map(len, rows))
    input_ids = torch.full((2, length), PAD)
    attention_mask = torch.zeros(2, length, dtype=torch.long)
    labels = torch.full((2, length), IGNORE_INDEX)
    for row, (ids, prompt_length) in enumerate(zip(rows, (len(PROMPT), 3))):
        input_ids[row, :len(ids)] = torch.tensor(ids)
        attention_mask[row, :len(ids)] = 1
        labels[row, prompt_length:len(ids)] = torch.tensor(ids[prompt_length:])
    return input_ids, attention_mask, labels


# ----------------------------------------------------------------------------- point encoder
def test_point_encoder_outputs_one_width_sized_token_per_group_for_each_cloud():
    tokens = PointEncoder(ENCODER)(unit_sphere_points(batch=3))
    assert tokens.shape == (3, ENCODER.num_groups, ENCODER.width)
    assert torch.isfinite(tokens).all()


def reference_farthest_point_sample(points, count):
    """Plain loop over points: the definition the vectorised version must reproduce."""
    chosen = [0]
    for _ in range(count - 1):
        distances = [min(float(((p - points[c]) ** 2).sum()) for c in chosen) for p in points]
        chosen.append(max(range(len(points)), key=lambda i: (distances[i], -i)))
    return chosen


def test_farthest_point_sample_matches_a_reference_loop_in_every_batch_row():
    points = unit_sphere_points(batch=2, count=40)
    chosen = farthest_point_sample(points, 10)
    for row in range(2):
        assert chosen[row].tolist() == reference_farthest_point_sample(points[row], 10)


def test_point_encoder_is_deterministic_and_ignores_the_order_of_points_after_the_first():
    encoder = PointEncoder(ENCODER)
    points = unit_sphere_points(batch=2)
    order = torch.cat([torch.zeros(1, dtype=torch.long), 1 + torch.randperm(63)])
    assert torch.equal(encoder(points), encoder(points.clone()))
    torch.testing.assert_close(encoder(points[:, order]), encoder(points), rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("points, message", [
    (torch.zeros(64, 3), "shape"),
    (torch.zeros(1, 64, 2), "shape"),
    (torch.zeros(1, 7, 3), "at least 8"),
    (torch.zeros(1, 64, 3, dtype=torch.long), "float"),
    (torch.zeros(1, 64, 3).index_fill_(1, torch.tensor([5]), float("nan")), "NaN"),
    (torch.zeros(1, 64, 3).index_fill_(1, torch.tensor([5]), float("inf")), "infinite"),
])
def test_point_encoder_rejects_malformed_clouds_with_a_clear_message(points, message):
    with pytest.raises(ValueError, match=message):
        PointEncoder(ENCODER)(points)


def test_point_encoder_config_requires_heads_to_divide_width():
    with pytest.raises(ValueError, match="divisible"):
        PointEncoderConfig(width=30, heads=4)


# ----------------------------------------------------------------------------- splicing and loss
def test_splicing_matches_per_row_concatenation_and_keeps_right_padding():
    input_ids, attention_mask, labels = answer_batch()
    embeddings = torch.randn(*input_ids.shape, 5)
    features = torch.randn(2, G, 5)
    spliced = splice_point_features(embeddings, features, input_ids, attention_mask, labels, POINT)
    assert spliced.inputs_embeds.shape == (2, input_ids.shape[1] + G - 1, 5)
    for row in range(2):
        p = int((input_ids[row] == POINT).nonzero())
        expected = torch.cat([embeddings[row, :p], features[row], embeddings[row, p + 1:]])
        assert torch.equal(spliced.inputs_embeds[row], expected)
        assert spliced.attention_mask[row].tolist() == (attention_mask[row, :p].tolist() + [1] * G
                                                        + attention_mask[row, p + 1:].tolist())
        assert spliced.labels[row].tolist() == (labels[row, :p].tolist() + [IGNORE_INDEX] * G
                                                + labels[row, p + 1:].tolist())


def test_loss_is_the_cross_entropy_of_each_answer_token_given_everything_before_it():
    model = tiny_model()
    input_ids, attention_mask, labels = answer_batch()
    output = model(input_ids, attention_mask, unit_sphere_points(batch=2), labels)
    terms = []
    for row in range(2):
        for t in (labels[row] != IGNORE_INDEX).nonzero().flatten().tolist():
            # original token t sits at t + G - 1 after splicing; the position before it predicts it
            terms.append(F.cross_entropy(output.logits[row, t + G - 2], labels[row, t]))
    assert output.logits.shape == (2, input_ids.shape[1] + G - 1, VOCAB)
    assert torch.isfinite(output.loss)
    torch.testing.assert_close(output.loss, torch.stack(terms).mean())


def test_loss_ignores_padding_length_and_padding_token_ids():
    model = tiny_model()
    input_ids, attention_mask, labels = answer_batch()
    points = unit_sphere_points(batch=2)
    loss = model(input_ids, attention_mask, points, labels).loss
    extra = 3
    padded = F.pad(input_ids, (0, extra), value=PAD)
    padded[1, int(attention_mask[1].sum()):] = 50  # arbitrary ids under a zero mask
    longer = model(padded, F.pad(attention_mask, (0, extra)), points, F.pad(labels, (0, extra), value=IGNORE_INDEX))
    torch.testing.assert_close(longer.loss, loss)


def test_points_change_the_logits_from_the_point_token_on_but_not_before_it():
    model = tiny_model()
    input_ids = torch.tensor([PROMPT + ANSWER])
    mask = torch.ones_like(input_ids)
    first = model(input_ids, mask, unit_sphere_points(seed=0)).logits
    second = model(input_ids, mask, unit_sphere_points(seed=1)).logits
    p = PROMPT.index(POINT)
    torch.testing.assert_close(first[:, :p], second[:, :p])
    assert (first[:, p:] - second[:, p:]).abs().amax(dim=-1).min() > 1e-4


@pytest.mark.parametrize("row", [[BOS, 30, 31, 32], [BOS, POINT, 30, POINT]], ids=["no point token", "two"])
def test_a_row_without_exactly_one_point_token_raises(row):
    input_ids = torch.cat([torch.tensor([PROMPT[:4]]), torch.tensor([row])])
    with pytest.raises(ValueError, match=r"exactly one point token.*rows \[1\]"):
        tiny_model()(input_ids, torch.ones_like(input_ids), unit_sphere_points(batch=2))


def test_a_left_padded_mask_and_labels_that_supervise_nothing_raise():
    model = tiny_model()
    input_ids, attention_mask, labels = answer_batch()
    points = unit_sphere_points(batch=2)
    with pytest.raises(ValueError, match="right-padded"):
        model(input_ids, attention_mask.flip(1), points, labels)
    with pytest.raises(ValueError, match="supervise no token"):
        model(input_ids, attention_mask, points, torch.full_like(labels, IGNORE_INDEX))


def test_a_few_adam_steps_overfit_one_batch():
    torch.manual_seed(0)
    model = tiny_model()
    set_trainable(model, "instruct")
    input_ids, attention_mask, labels = answer_batch()
    points = unit_sphere_points(batch=2)
    optimiser = torch.optim.Adam(model.parameters(), lr=1e-2)
    losses = []
    for _ in range(20):
        loss = model(input_ids, attention_mask, points, labels).loss
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        losses.append(loss.item())
    assert losses[-1] < 0.2 * losses[0], losses


# ----------------------------------------------------------------------------- generation
def test_greedy_cached_generation_equals_the_argmax_of_an_uncached_forward():
    model = tiny_model()
    points = unit_sphere_points()
    prompt = torch.tensor([PROMPT])
    generated = model.generate(prompt, points, max_new_tokens=8, eos_token_id=EOS)
    full = torch.tensor([PROMPT + generated])
    logits = model(full, torch.ones_like(full), points).logits[0]
    first = len(PROMPT) + G - 2  # spliced position whose logits predict the first new token
    assert 1 <= len(generated) <= 8
    assert logits[first:first + len(generated)].argmax(-1).tolist() == generated
    assert model.generate(prompt, points, max_new_tokens=8, eos_token_id=EOS) == generated


def hand_then_bins(count):
    """The caller's grammar: one hand token, exactly `count` bin tokens, then eos."""
    def allowed(so_far):
        if not so_far:
            return torch.tensor(HANDS)
        return torch.tensor(BINS) if len(so_far) <= count else torch.tensor([EOS])
    return allowed


def test_constrained_sampling_emits_a_hand_token_then_exactly_n_bins_then_eos():
    model = tiny_model()
    for seed in range(3):
        ids = model.generate(torch.tensor([PROMPT]), unit_sphere_points(), allowed=hand_then_bins(5),
                             max_new_tokens=20, temperature=1.5, eos_token_id=EOS,
                             generator=torch.Generator().manual_seed(seed))
        assert len(ids) == 7
        assert ids[0] in HANDS and all(i in BINS for i in ids[1:6]) and ids[6] == EOS


def test_sampling_is_reproducible_for_a_generator_seed_and_varies_across_seeds():
    model = tiny_model()

    def sample(seed):
        return model.generate_samples(torch.tensor([PROMPT]), unit_sphere_points(), max_new_tokens=10,
                                      eos_token_id=EOS, temperature=1.0, num_samples=2,
                                      generator=torch.Generator().manual_seed(seed))
    assert sample(7) == sample(7)
    assert sample(7) != sample(8)
    assert sample(7)[0] != sample(7)[1]


def test_greedy_batch_of_samples_equals_single_generation_and_stops_each_at_eos():
    model = tiny_model()
    prompt, points = torch.tensor([PROMPT]), unit_sphere_points()
    single = model.generate(prompt, points, max_new_tokens=6, eos_token_id=EOS, allowed=hand_then_bins(2))
    batch = model.generate_samples(prompt, points, max_new_tokens=6, eos_token_id=EOS,
                                   allowed=hand_then_bins(2), num_samples=3)
    assert batch == [single] * 3 and len(single) == 4 and single[-1] == EOS


def test_an_empty_allowed_set_raises_instead_of_emitting_an_arbitrary_token():
    with pytest.raises(ValueError, match="non-empty"):
        tiny_model().generate(torch.tensor([PROMPT]), unit_sphere_points(), max_new_tokens=3, eos_token_id=EOS,
                              allowed=lambda so_far: torch.tensor([], dtype=torch.long))


# ----------------------------------------------------------------------------- training stages
def test_align_stage_trains_encoder_adaptor_and_token_rows_and_instruct_trains_everything():
    model = tiny_model()
    counts = set_trainable(model, "align")
    embeddings = {id(p) for m in (model.lm.get_input_embeddings(), model.lm.get_output_embeddings()) for p in m.parameters()}
    assert counts["lm"] == sum(p.numel() for p in model.lm.parameters() if id(p) in embeddings)
    assert counts["encoder"] > 0 and counts["adaptor"] > 0
    input_ids, attention_mask, labels = answer_batch()
    model(input_ids, attention_mask, unit_sphere_points(batch=2), labels).loss.backward()
    assert all(p.grad is None for p in model.lm.parameters() if id(p) not in embeddings)  # transformer frozen
    assert all(p.grad is not None for p in model.lm.get_output_embeddings().parameters())
    assert all(p.grad is not None for p in model.adaptor.parameters())
    counts = set_trainable(model, "instruct")
    assert counts["lm"] == sum(p.numel() for p in model.lm.parameters())
    with pytest.raises(ValueError, match="unknown training stage"):
        set_trainable(model, "pretrain")


# ----------------------------------------------------------------------------- checkpoints and LMs
def test_save_then_load_reproduces_the_logits_and_replaces_an_existing_checkpoint(tmp_path):
    input_ids, attention_mask, _ = answer_batch()
    points = unit_sphere_points(batch=2)
    tiny_model(seed=1).save(tmp_path / "checkpoint")
    model = tiny_model(seed=2)
    model.save(tmp_path / "checkpoint")  # overwrites the seed-1 checkpoint
    loaded = GraspLLM.load(tmp_path / "checkpoint")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint"]  # no staging folders left
    assert loaded.point_token_id == POINT and loaded.encoder.config == ENCODER
    assert torch.equal(loaded(input_ids, attention_mask, points).logits, model(input_ids, attention_mask, points).logits)


@pytest.mark.parametrize("damage", ["lm/config.json", "point_modules.safetensors", "graspllm.json", "corrupt json"])
def test_loading_an_incomplete_checkpoint_says_what_is_missing(tmp_path, damage):
    tiny_model().save(tmp_path / "checkpoint")
    if damage == "corrupt json":
        (tmp_path / "checkpoint" / "graspllm.json").write_text("{not json")
        match = "corrupt"
    else:
        (tmp_path / "checkpoint" / damage).unlink()
        match = f"{damage} is missing"
    with pytest.raises(ValueError, match=match):
        GraspLLM.load(tmp_path / "checkpoint")


def test_point_modules_that_do_not_fit_the_recorded_config_raise(tmp_path):
    tiny_model().save(tmp_path / "checkpoint")
    metadata_path = tmp_path / "checkpoint" / "graspllm.json"
    metadata = json.loads(metadata_path.read_text())
    metadata["encoder"]["width"] = 64
    metadata_path.write_text(json.dumps(metadata))
    with pytest.raises(ValueError, match="does not hold this encoder"):
        GraspLLM.load(tmp_path / "checkpoint")


def test_load_pretrained_lm_needs_a_config_json(tmp_path):
    with pytest.raises(ValueError, match="config.json is missing"):
        load_pretrained_lm(tmp_path)


def test_load_pretrained_lm_refuses_weights_files_that_are_absent_or_incomplete(tmp_path):
    tiny_lm().save_pretrained(tmp_path / "lm")
    weights = load_file(tmp_path / "lm" / "model.safetensors")
    del weights["lm_head.weight"]
    save_file(weights, tmp_path / "lm" / "model.safetensors", metadata={"format": "pt"})
    with pytest.raises(ValueError, match="lm_head.weight"):  # transformers would re-initialise it and warn
        load_pretrained_lm(tmp_path / "lm")
    (tmp_path / "lm" / "model.safetensors").unlink()
    with pytest.raises(ValueError, match="cannot load a causal LM"):
        load_pretrained_lm(tmp_path / "lm")


def test_create_tiny_lm_is_deterministic_for_a_seed_and_leaves_the_global_rng_alone():
    torch.manual_seed(123)
    state = torch.get_rng_state()
    first, same, other = tiny_lm(seed=0).state_dict(), tiny_lm(seed=0).state_dict(), tiny_lm(seed=1).state_dict()
    assert torch.equal(torch.get_rng_state(), state)
    assert all(torch.equal(first[key], same[key]) for key in first)
    assert not torch.equal(first["model.embed_tokens.weight"], other["model.embed_tokens.weight"])


def test_resizing_for_new_tokens_keeps_the_existing_embedding_rows():
    lm = tiny_lm()
    before = lm.get_input_embeddings().weight.detach().clone()
    assert resize_for_tokenizer(lm, VOCAB + 10)
    assert lm.get_input_embeddings().weight.shape == (VOCAB + 10, 32)
    assert lm.get_output_embeddings().weight.shape == (VOCAB + 10, 32)
    assert torch.equal(lm.get_input_embeddings().weight[:VOCAB], before)
    assert not resize_for_tokenizer(lm, VOCAB)  # a smaller tokenizer never shrinks the matrix


def test_a_saved_encoder_loads_with_its_config_and_refuses_another(tmp_path):
    from llm_frontend.encoder import load_encoder, save_encoder

    torch.manual_seed(3)
    encoder = PointEncoder(ENCODER)
    path = save_encoder(encoder, tmp_path / "enc.safetensors", {"note": "test"})
    loaded = load_encoder(path, ENCODER)
    points = unit_sphere_points(2, 64)
    assert torch.equal(loaded(points), encoder(points))
    with pytest.raises(ValueError, match="the model asks for"):
        load_encoder(path, PointEncoderConfig(num_groups=8, group_size=8, width=32, depth=2, heads=2))
    with pytest.raises(ValueError, match="not found"):
        load_encoder(tmp_path / "missing.safetensors")
