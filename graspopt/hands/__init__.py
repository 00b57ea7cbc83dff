"""Hands are data: `models/sdf/<name>/<name>.sdf` plus `spec.yaml` (schema in docs/hand_spec.md).

- `spec`: the validated `HandSpec` and its errors;
- `registry`: which hands exist and loading their specs;
- `plant`: a hand as a Drake MultibodyPlant (floating root = hand frame H, couplers);
- `kinematics`: FK, surface sampling, posed collision primitives, the closing axis;
- `check`: everything the programs and the simulation ask of a user's hand, checked up front;
- `cli`: ``python -m graspopt.hands``.
"""

from graspopt.hands.check import check_hand
from graspopt.hands.kinematics import HandKinematics
from graspopt.hands.plant import add_hand_to_plant, joint_position_indices
from graspopt.hands.registry import (builtin_hand_dir, hand_search_dirs, list_hands, load_hand_spec,
                                     registry_json)
from graspopt.hands.spec import (HAND_PATH_ENV, SPEC_FILE, ContactCandidate, Coupling, HandError, HandSpec,
                                 JointSpec, UnknownHandError)

__all__ = ["HAND_PATH_ENV", "SPEC_FILE", "ContactCandidate", "Coupling", "HandError", "HandKinematics", "HandSpec",
           "JointSpec", "UnknownHandError", "add_hand_to_plant", "builtin_hand_dir", "check_hand", "hand_search_dirs",
           "joint_position_indices", "list_hands", "load_hand_spec", "main", "registry_json"]


def main(argv=None) -> int:
    """``python -m graspopt.hands`` (see `graspopt.hands.cli`)."""
    from graspopt.hands.cli import main as cli_main

    return cli_main(argv)
