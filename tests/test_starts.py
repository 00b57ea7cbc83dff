"""Antipodal starts (`graspopt.starts`): pairs from the mesh alone, poses around them, batched pruning."""

import math

import numpy as np
import pytest
import trimesh
from pydrake.math import RigidTransform

import graspopt  # noqa: F401
from graspopt import objects, starts
from graspopt.record import read_records
from graspopt.synthesize import SynthesisConfig, synthesize


def box_samples(extents, count=2000, seed=0):
    mesh = trimesh.creation.box(extents=extents)
    points, faces = trimesh.sample.sample_surface(mesh, count, seed=seed)
    return np.asarray(points), np.asarray(mesh.face_normals[faces])


@pytest.fixture(scope="module")
def imported_box(tmp_path_factory):
    """A 3 x 10 x 8 cm box imported from a mesh file, as a user's mesh: no category, no shape hints."""
    path = tmp_path_factory.mktemp("box") / "slab.obj"
    trimesh.creation.box(extents=(0.03, 0.10, 0.08)).export(path)
    return objects.load_object(path)


def test_pairs_within_the_aperture_run_across_the_thin_side_of_a_slab():
    points, normals = box_samples((0.03, 0.20, 0.20))
    i, j, quality = starts.antipodal_pairs(points, normals, np.arange(0, 2000, 7), 0.0, 0.08, 0.35)
    assert len(i) > 20
    direction = points[j] - points[i]
    distance = np.linalg.norm(direction, axis=1)
    assert (distance <= 0.08).all()
    # Only opposite x faces are within 8 cm of each other with opposed normals.
    np.testing.assert_allclose(np.abs(normals[i][:, 0]), 1.0)
    np.testing.assert_allclose(normals[i], -normals[j])
    assert (quality >= math.cos(0.35) - 1e-12).all()


def test_no_pairs_when_the_object_is_wider_than_the_aperture_everywhere():
    points, normals = box_samples((0.12, 0.12, 0.12))
    i, _, _ = starts.antipodal_pairs(points, normals, np.arange(0, 2000, 5), 0.0, 0.08, 0.35)
    assert len(i) == 0


def test_pair_poses_put_the_closing_axis_on_the_pair_and_the_grasp_centre_at_its_midpoint():
    frame = starts.HandFrame(closing_H=np.array([0.0, 1.0, 0.0]), approach_H=np.array([0.0, 0.0, 1.0]),
                             centre_H=np.array([0.0, 0.0, 0.1]), aperture_open_m=0.08, aperture_closed_m=0.0,
                             open_points_H=np.zeros((1, 3)))
    p_i, p_j = np.array([0.01, 0.0, 0.02]), np.array([0.01, 0.05, 0.02])
    poses = starts.pair_poses(frame, p_i, p_j, approach_directions=4, phase_rad=0.3)
    assert len(poses) == 8
    for X in poses:
        R = X.rotation().matrix()
        np.testing.assert_allclose(abs(R @ frame.closing_H @ np.array([0.0, 1.0, 0.0])), 1.0, atol=1e-12)
        np.testing.assert_allclose(R @ frame.approach_H @ np.array([0.0, 1.0, 0.0]), 0.0, atol=1e-12)
        np.testing.assert_allclose(X @ frame.centre_H, 0.5 * (p_i + p_j), atol=1e-12)


def test_clearance_is_the_smallest_signed_distance_of_the_posed_samples():
    box = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    frame = starts.HandFrame(np.array([1.0, 0, 0]), np.array([0, 0, 1.0]), np.zeros(3), 0.1, 0.0,
                             open_points_H=np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.01]]))
    poses = [RigidTransform([0.0, 0.0, 0.1]), RigidTransform([0.0, 0.0, 0.04])]
    np.testing.assert_allclose(starts.clearances(frame, poses, box), [0.05, -0.01], atol=1e-12)


def test_panda_start_on_an_imported_box_is_collision_free_and_closes_across_its_thin_side(imported_box):
    from graspopt.hands import HandKinematics, load_hand_spec

    spec = load_hand_spec("panda")
    frame = starts.hand_frame(HandKinematics(spec), 256)
    assert 0.075 < frame.aperture_open_m < 0.085  # the Panda opens 8 cm
    surface = objects.sample_surface(imported_box, 2048, seed=0)
    found = starts.antipodal_starts(frame, surface, np.ones(len(surface.points_O), bool), imported_box.mesh,
                                    np.random.default_rng(0), count=1)
    assert found
    X = found[0]
    closing_O = X.rotation().matrix() @ frame.closing_H
    assert abs(closing_O[0]) > math.cos(0.35)  # across the 3 cm side, the only one within the aperture
    assert starts.clearances(frame, [X], imported_box.mesh)[0] >= starts.AntipodalConfig().min_gap_m


@pytest.mark.slow
def test_antipodal_starts_give_the_panda_verified_grasps_the_same_for_the_same_seed(tmp_path):
    config = SynthesisConfig(attempts_per_batch=3, max_batches=1, starts="antipodal")
    ref = objects.make_object("can", 0).object_id
    first = synthesize(["panda"], [ref], 3, 0, tmp_path / "a", config, progress=False)
    second = synthesize(["panda"], [ref], 3, 0, tmp_path / "b", config, progress=False)
    kept = [r for _, r in read_records(tmp_path / "a" / "grasps.jsonl")[0]]
    again = [r for _, r in read_records(tmp_path / "b" / "grasps.jsonl")[0]]
    assert first["rows"][0]["verified"] >= 1
    assert [(r.position_m.tolist(), r.quaternion_wxyz.tolist(), r.joints) for r in kept] == \
           [(r.position_m.tolist(), r.quaternion_wxyz.tolist(), r.joints) for r in again]
    assert all(r.metrics["verification"]["passed"] and r.metrics["penetration_cm"] <= 0.1 for r in kept)
    assert second["config"]["starts"] == "antipodal"


def test_each_hand_starts_as_its_spec_says_by_default():
    from graspopt.hands import load_hand_spec

    config = SynthesisConfig()
    assert config.starts == "auto"
    assert {hand: config.starts_for(load_hand_spec(hand)) for hand in ("allegro", "barrett", "jaco", "panda", "shadow")} \
        == {"allegro": "surface", "barrett": "both", "jaco": "surface", "panda": "both", "shadow": "antipodal"}
    assert SynthesisConfig(starts="surface").starts_for(load_hand_spec("panda")) == "surface"


def test_the_allegro_thumb_and_its_fingers_sit_on_opposite_sides_of_the_closing_axis():
    from graspopt.hands import HandKinematics, load_hand_spec

    sides = dict(starts.hand_frame(HandKinematics(load_hand_spec("allegro")), 64).finger_sides)
    assert set(sides) == {"thumb", "index", "middle", "ring"}
    assert sides["thumb"] != 0 and all(sides[f] == -sides["thumb"] for f in ("index", "middle"))


def test_a_pair_across_two_faces_puts_the_side_asked_for_on_the_second_face(imported_box):
    """Pairs restricted to first point on -x and second on +x; with one sign, the +1 side of the
    hand's closing axis faces the +x face."""
    from graspopt.hands import HandKinematics, load_hand_spec

    frame = starts.hand_frame(HandKinematics(load_hand_spec("panda")), 256)
    surface = objects.sample_surface(imported_box, 2048, seed=0)
    minus_x = surface.points_O[:, 0] < -0.0149
    plus_x = surface.points_O[:, 0] > 0.0149
    for sign in (1.0, -1.0):
        found = starts.antipodal_starts(frame, surface, minus_x, imported_box.mesh, np.random.default_rng(0),
                                        count=3, second_mask=plus_x, signs=(sign,))
        assert found
        for X in found:
            closing_O = X.rotation().matrix() @ frame.closing_H
            assert sign * closing_O[0] > math.cos(0.35)
    # No pair has both points on the same face: restricted to -x and -x, there is none.
    assert starts.antipodal_starts(frame, surface, minus_x, imported_box.mesh, np.random.default_rng(0),
                                   second_mask=minus_x) == []


def test_both_starts_offer_the_antipodal_start_first_then_the_surface_rolls(monkeypatch):
    from graspopt import attempt
    from graspopt.attempt import BatchTask, run_batch

    ref = objects.make_object("can", 0).object_id
    offered: dict[str, list] = {}

    def capture(mode):
        def ranked(task, bench, closed, reasons):
            offered.setdefault(mode, []).append(closed)
            reasons.append("too_few_contacts")  # stop the attempt here: only the starts are looked at
            return iter(())
        return ranked

    for mode in ("antipodal", "both"):
        monkeypatch.setattr(attempt, "_ranked", capture(mode))
        run_batch(BatchTask("panda", ref, 0, 0, SynthesisConfig(attempts_per_batch=1, max_batches=1, starts=mode)))
    antipodal, both = offered["antipodal"][0], offered["both"][0]
    assert len(antipodal) == 1 and len(both) >= 3  # one antipodal start, then the surface start's rolls
    assert np.allclose(both[0].X_OH.GetAsMatrix4(), antipodal[0].X_OH.GetAsMatrix4()) and np.allclose(both[0].q, antipodal[0].q)
