"""graspopt.geometry: rotations and bases are orthonormal, right-handed and give known answers."""

import math

import numpy as np
import pytest

from graspopt import geometry
from graspopt.geometry import (
    approach_pose, axis_angle_matrix, frame_from_xy, frame_from_xz, rotation_between, tangent_basis, tangent_bases,
    tangent_component, tilted)


def _units(count: int, seed: int) -> np.ndarray:
    directions = np.random.default_rng(seed).normal(size=(count, 3))
    # The axes themselves and near-x directions exercise the helper switch.
    directions = np.vstack([directions, np.eye(3), -np.eye(3), [[0.9, 0.05, 0.0], [0.95, 0.0, 0.31]]])
    return directions / np.linalg.norm(directions, axis=1, keepdims=True)


def _assert_rotation(R: np.ndarray) -> None:
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)


def test_axis_angle_known_answers():
    np.testing.assert_allclose(axis_angle_matrix([0, 0, 1], math.pi / 2) @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(axis_angle_matrix([0, 0, 5.0], math.pi / 2) @ [0, 1, 0], [-1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(axis_angle_matrix([1, 0, 0], 0.0), np.eye(3), atol=0)
    axis = np.array([1.0, 2.0, 3.0])
    R = axis_angle_matrix(axis, 0.7)
    _assert_rotation(R)
    np.testing.assert_allclose(R @ axis, axis, atol=1e-14)
    assert np.arccos((np.trace(R) - 1) / 2) == pytest.approx(0.7)


@pytest.mark.parametrize("seed", [0, 1])
def test_rotation_between_maps_a_onto_b_with_the_smallest_angle(seed):
    units = _units(40, seed)
    for a, b in zip(units, units[::-1]):
        R = rotation_between(a, b)
        _assert_rotation(R)
        np.testing.assert_allclose(R @ a, b, atol=1e-12)
        angle = np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))
        assert angle == pytest.approx(np.arccos(np.clip(a @ b, -1, 1)), abs=1e-7)


def test_rotation_between_parallel_and_antiparallel_vectors():
    for a in _units(10, 3):
        np.testing.assert_array_equal(rotation_between(a, a), np.eye(3))
        R = rotation_between(a, -a)
        _assert_rotation(R)
        np.testing.assert_allclose(R @ a, -a, atol=1e-12)
    # Along x, the half turn is about a x y (the x helper is parallel).
    R = rotation_between(np.array([1.0, 0, 0]), np.array([-1.0, 0, 0]))
    np.testing.assert_allclose(R, np.diag([-1.0, -1.0, 1.0]), atol=1e-15)


def test_tangent_basis_is_a_right_handed_orthonormal_frame_with_the_normal():
    for n in _units(60, 4):
        u, v = tangent_basis(n)
        _assert_rotation(np.column_stack([u, v, n]))
    u, v = tangent_basis(np.array([0.0, 0.0, 1.0]))  # helper x: u = z cross x = y
    np.testing.assert_allclose((u, v), ([0, 1, 0], [-1, 0, 0]), atol=0)
    u, v = tangent_basis(np.array([1.0, 0.0, 0.0]))  # x is too aligned with itself: helper y
    np.testing.assert_allclose((u, v), ([0, 0, 1], [0, -1, 0]), atol=0)
    u, _ = tangent_basis(np.array([1.0, 0.0, 0.0]), helpers=(geometry.Z_AXIS, geometry.X_AXIS))
    np.testing.assert_allclose(u, [0, -1, 0], atol=0)


def test_tangent_basis_does_not_modify_its_input():
    n = np.array([0.0, 0.6, 0.8])
    tangent_basis(n)
    np.testing.assert_array_equal(n, [0.0, 0.6, 0.8])


def test_batched_tangent_bases_are_orthonormal_and_use_the_least_aligned_axis():
    normals = _units(80, 5)
    t1, t2 = tangent_bases(normals)
    for a, b, n in zip(t1, t2, normals):
        _assert_rotation(np.column_stack([a, b, n]))
    t1, t2 = tangent_bases(np.array([[0.0, 0.0, 1.0]]))  # least aligned: x; t1 = z cross x = y
    np.testing.assert_allclose((t1[0], t2[0]), ([0, 1, 0], [-1, 0, 0]), atol=0)


def test_tangent_component_removes_exactly_the_normal_part():
    n = np.array([0.0, 0.0, 1.0])
    np.testing.assert_array_equal(tangent_component(np.array([1.0, 2.0, 3.0]), n), [1.0, 2.0, 0.0])
    vectors = np.random.default_rng(8).normal(size=(20, 3))
    for normal in _units(5, 9):
        projected = tangent_component(vectors, normal)
        assert projected.shape == vectors.shape
        np.testing.assert_allclose(projected @ normal, 0.0, atol=1e-12)
        np.testing.assert_allclose(projected + np.outer(vectors @ normal, normal), vectors, atol=1e-12)


def test_tilted_direction_keeps_unit_length_and_its_angle():
    for n in _units(30, 6):
        t = tilted(3.0 * n, 0.4, 1.3)  # any length: normalised
        assert np.linalg.norm(t) == pytest.approx(1.0)
        assert np.arccos(np.clip(t @ n, -1, 1)) == pytest.approx(0.4)
    np.testing.assert_allclose(tilted(np.array([0, 0, 1.0]), math.pi / 2, 0.0), [0, 1, 0], atol=1e-15)


def test_frames_from_two_axes_are_right_handed():
    x, y, z = np.eye(3)
    np.testing.assert_array_equal(frame_from_xy(x, y), np.eye(3))
    np.testing.assert_array_equal(frame_from_xz(x, z), np.eye(3))
    R = axis_angle_matrix([1.0, -2.0, 0.5], 1.1)
    np.testing.assert_allclose(frame_from_xy(R[:, 0], R[:, 1]), R, atol=1e-15)
    np.testing.assert_allclose(frame_from_xz(R[:, 0], R[:, 2]), R, atol=1e-15)


class _Spec:
    approach_axis_H = (0.0, 0.0, 1.0)
    palm_point_H = (0.0, 0.0, 0.05)


def test_approach_pose_puts_the_palm_at_the_standoff_facing_the_surface():
    p_O, n_O = np.array([0.1, 0.0, 0.0]), np.array([2.0, 0.0, 0.0])  # normal of any length
    for roll in (0.0, 0.8):
        X_OH = approach_pose(_Spec(), p_O, n_O, roll, 0.03)
        R = X_OH.rotation().matrix()
        np.testing.assert_allclose(R @ [0, 0, 1], [-1, 0, 0], atol=1e-12)
        np.testing.assert_allclose(X_OH @ np.array(_Spec.palm_point_H), [0.13, 0, 0], atol=1e-12)


def test_approach_pose_lines_the_closing_axis_up_with_the_grip_direction():
    grip = np.array([0.0, 0.6, 0.8])
    X_OH = approach_pose(_Spec(), np.zeros(3), np.array([1.0, 0, 0]), 0.0, 0.02, np.array([1.0, 0, 0]), grip)
    np.testing.assert_allclose(X_OH.rotation().matrix() @ [1, 0, 0], grip, atol=1e-12)
