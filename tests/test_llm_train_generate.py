"""Training and generation end to end on a few objects of the shipped mini dataset (tiny sizes).

The model is far too small and briefly trained to grasp well; these tests pin the mechanics:
loss goes down, a stopped run resumes to the same weights, and generation returns complete,
valid grasps for the requested hand that the Drake post-solver can refine and verify.
"""

import json
from pathlib import Path

import numpy as np
import pytest
import torch

import graspopt  # noqa: F401
from graspopt import hands, objects
from graspopt.record import read_records, validate_record
from llm_frontend import generate, train
from llm_frontend.bundle import BundleError, load_bundle
from llm_frontend.best_of_n import NOT_TRIED
from llm_frontend.generate import GenerateError, GenerateRequest, propose
from llm_frontend.pointcloud import cloud_from_object

DATASET = str(Path(__file__).resolve().parents[1] / "data" / "multigraspset_mini")
OBJECTS = ("mug-s1-b4014007", "can-s0-d4bcc473", "mug-s0-188d427e")  # two train objects, one val object


def tiny_config(out, **changes):
    values = dict(
        dataset=DATASET, out=str(out), object_ids=OBJECTS, num_points=128, batch_size=4, max_length=256,
        tiny={"hidden_size": 32, "num_layers": 2, "num_heads": 2, "intermediate_size": 64, "vocab_size": 600},
        encoder={"num_groups": 8, "group_size": 8, "width": 32, "depth": 1, "heads": 2},
        stages=[{"name": "align", "epochs": 1, "learning_rate": 3e-3, "types": ["single_round"]},
                {"name": "instruct", "epochs": 1, "learning_rate": 3e-3}],
        max_steps=12, checkpoint_every=5, warmup_steps=2, val_examples=16)
    values.update(changes)
    return train.config_from_dict(values)


def weights(model):
    return {k: v.clone() for k, v in model.state_dict().items()}


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny_run")
    metrics = train.train(tiny_config(out), progress=False)
    return out, metrics


def test_training_writes_a_loadable_bundle_and_lowers_the_loss(trained):
    out, metrics = trained
    bundle = load_bundle(out / "model")
    assert set(bundle.hands) == {"allegro", "barrett", "jaco", "panda", "shadow"}
    assert metrics["instruct"]["val_bins"] > 0 and np.isfinite(metrics["instruct"]["val_loss"])
    log = [json.loads(line) for line in (out / "train_log.jsonl").read_text().splitlines()]
    losses = [entry["loss"] for entry in log if "loss" in entry]
    assert losses[-1] < losses[0]


def test_a_stopped_run_resumes_to_the_same_weights(trained, tmp_path, monkeypatch):
    out, _ = trained
    reference = weights(load_bundle(out / "model").model)
    import llm_frontend.data as data

    real_collate, calls = data.collate, {"n": 0}

    def interrupted(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 8:  # in the middle of the align stage, after its step-5 checkpoint
            raise KeyboardInterrupt
        return real_collate(*args, **kwargs)

    monkeypatch.setattr(data, "collate", interrupted)
    with pytest.raises(KeyboardInterrupt):
        train.train(tiny_config(tmp_path), progress=False)
    monkeypatch.setattr(data, "collate", real_collate)
    assert not (tmp_path / "model").exists() and (tmp_path / "checkpoint" / "state.pt").is_file()
    train.train(tiny_config(tmp_path), progress=False)
    resumed = weights(load_bundle(tmp_path / "model").model)
    assert resumed.keys() == reference.keys()
    assert all(torch.equal(resumed[k], reference[k]) for k in reference)


def test_a_run_folder_refuses_another_configuration(trained):
    out, _ = trained
    (out / "checkpoint").mkdir(exist_ok=True)
    with pytest.raises(ValueError, match="another configuration"):
        train.train(tiny_config(out, seed=1), progress=False)


def test_a_pretrained_frozen_encoder_and_partial_views_train_in_the_cloud_frame(tmp_path):
    from llm_frontend.encoder import PointEncoder, PointEncoderConfig, save_encoder

    torch.manual_seed(7)
    init = PointEncoder(PointEncoderConfig(num_groups=8, group_size=8, width=32, depth=1, heads=2))
    path = save_encoder(init, tmp_path / "enc.safetensors")
    config = tiny_config(tmp_path / "run", object_ids=OBJECTS[:1] + OBJECTS[2:], encoder_init=str(path),
                         encoder_lr_scale=0.0, partial_view_probability=0.5, partial_views=2, max_steps=4)
    metrics = train.train(config, progress=False)
    bundle = load_bundle(tmp_path / "run" / "model")
    assert bundle.codec.position_frame == "cloud"
    assert json.loads((tmp_path / "run" / "model" / "codec.json").read_text())["version"] == 2
    assert all(torch.equal(v, init.state_dict()[k]) for k, v in bundle.model.encoder.state_dict().items())
    assert np.isfinite(metrics["instruct"]["partial_val_loss"])


def test_a_one_hand_model_learns_only_that_hand(tmp_path):
    config = tiny_config(tmp_path / "run", hands=("barrett",), max_steps=3)
    corpus = train.prepare_corpus(config, progress=False)
    assert set(corpus.specs) == {"barrett"}
    assert all(not row.get("hand") or row["hand"].split(",") == ["barrett"] * len(row["hand"].split(","))
               for split_rows in corpus.rows.values() for row in split_rows)
    assert any(row.get("hand") == "barrett" for row in corpus.rows["train"])
    train.train(config, progress=False)
    assert list(load_bundle(tmp_path / "run" / "model").hands) == ["barrett"]
    with pytest.raises(ValueError, match="no grasps of the hands"):
        train.prepare_corpus(tiny_config(tmp_path / "other", hands=("tesla",)), progress=False)


def test_ablation_layouts_drop_the_scale_and_hand_tokens_and_change_the_bins(tmp_path, mug):
    from graspopt.record import ObjectRef
    from llm_frontend import tokenizer as tok

    config = tiny_config(tmp_path / "run", num_bins=64, scale_token=False, hand_token=False, max_steps=None,
                         stages=[{"name": "instruct", "epochs": 1, "learning_rate": 3e-3, "steps": 3}])
    corpus = train.prepare_corpus(config, progress=False)
    examples = train.stage_examples(config, corpus, "train", ("single_round",))
    ids = corpus.ids
    assert len(ids.bins) == corpus.codec.num_bins == 64 and not ids.uses_scale and not ids.uses_hand
    seen = {t for e in examples for t in e.input_ids}
    assert not seen & set(ids.scales) and not seen & set(ids.hands.values()) and seen & set(ids.bins)
    metrics = train.train(config, progress=False)
    assert metrics["instruct"]["steps"] == 3  # the stage's steps, not its epochs
    bundle = load_bundle(tmp_path / "run" / "model")
    assert (bundle.codec.num_bins, bundle.ids.uses_scale, bundle.ids.uses_hand) == (64, False, False)
    prompt = tok.encode_prompt("grasp the mug with the barrett hand", bundle.tokenizer, bundle.ids, 0.05)
    assert not set(prompt) & set(bundle.ids.scales)
    cloud = cloud_from_object(mug, bundle.num_points, 0)
    records = propose(bundle, cloud, GenerateRequest("grasp the mug", hand="barrett", num=2, temperature=1.0,
                                                     seed=1), ObjectRef(id=mug.object_id))
    assert [r.hand for r in records] == ["barrett", "barrett"]
    assert all(len(r.provenance["bins"]) == bundle.codec.num_values("barrett") for r in records)
    with pytest.raises(GenerateError, match="name the hand"):  # no hand token: the hand must be named
        propose(bundle, cloud, GenerateRequest("grasp the mug", num=1), ObjectRef(id=mug.object_id))


def test_a_grasp_centre_run_bins_each_example_at_its_hands_contact_centroid(tmp_path):
    from graspopt.dataset import load_records
    from llm_frontend.codec import grasp_centre_offsets

    config = tiny_config(tmp_path / "run", position_anchor="grasp_centre")
    corpus = train.prepare_corpus(config, progress=False)
    fitted_on = [r for r in load_records(DATASET, split="train") if r.object.id in OBJECTS]
    assert corpus.codec.anchors == grasp_centre_offsets(fitted_on)  # fitted on the run's training grasps
    example = next(e for e in train.stage_examples(config, corpus, "train", ("single_round",)) if e.grasps)
    hand, values = example.grasps[0]
    row = next(row for row in corpus.rows["train"] if row["id"] == example.conversation_id)
    record = corpus.records[row["grasp_ids"][0]]
    centre = record.X_OH().multiply(np.asarray(corpus.codec.anchor(hand)))
    assert np.allclose(values[:3], centre)  # the first three values place the anchor, not the wrist
    bins = [corpus.ids.bin_of(t) for t in example.input_ids if corpus.ids.bin_of(t) is not None]
    decoded = corpus.codec.decode(hand, bins[:corpus.codec.num_values(hand)], corpus.specs[hand], record.object,
                                  corpus.clouds[example.object_id].frame)
    assert np.linalg.norm(decoded.position_m - record.position_m) < 0.004  # the tokens decode to the wrist
    with pytest.raises(ValueError, match="position_anchor must be"):
        tiny_config(tmp_path / "bad", position_anchor="palm")


def test_unknown_config_keys_are_named():
    with pytest.raises(ValueError, match=r"training config: unknown keys \['learning_rate'\]"):
        train.config_from_dict({"learning_rate": 1e-3})


@pytest.fixture(scope="module")
def bundle(trained):
    return load_bundle(trained[0] / "model")


@pytest.fixture(scope="module")
def mug():
    from graspopt.objects import load_object

    return load_object("mug-s0-188d427e")


def test_proposals_are_complete_valid_grasps_for_the_requested_hand(bundle, mug):
    from graspopt.record import ObjectRef
    from llm_frontend.instruction import parse_instruction

    cloud = cloud_from_object(mug, bundle.num_points, 0)
    text = "use the Allegro hand to grasp the mug by its handle with thumb and index finger"
    specs = {h: hands.load_hand_spec(h) for h in bundle.hands}
    parsed = parse_instruction(text, hands=specs, part_names=mug.part_names, category=mug.category)
    records = propose(bundle, cloud, GenerateRequest(text, num=3, temperature=1.0, seed=4),
                      ObjectRef(id=mug.object_id), parsed)
    assert len(records) == 3 and {r.hand for r in records} == {"allegro"}
    for record in records:
        validate_record(record, specs["allegro"])
        assert record.contacts == {"thumb": "handle", "index": "handle"}
        assert len(record.provenance["bins"]) == bundle.codec.num_values("allegro")
    again = propose(bundle, cloud, GenerateRequest(text, num=3, temperature=1.0, seed=4),
                    ObjectRef(id=mug.object_id), parsed)
    assert [r.provenance["bins"] for r in again] == [r.provenance["bins"] for r in records]  # seeded


def test_cli_refines_and_verifies_and_writes_jsonl(trained, tmp_path, capsys):
    out = tmp_path / "grasps.jsonl"
    torch.set_num_threads(2)  # generate decodes on one thread by default (--threads)
    code = generate.main(["--model", str(trained[0] / "model"), "--object", "mug-s0-188d427e",
                          "--instruction", "Grasp the mug with the Barrett hand.", "--refine", "--num", "1",
                          "--temperature", "0", "--fallback", "none", "--out", str(out), "--quiet"])
    assert code == 0
    (record,), errors = read_records(out)
    assert not errors and record[1].hand == "barrett"
    metrics = record[1].metrics
    assert "refine" in metrics and "verification" in metrics and "penetration_cm" in metrics
    assert "best-of-1 (lazy): 1 of 1 proposals tried in rank order, 1 refined" in capsys.readouterr().out
    assert torch.get_num_threads() == 1


def test_cli_by_default_is_best_of_8_with_the_verified_grasp_first(trained, tmp_path, capsys):
    out = tmp_path / "grasps.jsonl"
    code = generate.main(["--model", str(trained[0] / "model"), "--object", "mug-s0-188d427e",
                          "--instruction", "Grasp the mug with the Barrett hand.", "--refine", "--out", str(out),
                          "--fallback", "none", "--quiet"])
    assert code == 0
    records, errors = read_records(out)
    assert not errors and len(records) == 8
    metrics = [r.metrics for _, r in records]
    passed = [m.get("verification", {}).get("passed") for m in metrics]
    assert passed.count(True) <= 1 and True not in passed[1:]  # verification stops at the first pass
    assert all("verification" not in m for m in metrics if not m.get("refine", {}).get("success"))
    untried = [m for m in metrics if m["best_of_n"]["outcome"] == NOT_TRIED]
    assert all("refine" not in m for m in untried) and (passed[0] or not untried)  # lazy: untried only after a pass
    text = capsys.readouterr().out
    assert "best-of-8 (lazy)" in text and (("passed:" in text) if passed[0] else ("NONE VERIFIED" in text))
    assert text.count(NOT_TRIED) == len(untried)
    # One worker takes the same proposals (the default works ahead on min(2, cores) forked
    # processes). Their outcomes are not compared: SNOPT's projection is not reproducible bit for
    # bit across a process's history (test_llm_comparison checks the order logic with stand-ins).
    one = tmp_path / "one.jsonl"
    assert generate.main(["--model", str(trained[0] / "model"), "--object", "mug-s0-188d427e", "--workers", "1",
                          "--instruction", "Grasp the mug with the Barrett hand.", "--refine", "--out", str(one),
                          "--fallback", "none", "--quiet"]) == 0
    proposals = {(r["id"], str(r["provenance"]["bins"])) for r in map(json.loads, out.read_text().splitlines())}
    single = [json.loads(line) for line in one.read_text().splitlines()]
    assert {(r["id"], str(r["provenance"]["bins"])) for r in single} == proposals
    passed = [r["metrics"].get("verification", {}).get("passed") for r in single]
    assert True not in passed[1:] and "best-of-8 (lazy)" in capsys.readouterr().out


def test_cli_refine_all_order_refines_every_proposal(trained, tmp_path, capsys):
    out = tmp_path / "grasps.jsonl"
    code = generate.main(["--model", str(trained[0] / "model"), "--object", "mug-s0-188d427e", "--num", "3",
                          "--instruction", "Grasp the mug with the Barrett hand.", "--refine", "--order", "refine_all",
                          "--out", str(out), "--quiet"])
    assert code == 0
    records, errors = read_records(out)
    assert not errors and len(records) == 3 and all("refine" in r.metrics for _, r in records)
    assert "best-of-3: " in capsys.readouterr().out


@pytest.mark.parametrize("arguments, message", [
    (["--instruction", "grasp the mug with the Shadow hand", "--hand", "panda"], "contradicts"),
    (["--instruction", "   "], "instruction is empty"),
    (["--instruction", "grasp it with the Allegro hand", "--num", "3", "--temperature", "0"], "temperature > 0"),
    (["--instruction", "grasp the mug by its blade with the Allegro hand"], "the mug has no part 'blade'"),
    (["--instruction", "grasp the mug with the Allegro hand", "--refine", "--fallback-dataset", "models"],
     "not a Multi-GraspSet folder"),
    (["--instruction", "grasp the mug with the Allegro hand", "--points", "cloud.npy"], "not both"),
    (["--instruction", "grasp the mug but do not use the Allegro hand"], "says not to use the allegro hand"),
])
def test_cli_mistakes_exit_2_with_a_reason(trained, capsys, arguments, message):
    code = generate.main(["--model", str(trained[0] / "model"), "--object", "mug-s0-188d427e", *arguments])
    err = capsys.readouterr().err
    assert code == 2 and message in err


def test_missing_model_folder_and_point_clouds_without_a_mesh(tmp_path, capsys):
    assert generate.main(["--model", str(tmp_path / "none"), "--object", "mug", "--instruction", "grasp it"]) == 2
    assert "model folder not found" in capsys.readouterr().err
    cloud = tmp_path / "cloud.npy"
    np.save(cloud, np.random.default_rng(0).normal(size=(100, 3)) * 0.03)
    assert generate.main(["--model", str(tmp_path), "--points", str(cloud), "--instruction", "grasp", "--refine"]) == 2
    assert "need the object's mesh" in capsys.readouterr().err
    with pytest.raises(BundleError, match="bundle.json is missing"):
        load_bundle(tmp_path)


def test_evaluation_scores_every_sampled_request_before_and_after_refinement(bundle):
    from llm_frontend.evaluate import evaluate, table

    results = evaluate(bundle, DATASET, "val", per_cell=1, seed=0, refine=True, progress=False, hands_filter=["panda"])
    assert [r["level"] for r in results] == ["low", "mid"]  # the Panda has no high-level instructions
    for result in results:
        assert result["hand"] == "panda" and result["raw"]["cd_cm"] > 0 and np.isfinite(result["raw"]["pen_cm"])
        assert "refined" in result or "refine_error" in result
    assert "| all | 2 |" in table(results, "raw", "hand")


def test_each_printed_line_says_what_best_of_n_did_with_the_grasp():
    from llm_frontend.generate import describe_result

    pose = {"X_OH": {"position_m": [0.1, 0.0, 0.2]}, "hand": "panda"}
    lines = [describe_result({"id": "a", **pose, "metrics": {"best_of_n": {"outcome": NOT_TRIED}}}),
             describe_result({"id": "b", **pose, "metrics": {"refine": {"success": False, "reason": "far"}}}),
             describe_result({"id": "c", **pose, "metrics": {"refine": {"success": True},
                                                             "verification": {"passed": True}}}, "lift")]
    assert lines[0].endswith("not tried (an earlier one verified)")
    assert lines[1].endswith("refinement failed (far); not verified") and lines[2].endswith("refined, lift: pass")


def test_a_failed_verification_prints_its_reason():
    from llm_frontend.generate import describe_result

    data = {"id": "d", "X_OH": {"position_m": [0.1, 0.0, 0.2]}, "hand": "panda",
            "metrics": {"refine": {"success": True},
                        "verification": {"passed": False, "reason": "slipped during lift (1.6 cm, 33 deg)"}}}
    assert describe_result(data, "lift").endswith("refined, lift: fail (slipped during lift (1.6 cm, 33 deg))")


def test_an_unknown_hand_flag_is_named_unknown_before_any_contradiction():
    from types import SimpleNamespace

    from llm_frontend.generate import GenerateError, GenerateRequest, choose_hand

    bundle = SimpleNamespace(hands=["allegro", "panda"], ids=SimpleNamespace(uses_hand=True))
    with pytest.raises(GenerateError, match="did you mean panda\\? the model was not trained for hand 'Panda'"):
        choose_hand(bundle, GenerateRequest("x", hand="Panda"), "panda")
    with pytest.raises(GenerateError, match="not trained for hand 'robotiq'; it knows allegro, panda"):
        choose_hand(bundle, GenerateRequest("x", hand="robotiq"), "allegro")
    with pytest.raises(GenerateError, match="contradicts the instruction"):
        choose_hand(bundle, GenerateRequest("x", hand="panda"), "allegro")


@pytest.mark.parametrize("flag", ["Allegro", "robotiq"])
def test_an_unknown_hand_flag_with_named_fingers_is_one_error_line(flag, capsys):
    code = generate.main(["--instruction", "grasp the mug with thumb and index finger", "--hand", flag,
                          "--object", "mug", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and f"the model was not trained for hand '{flag}'" in err and len(err.strip().splitlines()) == 1


def test_a_relative_mesh_path_is_recorded_absolute_with_its_content_hash(tmp_path, monkeypatch):
    from graspopt.objects import export_object
    from llm_frontend.generate import load_target

    export_object(objects.make_object("can", 0), tmp_path / "here" / "my_can")
    monkeypatch.chdir(tmp_path / "here")
    _, _, ref, _, _ = load_target("can", None, None)  # a library category, by name
    assert ref.path is None and ref.id == objects.make_object("can", 0).object_id
    _, _, ref, _, _ = load_target("./my_can", None, None)  # the exported folder, by a relative path
    assert ref.path == str(tmp_path / "here" / "my_can") and ref.sha256
    monkeypatch.chdir(tmp_path)
    assert ref.load().object_id == objects.make_object("can", 0).object_id  # from another folder too


@pytest.mark.parametrize("target", ["can", "folder"])
def test_scale_on_a_library_object_or_an_exported_folder_is_refused_not_ignored(target, tmp_path):
    from graspopt.objects import export_object
    from llm_frontend.generate import GenerateError, load_target

    if target == "folder":
        export_object(objects.make_object("can", 0), tmp_path / "can")
        target = str(tmp_path / "can")
    with pytest.raises(GenerateError, match="--scale applies to a mesh file or a point cloud"):
        load_target(target, None, 0.001)


def test_a_mesh_generate_cannot_read_as_it_is_says_how_to_import_and_repair_it(tmp_path, capsys):
    from llm_frontend import generate

    (tmp_path / "open.obj").write_text((Path(__file__).parent / "fixtures" / "meshes" / "open_box.obj").read_text())
    code = generate.main(["--instruction", "grasp the object with the Barrett hand", "--object",
                          str(tmp_path / "open.obj"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "import it first: python -m graspopt.objects --import" in err and "--repair" in err


def test_an_instruction_not_read_at_all_points_to_the_flag_that_answers_it_anyway(capsys):
    from llm_frontend import generate

    code = generate.main(["--instruction", "Saisis la tasse par l'anse avec la main Allegro", "--object", "mug",
                          "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "only the hand was understood" in err and "pass --allow-unrecognised" in err


def test_the_synthesis_fallback_offers_lifted_grasps_on_the_instructed_part_with_the_request_on_them():
    from llm_frontend.generate import synthesis_fallback
    from llm_frontend.instruction import parse_instruction

    can = objects.make_object("can", 0)
    specs = {name: hands.load_hand_spec(name) for name in hands.list_hands()}
    parsed = parse_instruction("Barrett: hold the can by its body, keep off the lid", hands=specs,
                               part_names=can.part_names, category=can.category)
    offered = synthesis_fallback("barrett", can.object_id, parsed, seed=0, attempts=2)()
    assert offered, "two Barrett attempts on the can's body keep at least one grasp"
    for record in offered:
        assert record.record_id.startswith("synthesis-barrett-0-") and record.metrics["verification"]["passed"]
        assert {detail["part"] for detail in record.contact_details} == {"body"}  # as synthesis measured it
        assert record.instruction_target.part == "body" and record.instruction_target.excluded_parts == ("lid",)


def test_the_synthesis_fallback_says_it_cannot_scale_a_mesh_instead_of_failing_the_request():
    from types import SimpleNamespace

    from llm_frontend.best_of_n import FallbackUnavailable
    from llm_frontend.generate import command_line_fallback

    args = SimpleNamespace(fallback="synthesis", scale=0.001, object="/data/mug_mm.obj", seed=0)
    offer = command_line_fallback(args, None, None, "panda", None, None)
    with pytest.raises(FallbackUnavailable, match="without --scale .* import it first: python -m graspopt.objects"):
        offer()


def test_results_come_best_first():
    from llm_frontend.generate import best_first

    results = [{"id": "fail", "metrics": {"verification": {"passed": False}, "penetration_cm": 0.0}},
               {"id": "deep", "metrics": {"verification": {"passed": True}, "penetration_cm": 0.09}},
               {"id": "pass", "metrics": {"verification": {"passed": True}, "penetration_cm": 0.01}},
               {"id": "raw"}]
    assert [r["id"] for r in best_first(results)] == ["pass", "deep", "fail", "raw"]


@pytest.fixture(scope="module")
def pretrained_folder(tmp_path_factory):
    """A stand-in for a downloaded LM folder (config, weights, its own tokenizer without any of
    the front end's special tokens)."""
    from tokenizers import Tokenizer, models, pre_tokenizers, trainers
    from transformers import PreTrainedTokenizerFast

    from llm_frontend.model import create_tiny_lm

    folder = tmp_path_factory.mktemp("pretrained_lm")
    core = Tokenizer(models.BPE(unk_token="<unk>"))
    core.pre_tokenizer = pre_tokenizers.ByteLevel(add_prefix_space=False)
    core.train_from_iterator(["the quick brown fox grasps the mug by its handle"] * 20,
                             trainers.BpeTrainer(vocab_size=300, special_tokens=["<unk>", "<s>", "</s>"],
                                                 initial_alphabet=pre_tokenizers.ByteLevel.alphabet()))
    tokenizer = PreTrainedTokenizerFast(tokenizer_object=core, bos_token="<s>", eos_token="</s>", unk_token="<unk>")
    lm = create_tiny_lm(len(tokenizer), hidden_size=32, num_layers=1, num_heads=2, intermediate_size=64, seed=5,
                        bos_token_id=tokenizer.bos_token_id, eos_token_id=tokenizer.eos_token_id)
    lm.save_pretrained(folder)
    tokenizer.save_pretrained(folder)
    return folder, len(tokenizer)


def test_a_local_pretrained_lm_folder_gets_the_special_tokens_and_trains(pretrained_folder, tmp_path, mug):
    from graspopt.record import ObjectRef

    folder, vocabulary = pretrained_folder
    config = tiny_config(tmp_path, lm=str(folder), max_steps=3)
    train.train(config, progress=False)
    bundle = load_bundle(tmp_path / "model")
    assert len(bundle.tokenizer) > vocabulary + 384  # hands, scales, bins and the point token added
    assert bundle.model.lm.get_input_embeddings().num_embeddings >= len(bundle.tokenizer)
    cloud = cloud_from_object(mug, bundle.num_points, 0)
    (record,) = propose(bundle, cloud, GenerateRequest("grasp the mug", hand="jaco"), ObjectRef(id=mug.object_id))
    validate_record(record, hands.load_hand_spec("jaco"))


def test_a_folder_that_is_not_a_model_is_refused_by_the_cli(tmp_path, capsys):
    assert train.main(["--lm", str(tmp_path), "--out", str(tmp_path / "run"), "--quiet"]) == 2
    assert "no config.json" in capsys.readouterr().err


def test_quiet_silences_the_weight_loading_bar_too_and_only_while_loading(trained, capsys):
    import transformers.utils.logging as transformers_logging

    argv = ["--model", str(trained[0] / "model"), "--object", "mug-s0-188d427e", "--num", "1",
            "--instruction", "Grasp the mug with the Barrett hand."]
    assert generate.main([*argv, "--quiet"]) == 0
    assert "Loading weights" not in capsys.readouterr().err
    assert transformers_logging.is_progress_bar_enabled()  # the process-wide switch is restored
    assert generate.main(argv) == 0
    assert "Loading weights" in capsys.readouterr().err


def test_a_missing_mesh_or_bad_cloud_is_reported_before_the_model_loads(trained, tmp_path, capsys, monkeypatch):
    def never(*args, **kwargs):
        raise AssertionError("the model was loaded before the object was checked")

    monkeypatch.setattr("llm_frontend.bundle.load_bundle", never)
    model = str(trained[0] / "model")
    assert generate.main(["--model", model, "--object", str(tmp_path / "none.obj"), "--instruction", "grasp it"]) == 2
    assert "does not exist" in capsys.readouterr().err
    (tmp_path / "empty.xyz").write_text("")
    assert generate.main(["--model", model, "--points", str(tmp_path / "empty.xyz"), "--instruction", "grasp it"]) == 2
    assert "is empty" in capsys.readouterr().err
