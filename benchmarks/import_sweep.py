"""How many unseen meshes the importer takes: a seeded sample of pybullet's random_urdfs, imported as a user would.

    python benchmarks/import_sweep.py --pybullet-data DIR [--count 100] [--seed 0] [--out RESULTS.jsonl]

Each mesh is scaled by 0.015 (the URDFs' mesh scale, metres), written as an OBJ and imported with
`graspopt.objects.import_mesh` and its defaults (closing and union of shells, the gap check,
COACD with its crash retry), in a fresh COACD cache so every import decomposes. Printed: how
many imported, the refusals grouped by their reason (the importer's message, its first clause),
the import's wall seconds (median, p90, max) on this machine, and how far the convex pieces
stand out of the mesh (`proud_mm`). pybullet itself is not needed:
only its data files (`pip download pybullet==3.2.7 --no-deps`, then unzip
``pybullet_data/random_urdfs/*``). With ``--out`` each mesh's result is appended as it finishes
and a rerun skips those already there.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import git_commit, median, rate_with_interval  # noqa: E402

from graspopt.cli import UserError, positive_int, run_main  # noqa: E402


def sample(data_dir: Path, count: int, seed: int) -> list[str]:
    """``count`` random_urdfs ids drawn without replacement with ``numpy`` seed ``seed``, sorted."""
    import numpy as np

    folder = data_dir / "random_urdfs"
    ids = sorted(p.name for p in folder.iterdir() if (p / f"{p.name}.obj").is_file())
    if not ids:
        raise UserError(f"no random_urdfs meshes under {data_dir}")
    picks = np.random.default_rng(seed).choice(len(ids), size=min(count, len(ids)), replace=False)
    return [ids[i] for i in sorted(picks.tolist())]


def import_one(data_dir: Path, name: str, work: Path, preprocess: str | None = None) -> dict:
    """Import one mesh; its result: ``imported`` with pieces, parts, mass, or ``refused`` with the message."""
    import trimesh

    from graspopt.objects import ObjectError, import_mesh

    mesh = trimesh.load(data_dir / "random_urdfs" / name / f"{name}.obj", force="mesh")
    mesh.apply_scale(0.015)
    path = work / f"random_{name}.obj"
    path.write_text(trimesh.exchange.obj.export_obj(mesh, include_normals=False, include_texture=False))
    started = time.perf_counter()
    try:
        obj = import_mesh(path, cache_dir=work / "coacd",
                          coacd_options={"preprocess_mode": preprocess} if preprocess else None)
    except ObjectError as error:
        return {"id": name, "imported": False, "s": time.perf_counter() - started,
                "reason": str(error).replace(f"{path}: ", "").replace(str(path), "MESH")}
    seconds = time.perf_counter() - started
    return {"id": name, "imported": True, "s": seconds, "pieces": len(obj.convex_pieces),
            "faces": int(len(obj.mesh.faces)), "mass_kg": float(obj.mass_kg), "proud_mm": proud_mm(obj)}


def proud_mm(obj) -> float:
    """How far the convex pieces stand out of the mesh: the median over piece vertices of their
    signed distance to the surface, counted 0 inside (mm; libigl's winding-number sign)."""
    import igl
    import numpy as np

    points = np.vstack([piece.vertices_O for piece in obj.convex_pieces])
    distance = igl.signed_distance(points, np.asarray(obj.mesh.vertices, float),
                                   np.asarray(obj.mesh.faces, np.int64))[0]
    return float(np.median(np.maximum(distance, 0.0)) * 1000.0)


def reason_class(message: str) -> str:
    """The refusal's kind: its text up to the first number-bearing detail, numbers masked."""
    head = re.split(r"[:;(]", message.replace("mesh 'MESH'", "mesh").replace("mesh file 'MESH'", "mesh file"))[0]
    return re.sub(r"\d+(\.\d+)?", "N", head).strip()


@run_main
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--pybullet-data", type=Path, required=True, help="folder with random_urdfs/ in it")
    parser.add_argument("--count", type=positive_int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--coacd-preprocess", choices=("off", "auto", "on"),
                        help="COACD's preprocess_mode instead of the importer's default (off since b64fb9d)")
    parser.add_argument("--out", help="per-mesh results (JSONL), appended as they finish; a rerun resumes")
    args = parser.parse_args(argv)
    if not (args.pybullet_data / "random_urdfs").is_dir():
        raise UserError(f"--pybullet-data {args.pybullet_data}: no random_urdfs/ folder in it")
    names = sample(args.pybullet_data, args.count, args.seed)
    done: dict[str, dict] = {}
    if args.out and Path(args.out).is_file():
        for line in Path(args.out).read_text().splitlines():
            if line.strip():
                row = json.loads(line)
                done[row["id"]] = row
    from tqdm import tqdm

    started = time.perf_counter()
    pending = [n for n in names if n not in done]
    with tempfile.TemporaryDirectory() as work:
        for name in tqdm(pending, desc="meshes"):
            row = import_one(args.pybullet_data, name, Path(work), args.coacd_preprocess)
            done[name] = row
            if args.out:
                with open(args.out, "a") as handle:
                    handle.write(json.dumps(row) + "\n")
    rows = [done[n] for n in names]
    imported = [r for r in rows if r["imported"]]
    seconds = sorted(r["s"] for r in imported)
    print(f"# import_sweep: commit {git_commit()}, {len(rows)} random_urdfs meshes (numpy seed {args.seed}), "
          f"scale 0.015, COACD preprocess_mode {args.coacd_preprocess or 'default'}, fresh COACD cache; {time.perf_counter() - started:.0f} s for "
          f"{len(pending)} new, one process")
    print(f"imported: {rate_with_interval(len(imported), len(rows))}")
    if seconds:
        import numpy as np

        print(f"import wall s: median {median(seconds):.1f}, p90 {np.percentile(seconds, 90):.1f}, "
              f"max {seconds[-1]:.1f}; convex pieces median {median([r['pieces'] for r in imported]):.0f}; "
              f"pieces proud of the surface (median over a mesh's piece vertices, mm): median "
              f"{median([r['proud_mm'] for r in imported]):.2f}, max {max(r['proud_mm'] for r in imported):.2f}")
    print("\n| refusal | meshes | ids |\n|---|---|---|")
    refused = Counter(reason_class(r["reason"]) for r in rows if not r["imported"])
    for kind, count in refused.most_common():
        ids = ", ".join(r["id"] for r in rows if not r["imported"] and reason_class(r["reason"]) == kind)
        print(f"| {kind} | {count} | {ids} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
