"""Per-process cache of the Drake machinery for one (hand, object): built once, reused per grasp.

Worker processes (local pools or Ray) cannot receive pydrake objects, so each builds its own
workbench on first use from plain names; `synthesize`, `refine` and `verify` all go through here.
The scene layer (one optimization scene and its `SceneQuery`) is shared by the yardstick
(analyzer, verifiers) and the program; the yardstick never builds the program.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

from graspopt import hands, objects
from graspopt.record import ObjectRef


@dataclass
class Workbench:
    """The hand spec, the object, and lazily built program, analyzer and verifiers."""

    spec: "hands.HandSpec"
    object: "objects.ObjectInstance"
    _query: Any = None
    _program: Any = None
    _analyzer: Any = None
    _verifiers: dict[str, Any] = field(default_factory=dict)
    _kinematics: Any = None
    _surface: Any = None
    _reference: Any = None

    @property
    def object_ref(self) -> ObjectRef:
        """How records made here name the object (`graspopt.objects.reference_json`): the library
        id, or the file or folder it was loaded from with its content hash and import options."""
        if not isinstance(self._reference, ObjectRef):
            reference = objects.reference_json(self.object, str(self._reference or self.object.object_id))
            self._reference = ObjectRef.from_json(reference)
        return self._reference

    @property
    def kinematics(self):
        if self._kinematics is None:
            self._kinematics = hands.HandKinematics(self.spec)
        return self._kinematics

    @property
    def surface(self):
        """4096 seeded surface samples of the object (points, normals, part labels), where
        synthesis starts its approaches."""
        if self._surface is None:
            self._surface = objects.sample_surface(self.object, 4096, seed=0)
        return self._surface

    @property
    def query(self):
        """Distance queries on the optimization scene (object welded at O, hand floating)."""
        if self._query is None:
            from graspopt.scene import SceneConfig, SceneQuery, build_scene

            self._query = SceneQuery(build_scene(self.spec, self.object, SceneConfig(mode="optimization")))
        return self._query

    @property
    def program(self):
        """The grasp program (`graspopt.synthesis.GraspProgram`) on the shared scene."""
        if self._program is None:
            from graspopt.synthesis import GraspProgram

            self._program = GraspProgram(self.spec, self.object, query=self.query)
        return self._program

    @property
    def analyzer(self):
        """The grasp metrics (`graspopt.evaluate.GraspAnalyzer`) on the shared scene."""
        if self._analyzer is None:
            from graspopt.evaluate import GraspAnalyzer

            self._analyzer = GraspAnalyzer(self.spec, self.object, query=self.query, kinematics=self.kinematics)
        return self._analyzer

    def verifier(self, protocol: str):
        """The simulation (`graspopt.verification.Verifier`) for a protocol name."""
        if protocol not in self._verifiers:
            from graspopt.verification import Verifier

            self._verifiers[protocol] = Verifier(self.spec, self.object, protocol, kinematics=self.kinematics)
        return self._verifiers[protocol]


_WORKBENCHES: dict[tuple, Workbench] = {}


def get_workbench(hand: str, object_ref: "str | ObjectRef", scale: float | None = None,
                  hand_dirs: tuple[str, ...] = ()) -> Workbench:
    """The cached workbench of this process for (hand, object reference, scale).

    ``object_ref`` is a string `graspopt.objects.load_object` accepts, or a record's `ObjectRef`
    (loaded with its id and content hash checked; ``scale`` is then ignored: the reference has it).
    """
    if isinstance(object_ref, ObjectRef) and object_ref.path is None:
        object_ref = object_ref.ref  # a library id: the same workbench as for the id string
    if isinstance(object_ref, ObjectRef):
        key = (hand, json.dumps(object_ref.to_json(), sort_keys=True), None, tuple(hand_dirs))
    else:
        key = (hand, object_ref, scale, tuple(hand_dirs))
    if key not in _WORKBENCHES:
        spec = hands.load_hand_spec(hand, extra_dirs=hand_dirs)
        if isinstance(object_ref, ObjectRef):
            obj = object_ref.load()
        else:
            obj = objects.load_object(object_ref, scale=scale)
        _WORKBENCHES[key] = Workbench(spec, obj, _reference=object_ref)
    return _WORKBENCHES[key]
