"""The dataset: records -> annotations -> conversations -> Parquet -> `datasets` -> records."""

from __future__ import annotations

import json

import numpy as np
import pytest

from graspopt import hands, objects
from graspopt.dataset import (
    build_dataset, dataset_stats, format_stats, load_conversations, load_records, reverify, split_objects,
    to_dexgraspnet, to_matrices)
from graspopt.dataset.card import read_card_header
from graspopt.dataset.cli import main
from graspopt.record import read_records, record_from_dict, record_to_dict, write_records

HANDS = ["barrett", "panda"]


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """A tiny real build: barrett and panda on a can and a mug, plus one failed record to skip."""
    from graspopt.synthesize import SynthesisConfig, synthesize

    root = tmp_path_factory.mktemp("dataset")
    ids = [objects.make_object("can", 0).object_id, objects.make_object("mug", 0).object_id]
    synthesize(HANDS, ids, 1, 0, root / "build", SynthesisConfig(attempts_per_batch=4, max_batches=3), progress=False)
    records = [record for _, record in read_records(root / "build" / "grasps.jsonl")[0]]
    assert records, "the tiny synthesis found no grasp"
    failed = record_to_dict(records[0])
    failed["id"] += "-failed"
    failed["metrics"]["verification"]["passed"] = False
    grasps = root / "grasps.jsonl"
    write_records(grasps, [*records, record_from_dict(failed)])
    report = build_dataset(grasps, root / "ds", seed=0)
    return {"root": root, "grasps": grasps, "dir": root / "ds", "records": records, "report": report}


def _same(a, b):
    assert (a.hand, a.object, a.record_id, a.source) == (b.hand, b.object, b.record_id, b.source)
    np.testing.assert_array_equal(a.position_m, b.position_m)
    np.testing.assert_array_equal(a.quaternion_wxyz, b.quaternion_wxyz)
    assert a.joints == b.joints and list(a.joints) == list(b.joints)
    assert (a.contacts, a.contact_details, a.metrics, a.provenance) == (b.contacts, b.contact_details, b.metrics, b.provenance)


def test_split_objects_is_by_instance_stratified_and_deterministic():
    pairs = [(f"{c}-s{i}", c) for c, n in (("mug", 5), ("can", 10), ("pan", 2), ("cup", 1), ("box", 3)) for i in range(n)]
    splits = split_objects(pairs, seed=0)
    assert splits == split_objects(list(reversed(pairs)), seed=0)
    assert splits != split_objects(pairs, seed=1)
    assigned = [i for ids in splits.values() for i in ids]
    assert sorted(assigned) == sorted(i for i, _ in pairs)  # every object exactly once
    for category in ("mug", "can", "pan", "box", "cup"):
        assert any(i.startswith(category) for i in splits["train"]), category
    assert "cup-s0" in splits["train"]
    # Cumulative rounding over small categories keeps the totals at 10 % / 10 %.
    assert len(splits["val"]) == round(0.1 * len(pairs)) and len(splits["test"]) == round(0.1 * len(pairs))
    can_counts = [sum(i.startswith("can") for i in splits[s]) for s in ("train", "val", "test")]
    assert can_counts[0] == 8 and can_counts[1] + can_counts[2] == 2


def test_the_mini_layout_splits_80_10_10_over_categories():
    pairs = [(f"c{k:02d}-s{i}", f"c{k:02d}") for k in range(20) for i in range(5)]
    splits = split_objects(pairs, seed=0)
    assert {name: len(ids) for name, ids in splits.items()} == {"train": 80, "val": 10, "test": 10}
    held_out_categories = {i.split("-")[0] for i in splits["val"] + splits["test"]}
    assert len(held_out_categories) == 20  # every category lends one instance to val or test


def test_build_skips_failed_grasps_and_writes_the_layout(built):
    report, folder = built["report"], built["dir"]
    assert report.skipped == {"not verified": 1}
    assert sum(sum(c.values()) for c in report.grasps.values()) == len(built["records"])
    hands_present = sorted({r.hand for r in built["records"]})
    for hand in hands_present:
        assert (folder / "grasps" / hand / "train-00000-of-00001.parquet").is_file()
        assert not list((folder / "grasps" / hand).glob("val-*")), "the tiny build has no val object"
    for name in ("splits/train.txt", "splits/val.txt", "splits/test.txt", "objects.jsonl", "README.md"):
        assert (folder / name).is_file(), name
    entries = [json.loads(line) for line in (folder / "objects.jsonl").read_text().splitlines()]
    assert {e["id"] for e in entries} == {r.object.id for r in built["records"]}
    assert all(set(e) >= {"id", "category", "seed", "part_names", "extent_m", "mass_kg"} for e in entries)


def test_parquet_round_trip_gives_the_input_records(built):
    loaded = {r.record_id: r for r in load_records(built["dir"])}
    assert sorted(loaded) == sorted(r.record_id for r in built["records"])
    for record in built["records"]:
        _same(loaded[record.record_id], record)
    hand = built["records"][0].hand
    assert all(r.hand == hand for r in load_records(built["dir"], hand=hand, split="train"))


def test_annotation_columns_hold_the_annotators_text(built):
    from graspopt.annotate import annotate, describe_detailed, describe_general
    from graspopt.dataset.tables import load_grasp_rows

    records = {r.record_id: r for r in built["records"]}
    for row in load_grasp_rows(built["dir"]):
        annotation = annotate(records[row["record_id"]], row["category"])
        assert row["detailed_annotation"] == describe_detailed(annotation) != ""
        assert row["general_annotation"] == describe_general(annotation)
        assert json.loads(row["contacts_json"]) == records[row["record_id"]].contacts


def test_datasets_loads_every_hand_config_and_the_conversations(built):
    import datasets

    folder = built["dir"]
    header = read_card_header(folder / "README.md")
    for config in header["configs"]:
        files = {item["split"]: str(folder / item["path"]) for item in config["data_files"]}
        loaded = datasets.load_dataset("parquet", data_files=files, cache_dir=str(built["root"] / "hf"))
        assert set(loaded) == set(files) and "train" in files
        if config["config_name"] != "conversations":
            rows = [row for split in loaded.values() for row in split.to_list()]
            ours = {r.record_id: r for r in built["records"] if r.hand == config["config_name"]}
            assert sorted(row["record_id"] for row in rows) == sorted(ours)
            spec = hands.load_hand_spec(config["config_name"])
            for row in rows:
                assert row["joint_names"] == list(spec.joint_names)
                assert row["joints"] == [ours[row["record_id"]].joints[n] for n in spec.joint_names]
        else:
            assert loaded["train"].num_rows == len(load_conversations(folder, "train")) > 0
            assert loaded["train"].features["grasp_ids"].feature.dtype == "string"


def test_card_header_lists_every_hand_config_and_the_conventions(built):
    header = read_card_header(built["dir"] / "README.md")
    names = [c["config_name"] for c in header["configs"]]
    assert names == sorted({r.hand for r in built["records"]}) + ["conversations"]
    assert header["license"] == "cc-by-4.0" and header["task_categories"] == ["robotics"]
    text = (built["dir"] / "README.md").read_text()
    from graspopt.protocols import PROTOCOLS

    assert PROTOCOLS["lift"].description in text and "wxyz" in text
    for hand in names[:-1]:
        assert all(name in text for name in hands.load_hand_spec(hand).joint_names)


def test_no_object_is_in_two_splits(built):
    folder = built["dir"]
    split_files = {s: set((folder / "splits" / f"{s}.txt").read_text().split()) for s in ("train", "val", "test")}
    assert not (split_files["train"] & split_files["val"] or split_files["train"] & split_files["test"]
                or split_files["val"] & split_files["test"])
    for split, ids in split_files.items():
        assert {r.object.id for r in load_records(folder, split=split)} <= ids
        assert {c["object_id"] for c in load_conversations(folder, split)} <= ids


def test_rebuild_gives_the_same_rows_and_files(built, tmp_path):
    again = build_dataset(built["grasps"], tmp_path / "ds", seed=0)
    assert again.files == built["report"].files
    for name in again.files:
        if name.endswith(".parquet") or name.endswith(".jsonl") or name.endswith(".txt"):
            assert (tmp_path / "ds" / name).read_bytes() == (built["dir"] / name).read_bytes(), name


def test_stats_prints_the_counts(built, capsys):
    stats = dataset_stats(built["dir"])
    assert stats["grasps"] == len(built["records"])
    assert stats["hands"] == len({r.hand for r in built["records"]})
    assert stats["conversations"] == sum(built["report"].conversations.values())
    assert main(["stats", "--dataset", str(built["dir"])]) == 0
    out = capsys.readouterr().out
    assert format_stats(stats) in out and f"| {stats['hands']} | {stats['objects']} |" in out


def test_reverify_reproduces_the_stored_results(built, capsys):
    result = reverify(built["dir"], 2, seed=0)
    assert result["checked"] == min(2, len(built["records"])) and result["mismatches"] == []
    assert main(["stats", "--dataset", str(built["dir"]), "--reverify", "1", "--seed", "3"]) == 0
    assert "reproduce their stored result" in capsys.readouterr().out


def test_reverify_also_reruns_the_further_protocols_a_grasp_passed(built, tmp_path):
    from graspopt.scenecache import get_scene_cache

    record = built["records"][0]
    bench = get_scene_cache(record.hand, record.object)
    truth = bench.verifier("dexgraspbench").verify(record.X_OH(), bench.spec.joint_vector(record.joints)).passed
    claimed = record_to_dict(record)  # as synthesis with also_protocols stores it, but claiming the opposite
    claimed["metrics"]["also_verified"] = {"dexgraspbench": {"protocol": "dexgraspbench", "passed": not truth}}
    write_records(tmp_path / "grasps.jsonl", [record_from_dict(claimed)])
    build_dataset(tmp_path / "grasps.jsonl", tmp_path / "ds", seed=0)
    result = reverify(tmp_path / "ds", 1, seed=0)
    assert result["checked"] == 1 and result["reproduced"] == 0
    assert [(m["record_id"], m["protocol"], m["stored"], m["now"]) for m in result["mismatches"]] == [
        (record.record_id, "dexgraspbench", not truth, truth)]  # lift reproduced; the further claim did not


def test_converters_give_X_OH_matrices_and_dexgraspnet_dicts(built, tmp_path):
    records = load_records(built["dir"])
    matrices = to_matrices(records)
    assert matrices.shape == (len(records), 4, 4)
    for matrix, record in zip(matrices, records):
        np.testing.assert_allclose(matrix, record.X_OH().GetAsMatrix4(), atol=1e-12)
    hand = records[0].hand
    spec = hands.load_hand_spec(hand)
    mine = [r for r in records if r.hand == hand]
    grasps = to_dexgraspnet(mine, spec)
    from pydrake.math import RollPitchYaw

    for grasp, record in zip(grasps, mine):
        assert set(grasp["qpos"]) == set(spec.joint_names) | {"WRJTx", "WRJTy", "WRJTz", "WRJRx", "WRJRy", "WRJRz"}
        assert grasp["scale"] == 1.0 and grasp["object_code"] == record.object.id
        rpy = RollPitchYaw(record.X_OH().rotation()).vector()  # Drake: R = Rz(yaw) Ry(pitch) Rx(roll)
        np.testing.assert_allclose([grasp["qpos"][k] for k in ("WRJRx", "WRJRy", "WRJRz")], rpy, atol=1e-9)
    for kind in ("matrix", "dexgraspnet"):
        out = tmp_path / f"{kind}.npy"
        assert main(["export", "--format", kind, "--dataset", str(built["dir"]), "--hand", hand, "--out", str(out)]) == 0
        array = np.load(out, allow_pickle=kind == "dexgraspnet")
        assert len(array) == len(mine)


def test_user_errors_exit_2_with_one_line(built, tmp_path, capsys):
    cases = [
        ["build", "--grasps", str(tmp_path / "missing.jsonl"), "--out", str(tmp_path / "x")],
        ["build", "--config", str(tmp_path / "missing.yaml")],
        ["export", "--format", "matrix", "--dataset", str(built["dir"]), "--hand", "nohand", "--out", str(tmp_path / "a.npy")],
        ["stats", "--dataset", str(tmp_path / "nothing")],
    ]
    for argv in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip()
        assert err.startswith("error: ") and "\n" not in err, err


def test_a_negative_reverify_count_is_one_clear_line(built, capsys):
    with pytest.raises(ValueError, match="non-negative integer, got -3"):
        reverify(built["dir"], -3)
    assert main(["stats", "--dataset", str(built["dir"]), "--reverify", "-3"]) == 2  # refused while parsing
    errors = [line for line in capsys.readouterr().err.splitlines() if "error:" in line]
    assert errors == ["python -m graspopt.dataset stats: error: argument --reverify: must be an integer >= 0, got -3"]


def test_val_and_test_objects_get_their_own_shards_and_conversations(built, tmp_path):
    # Ten can instances (one real grasp copied onto can seeds 1-9: the build does not re-verify)
    # make the stratified split put one can in val and one in test.
    source = next(r for r in built["records"] if r.object.id.startswith("can"))
    copies = [source.with_updates(object=source.object.__class__(id=objects.make_object("can", s).object_id),
                                  record_id=f"{source.record_id}-copy{s}") for s in range(1, 10)]
    grasps = tmp_path / "grasps.jsonl"
    write_records(grasps, [*built["records"], *copies])
    report = build_dataset(grasps, tmp_path / "ds", seed=0)
    assert report.grasps[source.hand]["val"] == 1 and report.grasps[source.hand]["test"] == 1
    for split in ("val", "test"):
        (object_id,) = (tmp_path / "ds" / "splits" / f"{split}.txt").read_text().split()
        assert [r.object.id for r in load_records(tmp_path / "ds", source.hand, split)] == [object_id]
        conversations = load_conversations(tmp_path / "ds", split)
        assert conversations and {c["object_id"] for c in conversations} == {object_id}
        assert {c["heldout_phrasing"] for c in conversations} == ({False, True} if split == "test" else {False})
    header = read_card_header(tmp_path / "ds" / "README.md")
    config = next(c for c in header["configs"] if c["config_name"] == source.hand)
    assert [item["split"] for item in config["data_files"]] == ["train", "val", "test"]
    import datasets

    files = {item["split"]: str(tmp_path / "ds" / item["path"]) for item in config["data_files"]}
    loaded = datasets.load_dataset("parquet", data_files=files, cache_dir=str(tmp_path / "hf"))
    assert {split: loaded[split].num_rows for split in files} == report.grasps[source.hand]
