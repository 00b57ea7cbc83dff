"""Per-process cache of the scene machinery for one (hand, object): built once, reused per grasp.

Worker processes (local pools or Ray) cannot receive pydrake objects, so each builds its own
cache on first use from plain names. A `SceneCache` holds the hand spec, the object, one
optimization scene with its `SceneQuery`, the analyzer and the verifiers: everything the
yardstick needs, and nothing of the grasp program. The program's `graspopt.workbench.Workbench`
extends the same cache entry with the program, so both share one scene.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from typing import Any

from graspopt import hands, objects
from graspopt.record import ObjectRef


@dataclass
class SceneCache:
    """The hand spec, the object, and lazily built scene query, analyzer and verifiers."""

    spec: "hands.HandSpec"
    object: "objects.ObjectInstance"
    _query: Any = None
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


_CACHES: dict[tuple, SceneCache] = {}
_OBJECTS: dict[tuple, "objects.ObjectInstance"] = {}


def _cached_object(object_key: tuple, object_ref: "str | ObjectRef", scale: float | None) -> "objects.ObjectInstance":
    """The object of a reference, loaded once per process and shared by every hand's entry."""
    if object_key not in _OBJECTS:
        _OBJECTS[object_key] = (object_ref.load() if isinstance(object_ref, ObjectRef)
                                else objects.load_object(object_ref, scale=scale))
    return _OBJECTS[object_key]


def get_scene_cache(hand: str, object_ref: "str | ObjectRef", scale: float | None = None,
                    hand_dirs: tuple[str, ...] = (), kind: type = SceneCache) -> SceneCache:
    """The cached scene machinery of this process for (hand, object reference, scale).

    ``object_ref`` is a string `graspopt.objects.load_object` accepts, or a record's `ObjectRef`
    (loaded with its id and content hash checked; ``scale`` is then ignored: the reference has it).
    ``kind`` is the class of entry wanted (a subclass such as the program's Workbench); an entry
    of a base class is extended in place of being rebuilt, so every user shares one scene.
    """
    if isinstance(object_ref, ObjectRef) and object_ref.path is None:
        object_ref = object_ref.ref  # a library id: the same entry as for the id string
    if isinstance(object_ref, ObjectRef):
        object_key = (json.dumps(object_ref.to_json(), sort_keys=True), None)
    else:
        object_key = (object_ref, scale)
    key = (hand, *object_key, tuple(hand_dirs))
    entry = _CACHES.get(key)
    if entry is None:
        spec = hands.load_hand_spec(hand, extra_dirs=hand_dirs)
        entry = kind(spec, _cached_object(object_key, object_ref, scale), _reference=object_ref)
    elif not isinstance(entry, kind):
        entry = kind(**{f.name: getattr(entry, f.name) for f in fields(entry)})
    _CACHES[key] = entry
    return entry
