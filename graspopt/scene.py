"""The one factory that builds a Drake diagram for a hand and an object.

Two modes share it. ``optimization``: a continuous plant with the object welded at the world
origin (W == O) and the hand root floating, for signed-distance queries, IK and refinement.
``simulation``: a discrete SAP plant with the hand root welded at the world origin (W == H, the
wrist is held) and the object a free body, for verification. Build once, reuse for every grasp.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from pydrake.common import MemoryFile
from pydrake.geometry import (
    AddCompliantHydroelasticProperties,
    AddContactMaterial,
    AddRigidHydroelasticProperties,
    Convex,
    GeometryId,
    InMemoryMesh,
    Mesh,
    ProximityProperties,
    Rgba,
    Role,
    RoleAssign,
    SceneGraph,
)
from pydrake.math import RigidTransform
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    DiscreteContactApproximation,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import (
    JointActuatorIndex,
    ModelInstanceIndex,
    PdControllerGains,
    RotationalInertia,
    SpatialInertia,
)
from pydrake.systems.framework import Diagram, DiagramBuilder

from graspopt.acceptance import FRICTION
from graspopt import hands as hands_module

SceneMode = Literal["optimization", "simulation"]

# One distinct colour per part index (RGBA); parts beyond the table cycle.
PART_COLOURS = (
    (0.85, 0.33, 0.10, 1.0),
    (0.00, 0.45, 0.74, 1.0),
    (0.47, 0.67, 0.19, 1.0),
    (0.93, 0.69, 0.13, 1.0),
    (0.49, 0.18, 0.56, 1.0),
    (0.30, 0.75, 0.93, 1.0),
    (0.64, 0.08, 0.18, 1.0),
)


@dataclass(frozen=True)
class SceneConfig:
    """How to build the scene.

    Attributes:
        mode: ``optimization`` (object welded, hand floating, continuous plant) or ``simulation``
            (hand welded at W == H, object free, discrete SAP plant with coupler constraints).
        contact_approximation: Drake's discrete contact approximation (sap, lagged, similar);
            all are SAP-based, which coupler constraints and implicit PD need.
        time_step_s: discrete step of the simulation plant (s).
        friction: Coulomb friction coefficient, static and dynamic, of every hand and object geometry.
        point_stiffness_N_per_m: point-contact stiffness of hand and object geometries.
        dissipation_s: Hunt-Crossley / SAP relaxation dissipation (s).
        pd_saturation_revolute_rad / pd_saturation_prismatic_m: position error at which an
            actuator's PD force reaches its effort limit (kp = effort / this). Verification sets
            them to its squeeze offsets, so a squeezing finger pushes with its full rated effort.
        pd_kd_ratio: derivative gain as a fraction of kp (s).
    """

    mode: SceneMode = "optimization"
    contact_approximation: str = "sap"
    time_step_s: float = 0.002
    friction: float = FRICTION
    point_stiffness_N_per_m: float = 2.0e4
    dissipation_s: float = 0.05
    pd_saturation_revolute_rad: float = 0.15
    pd_saturation_prismatic_m: float = 0.005
    pd_kd_ratio: float = 0.05
    hydroelastic: bool = False
    hydroelastic_modulus_Pa: float = 2.0e6
    hydroelastic_resolution_m: float = 0.005


@dataclass
class Scene:
    """A built diagram plus the handles algorithms need (no per-grasp rebuilds).

    Attributes:
        hand_q_indices: index in the plant's q of each hand joint, in the hand spec's order.
        floating_q_slice: for optimization scenes, the slice of q holding the hand root's
            ``[qw, qx, qy, qz, x, y, z]``; None in simulation scenes.
        object_q_slice: for simulation scenes, the slice of q holding the object's free pose.
        hand_geometry_links: collision GeometryId -> hand link name.
        object_geometry_parts: collision GeometryId -> object part name.
    """

    config: SceneConfig
    hand: "hands_module.HandSpec"
    object: object
    diagram: Diagram
    plant: MultibodyPlant
    scene_graph: SceneGraph
    hand_model: ModelInstanceIndex
    object_model: ModelInstanceIndex
    object_body_name: str
    hand_q_indices: np.ndarray
    floating_q_slice: slice | None
    object_q_slice: slice | None
    hand_geometry_links: dict[GeometryId, str] = field(default_factory=dict)
    object_geometry_parts: dict[GeometryId, str] = field(default_factory=dict)

    @property
    def object_body(self):
        return self.plant.GetBodyByName(self.object_body_name, self.object_model)

    def prismatic_joints(self) -> set[str]:
        """Names of the hand's prismatic joints (their values are metres; the others radians)."""
        return {name for name in self.hand.joint_names
                if self.plant.GetJointByName(name, self.hand_model).type_name() == "prismatic"}

    def plant_positions(self, X_OH: RigidTransform | None, q_hand: np.ndarray, base=None) -> np.ndarray:
        """The plant's q for a hand configuration (optimization scenes: with the wrist pose X_OH)."""
        q = np.array(base if base is not None else self.plant.GetPositions(self.plant.CreateDefaultContext()))
        q[self.hand_q_indices] = np.asarray(q_hand, float)
        if self.floating_q_slice is not None and X_OH is not None:
            quaternion = X_OH.rotation().ToQuaternion()
            q[self.floating_q_slice] = np.concatenate(
                [[quaternion.w(), quaternion.x(), quaternion.y(), quaternion.z()], X_OH.translation()]
            )
        return q


def obj_text(vertices: np.ndarray, faces: np.ndarray | None = None) -> str:
    """Wavefront OBJ text for a triangle mesh (faces 0-based in, 1-based out)."""
    lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in np.asarray(vertices, float)]
    if faces is not None:
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in np.asarray(faces, int)]
    return "\n".join(lines) + "\n"


def _convex_from_vertices(vertices: np.ndarray, name: str) -> Convex:
    """A Drake Convex shape from a point set (Drake takes the hull of the OBJ's vertices)."""
    from scipy.spatial import ConvexHull

    hull = ConvexHull(vertices)
    memory = MemoryFile(obj_text(vertices, hull.simplices), ".obj", name)
    return Convex(InMemoryMesh(mesh_file=memory))


def _contact_properties(config: SceneConfig, compliant: bool | None = None) -> ProximityProperties:
    """Contact material; with hydroelastic contact, hand geometry is compliant (soft pads that
    touch over a patch and so resist torsion) and object pieces are rigid."""
    properties = ProximityProperties()
    AddContactMaterial(
        dissipation=config.dissipation_s,
        point_stiffness=config.point_stiffness_N_per_m,
        friction=CoulombFriction(config.friction, config.friction),
        properties=properties,
    )
    if config.hydroelastic and compliant is not None:
        if compliant:
            AddCompliantHydroelasticProperties(config.hydroelastic_resolution_m, config.hydroelastic_modulus_Pa, properties)
        else:
            AddRigidHydroelasticProperties(config.hydroelastic_resolution_m, properties)
    return properties


def _add_object(plant: MultibodyPlant, obj, config: SceneConfig) -> tuple[ModelInstanceIndex, str, dict]:
    """Add the object as one body with its convex pieces (collision) and part meshes (visual)."""
    model = plant.AddModelInstance("object")
    I = np.asarray(obj.inertia_O, float)
    inertia = SpatialInertia.MakeFromCentralInertia(
        obj.mass_kg,
        np.asarray(obj.com_O, float),
        RotationalInertia(I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]),
    )
    body = plant.AddRigidBody("object", model, inertia)
    properties = _contact_properties(config, compliant=False)
    geometry_parts: dict[GeometryId, str] = {}
    for index, piece in enumerate(obj.convex_pieces):
        shape = _convex_from_vertices(piece.vertices_O, f"piece_{index}.obj")
        geometry_id = plant.RegisterCollisionGeometry(
            body, RigidTransform(), shape, f"piece_{index}_{piece.part}", properties
        )
        geometry_parts[geometry_id] = piece.part
    for part_index, part in enumerate(obj.part_names):
        faces = obj.faces[obj.face_labels == part_index]
        if len(faces) == 0:
            continue
        memory = MemoryFile(obj_text(obj.vertices_O, faces), ".obj", f"{part}.obj")
        colour = PART_COLOURS[part_index % len(PART_COLOURS)]
        plant.RegisterVisualGeometry(
            body, RigidTransform(), Mesh(InMemoryMesh(mesh_file=memory)), f"visual_{part}", np.array(colour)
        )
    return model, body.name(), geometry_parts


def _set_hand_contact_properties(plant: MultibodyPlant, scene_graph: SceneGraph, model, config) -> dict:
    """Give every hand collision geometry the scene's friction/stiffness; return id -> link name."""
    links: dict[GeometryId, str] = {}
    source_id = plant.get_source_id()
    for body_index in plant.GetBodyIndices(model):
        body = plant.get_body(body_index)
        for geometry_id in plant.GetCollisionGeometriesForBody(body):
            scene_graph.AssignRole(source_id, geometry_id, _contact_properties(config, compliant=True), RoleAssign.kReplace)
            links[geometry_id] = body.name()
    return links


def _set_pd_gains(plant: MultibodyPlant, model, config: SceneConfig) -> None:
    """Drake's implicit PD on every hand actuator, gains scaled by the actuator's effort limit."""
    # GetJointActuatorIndices(model) is empty before Finalize, so filter all actuators by model.
    for index in range(plant.num_actuators()):
        actuator = plant.get_mutable_joint_actuator(JointActuatorIndex(index))
        if actuator.model_instance() != model:
            continue
        prismatic = actuator.joint().type_name() == "prismatic"
        saturation = config.pd_saturation_prismatic_m if prismatic else config.pd_saturation_revolute_rad
        kp = actuator.effort_limit() / saturation
        actuator.set_controller_gains(PdControllerGains(p=kp, d=kp * config.pd_kd_ratio))


def build_scene(hand: "hands_module.HandSpec | str", obj, config: SceneConfig = SceneConfig(), meshcat=None) -> Scene:
    """Build the diagram for ``hand`` and ``obj`` (an `graspopt.objects.ObjectInstance`).

    Args:
        hand: a hand spec or a registered hand name.
        obj: the object; its frame O is the world frame in optimization scenes.
        config: the mode and contact/actuation parameters.
        meshcat: optional `pydrake.geometry.Meshcat`; if given, a MeshcatVisualizer is added.

    Returns:
        The built Scene. In simulation scenes gravity is zero: the verification protocol applies
        gravity, the lift's inertial force and disturbances to the object as external forces
        (exact for a wrist that only translates, which is what the protocols do).
    """
    spec = hands_module.load_hand_spec(hand) if isinstance(hand, str) else hand
    builder = DiagramBuilder()
    simulation = config.mode == "simulation"
    plant_config = MultibodyPlantConfig(
        time_step=config.time_step_s if simulation else 0.0,
        discrete_contact_approximation=config.contact_approximation if simulation else "",
        contact_model="hydroelastic_with_fallback" if (simulation and config.hydroelastic) else "point",
    )
    plant, scene_graph = AddMultibodyPlant(plant_config, builder)
    # Optimization scenes hold couplings as linear equalities (see synthesis.py), not couplers.
    hand_model = hands_module.add_hand_to_plant(plant, spec, allow_uncoupled=not simulation)
    hand_root = plant.GetBodyByName(spec.hand_frame, hand_model)
    object_model, object_body_name, object_parts = _add_object(plant, obj, config)
    object_body = plant.GetBodyByName(object_body_name, object_model)
    if simulation:
        plant.WeldFrames(plant.world_frame(), hand_root.body_frame(), RigidTransform())
        plant.mutable_gravity_field().set_gravity_vector(np.zeros(3))
        _set_pd_gains(plant, hand_model, config)
    else:
        plant.WeldFrames(plant.world_frame(), object_body.body_frame(), RigidTransform())
    hand_links = _set_hand_contact_properties(plant, scene_graph, hand_model, config)
    plant.Finalize()
    if meshcat is not None:
        from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams

        MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, MeshcatVisualizerParams(role=Role.kIllustration))
    diagram = builder.Build()

    floating_slice = object_slice = None
    if simulation:
        start = object_body.floating_positions_start()
        object_slice = slice(start, start + 7)
    else:
        start = hand_root.floating_positions_start()
        floating_slice = slice(start, start + 7)
    return Scene(
        config=config,
        hand=spec,
        object=obj,
        diagram=diagram,
        plant=plant,
        scene_graph=scene_graph,
        hand_model=hand_model,
        object_model=object_model,
        object_body_name=object_body_name,
        hand_q_indices=hands_module.joint_position_indices(plant, hand_model, spec),
        floating_q_slice=floating_slice,
        object_q_slice=object_slice,
        hand_geometry_links=hand_links,
        object_geometry_parts=object_parts,
    )


@dataclass(frozen=True)
class PairDistance:
    """Signed distance between one hand collision geometry and one object convex piece.

    ``p_O_object`` / ``p_O_hand`` are the witness points in O (the object is welded at W == O).
    """

    link: str
    part: str
    hand_geometry: GeometryId
    object_geometry: GeometryId
    distance_m: float
    p_O_object: np.ndarray
    p_O_hand: np.ndarray


class SceneQuery:
    """Kinematic distance queries on an optimization scene, with its own contexts."""

    def __init__(self, scene: Scene):
        if scene.floating_q_slice is None:
            raise ValueError("SceneQuery needs an optimization scene (object welded, hand floating)")
        self.scene = scene
        self.diagram_context = scene.diagram.CreateDefaultContext()
        self.plant_context = scene.plant.GetMyMutableContextFromRoot(self.diagram_context)
        self.scene_graph_context = scene.scene_graph.GetMyContextFromRoot(self.diagram_context)
        self._query_port = scene.scene_graph.get_query_output_port()

    def set_pose(self, X_OH: RigidTransform, q_hand: np.ndarray) -> None:
        plant = self.scene.plant
        plant.SetPositions(self.plant_context, self.scene.plant_positions(X_OH, q_hand, base=plant.GetPositions(self.plant_context)))

    def query_object(self):
        """The scene graph's QueryObject at the positions now in ``plant_context``."""
        return self._query_port.Eval(self.scene_graph_context)

    def min_hand_object_distance(self, X_OH: RigidTransform, q_hand: np.ndarray, max_distance_m: float = 0.5) -> float:
        """Smallest hand-geometry / object-piece signed distance (m), capped at ``max_distance_m``:
        the minimum over `hand_object_distances` without building a `PairDistance` per pair."""
        self.set_pose(X_OH, q_hand)
        query = self._query_port.Eval(self.scene_graph_context)
        links, parts = self.scene.hand_geometry_links, self.scene.object_geometry_parts
        best = max_distance_m
        for result in query.ComputeSignedDistancePairwiseClosestPoints(max_distance_m):
            a, b = result.id_A, result.id_B
            if ((a in links and b in parts) or (a in parts and b in links)) and result.distance < best:
                best = float(result.distance)
        return best

    def link_part_distances(self, X_OH: RigidTransform, q_hand: np.ndarray,
                            max_distance_m: float = 0.05) -> list[tuple[str, str, float]]:
        """(hand link, object part, signed distance m) of every hand-geometry / object-piece pair
        closer than ``max_distance_m``: `hand_object_distances` without the witness points and
        geometry ids (no world poses looked up), for scores that need only the distances."""
        links, parts = self.scene.hand_geometry_links, self.scene.object_geometry_parts
        _, pairs = self._hand_object_pairs(X_OH, q_hand, max_distance_m)
        return [(links[a], parts[b], float(result.distance)) for result, a, b, _ in pairs]

    def _hand_object_pairs(self, X_OH: RigidTransform, q_hand: np.ndarray, max_distance_m: float):
        """(query object, pairs) at (X_OH, q_hand): Drake's closest-point results of the
        hand-geometry / object-piece pairs closer than ``max_distance_m``, each as (result, hand
        geometry id, object geometry id, swapped), swapped when Drake reported the object as A."""
        self.set_pose(X_OH, q_hand)
        query = self._query_port.Eval(self.scene_graph_context)
        links, parts = self.scene.hand_geometry_links, self.scene.object_geometry_parts
        pairs = []
        for result in query.ComputeSignedDistancePairwiseClosestPoints(max_distance_m):
            a, b = result.id_A, result.id_B
            if a in links and b in parts:
                pairs.append((result, a, b, False))
            elif b in links and a in parts:
                pairs.append((result, b, a, True))
        return query, pairs

    def hand_object_distances(self, X_OH: RigidTransform, q_hand: np.ndarray, max_distance_m: float = 0.05) -> list[PairDistance]:
        """Every hand-geometry / object-piece pair closer than ``max_distance_m`` (m)."""
        links, parts = self.scene.hand_geometry_links, self.scene.object_geometry_parts
        query, found = self._hand_object_pairs(X_OH, q_hand, max_distance_m)
        pairs = []
        for result, a, b, swapped in found:
            p_A, p_B = (result.p_BCb, result.p_ACa) if swapped else (result.p_ACa, result.p_BCb)
            X_WA = query.GetPoseInWorld(a)
            X_WB = query.GetPoseInWorld(b)
            pairs.append(PairDistance(links[a], parts[b], a, b, float(result.distance), X_WB @ p_B, X_WA @ p_A))
        return pairs
