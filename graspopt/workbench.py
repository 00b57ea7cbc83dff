"""The program's per-process cache: the scene cache (`graspopt.scenecache`) plus the grasp program.

`synthesize` and `refine` go through here; the yardstick (`verify`, metrics, re-verification)
uses `graspopt.scenecache` directly and never builds the program.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from graspopt.record import ObjectRef
from graspopt.scenecache import SceneCache, get_scene_cache


@dataclass
class Workbench(SceneCache):
    """A `SceneCache` with the grasp program on its scene."""

    _program: Any = None
    _hand_frames: dict = field(default_factory=dict)

    @property
    def program(self):
        """The grasp program (`graspopt.synthesis.GraspProgram`) on the shared scene."""
        if self._program is None:
            from graspopt.synthesis import GraspProgram

            self._program = GraspProgram(self.spec, self.object, query=self.query, kinematics=self.kinematics)
        return self._program

    def hand_frame(self, samples: int):
        """The hand's `graspopt.starts.HandFrame` with ``samples`` open-hand surface points (cached)."""
        if samples not in self._hand_frames:
            from graspopt.starts import hand_frame

            self._hand_frames[samples] = hand_frame(self.kinematics, samples)
        return self._hand_frames[samples]


def get_workbench(hand: str, object_ref: "str | ObjectRef", scale: float | None = None,
                  hand_dirs: tuple[str, ...] = ()) -> Workbench:
    """The cached workbench of this process (see `graspopt.scenecache.get_scene_cache`)."""
    return get_scene_cache(hand, object_ref, scale, hand_dirs, kind=Workbench)
