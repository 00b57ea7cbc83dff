"""`python -m graspopt.hands`: list the registered hands (or print them as JSON)."""

from __future__ import annotations

import argparse
import json
import sys

from graspopt.cli import UserError, existing_dir, run_main
from graspopt.hands.registry import registry_json
from graspopt.hands.spec import HandError

@run_main
def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m graspopt.hands",
        description="List the registered hands (built-in, $GRASPOPT_HAND_PATH and --hand-dir folders).",
        epilog="example: python -m graspopt.hands --json --hand-dir tests/fixtures/hands")
    parser.add_argument("--json", action="store_true", help="print the registry as JSON")
    parser.add_argument("--hand-dir", action="append", default=[], metavar="DIR", type=existing_dir,
                        help="extra folder whose sub-folders with a spec.yaml are hands (repeatable)")
    args = parser.parse_args(argv)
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


if __name__ == "__main__":
    sys.exit(main())
