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

    _programs: dict = field(default_factory=dict)
    _hand_frames: dict = field(default_factory=dict)

    @property
    def program(self):
        """The grasp program (`graspopt.synthesis.GraspProgram`) on the shared scene, default config."""
        return self.program_for(None)

    def program_for(self, config):
        """The grasp program with ``config`` (a `graspopt.synthesis.ProgramConfig`; None: the
        default) on the shared scene, one per config (cached)."""
        from graspopt.synthesis import GraspProgram, ProgramConfig

        config = config or ProgramConfig()
        if config not in self._programs:
            self._programs[config] = GraspProgram(self.spec, self.object, config, query=self.query,
                                                  kinematics=self.kinematics)
        return self._programs[config]

    def hand_frame(self, samples: int, fingers: tuple[str, ...] | None = None):
        """The hand's `graspopt.starts.HandFrame` with ``samples`` open-hand surface points, or
        that of a pinch of ``fingers`` (closing toward `GraspProgram.pinch_pose`), cached."""
        key = (samples, tuple(sorted(fingers)) if fingers is not None else None)
        if key not in self._hand_frames:
            from graspopt.starts import hand_frame

            closed_q = self.program.pinch_pose(key[1]) if key[1] is not None else None
            self._hand_frames[key] = hand_frame(self.kinematics, samples, key[1], closed_q)
        return self._hand_frames[key]


def get_workbench(hand: str, object_ref: "str | ObjectRef", scale: float | None = None,
                  hand_dirs: tuple[str, ...] = ()) -> Workbench:
    """The cached workbench of this process (see `graspopt.scenecache.get_scene_cache`)."""
    return get_scene_cache(hand, object_ref, scale, hand_dirs, kind=Workbench)
