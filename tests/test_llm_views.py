"""Single-view partial clouds from the simulated depth camera."""

import numpy as np
import pytest

import graspopt  # noqa: F401
from graspopt.objects import make_object
from llm_frontend.pointcloud import cloud_from_object
from llm_frontend.pointcloud import partial_view_cloud
from llm_frontend.views import DepthCamera, depth_view, first_hits


@pytest.fixture(scope="module")
def mug():
    return make_object("mug", 0)


def test_rays_hit_the_nearest_triangle_and_miss_outside():
    near = np.array([[[-1.0, -1.0, 1.0], [1.0, -1.0, 1.0], [0.0, 1.0, 1.0]]])
    far = near + [0.0, 0.0, 2.0]
    directions = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [0.9, 0.0, 0.1]])
    directions = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    depth, face = first_hits(np.zeros(3), directions, np.concatenate([far, near]))
    assert np.isclose(depth[0], 1.0) and face[0] == 1
    assert np.isinf(depth[1]) and face[1] == -1 and face[2] == -1


def test_a_partial_view_lies_on_the_surface_facing_the_camera(mug):
    view = depth_view(mug, seed=3)
    assert len(view.points_O) > 500
    closest, distance, _ = mug.mesh.nearest.on_surface(view.points_O)
    assert np.max(distance) < 1e-6
    normals = mug.mesh.face_normals[view.face_index]
    assert np.all(np.einsum("ij,ij->i", normals, view.eye_O - view.points_O) > 0)


def test_a_partial_cloud_sees_one_side_is_seeded_and_keeps_its_offset(mug):
    cloud = partial_view_cloud(mug, 256, seed=3)
    again = partial_view_cloud(mug, 256, seed=3)
    other = partial_view_cloud(mug, 256, seed=4)
    assert cloud.points_O.shape == (256, 3) and np.array_equal(cloud.points_O, again.points_O)
    assert not np.allclose(cloud.origin_S, other.origin_S)
    on_object = cloud.points_O + cloud.origin_S
    _, distance, _ = mug.mesh.nearest.on_surface(on_object)
    assert np.max(distance) < 1e-6
    assert np.isclose(np.linalg.norm(cloud.normalised, axis=1).max(), 1.0, atol=1e-6)
    # one side: the full cloud has points far from every visible point (the hidden side)
    full = cloud_from_object(mug, 512, 0).points_O
    gap = np.min(np.linalg.norm(full[:, None] - on_object[None], axis=-1), axis=1)
    assert np.mean(gap > 0.01) > 0.2


def test_a_camera_with_bad_settings_is_refused():
    with pytest.raises(ValueError, match="resolution"):
        DepthCamera(resolution=2)
