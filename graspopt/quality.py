"""Grasp quality inside the grasp program: a smooth force-closure energy and its gradient.

`GraspProgram.project` (``ProgramConfig.quality="wrench"``) adds `WrenchCost` to its NLP, so the
projection moves the chosen contacts toward force closure instead of only toward the start.
The energy is DexGraspNet's force-closure term: the net wrench of unit normal forces at the
contacts, E = || (1/k) sum_i [-n_i ; (p_i - c) x (-n_i) / rho] ||^2, 0 when equal pushes at the k
contacts balance (an antipodal pair, three fingers at 120 deg) and about 1 when every finger
pushes from one side. With friction such a balanced set is inside the wrench hull, so E -> 0
gives Ferrari-Canny margin, not only a zero residual (the acceptance QP's residual is flat 0
inside the hull and has no gradient across contact-set changes).

The contact points p_i are the hand-side witness points of the target pairs at the start
(Drake's signed distance between the hand geometry and its object piece), carried by their hand
bodies through the NLP. The normals n_i come from `NormalField`, a Gaussian blend
of the object's surface-sample normals, so they turn smoothly as a contact slides over the
object (the convex pieces' face normals are piecewise constant and would give no gradient).

Frames: O object (welded at W == O in the optimization scene); metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

QUALITY_METHODS = ("none", "wrench")


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (k, 3) arrays (numpy's cross costs ~10x more on such small arrays)."""
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
                     a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


@dataclass(frozen=True)
class NormalField:
    """A smooth outward normal field near the object's surface (unit, O).

    n(p) = m(p) / |m(p)| with m(p) = sum_k exp(-|p - s_k|^2 / (2 sigma^2)) n_k over the surface
    samples s_k (points_O, normals_O) within ``cutoff_sigmas`` sigma of p. Where no sample is that
    close, the nearest sample's normal is returned with a zero Jacobian.

    Attributes:
        points_O: (N, 3) surface samples, m. normals_O: (N, 3) their outward unit normals.
        sigma_m: the blend's length scale.
        cutoff_sigmas: samples farther than this many sigma are ignored (weight < 1e-2 at 3).
    """

    points_O: np.ndarray
    normals_O: np.ndarray
    sigma_m: float = 0.004
    cutoff_sigmas: float = 3.0
    _tree: cKDTree = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.sigma_m > 0:
            raise ValueError(f"sigma_m must be > 0, got {self.sigma_m}")
        object.__setattr__(self, "_tree", cKDTree(np.asarray(self.points_O, float)))

    def evaluate(self, p_O: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(n (3,), dn/dp (3, 3)) at the point p_O (m, O)."""
        p = np.asarray(p_O, float)
        near = self._tree.query_ball_point(p, self.cutoff_sigmas * self.sigma_m)
        if not near:
            _, nearest = self._tree.query(p)
            return np.asarray(self.normals_O[nearest], float), np.zeros((3, 3))
        offsets = p - self.points_O[near]  # (M, 3)
        weights = np.exp(-np.einsum("ij,ij->i", offsets, offsets) / (2.0 * self.sigma_m ** 2))  # (M,)
        normals = self.normals_O[near]
        blend = weights @ normals  # m(p), (3,)
        length = float(np.linalg.norm(blend))
        if length < 1e-12:  # normals cancel (a sheet thinner than sigma): no usable direction
            _, nearest = self._tree.query(p)
            return np.asarray(self.normals_O[nearest], float), np.zeros((3, 3))
        n = blend / length
        # dm/dp = sum_k n_k (dw_k/dp)^T, dw_k/dp = -w_k (p - s_k) / sigma^2.
        d_blend = -(normals * weights[:, None]).T @ offsets / self.sigma_m ** 2
        return n, (np.eye(3) - np.outer(n, n)) @ d_blend / length


def wrench_energy(points_O: np.ndarray, normals_O: np.ndarray, center_O: np.ndarray,
                  torque_reference_m: float) -> tuple[float, np.ndarray, np.ndarray]:
    """DexGraspNet's force-closure energy of k contacts and its partial derivatives.

    E = |F|^2 + |T|^2 with F = (1/k) sum_i -n_i and T = (1/k) sum_i (p_i - c) x (-n_i) / rho: the
    squared net wrench of unit pushes along the inward normals (torque scaled by 1/rho).

    Args:
        points_O: (k, 3) contact points, m, O. normals_O: (k, 3) outward unit normals.
        center_O: (3,) torque centre c (e.g. the object's centre of mass).
        torque_reference_m: rho, m.

    Returns:
        (E, dE/dp (k, 3), dE/dn (k, 3)); the normals are treated as free vectors (the caller
        chains dE/dn through its normal field).
    """
    points = np.asarray(points_O, float).reshape(-1, 3)
    normals = np.asarray(normals_O, float).reshape(-1, 3)
    k = len(points)
    if k == 0:
        return 0.0, np.zeros((0, 3)), np.zeros((0, 3))
    arms = points - np.asarray(center_O, float)  # (k, 3)
    rho = float(torque_reference_m)
    force = -normals.sum(axis=0) / k
    torque = -_cross(arms, normals).sum(axis=0) / (k * rho)
    energy = float(force @ force + torque @ torque)
    # (r x n) . T = r . (n x T) = n . (T x r): the torque term's derivatives in r_i and n_i.
    d_points = -2.0 * _cross(normals, torque[None, :]) / (k * rho)
    d_normals = -2.0 * force / k - 2.0 * _cross(torque[None, :], arms) / (k * rho)
    return energy, d_points, d_normals


@dataclass(frozen=True)
class HandPoint:
    """A contact point carried by a hand body: its frame and the point in it (m)."""

    body_frame: object  # the hand body's pydrake Frame
    p_B: np.ndarray


def witness_hand_points(query, pairs) -> list[HandPoint]:
    """For each (hand geometry, object geometry) pair, the hand-side witness point of their signed
    distance at the positions now in ``query``'s context, fixed in the hand body's frame."""
    query_object = query.query_object()
    inspector = query_object.inspector()
    plant = query.scene.plant
    points = []
    for hand_geometry, object_geometry in pairs:
        pair = query_object.ComputeSignedDistancePairClosestPoints(hand_geometry, object_geometry)
        p_hand_G = pair.p_ACa if pair.id_A == hand_geometry else pair.p_BCb
        body = plant.GetBodyFromFrameId(inspector.GetFrameId(hand_geometry))
        points.append(HandPoint(body.body_frame(), np.asarray(inspector.GetPoseInFrame(hand_geometry) @ p_hand_G)))
    return points


class WrenchCost:
    """The NLP cost ``weight * E(q)`` over all plant positions q, with its analytic gradient.

    The contacts are the target pairs' hand-side witness points at the start, carried rigidly by
    their hand bodies (the DistanceConstraints keep those bodies on the object). Witness points
    re-read at every q would jump across flat faces (a pad parallel to a box side has no unique
    closest point) and make the energy non-smooth for SNOPT; carried points make it smooth, and
    its gradient exact. The energy reads the object's normal field at the carried points.
    """

    def __init__(self, query, targets, normal_field: NormalField, center_O: np.ndarray, weight: float,
                 torque_reference_m: float | None = None):
        """``query``: the program's `graspopt.scene.SceneQuery`, its context at the start
        positions; ``targets``: the contact targets (`graspopt.synthesis.ContactTarget`);
        ``torque_reference_m``: rho (None: the largest distance of a contact from
        ``center_O`` at the start, at least 1 cm)."""
        self.plant = query.scene.plant
        self.context = query.plant_context
        self.points = witness_hand_points(query, [(t.hand_geometry, t.object_geometry) for t in targets])
        self.field = normal_field
        self.center_O = np.asarray(center_O, float)
        self.weight = float(weight)
        if torque_reference_m is None:
            arms = self.contact_positions(self.plant.GetPositions(self.context)) - self.center_O
            torque_reference_m = max(0.01, float(np.linalg.norm(arms, axis=1).max(initial=0.0)))
        self.rho = float(torque_reference_m)

    def contact_positions(self, q: np.ndarray) -> np.ndarray:
        """(k, 3) contact points in O (= W) at the plant positions q."""
        self._set(q)
        world = self.plant.world_frame()
        return np.array([self.plant.CalcPointsPositions(self.context, point.body_frame, point.p_B, world).reshape(3)
                         for point in self.points]).reshape(-1, 3)

    def _set(self, q: np.ndarray) -> None:
        if not np.array_equal(self.plant.GetPositions(self.context), q):
            self.plant.SetPositions(self.context, q)

    def energy_and_gradient(self, q: np.ndarray) -> tuple[float, np.ndarray]:
        """(weight * E, its gradient over the plant positions q (nq,))."""
        from pydrake.multibody.tree import JacobianWrtVariable

        q = np.asarray(q, float)
        points = self.contact_positions(q)
        fields = [self.field.evaluate(p) for p in points]
        normals = np.array([n for n, _ in fields]).reshape(-1, 3)
        energy, d_points, d_normals = wrench_energy(points, normals, self.center_O, self.rho)
        gradient = np.zeros(len(q))
        world = self.plant.world_frame()
        for point, (_, dn_dp), d_p, d_n in zip(self.points, fields, d_points, d_normals):
            J = self.plant.CalcJacobianTranslationalVelocity(
                self.context, JacobianWrtVariable.kQDot, point.body_frame, point.p_B, world, world)
            gradient += J.T @ (d_p + dn_dp.T @ d_n)
        return self.weight * energy, self.weight * gradient

    def __call__(self, x):
        """Drake cost callback: float or AutoDiffXd positions in, the cost out (same type)."""
        if x.dtype != object:
            return self.energy_and_gradient(x)[0]
        from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue

        value, gradient = self.energy_and_gradient(ExtractValue(x).reshape(-1))
        return AutoDiffXd(value, gradient @ ExtractGradient(x))


def static_judge(analyzer):
    """A ``judge(pose)`` for `GraspProgram.project`: (Ferrari-Canny epsilon, -QP residual) of the
    pose as `graspopt.evaluate.GraspAnalyzer.measure` computes them (higher is better)."""

    def judge(pose) -> tuple[float, float]:
        measured = analyzer.measure(pose.X_OH, pose.q)
        return (measured["epsilon"], -measured["fc_residual"])

    return judge


def check_method(name: str) -> str:
    """``name`` if it is a known quality method, else a ValueError naming the known ones."""
    if name not in QUALITY_METHODS:
        raise ValueError(f"unknown grasp quality method {name!r}; known: {', '.join(QUALITY_METHODS)}")
    return name
