"""The grasp program and `graspopt.synthesize`: verified grasps, resumable shards, same seeds same grasps."""

import json

import numpy as np
import pytest

import graspopt  # noqa: F401
from graspopt import objects
from graspopt.record import read_records
from graspopt.synthesis import GraspProgram, HandPose, ProgramFailure, approach_pose, grip_direction
from graspopt.synthesize import SynthesisConfig, hand_limits, synthesize

SMALL = SynthesisConfig(attempts_per_batch=4, max_batches=4)


def grasps(path):
    """What makes a grasp (id, wrist pose, joints, contacts): timings excluded."""
    return [(r.record_id, r.position_m.tolist(), r.quaternion_wxyz.tolist(), r.joints, r.contacts)
            for _, r in read_records(path)[0]]


@pytest.fixture(scope="module")
def can():
    return objects.make_object("can", 0)


@pytest.fixture(scope="module")
def barrett_run(tmp_path_factory, can):
    out = tmp_path_factory.mktemp("barrett_can")
    summary = synthesize(["barrett"], [can.object_id], 2, 0, out, SMALL, progress=False)
    return out, summary


def test_synthesized_grasps_are_verified_penetration_free_and_annotated(barrett_run):
    out, summary = barrett_run
    records = [record for _, record in read_records(out / "grasps.jsonl")[0]]
    assert len(records) == 2
    for record in records:
        metrics = record.metrics
        assert metrics["verification"]["passed"]
        assert metrics["verification"]["protocol"] == "lift"
        assert metrics["penetration_cm"] <= 0.1
        assert metrics["fc_residual"] <= SMALL.max_fc_residual
        assert len(record.contacts) >= 2 and set(record.contacts.values()) <= {"body", "lid", "base"}
        assert all({"link", "finger", "part", "point_O", "normal_O"} <= set(d) for d in record.contact_details)
    row = summary["rows"][0]
    assert row["attempts"] >= row["verified"] >= 2


def test_rerun_with_the_same_arguments_resumes_without_duplicates(barrett_run, can):
    out, _ = barrett_run
    before = grasps(out / "grasps.jsonl")
    shards = sorted(out.glob("shards/*/*/*.json"))
    stamps = [path.stat().st_mtime_ns for path in shards]
    synthesize(["barrett"], [can.object_id], 2, 0, out, SMALL, progress=False)
    assert [path.stat().st_mtime_ns for path in sorted(out.glob("shards/*/*/*.json"))] == stamps
    assert grasps(out / "grasps.jsonl") == before
    # A run killed before its last shard was written: remove it and run again.
    shards[-1].unlink()
    synthesize(["barrett"], [can.object_id], 2, 0, out, SMALL, progress=False)
    assert grasps(out / "grasps.jsonl") == before


def test_same_seed_gives_the_same_grasps_with_two_workers(barrett_run, can, tmp_path):
    out, _ = barrett_run
    synthesize(["barrett"], [can.object_id], 2, 0, tmp_path, SMALL, workers=2, progress=False)
    assert grasps(tmp_path / "grasps.jsonl") == grasps(out / "grasps.jsonl")


@pytest.mark.ray
def test_ray_backend_gives_the_same_grasps(barrett_run, can, tmp_path):
    ray = pytest.importorskip("ray")
    out, _ = barrett_run
    try:
        synthesize(["barrett"], [can.object_id], 2, 0, tmp_path, SMALL, workers=2, backend="ray", progress=False)
    finally:
        ray.shutdown()
    assert grasps(tmp_path / "grasps.jsonl") == grasps(out / "grasps.jsonl")


def test_part_request_keeps_only_grasps_on_that_part(can, tmp_path):
    config = SynthesisConfig(attempts_per_batch=6, max_batches=3, part="body")
    synthesize(["barrett"], [can.object_id], 1, 1, tmp_path, config, progress=False)
    records = [record for _, record in read_records(tmp_path / "grasps.jsonl")[0]]
    assert records, json.loads((tmp_path / "summary.json").read_text())["rows"]
    for record in records:
        assert set(record.contacts.values()) == {"body"}


def test_approach_pose_faces_the_surface_and_lines_up_the_grip(can):
    program = GraspProgram("panda", can)
    p_O, n_O = np.array([0.03, 0.0, 0.0]), np.array([1.0, 0.0, 0.0])
    grip = np.array([0.0, 0.0, 1.0])
    X_OH = approach_pose(program.spec, p_O, n_O, 0.0, 0.1, program.closing_axis_H(), grip)
    approach_O = X_OH.rotation().matrix() @ program.spec.approach_axis_H
    closing_O = X_OH.rotation().matrix() @ program.closing_axis_H()
    np.testing.assert_allclose(approach_O, -n_O, atol=1e-9)
    assert abs(np.dot(closing_O, grip)) == pytest.approx(1.0, abs=1e-9)
    palm_O = X_OH @ program.spec.palm_point_H
    np.testing.assert_allclose(palm_O, p_O + 0.1 * n_O, atol=1e-9)


def test_grip_direction_runs_across_a_thin_bar():
    # A bar along x, 1 cm wide in y, seen from +z: the thin direction is y.
    rng = np.random.default_rng(0)
    points = np.column_stack([rng.uniform(-0.1, 0.1, 2000), rng.uniform(-0.005, 0.005, 2000), np.zeros(2000)])
    direction = grip_direction(points, np.zeros(3), np.array([0.0, 0.0, 1.0]))
    assert abs(direction[1]) > 0.99


def test_projection_failure_is_typed_and_names_the_infeasible_constraints(can):
    from graspopt.synthesis import ProgramConfig

    program = GraspProgram("panda", can, ProgramConfig(max_iterations=1))
    far = HandPose(approach_pose(program.spec, np.array([0.3, 0, 0]), np.array([1.0, 0, 0]), 0.0, 0.2),
                   program.spec.open_pose.copy())
    targets = program.contact_targets(far, max_distance_m=1.0)
    assert targets  # pieces half a metre away, which one SNOPT iteration cannot bring within 1 mm
    result = program.project(far, targets)
    assert isinstance(result, ProgramFailure)
    assert result.stage == "project" and "SNOPT" in result.reason
    assert any(name.startswith("contact ") for name in result.infeasible_constraints)


def test_collect_rewrites_the_grasps_from_the_shards_without_synthesizing(barrett_run, can):
    out, _ = barrett_run
    before = grasps(out / "grasps.jsonl")
    (out / "grasps.jsonl").unlink()
    shards = sorted(out.glob("shards/*/*/*.json"))
    summary = synthesize(["barrett"], [can.object_id], 2, 0, out, SMALL, progress=False, compute=False)
    assert grasps(out / "grasps.jsonl") == before
    assert sorted(out.glob("shards/*/*/*.json")) == shards
    assert summary["rows"][0]["kept"] == 2


def test_per_hand_override_raises_one_hands_target_and_keeps_the_first_grasps(barrett_run, can):
    out, _ = barrett_run
    before = grasps(out / "grasps.jsonl")
    stamps = {path: path.stat().st_mtime_ns for path in out.glob("shards/*/*/*.json")}
    summary = synthesize(["barrett"], [can.object_id], 2, 0, out, SMALL, progress=False,
                         per_hand={"barrett": {"num": 3}})
    after = grasps(out / "grasps.jsonl")
    assert len(after) == 3 and after[:2] == before  # extended, never reordered
    assert all(path.stat().st_mtime_ns == stamp for path, stamp in stamps.items())  # old shards reused
    assert summary["rows"][0]["kept"] == 3 and summary["per_hand"] == {"barrett": {"num": 3}}


@pytest.mark.parametrize("per_hand, message", [
    ({"allegro": {"num": 3}}, "not in this build"),
    ({"barrett": {"tries": 3}}, "unknown keys"),
    ({"barrett": {"max_batches": 0}}, "positive integer"),
    ({"barrett": {"num": 2.5}}, "positive integer"),
])
def test_per_hand_override_rejects_unknown_hands_keys_and_values(per_hand, message):
    with pytest.raises(ValueError, match=message):
        hand_limits(["barrett"], 2, 4, per_hand)


def test_config_file_per_hand_block_reaches_the_build(tmp_path, can, capsys):
    from graspopt.synthesize import main

    config = tmp_path / "build.yaml"
    config.write_text(f"hand: barrett\nobject: {can.object_id}\nnum: 1\nmax_batches: 1\nattempts_per_batch: 1\n"
                      f"per_hand:\n  pandaa: {{max_batches: 3}}\nout: {tmp_path / 'out'}\n")
    assert main(["--config", str(config), "--quiet"]) == 2
    assert "pandaa" in capsys.readouterr().err
