"""The compiled signed-distance backend (libigl) gives the exact implementation's values and sign."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from graspopt import metrics, objects

igl = pytest.importorskip("igl", reason="libigl is pinned in requirements.lock; install it to test its backend")


def _points_around(mesh: trimesh.Trimesh, count: int, seed: int) -> np.ndarray:
    """Points in a box 10 % larger than the mesh's, and points 0.5 mm either side of its surface."""
    rng = np.random.default_rng(seed)
    low, high = mesh.bounds
    box = low + rng.uniform(-0.1, 1.1, (count, 3)) * (high - low)
    on, face = trimesh.sample.sample_surface(mesh, count, seed=seed)
    offset = mesh.face_normals[face] * rng.choice([-5e-4, 5e-4], size=(count, 1))
    return np.vstack([box, on + offset])


@pytest.mark.parametrize("category", ["mug", "hammer", "box"])
def test_igl_backend_matches_the_exact_query_on_library_meshes(category):
    mesh = objects.make_object(category, 0).mesh
    points = _points_around(mesh, 400, seed=1)
    exact = metrics._query_mesh(points, mesh).signed_distance
    fast = metrics.signed_distance_to_mesh(points, mesh)
    assert metrics._igl is not None  # the backend under test is the one in use
    np.testing.assert_allclose(fast, exact, rtol=0, atol=1e-9)
    assert (np.sign(fast) == np.sign(exact)).all()


def test_igl_backend_is_positive_outside_and_negative_inside_a_box():
    box = trimesh.creation.box(extents=(0.1, 0.06, 0.04))
    signed = metrics.signed_distance_to_mesh(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.05], [0.06, 0.0, 0.0]]), box)
    np.testing.assert_allclose(signed, [-0.02, 0.03, 0.01], atol=1e-12)


def test_igl_backend_keeps_the_input_checks():
    box = trimesh.creation.box()
    with pytest.raises(ValueError):
        metrics.signed_distance_to_mesh(np.array([[np.inf, 0.0, 0.0]]), box)
    assert metrics.signed_distance_to_mesh(np.zeros((0, 3)), box).shape == (0,)
