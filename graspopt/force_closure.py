"""Force-closure analysis of a set of point contacts with Coulomb friction.

Pure numerics (no Drake): linearised friction cones -> primitive wrenches, the wrench-balance
residual (a small conic program solved with Clarabel) and the Ferrari-Canny Q1 epsilon (L1
variant, from the convex hull of the primitive wrenches). Everything is in the object frame O,
in metres.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import clarabel
import numpy as np
from scipy import sparse
from scipy.spatial import ConvexHull, QhullError

from graspopt.acceptance import FRICTION
from graspopt.geometry import tangent_bases

logger = logging.getLogger(__name__)

# Wrench-space tolerances. Primitive wrenches have entries of order 1 (unit normal force, torque
# divided by the torque reference), so absolute tolerances are meaningful.
_RANK_TOLERANCE = 1e-9  # relative singular value below which the wrench set is flat (< 6-D)
_INSIDE_TOLERANCE = 1e-9  # facet distance below which the origin counts as on the boundary
_RESIDUAL_OUTSIDE_TOLERANCE = 1e-6  # residual above which the origin is surely outside the hull
# Qhull options: 'QJ' (joggled input) always yields simplicial facets, avoids the precision
# errors of facet merging and is ~1.8x faster in 6-D than the default exact merging ('Qx');
# the joggle perturbs the facet offsets by ~1e-11, far below any tolerance used here.
_QHULL_OPTIONS = "QJ"


@dataclass(frozen=True, eq=False)
class Contact:
    """A point contact between a finger and the object.

    Attributes:
        point_O: (3,) contact point on the object surface, metres, in the object frame O.
        normal_O: (3,) unit OUTWARD object surface normal at the point; the finger pushes the
            object along -normal_O. Normalised on use (a zero normal is rejected).
        finger: name of the finger (from the hand spec); informational.
        link: name of the hand link that makes the contact; informational.
        part: name of the object part that is touched; informational.
    """

    point_O: np.ndarray
    normal_O: np.ndarray
    finger: str = ""
    link: str = ""
    part: str = ""


@dataclass(frozen=True)
class ForceClosureConfig:
    """Parameters of the contact model and of the wrench space.

    Attributes:
        friction: Coulomb friction coefficient mu (>= 0). 0 gives frictionless contacts.
        num_cone_edges: number of edges of the polyhedral (inscribed) friction cone (>= 3).
        torque_reference_m: torque scale rho in metres; wrenches are [f, tau / rho]. None -> the
            largest distance of a contact from the centre (so torque and force entries are of
            the same magnitude).
        center_O: (3,) point about which torques are taken, in O, metres (e.g. the object's
            centre of mass). None -> the centroid of the contact points. An explicit
            `center_O` argument to `evaluate_force_closure` takes precedence.
        epsilon_tolerance: `is_force_closure` is `epsilon > epsilon_tolerance`.
    """

    friction: float = FRICTION
    num_cone_edges: int = 8
    torque_reference_m: float | None = None
    center_O: tuple[float, float, float] | None = None
    epsilon_tolerance: float = 1e-6

    def __post_init__(self) -> None:
        if not np.isfinite(self.friction) or self.friction < 0:
            raise ValueError(f"friction must be finite and >= 0, got {self.friction}")
        if self.num_cone_edges < 3:
            raise ValueError(f"num_cone_edges must be >= 3, got {self.num_cone_edges}")
        if self.torque_reference_m is not None and not self.torque_reference_m > 0:
            raise ValueError(f"torque_reference_m must be > 0, got {self.torque_reference_m}")
        if self.epsilon_tolerance < 0:
            raise ValueError(f"epsilon_tolerance must be >= 0, got {self.epsilon_tolerance}")


@dataclass(frozen=True)
class ForceClosureResult:
    """Outcome of `evaluate_force_closure`.

    Attributes:
        residual: min ||sum_i G_i f_i|| over forces in the linearised cones whose normal
            components sum to 1 (6-D, torque scaled) = the distance from the wrench-space origin
            to the convex hull of the primitive wrenches. 0 means the contacts can balance
            themselves, a necessary (not sufficient) condition for force closure. inf for zero
            contacts.
        epsilon: Ferrari-Canny Q1, L1 variant: radius of the largest origin-centred ball inside
            the convex hull of the primitive wrenches; 0 if the origin is not strictly inside.
        is_force_closure: epsilon > config.epsilon_tolerance.
        num_contacts: number of contacts evaluated.
        solver_status: Clarabel's status for the residual QP, or why it was not solved.
        epsilon_status: how epsilon was obtained ("hull", "flat: rank r < 6", "origin outside
            hull (residual ...)", "too few contacts", "qhull error: ...").
    """

    residual: float
    epsilon: float
    is_force_closure: bool
    num_contacts: int
    solver_status: str
    epsilon_status: str = ""


def _contact_arrays(contacts: Sequence[Contact]) -> tuple[np.ndarray, np.ndarray]:
    """Stacks and validates contact points and normals.

    Returns:
        (points_O (n, 3), unit normals_O (n, 3)).

    Raises:
        ValueError: on non-finite values, wrong shapes or zero normals.
    """
    if len(contacts) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3))
    points = np.array([np.asarray(c.point_O, dtype=float).reshape(-1) for c in contacts])
    normals = np.array([np.asarray(c.normal_O, dtype=float).reshape(-1) for c in contacts])
    if points.shape[1] != 3 or normals.shape[1] != 3:
        raise ValueError("contact point_O and normal_O must have 3 entries each")
    bad = ~(np.isfinite(points).all(axis=1) & np.isfinite(normals).all(axis=1))
    if bad.any():
        raise ValueError(f"non-finite (NaN/inf) contact point or normal at indices "
                         f"{np.flatnonzero(bad).tolist()}")
    lengths = np.linalg.norm(normals, axis=1)
    if (lengths < 1e-12).any():
        raise ValueError(
            f"zero contact normal at indices {np.flatnonzero(lengths < 1e-12).tolist()}")
    return points, normals / lengths[:, None]


def _resolve_center(points_O: np.ndarray, config: ForceClosureConfig,
                    center_O: np.ndarray | None) -> np.ndarray:
    center = center_O if center_O is not None else config.center_O
    if center is None:
        return points_O.mean(axis=0) if len(points_O) else np.zeros(3)
    center = np.asarray(center, dtype=float).reshape(3)
    if not np.isfinite(center).all():
        raise ValueError(f"non-finite center_O {center}")
    return center


def primitive_wrenches(contacts: Sequence[Contact],
                       config: ForceClosureConfig = ForceClosureConfig(),
                       center_O: np.ndarray | None = None) -> np.ndarray:
    """Wrenches of the friction-cone edges, with unit normal force.

    Edge j of contact i is the force f_ij = -n_i + mu (cos a_j t1_i + sin a_j t2_i),
    a_j = 2 pi j / num_cone_edges (the polyhedral cone is inscribed in the Coulomb cone), and its
    wrench is [f_ij, (p_i - c) x f_ij / rho].

    Args:
        contacts: the contacts (points and outward normals in O).
        config: friction, edges, torque reference and default centre.
        center_O: optional (3,) torque centre c in O (overrides config.center_O).

    Returns:
        (num_contacts * num_cone_edges, 6) array, rows ordered contact-major; [force, torque/rho].
    """
    points, normals = _contact_arrays(contacts)
    k = config.num_cone_edges
    if len(points) == 0:
        return np.zeros((0, 6))
    center = _resolve_center(points, config, center_O)
    r = points - center  # (n, 3)
    rho = config.torque_reference_m
    if rho is None:
        rho = float(np.linalg.norm(r, axis=1).max())
        if rho < 1e-12:  # all contacts at the centre: torques vanish anyway
            rho = 1.0
    t1, t2 = tangent_bases(normals)
    angles = 2.0 * np.pi * np.arange(k) / k
    forces = (-normals[:, None, :]
              + config.friction * (np.cos(angles)[None, :, None] * t1[:, None, :]
                                   + np.sin(angles)[None, :, None] * t2[:, None, :]))  # (n, k, 3)
    torques = np.cross(r[:, None, :], forces) / rho  # (n, k, 3)
    return np.concatenate([forces, torques], axis=2).reshape(-1, 6)


def _min_norm_point_qp(wrenches: np.ndarray) -> tuple[float, str]:
    """Distance from the origin to conv(wrenches), solved with Clarabel.

    Decision variables x = [lambda (m) >= 0 cone-edge weights, w (6) net wrench, t]:
    minimise t s.t. ||w|| <= t (second-order cone), w = W^T lambda and sum(lambda) = 1 (each edge
    has unit normal force, so this fixes the total normal force to 1). This is the QP
    min ||w||^2 written with the norm itself as the cost: its optimum is the same, and the
    solver's gap tolerance then bounds the residual linearly (a squared-norm cost only bounds it
    by the square root of the tolerance, ~1e-4 -> false "does not balance" verdicts).

    Returns:
        (residual, Clarabel status string). The residual is ||W^T lambda|| at the solver's
        lambda (clipped to >= 0 and renormalised), i.e. the value of a feasible point.
    """
    m = len(wrenches)
    n_var = m + 7
    # Rows: 0-5 zero cone w - W^T lambda = 0; 6 zero cone sum(lambda) = 1; 7..6+m non-negative
    # cone s = lambda; 7+m..13+m second-order cone s = (t, w). Clarabel: A x + s = b, s in K.
    lam_rows = np.empty((m, 8), dtype=np.int64)
    lam_rows[:, :7] = np.arange(7)
    lam_rows[:, 7] = 7 + np.arange(m)
    lam_vals = np.empty((m, 8))
    lam_vals[:, :6] = -wrenches
    lam_vals[:, 6] = 1.0
    lam_vals[:, 7] = -1.0
    w_rows = np.stack([np.arange(6), 8 + m + np.arange(6)], axis=1)
    w_vals = np.tile([1.0, -1.0], (6, 1))
    indices = np.r_[lam_rows.ravel(), w_rows.ravel(), 7 + m]
    values = np.r_[lam_vals.ravel(), w_vals.ravel(), -1.0]
    indptr = np.r_[np.arange(0, 8 * m + 1, 8), 8 * m + 2 * np.arange(1, 7), 8 * m + 13]
    A = sparse.csc_matrix((values, indices, indptr), shape=(14 + m, n_var))
    P = sparse.csc_matrix((n_var, n_var))
    q = np.zeros(n_var)
    q[-1] = 1.0
    b = np.zeros(14 + m)
    b[6] = 1.0
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    cones = [clarabel.ZeroConeT(7), clarabel.NonnegativeConeT(m), clarabel.SecondOrderConeT(7)]
    solution = clarabel.DefaultSolver(P, q, A, b, cones, settings).solve()
    status = str(solution.status)
    lam = np.clip(np.asarray(solution.x)[:m], 0.0, None)
    if not np.isfinite(lam).all() or lam.sum() <= 0:
        return float("inf"), status
    lam /= lam.sum()
    return float(np.linalg.norm(wrenches.T @ lam)), status


def grasp_wrench_residual(contacts: Sequence[Contact],
                          config: ForceClosureConfig = ForceClosureConfig(),
                          center_O: np.ndarray | None = None) -> float:
    """Minimum net wrench norm with unit total normal force (see `ForceClosureResult.residual`).

    Returns:
        The residual (torque scaled by 1/rho); inf for zero contacts.
    """
    wrenches = primitive_wrenches(contacts, config, center_O)
    if len(wrenches) == 0:
        return float("inf")
    residual, status = _min_norm_point_qp(wrenches)
    if status not in ("Solved", "AlmostSolved"):
        logger.warning("wrench residual QP: Clarabel status %s (residual %.3g is a feasible "
                       "upper bound)", status, residual)
    return residual


def _epsilon_from_wrenches(wrenches: np.ndarray) -> tuple[float, str]:
    """Q1 (L1) from primitive wrenches; never raises on degenerate input.

    Returns:
        (epsilon, how it was obtained).
    """
    unique = np.unique(np.round(wrenches, 12), axis=0)  # frictionless cones repeat one wrench
    if len(unique) < 7:
        return 0.0, f"too few distinct wrenches ({len(unique)} < 7)"
    singular_values = np.linalg.svd(unique, compute_uv=False)
    # The origin is in the affine hull only if it lies in the span; a rank < 6 span is flat.
    rank = int((singular_values > _RANK_TOLERANCE * singular_values[0]).sum())
    if rank < 6:
        return 0.0, f"flat: wrench rank {rank} < 6"
    try:
        hull = ConvexHull(unique, qhull_options=_QHULL_OPTIONS)
    except (QhullError, ValueError) as error:
        reason = str(error).strip().splitlines()[0]
        logger.warning("Ferrari-Canny epsilon set to 0: Qhull failed: %s", reason)
        return 0.0, f"qhull error: {reason}"
    # equations: [unit normal u, offset d] with u.x + d <= 0 inside, so -d is the signed
    # distance of the origin from each facet plane (positive when on the inner side).
    distance = float(-hull.equations[:, -1].max())
    if distance <= _INSIDE_TOLERANCE:
        return 0.0, "origin not strictly inside hull"
    return distance, "hull"


def ferrari_canny_epsilon(contacts: Sequence[Contact],
                          config: ForceClosureConfig = ForceClosureConfig(),
                          center_O: np.ndarray | None = None) -> float:
    """Ferrari-Canny Q1 (L1 variant) of the contacts; 0 if not force closure.

    The radius of the largest origin-centred ball inside the convex hull of the primitive
    wrenches (each with unit normal force). Degenerate (flat) wrench sets and Qhull failures give
    0; a Qhull failure is logged with its reason.
    """
    wrenches = primitive_wrenches(contacts, config, center_O)
    return _epsilon_from_wrenches(wrenches)[0]


def evaluate_force_closure(contacts: Sequence[Contact],
                           config: ForceClosureConfig = ForceClosureConfig(),
                           center_O: np.ndarray | None = None) -> ForceClosureResult:
    """Residual, epsilon and the force-closure verdict of a set of contacts.

    The residual QP runs first: if its residual is clearly positive the origin lies outside the
    wrench hull, so epsilon is exactly 0 and the (much more expensive) 6-D hull is skipped.

    Args:
        contacts: contacts with points and outward normals in O.
        config: contact model.
        center_O: optional (3,) torque centre in O (e.g. the object's COM); overrides
            config.center_O; default the contacts' centroid.

    Raises:
        ValueError: on NaN/inf contact data.
    """
    contacts = list(contacts)
    wrenches = primitive_wrenches(contacts, config, center_O)
    if len(contacts) == 0:
        return ForceClosureResult(float("inf"), 0.0, False, 0, "not solved: no contacts",
                                  "too few contacts")
    residual, status = _min_norm_point_qp(wrenches)
    if status not in ("Solved", "AlmostSolved"):
        logger.warning("wrench residual QP: Clarabel status %s", status)
    if len(contacts) < 2:
        epsilon, how = 0.0, "too few contacts"
    elif residual > _RESIDUAL_OUTSIDE_TOLERANCE and status in ("Solved", "AlmostSolved"):
        epsilon, how = 0.0, f"origin outside hull (residual {residual:.3g})"
    else:
        epsilon, how = _epsilon_from_wrenches(wrenches)
    return ForceClosureResult(
        residual=residual, epsilon=epsilon, is_force_closure=epsilon > config.epsilon_tolerance,
        num_contacts=len(contacts), solver_status=status, epsilon_status=how)

