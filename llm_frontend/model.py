"""Multi-GraspLLM: point-cloud encoder -> modality adaptor -> Hugging Face causal LM.

The encoder turns an object's points into G feature tokens, the adaptor maps them to the LM's
hidden size, and they replace the single ``<point_cloud>`` token of the prompt; the LM then reads
the mixed sequence and emits hand-aware grasp bin tokens (training: next-token loss; inference:
KV-cached, optionally constrained decoding). Checkpoints hold everything needed to reload offline.
"""

from __future__ import annotations

import dataclasses
import json
import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file
from torch import nn
from transformers import AutoModelForCausalLM, LlamaConfig, LlamaForCausalLM, PreTrainedModel

from llm_frontend.constants import IGNORE_INDEX
from llm_frontend.encoder import PointEncoder, PointEncoderConfig

logger = logging.getLogger(__name__)

FORMAT_VERSION = 1
CONFIG_FILE = "graspllm.json"
POINT_MODULES_FILE = "point_modules.safetensors"
LM_FOLDER = "lm"
STAGES = ("align", "instruct")

# The caller's constrained-decoding rule: ids generated so far -> 1-D ids allowed next (None: any).
AllowedTokens = Callable[[list[int]], "torch.Tensor | None"]


# ----------------------------------------------------------------------------- adaptor
class Adaptor(nn.Module):
    """Modality adaptor f_m: encoder width C -> LM hidden size H (Linear, GELU, Linear)."""

    def __init__(self, input_size: int, output_size: int):
        super().__init__()
        self.input_size, self.output_size = input_size, output_size
        self.layers = nn.Sequential(nn.Linear(input_size, output_size), nn.GELU(),
                                    nn.Linear(output_size, output_size))

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        """(B, G, C) -> (B, G, H)."""
        return self.layers(features)


# ----------------------------------------------------------------------------- token splicing
@dataclass
class SplicedInputs:
    """The LM's inputs once the point token is replaced by G point features (L = T + G - 1).

    Attributes:
        inputs_embeds: (B, L, H).
        attention_mask: (B, L) long, 1 for real positions (the G point positions included).
        labels: (B, L) long with IGNORE_INDEX at the G point positions, or None.
        point_start: (B,) index in L of each row's first point feature.
    """

    inputs_embeds: torch.Tensor
    attention_mask: torch.Tensor
    labels: torch.Tensor | None
    point_start: torch.Tensor


def point_token_positions(input_ids: torch.Tensor, point_token_id: int) -> torch.Tensor:
    """(B,) position of the one point token of every row of `input_ids` (B, T).

    Raises:
        ValueError: a row has no point token or more than one.
    """
    is_point = input_ids == point_token_id  # (B, T)
    counts = is_point.sum(dim=1)
    bad = torch.nonzero(counts != 1).flatten().tolist()
    if bad:
        raise ValueError(f"every row needs exactly one point token (id {point_token_id}); rows {bad} have "
                         f"{counts[bad].tolist()}")
    return is_point.int().argmax(dim=1)


def splice_point_features(token_embeddings: torch.Tensor, point_features: torch.Tensor,
                          input_ids: torch.Tensor, attention_mask: torch.Tensor,
                          labels: torch.Tensor | None, point_token_id: int) -> SplicedInputs:
    """Replace each row's point token by its G point features (vectorised; keeps the padding layout).

    Args:
        token_embeddings: (B, T, H) embeddings of `input_ids`.
        point_features: (B, G, H) adapted point tokens.
        input_ids: (B, T) with exactly one `point_token_id` per row.
        attention_mask: (B, T) 0/1, right-padded (ones then zeros); the point token must be real.
        labels: (B, T) or None; labels of original token t keep their token (position t + G - 1
            if t is after the point token), so HF's internal shift stays aligned.
        point_token_id: id of POINT_CLOUD_TOKEN.

    Returns:
        SplicedInputs of length L = T + G - 1 (every row grows by the same G - 1).

    Raises:
        ValueError: shape mismatch, not exactly one point token, a padded point token, or a mask
            that is not right-padded.
    """
    batch, length = input_ids.shape
    groups = point_features.shape[1]
    if attention_mask.shape != (batch, length) or (labels is not None and labels.shape != (batch, length)):
        raise ValueError(f"input_ids {tuple(input_ids.shape)}, attention_mask {tuple(attention_mask.shape)} and "
                         f"labels {None if labels is None else tuple(labels.shape)} must share shape (B, T)")
    if token_embeddings.shape[:2] != (batch, length) or point_features.shape[0] != batch:
        raise ValueError(f"embeddings {tuple(token_embeddings.shape)} and point features "
                         f"{tuple(point_features.shape)} do not match input_ids {tuple(input_ids.shape)}")
    mask = attention_mask.long()
    if ((mask != 0) & (mask != 1)).any() or (mask[:, 1:] > mask[:, :-1]).any():
        raise ValueError("attention_mask must be 0/1 and right-padded (ones, then zeros) in every row")
    start = point_token_positions(input_ids, point_token_id)  # (B,)
    rows = torch.arange(batch, device=input_ids.device)
    if (mask[rows, start] == 0).any():
        raise ValueError("the point token lies in the padding of some row (attention_mask is 0 there)")

    position = torch.arange(length + groups - 1, device=input_ids.device)[None]  # (1, L)
    start_ = start[:, None]  # (B, 1)
    is_point = (position >= start_) & (position < start_ + groups)  # (B, L)
    token_index = torch.where(position < start_, position, position - (groups - 1)).clamp(0, length - 1)
    feature_index = (position - start_).clamp(0, groups - 1)  # (B, L)
    hidden = token_embeddings.shape[-1]
    embedded = token_embeddings.gather(1, token_index[..., None].expand(-1, -1, hidden))  # (B, L, H)
    features = point_features.to(token_embeddings.dtype).gather(
        1, feature_index[..., None].expand(-1, -1, hidden))  # (B, L, H)
    spliced_labels = None
    if labels is not None:
        spliced_labels = torch.where(is_point, IGNORE_INDEX, labels.long().gather(1, token_index))
    return SplicedInputs(
        inputs_embeds=torch.where(is_point[..., None], features, embedded),
        attention_mask=torch.where(is_point, 1, mask.gather(1, token_index)),
        labels=spliced_labels,
        point_start=start)


# ----------------------------------------------------------------------------- the model
class GraspLLM(nn.Module):
    """Point encoder + adaptor + causal LM, with the point features spliced at the point token.

    Attributes:
        lm: a transformers causal LM (PreTrainedModel) whose vocabulary holds the point token.
        encoder: PointEncoder, (B, N, 3) -> (B, G, C).
        adaptor: Adaptor, (B, G, C) -> (B, G, H).
        point_token_id: id of POINT_CLOUD_TOKEN in the tokenizer.
    """

    def __init__(self, lm: PreTrainedModel, encoder: PointEncoder, adaptor: Adaptor, point_token_id: int):
        super().__init__()
        hidden = lm.get_input_embeddings().embedding_dim
        vocabulary = lm.get_input_embeddings().num_embeddings
        if adaptor.input_size != encoder.config.width or adaptor.output_size != hidden:
            raise ValueError(f"adaptor maps {adaptor.input_size} -> {adaptor.output_size}, but the encoder "
                             f"width is {encoder.config.width} and the LM hidden size is {hidden}")
        if not 0 <= point_token_id < vocabulary:
            raise ValueError(f"point_token_id {point_token_id} is outside the LM vocabulary (size {vocabulary}); "
                             "add the special tokens and call resize_for_tokenizer first")
        self.lm, self.encoder, self.adaptor = lm, encoder, adaptor
        self.point_token_id = int(point_token_id)

    @classmethod
    def create(cls, lm: PreTrainedModel, point_token_id: int,
               encoder_config: PointEncoderConfig = PointEncoderConfig(), seed: int = 0) -> GraspLLM:
        """Wrap `lm` with a freshly initialised encoder and adaptor (deterministic for `seed`)."""
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            encoder = PointEncoder(encoder_config)
            adaptor = Adaptor(encoder_config.width, lm.get_input_embeddings().embedding_dim)
        device = lm.get_input_embeddings().weight.device
        return cls(lm, encoder.to(device), adaptor.to(device), point_token_id)

    def encode_points(self, points: torch.Tensor) -> torch.Tensor:
        """(B, N, 3) unit-sphere points -> (B, G, H) point tokens in the LM's embedding space."""
        return self.adaptor(self.encoder(points.to(self.adaptor.layers[0].weight.device)))

    def prepare_inputs(self, input_ids: torch.Tensor, attention_mask: torch.Tensor, points: torch.Tensor,
                       labels: torch.Tensor | None = None) -> SplicedInputs:
        """Embed tokens and splice in the point features (see `splice_point_features`)."""
        if input_ids.ndim != 2:
            raise ValueError(f"input_ids must have shape (B, T), got {tuple(input_ids.shape)}")
        if points.ndim != 3 or points.shape[0] != input_ids.shape[0]:
            raise ValueError(f"points {tuple(points.shape)} must be (B, N, 3) with the B of input_ids "
                             f"{tuple(input_ids.shape)}")
        return splice_point_features(self.lm.get_input_embeddings()(input_ids), self.encode_points(points),
                                     input_ids, attention_mask, labels, self.point_token_id)

    def forward(self, input_ids: torch.Tensor, attention_mask: torch.Tensor, points: torch.Tensor,
                labels: torch.Tensor | None = None):
        """Next-token loss and logits of the mixed sequence.

        Args:
            input_ids: (B, T) long, one point token per row, right-padded.
            attention_mask: (B, T) 0/1.
            points: (B, N, 3) unit-sphere object points.
            labels: (B, T) long with IGNORE_INDEX on unsupervised tokens, or None (no loss). Not
                shifted: HF's loss shifts them, so labels[t] is predicted from position t - 1.

        Returns:
            The LM output: `.logits` (B, T + G - 1, V), `.loss` (mean over supervised tokens) or None.

        Raises:
            ValueError: bad token layout (see `splice_point_features`) or no supervised token at all
                (HF would silently return NaN).
        """
        spliced = self.prepare_inputs(input_ids, attention_mask, points, labels)
        if spliced.labels is not None and not (spliced.labels[:, 1:] != IGNORE_INDEX).any():
            raise ValueError("labels supervise no token (all IGNORE_INDEX after the first position)")
        return self.lm(inputs_embeds=spliced.inputs_embeds, attention_mask=spliced.attention_mask,
                       labels=spliced.labels, use_cache=False)

    def save(self, directory: str | Path) -> Path:
        """Write a checkpoint folder (see `save_checkpoint`)."""
        return save_checkpoint(self, directory)

    @classmethod
    def load(cls, directory: str | Path, device: str | torch.device = "cpu") -> GraspLLM:
        """Read a checkpoint folder offline (see `load_checkpoint`)."""
        return load_checkpoint(directory, device)

    @torch.no_grad()
    def generate(self, input_ids: torch.Tensor, points: torch.Tensor, *, max_new_tokens: int, eos_token_id: int,
                 allowed: AllowedTokens | None = None, temperature: float = 0.0,
                 generator: torch.Generator | None = None) -> list[int]:
        """Decode one continuation of a prompt; see `generate_samples` (this is num_samples=1)."""
        return self.generate_samples(input_ids, points, max_new_tokens=max_new_tokens, eos_token_id=eos_token_id,
                                     allowed=allowed, temperature=temperature, generator=generator)[0]

    @torch.no_grad()
    def generate_samples(self, input_ids: torch.Tensor, points: torch.Tensor, *, max_new_tokens: int,
                         eos_token_id: int, allowed: AllowedTokens | None = None, temperature: float = 0.0,
                         generator: torch.Generator | None = None, num_samples: int = 1) -> list[list[int]]:
        """KV-cached autoregressive decoding of `num_samples` continuations of one prompt (one batch).

        Args:
            input_ids: (1, T) prompt with one point token (no padding).
            points: (1, N, 3) unit-sphere object points.
            max_new_tokens: upper bound on generated tokens per sample (>= 1).
            eos_token_id: a sample stops after emitting it (it is included in the result).
            allowed: constrained decoding; called with a sample's ids so far, returns the 1-D ids
                permitted next (all others get -inf) or None for no constraint.
            temperature: 0 is greedy (argmax); > 0 samples softmax(logits / temperature).
            generator: torch.Generator for sampling (same seed, same samples); None uses the global RNG.
            num_samples: S, continuations decoded as a batch of identical prompts.

        Returns:
            S lists of generated ids (without the prompt).
        """
        if input_ids.ndim != 2 or input_ids.shape[0] != 1 or points.ndim != 3 or points.shape[0] != 1:
            raise ValueError(f"generate takes one prompt: input_ids (1, T) and points (1, N, 3), got "
                             f"{tuple(input_ids.shape)} and {tuple(points.shape)}")
        if max_new_tokens < 1 or num_samples < 1:
            raise ValueError(f"max_new_tokens ({max_new_tokens}) and num_samples ({num_samples}) must be >= 1")
        if not temperature >= 0.0 or temperature == float("inf"):
            raise ValueError(f"temperature must be finite and >= 0, got {temperature}")
        was_training = self.training
        self.eval()
        try:
            prompt = self.prepare_inputs(input_ids, torch.ones_like(input_ids), points)
            output = self.lm(inputs_embeds=prompt.inputs_embeds.repeat(num_samples, 1, 1),
                             use_cache=True, logits_to_keep=1)
            generated: list[list[int]] = [[] for _ in range(num_samples)]
            finished = [False] * num_samples
            for step in range(max_new_tokens):
                logits = constrain_logits(output.logits[:, -1].float(), generated, finished, allowed, eos_token_id)
                next_ids = choose_tokens(logits, temperature, generator)  # (S,)
                for sample, token in enumerate(next_ids.tolist()):
                    if not finished[sample]:
                        generated[sample].append(token)
                        finished[sample] = token == eos_token_id
                if all(finished) or step == max_new_tokens - 1:
                    break
                # transformers 5 names the KV cache `cache` (formerly `past_key_values`).
                output = self.lm(input_ids=next_ids[:, None], cache=output.cache, use_cache=True)
        finally:
            self.train(was_training)
        return generated


def constrain_logits(logits: torch.Tensor, generated: list[list[int]], finished: list[bool],
                     allowed: AllowedTokens | None, eos_token_id: int) -> torch.Tensor:
    """Mask (S, V) next-token logits: disallowed ids -> -inf; finished samples can only repeat eos.

    Raises:
        ValueError: `allowed` returned an empty set, a non-1-D tensor or ids outside [0, V).
    """
    masked = logits.clone()
    vocabulary = logits.shape[-1]
    for sample, ids in enumerate(generated):
        permitted = torch.tensor([eos_token_id]) if finished[sample] else (allowed(ids) if allowed else None)
        if permitted is None:
            continue
        permitted = torch.as_tensor(permitted, dtype=torch.long, device=logits.device)
        if permitted.ndim != 1 or permitted.numel() == 0:
            raise ValueError(f"allowed({ids}) must return a non-empty 1-D tensor of ids, got shape "
                             f"{tuple(permitted.shape)}")
        if permitted.min() < 0 or permitted.max() >= vocabulary:
            raise ValueError(f"allowed({ids}) returned ids outside the LM vocabulary [0, {vocabulary})")
        row = torch.full_like(masked[sample], float("-inf"))
        row[permitted] = masked[sample, permitted]
        masked[sample] = row
    return masked


def choose_tokens(logits: torch.Tensor, temperature: float, generator: torch.Generator | None) -> torch.Tensor:
    """(S, V) masked logits -> (S,) ids: argmax if temperature is 0, else a softmax sample."""
    if temperature == 0.0:
        return logits.argmax(dim=-1)
    probabilities = torch.softmax(logits / temperature, dim=-1)
    return torch.multinomial(probabilities, 1, generator=generator)[:, 0]


# ----------------------------------------------------------------------------- training stages
def set_trainable(model: GraspLLM, stage: str) -> dict[str, int]:
    """Set `requires_grad` for a training stage and log the trainable/frozen table.

    Stages:
        "align": encoder + adaptor train; the LM is frozen except its token embedding and output
            matrices, so that the special tokens added for the front end (hand, scale and bin
            tokens, whose rows start untrained) can be learned (modality alignment).
        "instruct": encoder, adaptor and LM all train. The paper keeps its pretrained Point-BERT
            frozen; ours starts from scratch, so it keeps learning in both stages.

    Returns:
        Trainable parameter count per part ("encoder", "adaptor", "lm").

    Raises:
        ValueError: unknown stage.
    """
    if stage not in STAGES:
        raise ValueError(f"unknown training stage {stage!r}; expected one of {STAGES}")
    parts = {"encoder": model.encoder, "adaptor": model.adaptor, "lm": model.lm}
    trainable = {"encoder": True, "adaptor": True, "lm": stage == "instruct"}
    counts = {}
    for name, module in parts.items():
        module.requires_grad_(trainable[name])
    if stage == "align":
        for embedding in (model.lm.get_input_embeddings(), model.lm.get_output_embeddings()):
            if embedding is not None:
                embedding.requires_grad_(True)
    for name, module in parts.items():
        counts[name] = sum(p.numel() for p in module.parameters() if p.requires_grad)
        total = sum(p.numel() for p in module.parameters())
        logger.info("stage %s: %-8s %d / %d parameters trainable", stage, name, counts[name], total)
    return counts


# ----------------------------------------------------------------------------- checkpoints
def save_checkpoint(model: GraspLLM, directory: str | Path) -> Path:
    """Write a checkpoint folder, replacing any existing one only once the new one is complete.

    Layout: `lm/` (save_pretrained), `point_modules.safetensors` (encoder.* and adaptor.*),
    `graspllm.json` (format version, point_token_id, encoder config, adaptor sizes).
    """
    from graspopt.fileio import atomic_directory

    directory = Path(directory)
    with atomic_directory(directory) as staging:
        model.lm.save_pretrained(staging / LM_FOLDER)
        tensors = {f"{part}.{key}": value.detach().contiguous().cpu()
                   for part in ("encoder", "adaptor")
                   for key, value in getattr(model, part).state_dict().items()}
        save_file(tensors, staging / POINT_MODULES_FILE)
        metadata = {"format_version": FORMAT_VERSION, "point_token_id": model.point_token_id,
                    "encoder": dataclasses.asdict(model.encoder.config),
                    "adaptor": {"input_size": model.adaptor.input_size, "output_size": model.adaptor.output_size}}
        (staging / CONFIG_FILE).write_text(json.dumps(metadata, indent=2) + "\n")
    return directory


def load_checkpoint(directory: str | Path, device: str | torch.device = "cpu") -> GraspLLM:
    """Read a checkpoint written by `save_checkpoint`, offline.

    Raises:
        ValueError: the folder, one of its files, or a config field is missing or unreadable.
    """
    directory = Path(directory)
    for required in (directory / CONFIG_FILE, directory / POINT_MODULES_FILE, directory / LM_FOLDER / "config.json"):
        if not required.is_file():
            raise ValueError(f"{directory} is not a GraspLLM checkpoint: {required.relative_to(directory)} is missing")
    try:
        metadata = json.loads((directory / CONFIG_FILE).read_text())
        version = metadata["format_version"]
        encoder_config = PointEncoderConfig(**metadata["encoder"])
        point_token_id = int(metadata["point_token_id"])
    except (json.JSONDecodeError, KeyError, TypeError) as error:
        raise ValueError(f"{directory / CONFIG_FILE} is corrupt: {error!r}") from error
    if version != FORMAT_VERSION:
        raise ValueError(f"{directory} has checkpoint format {version}; this code reads format {FORMAT_VERSION}")
    lm = load_pretrained_lm(directory / LM_FOLDER)
    encoder = PointEncoder(encoder_config)
    adaptor = Adaptor(encoder_config.width, lm.get_input_embeddings().embedding_dim)
    try:
        tensors = load_file(directory / POINT_MODULES_FILE)
        for part, module in (("encoder", encoder), ("adaptor", adaptor)):
            prefix = f"{part}."
            module.load_state_dict({key[len(prefix):]: value for key, value in tensors.items()
                                    if key.startswith(prefix)})
    except (SafetensorError, RuntimeError, OSError) as error:
        raise ValueError(f"{directory / POINT_MODULES_FILE} does not hold this encoder/adaptor: {error}") from error
    return GraspLLM(lm, encoder, adaptor, point_token_id).to(device)


# ----------------------------------------------------------------------------- language models
def create_tiny_lm(vocab_size: int, hidden_size: int = 256, num_layers: int = 4, num_heads: int = 4,
                   intermediate_size: int = 512, max_position_embeddings: int = 1024, seed: int = 0,
                   pad_token_id: int | None = None, bos_token_id: int | None = None,
                   eos_token_id: int | None = None) -> LlamaForCausalLM:
    """A randomly initialised Llama causal LM standing in for a large pretrained one.

    Deterministic for `seed`; the global RNG is left untouched. Uses float32 and SDPA attention.
    """
    config = LlamaConfig(vocab_size=vocab_size, hidden_size=hidden_size, intermediate_size=intermediate_size,
                         num_hidden_layers=num_layers, num_attention_heads=num_heads, num_key_value_heads=num_heads,
                         max_position_embeddings=max_position_embeddings, pad_token_id=pad_token_id,
                         bos_token_id=bos_token_id, eos_token_id=eos_token_id, tie_word_embeddings=False)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return LlamaForCausalLM(config).float()


def load_pretrained_lm(path: str | Path) -> PreTrainedModel:
    """Load a local Hugging Face causal-LM folder (e.g. Vicuna, Qwen) in float32 on CPU, offline.

    Raises:
        ValueError: the folder has no config.json, transformers cannot read it, or weights are missing.
    """
    path = Path(path)
    if not (path / "config.json").is_file():
        raise ValueError(f"{path} is not a Hugging Face model folder: config.json is missing")
    try:
        lm, info = AutoModelForCausalLM.from_pretrained(path, local_files_only=True, dtype=torch.float32,
                                                        output_loading_info=True)
    except (OSError, ValueError, KeyError) as error:
        raise ValueError(f"cannot load a causal LM from {path}: {error}") from error
    if info.get("missing_keys"):  # transformers would initialise them randomly and only warn
        raise ValueError(f"the weights in {path} lack {sorted(info['missing_keys'])[:5]} ...")
    return lm


def resize_for_tokenizer(lm: PreTrainedModel, vocab_size: int, seed: int = 0) -> bool:
    """Grow the LM's token embeddings (and head) to `vocab_size` when the tokenizer gained tokens.

    Existing rows are kept (new tokens go after them, never over the vocabulary's tail); new rows
    are drawn around the old embeddings' mean, deterministically for `seed`. An embedding matrix
    already at least `vocab_size` long (some LMs pad it) is left alone.

    Returns:
        True if the embeddings were resized.
    """
    if vocab_size <= lm.get_input_embeddings().num_embeddings:
        return False
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        lm.resize_token_embeddings(vocab_size)
    return True
