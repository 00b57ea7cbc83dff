"""`python -m graspopt.hands`: list the registered hands (or print them as JSON)."""

from __future__ import annotations

import argparse
import json
import sys

from graspopt.cli import UserError, existing_dir, run_main
from graspopt.hands.registry import list_hands, registry_json
from graspopt.hands.spec import HandError

@run_main
def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m graspopt.hands",
        description="List the registered hands (built-in, $GRASPOPT_HAND_PATH and --hand-dir folders).",
        epilog="examples: python -m graspopt.hands --json --hand-dir tests/fixtures/hands; "
               "python -m graspopt.hands --check --hand-dir MY_HANDS")
    parser.add_argument("--json", action="store_true", help="print the registry as JSON")
    parser.add_argument("--check", action="store_true",
                        help="also build every hand's plants and check what synthesis and the simulation need "
                             "(SDF parses, couplings, primitives, units, no self-collision at the open pose); "
                             "exit 2 naming the first fault of each hand that fails")
    parser.add_argument("--hand-dir", action="append", default=[], metavar="DIR", type=existing_dir,
                        help="extra folder whose sub-folders with a spec.yaml are hands (repeatable)")
    args = parser.parse_args(argv)
    if args.check:  # hand by hand: one broken hand does not hide the others
        return _check_all(list_hands([str(d) for d in args.hand_dir]), [str(d) for d in args.hand_dir])
    try:
        registry = registry_json([str(d) for d in args.hand_dir])
    except HandError as e:
        raise UserError(str(e)) from None
    if args.json:
        print(json.dumps(registry, indent=2))
        return 0
    print(f"{'hand':<12}{'joints':>7}{'indep.':>7}  fingers")
    for hand in registry:
        print(f"{hand['name']:<12}{hand['num_finger_joints']:>7}{hand['num_independent_dof']:>7}  "
              f"{', '.join(hand['fingers'])}")
    return 0


def _check_all(names, hand_dirs) -> int:
    """One line per hand, "ok" or its fault (`graspopt.hands.check_hand`); 2 if any failed."""
    from graspopt.hands.check import check_hand
    from graspopt.hands.registry import load_hand_spec

    failed = 0
    for name in names:
        try:
            check_hand(load_hand_spec(name, extra_dirs=hand_dirs))
            print(f"{name:<12}ok")
        except HandError as error:
            failed += 1
            print(f"{name:<12}{error}")
    return 2 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
