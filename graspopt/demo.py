"""The main job on an embedded default: verified grasps of a mug for two hands, with HTML views.

    python -m graspopt.demo --out demo_output

Runs `graspopt.synthesize` (Drake NLP + force-closure QP + simulated lift, all on the CPU) for the
Panda gripper and the Barrett hand on the library mug (seed 0), writes the grasp records, the
attempt summary and one MeshCat HTML file per hand (one grasp per second of its animation).
Then the language step: the shipped front-end model (`models/graspllm/tiny-centre-mini`) answers an
instruction on the same mug, and `llm_frontend.generate --refine` refines and verifies its
proposals (`language.jsonl`, `language.html`).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

from graspopt.cli import UserError, check_output_path, positive_int, run_main

DEFAULT_HANDS = ("panda", "barrett")
DEFAULT_OBJECT = "mug"
DEFAULT_INSTRUCTION = "Use the Barrett hand to grasp the mug by its body."


SHIPPED_MODEL = Path(__file__).resolve().parents[1] / "models" / "graspllm" / "tiny-centre-mini"


def language_step(out: Path, object_id: str, instruction: str, num: int, seed: int) -> int:
    """Run the front end on the shipped model (if the checkout has it); returns its exit code.

    It runs as its own process (``python -m llm_frontend.generate``): the Drake core never
    imports the front end or torch.
    """
    if not (SHIPPED_MODEL / "bundle.json").is_file():
        print(f"language step skipped: no trained model at {SHIPPED_MODEL}")
        return 0
    print(f"language step: {instruction!r}", flush=True)
    path = out / "language.html"
    command = [sys.executable, "-m", "llm_frontend.generate", "--model", str(SHIPPED_MODEL), "--object", object_id,
               "--instruction", instruction, "--num", str(num), "--seed", str(seed), "--refine",
               "--out", str(out / "language.jsonl"), "--html", str(path), "--quiet"]
    code = subprocess.run(command, check=False).returncode
    if code != 0:
        return code
    print(f"language step: view {path}")
    return 0


@run_main
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m graspopt.demo",
        description="Synthesize and verify a few grasps of a mug for two hands; write records and HTML views.",
        epilog="example: python -m graspopt.demo --out demo_output --num 3",
    )
    parser.add_argument("--out", type=Path, default=Path("demo_output"), help="output folder")
    parser.add_argument("--hands", default=",".join(DEFAULT_HANDS), help="comma list of hands")
    parser.add_argument("--object", default=DEFAULT_OBJECT, help="library id or category")
    parser.add_argument("--num", type=positive_int, default=3, help="verified grasps per hand")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=positive_int, default=1, help="local worker processes")
    parser.add_argument("--instruction", default=DEFAULT_INSTRUCTION, help="the language step's request")
    parser.add_argument("--no-language", action="store_true", help="skip the language step")
    args = parser.parse_args(argv)
    check_output_path(args.out, "dir")

    from graspopt import hands, objects, synthesize, viz
    from graspopt.record import atomic_write_text, read_records

    started = time.perf_counter()
    hand_names = [h.strip() for h in args.hands.split(",")]
    try:
        obj = objects.load_object(args.object, seed=args.seed)
    except ValueError as error:
        raise UserError(str(error)) from None
    print(f"object {obj.object_id}: parts {', '.join(obj.part_names)}, mass {obj.mass_kg:.3f} kg")
    code = synthesize.main([
        "--hand", ",".join(hand_names), "--object", obj.object_id, "--num", str(args.num),
        "--seed", str(args.seed), "--out", str(args.out), "--workers", str(args.workers),
    ])
    if code != 0:
        return code
    records = [record for _, record in read_records(args.out / "grasps.jsonl")[0]]
    for name in hand_names:
        spec = hands.load_hand_spec(name)
        chosen = [r for r in records if r.hand == name]
        if not chosen:
            print(f"{name}: no verified grasps; see {args.out / 'summary.json'}")
            continue
        path = atomic_write_text(args.out / f"{name}.html", viz.records_html(spec, obj, chosen))
        passed = sum(r.metrics["verification"]["passed"] for r in records if r.hand == name)
        print(f"{name}: {len(chosen)} grasps ({passed} verified by '{records[0].metrics['verification']['protocol']}'), view {path}")
    summary = json.loads((args.out / "summary.json").read_text())
    total = sum(row["kept"] for row in summary["rows"])
    print(f"synthesis: {total} verified grasps in {time.perf_counter() - started:.0f} s; records in {args.out / 'grasps.jsonl'}")
    if not args.no_language:
        code = language_step(args.out, obj.object_id, args.instruction, 4, args.seed)
        if code != 0:
            return code
    print(f"done in {time.perf_counter() - started:.0f} s")
    return 0 if total else 1


if __name__ == "__main__":
    sys.exit(main())
