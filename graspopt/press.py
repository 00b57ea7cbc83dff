"""Pressing inside the grasp program: keep each touching finger's closing motion pointed into the surface.

The lift test squeezes every independent joint past the grasp in the hand's closing direction
(`graspopt.verification.step_along_closing`). A contact whose point then moves along the surface
instead of into it loses its force and the object slips (docs/benchmarks.md, "Why candidates
fail the lift test"; `graspopt.candidate.pressing` is the static feature). `PressTerms` gives, for
each target contact, the press cosine

    c_i(q) = -n(p_i(q)) . v_i(q),   v_i(q) = R_WB_i(q) v_B_i,

with p_i the target pair's hand-side witness point at the solve's start, carried by its hand body
B_i (as `graspopt.quality.WrenchCost` carries it), n the object's outward normal there (by default
the closest mesh face's, as the static measure reads it; or the smooth
`graspopt.quality.NormalField`) and v_B_i the unit direction in which the point moves when the
hand closes, read once at the start and then carried by the body. Holding v fixed in B (instead
of re-reading J(q) dq_close at every q, which would need second derivatives) keeps the Jacobian
first-order and exact. The carried direction is the true one when a single joint moves the link
(a Panda finger) and an approximation when several do (their shares change with the angles
between them).
`GraspProgram.project` (``ProgramConfig.press``) uses it as a constraint c_i >= press_cosine or
as a cost press_weight * sum max(0, press_cosine - c_i)^2.

Frames: O object (welded at W == O in the optimization scene); metres, radians.
"""

from __future__ import annotations

import numpy as np

PRESS_METHODS = ("none", "constraint", "cost")
# The closing step whose contact motion is read (as `graspopt.candidate.pressing` reads it): only
# the direction matters, and only the ratio of revolute to prismatic steps does for hands with both.
CLOSING_STEP_RAD = 0.05
CLOSING_STEP_M = 0.002


def check_method(name: str) -> str:
    """``name`` if it is a known press method, else a ValueError naming the known ones."""
    if name not in PRESS_METHODS:
        raise ValueError(f"unknown press method {name!r}; known: {', '.join(PRESS_METHODS)}")
    return name


def check_config(config) -> None:
    """Validate the press fields of a `graspopt.synthesis.ProgramConfig` (ValueError if wrong).

    press: "none", "constraint" (a further NLP from the projected pose, with the quality NLP's
        step and iteration limits, requires press cosine >= ``press_cosine`` at every target
        contact; if it ends infeasible the pose before it is kept) or "cost" (that NLP minimises
        ``press_weight`` * sum max(0, press_cosine - cosine)^2 instead, `hinge_cost`).
    press_cosine: the wanted cosine between a contact point's closing motion and the inward
        normal (1: straight in, 0: along the surface), in [-1, 1].
    press_weight: weight of the press cost (dimensionless, as ``quality_weight``), >= 0.
    press_normal: the normal the cosine reads: "mesh" (the closest mesh face's, as the static
        measure reads it; `mesh_normals`) or "field" (the smooth normal field of
        ``normal_sigma_m``, blurred over edges; `field_normals`).
    """
    check_method(config.press)
    if config.press_normal not in ("mesh", "field"):
        raise ValueError(f"press_normal must be 'mesh' or 'field', got {config.press_normal!r}")
    if not -1.0 <= config.press_cosine <= 1.0 or not config.press_weight >= 0:
        raise ValueError(f"press_cosine must be in [-1, 1] and press_weight >= 0, got "
                         f"{config.press_cosine}, {config.press_weight}")


def closing_velocity(spec, prismatic: set[str]) -> np.ndarray:
    """(num_joints,) joint motion (spec order, rad or m per unit step) when every independent joint
    closes one step (`CLOSING_STEP_RAD` / `CLOSING_STEP_M`, the sign of closed - open), couplings
    following; joint limits are ignored (a finger at its limit presses nothing, but the NLP's
    joint bounds, not this direction, decide that)."""
    from graspopt.verification import closing_step

    A, _ = spec.coupling_matrix()
    return A @ closing_step(spec, CLOSING_STEP_RAD, CLOSING_STEP_M, prismatic)


def hinge_cost(cosines: np.ndarray, jacobian: np.ndarray, minimum: float, weight: float) -> tuple[float, np.ndarray]:
    """(weight * sum max(0, minimum - c_i)^2, its gradient (nq,)) from cosines (k,) and dc/dq (k, nq)."""
    shortfall = np.maximum(0.0, minimum - np.asarray(cosines, float))
    return float(weight * shortfall @ shortfall), -2.0 * weight * shortfall @ np.asarray(jacobian, float)


def mesh_normals(mesh):
    """Normals from the object mesh (O): the outward normal of the face closest to each point, as
    `graspopt.evaluate.GraspAnalyzer.contacts` (and so `graspopt.candidate.pressing`) reads them.
    Piecewise constant, so dn/dp = 0 (exact inside a face)."""
    from graspopt.metrics import closest_surface_points

    face_normals = np.asarray(mesh.face_normals, float)

    def normals(p_W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        _, _, faces = closest_surface_points(np.asarray(p_W, float).reshape(-1, 3), mesh)
        return face_normals[faces], np.zeros((len(faces), 3, 3))

    return normals


def field_normals(field):
    """Normals from a smooth `graspopt.quality.NormalField` (blurred over the mesh's edges), with
    its Jacobian."""

    def normals(p_W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        evaluated = [field.evaluate(p) for p in np.asarray(p_W, float).reshape(-1, 3)]
        return (np.array([n for n, _ in evaluated]).reshape(-1, 3),
                np.array([dn for _, dn in evaluated]).reshape(-1, 3, 3))

    return normals


class PressTerms:
    """Press cosines c_i(q) of the target contacts over all plant positions q, with dc/dq.

    Targets whose contact point does not move when the hand closes (a palm link) are left out.
    """

    def __init__(self, query, targets, normals, closing_q: np.ndarray):
        """``query``: the program's `graspopt.scene.SceneQuery`, its context at the start
        positions; ``targets``: the contact targets (`graspopt.synthesis.ContactTarget`);
        ``normals``: p_W (k, 3) -> (outward unit normals (k, 3), their Jacobians dn/dp (k, 3, 3)),
        e.g. `mesh_normals` or `field_normals`; ``closing_q``: (nq,) plant-position motion of
        closing the hand (0 on the floating root)."""
        from graspopt.quality import witness_hand_points

        self.plant = query.scene.plant
        self.context = query.plant_context
        self.normals = normals
        self.points, self.directions_B, self.names = [], [], []
        points = witness_hand_points(query, [(t.hand_geometry, t.object_geometry) for t in targets])
        for target, point in zip(targets, points):
            J = self._spatial_jacobian(point)
            v_W = J[3:] @ np.asarray(closing_q, float)
            if np.linalg.norm(v_W) < 1e-9:
                continue
            R_WB = self.plant.CalcRelativeTransform(self.context, self.plant.world_frame(), point.body_frame).rotation()
            self.points.append(point)
            self.directions_B.append(R_WB.inverse().multiply(v_W / np.linalg.norm(v_W)))
            self.names.append(f"{target.finger}/{target.link}")

    def _spatial_jacobian(self, point) -> np.ndarray:
        """(6, nq) [angular; translational] Jacobian of the point's frame over q (kQDot), in W."""
        from pydrake.multibody.tree import JacobianWrtVariable

        world = self.plant.world_frame()
        return self.plant.CalcJacobianSpatialVelocity(self.context, JacobianWrtVariable.kQDot, point.body_frame,
                                                      point.p_B, world, world)

    def _set(self, q: np.ndarray) -> None:
        if not np.array_equal(self.plant.GetPositions(self.context), q):
            self.plant.SetPositions(self.context, q)

    def cosines_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(c (k,), dc/dq (k, nq)) at the plant positions q.

        dc = -(dn/dp dp) . v - n . dv with dp = J_v dq and dv = omega x v = -[v]x J_w dq.
        """
        q = np.asarray(q, float)
        self._set(q)
        world = self.plant.world_frame()
        cosines = np.zeros(len(self.points))
        jacobian = np.zeros((len(self.points), len(q)))
        frames = [self.plant.CalcRelativeTransform(self.context, world, point.body_frame) for point in self.points]
        p_W = np.array([X_WB @ point.p_B for X_WB, point in zip(frames, self.points)]).reshape(-1, 3)
        normals, d_normals = self.normals(p_W)
        for i, (point, v_B, X_WB) in enumerate(zip(self.points, self.directions_B, frames)):
            v_W = X_WB.rotation().multiply(v_B)
            n, dn_dp = normals[i], d_normals[i]
            J = self._spatial_jacobian(point)
            cosines[i] = -float(n @ v_W)
            # n . (omega x v) = omega . (v x n)
            jacobian[i] = -(dn_dp.T @ v_W) @ J[3:] - np.cross(v_W, n) @ J[:3]
        return cosines, jacobian

    def constraint(self, x):
        """Drake constraint callback: c(q) for float or AutoDiffXd positions (same type)."""
        if x.dtype != object:
            return self.cosines_and_jacobian(x)[0]
        from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

        value, jacobian = self.cosines_and_jacobian(ExtractValue(x).reshape(-1))
        return InitializeAutoDiff(value, jacobian @ ExtractGradient(x)).reshape(-1)

    def cost(self, minimum: float, weight: float):
        """A Drake cost callback: ``weight * sum max(0, minimum - c_i)^2`` (see `hinge_cost`)."""

        def evaluate(x):
            if x.dtype != object:
                cosines, jacobian = self.cosines_and_jacobian(x)
                return hinge_cost(cosines, jacobian, minimum, weight)[0]
            from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue

            cosines, jacobian = self.cosines_and_jacobian(ExtractValue(x).reshape(-1))
            value, gradient = hinge_cost(cosines, jacobian, minimum, weight)
            return AutoDiffXd(value, gradient @ ExtractGradient(x))

        return evaluate


def closing_q(program) -> np.ndarray:
    """(nq,) plant-position motion of closing ``program``'s hand one step (`closing_velocity`),
    0 on the floating root (a `graspopt.synthesis.GraspProgram`)."""
    scene = program.scene
    closing = np.zeros(scene.plant.num_positions())
    closing[scene.hand_q_indices] = closing_velocity(program.spec, scene.prismatic_joints())
    return closing


def press_terms(program, targets) -> PressTerms:
    """``program``'s `PressTerms` for ``targets`` at the positions now in its plant context, with
    the normals its ``config.press_normal`` names."""
    normals = (field_normals(program.normal_field()) if program.config.press_normal == "field"
               else mesh_normals(program.object.mesh))
    return PressTerms(program.query, targets, normals, closing_q(program))


def add_press_terms(program, prog, q, targets) -> None:
    """Add ``program.config.press``'s constraint (c_i >= press_cosine) or cost (`hinge_cost`) over
    the plant positions ``q`` to the MathematicalProgram ``prog``; nothing if no target moves."""
    terms = press_terms(program, targets)
    if not terms.points:
        return
    config = program.config
    count = len(terms.points)
    if config.press == "constraint":
        binding = prog.AddConstraint(terms.constraint, np.full(count, config.press_cosine), np.ones(count), q)
        binding.evaluator().set_description(f"press >= {config.press_cosine:g} ({', '.join(terms.names)})")
    else:
        binding = prog.AddCost(terms.cost(config.press_cosine, config.press_weight), q)
        binding.evaluator().set_description(f"press shortfall below {config.press_cosine:g} ({', '.join(terms.names)})")
