"""Pre-train the point encoder on the procedural object library: part segmentation and normals.

    python -m llm_frontend.pretrain --out models/encoders/parts-32x128.safetensors --threads 1

The library gives labels for free: every face of every instance carries a part label and an
outward normal. The pretext task is per-point: from the encoder's patch tokens (the same
`encoder.PointEncoder` the front end uses, same input normalisation as
`pointcloud.ObjectCloud.normalised`), a small head predicts each point's part (one vocabulary
over all categories' part names) and its normal. Clouds are full surface samples and single-view
partial views (`views.depth_view`), so the encoder also learns one-sided clouds.

Instances: the categories of the dataset's TRAIN split only, library seeds from `first_seed` on
(the Multi-GraspSet builds use seeds 0-104, so no dataset object, and in particular no test
object, is ever seen; ids are also checked against the dataset's objects.jsonl). Held-out
instances (seeds from `heldout_seed`) measure the pretext accuracy. The result is one
safetensors file (`encoder.save_encoder`) whose metadata holds this config and the measured
accuracy; `llm_frontend.train`'s ``encoder_init`` reads it.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from graspopt.cli import UserError, positive_int, run_main

LOG = logging.getLogger("llm_frontend.pretrain")


@dataclass(frozen=True)
class PretrainConfig:
    """A pre-training run. Counts are instances per category; ``partial_fraction`` of each
    instance's clouds are partial views (each instance gives ``views_per_instance`` clouds)."""

    out: str = "models/encoders/parts-32x128.safetensors"
    dataset: str = "data/multigraspset_mini"
    encoder: dict = field(default_factory=lambda: {"num_groups": 32, "group_size": 32, "width": 128, "depth": 2,
                                                   "heads": 4})
    num_points: int = 1024
    train_instances: int = 16
    heldout_instances: int = 2
    first_seed: int = 1000
    heldout_seed: int = 5000
    views_per_instance: int = 2
    partial_fraction: float = 0.5
    steps: int = 600
    batch_size: int = 16
    learning_rate: float = 1e-3
    normal_weight: float = 0.5
    seed: int = 0
    threads: int | None = None


@dataclass(frozen=True)
class LabelledCloud:
    """One pretext example: ``points`` (N, 3) normalised as the encoder reads them, ``labels`` (N,)
    indices into the part vocabulary, outward unit ``normals`` (N, 3), and whether it is partial."""

    points: np.ndarray
    labels: np.ndarray
    normals: np.ndarray
    partial: bool


def train_categories(dataset: str | Path) -> tuple[list[str], set[str]]:
    """(sorted categories of the dataset's train split, ids of every dataset object)."""
    path = Path(dataset) / "objects.jsonl"
    if not path.is_file():
        raise UserError(f"{path} not found: pass --dataset, a Multi-GraspSet folder")
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    return sorted({r["category"] for r in rows if r["split"] == "train"}), {r["id"] for r in rows}


def labelled_clouds(obj, vocabulary: dict[str, int], num_points: int, seed: int, count: int,
                    partial_fraction: float) -> list[LabelledCloud]:
    """``count`` labelled clouds of one instance: the first ``round(count * partial_fraction)``
    are partial views (viewpoint seeds ``seed * 100 + k``), the rest full surface samples."""
    from graspopt.objects import sample_surface
    from llm_frontend.pointcloud import resample_indices
    from llm_frontend.views import depth_view

    names = np.array([vocabulary[name] for name in obj.part_names])
    normals_of_faces = np.asarray(obj.mesh.face_normals)
    out = []
    partial_count = int(round(count * partial_fraction))
    for k in range(count):
        if k < partial_count:
            view = depth_view(obj, seed * 100 + k)
            if len(view.points_O) < 32:
                continue
            index = resample_indices(len(view.points_O), num_points, seed * 100 + k)
            points, faces = view.points_O[index], view.face_index[index]
            labels, normals = names[obj.face_labels[faces]], normals_of_faces[faces]
            centre = 0.5 * (view.points_O.min(axis=0) + view.points_O.max(axis=0))
        else:
            samples = sample_surface(obj, num_points, seed * 100 + k)
            points, labels, normals = samples.points_O, names[samples.labels], samples.normals_O
            centre = np.zeros(3)
        centred = points - centre
        points_n = centred / np.linalg.norm(centred, axis=1).max()
        out.append(LabelledCloud(points_n.astype(np.float32), labels.astype(np.int64), normals.astype(np.float32),
                                 k < partial_count))
    return out


def make_pool(config: PretrainConfig, categories: list[str], seeds: range, exclude: set[str],
              vocabulary: dict[str, int], progress: bool) -> list[LabelledCloud]:
    from tqdm import tqdm

    from graspopt.objects import make_object

    pool = []
    jobs = [(c, s) for c in categories for s in seeds]
    for category, seed in tqdm(jobs, desc="library clouds", unit="object", disable=not progress):
        obj = make_object(category, seed)
        if obj.object_id in exclude:
            raise UserError(f"pre-training instance {obj.object_id} is a dataset object; raise first_seed")
        pool += labelled_clouds(obj, vocabulary, config.num_points, seed, config.views_per_instance,
                                config.partial_fraction)
    return pool


def build_head(width: int, num_parts: int):
    """Per-point head: the feature of the point's nearest patch token plus an MLP of its offset
    from that patch centre -> part logits (num_parts) and a normal (3)."""
    import torch
    from torch import nn

    class PointHead(nn.Module):
        def __init__(self):
            super().__init__()
            self.offset = nn.Sequential(nn.Linear(3, width), nn.GELU(), nn.Linear(width, width))
            self.out = nn.Sequential(nn.GELU(), nn.Linear(width, width), nn.GELU(), nn.Linear(width, num_parts + 3))

        def forward(self, points, tokens, centres):
            """(B, N, 3), (B, G, C), (B, G, 3) -> part logits (B, N, P), unit normals (B, N, 3)."""
            nearest = ((points[:, :, None] - centres[:, None]) ** 2).sum(-1).argmin(-1)  # (B, N)
            feature = tokens.gather(1, nearest[..., None].expand(-1, -1, tokens.shape[-1]))
            centre = centres.gather(1, nearest[..., None].expand(-1, -1, 3))
            h = self.out(feature + self.offset(points - centre))
            return h[..., :num_parts], torch.nn.functional.normalize(h[..., num_parts:], dim=-1)

    return PointHead()


def _batch(pool: list[LabelledCloud], index):
    import torch

    chosen = [pool[i] for i in index]
    return (torch.from_numpy(np.stack([c.points for c in chosen])), torch.from_numpy(np.stack([c.labels for c in chosen])),
            torch.from_numpy(np.stack([c.normals for c in chosen])))


def score(encoder, head, pool: list[LabelledCloud], batch_size: int = 16) -> dict[str, float]:
    """Part accuracy (share of points) and mean normal error (degrees), for full and partial clouds."""
    import torch

    sums = {kind: [0, 0, 0.0] for kind in ("full", "partial")}  # correct points, points, angle sum
    with torch.no_grad():
        for start in range(0, len(pool), batch_size):
            index = range(start, min(len(pool), start + batch_size))
            points, labels, normals = _batch(pool, index)
            tokens, centres = encoder.encode(points)
            logits, predicted = head(points, tokens, centres)
            correct = (logits.argmax(-1) == labels).sum(-1)
            angle = torch.rad2deg(torch.arccos((predicted * normals).sum(-1).clamp(-1, 1))).sum(-1)
            for row, i in enumerate(index):
                entry = sums["partial" if pool[i].partial else "full"]
                entry[0] += int(correct[row])
                entry[1] += labels.shape[1]
                entry[2] += float(angle[row])
    out = {}
    for kind, (correct, total, angle) in sums.items():
        if total:
            out[f"{kind}_part_accuracy"] = correct / total
            out[f"{kind}_normal_error_deg"] = angle / total
    return out


def pretrain(config: PretrainConfig, progress: bool = True) -> dict:
    """Build the pools, train encoder + head, measure held-out accuracy, write ``config.out``."""
    import torch

    from graspopt.objects import make_object
    from llm_frontend.encoder import PointEncoder, PointEncoderConfig, save_encoder

    if config.threads:
        torch.set_num_threads(config.threads)
    started = time.perf_counter()
    categories, exclude = train_categories(config.dataset)
    vocabulary = {name: i for i, name in enumerate(sorted({p for c in categories
                                                           for p in make_object(c, config.first_seed).part_names}))}
    train_seeds = range(config.first_seed, config.first_seed + config.train_instances)
    heldout_seeds = range(config.heldout_seed, config.heldout_seed + config.heldout_instances)
    if set(train_seeds) & set(heldout_seeds):
        raise UserError("the training and held-out seed ranges overlap")
    pool = make_pool(config, categories, train_seeds, exclude, vocabulary, progress)
    heldout = make_pool(config, categories, heldout_seeds, exclude, vocabulary, progress)
    data_seconds = time.perf_counter() - started
    torch.manual_seed(config.seed)
    encoder_config = PointEncoderConfig(**config.encoder)
    encoder, head = PointEncoder(encoder_config), build_head(encoder_config.width, len(vocabulary))
    params = list(encoder.parameters()) + list(head.parameters())
    optimizer = torch.optim.AdamW(params, lr=config.learning_rate, weight_decay=0.01)
    curve = []
    rng = np.random.default_rng(config.seed)
    for step in range(config.steps):
        lr = config.learning_rate * min(1.0, (step + 1) / 50) * (0.1 + 0.9 * 0.5 * (1 + np.cos(np.pi * step / config.steps)))
        for group in optimizer.param_groups:
            group["lr"] = lr
        points, labels, normals = _batch(pool, rng.choice(len(pool), config.batch_size, replace=False))
        tokens, centres = encoder.encode(points)
        logits, predicted = head(points, tokens, centres)
        part_loss = torch.nn.functional.cross_entropy(logits.reshape(-1, logits.shape[-1]), labels.reshape(-1))
        normal_loss = (1.0 - (predicted * normals).sum(-1)).mean()
        loss = part_loss + config.normal_weight * normal_loss
        loss.backward()
        torch.nn.utils.clip_grad_norm_(params, 1.0)
        optimizer.step()
        optimizer.zero_grad(set_to_none=True)
        if (step + 1) % 50 == 0 or step + 1 == config.steps:
            curve.append({"step": step + 1, "part_loss": float(part_loss.detach()), "normal_loss": float(normal_loss.detach())})
            LOG.info("step %d: part loss %.3f, normal loss %.3f", step + 1, float(part_loss), float(normal_loss))
    encoder.eval()
    head.eval()
    metrics = {"heldout": score(encoder, head, heldout), "train": score(encoder, head, pool[:len(heldout)]),
               "train_clouds": len(pool), "heldout_clouds": len(heldout), "categories": categories,
               "part_vocabulary": list(vocabulary), "data_seconds": data_seconds,
               "seconds": time.perf_counter() - started, "curve": curve}
    save_encoder(encoder, config.out, {"pretrain_config": dataclasses.asdict(config), "metrics": metrics})
    return metrics


@run_main
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m llm_frontend.pretrain", description=__doc__.split("\n\n")[0])
    defaults = PretrainConfig()
    parser.add_argument("--out", default=defaults.out, help="the encoder file to write (.safetensors)")
    parser.add_argument("--dataset", default=defaults.dataset, help="Multi-GraspSet folder whose train categories are used")
    parser.add_argument("--steps", type=positive_int, default=defaults.steps)
    parser.add_argument("--train-instances", type=positive_int, default=defaults.train_instances,
                        help="library instances per category to train on")
    parser.add_argument("--threads", type=positive_int, help="torch CPU threads")
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    config = dataclasses.replace(defaults, out=args.out, dataset=args.dataset, steps=args.steps,
                                 train_instances=args.train_instances, threads=args.threads)
    metrics = pretrain(config, progress=not args.quiet)
    print(json.dumps({k: metrics[k] for k in ("heldout", "train", "train_clouds", "heldout_clouds", "seconds")}, indent=2))
    print(f"wrote {config.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
