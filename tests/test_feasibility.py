"""A (hand, object) pair with no grasp gets a reason that is true, not a silent zero."""

import numpy as np
import pytest
import trimesh

from graspopt import hands
from graspopt.feasibility import (
    PayloadProbe, fingertip_hold_N, fingertip_squeeze_N, narrowest_piece, opening_m, payload_probe, peak_load_N,
    with_mass_scaled, zero_yield_reason)
from graspopt.objects import ObjectError, load_object


@pytest.fixture(scope="module")
def panda():
    spec = hands.load_hand_spec("panda")
    return spec, hands.HandKinematics(spec)


def _box(tmp_path, size):
    path = tmp_path / f"box_{'x'.join(str(s) for s in size)}.obj"
    trimesh.creation.box(size).export(path)
    return load_object(path, density_kg_m3=200.0)


def test_the_panda_opens_eight_centimetres_between_its_pads(panda):
    spec, kinematics = panda
    assert opening_m(kinematics) == pytest.approx(0.08, abs=1e-3)


def test_an_object_wider_than_the_opening_everywhere_is_said_to_be(panda, tmp_path):
    spec, kinematics = panda
    cube = _box(tmp_path, (0.15, 0.15, 0.15))
    width, _ = narrowest_piece(cube)
    assert width == pytest.approx(0.15, rel=0.02)
    reason = zero_yield_reason(spec, kinematics, cube, {"attempts": 16, "approach_failed": 16})
    assert reason.startswith("every part of the object is wider than the panda's 8.0 cm opening")


def test_an_object_that_fits_gets_the_attempts_most_frequent_rejection(panda, tmp_path):
    spec, kinematics = panda
    slab = _box(tmp_path, (0.10, 0.10, 0.03))
    reason = zero_yield_reason(spec, kinematics, slab,
                               {"attempts": 16, "failed_verification": 9, "not_force_closure": 5})
    assert "most often the grasps slipped in the simulated lift (9 of 16)" in reason
    assert "about 3.0 cm across" in reason


@pytest.fixture(scope="module")
def allegro():
    spec = hands.load_hand_spec("allegro")
    return spec, hands.HandKinematics(spec)


def test_the_panda_squeezes_with_its_one_100_newton_actuator_shared_by_both_fingers(panda):
    spec, kinematics = panda
    # One actuator (effort 100 N) drives both fingers through the coupler: 50 N per pad, 100 N in total.
    assert fingertip_squeeze_N(kinematics, 0.5) == pytest.approx(100.0, rel=1e-6)
    assert fingertip_hold_N(kinematics) == pytest.approx(0.6 * 100.0, rel=1e-6)


def test_the_lift_protocol_peaks_at_gravity_plus_its_10_m_per_s2_disturbance():
    assert peak_load_N(1.0, "lift") == pytest.approx(9.81 + 10.0)
    assert peak_load_N(1.0, "dexgraspbench") == pytest.approx(10.0)  # gravity off


def test_a_weak_hand_lifting_a_heavy_object_is_told_its_fingertips_alone_cannot_hold_it(allegro, tmp_path):
    spec, kinematics = allegro
    heavy = load_object(trimesh_box(tmp_path, 0.06), density_kg_m3=1.5 / 0.06**3)
    stats = {"attempts": 16, "failed_verification": 12, "projection_failed": 4}
    reason = zero_yield_reason(spec, kinematics, heavy, stats)
    assert heavy.mass_kg == pytest.approx(1.5, rel=1e-3)
    assert "peak load (29.7 N for 1.500 kg) is 2.6 times what a fingertip grip at the allegro's" in reason
    assert "only a grasp that also bears on the palm or the inner links can hold it" in reason  # not "cannot"
    assert "rejections by stage: 12 failed_verification, 4 projection_failed" in reason
    light = load_object(trimesh_box(tmp_path, 0.06), density_kg_m3=0.1 / 0.06**3)
    assert "times what a fingertip grip" not in zero_yield_reason(spec, kinematics, light, stats)
    also = zero_yield_reason(spec, kinematics, light, {**stats, "failed_also_verification": 5})
    assert "(of the failed_verification, 5 passed the lift protocol and failed a further one" in also


def test_the_allegro_grip_estimate_is_below_a_kilogram_under_the_lift_load(allegro):
    # 16 joints at 0.7 N m with ~5-10 cm levers: a fingertip grip holds far less than 1 kg x 19.8 m/s^2.
    spec, kinematics = allegro
    assert 5.0 < fingertip_hold_N(kinematics) < peak_load_N(1.0)


def trimesh_box(tmp_path, side):
    path = tmp_path / f"cube_{side}.obj"
    trimesh.creation.box((side, side, side)).export(path)
    return path


def test_a_probe_that_held_says_the_object_is_too_heavy_and_one_that_did_not_says_weight_is_not_why():
    held = PayloadProbe(mass_kg=1.57, grasps=2, simulations=6, held_kg=0.589, slipped_kg=0.785)
    assert held.sentence() == (
        "re-simulated with the object made lighter (same shape, density scaled), the best of the 2 grasps that "
        "held longest in the lift protocol holds it at 0.589 kg and slips at 0.785 kg, against its 1.570 kg: "
        "the grasps found are too weak for its weight")
    none = PayloadProbe(mass_kg=1.0, grasps=1, simulations=3, held_kg=None, slipped_kg=0.125)
    assert none.sentence().endswith("the grasp that held longest in the lift protocol slips even at 0.125 kg (12% "
                                    "of its 1.000 kg): it does not hold whatever the weight, so the weight is not why")


def test_the_probe_sentence_comes_before_the_fingertip_estimate_in_the_reason(panda, tmp_path):
    spec, kinematics = panda
    slab = _box(tmp_path, (0.10, 0.10, 0.03))
    probe = PayloadProbe(mass_kg=slab.mass_kg, grasps=2, simulations=6, held_kg=None, slipped_kg=0.01)
    reason = zero_yield_reason(spec, kinematics, slab, {"attempts": 16, "failed_verification": 16}, probe=probe)
    assert "16 failed_verification; re-simulated with the object made lighter" in reason
    assert reason.index("so the weight is not why") < reason.index("fingertip grip")
    assert "re-simulated" not in zero_yield_reason(spec, kinematics, slab, {"attempts": 16, "failed_verification": 16})


def test_scaling_the_mass_keeps_shape_and_centre_and_scales_inertia(tmp_path):
    obj = _box(tmp_path, (0.10, 0.06, 0.03))
    heavy = with_mass_scaled(obj, 4.0)
    assert heavy.mass_kg == 4.0 * obj.mass_kg and heavy.density_kg_m3 == 4.0 * obj.density_kg_m3
    assert np.array_equal(heavy.inertia_O, 4.0 * obj.inertia_O)
    assert np.array_equal(heavy.com_O, obj.com_O) and np.array_equal(heavy.vertices_O, obj.vertices_O)
    assert heavy.object_id == obj.object_id


def test_an_object_cannot_be_given_a_mass_that_is_not_a_positive_number(tmp_path):
    obj = _box(tmp_path, (0.10, 0.06, 0.03))
    assert obj.with_mass(0.1).mass_kg == 0.1
    for mass in (0.0, -0.2, float("nan"), float("inf")):
        with pytest.raises(ObjectError, match="positive number of kg"):
            obj.with_mass(mass)


@pytest.mark.slow
def test_the_probe_finds_that_a_dataset_grasp_holds_its_object_at_its_own_mass_but_not_sixteen_times_it():
    # A stored Panda grasp passed the lift on its bottle. On the same bottle made 16 times heavier it
    # slips; bisecting the mass over four steps (resolution 1/16) must find a mass it holds, at least the
    # bottle's own (the 1/16 step reproduces it exactly), and below the heavy one.
    from graspopt.dataset import load_records
    from graspopt.verification import Verifier

    record = sorted(load_records("data/multigraspset_mini", hand="panda", split="train"), key=lambda r: r.record_id)[0]
    spec, obj = hands.load_hand_spec("panda"), record.object.load()
    X_OH, q = record.X_OH(), spec.joint_vector(record.joints)
    heavy = with_mass_scaled(obj, 16.0)
    assert not Verifier(spec, heavy, "lift").verify(X_OH, q).passed  # the premise: it slips when heavy
    probe = payload_probe(spec, heavy, [(X_OH, q)], "lift", steps=4)
    assert probe.simulations == 4 and probe.grasps == 1
    assert obj.mass_kg <= probe.held_kg < heavy.mass_kg
    assert probe.held_kg < probe.slipped_kg <= heavy.mass_kg
    for kg, passes in ((probe.held_kg, True), (probe.slipped_kg, False)):  # both ends are what they say
        fraction = round(kg / heavy.mass_kg * 16) / 16
        assert Verifier(spec, with_mass_scaled(heavy, fraction), "lift").verify(X_OH, q).passed is passes
    assert "the grasps found are too weak for its weight" in probe.sentence()


def test_a_tiny_object_s_weight_and_load_are_not_printed_as_zero():
    from graspopt.feasibility import _kg, _newtons

    assert (_kg(0.00024), _newtons(0.0047)) == ("0.00024", "0.0047")
    assert (_kg(0.202), _newtons(4.04)) == ("0.202", "4.0")  # ordinary sizes keep their fixed decimals
