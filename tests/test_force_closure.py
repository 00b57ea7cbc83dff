"""Known-answer tests for graspopt.force_closure, checked against independent references."""

import logging

import numpy as np
import pytest
from scipy.optimize import linprog, minimize, nnls

from graspopt import force_closure
from graspopt.force_closure import (
    Contact,
    ForceClosureConfig,
    evaluate_force_closure,
    ferrari_canny_epsilon,
    grasp_wrench_residual,
    primitive_wrenches,
)

HALF_M = 0.05  # half edge of the test cube


def contact(point, normal) -> Contact:
    return Contact(np.asarray(point, dtype=float), np.asarray(normal, dtype=float))


def cube_face_centre_contacts() -> list[Contact]:
    contacts = []
    for axis in range(3):
        for sign in (1.0, -1.0):
            normal = np.zeros(3)
            normal[axis] = sign
            contacts.append(contact(HALF_M * normal, normal))
    return contacts


def random_sphere_contacts(num: int, seed: int) -> list[Contact]:
    directions = np.random.default_rng(seed).normal(size=(num, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    # Tilt the normals away from radial so that normal forces also produce torques.
    normals = directions + 0.3 * np.random.default_rng(seed + 1).normal(size=(num, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return [contact(HALF_M * d, n) for d, n in zip(directions, normals)]


def reference_epsilon(wrenches: np.ndarray, num_directions: int = 20000, seed: int = 0) -> float:
    """Brute force: epsilon = min over unit u of the support function h(u) = max_i w_i . u.

    Sampled directions give an upper bound; the best samples are then polished by SLSQP on
    min t s.t. W u <= t, |u| = 1. Independent of Qhull.
    """
    directions = np.random.default_rng(seed).normal(size=(num_directions, 6))
    directions = np.vstack([directions, np.eye(6), -np.eye(6)])
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    support = (wrenches @ directions.T).max(axis=0)
    best = []
    for index in np.argsort(support)[:20]:
        x0 = np.r_[directions[index], support[index]]
        solution = minimize(
            lambda x: x[6], x0, method="SLSQP",
            constraints=[{"type": "ineq", "fun": lambda x: x[6] - wrenches @ x[:6]},
                         {"type": "eq", "fun": lambda x: x[:6] @ x[:6] - 1.0}],
            options={"ftol": 1e-12, "maxiter": 200})
        u = solution.x[:6] / np.linalg.norm(solution.x[:6])
        best.append((wrenches @ u).max())
    return max(0.0, float(min(min(best), support.min())))


def ray_lengths(wrenches: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """For each unit direction d: max t with t d in conv(wrenches) (an LP, HiGHS)."""
    m = len(wrenches)
    lengths = []
    for d in directions:
        # variables [lambda (m), t]; maximise t s.t. W^T lambda - t d = 0, sum lambda = 1.
        a_eq = np.vstack([np.c_[wrenches.T, -d], np.r_[np.ones(m), 0.0]])
        result = linprog(np.r_[np.zeros(m), -1.0], A_eq=a_eq, b_eq=np.r_[np.zeros(6), 1.0],
                         bounds=[(0, None)] * m + [(None, None)], method="highs")
        assert result.status == 0
        lengths.append(result.x[-1])
    return np.array(lengths)


def reference_residual(wrenches: np.ndarray) -> float:
    """min ||W^T lambda|| s.t. lambda >= 0, sum lambda = 1, by NNLS with a heavy sum row."""
    weight = 1e4
    a = np.vstack([wrenches.T, weight * np.ones((1, len(wrenches)))])
    lam, _ = nnls(a, np.r_[np.zeros(6), weight])
    lam /= lam.sum()
    return float(np.linalg.norm(wrenches.T @ lam))


def test_primitive_wrenches_have_unit_normal_force_and_scaled_torque():
    contacts = random_sphere_contacts(5, seed=3)
    config = ForceClosureConfig(friction=0.6, num_cone_edges=8)
    wrenches = primitive_wrenches(contacts, config)
    assert wrenches.shape == (5 * 8, 6)
    points = np.array([c.point_O for c in contacts])
    normals = np.array([c.normal_O for c in contacts])
    center = points.mean(axis=0)
    rho = np.linalg.norm(points - center, axis=1).max()
    forces = wrenches[:, :3].reshape(5, 8, 3)
    np.testing.assert_allclose(np.einsum("ikj,ij->ik", forces, -normals), 1.0, atol=1e-12)
    tangential = forces + normals[:, None, :]
    np.testing.assert_allclose(np.linalg.norm(tangential, axis=2), 0.6, atol=1e-12)
    torques = np.cross((points - center)[:, None, :], forces) / rho
    np.testing.assert_allclose(wrenches[:, 3:].reshape(5, 8, 3), torques, atol=1e-12)


def test_two_opposing_frictional_contacts_balance_but_are_not_force_closure():
    # Point contacts cannot resist a torque about the line through both contacts.
    contacts = [contact([HALF_M, 0, 0], [1, 0, 0]), contact([-HALF_M, 0, 0], [-1, 0, 0])]
    result = evaluate_force_closure(contacts, ForceClosureConfig(friction=0.6))
    assert result.residual < 1e-7
    assert result.epsilon == 0.0
    assert not result.is_force_closure
    assert result.num_contacts == 2


def test_two_opposing_frictionless_contacts_balance_but_are_not_force_closure():
    contacts = [contact([HALF_M, 0, 0], [1, 0, 0]), contact([-HALF_M, 0, 0], [-1, 0, 0])]
    result = evaluate_force_closure(contacts, ForceClosureConfig(friction=0.0))
    assert result.residual < 1e-7
    assert result.epsilon == 0.0 and not result.is_force_closure


def test_three_coplanar_frictionless_contacts_balance_but_cannot_resist_out_of_plane_force():
    angles = 2 * np.pi * np.arange(3) / 3
    contacts = [contact(HALF_M * np.array([np.cos(a), np.sin(a), 0]), [np.cos(a), np.sin(a), 0])
                for a in angles]
    result = evaluate_force_closure(contacts, ForceClosureConfig(friction=0.0))
    assert result.residual < 1e-7
    assert result.epsilon == 0.0 and not result.is_force_closure


def test_cube_face_centre_contacts_with_friction_are_force_closure_matching_reference():
    contacts = cube_face_centre_contacts()
    config = ForceClosureConfig(friction=0.6)
    result = evaluate_force_closure(contacts, config)
    assert result.is_force_closure
    assert result.residual < 1e-7
    wrenches = primitive_wrenches(contacts, config)
    reference = reference_epsilon(wrenches)
    assert result.epsilon == pytest.approx(reference, abs=1e-6)
    # The ball of radius epsilon lies in the hull: no ray leaves the hull before epsilon.
    directions = np.random.default_rng(1).normal(size=(60, 6))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    assert ray_lengths(wrenches, directions).min() >= result.epsilon - 1e-9


@pytest.mark.parametrize("num_contacts,seed", [(3, 10), (4, 11), (5, 12), (6, 13), (8, 14)])
def test_epsilon_and_residual_match_brute_force_references_on_random_grasps(num_contacts, seed):
    contacts = random_sphere_contacts(num_contacts, seed)
    config = ForceClosureConfig(friction=0.5, num_cone_edges=6)
    wrenches = primitive_wrenches(contacts, config)
    result = evaluate_force_closure(contacts, config)
    assert result.epsilon == pytest.approx(reference_epsilon(wrenches), abs=1e-6)
    assert result.residual == pytest.approx(reference_residual(wrenches), abs=1e-6)


def test_one_sided_contacts_do_not_balance():
    # All contacts on the top face push down: the net force cannot vanish.
    points = [[0.02, 0.01, HALF_M], [-0.02, 0.02, HALF_M], [0.0, -0.03, HALF_M], [0.01, 0, HALF_M]]
    contacts = [contact(p, [0, 0, 1]) for p in points]
    result = evaluate_force_closure(contacts, ForceClosureConfig(friction=0.6))
    # The z force is -1 (sum of unit normal forces) whatever the tangential forces are.
    assert result.residual >= 1.0 - 1e-6
    assert result.residual == pytest.approx(reference_residual(primitive_wrenches(contacts)),
                                            abs=1e-6)
    assert result.epsilon == 0.0 and not result.is_force_closure
    assert ferrari_canny_epsilon(contacts) == 0.0  # the hull path agrees with the fast path


def test_epsilon_is_invariant_to_contact_order():
    contacts = random_sphere_contacts(6, seed=5)
    epsilon = ferrari_canny_epsilon(contacts)
    assert epsilon > 0
    for permutation in np.random.default_rng(0).permutation(np.tile(np.arange(6), (3, 1)), axis=1):
        shuffled = [contacts[i] for i in permutation]
        assert ferrari_canny_epsilon(shuffled) == pytest.approx(epsilon, abs=1e-9)


def test_epsilon_is_monotone_non_decreasing_in_friction():
    contacts = cube_face_centre_contacts()[:4] + random_sphere_contacts(2, seed=8)
    frictions = [0.0, 0.1, 0.2, 0.4, 0.6, 0.8, 1.0, 1.5]
    epsilons = [ferrari_canny_epsilon(contacts, ForceClosureConfig(friction=mu))
                for mu in frictions]
    assert np.all(np.diff(epsilons) >= -1e-9), epsilons
    assert epsilons[-1] > epsilons[1] > 0


def test_residual_matches_reference_when_contacts_do_not_balance():
    contacts = [contact([HALF_M, 0, 0], [1, 0, 0]), contact([0, HALF_M, 0], [0, 1, 0])]
    config = ForceClosureConfig(friction=0.3)
    residual = grasp_wrench_residual(contacts, config)
    assert residual > 0.1
    assert residual == pytest.approx(reference_residual(primitive_wrenches(contacts, config)),
                                     abs=1e-6)


def test_zero_contacts_give_infinite_residual_and_no_closure():
    result = evaluate_force_closure([])
    assert result.num_contacts == 0
    assert result.residual == float("inf")
    assert result.epsilon == 0.0 and not result.is_force_closure
    assert ferrari_canny_epsilon([]) == 0.0
    assert grasp_wrench_residual([]) == float("inf")


def test_single_contact_cannot_balance_or_close():
    result = evaluate_force_closure([contact([0, 0, HALF_M], [0, 0, 1])])
    assert result.residual == pytest.approx(1.0, abs=1e-6)  # the normal force is unopposed
    assert result.epsilon == 0.0 and not result.is_force_closure


def test_nan_contact_raises_value_error():
    contacts = cube_face_centre_contacts()
    contacts[2] = contact([np.nan, 0, 0], [1, 0, 0])
    with pytest.raises(ValueError, match="NaN"):
        evaluate_force_closure(contacts)
    with pytest.raises(ValueError, match="zero contact normal"):
        evaluate_force_closure([contact([0, 0, 0], [0, 0, 0])])


def test_invalid_config_is_rejected():
    with pytest.raises(ValueError):
        ForceClosureConfig(friction=-0.1)
    with pytest.raises(ValueError):
        ForceClosureConfig(num_cone_edges=2)


def test_explicit_center_overrides_config_center():
    contacts = cube_face_centre_contacts()
    shifted = (0.02, 0.0, 0.0)
    config = ForceClosureConfig(center_O=shifted)
    from_config = evaluate_force_closure(contacts, config).epsilon
    from_argument = evaluate_force_closure(contacts, ForceClosureConfig(),
                                           center_O=np.array(shifted)).epsilon
    centred = evaluate_force_closure(contacts, config, center_O=np.zeros(3)).epsilon
    assert from_config == pytest.approx(from_argument, abs=1e-12)
    assert centred == pytest.approx(evaluate_force_closure(contacts).epsilon, abs=1e-12)
    assert from_config != pytest.approx(centred, abs=1e-6)


def test_qhull_failure_gives_zero_epsilon_and_logs_reason(monkeypatch, caplog):
    def failing_hull(*args, **kwargs):
        raise force_closure.QhullError("QH6154 simulated initial simplex is flat")

    monkeypatch.setattr(force_closure, "ConvexHull", failing_hull)
    with caplog.at_level(logging.WARNING, logger="graspopt.force_closure"):
        result = evaluate_force_closure(cube_face_centre_contacts())
    assert result.epsilon == 0.0 and not result.is_force_closure
    assert "qhull error" in result.epsilon_status
    assert "QH6154" in caplog.text


def test_duplicate_contacts_give_a_flat_hull_without_crashing():
    contacts = [contact([HALF_M, 0, 0], [1, 0, 0])] * 5
    assert ferrari_canny_epsilon(contacts) == 0.0


@pytest.mark.parametrize("seed", range(8))
def test_fast_path_epsilon_agrees_with_full_hull(seed):
    # evaluate_force_closure skips the hull when the residual shows the origin is outside it;
    # that shortcut must never change epsilon (mix of closing and non-closing grasps).
    contacts = random_sphere_contacts(3 + seed % 4, seed=100 + seed)
    config = ForceClosureConfig(friction=0.2 + 0.1 * seed)
    result = evaluate_force_closure(contacts, config)
    hull_epsilon = force_closure._epsilon_from_wrenches(primitive_wrenches(contacts, config))[0]
    assert result.epsilon == pytest.approx(hull_epsilon, abs=1e-12)
