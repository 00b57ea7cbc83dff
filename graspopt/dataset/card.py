"""The dataset card (README.md): Hugging Face YAML header, conventions, protocol, statistics."""

from __future__ import annotations

from pathlib import Path

import yaml

from graspopt.dataset.splits import SPLITS
from graspopt.fileio import atomic_write

LICENSE = "cc-by-4.0"
LICENSE_TEXT = "Creative Commons Attribution 4.0 International (CC BY 4.0)"


def card_header(dataset_dir: Path, hands: list[str], name: str) -> dict:
    """The YAML header: one config per hand (data_files per non-empty split) and a
    ``conversations`` config."""
    def files(folder: str) -> list[dict]:
        return [{"split": s, "path": f"{folder}/{s}-*.parquet"} for s in SPLITS
                if any((dataset_dir / folder).glob(f"{s}-*.parquet"))]

    configs = [{"config_name": hand, "data_files": files(f"grasps/{hand}")} for hand in hands]
    if files("conversations"):
        configs.append({"config_name": "conversations", "data_files": files("conversations")})
    return {"pretty_name": name, "license": LICENSE, "task_categories": ["robotics"],
            "tags": ["grasping", "dexterous-manipulation", "drake", "multi-hand"], "configs": configs}


def joint_units(spec) -> list[tuple[str, str]]:
    """(joint name, "rad" | "m") in spec order, from the joint types of the hand's SDF."""
    from pydrake.multibody.plant import MultibodyPlant

    from graspopt.hands import add_hand_to_plant

    plant = MultibodyPlant(1e-3)
    model = add_hand_to_plant(plant, spec)
    return [(name, "m" if plant.GetJointByName(name, model).type_name() == "prismatic" else "rad")
            for name in spec.joint_names]


def _joint_section(hands: list[str]) -> list[str]:
    from graspopt import hands as hands_module

    lines = []
    for hand in hands:
        spec = hands_module.load_hand_spec(hand)
        joints = ", ".join(f"`{n}` ({u})" for n, u in joint_units(spec))
        fingers = ", ".join(spec.fingers)
        lines.append(f"- **{hand}** ({spec.num_joints} joints; H = `{spec.hand_frame}`; fingers: {fingers}): {joints}")
    return lines


def card_text(dataset_dir: Path, name: str, build_commands: list[str]) -> str:
    from graspopt.dataset.stats import dataset_stats, format_stats
    from graspopt.dataset.tables import dataset_hands
    from graspopt.protocols import PROTOCOLS

    hands = dataset_hands(dataset_dir)
    stats = dataset_stats(dataset_dir)
    protocols = sorted({m for m in _stored_protocols(dataset_dir)}) or ["lift"]
    header = yaml.safe_dump(card_header(dataset_dir, hands, name), sort_keys=False)
    body = [
        f"# {name}",
        "",
        "Verified multi-hand grasps on procedurally generated, part-labelled objects, with finger-to-part "
        "contact annotations and LLaVA-style conversations at three instruction levels, produced by "
        "graspopt (Drake grasp synthesis + simulated verification). Splits are by "
        "object instance, stratified by category: no object appears in two splits.",
        "",
        "## Conventions",
        "",
        "- Units: metres, radians, kilograms; prismatic joints in metres.",
        "- `O`: object frame, z up in the object's resting orientation, origin at the centre of its axis-aligned "
        "bounding box. `H`: the hand's root body frame (named per hand below). A grasp's wrist pose is `X_OH`, "
        "the pose of H in O: `position_m` (x, y, z) and `quaternion_wxyz`.",
        "- Quaternions are **w, x, y, z** (w first, Drake's order), unit, with w >= 0.",
        "- `joints` follow `joint_names` (the hand spec's order, listed here):",
        "",
        *_joint_section(hands),
        "",
        "## Verification",
        "",
        "Every grasp passed a simulated verification in Drake (hand welded at X_OH, object free):",
        "",
        *(f"- `{p}`: {PROTOCOLS[p].description}." for p in protocols if p in PROTOCOLS),
        "",
        "`metrics_json.verification` holds the stored result (per-phase motion, contacts after squeeze).",
        "",
        "## Statistics",
        "",
        format_stats(stats),
        "",
        "## Files",
        "",
        "- `grasps/<hand>/<split>-*.parquet`: one config per hand. Columns: record_id, hand, object_id, category, "
        "split, position_m, quaternion_wxyz, joints, joint_names, contacts_json (finger -> part), "
        "contact_details_json, detailed_annotation, general_annotation (null unless all touching fingers share a "
        "part), source, metrics_json, provenance_json.",
        "- `conversations/<split>-*.parquet`: id, type, level, object_id, hand (comma-joined for multi-hand), "
        "grasp_ids, heldout_phrasing, conversations_json (LLaVA `[{from, value}, ...]`).",
        "- `splits/{train,val,test}.txt`: object ids; `objects.jsonl`: id, category, seed, part_names, extent_m, "
        "mass_kg, split (objects regenerate exactly with `graspopt.objects.load_object(id)`).",
        "",
        "```python",
        "from datasets import load_dataset",
        f"grasps = load_dataset(\"parquet\", data_files={{\"train\": \"grasps/{hands[0]}/train-*.parquet\"}})",
        "from graspopt.dataset import load_records",
        f"records = load_records(\"{dataset_dir.name}\", hand=\"{hands[0]}\", split=\"train\")  # GraspRecord list",
        "```",
        "",
        "## Converters",
        "",
        "```",
        f"python -m graspopt.dataset export --format matrix --dataset {dataset_dir.name} --hand {hands[0]} --out X_OH.npy",
        f"python -m graspopt.dataset export --format dexgraspnet --dataset {dataset_dir.name} --hand {hands[0]} --out {hands[0]}.npy",
        "```",
        "",
        "`matrix`: (N, 4, 4) float64 X_OH. `dexgraspnet`: an object array of dicts `{qpos, scale, object_code, "
        "record_id}`, `qpos` holding the joints and `WRJTx/y/z` (m) and `WRJRx/y/z` (rad, extrinsic x-y-z Euler "
        "angles: R = Rz Ry Rx, transforms3d `sxyz`) of X_OH; load with `np.load(path, allow_pickle=True)`.",
        "",
        "## How it was built",
        "",
        "```",
        *build_commands,
        f"python -m graspopt.dataset stats --dataset {dataset_dir.name} --reverify 20 --seed 0",
        "```",
        "",
        "The synthesis program (`starts`, `program`, `screen`, `min_epsilon`) is the one the config file sets, and "
        "`graspopt.synthesize.SynthesisConfig`'s defaults where it sets none; "
        "`configs/multigraspset_mini.yaml` pins `graspopt.synthesize.LEGACY_PROGRAM` (surface starts, no "
        "quality energy, one candidate per attempt, no epsilon test), the program that built Multi-GraspSet-mini.",
        "",
        "## Licence",
        "",
        f"{LICENSE_TEXT}. The objects are procedural (graspopt's library) and the hand models keep their own "
        "upstream licences.",
        "",
    ]
    return f"---\n{header}---\n\n" + "\n".join(body)


def _stored_protocols(dataset_dir: Path) -> list[str]:
    import json

    from graspopt.dataset.tables import load_grasp_rows

    return [json.loads(r["metrics_json"]).get("verification", {}).get("protocol", "lift")
            for r in load_grasp_rows(dataset_dir)]


def write_card(dataset_dir: Path, name: str, build_commands: list[str]) -> Path:
    return atomic_write(dataset_dir / "README.md", card_text(Path(dataset_dir), name, build_commands))


def read_card_header(path: Path) -> dict:
    """The YAML header of a card (between the first two ``---`` lines)."""
    text = Path(path).read_text()
    if not text.startswith("---\n"):
        raise ValueError(f"{path}: no YAML header")
    return yaml.safe_load(text[4:text.index("\n---\n", 4)])
