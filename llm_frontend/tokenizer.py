"""Conversations as token ids: the front end's Hugging Face text side.

A byte-level BPE tokenizer trained on the project's own conversations (no downloads; any unseen
word still tokenizes), or any local pretrained tokenizer, plus the special tokens:
``<point_cloud>``, one ``<hand_x>`` per hand, ``<bin_i>`` and log-spaced ``<scale_k>`` tokens that
tell the LM the object's size (the point cloud itself is normalised to the unit sphere).
Conversations become ``input_ids`` and ``labels`` in a Vicuna-like ``USER: ... ASSISTANT: ...``
layout; only assistant tokens carry labels. Grasps reach this module as bins: the numpy codec
(grasp values <-> bins, per-hand bounds) is `llm_frontend.codec`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable, Mapping, Sequence

import numpy as np

from llm_frontend.codec import CodecError, GraspCodec
from llm_frontend.constants import GRASP_PLACEHOLDER, IGNORE_INDEX, NUM_BINS, POINT_CLOUD_TOKEN, bin_token, hand_token

NUM_SCALE_BINS = 32
SCALE_RANGE_M = (0.01, 1.0)  # object radius covered by the scale tokens (log-spaced)
USER, ASSISTANT = "USER:", "ASSISTANT:"

# One error type for the codec and the text side: a grasp, bound set or conversation that cannot
# be tokenized; the message says why.
TokenizerError = CodecError


# ----------------------------------------------------------------------------- scale tokens


def scale_bin(radius_m: float) -> int:
    """Log-spaced bin of an object radius (metres) in [0, NUM_SCALE_BINS), clipped at the range ends.

    Raises:
        TokenizerError: the radius is not a positive finite number.
    """
    if not (isinstance(radius_m, (int, float, np.floating)) and math.isfinite(radius_m) and radius_m > 0):
        raise TokenizerError(f"object radius must be a positive number of metres, got {radius_m!r}")
    low, high = (math.log(v) for v in SCALE_RANGE_M)
    fraction = (math.log(radius_m) - low) / (high - low)
    return int(min(NUM_SCALE_BINS - 1, max(0, math.floor(fraction * NUM_SCALE_BINS))))


def scale_token(radius_m: float) -> str:
    """The special token of an object radius, e.g. ``<scale_12>``."""
    return f"<scale_{scale_bin(radius_m)}>"


# ----------------------------------------------------------------------------- text tokenizer


def special_token_strings(hands: Iterable[str], num_bins: int = NUM_BINS) -> list[str]:
    """Every special token the front end adds: point cloud, hands, scales, bins (in this order)."""
    return ([POINT_CLOUD_TOKEN] + [hand_token(h) for h in sorted(hands)]
            + [f"<scale_{k}>" for k in range(NUM_SCALE_BINS)] + [bin_token(i, num_bins) for i in range(num_bins)])


def add_special_tokens(tokenizer, hands: Iterable[str], num_bins: int = NUM_BINS) -> int:
    """Add the front end's special tokens (and a pad token if missing) to any HF tokenizer.

    Returns the number of tokens added; resize the LM's embeddings to ``len(tokenizer)`` after.
    """
    added = tokenizer.add_special_tokens({"additional_special_tokens": special_token_strings(hands, num_bins)},
                                         replace_extra_special_tokens=False)
    if tokenizer.pad_token is None:
        added += tokenizer.add_special_tokens({"pad_token": "<pad>"})
    return added


def conversation_corpus(conversations: Iterable[Sequence[Mapping[str, str]]]) -> Iterable[str]:
    """The text a tokenizer learns from: every turn with its role marker, placeholders removed."""
    for turns in conversations:
        for turn in turns:
            text = str(turn.get("value", "")).replace(POINT_CLOUD_TOKEN, "").replace(GRASP_PLACEHOLDER, "")
            yield f"{USER if turn.get('from') == 'human' else ASSISTANT} {text.strip()}"


def train_text_tokenizer(corpus: Iterable[str], hands: Iterable[str], vocab_size: int = 4096,
                         num_bins: int = NUM_BINS):
    """Train a byte-level BPE tokenizer on ``corpus`` (e.g. `conversation_corpus`) and add the
    special tokens.

    Deterministic for the same corpus. Byte-level: text the corpus never showed still tokenizes
    (into smaller pieces), so unseen phrasings never become unknown tokens.
    Returns a `transformers.PreTrainedTokenizerFast` with ``<s>``, ``</s>``, ``<pad>``, ``<unk>``.
    """
    from tokenizers import Tokenizer, decoders, models, pre_tokenizers, trainers
    from transformers import PreTrainedTokenizerFast

    core = Tokenizer(models.BPE(unk_token="<unk>"))
    core.pre_tokenizer = pre_tokenizers.ByteLevel(add_prefix_space=False)
    core.decoder = decoders.ByteLevel()
    trainer = trainers.BpeTrainer(
        vocab_size=vocab_size, special_tokens=["<unk>", "<s>", "</s>", "<pad>"],
        initial_alphabet=pre_tokenizers.ByteLevel.alphabet(), show_progress=False)
    core.train_from_iterator(corpus, trainer=trainer)
    tokenizer = PreTrainedTokenizerFast(tokenizer_object=core, bos_token="<s>", eos_token="</s>",
                                        pad_token="<pad>", unk_token="<unk>")
    add_special_tokens(tokenizer, hands, num_bins)
    return tokenizer


@dataclass(frozen=True)
class SpecialIds:
    """Token ids of the special tokens in one tokenizer, and which of them the model's
    conversations use: ``uses_scale`` (a ``<scale_k>`` after the point token) and ``uses_hand``
    (a ``<hand_x>`` before each grasp's bins); both True but in ablations
    (`llm_frontend.train.TrainConfig.scale_token` / ``hand_token``)."""

    point_cloud: int
    bins: tuple[int, ...]
    hands: Mapping[str, int]
    scales: tuple[int, ...]
    eos: int
    pad: int
    bos: int | None = None
    uses_scale: bool = True
    uses_hand: bool = True
    _bin_index: Mapping[int, int] = field(default_factory=dict, repr=False, compare=False)

    def bin_of(self, token_id: int) -> int | None:
        """Bin index of a token id, or None if it is not a bin token."""
        return self._bin_index.get(int(token_id))

    def hand_of(self, token_id: int) -> str | None:
        for hand, tid in self.hands.items():
            if tid == int(token_id):
                return hand
        return None


def special_ids(tokenizer, hands: Iterable[str], num_bins: int = NUM_BINS, uses_scale: bool = True,
                uses_hand: bool = True) -> SpecialIds:
    """Look the special tokens up in ``tokenizer``; ``uses_scale`` / ``uses_hand`` say whether the
    model's conversations use the scale and hand tokens.

    Raises:
        TokenizerError: a token is missing (the tokenizer was not prepared with `add_special_tokens`).
    """
    def one(token: str) -> int:
        ids = tokenizer.convert_tokens_to_ids([token])
        if not ids or ids[0] is None or ids[0] == tokenizer.unk_token_id:
            raise TokenizerError(f"tokenizer has no special token {token}: prepare it with add_special_tokens()")
        return int(ids[0])

    bins = tuple(one(bin_token(i, num_bins)) for i in range(num_bins))
    if tokenizer.eos_token_id is None:
        raise TokenizerError("tokenizer has no eos token")
    return SpecialIds(
        point_cloud=one(POINT_CLOUD_TOKEN), bins=bins, hands={h: one(hand_token(h)) for h in sorted(hands)},
        scales=tuple(one(f"<scale_{k}>") for k in range(NUM_SCALE_BINS)), eos=int(tokenizer.eos_token_id),
        pad=int(tokenizer.pad_token_id if tokenizer.pad_token_id is not None else tokenizer.eos_token_id),
        bos=tokenizer.bos_token_id, uses_scale=uses_scale, uses_hand=uses_hand,
        _bin_index={tid: i for i, tid in enumerate(bins)})


# ----------------------------------------------------------------------------- conversations -> ids


def _text_ids(tokenizer, text: str) -> list[int]:
    return list(tokenizer(text, add_special_tokens=False)["input_ids"]) if text else []


def _human_ids(tokenizer, ids: SpecialIds, text: str, scale: str, first: bool) -> list[int]:
    """``USER: <point_cloud><scale_k>\n...\n`` (the point and scale tokens only in the first turn;
    no scale token when the model does not use it)."""
    if POINT_CLOUD_TOKEN in text:
        if not first or text.count(POINT_CLOUD_TOKEN) != 1:
            raise TokenizerError("the point cloud token belongs once, in the first human turn")
        before, after = text.split(POINT_CLOUD_TOKEN)
        head = f"{USER} {before.strip()}" if before.strip() else USER
        out = _text_ids(tokenizer, head) + [ids.point_cloud] + (_text_ids(tokenizer, scale) if ids.uses_scale else [])
        return out + _text_ids(tokenizer, after.rstrip() + "\n")
    if first:
        raise TokenizerError("the first human turn must contain the point cloud token")
    return _text_ids(tokenizer, f"{USER} {text.strip()}\n")


def _answer_ids(tokenizer, ids: SpecialIds, text: str, grasp_bins: list[np.ndarray]) -> list[int]:
    """Assistant text (after ``ASSISTANT:``, with its leading space) with each GRASP_PLACEHOLDER
    replaced by the next grasp's bin tokens, then eos; without `SpecialIds.uses_hand` the hand
    tokens are taken out of the text."""
    if not ids.uses_hand:
        for hand in ids.hands:
            text = text.replace(hand_token(hand), "")
        text = " ".join(text.split())
    pieces = text.strip().split(GRASP_PLACEHOLDER)
    if len(pieces) - 1 > len(grasp_bins):
        raise TokenizerError("an answer has more grasp placeholders than grasps")
    out: list[int] = []
    for i, piece in enumerate(pieces):
        piece = piece.rstrip()
        out += _text_ids(tokenizer, " " + piece if i == 0 and piece else piece)
        if i < len(pieces) - 1:
            out += [ids.bins[int(b)] for b in grasp_bins.pop(0)]
    return out + [ids.eos]


def encode_conversation(turns: Sequence[Mapping[str, str]], grasp_bins: Sequence[np.ndarray], tokenizer,
                        ids: SpecialIds, radius_m: float) -> tuple[list[int], list[int]]:
    """``(input_ids, labels)`` of one conversation; labels are IGNORE_INDEX outside assistant answers.

    Args:
        turns: LLaVA-style ``[{"from": "human"|"gpt", "value": text}, ...]``, starting with a human
            turn that contains `POINT_CLOUD_TOKEN` once.
        grasp_bins: one bin array per GRASP_PLACEHOLDER, in order of appearance.
        radius_m: the object's radius (metres), rendered as a scale token after the point token.
    """
    if not turns or turns[0].get("from") != "human":
        raise TokenizerError("a conversation starts with a human turn")
    pending = [np.asarray(b) for b in grasp_bins]
    scale = scale_token(radius_m)
    input_ids: list[int] = [ids.bos] if ids.bos is not None else []
    labels: list[int] = [IGNORE_INDEX] * len(input_ids)
    for index, turn in enumerate(turns):
        role, text = turn.get("from"), str(turn.get("value", ""))
        if role == "human":
            part = _human_ids(tokenizer, ids, text, scale, first=index == 0)
            input_ids += part
            labels += [IGNORE_INDEX] * len(part)
        elif role == "gpt":
            prompt = _text_ids(tokenizer, ASSISTANT)
            answer = _answer_ids(tokenizer, ids, text, pending)
            input_ids += prompt + answer
            labels += [IGNORE_INDEX] * len(prompt) + answer
        else:
            raise TokenizerError(f"unknown turn role {role!r} (expected 'human' or 'gpt')")
    if pending:
        raise TokenizerError(f"{len(pending)} grasps were given but have no placeholder")
    return input_ids, labels


def encode_prompt(instruction: str, tokenizer, ids: SpecialIds, radius_m: float) -> list[int]:
    """Token ids of a one-turn request, ending where the assistant's answer begins."""
    text = instruction if POINT_CLOUD_TOKEN in instruction else f"{POINT_CLOUD_TOKEN}\n{instruction.strip()}"
    out = [ids.bos] if ids.bos is not None else []
    return out + _human_ids(tokenizer, ids, text, scale_token(radius_m), first=True) + _text_ids(tokenizer, ASSISTANT)


# ----------------------------------------------------------------------------- decoding answers


@dataclass(frozen=True)
class GraspConstraint:
    """Allowed next tokens while decoding one grasp answer: free text (no special tokens) for at
    most ``max_text`` tokens, then one of ``hands``' tokens, then exactly that hand's number of bin
    tokens, then eos. Call it with the ids generated so far; returns the allowed ids (list).
    A model without hand tokens (not `SpecialIds.uses_hand`) answers for one hand, known in
    advance: its grasp begins at the first bin token."""

    ids: SpecialIds
    num_values: Mapping[str, int]
    hands: tuple[str, ...]
    text_ids: tuple[int, ...]
    max_text: int = 24

    def __call__(self, generated: Sequence[int]) -> list[int]:
        if not self.ids.uses_hand:
            first = next((i for i, t in enumerate(generated) if self.ids.bin_of(t) is not None), None)
            if first is None:
                return list(self.ids.bins) + ([] if len(generated) >= self.max_text else list(self.text_ids))
            return list(self.ids.bins) if len(generated) - first < self.num_values[self.hands[0]] else [self.ids.eos]
        hand_ids = [self.ids.hands[h] for h in self.hands]
        hand_at = next((i for i, t in enumerate(generated) if self.ids.hand_of(t) is not None), None)
        if hand_at is None:
            return hand_ids if len(generated) >= self.max_text else list(self.text_ids) + hand_ids
        hand = self.ids.hand_of(generated[hand_at])
        if len(generated) - hand_at - 1 < self.num_values[hand]:
            return list(self.ids.bins)
        return [self.ids.eos]


def grasp_constraint(tokenizer, ids: SpecialIds, codec: GraspCodec, hands: Sequence[str] | None = None,
                     max_text: int = 24) -> GraspConstraint:
    """The `GraspConstraint` of a tokenizer and codec; ``hands`` restricts which hand may answer."""
    hands = tuple(hands) if hands else codec.hands
    missing = [h for h in hands if h not in codec.bounds or h not in ids.hands]
    if missing:
        raise TokenizerError(f"hands {missing} are not known to the model (it knows {list(codec.hands)})")
    if not ids.uses_hand and len(hands) != 1:
        raise TokenizerError("this model's answers carry no hand token: name the one hand to answer for")
    special = set(tokenizer.all_special_ids) | set(ids.bins) | set(ids.hands.values()) | set(ids.scales) | {ids.point_cloud}
    text_ids = tuple(t for t in range(len(tokenizer)) if t not in special)
    return GraspConstraint(ids, {h: codec.num_values(h) for h in hands}, hands, text_ids, max_text)


def parse_answer(generated: Sequence[int], ids: SpecialIds, codec: GraspCodec,
                 hand: str | None = None) -> tuple[str, np.ndarray]:
    """``(hand, bins)`` of the first complete grasp in generated ids; a model without hand tokens
    (not `SpecialIds.uses_hand`) is told the ``hand`` and its grasp begins at the first bin.

    Raises:
        TokenizerError: no hand token (or no ``hand`` given when the model has none), or fewer
            bins than the hand needs.
    """
    if not ids.uses_hand:
        if hand is None:
            raise TokenizerError("this model's answers carry no hand token: say which hand answered")
        n = codec.num_values(hand)
        first = next((i for i, t in enumerate(generated) if ids.bin_of(t) is not None), len(generated))
        bins = [ids.bin_of(t) for t in generated[first:first + n]]
        if len(bins) < n or any(b is None for b in bins):
            raise TokenizerError(f"answer carries {sum(b is not None for b in bins)} of the {n} bins {hand} needs")
        return hand, np.array(bins, dtype=np.int64)
    for i, token in enumerate(generated):
        hand = ids.hand_of(token)
        if hand is None:
            continue
        n = codec.num_values(hand)
        bins = [ids.bin_of(t) for t in generated[i + 1:i + 1 + n]]
        if len(bins) < n or any(b is None for b in bins):
            raise TokenizerError(f"answer names {hand} but carries {sum(b is not None for b in bins)} of {n} bins")
        return hand, np.array(bins, dtype=np.int64)
    raise TokenizerError("answer contains no hand token")

