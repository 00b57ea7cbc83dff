"""The grasp program and `graspopt.synthesize`: verified grasps, resumable shards, same seeds same grasps."""

import dataclasses
import json

import numpy as np
import pytest

import graspopt  # noqa: F401
from graspopt import objects
from graspopt.record import read_records
from graspopt.geometry import approach_pose
from graspopt.synthesis import GraspProgram, HandPose, ProgramFailure, grip_direction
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
        assert metrics["epsilon"] > 0
        assert len(record.contacts) >= 2 and set(record.contacts.values()) <= {"body", "lid", "base"}
        assert all({"link", "finger", "part", "point_O", "normal_O"} <= set(d) for d in record.contact_details)
    row = summary["rows"][0]
    assert row["attempts"] >= row["verified"] >= 2


def test_by_default_a_grasp_with_zero_epsilon_is_rejected_as_not_in_force_closure():
    from graspopt import acceptance

    held = {"penetration_cm": 0.0, "fc_residual": 0.01, "epsilon": 0.0,
            "contacts": {"finger_1": "body", "finger_2": "body", "finger_3": "body"}}
    assert acceptance.check(held, SynthesisConfig().acceptance, num_fingers=3).key == "not_force_closure"
    assert acceptance.check({**held, "epsilon": 0.02}, SynthesisConfig().acceptance, num_fingers=3) is None
    legacy = SynthesisConfig(min_epsilon=None).acceptance
    assert acceptance.check(held, legacy, num_fingers=3) is None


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


@pytest.mark.slow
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


def test_min_distance_is_the_smallest_pair_distance_penetrating_or_not(can):
    program = GraspProgram("barrett", can)
    cases = [(0.2, 0.5), (0.2, 0.05), (0.04, 0.5), (-0.02, 0.5)]  # palm standoff (m; < 0: inside the can), cap (m)
    for standoff, cap in cases:
        X_OH = approach_pose(program.spec, np.array([0.033, 0.0, 0.05]), np.array([1.0, 0.0, 0.0]), 0.3, standoff)
        pose = HandPose(X_OH, program.spec.open_pose.copy())
        pairs = program.hand_object_distances(pose, cap)
        assert program.min_distance(pose, cap) == min((p.distance_m for p in pairs), default=cap)
    assert program.min_distance(HandPose(approach_pose(program.spec, np.array([0.033, 0, 0.05]),
                                                       np.array([1.0, 0, 0]), 0.3, -0.02), program.spec.open_pose), 0.5) < 0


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


def test_a_part_kept_off_ends_clear_of_every_hand_geometry_in_the_projection():
    """The fixture grasp rests a finger 1 mm from the can's lid. Projected onto body and base
    contacts, it stays there; with the lid kept off, every hand geometry ends 3 mm clear of it
    (`ProgramConfig.keep_off_clearance_m`, beyond the 2 mm at which a contact is counted)."""
    from graspopt.workbench import get_workbench
    from tests.conftest import FIXTURES

    record = [r for _, r in read_records(FIXTURES / "grasps" / "barrett_can.jsonl")[0]][0]
    program = get_workbench(record.hand, record.object.ref).program
    start = HandPose(record.X_OH(), program.spec.joint_vector(record.joints))

    def lid_gap_m(pose):
        return min(pair.distance_m for pair in program.hand_object_distances(pose, 0.05) if pair.part == "lid")

    targets = program.contact_targets(start, None, max_distance_m=0.03, parts=("body", "base"))
    assert targets and lid_gap_m(program.project(start, targets)) < 0.002
    kept = program.project(start, targets, keep_off=("lid",))
    assert not isinstance(kept, ProgramFailure)
    assert lid_gap_m(kept) >= program.config.keep_off_clearance_m - program.config.feasibility_tolerance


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


# --- Config-keyed resume and the folder lock (graspopt.runstate) ---------------------------------

def _stamps(out):
    return {path: path.stat().st_mtime_ns for path in out.rglob("*") if path.is_file()}


def test_resume_under_another_part_is_refused_naming_the_key_and_touches_nothing(barrett_run, can):
    from graspopt.runstate import RunStateError

    out, _ = barrett_run
    before = _stamps(out)
    with pytest.raises(RunStateError, match=r'part: null -> "lid"'):
        synthesize(["barrett"], [can.object_id], 1, 0, out, SynthesisConfig(attempts_per_batch=4, max_batches=4,
                                                                             part="lid"), progress=False)
    with pytest.raises(RunStateError, match=r"seed: 0 -> 1"):
        synthesize(["barrett"], [can.object_id], 2, 1, out, SMALL, progress=False, compute=False)
    assert _stamps(out) == before  # no shard, grasps.jsonl, summary or manifest rewritten
    assert not (out / "synthesize.lock").exists()


def test_cli_refuses_the_stale_shard_repro_with_one_line_and_exit_2(barrett_run, can, capsys):
    from graspopt.synthesize import main

    out, _ = barrett_run
    code = main(["--hand", "barrett", "--object", can.object_id, "--num", "1", "--seed", "0", "--part", "lid",
                 "--attempts-per-batch", "4", "--max-batches", "4", "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "another config" in err and "part" in err and "Traceback" not in err


def test_raising_num_and_max_batches_is_not_a_config_change(barrett_run, can):
    out, _ = barrett_run
    before = grasps(out / "grasps.jsonl")
    summary = synthesize(["barrett"], [can.object_id], 2, 0, out, SynthesisConfig(attempts_per_batch=4, max_batches=9),
                         progress=False)
    assert grasps(out / "grasps.jsonl") == before[:2] and summary["config"]["max_batches"] == 9


def test_a_folder_made_before_manifests_is_adopted_only_if_its_summary_matches(barrett_run, can, tmp_path):
    import shutil

    from graspopt.runstate import RunStateError

    out, _ = barrett_run
    legacy = tmp_path / "legacy"
    shutil.copytree(out, legacy)
    (legacy / "manifest.json").unlink()
    summary = json.loads((legacy / "summary.json").read_text())
    summary["config"]["part"] = "lid"
    (legacy / "summary.json").write_text(json.dumps(summary))
    with pytest.raises(RunStateError, match="part"):
        synthesize(["barrett"], [can.object_id], 2, 0, legacy, SMALL, progress=False, compute=False)
    (legacy / "summary.json").unlink()
    with pytest.raises(RunStateError, match="neither manifest.json nor summary.json"):
        synthesize(["barrett"], [can.object_id], 2, 0, legacy, SMALL, progress=False, compute=False)
    shutil.copy(out / "summary.json", legacy / "summary.json")
    synthesize(["barrett"], [can.object_id], 2, 0, legacy, SMALL, progress=False, compute=False)
    assert json.loads((legacy / "manifest.json").read_text())["batch"] == json.loads(
        (out / "manifest.json").read_text())["batch"]
    assert grasps(legacy / "grasps.jsonl") == grasps(out / "grasps.jsonl")


def test_the_committed_mini_build_matches_its_config_so_it_resumes_without_resynthesis():
    from pathlib import Path

    import yaml

    from graspopt.runstate import identity_differences, read_manifest
    from graspopt.synthesize import run_identity

    from graspopt.synthesize import LEGACY_PROGRAM
    from graspopt.synthesize_cli import read_options

    root = Path(__file__).resolve().parents[1]
    path = root / "configs" / "multigraspset_mini.yaml"
    values = yaml.safe_load(path.read_text())
    run, config = read_options(["--config", str(path)])  # as the command reads it
    assert (config.starts, config.program, config.screen, config.min_epsilon) == tuple(LEGACY_PROGRAM.values())
    identity = run_identity(run.seed, config, [])
    manifest = read_manifest(root / values["out"])
    assert identity_differences(manifest["batch"], identity.batch, identity.defaults) == []


def test_a_second_run_on_a_locked_folder_is_refused_naming_the_owner(barrett_run, can, capsys):
    import os

    from graspopt.runstate import RunStateError, run_lock
    from graspopt.synthesize import main

    out, _ = barrett_run
    with run_lock(out):
        with pytest.raises(RunStateError, match=f"in use by another synthesize run \\(pid {os.getpid()} on "):
            synthesize(["barrett"], [can.object_id], 2, 0, out, SMALL, progress=False, compute=False)
        code = main(["--hand", "barrett", "--object", can.object_id, "--num", "2", "--attempts-per-batch", "4",
                     "--max-batches", "4", "--out", str(out), "--collect", "--quiet"])
        assert code == 2 and f"pid {os.getpid()}" in capsys.readouterr().err
    assert not (out / "synthesize.lock").exists()


def test_a_lock_left_by_a_dead_run_is_taken_over_with_a_warning(barrett_run, can, caplog):
    import socket
    import subprocess
    import sys

    out, _ = barrett_run
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    pid = int(dead.stdout)
    (out / "synthesize.lock").write_text(json.dumps({"pid": pid, "host": socket.gethostname(), "started_utc": "x"}))
    synthesize(["barrett"], [can.object_id], 2, 0, out, SMALL, progress=False, compute=False)
    assert f"taking over the lock of pid {pid}" in caplog.text and "no longer running" in caplog.text
    assert not (out / "synthesize.lock").exists()


def test_a_negative_num_blames_num_not_another_hand(capsys):
    from graspopt.synthesize import main

    with pytest.raises(ValueError, match=r"^num must be a positive integer, got -1"):
        hand_limits(["allegro", "barrett"], -1, 4, {})
    assert main(["--hand", "barrett", "--num", "-1", "--out", "unused", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "num" in err and "allegro" not in err


# --- Grasps on an imported mesh can be checked again ---------------------------------------------

@pytest.mark.slow
def test_grasps_on_an_imported_mesh_pass_verify_refine_and_viz(tmp_path, capsys):
    from graspopt import refine, verify, viz
    from graspopt.objects import export_object, import_mesh

    export_object(objects.make_object("can", 0), tmp_path / "exported")
    imported = import_mesh(tmp_path / "exported" / "mesh.obj",
                           face_labels=tmp_path / "exported" / "face_labels.json")
    export_object(imported, tmp_path / "imported")
    out = tmp_path / "run"
    synthesize(["barrett"], [str(tmp_path / "imported")], 1, 0, out, SMALL, progress=False)
    record = read_records(out / "grasps.jsonl")[0][0][1]
    assert record.object.id == imported.object_id and record.object.path == str(tmp_path / "imported")
    assert record.object.sha256 and record.object.load().object_id == imported.object_id
    assert verify.main([str(out / "grasps.jsonl"), "--out", str(tmp_path / "v.jsonl"), "--quiet"]) == 0
    assert read_records(tmp_path / "v.jsonl")[0][0][1].metrics["verification"]["passed"]
    assert refine.main([str(out / "grasps.jsonl"), "--out", str(tmp_path / "r.jsonl"), "--verify", "--quiet"]) == 0
    assert len(read_records(tmp_path / "r.jsonl")[0]) == 1
    assert viz.main(["--grasp", str(out / "grasps.jsonl"), "--out", str(tmp_path / "v.html")]) == 0
    assert (tmp_path / "v.html").stat().st_size > 0
    # A moved folder: a clear message naming the object's hash, not a load of something else.
    (tmp_path / "imported").rename(tmp_path / "moved")
    capsys.readouterr()
    assert viz.main(["--grasp", str(out / "grasps.jsonl"), "--out", str(tmp_path / "w.html")]) == 2
    err = capsys.readouterr().err
    assert imported.object_id in err and "no longer exists" in err and len(err.strip().splitlines()) == 1


def test_the_same_object_gets_the_same_attempts_from_any_folder_and_by_its_id(can, tmp_path):
    """Batches are seeded by the object's id, not by how its path is written: copies of one
    object in two folders give the same grasps and statistics, and the same seeded stream as the
    library object named by its id (whose unrounded vertices then differ in the last digits)."""
    from graspopt.attempt import BatchTask, _tools, batch_seed, run_batch
    from graspopt.objects import export_object

    config = dataclasses.replace(SMALL, attempts_per_batch=2, max_batches=1)
    refs = [str(tmp_path / "a" / "can"), str(tmp_path / "b" / "deeper" / "my object")]
    for ref in refs:
        export_object(can, ref)

    def outcome(ref):
        batch = run_batch(BatchTask("barrett", ref, 0, 0, config))
        return ([(g["X_OH"], g["joints"], g["contacts"]) for g in batch["grasps"]],
                {key: value for key, value in batch["stats"].items() if key not in ("cpu_s", "wall_s")})

    first = outcome(refs[0])
    assert first[1]["attempts"] == 2 and first[0]
    assert outcome(refs[1]) == first

    def stream(ref):
        task = BatchTask("barrett", ref, 0, 0, config)
        return batch_seed(task, _tools(task)[1]).random(4).tolist()

    assert stream(refs[0]) == stream(refs[1]) == stream(can.object_id) != stream(objects.make_object("can", 1).object_id)


def test_an_object_file_whose_content_changed_is_a_config_change(tmp_path):
    from graspopt.runstate import RunIdentity, RunStateError, claim_folder

    batch = {"code": "c", "seed": 0, "config": {"part": None}}
    claim_folder(tmp_path, RunIdentity(batch, batch, {"/data/cup": "aa" * 32}))
    shard = tmp_path / "shards" / "barrett" / "_data_cup" / "batch_0000.json"
    shard.parent.mkdir(parents=True)
    shard.write_text("{}")
    claim_folder(tmp_path, RunIdentity(batch, batch, {"/data/cup": "aa" * 32, "/data/mug": "cc" * 32}))
    with pytest.raises(RunStateError, match="object /data/cup: content aaaaaaaaaaaa -> bbbbbbbbbbbb"):
        claim_folder(tmp_path, RunIdentity(batch, batch, {"/data/cup": "bb" * 32}))
    assert json.loads((tmp_path / "manifest.json").read_text())["objects"] == {
        "/data/cup": "aa" * 32, "/data/mug": "cc" * 32}


def test_config_file_keys_reach_the_typed_configs_and_flags_override_them(tmp_path):
    """``--config`` is read once into SynthesizeRun and SynthesisConfig (nested program keys
    included); a flag given on the command line wins over the file's key."""
    from graspopt.synthesize_cli import read_options

    path = tmp_path / "build.yaml"
    path.write_text("hand: barrett\nobject: {categories: [can], seeds: 2}\nnum: 3\nmax_batches: 2\n"
                    "contacts: thumb:body\nprogram: {max_iterations: 40}\nstarts: antipodal\nout: built\n")
    run, config = read_options(["--config", str(path), "--num", "4", "--out", str(tmp_path / "flag")])
    assert (run.hand, run.num, run.out, run.object) == ("barrett", 4, tmp_path / "flag", {"categories": ["can"], "seeds": 2})
    assert config == SynthesisConfig(max_batches=2, contacts={"thumb": "body"}, starts="antipodal",
                                     program=dataclasses.replace(SynthesisConfig().program, max_iterations=40))
    run, config = read_options(["--hand", "panda", "--out", "x"])
    assert run.hand == "panda" and run.num == 5 and config == SynthesisConfig()


def test_min_epsilon_none_turns_the_force_closure_test_off_from_the_flag_or_the_file(tmp_path):
    from graspopt.synthesize_cli import read_options

    assert read_options(["--hand", "panda", "--out", "x"])[1].min_epsilon == 0.0
    assert read_options(["--hand", "panda", "--min-epsilon", "None", "--out", "x"])[1].min_epsilon is None
    assert read_options(["--hand", "panda", "--min-epsilon", "0.01", "--out", "x"])[1].min_epsilon == 0.01
    path = tmp_path / "build.yaml"
    path.write_text("hand: panda\nmin_epsilon: null\nout: built\n")
    assert read_options(["--config", str(path)])[1].min_epsilon is None


def test_a_grasp_kept_under_also_protocols_passed_each_of_them_too(can, tmp_path):
    from graspopt.scenecache import get_scene_cache

    config = dataclasses.replace(SMALL, also_protocols=("dexgraspbench",))
    synthesize(["barrett"], [can.object_id], 1, 0, tmp_path, config, progress=False)
    records = [record for _, record in read_records(tmp_path / "grasps.jsonl")[0]]
    assert records, json.loads((tmp_path / "summary.json").read_text())["rows"]
    bench = get_scene_cache("barrett", records[0].object)
    for record in records:
        stored = record.metrics["also_verified"]["dexgraspbench"]
        assert stored["passed"] and stored["protocol"] == "dexgraspbench" and record.metrics["verification"]["passed"]
        again = bench.verifier("dexgraspbench").verify(record.X_OH(), bench.spec.joint_vector(record.joints))
        assert again.passed  # the stored verdict is what the protocol says of the stored pose


def test_verify_candidate_runs_further_protocols_only_while_each_passes():
    from types import SimpleNamespace

    from graspopt.attempt import verify_candidate

    def bench(passes: dict[str, bool]):
        ran = []

        def verifier(name):
            def verify(X_OH, q):
                ran.append(name)
                return SimpleNamespace(passed=passes[name], reason="" if passes[name] else "slipped")
            return SimpleNamespace(verify=verify)
        return SimpleNamespace(verifier=verifier), ran

    config = SynthesisConfig(also_protocols=("dexgraspbench", "lift+pregrasp"))
    fake, ran = bench({"lift": True, "dexgraspbench": False, "lift+pregrasp": True})
    verdict = verify_candidate(fake, config, None, None)
    assert not verdict.passed and verdict.failed_also and ran == ["lift", "dexgraspbench"]  # stops at the first failure
    fake, ran = bench({"lift": False, "dexgraspbench": True, "lift+pregrasp": True})
    verdict = verify_candidate(fake, config, None, None)
    assert not verdict.passed and not verdict.failed_also and ran == ["lift"]  # the main protocol first
    fake, ran = bench({"lift": True, "dexgraspbench": True, "lift+pregrasp": True})
    assert verify_candidate(fake, config, None, None).passed and ran == ["lift", "dexgraspbench", "lift+pregrasp"]
    assert verify_candidate(fake, SynthesisConfig(), None, None).also == {}  # none asked: the main protocol alone


@pytest.mark.parametrize("also, message", [(("nope",), "unknown protocol"), (("lift",), "not repeat"),
                                           (("dexgraspbench", "dexgraspbench"), "distinct")])
def test_also_protocols_must_be_known_distinct_and_not_the_main_protocol(also, message):
    with pytest.raises(ValueError, match=message):
        SynthesisConfig(also_protocols=also)
    assert SynthesisConfig(also_protocols=["dexgraspbench"]).also_protocols == ("dexgraspbench",)  # a YAML list


def test_the_also_protocols_flag_reads_a_comma_list_and_names_the_known_ones():
    import argparse

    from graspopt.synthesize_cli import protocol_list, read_options

    assert protocol_list("dexgraspbench, lift+pregrasp") == ("dexgraspbench", "lift+pregrasp")
    with pytest.raises(argparse.ArgumentTypeError, match="want comma-separated protocols from dexgraspbench"):
        protocol_list("dexgraspbench,shake")
    _, config = read_options(["--also-protocols", "dexgraspbench"])
    assert config.also_protocols == ("dexgraspbench",) and config.protocol == "lift"


def _phases(translation_m: float, rotation_deg: float):
    from types import SimpleNamespace

    return [SimpleNamespace(max_translation_m=translation_m / 2, max_rotation_deg=rotation_deg / 2),
            SimpleNamespace(max_translation_m=translation_m, max_rotation_deg=rotation_deg)]


def test_keep_within_fails_a_passing_candidate_whose_object_moved_beyond_the_margin():
    from types import SimpleNamespace

    from graspopt.attempt import verify_candidate, within

    assert within(SimpleNamespace(phases=_phases(0.009, 9.0)), (0.01, 10.0))
    assert not within(SimpleNamespace(phases=_phases(0.011, 9.0)), (0.01, 10.0))  # translation beyond
    assert not within(SimpleNamespace(phases=_phases(0.009, 11.0)), (0.01, 10.0))  # rotation beyond
    assert within(SimpleNamespace(phases=_phases(0.019, 14.0)), None)  # no margin: the protocol alone decides

    def bench(translation_m, ran):
        def verifier(name):
            def verify(X_OH, q):
                ran.append(name)
                return SimpleNamespace(passed=True, reason="", phases=_phases(translation_m, 1.0))
            return SimpleNamespace(verify=verify)
        return SimpleNamespace(verifier=verifier)

    config = SynthesisConfig(keep_within=(0.01, 10.0), also_protocols=("dexgraspbench-squeeze",))
    ran = []
    verdict = verify_candidate(bench(0.015, ran), config, None, None)
    assert not verdict.passed and verdict.outside_margin and not verdict.failed_also
    assert ran == ["lift"]  # outside the margin: no further protocol runs
    ran = []
    verdict = verify_candidate(bench(0.005, ran), config, None, None)
    assert verdict.passed and not verdict.outside_margin and ran == ["lift", "dexgraspbench-squeeze"]


@pytest.mark.parametrize("margin", [(0.0, 10.0), (0.01, -1.0), (0.01, float("nan")), (0.01,), (0.01, 10.0, 1.0),
                                    (True, 10.0), ("1cm", 10.0)])
def test_keep_within_must_be_two_positive_finite_numbers(margin):
    with pytest.raises(ValueError, match="keep_within"):
        SynthesisConfig(keep_within=margin)
    assert SynthesisConfig(keep_within=[0.01, 10]).keep_within == (0.01, 10.0)  # a YAML list


def test_the_keep_within_flag_and_file_key_reach_the_config(tmp_path, capsys):
    from graspopt.synthesize_cli import main, read_options

    assert read_options(["--out", "x"])[1].keep_within is None
    assert read_options(["--keep-within", "0.01,10", "--out", "x"])[1].keep_within == (0.01, 10.0)
    assert read_options(["--keep-within", "none", "--out", "x"])[1].keep_within is None
    path = tmp_path / "run.yaml"
    path.write_text("keep_within: [0.005, 7.5]\nout: built\n")
    assert read_options(["--config", str(path)])[1].keep_within == (0.005, 7.5)
    with pytest.raises(SystemExit):
        read_options(["--keep-within", "1cm", "--out", "x"])
    assert "METRES,DEGREES" in capsys.readouterr().err
    path.write_text("keep_within: [0.005, -1]\nout: built\n")
    assert main(["--config", str(path)]) == 2
    assert "keep_within" in capsys.readouterr().err


def test_a_margin_no_grasp_can_meet_keeps_nothing_and_the_reason_says_so(can, tmp_path):
    config = dataclasses.replace(SMALL, max_batches=1, keep_within=(1e-6, 1e-3))
    summary = synthesize(["barrett"], [can.object_id], 1, 0, tmp_path, config, progress=False)
    (row,) = summary["rows"]
    assert row["verified"] == 0 and row["outside_margin"] >= 1
    assert row["failed_verification"] >= row["outside_margin"]
    assert "outside the run's keep_within margin" in row["reason"]


def test_slipped_candidates_are_kept_longest_held_first_and_only_when_they_slipped():
    from types import SimpleNamespace

    from graspopt.attempt import longest_held, slip_entry

    candidate = SimpleNamespace(position=[0.0, 0.0, 0.1], quaternion=[1.0, 0.0, 0.0, 0.0], pose=SimpleNamespace(q=np.zeros(2)))
    phases = [SimpleNamespace(passed=True), SimpleNamespace(passed=False)]
    slipped = SimpleNamespace(passed=False, reason="slipped under +x force (2.3 cm, 4 deg)", phases=phases)
    entry = slip_entry(candidate, slipped, 3)
    assert entry == {"position_m": [0.0, 0.0, 0.1], "quaternion_wxyz": [1.0, 0.0, 0.0, 0.0], "q": [0.0, 0.0],
                     "phases_held": 1, "reason": "slipped under +x force (2.3 cm, 4 deg)", "attempt": 3}
    pushed = SimpleNamespace(passed=False, reason="pushed away while squeezing (6.0 cm, 3 deg)", phases=[])
    assert slip_entry(candidate, pushed, 0) is None  # not a load the object's weight makes
    assert slip_entry(candidate, SimpleNamespace(passed=True, reason="", phases=phases), 0) is None
    slips = [{"phases_held": 1, "attempt": 0}, {"phases_held": 4, "attempt": 1}, {"phases_held": 4, "attempt": 2}]
    assert [s["attempt"] for s in longest_held(slips, 2)] == [1, 2]


@pytest.mark.slow
def test_an_object_too_heavy_for_the_allegro_gets_a_measured_payload_reason_reused_on_rewrite(can, tmp_path, monkeypatch):
    # The library can made ten times heavier (about 3 kg): the Allegro's grasps slip in the lift. The
    # summary re-simulates the two that held longest, lighter, and says what they hold; rewriting the
    # summary from the same shards reuses that result instead of simulating again.
    from graspopt import feasibility
    from graspopt.attempt import SLIPS_KEPT
    from graspopt.feasibility import with_mass_scaled
    from graspopt.objects import export_object
    from graspopt.record import pose_from_fields
    from graspopt.scenecache import get_scene_cache
    from graspopt.synthesize import PROBE_GRASPS

    folder = tmp_path / "heavy_can"
    export_object(with_mass_scaled(can, 10.0), tmp_path / "heavy_can")
    config = dataclasses.replace(SMALL, attempts_per_batch=4, max_batches=1)
    out = tmp_path / "run"
    row = synthesize(["allegro"], [str(folder)], 1, 0, out, config, progress=False)["rows"][0]
    assert row["kept"] == 0 and row["failed_verification"] >= 1
    shard = json.loads(next(out.glob("shards/*/*/*.json")).read_text())
    assert 1 <= len(shard["slipped"]) <= SLIPS_KEPT
    verifier = get_scene_cache("allegro", str(folder)).verifier("lift")
    for slip in shard["slipped"]:  # each stored slip re-simulates as the same slip, bit for bit
        result = verifier.verify(pose_from_fields(slip["position_m"], slip["quaternion_wxyz"]), np.asarray(slip["q"]))
        assert not result.passed and result.reason == slip["reason"]
    probe = row["payload_probe"]
    assert len(probe["inputs"]["slips"]) <= PROBE_GRASPS and probe["result"]["mass_kg"] == pytest.approx(10 * can.mass_kg)
    assert feasibility.PayloadProbe(**probe["result"]).sentence() in row["reason"]

    def no_simulation(*args, **kwargs):
        raise AssertionError("the probe ran again on the same slips")

    monkeypatch.setattr(feasibility, "payload_probe", no_simulation)
    again = synthesize(["allegro"], [str(folder)], 1, 0, out, config, progress=False, compute=False)["rows"][0]
    assert again["reason"] == row["reason"] and again["payload_probe"] == probe


def test_no_payload_probe_runs_for_an_object_wider_than_the_hand_opens(tmp_path, monkeypatch):
    import trimesh

    from graspopt import feasibility
    from graspopt.synthesize import _zero_yield_reason

    path = tmp_path / "wide_cube.obj"
    trimesh.creation.box((0.15, 0.15, 0.15)).export(path)

    def no_simulation(*args, **kwargs):
        raise AssertionError("the probe ran on an object the hand cannot open around")

    monkeypatch.setattr(feasibility, "payload_probe", no_simulation)
    slip = {"position_m": [0.0, 0.0, 0.2], "quaternion_wxyz": [1.0, 0.0, 0.0, 0.0], "q": [0.04, 0.04],
            "phases_held": 0, "reason": "slipped during lift (3.0 cm, 2 deg)", "attempt": 0}
    reason, probe = _zero_yield_reason("panda", str(path), {"attempts": 8, "failed_verification": 8}, slips=[slip])
    assert probe is None and reason.startswith("every part of the object is wider than the panda's 8.0 cm opening")


def test_a_payload_probe_that_fails_leaves_the_reason_without_it(can, monkeypatch, caplog):
    from graspopt import feasibility
    from graspopt.synthesize import _zero_yield_reason

    def broken(*args, **kwargs):
        raise RuntimeError("a scene that does not build")

    monkeypatch.setattr(feasibility, "payload_probe", broken)
    slip = {"position_m": [0.0, 0.0, 0.2], "quaternion_wxyz": [1.0, 0.0, 0.0, 0.0], "q": [0.0] * 8,
            "phases_held": 0, "reason": "slipped during lift (3.0 cm, 2 deg)", "attempt": 0}
    reason, probe = _zero_yield_reason("barrett", can.object_id, {"attempts": 8, "failed_verification": 8}, slips=[slip])
    assert probe is None and "re-simulated" not in reason and "most often the grasps slipped" in reason
    assert "payload probe of barrett" in caplog.text
