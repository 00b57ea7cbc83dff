"""Importers of other grasp conventions: Contact-GraspNet Panda 4x4 poses, X_OH matrices, DexGraspNet dicts."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from graspopt import conventions, hands
from graspopt.dataset import load_records
from graspopt.dataset.cli import main
from graspopt.dataset.convert import (
    from_dexgraspnet, from_gripper_poses, object_reference, to_dexgraspnet, to_gripper_poses)
from graspopt.record import read_records, validate_record

DATASET = Path(__file__).resolve().parent.parent / "data" / "multigraspset_mini"
CGN = conventions.CGN_PANDA


@pytest.fixture(scope="module")
def panda():
    return hands.load_hand_spec("panda")


def _pose(R, p):
    X = np.eye(4)
    X[:3, :3], X[:3, 3] = R, p
    return X


def top_down_cgn_grasp():
    """A hand-written CGN pose: approach straight down (G's z = -z_O), closing along x_O
    (G's x = +x_O, so G's y = z x x = -y_O), contact midpoint at (0.01, 0.02, 0.10) m."""
    R_OG = np.column_stack([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])
    return _pose(R_OG, [0.01, 0.02, 0.10 + 0.1034])


def test_the_cgn_frame_is_the_panda_hand_frame_turned_a_quarter_turn_about_the_approach():
    # G's closing x is H's y (the Panda fingers slide along y), G's approach z is H's z, G's
    # y = z x x is H's -x; G's origin is 0.25 mm above H's: 0.10365 m (our pads) - 0.1034 m.
    expected = _pose([[0, -1, 0], [1, 0, 0], [0, 0, 1]], [0, 0, 0.0584 + 0.04525 - 0.1034])
    np.testing.assert_allclose(conventions.X_HG(CGN), expected, atol=1e-15)


def test_a_hand_computed_cgn_pose_gives_the_hand_computed_panda_pose():
    X_OH = conventions.hand_from_gripper(top_down_cgn_grasp(), CGN)[0]
    # By hand: z_H = z_G = -z_O; y_H = x_G = +x_O; x_H = y_H x z_H = +y_O; the pads' centre
    # 0.10365 m along z_H lands on the contact midpoint, so H is 0.10365 m above it.
    expected = _pose(np.column_stack([[0, 1.0, 0], [1.0, 0, 0], [0, 0, -1.0]]), [0.01, 0.02, 0.10 + 0.10365])
    np.testing.assert_allclose(X_OH, expected, atol=1e-12)


def test_the_imported_panda_closes_on_the_cgn_contact_midpoint_along_the_cgn_closing_axis(panda):
    from pydrake.math import RigidTransform

    (record,) = from_gripper_poses(top_down_cgn_grasp(), 0.05, panda, object_reference("can"), CGN)
    tips = hands.HandKinematics(panda).fingertip_positions(record.X_OH(), panda.joint_vector(record.joints))
    left, right = tips["left"], tips["right"]
    np.testing.assert_allclose((left + right) / 2, [0.01, 0.02, 0.10], atol=1e-9)
    across = (left - right) / np.linalg.norm(left - right)
    np.testing.assert_allclose(np.abs(across), [1, 0, 0], atol=1e-9)  # CGN's closing axis, x_O
    assert record.joints == {"panda_finger_joint1": 0.025, "panda_finger_joint2": 0.025}
    assert isinstance(record.X_OH(), RigidTransform) and record.provenance["width_clipped"] is False


def test_widths_beyond_the_gripper_are_clipped_and_flagged(panda):
    records = from_gripper_poses(np.stack([top_down_cgn_grasp()] * 3), [-0.01, 0.08, 0.12], panda,
                                 object_reference("can"), CGN)
    assert [r.joints["panda_finger_joint1"] for r in records] == [0.0, 0.04, 0.04]
    assert [r.provenance["width_clipped"] for r in records] == [True, False, True]
    assert [r.record_id for r in records] == ["can-0000", "can-0001", "can-0002"]


def test_poses_that_are_not_rigid_transforms_are_refused():
    bad = top_down_cgn_grasp()
    bad[:3, :3] *= 1.1
    with pytest.raises(conventions.ConventionError, match="not a rotation"):
        conventions.hand_from_gripper(bad, CGN)
    with pytest.raises(conventions.ConventionError, match=r"\(N, 4, 4\)"):
        conventions.hand_from_gripper(np.zeros((2, 3, 4)), CGN)


def _same_pose_and_joints(imported, original, joints=True):
    assert len(imported) == len(original)
    for a, b in zip(imported, original):
        np.testing.assert_allclose(a.X_OH().GetAsMatrix4(), b.X_OH().GetAsMatrix4(), atol=1e-9)
        assert a.object == b.object
        if joints:
            assert a.joints.keys() == b.joints.keys()
            np.testing.assert_allclose(list(a.joints.values()), list(b.joints.values()), atol=1e-9)


def _import(tmp_path, *argv):
    out = tmp_path / "imported.jsonl"
    assert main(["import", *argv, "--out", str(out)]) == 0
    records, errors = read_records(out)
    assert not errors
    return [record for _, record in records]


def test_cli_cgn_export_then_import_gives_the_same_grasps(tmp_path):
    originals = load_records(DATASET, hand="panda", split="test")
    by_object = [r for r in originals if r.object == originals[0].object]
    exported = tmp_path / "cgn.npz"
    assert main(["export", "--format", "cgn-4x4", "--dataset", str(DATASET), "--hand", "panda", "--split", "test",
                 "--out", str(exported)]) == 0
    with np.load(exported) as data:
        poses, widths = data["poses"], data["widths"]
    assert poses.shape == (len(originals), 4, 4) and widths.shape == (len(originals),)
    mine = [i for i, r in enumerate(originals) if r.object == by_object[0].object]
    np.savez(tmp_path / "one_object.npz", poses=poses[mine], widths=widths[mine])
    imported = _import(tmp_path, "--format", "cgn-4x4", "--object", by_object[0].object.ref,
                       "--in", str(tmp_path / "one_object.npz"))
    _same_pose_and_joints(imported, by_object)
    spec = hands.load_hand_spec("panda")
    for record in imported:
        validate_record(record, spec)
        assert record.source == "cgn-4x4" and record.provenance["convention"] == "cgn"


def test_cli_matrix_and_dexgraspnet_export_then_import_give_the_same_grasps(tmp_path):
    for hand in ("allegro", "shadow"):
        originals = load_records(DATASET, hand=hand, split="test")
        assert originals
        exported = tmp_path / f"{hand}.npy"
        assert main(["export", "--format", "dexgraspnet", "--dataset", str(DATASET), "--hand", hand,
                     "--split", "test", "--out", str(exported)]) == 0
        imported = _import(tmp_path, "--format", "dexgraspnet", "--hand", hand, "--in", str(exported))
        _same_pose_and_joints(imported, originals)
        assert [r.record_id for r in imported] == [r.record_id for r in originals]
    rows = [i for i, r in enumerate(originals) if r.object == originals[0].object]
    one_object = [originals[i] for i in rows]
    matrices = tmp_path / "X_OH.npy"
    assert main(["export", "--format", "matrix", "--dataset", str(DATASET), "--hand", "shadow", "--split", "test",
                 "--out", str(matrices)]) == 0
    np.save(tmp_path / "one.npy", np.load(matrices)[rows])
    imported = _import(tmp_path, "--format", "matrix", "--hand", "shadow", "--object", one_object[0].object.ref,
                       "--in", str(tmp_path / "one.npy"))
    _same_pose_and_joints(imported, one_object, joints=False)  # the matrix layout has no joints
    assert all(r.joints == dict(zip(r.joints, hands.load_hand_spec("shadow").open_pose)) for r in imported)


def test_dexgraspnet_shadow_names_scale_and_missing_wrist(panda):
    shadow = hands.load_hand_spec("shadow")
    (record,) = load_records(DATASET, hand="shadow", split="test")[:1]
    (grasp,) = to_dexgraspnet([record], shadow)
    grasp["qpos"] = {name.replace("rh_", "robot0:"): value for name, value in grasp["qpos"].items()}
    (imported,) = from_dexgraspnet([grasp], shadow)  # DexGraspNet's own Shadow joint names
    assert imported.joints == record.joints
    with pytest.raises(ValueError, match="scale 2.0"):
        from_dexgraspnet([{**grasp, "scale": 2.0}], shadow)
    with pytest.raises(ValueError, match="WRJTx"):
        from_dexgraspnet([{"qpos": {}, "object_code": "can"}], shadow)
    with pytest.raises(ValueError, match="convention is for 'panda'"):
        to_gripper_poses([record], CGN)


def test_import_user_errors_exit_2_with_one_line(tmp_path, capsys):
    np.save(tmp_path / "flat.npy", np.zeros((3, 16)))
    np.save(tmp_path / "ok.npy", top_down_cgn_grasp()[None])
    cases = [
        ["--format", "cgn-4x4", "--object", "can", "--in", str(tmp_path / "missing.npy")],
        ["--format", "cgn-4x4", "--object", "can", "--in", str(tmp_path / "flat.npy")],
        ["--format", "cgn-4x4", "--in", str(tmp_path / "ok.npy")],
        ["--format", "cgn-4x4", "--object", "can", "--hand", "allegro", "--in", str(tmp_path / "ok.npy")],
        ["--format", "matrix", "--object", "can", "--in", str(tmp_path / "ok.npy")],
        ["--format", "dexgraspnet", "--hand", "allegro", "--in", str(tmp_path / "ok.npy")],
        ["--format", "cgn-4x4", "--object", "can", "--in", str(tmp_path / "ok.npy"), "--width", "nan"],
    ]
    for argv in cases:
        assert main(["import", *argv, "--out", str(tmp_path / "o.jsonl")]) == 2, argv
        err = capsys.readouterr().err.strip()
        assert err.startswith("error: ") and "\n" not in err, err
    assert not (tmp_path / "o.jsonl").exists()


def test_a_frame_pose_moves_camera_frame_predictions_into_the_object_frame(tmp_path):
    X_OC = _pose(np.eye(3), [0.0, 0.0, 0.5])  # a camera 0.5 m above the object, axes aligned
    X_CG = top_down_cgn_grasp()
    X_CG[2, 3] -= 0.5
    np.save(tmp_path / "X_OC.npy", X_OC)
    np.savez(tmp_path / "pred.npz", poses=X_CG[None], widths=[0.05])
    (record,) = _import(tmp_path, "--format", "cgn-4x4", "--object", "can", "--in", str(tmp_path / "pred.npz"),
                        "--frame", str(tmp_path / "X_OC.npy"))
    np.testing.assert_allclose(record.X_OH().GetAsMatrix4(),
                               conventions.hand_from_gripper(top_down_cgn_grasp(), CGN)[0], atol=1e-12)


def test_the_cgn_convention_agrees_with_the_panda_model(panda):
    """The convention's H-side facts are the SDF's: closing along the fingertips' axis, approach
    the spec's, and the pad centre the fingertips' midpoint at every opening."""
    from pydrake.math import RigidTransform

    kinematics = hands.HandKinematics(panda)
    assert abs(float(np.dot(kinematics.closing_axis_H(), CGN.closing_axis_H))) == pytest.approx(1.0, abs=1e-9)
    np.testing.assert_allclose(CGN.approach_axis_H, panda.approach_axis_H)
    for width in (0.0, 0.03, 0.08):
        joints, _ = conventions.width_to_joints(width, panda, CGN)
        tips = kinematics.fingertip_positions(RigidTransform(), panda.joint_vector(joints))
        np.testing.assert_allclose((tips["left"] + tips["right"]) / 2, CGN.pad_centre_H, atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(tips["left"] - tips["right"]), width, atol=1e-12)
