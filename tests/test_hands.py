"""Specification of the hand registry (graspopt.hands): specs, SDF models, couplings, kinematics."""

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from graspopt import hands
from graspopt.hands.kinematics import _shape_area
from graspopt.hands import HandError, HandKinematics, UnknownHandError, add_hand_to_plant, load_hand_spec

FIXTURE_DIR = Path(__file__).parent / "fixtures" / "hands"
DRAKE_NS = "http://drake.mit.edu"

# hand -> (finger joints, independent DoF)
JOINT_COUNTS = {"allegro": (16, 16), "shadow": (22, 18), "barrett": (8, 4), "jaco": (6, 3), "panda": (2, 1)}
BUILTIN = sorted(JOINT_COUNTS)
COUPLED = ["shadow", "barrett", "jaco", "panda"]

# Fact sheet (hand_kinematics.md), FK-derived fingertip positions at q = 0 in the hand frame H (m).
FACT_SHEET_TIPS_AT_ZERO = {
    "allegro": {"index": (0, 0.0553, 0.2284), "middle": (0, 0, 0.2312), "ring": (0, -0.0553, 0.2284),
                "thumb": (-0.0132, 0.1677, 0.0089)},
    "shadow": {"index": (0.033, 0, 0.191), "middle": (0.011, 0, 0.195), "ring": (-0.011, 0, 0.191),
               "little": (-0.033, 0, 0.1825), "thumb": (0.1029, -0.0086, 0.0979)},
    # Barrett: J-frame tips (y 0.1553, z 0.1138) shifted by J's -0.0163 m base offset into R's frame.
    "barrett": {"finger_3": (0, 0.1553, 0.0975)},
}
# Barrett: the distal joints sit 0.1199 m out along y at z 0.0621 (fact sheet), F1/F2 at x = -+0.025.
BARRETT_DISTAL_JOINTS_AT_ZERO = {"bh_finger_13_link": (-0.025, -0.1199, 0.0621),
                                 "bh_finger_23_link": (0.025, -0.1199, 0.0621),
                                 "bh_finger_33_link": (0, 0.1199, 0.0621)}
TOL_FK_M = 0.005

_KINEMATICS: dict[str, HandKinematics] = {}


def kinematics(name: str) -> HandKinematics:
    """One HandKinematics per hand for the whole test session (they are slow-ish to build)."""
    if name not in _KINEMATICS:
        _KINEMATICS[name] = HandKinematics(load_hand_spec(name, extra_dirs=[FIXTURE_DIR]))
    return _KINEMATICS[name]


def test_builtin_hands_are_registered():
    assert set(BUILTIN) <= set(hands.list_hands())
    assert hands.builtin_hand_dir() == Path(__file__).resolve().parents[1] / "models" / "sdf"


@pytest.mark.parametrize("name", BUILTIN)
def test_hand_loads_into_discrete_sap_plant_with_floating_root(name):
    spec = load_hand_spec(name)
    num_joints, num_independent = JOINT_COUNTS[name]
    assert (spec.num_joints, spec.num_independent) == (num_joints, num_independent)
    plant = MultibodyPlant(time_step=1e-3)
    model = add_hand_to_plant(plant, spec)
    plant.Finalize()
    assert plant.num_positions(model) == 7 + num_joints  # quaternion floating base + fingers
    assert plant.GetUniqueFreeBaseBodyOrThrow(model).name() == spec.hand_frame
    assert plant.num_constraints() == len(spec.couplings)
    actuated = {plant.get_joint_actuator(a).joint().name() for a in plant.GetJointActuatorIndices(model)}
    assert actuated == set(spec.independent_joint_names), "followers must not have actuators"
    indices = hands.joint_position_indices(plant, model, spec)
    assert len(set(indices)) == num_joints and min(indices) >= 7


@pytest.mark.parametrize("name", BUILTIN)
def test_spec_limits_equal_sdf_limits(name):
    spec = load_hand_spec(name)
    plant = MultibodyPlant(time_step=1e-3)
    model = add_hand_to_plant(plant, spec)
    for j in spec.joints:
        joint = plant.GetJointByName(j.name, model)
        assert joint.position_lower_limits()[0] == pytest.approx(j.lower, abs=1e-12)
        assert joint.position_upper_limits()[0] == pytest.approx(j.upper, abs=1e-12)


@pytest.mark.parametrize("name", BUILTIN + ["twofinger"])
def test_sdf_mimic_elements_equal_spec_couplings(name):
    spec = load_hand_spec(name, extra_dirs=[FIXTURE_DIR])
    root = ET.parse(spec.sdf_path).getroot()
    in_sdf = set()
    for joint in root.iter("joint"):
        for mimic in joint.iter(f"{{{DRAKE_NS}}}mimic"):
            in_sdf.add((joint.get("name"), mimic.get("joint"), float(mimic.get("multiplier")), float(mimic.get("offset"))))
    assert in_sdf == {(c.follower, c.leader, c.ratio, c.offset) for c in spec.couplings}


@pytest.mark.parametrize("name", sorted(FACT_SHEET_TIPS_AT_ZERO))
def test_fingertips_at_zero_match_fact_sheet(name):
    hk = kinematics(name)
    tips = hk.fingertip_positions(RigidTransform(), np.zeros(hk.spec.num_joints))
    for finger, expected in FACT_SHEET_TIPS_AT_ZERO[name].items():
        np.testing.assert_allclose(tips[finger], expected, atol=TOL_FK_M, err_msg=f"{name} {finger}")


def test_barrett_distal_joints_at_zero_match_fact_sheet():
    hk = kinematics("barrett")
    X_OL = hk.link_poses(RigidTransform(), np.zeros(8))
    for link, expected in BARRETT_DISTAL_JOINTS_AT_ZERO.items():
        np.testing.assert_allclose(X_OL[link].translation(), expected, atol=1e-3, err_msg=link)


def test_panda_pad_centres_sit_0p103_above_the_hand_frame_and_follow_the_opening():
    hk = kinematics("panda")
    tips = hk.fingertip_positions(RigidTransform(), np.array([0.03, 0.03]))
    for finger, sign in (("left", 1), ("right", -1)):
        np.testing.assert_allclose(tips[finger], (0, sign * 0.03, 0.103), atol=TOL_FK_M)


def test_jaco_aperture_at_zero_is_about_0p2_m():
    tips = kinematics("jaco").fingertip_positions(RigidTransform(), np.zeros(6))
    assert 0.18 < np.linalg.norm(tips["finger_1"] - tips["finger_2"]) < 0.22


@pytest.mark.parametrize("name", BUILTIN + ["twofinger"])
def test_open_pose_is_within_limits_and_free_of_self_collision(name):
    hk = kinematics(name)
    spec = hk.spec
    assert np.all(spec.open_pose >= spec.lower) and np.all(spec.open_pose <= spec.upper)
    assert hk.self_collisions(spec.open_pose) == []


@pytest.mark.parametrize("name", BUILTIN)
def test_collision_filters_keep_fingertips_colliding_with_each_other_and_the_palm(name):
    hk = kinematics(name)
    inspector = hk.scene_graph.model_inspector()
    geometries = {}
    for body in (hk.plant.GetBodyByName(n, hk.model) for n in
                 [hk.spec.hand_frame] + [link for link, _ in hk.spec.fingertips.values()]):
        geometries[body.name()] = hk.plant.GetCollisionGeometriesForBody(body)
    tip_links = [link for link, _ in hk.spec.fingertips.values()]
    # Drake always filters bodies joined by a joint, so a fingertip link mounted on the palm is exempt.
    on_palm = {hk.plant.get_joint(j).child_body().name() for j in hk.plant.GetJointIndices(hk.model)
               if hk.plant.get_joint(j).parent_body().name() == hk.spec.hand_frame}
    pairs = [(a, b) for i, a in enumerate(tip_links) for b in tip_links[i + 1:]] + \
            [(hk.spec.hand_frame, link) for link in tip_links if link not in on_palm]
    for a, b in pairs:
        assert any(not inspector.CollisionFiltered(ga, gb) for ga in geometries[a] for gb in geometries[b]), (a, b)


def _fingertip_spread(tips: dict) -> float:
    points = np.array(list(tips.values()))
    return float(np.mean(np.linalg.norm(points - points.mean(axis=0), axis=1)))


@pytest.mark.parametrize("name", BUILTIN)
def test_closed_pose_closes_fingers_toward_the_approach_side(name):
    hk = kinematics(name)
    spec = hk.spec
    assert np.all(spec.closed_pose >= spec.lower) and np.all(spec.closed_pose <= spec.upper)
    assert np.linalg.norm(spec.closed_pose - spec.open_pose) > 0.01
    tips_open = hk.fingertip_positions(RigidTransform(), spec.open_pose)
    tips_closed = hk.fingertip_positions(RigidTransform(), spec.closed_pose)
    assert _fingertip_spread(tips_closed) < 0.8 * _fingertip_spread(tips_open)
    assert hk.self_collisions(spec.closed_pose) == []
    for finger in tips_open:
        assert (tips_closed[finger] - tips_open[finger]) @ spec.approach_axis_H > -1e-3, finger


@pytest.mark.parametrize("name", BUILTIN + ["twofinger"])
def test_pads_lie_on_the_link_surface_and_face_the_closing_motion(name):
    hk = kinematics(name)
    spec = hk.spec
    step = 1e-4
    X_a = hk.link_poses(RigidTransform(), spec.open_pose)
    X_b = hk.link_poses(RigidTransform(), spec.open_pose + step * (spec.closed_pose - spec.open_pose))
    surface = {}
    for link, shape, X_LG in hk.collision_geometries():
        surface.setdefault(link, []).append((shape, X_LG))
    alignments = []
    for c in spec.contact_candidates:
        assert _distance_to_link_surface(c.point_L, surface[c.link]) < 1.5e-3, c.link
        if c.finger == "palm":
            assert c.normal_L @ spec.approach_axis_H > 0.9
            continue
        velocity = (X_b[c.link] @ c.point_L - X_a[c.link] @ c.point_L) / step
        alignment = (X_a[c.link].rotation() @ c.normal_L) @ velocity / np.linalg.norm(velocity)
        assert alignment > -0.1, f"{c.link} pad faces away from the closing motion"
        alignments.append(alignment)
    assert np.mean(alignments) > 0.6


def _distance_to_link_surface(p_L: np.ndarray, shapes) -> float:
    """Reference implementation: unsigned distance from p_L to the nearest primitive surface of a link."""
    best = np.inf
    for shape, X_LG in shapes:
        p = X_LG.inverse() @ p_L
        kind = type(shape).__name__
        if kind == "Sphere":
            d = np.linalg.norm(p) - shape.radius()
        elif kind == "Capsule":
            z = np.clip(p[2], -shape.length() / 2, shape.length() / 2)
            d = np.linalg.norm(p - [0, 0, z]) - shape.radius()
        elif kind == "Cylinder":
            radial, axial = np.linalg.norm(p[:2]) - shape.radius(), abs(p[2]) - shape.length() / 2
            d = np.hypot(max(radial, 0), max(axial, 0)) + min(max(radial, axial), 0)
        else:  # Box
            q = np.abs(p) - np.asarray(shape.size()) / 2
            d = np.linalg.norm(np.maximum(q, 0)) + min(q.max(), 0)
        best = min(best, abs(d))
    return best


@pytest.mark.parametrize("name", COUPLED + ["twofinger"])
def test_follower_moves_with_its_leader_in_a_sap_simulation(name):
    spec = load_hand_spec(name, extra_dirs=[FIXTURE_DIR])
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, time_step=1e-3)
    model = add_hand_to_plant(plant, spec)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(spec.hand_frame, model))  # the wrist is held
    plant.Finalize()
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    index = dict(zip(spec.joint_names, hands.joint_position_indices(plant, model, spec)))
    q0 = plant.GetPositions(context)
    q0[[index[n] for n in spec.joint_names]] = spec.open_pose
    plant.SetPositions(context, q0)
    u = np.zeros(plant.num_actuated_dofs())
    for a in plant.GetJointActuatorIndices(model):
        actuator = plant.get_joint_actuator(a)
        # Drive every leader toward the closed pose (or away from its nearer limit if open == closed)
        # with a constant effort of 30 % of its limit.
        i = spec.joint_names.index(actuator.joint().name())
        direction = np.sign(spec.closed_pose[i] - spec.open_pose[i]) or \
            (1.0 if spec.open_pose[i] < 0.5 * (spec.lower[i] + spec.upper[i]) else -1.0)
        u[actuator.input_start()] = 0.3 * direction * actuator.effort_limit()
    plant.get_actuation_input_port(model).FixValue(context, u)
    simulator.AdvanceTo(0.15)
    q = plant.GetPositions(context)
    for c in spec.couplings:
        leader, follower = q[index[c.leader]], q[index[c.follower]]
        moved = abs(leader - spec.open_pose[spec.joint_names.index(c.leader)])
        assert moved > 2e-3, f"{c.leader} did not move"
        assert follower == pytest.approx(c.ratio * leader + c.offset, abs=1e-3), c.follower


@pytest.mark.parametrize("name", BUILTIN + ["twofinger"])
def test_expand_and_reduce_round_trip_through_the_coupling_matrix(name):
    spec = load_hand_spec(name, extra_dirs=[FIXTURE_DIR])
    A, b = spec.coupling_matrix()
    assert A.shape == (spec.num_joints, spec.num_independent) and b.shape == (spec.num_joints,)
    rng = np.random.default_rng(0)
    q_ind = rng.uniform(-1, 1, spec.num_independent)
    np.testing.assert_allclose(spec.reduce(spec.expand(q_ind)), q_ind)
    for pose in (spec.open_pose, spec.closed_pose):
        np.testing.assert_allclose(spec.expand(spec.reduce(pose)), pose, atol=1e-9)
    for c in spec.couplings:
        q = spec.expand(q_ind)
        names = list(spec.joint_names)
        assert q[names.index(c.follower)] == pytest.approx(c.ratio * q[names.index(c.leader)] + c.offset)


@pytest.mark.parametrize("name", BUILTIN)
def test_surface_samples_are_deterministic_and_lie_on_the_hand(name):
    hk = kinematics(name)
    X_OH = RigidTransform(RollPitchYaw(0.3, -0.2, 1.0), [0.1, -0.05, 0.2])
    points = hk.sample_surface_points(X_OH, hk.spec.closed_pose)
    assert points.shape == (512, 3)
    np.testing.assert_array_equal(points, hk.sample_surface_points(X_OH, hk.spec.closed_pose, seed=0))
    assert not np.allclose(points, hk.sample_surface_points(X_OH, hk.spec.closed_pose, seed=1))
    # Points are posed with (X_OH, q): check against the geometry posed by Drake at the same configuration.
    hk.set_configuration(X_OH, hk.spec.closed_pose)
    query = hk.scene_graph.get_query_output_port().Eval(hk.scene_graph.GetMyContextFromRoot(hk.diagram_context))
    for p in points:
        distances = [abs(r.distance) for r in query.ComputeSignedDistanceToPoint(p, threshold=1e-3)]
        assert distances and min(distances) < 1e-6


def test_surface_samples_are_area_weighted():
    hk = kinematics("allegro")
    areas = {}
    for link, shape, _ in hk.collision_geometries():
        areas[link] = areas.get(link, 0.0) + _shape_area(shape)
    palm_fraction = areas["hand_root"] / sum(areas.values())
    points = hk.sample_surface_points(RigidTransform(), hk.spec.open_pose, num_points=4000, seed=3)
    palm_shapes = [(shape, X_LG) for link, shape, X_LG in hk.collision_geometries() if link == "hand_root"]
    on_palm = np.array([_distance_to_link_surface(p, palm_shapes) < 1e-9 for p in points])  # X_OH = I
    assert on_palm.mean() == pytest.approx(palm_fraction, abs=0.03)


def test_unknown_hand_error_lists_known_hands():
    with pytest.raises(UnknownHandError, match="allegro") as info:
        load_hand_spec("no_such_hand")
    for name in BUILTIN:
        assert name in str(info.value)


def _write_hand(folder: Path, spec_text: str) -> Path:
    folder.mkdir(parents=True)
    (folder / f"{folder.name}.sdf").write_text((FIXTURE_DIR / "twofinger" / "twofinger.sdf").read_text())
    (folder / "spec.yaml").write_text(spec_text.replace("twofinger.sdf", f"{folder.name}.sdf")
                                      .replace("name: twofinger", f"name: {folder.name}"))
    return folder / "spec.yaml"


@pytest.mark.parametrize("breakage, message", [
    (lambda s: s.replace("hand_frame: base\n", ""), "hand_frame"),
    (lambda s: s.replace("ratio: -1.0", "ratio: 1.0"), "coupling"),
    (lambda s: s.replace("lower: -0.5, upper: 0.5}\n  - {name: right", "lower: 0.5, upper: -0.5}\n  - {name: right"), "lower"),
    (lambda s: s.replace("normal_L: [0, 0, 1]", "normal_L: [0, 0, 2]"), "unit"),
    (lambda s: s.replace("finger: left,", "finger: thumb,"), "thumb"),
    (lambda s: s + "  : [", "YAML"),
])
def test_malformed_spec_raises_hand_error_naming_the_file(tmp_path, breakage, message):
    good = (FIXTURE_DIR / "twofinger" / "spec.yaml").read_text()
    spec_path = _write_hand(tmp_path / "badhand", breakage(good))
    with pytest.raises(HandError, match=message) as info:
        load_hand_spec("badhand", extra_dirs=[tmp_path])
    assert str(spec_path) in str(info.value)


def test_spec_disagreeing_with_sdf_limits_is_rejected_when_parsed(tmp_path):
    good = (FIXTURE_DIR / "twofinger" / "spec.yaml").read_text()
    _write_hand(tmp_path / "drifted", good.replace("lower: -0.5, upper: 0.5}\n  - {name: right",
                                                   "lower: -0.4, upper: 0.5}\n  - {name: right"))
    spec = load_hand_spec("drifted", extra_dirs=[tmp_path])
    with pytest.raises(HandError, match="differ from SDF"):
        add_hand_to_plant(MultibodyPlant(time_step=1e-3), spec)


def test_hand_dir_and_environment_add_a_hand_without_code(monkeypatch, capsys):
    assert "twofinger" not in hands.list_hands()
    assert "twofinger" in hands.list_hands(extra_dirs=[FIXTURE_DIR])
    monkeypatch.setenv("GRASPOPT_HAND_PATH", str(FIXTURE_DIR))
    assert "twofinger" in hands.list_hands()
    monkeypatch.delenv("GRASPOPT_HAND_PATH")
    assert hands.main(["--json", "--hand-dir", str(FIXTURE_DIR)]) == 0
    registry = {h["name"]: h for h in json.loads(capsys.readouterr().out)}
    assert set(BUILTIN) | {"twofinger"} <= set(registry)
    twofinger = registry["twofinger"]
    assert (twofinger["num_finger_joints"], twofinger["num_independent_dof"]) == (2, 1)
    right = next(j for j in twofinger["joints"] if j["name"] == "right_joint")
    assert (right["leader"], right["ratio"]) == ("left_joint", -1.0)
    for name, (num_joints, num_independent) in JOINT_COUNTS.items():
        assert (registry[name]["num_finger_joints"], registry[name]["num_independent_dof"]) == (num_joints, num_independent)


def test_joint_vector_rejects_unknown_and_missing_names():
    spec = load_hand_spec("panda")
    np.testing.assert_array_equal(spec.joint_vector({"panda_finger_joint2": 0.01, "panda_finger_joint1": 0.02}),
                                  [0.02, 0.01])
    with pytest.raises(HandError, match="panda_finger_joint3"):
        spec.joint_vector({"panda_finger_joint1": 0.0, "panda_finger_joint3": 0.0})
    with pytest.raises(HandError, match="misses"):
        spec.joint_vector({"panda_finger_joint1": 0.0})
    assert spec.finger_of_link("panda_leftfinger") == "left" and spec.finger_of_link("panda_hand") is None


def test_coupled_hand_needs_a_sap_plant_unless_uncoupled_is_allowed():
    spec = load_hand_spec("barrett")
    with pytest.raises(HandError, match="SAP"):
        add_hand_to_plant(MultibodyPlant(time_step=0.0), spec)
    plant = MultibodyPlant(time_step=0.0)
    add_hand_to_plant(plant, spec, allow_uncoupled=True)
    plant.Finalize()
    assert plant.num_constraints() == 0 and plant.num_positions() == 7 + 8


def test_two_copies_of_a_hand_coexist_under_different_model_names():
    spec = load_hand_spec("allegro")
    plant = MultibodyPlant(time_step=1e-3)
    a = add_hand_to_plant(plant, spec, model_name="left_copy")
    b = add_hand_to_plant(plant, spec, model_name="right_copy")
    plant.Finalize()
    assert plant.GetModelInstanceName(a) == "left_copy" and plant.GetModelInstanceName(b) == "right_copy"
    assert plant.num_positions() == 2 * (7 + 16)


def _twofinger_variant(tmp_path, sdf=(), spec=(), files=()):
    """The twofinger fixture copied to tmp_path/twofinger with text replacements (old, new) in its
    SDF and spec, plus extra files {relative path: text}; returns its spec."""
    folder = tmp_path / "twofinger"
    folder.mkdir(parents=True)
    for name, edits in (("twofinger.sdf", sdf), ("spec.yaml", spec)):
        text = (FIXTURE_DIR / "twofinger" / name).read_text()
        for old, new in edits:
            assert old in text, old
            text = text.replace(old, new)
        (folder / name).write_text(text)
    for relative, text in dict(files).items():
        (folder / relative).parent.mkdir(parents=True, exist_ok=True)
        (folder / relative).write_text(text)
    return load_hand_spec("twofinger", extra_dirs=[str(tmp_path)])


_BOX_OBJ = "v 0 0 0\nv 0.01 0 0\nv 0 0.01 0\nv 0 0 0.01\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"
_VISUAL = '<visual name="base_visual"><geometry><box><size>0.04 0.08 0.02</size></box></geometry></visual>'


def test_every_builtin_hand_and_the_fixture_pass_the_hand_check():
    for name in [*hands.list_hands(), "twofinger"]:
        hands.check_hand(load_hand_spec(name, extra_dirs=[str(FIXTURE_DIR)]))


def test_a_mimic_in_single_quotes_with_a_closing_tag_is_read_like_the_usual_form(tmp_path):
    spec = _twofinger_variant(tmp_path, sdf=[('<drake:mimic joint="left_joint" multiplier="-1" offset="0"/>',
                                              "<drake:mimic joint='left_joint' multiplier='-1' offset='0'></drake:mimic>")])
    hands.check_hand(spec)


def test_a_visual_mesh_next_to_the_sdf_loads_in_both_plants(tmp_path):
    mesh = '<visual name="base_visual"><geometry><mesh><uri>meshes/base.obj</uri></mesh></geometry></visual>'
    spec = _twofinger_variant(tmp_path, sdf=[(_VISUAL, mesh)], files={"meshes/base.obj": _BOX_OBJ})
    hands.check_hand(spec)


@pytest.mark.parametrize("sdf, spec, files, message", [
    ([('multiplier="-1"', 'multiplier="-0.5"')], [], {},
     "coupling of right_joint: the spec says right_joint = -1 \\* left_joint \\+ 0, the SDF's drake:mimic says "
     "right_joint = -0.5 \\* left_joint \\+ 0"),
    ([(_VISUAL, '<visual name="base_visual"><geometry><mesh><uri>meshes/none.obj</uri></mesh></geometry></visual>')],
     [], {}, "Drake could not parse the hand: .*none.obj"),
    ([('<collision name="left_collision"><pose>0 0 0.03 0 0 0</pose><geometry><capsule><radius>0.008</radius>'
       '<length>0.05</length></capsule></geometry></collision>',
       '<collision name="left_collision"><geometry><mesh><uri>meshes/pad.obj</uri></mesh></geometry></collision>')],
     [], {"meshes/pad.obj": _BOX_OBJ}, "link 'left_link': collision shape Mesh is not a primitive"),
    ([('<collision name="left_collision"><pose>0 0 0.03 0 0 0</pose><geometry><capsule><radius>0.008</radius>'
       '<length>0.05</length></capsule></geometry></collision>', '')],
     [], {}, "contact link\\(s\\) left_link have no <collision> geometry"),
    ([("<lower>-0.5</lower><upper>0.5</upper>", "<lower>-5</lower><upper>5</upper>")],
     [("{name: left_joint, lower: -0.5, upper: 0.5}", "{name: left_joint, lower: -5, upper: 5}"),
      ("{name: right_joint, lower: -0.5, upper: 0.5}", "{name: right_joint, lower: -5, upper: 5}")], {},
     "revolute joint left_joint turns 10 rad; .* in radians"),
    ([], [("open_pose: {left_joint: -0.3, right_joint: 0.3}", "open_pose: {left_joint: 0.5, right_joint: -0.5}")], {},
     "links left_link and right_link overlap by .* mm at the open pose"),
])
def test_a_hand_the_programs_or_the_simulation_would_trip_on_is_refused_naming_the_fault(
        tmp_path, sdf, spec, files, message):
    with pytest.raises(HandError, match=message):
        hands.check_hand(_twofinger_variant(tmp_path, sdf=sdf, spec=spec, files=files))


def test_the_hands_command_checks_every_hand_and_names_each_fault(tmp_path, capsys):
    _twofinger_variant(tmp_path, sdf=[('multiplier="-1"', 'multiplier="-0.5"')])
    assert hands.main(["--check", "--hand-dir", str(FIXTURE_DIR)]) == 0
    assert hands.main(["--check", "--hand-dir", str(tmp_path)]) == 2
    lines = capsys.readouterr().out.strip().splitlines()
    assert any(line.startswith("twofinger") and "coupling of right_joint" in line for line in lines)
    assert any(line.startswith("allegro") and line.endswith("ok") for line in lines)


def test_synthesis_refuses_a_broken_hand_before_it_writes_anything(tmp_path, capsys):
    from graspopt.synthesize_cli import main as synthesize_main

    _twofinger_variant(tmp_path / "hands", sdf=[('multiplier="-1"', 'multiplier="-0.5"')])
    code = synthesize_main(["--hand-dir", str(tmp_path / "hands"), "--hand", "twofinger", "--object", "mug",
                            "--num", "1", "--out", str(tmp_path / "run"), "--quiet"])
    assert code == 2 and "coupling of right_joint" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()
