"""The post-solver: proposals near, inside or far from the object come back feasible, or fail with a reason."""

import numpy as np
import pytest
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RotationMatrix

import graspopt  # noqa: F401
from graspopt.record import read_records
from graspopt.refine import RefineConfig, _acceptance, refine_pose
from graspopt.synthesis import HandPose
from graspopt.workbench import get_workbench
from tests.conftest import FIXTURES


@pytest.fixture(scope="module")
def grasp():
    record = [r for _, r in read_records(FIXTURES / "grasps" / "barrett_can.jsonl")[0]][0]
    bench = get_workbench(record.hand, record.object.ref)
    return bench, record.X_OH(), bench.spec.joint_vector(record.joints), record.contacts


def along_approach(bench, X_OH, distance_m):
    axis = X_OH.rotation().matrix() @ bench.spec.approach_axis_H
    return RigidTransform(X_OH.rotation(), X_OH.translation() + distance_m * axis)


def test_a_feasible_grasp_is_kept_almost_unchanged(grasp):
    bench, X_OH, q, contacts = grasp
    outcome = refine_pose(bench.program, HandPose(X_OH, q), contacts, accept=_acceptance(bench, RefineConfig()))
    assert outcome.success, outcome.reason
    assert np.linalg.norm(outcome.pose.X_OH.translation() - X_OH.translation()) < 0.005
    assert bench.verifier("lift").verify(outcome.pose.X_OH, outcome.pose.q).passed


def test_refine_removes_penetration_of_a_proposal_2cm_inside(grasp):
    bench, X_OH, q, contacts = grasp
    inside = HandPose(along_approach(bench, X_OH, 0.02), q)
    assert bench.analyzer.measure(inside.X_OH, inside.q)["penetration_cm"] > 0.5
    outcome = refine_pose(bench.program, inside, contacts, accept=_acceptance(bench, RefineConfig()))
    assert outcome.success, outcome.reason
    assert bench.analyzer.measure(outcome.pose.X_OH, outcome.pose.q)["penetration_cm"] <= 0.1
    assert any("back off" in step for step in outcome.steps)


def test_a_proposal_10cm_away_is_re_approached(grasp):
    bench, X_OH, q, contacts = grasp
    far = HandPose(along_approach(bench, X_OH, -0.10), bench.spec.open_pose)
    outcome = refine_pose(bench.program, far, contacts, accept=_acceptance(bench, RefineConfig()))
    assert outcome.success, outcome.reason
    assert any("re-approach" in step for step in outcome.steps)
    assert bench.analyzer.measure(outcome.pose.X_OH, outcome.pose.q)["num_contacts"] >= 2


def test_a_start_is_projected_only_with_enough_fingers_within_the_target_radius(grasp):
    bench, X_OH, q, contacts = grasp
    accept = _acceptance(bench, RefineConfig())
    tight = RefineConfig(placed_target_radius_m=1e-9)  # the fixture's contacts place its fingers
    none_near = refine_pose(bench.program, HandPose(X_OH, q), contacts, tight, accept=accept)
    assert not none_near.success and all("too few contact targets (0 < 2)" in step for step in none_near.steps)
    assert refine_pose(bench.program, HandPose(X_OH, q), contacts, RefineConfig(target_radius_m=1e-9),
                       accept=accept).success  # the radius of fingers nothing places does not apply
    assert refine_pose(bench.program, HandPose(X_OH, q), contacts, RefineConfig(), accept=accept).success


def test_a_mid_level_instruction_naming_several_parts_keeps_a_grasp_that_holds_them(grasp):
    bench, X_OH, q, contacts = grasp
    assert contacts == {"finger_1": "lid", "finger_2": "body", "finger_3": "base"}
    starts_on_body = {finger: "body" for finger in bench.spec.fingers}
    asked = ("body", "lid", "base")  # "by the body, lid and base"
    outcome = refine_pose(bench.program, HandPose(X_OH, q), starts_on_body, accept=_acceptance(bench, RefineConfig(), asked),
                          target_parts=asked)
    assert outcome.success and outcome.steps[0].startswith("as proposed: projected with 3 contacts"), outcome.steps
    # "By the body" alone: the same projection is rejected, its fingers hold the lid and base too.
    alone = refine_pose(bench.program, HandPose(X_OH, q), starts_on_body, accept=_acceptance(bench, RefineConfig(), ("body",)),
                        target_parts=("body",))
    assert alone.steps[0].startswith("as proposed: fingers touch base, lid, not only the body"), alone.steps
    # Asked first for the lid, then the body and base: the first part must have a target, and does.
    lid_first = refine_pose(bench.program, HandPose(X_OH, q), starts_on_body,
                            accept=_acceptance(bench, RefineConfig(), ("lid", "body", "base")), target_parts=("lid", "body", "base"))
    assert lid_first.success


def test_fingers_asked_on_any_part_are_brought_into_contact_wherever_they_land():
    """"Grasp the can with finger 1 and finger 3": a proposal 1 cm short of the surface comes back
    with both fingers touching (on whichever part), and the instruction target is kept."""
    from graspopt.record import ANY_PART, InstructionTarget
    from graspopt.refine import refine_record

    record = [r for _, r in read_records(FIXTURES / "grasps" / "barrett_can.jsonl")[0]][0]
    bench = get_workbench(record.hand, record.object.ref)
    asked = InstructionTarget(contacts={"finger_1": ANY_PART, "finger_3": ANY_PART})
    short = along_approach(bench, record.X_OH(), -0.01)
    proposal = record.with_updates(position_m=short.translation(), contacts={}, instruction_target=asked)
    refined = refine_record(proposal, bench, RefineConfig())
    assert refined.metrics["refine"]["success"], refined.metrics["refine"]["reason"]
    assert {"finger_1", "finger_3"} <= set(refined.contacts)
    assert refined.instruction_target == asked


@pytest.mark.parametrize("idle", ["finger_1", "finger_2"])
def test_a_finger_kept_off_the_object_is_opened_and_the_grasp_holds_without_it(idle):
    """"Without finger 2": the fixture grasp touches with all three fingers; refined, the idle finger
    touches nothing and the other two still hold (accepted, so in force closure)."""
    from graspopt.record import InstructionTarget
    from graspopt.refine import refine_record

    record = [r for _, r in read_records(FIXTURES / "grasps" / "barrett_can.jsonl")[0]][0]
    assert {"finger_1", "finger_2", "finger_3"} <= set(record.contacts)
    bench = get_workbench(record.hand, record.object.ref)
    proposal = record.with_updates(contacts={}, instruction_target=InstructionTarget(idle_fingers=(idle,)))
    refined = refine_record(proposal, bench, RefineConfig())
    assert refined.metrics["refine"]["success"], refined.metrics["refine"]["reason"]
    assert idle not in refined.contacts and len(refined.contacts) >= 2
    # The idle finger is opened before the proposal's own pose is projected, so that start is kept.
    assert refined.metrics["refine"]["steps"][0].startswith("as proposed: projected"), refined.metrics["refine"]["steps"]
    assert idle not in bench.analyzer.measure(refined.X_OH(), bench.spec.joint_vector(refined.joints))["contacts"]


def test_the_starts_for_a_finger_on_any_part_cover_every_part_after_the_named_ones():
    from graspopt.record import ANY_PART
    from graspopt.refine import start_parts

    parts = ("lid", "body", "base")
    assert start_parts({"finger_1": "base", "finger_2": "body"}, parts) == ("base", "body")
    assert start_parts({"finger_1": "base", "finger_2": ANY_PART}, parts) == ("base", "lid", "body")
    assert start_parts({"finger_1": ANY_PART}, parts) == parts
    # Parts the instruction keeps the hand off are never where a start goes.
    assert start_parts({"finger_1": ANY_PART}, parts, keep_off=("lid",)) == ("body", "base")
    assert start_parts({}, parts) == () and start_parts({}, parts, keep_off=("base",)) == ("lid", "body")


@pytest.mark.parametrize("keep_off", [("lid",), ("lid", "base")])
def test_a_part_kept_off_is_touched_by_no_link_of_the_refined_grasp(keep_off):
    """"Pick up the can without touching the lid": the fixture grasp holds lid, body and base;
    refined, no link touches a part kept off, and the grasp is still accepted (in force closure)."""
    from graspopt.record import InstructionTarget
    from graspopt.refine import refine_record

    record = [r for _, r in read_records(FIXTURES / "grasps" / "barrett_can.jsonl")[0]][0]
    bench = get_workbench(record.hand, record.object.ref)
    touched = {c["part"] for c in bench.analyzer.measure(record.X_OH(), bench.spec.joint_vector(record.joints))
               ["contact_details"]}
    assert set(keep_off) <= touched
    proposal = record.with_updates(contacts={}, instruction_target=InstructionTarget(excluded_parts=keep_off))
    refined = refine_record(proposal, bench, RefineConfig())
    assert refined.metrics["refine"]["success"], refined.metrics["refine"]["reason"]
    measured = bench.analyzer.measure(refined.X_OH(), bench.spec.joint_vector(refined.joints))
    assert measured["contact_details"] and not {c["part"] for c in measured["contact_details"]} & set(keep_off)
    assert {c["part"] for c in refined.contact_details}.isdisjoint(keep_off)


def test_a_hopeless_proposal_fails_with_a_reason_not_an_exception(grasp):
    bench, X_OH, q, contacts = grasp
    R = RotationMatrix(AngleAxis(np.pi, np.array([1.0, 0.0, 0.0])))  # palm turned away, 1 m off
    hopeless = HandPose(RigidTransform(R.multiply(X_OH.rotation()), X_OH.translation() + np.array([1.0, 0, 0])), q)
    # Even from there a start is found (aimed back at the can); an acceptance rule nothing passes
    # leaves every start rejected, and the outcome says why.
    outcome = refine_pose(bench.program, hopeless, contacts, accept=lambda pose: "never good enough")
    assert not outcome.success
    assert "never good enough" in outcome.reason and outcome.pose is hopeless


def test_a_proposal_whose_approach_misses_the_object_is_aimed_back_at_it(grasp):
    from graspopt.metrics import closest_surface_points
    from graspopt.refine import aim_at_object

    bench, X_OH, q, contacts = grasp
    # 6 cm back along the approach axis, then turned 60 degrees away: the approach axis misses the can.
    backed = along_approach(bench, X_OH, -0.06)
    palm = backed @ bench.spec.palm_point_H
    turn = RotationMatrix(AngleAxis(np.radians(60), np.array([0.0, 0.0, 1.0])))
    missed = RigidTransform(turn, palm - turn @ palm) @ backed
    aimed = aim_at_object(bench.program, missed)
    axis = aimed.rotation().matrix() @ bench.spec.approach_axis_H
    palm_aimed = aimed @ bench.spec.palm_point_H
    _, closest, _ = closest_surface_points(palm_aimed[None], bench.object.mesh)
    to_surface = (closest[0] - palm_aimed) / np.linalg.norm(closest[0] - palm_aimed)
    assert float(axis @ to_surface) > 0.99  # the approach axis now points at the surface
    outcome = refine_pose(bench.program, HandPose(missed, bench.spec.open_pose), contacts,
                          accept=_acceptance(bench, RefineConfig()))
    assert outcome.success, outcome.steps
    assert bench.analyzer.measure(outcome.pose.X_OH, outcome.pose.q)["penetration_cm"] <= 0.1


def test_a_part_named_by_the_instruction_is_kept_when_no_finger_is():
    from graspopt.hands import load_hand_spec
    from graspopt.record import GraspRecord, InstructionTarget, ObjectRef, record_from_dict, record_to_dict
    from graspopt.refine import instructed_contacts, instructed_targets

    spec = load_hand_spec("barrett")
    bare = GraspRecord(hand=spec.name, object=ObjectRef(id="can"), position_m=np.zeros(3),
                       quaternion_wxyz=np.array([1.0, 0, 0, 0]), joints={})
    assert instructed_contacts(bare, spec) is None
    by_part = bare.with_updates(instruction_target=InstructionTarget(part="body", excluded_parts=("lid",)))
    assert instructed_targets(by_part, spec) == (None, ("body",))
    assert instructed_contacts(by_part, spec) == {finger: "body" for finger in spec.fingers}
    # "By the body and the lid": either part may hold, the first still places the starts.
    by_parts = bare.with_updates(instruction_target=InstructionTarget(part="body", other_parts=("lid", "body")))
    assert instructed_targets(by_parts, spec) == (None, ("body", "lid"))
    assert instructed_contacts(by_parts, spec) == {finger: "body" for finger in spec.fingers}
    # The instruction's finger contacts win over the part, and over contacts the record was annotated with.
    with_fingers = by_part.with_updates(instruction_target=InstructionTarget("body", {"finger_1": "lid"}),
                                        contacts={"finger_2": "body"})
    assert instructed_targets(with_fingers, spec) == ({"finger_1": "lid"}, ())
    # No instruction: the record's own contacts.
    assert instructed_contacts(bare.with_updates(contacts={"finger_2": "body"}), spec) == {"finger_2": "body"}
    # A record written before the typed field (part in provenance) still aims at the part.
    legacy = {**record_to_dict(bare), "provenance": {"instructed_part": "body", "seed": 1}}
    assert instructed_contacts(record_from_dict(legacy), spec) == {finger: "body" for finger in spec.fingers}


def test_starts_on_the_instructed_part_begin_nearest_the_proposal_and_spread_over_the_part():
    from graspopt.refine_starts import part_points, part_starts

    bench = get_workbench("barrett", "mug-s0-188d427e")
    program, obj, surface = bench.program, bench.object, bench.surface
    handle = obj.part_names.index("handle")
    palm_O = np.array([0.0, 0.0, 0.5])  # half a metre above the mug
    picks = part_points(surface, handle, palm_O, 4)
    assert len(picks) == 4 and len(set(picks.tolist())) == 4
    assert (surface.labels[picks] == handle).all()
    on_handle = surface.points_O[surface.labels == handle]
    assert np.isclose(np.linalg.norm(surface.points_O[picks[0]] - palm_O),
                      np.linalg.norm(on_handle - palm_O, axis=1).min())
    # Spread: the later picks are far apart, not clustered at the first.
    gaps = [np.linalg.norm(surface.points_O[a] - surface.points_O[b]) for a in picks for b in picks if a < b]
    assert min(gaps) > 0.01
    starts = list(part_starts(program, RigidTransform(palm_O), "handle", surface, 2))
    assert 1 <= len(starts) <= 2 and "handle" in starts[0][0]
    touched = {a.part for a in bench.analyzer.contacts(starts[0][1].X_OH, starts[0][1].q, 0.01)}
    assert "handle" in touched
    assert list(part_starts(program, RigidTransform(palm_O), "spout", surface, 2)) == []  # no such part


def test_opening_fingers_moves_only_their_joints():
    bench = get_workbench("allegro", "mug-s0-188d427e")
    program, spec = bench.program, bench.spec
    closed = HandPose(RigidTransform(), spec.closed_pose.copy())
    opened = program.opened(closed, {"index"})
    moved = [k for k in range(spec.num_joints) if opened.q[k] != closed.q[k]]
    assert 0 < len(moved) < spec.num_joints
    assert np.allclose(opened.q[moved], spec.open_pose[moved])
    # Opening another finger leaves these joints where they are.
    assert np.allclose(program.opened(opened, {"thumb"}).q[moved], opened.q[moved])


def test_a_mid_level_start_releases_the_fingers_that_hold_another_part():
    from graspopt.metrics import finger_part_map
    from graspopt.refine_starts import part_starts, release_off_part

    bench = get_workbench("barrett", "mug-s0-188d427e")
    program = bench.program
    (_, start), = part_starts(program, RigidTransform(np.array([0.0, 0.0, 0.5])), "handle", bench.surface, 1)
    before = finger_part_map(bench.analyzer.contacts(start.X_OH, start.q))
    held = set(before.values())
    assert held and "body" not in held
    released = release_off_part(bench, program, "body")(start)
    after = finger_part_map(bench.analyzer.contacts(released.X_OH, released.q))
    assert set(after.values()) <= {"body"}  # no finger holds another part now
    assert np.allclose(released.X_OH.GetAsMatrix4(), start.X_OH.GetAsMatrix4())  # the wrist stays
    assert program.min_distance(released, max_distance_m=0.01) >= 0.0
    # Asked for the part the fingers already hold, the start is kept as it is.
    (only,) = held if len(held) == 1 else (None,)
    if only:
        assert release_off_part(bench, program, only)(start) is start
    # Asked for the body or the part the fingers hold ("by the body and handle"), none is released.
    assert release_off_part(bench, program, "body", tuple(held))(start) is start


def test_refine_config_file_reaches_the_post_solver(tmp_path, monkeypatch):
    """``refine --config`` builds a RefineConfig from YAML and hands it to every worker task."""
    from graspopt import refine

    seen = []
    monkeypatch.setattr(refine, "map_records", lambda path, worker, extra, *a, **k: (seen.append(extra), ([], []))[1])
    monkeypatch.setattr(refine, "write_results", lambda *a, **k: None)
    config_path = tmp_path / "refine.yaml"
    config_path.write_text("restarts: 1\nprogram: {max_iterations: 60}\n")
    refine.main([str(tmp_path / "in.jsonl"), "--out", str(tmp_path / "out.jsonl"), "--config", str(config_path)])
    config = seen[0][-1]
    assert isinstance(config, RefineConfig) and config.restarts == 1 and config.program.max_iterations == 60
    config_path.write_text("restarts: few\n")
    assert refine.main([str(tmp_path / "in.jsonl"), "--out", str(tmp_path / "out.jsonl"), "--config", str(config_path)]) == 2


def test_an_in_memory_record_with_the_old_provenance_keys_still_tells_refinement_its_part():
    from graspopt.hands import load_hand_spec
    from graspopt.record import GraspRecord, InstructionTarget, ObjectRef
    from graspopt.refine import instructed_targets

    spec = load_hand_spec("allegro")
    base = GraspRecord(hand="allegro", object=ObjectRef(id="mug"), position_m=[0, 0, 0.2],
                       quaternion_wxyz=[1, 0, 0, 0], joints={})
    legacy = base.with_updates(provenance={"instructed_part": "handle"})
    typed = base.with_updates(instruction_target=InstructionTarget("handle"))
    assert instructed_targets(legacy, spec) == instructed_targets(typed, spec) == (None, ("handle",))
    assert instructed_targets(base, spec) == (None, ())


def test_the_refine_configs_program_settings_reach_the_post_solver(grasp):
    from graspopt.record import GraspRecord, ObjectRef, pose_fields
    from graspopt.refine import refine_record
    from graspopt.synthesis import ProgramConfig

    bench, X_OH, q, contacts = grasp
    position, quaternion = pose_fields(X_OH)
    record = GraspRecord(hand=bench.spec.name, object=ObjectRef(id="can"), position_m=position,
                         quaternion_wxyz=quaternion, joints=dict(zip(bench.spec.joint_names, q)), contacts=contacts)
    starved = ProgramConfig(max_iterations=1)
    refine_record(record, bench, RefineConfig(program=starved))
    assert starved in bench._programs, "refine built its program without the config's program settings"


def test_a_pinch_target_brings_the_named_fingertips_together_within_the_joint_limits():
    bench = get_workbench("allegro", "mug-s0-188d427e")
    program, spec, kinematics = bench.program, bench.spec, bench.kinematics
    tips = kinematics.fingertip_positions(RigidTransform(), spec.closed_pose)
    assert np.linalg.norm(tips["thumb"] - tips["index"]) > 0.05  # the power-grasp closure is no pinch
    pinch = program.pinch_pose(("thumb", "index"))
    assert (pinch >= spec.lower - 1e-12).all() and (pinch <= spec.upper + 1e-12).all()
    tips = kinematics.fingertip_positions(RigidTransform(), pinch)
    assert np.linalg.norm(tips["thumb"] - tips["index"]) < 0.01
    moved = np.abs(spec.reduce(pinch) - spec.reduce(spec.closed_pose)) > 1e-9
    fingers = {finger for finger, changed in zip(program._finger_of_independent, moved) if changed}
    assert fingers == {"thumb", "index"}  # the other fingers keep their closed pose
    assert np.array_equal(program.pinch_pose(("index", "thumb")), pinch)  # order-free, deterministic


def test_a_pinch_frame_centres_a_pair_where_the_two_fingertips_are_that_far_apart():
    bench = get_workbench("allegro", "mug-s0-188d427e")
    frame = bench.hand_frame(256, ("index", "thumb"))
    assert frame.aperture_closed_m < 0.01 < 0.1 < frame.aperture_open_m
    tips = bench.kinematics.fingertip_positions(RigidTransform(), bench.program.pinch_pose(("index", "thumb")))
    assert np.linalg.norm(frame.centre_at(0.0) - 0.5 * (tips["thumb"] + tips["index"])) < 0.01
    assert np.linalg.norm(frame.centre_at(0.02) - frame.centre_at(0.15)) > 0.02  # the centre moves as they close
    assert np.array_equal(bench.hand_frame(256).centre_at(0.02), bench.hand_frame(256).centre_H)


def test_thumb_and_index_asked_on_the_mug_handle_get_a_start_with_both_on_the_handle():
    from graspopt.refine_starts import instructed_part_starts

    bench = get_workbench("allegro", "mug-s0-188d427e")
    program = bench.program
    wanted = {"thumb": "handle", "index": "handle"}
    on_part = instructed_part_starts(bench, program, RefineConfig(), wanted)
    pinches = [pose for label, pose in on_part(RigidTransform([0.1, 0.0, 0.05]), ("handle",)) if "pinch" in label]
    assert pinches
    both = [pose for pose in pinches if len(program.contact_targets(pose, wanted, 0.03)) == 2]
    assert both, "no pinch start has the thumb and the index within 3 cm of the handle"


def test_a_refined_record_never_carries_the_inputs_simulation_results():
    """Without a protocol nothing is simulated, so a stored ``verification`` (of the input's pose)
    must not reappear as if it were the refined grasp's; a failed refinement drops it too."""
    from graspopt.record import record_from_dict, record_to_dict
    from graspopt.refine import refine_record

    simulations = {"verification", "also_verified", "verification_unrefined"}

    record = [r for _, r in read_records(FIXTURES / "grasps" / "barrett_can.jsonl")[0]][0]
    stale = {"passed": True, "reason": "", "protocol": "lift", "wall_time_s": 0.4233}
    data = record_to_dict(record)
    data["metrics"] = {**data.get("metrics", {}), "verification": stale, "also_verified": {"dexgraspbench": stale},
                       "verification_unrefined": stale}
    bench = get_workbench(record.hand, record.object.ref)
    refined = refine_record(record_from_dict(data), bench, RefineConfig())
    assert refined.metrics["refine"]["success"]
    assert not simulations & set(refined.metrics)
    from graspopt.acceptance import AcceptanceConfig

    never = RefineConfig(acceptance=AcceptanceConfig(min_epsilon=1e9), part_starts=0, antipodal_starts=0, restarts=0)
    failed = refine_record(record_from_dict(data), bench, never)
    assert not failed.metrics["refine"]["success"] and not simulations & set(failed.metrics)


def test_a_drake_failure_on_one_record_is_that_records_error_not_the_runs(monkeypatch):
    import graspopt.refine as refine_module
    from graspopt.record import record_to_dict

    record = [r for _, r in read_records(FIXTURES / "grasps" / "barrett_can.jsonl")[0]][0]

    def fails(*args, **kwargs):
        raise SystemExit("Failure at geometry/proximity/distance_to_shape_touching.cc:122 in BoxBoxGradient()")

    monkeypatch.setattr(refine_module, "refine_record", fails)
    line, output, error = refine_module.refine_one((7, record_to_dict(record), None, ()))
    assert (line, output) == (7, None) and error.startswith("Drake failed on this grasp (Failure at")
    monkeypatch.setattr(refine_module, "refine_record", lambda *args, **kwargs: (_ for _ in ()).throw(SystemExit()))
    assert refine_module.refine_one((7, record_to_dict(record), None, ()))[2].startswith("Drake failed on this grasp (None)")
