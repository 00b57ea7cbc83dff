"""A (hand, object) pair with no grasp gets a reason that is true, not a silent zero."""

import pytest
import trimesh

from graspopt import hands
from graspopt.feasibility import narrowest_piece, opening_m, zero_yield_reason
from graspopt.objects import load_object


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
