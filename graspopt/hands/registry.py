"""The hand registry: which hands exist (built-in, $GRASPOPT_HAND_PATH, --hand-dir) and their specs."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from graspopt.hands.kinematics import HandKinematics
from graspopt.hands.spec import HAND_PATH_ENV, SPEC_FILE, HandError, HandSpec, UnknownHandError, parse_spec_file

def builtin_hand_dir() -> Path:
    """The repository's built-in hand folder, `<repo>/models/sdf`."""
    return Path(__file__).resolve().parents[2] / "models" / "sdf"


def hand_search_dirs(extra_dirs=()) -> list[Path]:
    """Built-in dir, then $GRASPOPT_HAND_PATH entries (os.pathsep-separated), then `extra_dirs`; deduplicated."""
    env = [p for p in os.environ.get(HAND_PATH_ENV, "").split(os.pathsep) if p]
    dirs: list[Path] = []
    for d in [builtin_hand_dir(), *env, *extra_dirs]:
        p = Path(d).expanduser().resolve()
        if p not in dirs:
            dirs.append(p)
    return dirs


def _hand_folders(extra_dirs=()) -> dict[str, Path]:
    folders: dict[str, Path] = {}
    for d in hand_search_dirs(extra_dirs):
        if not d.is_dir():
            continue
        for sub in sorted(d.iterdir()):
            if (sub / SPEC_FILE).is_file():
                if sub.name in folders:
                    raise HandError(f"hand '{sub.name}' is defined twice ({folders[sub.name]} and {sub}); "
                                    "rename one folder or drop one search dir")
                folders[sub.name] = sub
    return folders


def list_hands(extra_dirs=()) -> list[str]:
    """Names of all hands (folders holding a spec.yaml) in the search directories, sorted."""
    return sorted(_hand_folders(extra_dirs))


def load_hand_spec(name: str, extra_dirs=()) -> HandSpec:
    """Loads and validates the spec of hand `name` (cached per spec file).

    Raises:
        UnknownHandError: no such hand; the message lists the known names.
        HandError: the spec is malformed; the message names the file and the field.
    """
    folders = _hand_folders(extra_dirs)
    if name not in folders:
        raise UnknownHandError(f"unknown hand '{name}'; known hands: {sorted(folders)} "
                               f"(add a folder via --hand-dir or ${HAND_PATH_ENV})")
    return parse_spec_file(str(folders[name] / SPEC_FILE))


def _rounded(vector: np.ndarray) -> list[float]:
    return [round(float(v), 6) + 0.0 for v in vector]  # + 0.0: no "-0.0" in the JSON


def registry_json(extra_dirs=()) -> list[dict]:
    """A JSON-able summary of every hand: joints (with couplings), counts, fingers, and its axes in
    H: the approach axis (palm normal, from the spec), the closing axis (unsigned, from the
    fingertips' motion, see `HandKinematics.closing_axis_H`) and the palm point (m)."""
    out = []
    for name in list_hands(extra_dirs):
        spec = load_hand_spec(name, extra_dirs)
        couplings = {c.follower: c for c in spec.couplings}
        joints = []
        for j in spec.joints:
            entry = {"name": j.name, "lower": j.lower, "upper": j.upper}
            if j.name in couplings:
                c = couplings[j.name]
                entry.update(leader=c.leader, ratio=c.ratio, offset=c.offset)
            joints.append(entry)
        out.append({"name": name, "hand_frame": spec.hand_frame, "sdf": str(spec.sdf_path),
                    "num_finger_joints": spec.num_joints, "num_independent_dof": spec.num_independent,
                    "joints": joints, "fingers": {f: list(links) for f, links in spec.fingers.items()},
                    "approach_axis_H": _rounded(spec.approach_axis_H),
                    "closing_axis_H": _rounded(HandKinematics(spec).closing_axis_H()),
                    "palm_point_H": _rounded(spec.palm_point_H)})
    return out
