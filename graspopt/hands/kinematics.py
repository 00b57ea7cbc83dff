"""Hand kinematics: forward kinematics, surface samples, posed collision primitives and the
hand's closing axis, on a plant that holds only the hand (its world is the object frame O)."""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Box, Capsule, Cylinder, Shape, Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from graspopt.hands.plant import add_hand_to_plant, joint_position_indices
from graspopt.hands.spec import HandError, HandSpec

def _shape_area(shape: Shape) -> float:
    if isinstance(shape, Box):
        a, b, c = shape.size()
        return 2 * (a * b + b * c + c * a)
    if isinstance(shape, Sphere):
        return 4 * np.pi * shape.radius() ** 2
    if isinstance(shape, Capsule):
        return 2 * np.pi * shape.radius() * shape.length() + 4 * np.pi * shape.radius() ** 2
    if isinstance(shape, Cylinder):
        return 2 * np.pi * shape.radius() * shape.length() + 2 * np.pi * shape.radius() ** 2
    raise HandError(f"collision shape {type(shape).__name__} is not a primitive (box, sphere, capsule, cylinder)")


def _unit_vectors(rng: np.random.Generator, n: int) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _sample_shape_surface(shape: Shape, n: int, rng: np.random.Generator) -> np.ndarray:
    """n points uniformly distributed on the surface of `shape`, in its geometry frame G; (n, 3)."""
    if isinstance(shape, Sphere):
        return shape.radius() * _unit_vectors(rng, n)
    if isinstance(shape, Box):
        half = np.asarray(shape.size()) / 2
        face_areas = np.array([half[1] * half[2], half[0] * half[2], half[0] * half[1]])
        axis = rng.choice(3, size=n, p=face_areas / face_areas.sum())
        p = rng.uniform(-1, 1, size=(n, 3)) * half
        p[np.arange(n), axis] = np.where(rng.random(n) < 0.5, -1, 1) * half[axis]
        return p
    r, length = shape.radius(), shape.length()
    cap_area = 4 * np.pi * r**2 if isinstance(shape, Capsule) else 2 * np.pi * r**2
    on_side = rng.random(n) < (2 * np.pi * r * length) / (2 * np.pi * r * length + cap_area)
    theta = rng.uniform(0, 2 * np.pi, n)
    p = np.column_stack([r * np.cos(theta), r * np.sin(theta), rng.uniform(-length / 2, length / 2, n)])
    caps = ~on_side
    if isinstance(shape, Capsule):  # hemispheres centred at z = +-length/2
        d = _unit_vectors(rng, int(caps.sum()))
        p[caps] = r * d + np.outer(np.where(d[:, 2] >= 0, 1, -1) * length / 2, [0, 0, 1])
    else:  # flat discs at z = +-length/2
        rho = r * np.sqrt(rng.random(int(caps.sum())))
        p[caps] = np.column_stack([rho * np.cos(theta[caps]), rho * np.sin(theta[caps]),
                                   np.where(rng.random(int(caps.sum())) < 0.5, -1, 1) * length / 2])
    return p


class HandKinematics:
    """A finalized discrete SAP plant holding only the hand (floating root H), for FK and sampling.

    Frames: the world of this plant is the object frame O (W == O), so link poses are X_OL.
    Build once per hand and reuse; `set_configuration` mutates `context`.
    """

    def __init__(self, spec: HandSpec, time_step: float = 1e-3):
        self.spec = spec
        builder = DiagramBuilder()
        self.plant, self.scene_graph = AddMultibodyPlantSceneGraph(builder, time_step)
        self.model = add_hand_to_plant(self.plant, spec)
        self.plant.Finalize()
        self.diagram = builder.Build()
        self.diagram_context = self.diagram.CreateDefaultContext()
        self.context = self.plant.GetMyMutableContextFromRoot(self.diagram_context)
        self._root = self.plant.GetBodyByName(spec.hand_frame, self.model)
        self._q_index = joint_position_indices(self.plant, self.model, spec)
        self._bodies = [self.plant.get_body(b) for b in self.plant.GetBodyIndices(self.model)]
        inspector = self.scene_graph.model_inspector()
        self._geometries = [(body.name(), inspector.GetShape(g), inspector.GetPoseInFrame(g), g)
                            for body in self._bodies for g in self.plant.GetCollisionGeometriesForBody(body)]
        self._surface_cache: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}

    def set_configuration(self, X_OH: RigidTransform, q: np.ndarray) -> None:
        """Sets the hand pose X_OH and the full joint vector q (num_joints,), spec order."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.spec.num_joints,):
            raise HandError(f"{self.spec.name}: expected q of shape ({self.spec.num_joints},), got {q.shape}")
        self.plant.SetFreeBodyPose(self.context, self._root, X_OH)
        positions = self.plant.GetPositions(self.context)
        positions[self._q_index] = q
        self.plant.SetPositions(self.context, positions)

    def link_poses(self, X_OH: RigidTransform, q: np.ndarray) -> dict[str, RigidTransform]:
        """X_OL for every link of the hand."""
        self.set_configuration(X_OH, q)
        return {b.name(): self.plant.EvalBodyPoseInWorld(self.context, b) for b in self._bodies}

    def fingertip_positions(self, X_OH: RigidTransform, q: np.ndarray) -> dict[str, np.ndarray]:
        """Finger -> fingertip point p_O (3,), m."""
        X_OL = self.link_poses(X_OH, q)
        return {f: X_OL[link] @ p_L for f, (link, p_L) in self.spec.fingertips.items()}

    def closing_axis_H(self) -> np.ndarray:
        """The hand's grip (closing) axis in H, unit, sign as the SVD gives it: the principal axis
        of its fingertips' open-to-closed motion and open spread, across the approach axis (the
        Panda's finger axis, the thumb-to-fingers axis of a dexterous hand)."""
        approach = np.asarray(self.spec.approach_axis_H, float)
        approach = approach / np.linalg.norm(approach)
        open_tips = np.array(list(self.fingertip_positions(RigidTransform(), self.spec.open_pose).values()))
        closed_tips = np.array(list(self.fingertip_positions(RigidTransform(), self.spec.closed_pose).values()))
        spread = np.vstack([closed_tips - open_tips, open_tips - open_tips.mean(axis=0)])
        spread = spread - np.outer(spread @ approach, approach)
        _, _, vt = np.linalg.svd(spread, full_matrices=False)
        return vt[0] / np.linalg.norm(vt[0])

    def collision_geometries(self) -> list[tuple[str, Shape, RigidTransform]]:
        """(link name, shape, X_LG) of every collision primitive of the hand."""
        return [(link, shape, X_LG) for link, shape, X_LG, _ in self._geometries]

    def posed_primitives(self, X_OH: RigidTransform, q: np.ndarray) -> list:
        """Every collision primitive posed at (X_OH, q): `graspopt.primitives.PosedPrimitive`s in O."""
        from graspopt.primitives import PosedPrimitive

        X_OL = self.link_poses(X_OH, q)
        return [PosedPrimitive(link, shape, X_OL[link] @ X_LG) for link, shape, X_LG, _ in self._geometries]

    def self_collisions(self, q: np.ndarray, margin: float = 0.0) -> list[tuple[str, str, float]]:
        """Unfiltered hand geometry pairs closer than `margin` (m) at q: (link A, link B, signed distance)."""
        self.set_configuration(RigidTransform(), q)
        query = self.scene_graph.get_query_output_port().Eval(
            self.scene_graph.GetMyContextFromRoot(self.diagram_context))
        inspector = query.inspector()
        link_of = {g: link for link, _, _, g in self._geometries}
        return [(link_of[r.id_A], link_of[r.id_B], r.distance)
                for r in query.ComputeSignedDistancePairwiseClosestPoints(max_distance=max(margin, 0.0) + 1e-3)
                if r.distance < margin and inspector.GetFrameId(r.id_A) != inspector.GetFrameId(r.id_B)]

    def sample_surface_points(self, X_OH: RigidTransform, q: np.ndarray, num_points: int = 512,
                              seed: int = 0) -> np.ndarray:
        """Area-weighted points on the collision primitives' surfaces, posed at (X_OH, q); (num_points, 3) in O.

        Deterministic: link-frame samples are drawn once per (num_points, seed) and cached.
        """
        key = (int(num_points), int(seed))
        if key not in self._surface_cache:
            rng = np.random.default_rng(seed)
            areas = np.array([_shape_area(shape) for _, shape, _, _ in self._geometries])
            which = np.sort(rng.choice(len(areas), size=num_points, p=areas / areas.sum()))
            p_L = np.zeros((num_points, 3))
            for i in np.unique(which):
                rows = which == i
                _, shape, X_LG, _ = self._geometries[i]
                p_L[rows] = (X_LG @ _sample_shape_surface(shape, int(rows.sum()), rng).T).T
            self._surface_cache[key] = (which, p_L)
        which, p_L = self._surface_cache[key]
        X_OL = self.link_poses(X_OH, q)
        p_O = np.empty_like(p_L)
        for i in np.unique(which):
            rows = which == i
            p_O[rows] = (X_OL[self._geometries[i][0]] @ p_L[rows].T).T
        return p_O

    def sample_link_surface_points(self, X_OH: RigidTransform, q: np.ndarray, points_per_geometry: int = 64,
                                   seed: int = 0) -> dict[str, np.ndarray]:
        """Link name -> (K, 3) points on that link's collision primitives, posed at (X_OH, q), in O.

        Every primitive gets ``points_per_geometry`` samples whatever its size (contact
        annotation must see small fingertip pads too). Deterministic; link-frame samples cached.
        """
        key = ("per_geometry", int(points_per_geometry), int(seed))
        if key not in self._surface_cache:
            rng = np.random.default_rng(seed)
            per_link: dict[str, list[np.ndarray]] = {}
            for link, shape, X_LG, _ in self._geometries:
                points = (X_LG @ _sample_shape_surface(shape, points_per_geometry, rng).T).T
                per_link.setdefault(link, []).append(points)
            self._surface_cache[key] = {link: np.vstack(chunks) for link, chunks in per_link.items()}
        X_OL = self.link_poses(X_OH, q)
        return {link: (X_OL[link] @ p_L.T).T for link, p_L in self._surface_cache[key].items()}


# ----------------------------------------------------------------------------- CLI
