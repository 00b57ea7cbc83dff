"""Simulated verification: good grasps hold, bad ones fail with the right reason, runs repeat exactly."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix

import graspopt  # noqa: F401  (Drake's parser before coacd)
from graspopt import hands, objects
from graspopt.protocols import DEXGRASPBENCH, DEXGRASPBENCH_SQUEEZE, LIFT, PROTOCOLS, get_protocol
from graspopt.verification import Verifier, minimum_jerk_acceleration

FIXTURES = Path(__file__).parent / "fixtures"
PAD_CENTRE_Z_M = 0.1036  # Panda pad centre along +z of panda_hand (fact sheet: about 0.103)


@pytest.fixture(scope="module")
def can():
    return objects.make_object("can", 0)


@pytest.fixture(scope="module")
def panda_verifier(can):
    return Verifier("panda", can, LIFT)


def panda_side_grasp(can, opening_margin_m=0.001, offset_O=(0.0, 0.0, 0.0)):
    """The Panda from +x of the can, approach -x, fingers closing along y, pads at the can's axis."""
    radius = can.extent_m[0] / 2
    # Columns: x_H = z_O, y_H = y_O (finger axis), z_H = -x_O (approach).
    R_OH = RotationMatrix(np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]))
    X_OH = RigidTransform(R_OH, np.array([PAD_CENTRE_Z_M, 0.0, 0.0]) + np.asarray(offset_O))
    q = np.full(2, radius + opening_margin_m)
    return X_OH, q


def test_hand_placed_panda_grasp_on_a_can_passes_lift(panda_verifier, can):
    X_OH, q = panda_side_grasp(can)
    result = panda_verifier.verify(X_OH, q)
    assert result.passed, result.reason
    assert result.contacts_after_squeeze >= 2
    assert [phase.name for phase in result.phases] == ["lift", "hold", "+x", "-x", "+y", "-y", "+z", "-z"]
    assert all(phase.max_translation_m < LIFT.max_translation_m for phase in result.phases)
    assert result.sim_time_s == pytest.approx(LIFT.squeeze_duration_s + 1.0 + 1.0 + 6 * 0.5)


def test_open_gripper_fails_with_a_reason(panda_verifier, can):
    X_OH, _ = panda_side_grasp(can)
    result = panda_verifier.verify(X_OH, np.full(2, 0.04))  # wide open: 8 cm around a 6 cm can
    assert not result.passed
    assert result.reason.startswith(("no contact", "slipped", "pushed"))


def test_grasp_moved_5cm_away_fails_without_contact(panda_verifier, can):
    X_OH, q = panda_side_grasp(can, offset_O=(0.05, 0.0, 0.0))
    result = panda_verifier.verify(X_OH, q)
    assert not result.passed
    assert result.reason == "no contact after squeeze"


def test_grasp_penetrating_15mm_fails_as_penetrating(panda_verifier, can):
    X_OH, _ = panda_side_grasp(can)
    radius = can.extent_m[0] / 2
    result = panda_verifier.verify(X_OH, np.full(2, radius - 0.015))
    assert not result.passed
    assert result.reason.startswith("penetrating at start")
    assert result.initial_penetration_cm == pytest.approx(1.5, abs=0.15)
    assert result.phases == []


def test_verification_is_deterministic(panda_verifier, can):
    X_OH, q = panda_side_grasp(can)
    first = panda_verifier.verify(X_OH, q).to_json()
    second = panda_verifier.verify(X_OH, q).to_json()
    for result in (first, second):
        result.pop("wall_time_s")
    assert first == second


def test_dexterous_hand_grasp_passes(can):
    """A stored Barrett grasp of the can (from `graspopt.synthesize`) holds under both protocols."""
    from graspopt.record import read_records
    from tests.conftest import FIXTURES

    records = [r for _, r in read_records(FIXTURES / "grasps" / "barrett_can.jsonl")[0]]
    record = records[0]
    obj = objects.load_object(record.object.ref)
    spec = hands.load_hand_spec(record.hand)
    q = spec.joint_vector(record.joints)
    assert Verifier(spec, obj, LIFT).verify(record.X_OH(), q).passed
    opened = Verifier(spec, obj, LIFT).verify(record.X_OH(), spec.open_pose)
    assert not opened.passed and opened.reason


def test_dexgraspbench_protocol_resets_and_tests_six_directions(panda_verifier, can):
    verifier = Verifier("panda", can, DEXGRASPBENCH)
    X_OH, q = panda_side_grasp(can)
    result = verifier.verify(X_OH, q)
    assert result.protocol == "dexgraspbench"
    assert [phase.name for phase in result.phases] == ["+x", "-x", "+y", "-y", "+z", "-z"]
    assert result.passed, result.reason


def test_motion_from_start_counts_the_squeeze_settling_against_the_limits(can):
    """Off-centre by 1 cm, the Panda's squeeze slides the can about 1 cm to centre it: measured from
    the squeezed pose (the default) the load phases barely move it; measured from the start
    (DexGraspBench's reference) every phase carries that centimetre, and a 5 mm limit fails it."""
    X_OH, q = panda_side_grasp(can, opening_margin_m=0.012, offset_O=(0.0, 0.01, 0.0))
    two_directions = DEXGRASPBENCH.trials[:2]
    from_squeeze = dataclasses.replace(DEXGRASPBENCH, name="from_squeeze", trials=two_directions)
    from_start = dataclasses.replace(from_squeeze, name="from_start", motion_from="start")
    settled = Verifier("panda", can, from_squeeze).verify(X_OH, q)
    carried = Verifier("panda", can, from_start).verify(X_OH, q)
    assert settled.passed and carried.passed
    assert all(phase.max_translation_m < 0.002 for phase in settled.phases)
    assert all(phase.max_translation_m > 0.008 for phase in carried.phases)
    strict = dataclasses.replace(from_start, max_translation_m=0.005)
    failed = Verifier("panda", can, strict).verify(X_OH, q)
    assert not failed.passed and failed.reason.startswith("slipped")
    assert Verifier("panda", can, dataclasses.replace(strict, motion_from="squeeze")).verify(X_OH, q).passed


def test_a_protocol_object_mass_replaces_the_objects_own_in_the_simulation(can):
    protocol = dataclasses.replace(DEXGRASPBENCH, name="dgb_0.1kg", object_mass_kg=0.1)
    verifier = Verifier("panda", can, protocol)
    simulated = verifier.object_body.default_mass()
    assert simulated == pytest.approx(0.1) and can.mass_kg != pytest.approx(0.1, rel=0.05)
    assert np.allclose(verifier.object.inertia_O, can.inertia_O * 0.1 / can.mass_kg)
    assert np.array_equal(verifier.object.vertices_O, can.vertices_O) and np.array_equal(verifier.object.com_O, can.com_O)
    assert Verifier("panda", can, DEXGRASPBENCH).object_body.default_mass() == pytest.approx(can.mass_kg)


def test_protocol_rejects_unknown_motion_reference_and_non_positive_mass():
    with pytest.raises(ValueError, match="motion_from"):
        dataclasses.replace(DEXGRASPBENCH, motion_from="lift")
    for mass in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="object_mass_kg"):
            dataclasses.replace(DEXGRASPBENCH, object_mass_kg=mass)


def test_protocols_are_configs():
    assert set(PROTOCOLS) == {"lift", "dexgraspbench", "dexgraspbench-squeeze"}
    tighter = dataclasses.replace(LIFT, name="lift_tight", max_translation_m=0.005)
    assert tighter.trials == LIFT.trials and tighter.max_translation_m == 0.005
    with pytest.raises(ValueError, match="known"):
        get_protocol("nonsense")


def test_dexgraspbench_squeeze_is_dexgraspbench_without_its_load_phases():
    assert DEXGRASPBENCH_SQUEEZE.trials == ((),)
    assert not DEXGRASPBENCH_SQUEEZE.support_during_squeeze and DEXGRASPBENCH_SQUEEZE.scene == DEXGRASPBENCH.scene
    assert DEXGRASPBENCH_SQUEEZE.squeeze_duration_s == DEXGRASPBENCH.squeeze_duration_s
    assert get_protocol("dexgraspbench-squeeze") is DEXGRASPBENCH_SQUEEZE


def test_a_grasp_the_supported_lift_keeps_is_pushed_away_by_the_free_squeeze_as_in_dexgraspbench():
    """A kept Jaco grasp of the library cup (synthesis at a916942): it passes `lift`, whose squeeze
    holds the object on a soft support; without the support the squeeze turns the cup 47 deg,
    and the squeeze check alone says so at 0.4 s of simulated time, with dexgraspbench's reason."""
    from graspopt.record import read_records

    (_, record), = read_records(FIXTURES / "grasps" / "jaco_cup_pushed_in_free_squeeze.jsonl")[0]
    spec, cup = hands.load_hand_spec(record.hand), record.object.load()
    q = spec.joint_vector(record.joints)
    assert Verifier(spec, cup, LIFT).verify(record.X_OH(), q).passed
    squeeze = Verifier(spec, cup, DEXGRASPBENCH_SQUEEZE).verify(record.X_OH(), q)
    full = Verifier(spec, cup, DEXGRASPBENCH).verify(record.X_OH(), q)
    assert not squeeze.passed and squeeze.reason.startswith("pushed away while squeezing")
    assert squeeze.reason == full.reason and not full.passed
    assert squeeze.sim_time_s == pytest.approx(0.4) and squeeze.phases == []


def test_the_free_squeeze_passes_a_centred_panda_grasp_without_load_phases(can):
    X_OH, q = panda_side_grasp(can)
    result = Verifier("panda", can, DEXGRASPBENCH_SQUEEZE).verify(X_OH, q)
    assert result.passed, result.reason
    assert result.phases == [] and result.contacts_after_squeeze >= 2


def test_minimum_jerk_lift_integrates_to_its_height():
    times = np.linspace(0.0, 1.0, 20001)
    acceleration = np.array([minimum_jerk_acceleration(t, 1.0, 0.1) for t in times])
    velocity = np.cumsum(acceleration) * (times[1] - times[0])
    height = np.sum(velocity) * (times[1] - times[0])
    assert velocity[-1] == pytest.approx(0.0, abs=1e-3)
    assert height == pytest.approx(0.1, rel=1e-2)


def test_a_closed_gripper_prediction_fails_at_its_recorded_opening_but_holds_from_a_pregrasp(can):
    """A wrist pose with width 0 (a Contact-GraspNet-style prediction): executed as recorded the
    fingers start inside the can; executed open-then-close from a pre-grasp it holds."""
    X_OH, _ = panda_side_grasp(can)
    closed = np.zeros(2)
    as_recorded = Verifier("panda", can, LIFT).verify(X_OH, closed)
    assert not as_recorded.passed and as_recorded.reason.startswith("penetrating at start")
    pregrasp = Verifier("panda", can, get_protocol("lift+pregrasp")).verify(X_OH, closed)
    assert pregrasp.passed, pregrasp.reason
    assert pregrasp.protocol == "lift+pregrasp" and pregrasp.initial_penetration_cm == 0.0


def test_pregrasp_protocols_are_named_variants_of_every_protocol():
    for name in PROTOCOLS:
        variant = get_protocol(name + "+pregrasp")
        assert variant.start_from == "pregrasp" and variant.trials == PROTOCOLS[name].trials
    with pytest.raises(ValueError, match="unknown verification protocol"):
        get_protocol("lift+pregrasp+pregrasp")


def test_pregrasp_opening_by_margin_opens_the_recorded_joints_within_limits():
    from graspopt.verification import pregrasp_joints

    spec = hands.load_hand_spec("panda")
    protocol = dataclasses.replace(get_protocol("lift+pregrasp"), pregrasp_opening="margin")
    q = pregrasp_joints(spec, np.array([0.01, 0.01]), protocol, {"panda_finger_joint1", "panda_finger_joint2"})
    np.testing.assert_allclose(q, [0.02, 0.02])
    q = pregrasp_joints(spec, np.array([0.035, 0.035]), protocol, {"panda_finger_joint1", "panda_finger_joint2"})
    np.testing.assert_allclose(q, [0.04, 0.04])  # clipped at the upper limit
