"""Synthesis benchmark: per hand over library objects, how many attempts give verified grasps, at what cost.

    python benchmarks/synthesis.py [--categories 10 | --objects mug,can,box] [--num 3] [--workers 2]
        [--starts auto|surface|antipodal] [--quality wrench|none] [--press constraint|cost [--press-cosine C]]
        [--candidates K [--min-score S] [--simulate S]]
        [--also-protocols dexgraspbench-squeeze] [--keep-within 0.01,10]
        [--dexgraspbench 10] [--profile]
        [--out benchmarks/out/synthesis]

The program options default to `graspopt.synthesize`'s own (auto starts, the wrench energy, 5
candidates simulated best first until one passes), so a run without them measures what a user gets.

For each hand and each object (library category, instance seed 0) it runs `graspopt.synthesize`
(resumable: a second run with the same options reuses the shards; the default --out names the
options) and reports attempts, verified grasps, yield with its 95 % Wilson interval, CPU seconds
per verified grasp (all attempts' CPU time, verification included: total over objects, and the
median over objects), the largest penetration of a kept grasp, the fraction and median of kept
grasps with Ferrari-Canny epsilon > 0 (and its quartiles), and how many of the objects' parts a kept grasp touched.

``--objects pybullet-random`` uses a seeded subset (``--random-count``, rng seed 0) of pybullet's
``random_urdfs`` meshes instead: real meshes made by nobody here, with no parts and no category.
Only the data files are read (``--pybullet-data``: the ``pybullet_data`` folder, e.g. unzipped
from ``pip download pybullet==3.2.7 --no-deps``); each mesh is scaled by the URDFs' 0.015 and
imported like a user's mesh. pybullet itself is not needed.

``--objects unseen`` uses our own unseen set (`unseen_set`: ten part-labelled meshes made from
seed 0 by perturbing library meshes and by manifold3d CSG, each imported with
``python -m graspopt.objects --import`` into ``OUT/objects``), so the program sees user meshes.

Every (hand, object) pair that kept no grasp is listed after the table with the reason the
summary gives (`graspopt.feasibility.zero_yield_reason`).

``--dexgraspbench N`` re-verifies up to N kept grasps per hand with the `dexgraspbench` protocol.
``--profile`` runs in this process under cProfile with a CPU-time clock (time.process_time) and
prints where the CPU time goes, per stage of the attempt (the profiler's overhead inflates the
Python-heavy stages; the shares are what to read).
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import pstats
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import git_commit, median, table, wilson_interval  # noqa: E402

from graspopt import hands, objects  # noqa: E402
from graspopt.cli import margin_or_none, non_negative_float_or_none  # noqa: E402
from graspopt.candidate import LiftScreenConfig  # noqa: E402
from graspopt.starts import AntipodalConfig  # noqa: E402
from graspopt.synthesis import ProgramConfig  # noqa: E402
from graspopt.synthesize import STARTS, SynthesisConfig, synthesize  # noqa: E402
from graspopt.synthesize_cli import protocol_list  # noqa: E402
from graspopt.workbench import get_workbench  # noqa: E402

# (label, file suffix, function name, caller function name or None): cumulative CPU time of that
# function (when called from that caller) under the profiler.
STAGES = (
    ("attempt (all stages)", "graspopt/attempt.py", "_attempt", None),
    ("start: surface starts (sampling, rolls)", "graspopt/attempt.py", "_start", None),
    ("start: antipodal pairs + batched clearance", "graspopt/starts.py", "antipodal_starts", None),
    ("start: approach (sphere trace)", "graspopt/synthesis.py", "approach", None),
    ("start: close fingers", "graspopt/synthesis.py", "close", None),
    ("start: score (contacts + force-closure QP)", "graspopt/attempt.py", "score", None),
    ("contact targets", "graspopt/synthesis.py", "contact_targets", None),
    ("NLP solve (SNOPT projection)", "graspopt/synthesis.py", "project", None),
    ("NLP: quality energy callbacks", "graspopt/quality.py", "__call__", None),
    ("measure (all)", "graspopt/evaluate.py", "measure", None),
    ("measure: penetration check (two-sided)", "graspopt/evaluate.py", "penetration", "measure"),
    ("measure: force-closure QP + epsilon", "graspopt/force_closure.py", "evaluate_force_closure", "measure"),
    ("measure: contact annotation", "graspopt/evaluate.py", "contacts", "measure"),
    ("simulation (verification, all)", "graspopt/verification.py", "verify", None),
)


def stage_table(profile: pstats.Stats) -> str:
    """CPU seconds and share of the attempts' time per stage, from a process-time profile."""
    entries = profile.stats  # (file, line, name) -> (cc, nc, tt, ct, callers)

    def cumulative(suffix: str, name: str, caller: str | None) -> tuple[float, int]:
        total, calls = 0.0, 0
        for (file, _, function), (_, nc, _, ct, callers) in entries.items():
            if function != name or not file.endswith(suffix):
                continue
            if caller is None:
                total, calls = total + ct, calls + nc
            else:
                for (_, _, caller_name), (_, c_nc, _, c_ct) in callers.items():
                    if caller_name == caller:
                        total, calls = total + c_ct, calls + c_nc
        return total, calls

    attempts_total = cumulative(*STAGES[0][1:])[0] or float("nan")
    rows = []
    for label, suffix, name, caller in STAGES:
        seconds, calls = cumulative(suffix, name, caller)
        rows.append([label, calls, seconds, f"{100 * seconds / attempts_total:.1f}%"])
    return table(["stage", "calls", "CPU s", "share of attempts"], rows)


def quartiles(values: list[float]) -> str:
    """'p25/p75/max' of ``values`` (3 decimals), '-' for none."""
    if not values:
        return "-"
    import numpy as np

    low, high = np.percentile(values, [25, 75])
    return f"{low:.3f}/{high:.3f}/{max(values):.3f}"


def dexgraspbench_pass(grasps: list[dict], limit: int) -> tuple[int, int]:
    """(passed, tried) of the first ``limit`` kept grasps under the dexgraspbench protocol."""
    from graspopt.record import record_from_dict
    from graspopt.workbench import get_workbench

    passed = 0
    tried = grasps[:limit]
    for data in tried:
        record = record_from_dict(data)
        bench = get_workbench(record.hand, record.object.ref)
        passed += bool(bench.verifier("dexgraspbench").verify(record.X_OH(), bench.spec.joint_vector(record.joints)).passed)
    return passed, len(tried)


def pybullet_random_meshes(data_dir: Path, count: int, out: Path) -> tuple[list[str], list[tuple[str, str]]]:
    """(paths, refused) of ``count`` random_urdfs meshes (ids drawn with rng seed 0), scaled by
    0.015 (the URDFs' mesh scale, metres) and written under ``out/meshes``. Each is imported as a
    user's mesh would be (`graspopt.objects.load_object`); the ones the importer refuses (e.g. a
    mesh of two separate solids) are left out of ``paths`` and listed in ``refused`` as
    (name, the importer's message), so that the subset stays the seeded draw."""
    import numpy as np
    import trimesh

    from graspopt.fileio import atomic_write
    from graspopt.objects import ObjectError

    folder = data_dir / "random_urdfs"
    ids = sorted(p.name for p in folder.iterdir() if (p / f"{p.name}.obj").is_file())
    picks = sorted(np.random.default_rng(0).choice(len(ids), size=min(count, len(ids)), replace=False).tolist())
    paths, refused = [], []
    for index in picks:
        name = ids[index]
        target = out / "meshes" / f"random_{name}.obj"
        if not target.is_file():
            mesh = trimesh.load(folder / name / f"{name}.obj", force="mesh")
            mesh.apply_scale(0.015)
            target.parent.mkdir(parents=True, exist_ok=True)
            atomic_write(target, trimesh.exchange.obj.export_obj(mesh, include_normals=False, include_texture=False))
        try:
            objects.load_object(str(target.resolve()))
        except ObjectError as error:
            refused.append((target.stem, str(error).replace(f"{target.resolve()}: ", "")))
            continue
        paths.append(str(target.resolve()))
    return paths, refused


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--categories", type=int, default=10, help="the first N library categories")
    parser.add_argument("--objects", help="comma list of library categories (overrides --categories), "
                                          "or pybullet-random, or unseen (benchmarks/unseen_set.py)")
    parser.add_argument("--random-count", type=int, default=6, help="meshes of --objects pybullet-random")
    parser.add_argument("--pybullet-data", type=Path, help="pybullet_data folder (with --objects pybullet-random)")
    parser.add_argument("--num", type=int, default=3, help="verified grasps wanted per (hand, object)")
    parser.add_argument("--attempts-per-batch", type=int, default=8)
    parser.add_argument("--max-batches", type=int, default=2)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--hands", default="all")
    parser.add_argument("--starts", choices=STARTS, default="auto",
                        help="auto (default): each hand's spec.yaml synthesis_starts, as graspopt.synthesize does")
    parser.add_argument("--advance", action="store_true", help="antipodal starts: sphere-trace the hand in first")
    parser.add_argument("--ranked-starts", type=int, default=1, metavar="K",
                        help="antipodal starts: close K and keep the best by the start score")
    parser.add_argument("--quality", choices=("none", "wrench"), default="wrench",
                        help="grasp quality inside the NLP (graspopt.quality; ProgramConfig.quality)")
    parser.add_argument("--quality-weight", type=float, default=1.0, help="ProgramConfig.quality_weight")
    parser.add_argument("--close-contact-m", type=float, default=ProgramConfig.close_contact_m,
                        help="ProgramConfig.close_contact_m: a start's finger stops closing this close (m)")
    parser.add_argument("--quality-rounds", type=int, default=1,
                        help="ProgramConfig.quality_rounds: further quality NLPs while a pose's epsilon is 0")
    parser.add_argument("--quality-judge", action="store_true", help="ProgramConfig.quality_judge")
    parser.add_argument("--press", choices=("none", "constraint", "cost"), default="none",
                        help="keep the touching fingers' closing motion pointed into the surface "
                             "(graspopt.press; ProgramConfig.press)")
    parser.add_argument("--press-cosine", type=float, default=0.5, help="ProgramConfig.press_cosine")
    parser.add_argument("--press-weight", type=float, default=10.0, help="ProgramConfig.press_weight (--press cost)")
    defaults = SynthesisConfig()
    parser.add_argument("--candidates", type=int, default=defaults.screen.candidates, metavar="K",
                        help="project up to K closed starts per attempt, simulated best lift score first "
                             f"(graspopt.candidate.LiftScreenConfig; default {defaults.screen.candidates})")
    parser.add_argument("--min-score", type=int, default=0, help="LiftScreenConfig.min_score (0-4)")
    parser.add_argument("--closure-first", action="store_true",
                        help="simulate candidates in force closure before all others (LiftScreenConfig.closure_first)")
    parser.add_argument("--simulate", type=int, metavar="S",
                        help="simulate up to S accepted candidates of an attempt, best score first, until one "
                             "passes (LiftScreenConfig.simulate; default K)")
    parser.add_argument("--min-epsilon", type=non_negative_float_or_none, default=argparse.SUPPRESS, metavar="EPS",
                        help="SynthesisConfig.min_epsilon (kept grasps: epsilon above it; default 0, 'none': not "
                             "tested, the program before session 19)")
    parser.add_argument("--also-protocols", type=protocol_list, default=(), metavar="P[,P]",
                        help="SynthesisConfig.also_protocols: kept grasps must also pass these (e.g. dexgraspbench)")
    parser.add_argument("--keep-within", type=margin_or_none, default=None, metavar="METRES,DEGREES",
                        help="SynthesisConfig.keep_within: kept grasps' object stays within this motion over the "
                             "protocol's load phases (e.g. 0.01,10; default none)")
    parser.add_argument("--dexgraspbench", type=int, default=0, metavar="N",
                        help="re-verify up to N kept grasps per hand with the dexgraspbench protocol")
    parser.add_argument("--profile", action="store_true", help="profile CPU time per stage (runs with 1 worker)")
    parser.add_argument("--out", type=Path, help="output folder (default: benchmarks/out/synthesis-<starts>)")
    args = parser.parse_args()
    commit = git_commit()  # of the code that runs, read before anything else can change the tree
    hand_names = hands.list_hands() if args.hands == "all" else args.hands.split(",")
    unknown = sorted(set(hand_names) - set(hands.list_hands()))
    random_set = args.objects == "pybullet-random"
    unseen_set = args.objects == "unseen"
    categories = [] if random_set or unseen_set else (args.objects.split(",") if args.objects else objects.list_categories()[: args.categories])
    unknown_categories = sorted(set(categories) - set(objects.list_categories()))
    if unknown or unknown_categories:
        print(f"error: unknown hands {unknown} or categories {unknown_categories}", file=sys.stderr)
        return 2
    if random_set and (args.pybullet_data is None or not (args.pybullet_data / "random_urdfs").is_dir()):
        print("error: --objects pybullet-random needs --pybullet-data DIR with random_urdfs/ in it", file=sys.stderr)
        return 2
    variant = args.starts + ("-advance" if args.advance else "") + (f"-ranked{args.ranked_starts}" if args.ranked_starts > 1 else "")
    if args.quality != "none":
        variant += f"-quality-{args.quality}" + (f"{args.quality_weight:g}" if args.quality_weight != 1.0 else "")
        variant += f"-rounds{args.quality_rounds}" if args.quality_rounds != 1 else ""
        variant += "-judge" if args.quality_judge else ""
    if args.close_contact_m != ProgramConfig.close_contact_m:
        variant += f"-close{args.close_contact_m * 1000:g}mm"
    if args.press != "none":
        variant += f"-press-{args.press}{args.press_cosine:g}" + (f"w{args.press_weight:g}" if args.press == "cost" else "")
    try:
        screen = LiftScreenConfig(candidates=args.candidates, min_score=args.min_score,
                                  simulate=args.candidates if args.simulate is None else args.simulate,
                                  closure_first=args.closure_first)
    except ValueError as error:
        parser.error(f"--candidates/--min-score/--simulate: {error}")
    if screen.active:
        variant += f"-screen{screen.candidates}" + (f"-min{screen.min_score}" if screen.min_score else "")
        variant += f"-sim{screen.simulate}" if screen.simulate > 1 else ""
        variant += "-closurefirst" if screen.closure_first else ""
    min_epsilon_given = hasattr(args, "min_epsilon")
    if min_epsilon_given:
        variant += "-epsnone" if args.min_epsilon is None else f"-eps{args.min_epsilon:g}"
    also = args.also_protocols
    if also:
        variant += "-also-" + "-".join(also)
    if args.keep_within is not None:
        variant += f"-within{args.keep_within[0] * 100:g}cm{args.keep_within[1]:g}deg"
    out = args.out or Path(f"benchmarks/out/synthesis-{variant}")
    refs = [objects.make_object(category, 0).object_id for category in categories]
    refused: list[tuple[str, str]] = []
    if random_set:
        refs, refused = pybullet_random_meshes(args.pybullet_data, args.random_count, out)
        categories = [Path(ref).stem for ref in refs]
    if unseen_set:
        from unseen_set import unseen_objects

        categories, refs = map(list, zip(*unseen_objects(out)))
    # Every program option explicit (the defaults are `SynthesisConfig`'s: auto starts, the wrench
    # energy, 5 candidates), so the variant in the folder name is what ran.
    press = {"press": args.press, "press_cosine": args.press_cosine, "press_weight": args.press_weight} \
        if args.press != "none" else {}
    options = {
        "starts": args.starts,
        "antipodal": AntipodalConfig(advance=args.advance, ranked_starts=args.ranked_starts),
        "program": ProgramConfig(quality=args.quality, quality_weight=args.quality_weight,
                                 quality_judge=args.quality_judge, quality_rounds=args.quality_rounds,
                                 close_contact_m=args.close_contact_m, **press),
        "screen": screen,
    }
    if min_epsilon_given:  # a baseline also runs on a commit without `min_epsilon`
        options["min_epsilon"] = args.min_epsilon
    if also:  # likewise: only when asked for
        options["also_protocols"] = also
    if args.keep_within is not None:
        options["keep_within"] = args.keep_within
    try:
        config = SynthesisConfig(attempts_per_batch=args.attempts_per_batch, max_batches=args.max_batches, **options)
    except ValueError as error:
        parser.error(str(error))
    profiler = cProfile.Profile(time.process_time) if args.profile else None
    if profiler:
        profiler.enable()
    summary = synthesize(hand_names, refs, args.num, 0, out, config, workers=1 if profiler else args.workers,
                         progress=False)
    if profiler:
        profiler.disable()
    grasps = [json.loads(line) for line in (out / "grasps.jsonl").read_text().splitlines() if line]
    rows = []
    for hand in hand_names:
        stats = [row for row in summary["rows"] if row["hand"] == hand]
        attempts = sum(row["attempts"] for row in stats)
        verified = sum(row["verified"] for row in stats)
        cpu = sum(row["cpu_s"] for row in stats)
        simulations = sum(row["verified"] + row["failed_verification"] + row.get("resimulated", 0) for row in stats)
        per_grasp = [row["cpu_s"] / row["verified"] for row in stats if row["verified"]]
        kept = [g for g in grasps if g["hand"] == hand]
        parts_touched = {(g["object"]["id"], part) for g in kept for part in g.get("contacts", {}).values()}
        parts_total = sum(len(get_workbench(hand, ref).object.part_names) for ref in refs)
        low, high = wilson_interval(verified, attempts)
        epsilon = [g["metrics"]["epsilon"] for g in kept]
        row = [
            hand, len(refs), attempts, simulations, verified,
            f"{100 * verified / max(1, attempts):.1f}% [{100 * low:.0f}-{100 * high:.0f}]",
            cpu / verified if verified else float("nan"), median(per_grasp),
            f"{sum(e > 0 for e in epsilon)}/{len(epsilon)}", median(epsilon), quartiles(epsilon),
            max((g["metrics"]["penetration_cm"] for g in kept), default=float("nan")),
            f"{len(parts_touched)}/{parts_total}",
        ]
        if args.dexgraspbench:
            passed, tried = dexgraspbench_pass(kept, args.dexgraspbench)
            row.append(f"{passed}/{tried}")
        rows.append(row)
    print(f"# synthesis @ {commit}: starts {variant}; categories {', '.join(categories)}; seed 0; "
          f"{args.attempts_per_batch} attempts x <= {args.max_batches} batches per (hand, object), {args.num} wanted; "
          f"{1 if profiler else args.workers} workers; {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}")
    header = ["hand", "objects", "attempts", "simulations", "verified", "yield [95% CI]", "CPU s / verified (total)",
              "median CPU s / verified (objects)", "kept eps > 0", "median epsilon", "eps p25/p75/max", "max pen cm",
              "parts touched"]
    if args.dexgraspbench:
        header.append("dexgraspbench pass")
    print(table(header, rows))
    for name, reason in refused:
        print(f"left out of the set (refused by the importer): {name}: {reason}")
    zeros = [row for row in summary["rows"] if not row["kept"]]
    if zeros:
        names = dict(zip(refs, categories))
        print()
        print(f"## pairs with no verified grasp ({len(zeros)} of {len(summary['rows'])}) and the summary's reason")
        print(table(["hand", "object", "attempts", "reason"],
                    [[row["hand"], names.get(row["object"], row["object"]), row["attempts"], row.get("reason", "-")]
                     for row in zeros]))
    if profiler:
        print()
        print("## CPU time per stage (cProfile, process_time clock)")
        print(stage_table(pstats.Stats(profiler)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
