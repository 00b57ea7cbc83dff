"""Train the language front end on a Multi-GraspSet folder; resumable, seeded, CPU-friendly.

    python -m llm_frontend.train --config configs/graspllm_tiny.yaml
    python -m llm_frontend.train --dataset data/multigraspset_mini --out runs/tiny --lm tiny

Two stages after the seed paper: ``align`` (point encoder and adaptor learn while the LM is frozen,
on single-round grasp conversations) and ``instruct`` (everything learns, on all conversation
types). With ``--lm tiny`` the LM is a small Llama created here from a tokenizer trained on the
dataset's own conversations; with ``--lm PATH`` any local Hugging Face causal LM folder (e.g. a
Vicuna or Qwen download) is loaded offline and given the special tokens.

Outputs in ``--out``: ``model/`` (a bundle, see `llm_frontend.bundle`), ``train_log.jsonl`` (one
JSON object per logged step and per validation), ``checkpoint/`` while training (a run stopped at
any point resumes from it with the same command; the same seed gives the same model).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from graspopt.cli import check_output_path, check_typed_values, positive_int, read_config, run_main
from graspopt.configfile import load_config
from graspopt.tokens import NUM_BINS

LOG = logging.getLogger("llm_frontend.train")
STAGE_NAMES = ("align", "instruct")


@dataclass(frozen=True)
class TinyLMConfig:
    """The small Llama created for ``lm: tiny`` (sizes of its layers; vocabulary of its tokenizer)."""

    hidden_size: int = 256
    num_layers: int = 4
    num_heads: int = 4
    intermediate_size: int = 768
    vocab_size: int = 4096


@dataclass(frozen=True)
class StageConfig:
    """One training stage: ``name`` in STAGE_NAMES, ``epochs`` over its examples (fractions allowed),
    peak ``learning_rate``, the conversation ``types`` it trains on (None: all), and ``steps``: when
    given, exactly this many optimisation steps instead of ``epochs`` (cycling through the examples;
    for ablations at one step budget whatever the number of examples)."""

    name: str
    epochs: float
    learning_rate: float
    types: tuple[str, ...] | None = None
    steps: int | None = None


@dataclass(frozen=True)
class TrainConfig:
    """Everything a training run depends on (saved with the model).

    Attributes:
        dataset: a Multi-GraspSet folder (`graspopt.dataset build`).
        out: run folder (model/, checkpoint/, train_log.jsonl).
        lm: "tiny" or a local Hugging Face causal-LM folder.
        num_points: points per object cloud fed to the encoder.
        max_length: conversations longer than this many tokens (before the point features) are skipped.
        include_heldout_phrasing: also train on conversations from held-out templates (normally
            kept out so evaluation can measure unseen phrasings).
        checkpoint_every: optimisation steps between checkpoints.
        max_steps: cap on steps per stage (smoke tests); None trains the full epochs.
        val_examples: validation conversations scored after each stage.
        object_ids: only conversations about these objects (quick experiments, tests); None: all.
        hands: only these hands' grasps and conversations (a one-hand model for the seed paper's
            "split" setting: conversations about other hands, or several, are left out; object
            captions are kept); None: every hand of the dataset (the "mix" model).
        augment_yaw: turn each training example's object and grasps by a random angle about z
            (seeded per step), so the model does not learn one resting yaw per category; the
            codec's x/y bounds are then symmetric (`codec.yaw_symmetric`).
        position_frame: where the codec bins the wrist position: "cloud" (in radii of the cloud
            the encoder reads, `codec.CloudFrame`) or "object" (metres in O; tiny-mini's codec).
        position_anchor: which point of the hand the position bins place: "wrist" (the hand
            frame's origin; tiny-mini) or "grasp_centre" (each hand's mean contact centroid in its
            frame, fitted on the training grasps; `codec.grasp_centre_offsets`).
        partial_view_probability: chance (seeded per step and example) that a training example
            is shown on a single-view partial cloud of its object (`pointcloud.partial_view_cloud`)
            instead of its full cloud; 0 turns the augmentation off.
        partial_views: seeded partial views made per train and val object (viewpoints to draw from).
        encoder_init: a pre-trained point encoder (`python -m llm_frontend.pretrain`) to start from;
            its config is used when ``encoder`` is empty, else must equal it.
        encoder_lr_scale: the encoder's learning rate as a fraction of each stage's (0 freezes it).
        num_bins: bins per grasp value (the codec's resolution and the number of ``<bin_i>`` tokens;
            the seed paper uses 384 and ablates 256 and 512).
        scale_token: put the ``<scale_k>`` token of the object's radius after the point token (off:
            the LM sees only the unit-sphere cloud, an ablation of the seed paper's scale token).
        hand_token: answers name the hand by its ``<hand_x>`` token before the bins (off: the bins
            follow the text directly, decoding is told the requested hand; an ablation).
    """

    dataset: str = "data/multigraspset_mini"
    out: str = "runs/graspllm-tiny"
    lm: str = "tiny"
    tiny: TinyLMConfig = field(default_factory=TinyLMConfig)
    encoder: dict = field(default_factory=dict)
    num_points: int = 1024
    batch_size: int = 16
    max_length: int = 320
    stages: tuple[StageConfig, ...] = (
        StageConfig("align", 1.0, 1e-3, ("single_round",)),
        StageConfig("instruct", 4.0, 5e-4),
    )
    include_heldout_phrasing: bool = False
    weight_decay: float = 0.01
    warmup_steps: int = 100
    grad_clip: float = 1.0
    seed: int = 0
    checkpoint_every: int = 250
    max_steps: int | None = None
    val_examples: int = 512
    threads: int | None = None
    object_ids: tuple[str, ...] | None = None
    hands: tuple[str, ...] | None = None
    augment_yaw: bool = True
    position_frame: str = "cloud"
    position_anchor: str = "wrist"
    partial_view_probability: float = 0.0
    partial_views: int = 4
    encoder_init: str | None = None
    encoder_lr_scale: float = 1.0
    num_bins: int = NUM_BINS
    scale_token: bool = True
    hand_token: bool = True

    def __post_init__(self):
        for stage in self.stages:
            if stage.name not in STAGE_NAMES:
                raise ValueError(f"unknown stage {stage.name!r}; stages are {STAGE_NAMES}")
            if not (stage.epochs > 0 and stage.learning_rate > 0):
                raise ValueError(f"stage {stage.name}: epochs and learning_rate must be positive")
            if stage.steps is not None and stage.steps < 1:
                raise ValueError(f"stage {stage.name}: steps must be >= 1 when given, got {stage.steps}")
        if self.batch_size < 1 or self.num_points < 32:
            raise ValueError("batch_size must be >= 1 and num_points >= 32")
        from llm_frontend.codec import ANCHORS, POSITION_FRAMES

        if self.position_frame not in POSITION_FRAMES:
            raise ValueError(f"position_frame must be one of {POSITION_FRAMES}, got {self.position_frame!r}")
        if self.position_anchor not in ANCHORS:
            raise ValueError(f"position_anchor must be one of {ANCHORS}, got {self.position_anchor!r}")
        if not 0.0 <= self.partial_view_probability <= 1.0 or self.partial_views < 1:
            raise ValueError("partial_view_probability must be in [0, 1] and partial_views >= 1")
        if not 2 <= self.num_bins <= 4096:
            raise ValueError(f"num_bins must be in [2, 4096], got {self.num_bins}")
        if not self.encoder_lr_scale >= 0.0:
            raise ValueError(f"encoder_lr_scale must be >= 0, got {self.encoder_lr_scale}")


def config_from_dict(values: dict[str, Any], where: str = "training config") -> TrainConfig:
    """A TrainConfig from plain data (YAML), typed by `graspopt.configfile.load_config`: unknown
    keys and ill-typed values are `UserError`s (a ValueError) naming ``where`` and the key."""
    stages = values.get("stages")
    if isinstance(stages, list):  # an empty ``types`` list means all types, as an omitted one
        values = {**values, "stages": [{**s, "types": None} if isinstance(s, dict) and s.get("types") == [] else s
                                       for s in stages]}
    return load_config(values, TrainConfig, where)


# ----------------------------------------------------------------------------- set-up


@dataclass
class Corpus:
    """The dataset side of a run: specs, codec, tokenizer, clouds and examples per split."""

    specs: dict
    codec: Any
    tokenizer: Any
    ids: Any
    clouds: dict
    rows: dict[str, list[dict]]
    records: dict
    views: dict = field(default_factory=dict)  # object id -> partial-view ObjectClouds


def prepare_corpus(config: TrainConfig, progress: bool = True) -> Corpus:
    """Read the dataset, make the clouds (and partial views), fit the codec on the training grasps
    (of ``object_ids`` when given) in every frame they are shown in, build or load the tokenizer."""
    from graspopt import hands
    from graspopt.dataset import load_conversations, load_records
    from llm_frontend import tokenizer as tok
    from llm_frontend.codec import fit_codec
    from llm_frontend.data import object_clouds, object_views

    dataset = Path(config.dataset)
    records = {r.record_id: r for r in load_records(dataset)}
    wanted_hands = set(config.hands) if config.hands is not None else None
    train_records = [r for r in load_records(dataset, split="train")
                     if (config.object_ids is None or r.object.id in config.object_ids)
                     and (wanted_hands is None or r.hand in wanted_hands)]
    dataset_hands = {r.hand for r in records.values()}
    hand_names = sorted(dataset_hands if wanted_hands is None else dataset_hands & wanted_hands)
    if not hand_names:
        raise ValueError(f"the dataset {dataset} has no grasps of the hands {sorted(wanted_hands)}")
    specs = {h: hands.load_hand_spec(h) for h in hand_names}

    def about_wanted_hands(row) -> bool:
        return wanted_hands is None or not row.get("hand") or set(row["hand"].split(",")) <= wanted_hands

    rows = {split: [row for row in load_conversations(dataset, split=split)
                    if (config.object_ids is None or row["object_id"] in config.object_ids) and about_wanted_hands(row)]
            for split in ("train", "val")}
    objects = {row["object_id"] for split_rows in rows.values() for row in split_rows}
    clouds = object_clouds(objects | {r.object.id for r in train_records}, config.num_points, config.seed, progress)
    views = (object_views(objects, config.num_points, config.seed, config.partial_views, progress)
             if config.partial_view_probability > 0 else {})
    frames = {object_id: [cloud.frame] + [view.frame for view in views.get(object_id, [])]
              for object_id, cloud in clouds.items()}
    codec = fit_codec(train_records, specs, num_bins=config.num_bins, yaw_invariant=config.augment_yaw,
                      position_frame=config.position_frame, frames=frames, anchor=config.position_anchor)
    if config.lm == "tiny":
        corpus = tok.conversation_corpus(row["conversations"] for row in rows["train"])
        tokenizer = tok.train_text_tokenizer(corpus, hand_names, vocab_size=config.tiny.vocab_size,
                                             num_bins=config.num_bins)
    else:
        from transformers import AutoTokenizer

        tokenizer = AutoTokenizer.from_pretrained(config.lm, local_files_only=True)
        tok.add_special_tokens(tokenizer, hand_names, config.num_bins)
    ids = tok.special_ids(tokenizer, hand_names, config.num_bins, config.scale_token, config.hand_token)
    return Corpus(specs, codec, tokenizer, ids, clouds, rows, records, views)


def build_model(config: TrainConfig, corpus: Corpus):
    """A fresh GraspLLM (seeded): the tiny Llama or the pretrained LM, resized for the tokenizer;
    the encoder from ``config.encoder_init`` when given."""
    from llm_frontend.encoder import load_encoder, read_encoder_file
    from llm_frontend.model import GraspLLM, PointEncoderConfig, create_tiny_lm, load_pretrained_lm, resize_for_tokenizer

    if config.lm == "tiny":
        t = config.tiny
        lm = create_tiny_lm(len(corpus.tokenizer), t.hidden_size, t.num_layers, t.num_heads, t.intermediate_size,
                            max_position_embeddings=1024, seed=config.seed, pad_token_id=corpus.ids.pad,
                            bos_token_id=corpus.ids.bos, eos_token_id=corpus.ids.eos)
    else:
        lm = load_pretrained_lm(config.lm)
        resize_for_tokenizer(lm, len(corpus.tokenizer), seed=config.seed)
    if config.encoder_init is None:
        return GraspLLM.create(lm, corpus.ids.point_cloud, PointEncoderConfig(**config.encoder), seed=config.seed)
    encoder_config = PointEncoderConfig(**config.encoder) if config.encoder else read_encoder_file(config.encoder_init)[0]
    model = GraspLLM.create(lm, corpus.ids.point_cloud, encoder_config, seed=config.seed)
    model.encoder.load_state_dict(load_encoder(config.encoder_init, encoder_config).state_dict())
    return model


def optimizer_groups(model, encoder_lr_scale: float) -> list[dict]:
    """AdamW parameter groups of the trainable parameters: the encoder's at ``encoder_lr_scale`` x
    the stage's learning rate (frozen at 0), the rest at 1 x (key ``lr_scale``)."""
    if encoder_lr_scale == 0.0:
        model.encoder.requires_grad_(False)
    encoder = {id(p) for p in model.encoder.parameters()}
    trainable = [p for p in model.parameters() if p.requires_grad]
    groups = [{"params": [p for p in trainable if id(p) in encoder], "lr_scale": encoder_lr_scale},
              {"params": [p for p in trainable if id(p) not in encoder], "lr_scale": 1.0}]
    return [g for g in groups if g["params"]]


def view_choice(config: TrainConfig, corpus: Corpus, chosen, stage_index: int, step: int) -> list | None:
    """Per example of a step's batch: a partial view of its object (probability
    ``partial_view_probability``, seeded by (seed, stage, step)) or None (its full cloud)."""
    if config.partial_view_probability <= 0:
        return None
    rng = np.random.default_rng([config.seed, stage_index, step, 1])
    use = rng.random(len(chosen)) < config.partial_view_probability
    pick = rng.integers(0, config.partial_views, len(chosen))
    return [corpus.views[e.object_id][k] if u else None for e, u, k in zip(chosen, use, pick)]


def stage_examples(config: TrainConfig, corpus: Corpus, split: str, types: tuple[str, ...] | None):
    from llm_frontend.data import ExampleFilter, make_examples

    keep = ExampleFilter(types=types, include_heldout_phrasing=config.include_heldout_phrasing or split != "train")
    return make_examples(corpus.rows[split], corpus.records, corpus.specs, corpus.codec, corpus.tokenizer,
                         corpus.ids, corpus.clouds, keep, config.max_length)


# ----------------------------------------------------------------------------- optimisation


def learning_rate(step: int, total: int, peak: float, warmup: int) -> float:
    """Linear warm-up over ``warmup`` steps, then cosine decay to 10 % of ``peak`` at ``total``."""
    if step < warmup:
        return peak * (step + 1) / warmup
    progress = (step - warmup) / max(1, total - warmup)
    return peak * (0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * min(1.0, progress))))


def evaluate_loss(model, examples, corpus: Corpus, batch_size: int, partial: bool = False) -> dict[str, float]:
    """Teacher-forced validation: mean loss, and accuracy of the grasp-bin tokens (exact and +-2
    bins); ``partial``: every example shown on the first partial view of its object."""
    import torch

    from llm_frontend.data import collate

    bin_ids = torch.tensor(corpus.ids.bins)
    lookup = torch.full((len(corpus.tokenizer),), -10_000, dtype=torch.long)  # token id -> bin index
    lookup[bin_ids] = torch.arange(len(bin_ids))
    losses, exact, near, total = [], 0, 0, 0
    model.eval()
    with torch.no_grad():
        for start in range(0, len(examples), batch_size):
            chosen = examples[start:start + batch_size]
            views = [corpus.views[e.object_id][0] for e in chosen] if partial else None
            batch = collate(chosen, corpus.clouds, corpus.ids.pad, None, corpus.codec, corpus.ids, views)
            output = model(**batch)
            losses.append(float(output.loss))
            spliced = model.prepare_inputs(batch["input_ids"], batch["attention_mask"], batch["points"], batch["labels"])
            labels = spliced.labels[:, 1:]
            predicted = output.logits[:, :-1].argmax(-1)
            is_bin = torch.isin(labels, bin_ids)
            target_bins, predicted_bins = lookup[labels[is_bin]], lookup[predicted[is_bin]]
            exact += int((target_bins == predicted_bins).sum())
            near += int(((target_bins - predicted_bins).abs() <= 2).sum())
            total += int(is_bin.sum())
    model.train()
    return {"val_loss": float(np.mean(losses)) if losses else float("nan"),
            "bin_accuracy": exact / max(1, total), "bin_within_2": near / max(1, total), "val_bins": total}


def _save_checkpoint(out: Path, model, optimizer, corpus: Corpus, config: TrainConfig, stage_index: int, step: int):
    import torch

    from graspopt.fileio import atomic_write
    from llm_frontend.bundle import save_bundle

    checkpoint = out / "checkpoint"
    save_bundle(checkpoint / "bundle", model, corpus.tokenizer, corpus.codec, config.num_points,
                {"train_config": dataclasses.asdict(config)})
    state = {"optimizer": optimizer.state_dict(), "stage": stage_index, "step": step,
             "torch_rng": torch.get_rng_state()}
    path = checkpoint / "state.pt"
    tmp = path.with_suffix(".tmp")
    torch.save(state, tmp)
    tmp.replace(path)
    atomic_write(checkpoint / "progress.json", json.dumps({"stage": stage_index, "step": step}))


def _load_checkpoint(out: Path):
    import torch

    from llm_frontend.bundle import load_bundle

    checkpoint = out / "checkpoint"
    if not (checkpoint / "state.pt").is_file() or not (checkpoint / "bundle").is_dir():
        return None
    bundle = load_bundle(checkpoint / "bundle")
    state = torch.load(checkpoint / "state.pt", weights_only=False)
    return bundle, state


def _log(out: Path, entry: dict) -> None:
    with open(out / "train_log.jsonl", "a") as handle:
        handle.write(json.dumps(entry) + "\n")


def train(config: TrainConfig, progress: bool = True) -> dict[str, Any]:
    """Run (or resume) the training stages; returns the final metrics and writes ``out/model``."""
    import torch
    from tqdm import tqdm

    from llm_frontend.bundle import save_bundle
    from llm_frontend.data import collate, epoch_order
    from llm_frontend.model import set_trainable

    if config.threads:
        torch.set_num_threads(config.threads)
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    saved_config = out / "train_config.json"
    config_json = json.dumps(dataclasses.asdict(config), indent=2, sort_keys=True)
    if saved_config.is_file() and saved_config.read_text() != config_json and (out / "checkpoint").exists():
        raise ValueError(f"{out} holds a run with another configuration; use a new --out or delete {out}")
    saved_config.write_text(config_json)
    torch.manual_seed(config.seed)
    corpus = prepare_corpus(config, progress)
    resumed = _load_checkpoint(out)
    start_stage, start_step, optimizer_state = 0, 0, None
    if resumed is not None:
        bundle, state = resumed
        model = bundle.model
        start_stage, start_step, optimizer_state = state["stage"], state["step"], state["optimizer"]
        torch.set_rng_state(state["torch_rng"])
        LOG.info("resuming stage %d at step %d", start_stage, start_step)
    else:
        model = build_model(config, corpus)
    model.train()
    val = stage_examples(config, corpus, "val", None)
    val = [val[i] for i in sorted(np.random.default_rng(config.seed).permutation(len(val))[:config.val_examples])]
    metrics: dict[str, Any] = {}
    for stage_index, stage in enumerate(config.stages):
        if stage_index < start_stage:
            continue
        examples = stage_examples(config, corpus, "train", stage.types)
        if not examples:
            raise ValueError(f"stage {stage.name}: no training conversations of types {stage.types}")
        set_trainable(model, stage.name)
        groups = optimizer_groups(model, config.encoder_lr_scale)
        params = [p for group in groups for p in group["params"]]
        optimizer = torch.optim.AdamW(groups, lr=stage.learning_rate, weight_decay=config.weight_decay)
        steps_per_epoch = math.ceil(len(examples) / config.batch_size)
        total = stage.steps or max(1, int(round(stage.epochs * steps_per_epoch)))
        if config.max_steps is not None:
            total = min(total, config.max_steps)
        first = start_step if stage_index == start_stage else 0
        if first and optimizer_state is not None:
            optimizer.load_state_dict(optimizer_state)
        bar = tqdm(total=total, initial=first, desc=f"train {stage.name}", unit="step", disable=not progress)
        started, window = time.perf_counter(), []
        for step in range(first, total):
            epoch, offset = divmod(step, steps_per_epoch)
            order = epoch_order(len(examples), config.seed, stage_index, epoch)
            chosen = [examples[i] for i in order[offset * config.batch_size:(offset + 1) * config.batch_size]]
            angles = (np.random.default_rng([config.seed, stage_index, step]).uniform(0, 2 * np.pi, len(chosen))
                      if config.augment_yaw else None)
            batch = collate(chosen, corpus.clouds, corpus.ids.pad, angles, corpus.codec, corpus.ids,
                            view_choice(config, corpus, chosen, stage_index, step))
            for group in optimizer.param_groups:
                group["lr"] = learning_rate(step, total, stage.learning_rate, config.warmup_steps) * group["lr_scale"]
            loss = model(**batch).loss
            loss.backward()
            torch.nn.utils.clip_grad_norm_(params, config.grad_clip)
            optimizer.step()
            optimizer.zero_grad(set_to_none=True)
            window.append(float(loss.detach()))
            bar.update(1)
            bar.set_postfix(loss=f"{np.mean(window[-20:]):.3f}")
            if (step + 1) % 50 == 0 or step + 1 == total:
                _log(out, {"stage": stage.name, "step": step + 1, "of": total, "epoch": epoch,
                           "loss": float(np.mean(window)),
                           "lr": learning_rate(step, total, stage.learning_rate, config.warmup_steps),
                           "seconds": time.perf_counter() - started})
                window = []
            if (step + 1) % config.checkpoint_every == 0 and step + 1 < total:
                _save_checkpoint(out, model, optimizer, corpus, config, stage_index, step + 1)
        bar.close()
        scores = evaluate_loss(model, val, corpus, config.batch_size)
        if corpus.views:
            scores.update({f"partial_{k}": v for k, v in
                           evaluate_loss(model, val, corpus, config.batch_size, partial=True).items()})
        metrics[stage.name] = {"steps": total, "train_examples": len(examples), **scores}
        _log(out, {"stage": stage.name, "validation": scores})
        LOG.info("stage %s: %s", stage.name, scores)
        _save_checkpoint(out, model, optimizer, corpus, config, stage_index + 1, 0)
        optimizer_state = None
    save_bundle(out / "model", model, corpus.tokenizer, corpus.codec, config.num_points,
                {"train_config": dataclasses.asdict(config), "metrics": metrics})
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    return metrics


@run_main
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m llm_frontend.train", description=__doc__.split("\n\n")[0],
        epilog="Resumable: the same command continues from out/checkpoint. Stages and sizes: a --config YAML "
               "with TrainConfig keys (see configs/graspllm_tiny.yaml).",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", type=Path, help="YAML file of TrainConfig keys (flags below override it)")
    parser.add_argument("--dataset", help="Multi-GraspSet folder (default data/multigraspset_mini)")
    parser.add_argument("--out", help="run folder")
    parser.add_argument("--lm", help="'tiny' or a local Hugging Face causal-LM folder")
    parser.add_argument("--seed", type=int)
    parser.add_argument("--max-steps", type=positive_int, help="cap steps per stage (smoke runs)")
    parser.add_argument("--threads", type=positive_int, help="torch CPU threads")
    parser.add_argument("--hands", type=lambda text: tuple(part.strip() for part in text.split(",") if part.strip()),
                        help="comma-separated: a model of only these hands (e.g. --hands allegro for the "
                             "one-model-per-hand 'split' rows of benchmarks/frontend.py)")
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    values: dict[str, Any] = {}
    try:
        if args.config is not None:
            values = read_config(args.config)
            check_typed_values(parser, values, str(args.config))
        for key in ("dataset", "out", "lm", "seed", "max_steps", "threads", "hands"):
            if getattr(args, key) is not None:
                values[key] = getattr(args, key)
        config = config_from_dict(values, str(args.config) if args.config is not None else "training config")
        check_output_path(config.out, "dir")
        if config.lm != "tiny" and not Path(config.lm, "config.json").is_file():
            raise ValueError(f"--lm {config.lm}: not 'tiny' and not a Hugging Face model folder (no config.json)")
        if not Path(config.dataset, "grasps").is_dir():
            raise ValueError(f"--dataset {config.dataset}: not a Multi-GraspSet folder (build one with "
                             "`python -m graspopt.dataset build`)")
        metrics = train(config, progress=not args.quiet)
    except (ValueError, TypeError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(json.dumps(metrics, indent=2))
    print(f"wrote {Path(config.out) / 'model'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
