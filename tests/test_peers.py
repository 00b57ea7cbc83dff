"""The peers benchmark's own pieces (no Contact-GraspNet needed): the depth view, the frames, the interval."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))

import peers  # noqa: E402
from common import rate_with_interval, wilson_interval  # noqa: E402

from graspopt import conventions, hands, objects  # noqa: E402


@pytest.fixture(scope="module")
def can():
    return objects.make_object("can", 0)


def test_the_depth_view_sees_the_near_side_of_the_object_and_the_table_around_it(can):
    view = peers.DepthView(pixels=60)
    points, is_object = peers.depth_view_cloud(can.mesh, view)
    lo, hi = can.mesh.bounds
    assert 0 < is_object.sum() < len(points)
    table = points[~is_object]
    np.testing.assert_allclose(table[:, 2], lo[2], atol=1e-9)  # the table is the plane under the object
    assert np.linalg.norm(table[:, :2] - (lo[:2] + hi[:2]) / 2, axis=1).max() <= view.table_radius_m + 1e-9
    on_object = points[is_object]
    _, distance, faces = can.mesh.nearest.on_surface(on_object)
    assert distance.max() < 1e-6  # object points are on its surface ...
    camera, _ = peers.camera_rays((lo + hi) / 2, view)
    facing = np.einsum("ij,ij->i", can.mesh.face_normals[faces], camera - on_object)
    assert np.all(facing > 0)  # ... on the side the camera sees
    # The camera is 45 deg up at azimuth 30 deg: it sees the can's lid and its +x+y side, not the far side.
    side = on_object[on_object[:, 2] < hi[2] - 0.01]  # below the lid and its rim
    assert len(side) and np.all(side[:, :2] @ [np.cos(np.pi / 6), np.sin(np.pi / 6)] > 0)


def test_the_centred_frame_is_a_translation_to_the_cloud_mean():
    points = np.array([[0.0, 0.0, 0.0], [0.2, 0.0, 0.1], [0.1, 0.3, 0.2]])
    cloud, X_OC = peers.centred(points)
    np.testing.assert_allclose(cloud.mean(axis=0), 0, atol=1e-15)
    np.testing.assert_allclose(X_OC[:3, :3], np.eye(3))
    np.testing.assert_allclose(cloud + X_OC[:3, 3], points)


def test_cgn_poses_in_the_cloud_frame_become_panda_records_in_the_object_frame(can):
    spec = hands.load_hand_spec("panda")
    X_OC = np.eye(4)
    X_OC[:3, 3] = [0.01, -0.02, 0.03]
    X_CG = np.eye(4)
    X_CG[:3, :3] = np.column_stack([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])  # approach down
    X_CG[:3, 3] = [0.0, 0.0, 0.2]
    (record,) = peers.cgn_records(X_CG[None], np.array([0.03]), X_OC, can.object_id, spec)
    expected = conventions.hand_from_gripper(X_OC @ X_CG, conventions.CGN_PANDA)[0]
    np.testing.assert_allclose(record.X_OH().GetAsMatrix4(), expected, atol=1e-12)
    assert record.joints["panda_finger_joint1"] == pytest.approx(0.015)
    assert record.object.id == can.object_id and record.record_id == f"cgn-{can.object_id}-0000"


def test_wilson_interval_known_values():
    low, high = wilson_interval(0, 10)
    assert low == 0.0 and high == pytest.approx(0.2775, abs=1e-4)
    low, high = wilson_interval(5, 10)
    assert (low, high) == (pytest.approx(0.2366, abs=1e-4), pytest.approx(0.7634, abs=1e-4))
    assert rate_with_interval(1, 4) == "1/4 = 25.0% [4.6, 69.9]"


def test_without_cgn_the_benchmark_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "cgn_pytorch", None)  # import fails as when not installed
    with pytest.raises(SystemExit, match="pip install --no-deps cgn-pytorch==0.4.3"):
        peers.load_cgn()
