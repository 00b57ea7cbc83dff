"""The hand-built Clarabel force-closure QP against the same problem stated in cvxpy.

`graspopt.force_closure` assembles Clarabel's sparse matrices by hand for speed; cvxpy states
the textbook problem (min ||W^T lambda||, lambda >= 0, sum lambda = 1) from the same primitive
wrenches and solves it with Clarabel through its own canonicalisation. They must agree.
"""

import cvxpy as cp
import numpy as np
import pytest

from graspopt import force_closure as fc


def _reference_residual(wrenches: np.ndarray) -> float:
    weights = cp.Variable(len(wrenches), nonneg=True)
    problem = cp.Problem(cp.Minimize(cp.norm(wrenches.T @ weights, 2)), [cp.sum(weights) == 1])
    problem.solve(solver=cp.CLARABEL)
    assert problem.status == cp.OPTIMAL
    return float(problem.value)


def _random_contacts(rng: np.random.Generator, n: int) -> list[fc.Contact]:
    """n contacts on a sphere of radius 3 cm, outward normals, at random points."""
    directions = rng.normal(size=(n, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    return [fc.Contact(point_O=0.03 * d, normal_O=d) for d in directions]


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("num_contacts", [2, 3, 5])
def test_clarabel_qp_matches_the_cvxpy_formulation(seed, num_contacts):
    rng = np.random.default_rng(seed)
    contacts = _random_contacts(rng, num_contacts)
    config = fc.ForceClosureConfig(friction=float(rng.uniform(0.1, 1.0)))
    wrenches = fc.primitive_wrenches(contacts, config)
    ours = fc.grasp_wrench_residual(contacts, config)
    assert ours == pytest.approx(_reference_residual(wrenches), abs=2e-6)


def test_one_sided_contacts_leave_a_residual_both_formulations_agree_on():
    """All pushes from one side: the net wrench cannot vanish (a known non-zero answer)."""
    contacts = [fc.Contact(point_O=np.array([x, 0.0, 0.0]), normal_O=np.array([0.0, 0.0, 1.0]))
                for x in (-0.02, 0.0, 0.02)]
    config = fc.ForceClosureConfig(friction=0.5)
    ours = fc.grasp_wrench_residual(contacts, config)
    assert ours >= 1.0 - 1e-6  # the normal forces add up to 1 along -z and friction acts only sideways
    assert ours == pytest.approx(_reference_residual(fc.primitive_wrenches(contacts, config)), abs=2e-6)
