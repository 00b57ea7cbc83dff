"""Grasps as bin tokens, and conversations as token ids: the language front end's tokenizer.

Two halves:

* **Grasp codec** (numpy only). A grasp becomes a per-hand vector of *grasp values*
  ``[x, y, z, r_0 .. r_5, q_ind...]``: the wrist position in the object frame O (metres), the
  wrist rotation R_OH as its first two columns (the continuous "6-D" representation, unitless,
  decoded by Gram-Schmidt) and the hand's independent joints (radians or metres, spec order;
  coupled followers are recomputed from their leaders). Each value is discretised into
  `NUM_BINS` uniform bins between per-hand lower and upper bounds fitted on a dataset, as in the
  seed paper: ``B = floor((p - L) / W)``, decoded to the bin centre ``L + (B + 1/2) W``.
* **Text side** (Hugging Face tokenizers). A byte-level BPE tokenizer trained on the project's
  own conversations (no downloads; any unseen word still tokenizes), or any local pretrained
  tokenizer, plus the special tokens: ``<point_cloud>``, one ``<hand_x>`` per hand, ``<bin_i>``
  and log-spaced ``<scale_k>`` tokens that tell the LM the object's size (the point cloud itself
  is normalised to the unit sphere). Conversations become ``input_ids`` and ``labels`` in a
  Vicuna-like ``USER: ... ASSISTANT: ...`` layout; only assistant tokens carry labels.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from graspopt.record import GraspRecord, ObjectRef, stored_pose, vector_to_record
from llm_frontend.constants import GRASP_PLACEHOLDER, IGNORE_INDEX, NUM_BINS, POINT_CLOUD_TOKEN, bin_token, hand_token

WRIST_VALUE_NAMES = ("x_m", "y_m", "z_m", "r_0", "r_1", "r_2", "r_3", "r_4", "r_5")
# Default wrist position bounds (metres, object frame) for a hand with no data yet.
DEFAULT_POSITION_BOUND_M = 0.35
NUM_SCALE_BINS = 32
SCALE_RANGE_M = (0.01, 1.0)  # object radius covered by the scale tokens (log-spaced)
USER, ASSISTANT = "USER:", "ASSISTANT:"
CODEC_VERSION = 1


class TokenizerError(ValueError):
    """A grasp, bound set or conversation that cannot be tokenized; the message says why."""


# ----------------------------------------------------------------------------- grasp values


def rotation_to_6d(R: np.ndarray) -> np.ndarray:
    """First two columns of a rotation matrix (3, 3), stacked column-major: (6,)."""
    R = np.asarray(R, dtype=float)
    return np.concatenate([R[:, 0], R[:, 1]])


def rotation_from_6d(values: np.ndarray) -> np.ndarray:
    """Nearest rotation (3, 3) to a 6-D value: Gram-Schmidt on the two columns, third = a x b.

    A second column parallel to the first (a model can emit that) is replaced by a fixed
    perpendicular direction, so every decoded answer is a rotation.

    Raises:
        TokenizerError: the first column is zero.
    """
    values = np.asarray(values, dtype=float).reshape(6)
    a, b = values[:3], values[3:]
    if np.linalg.norm(a) < 1e-9:
        raise TokenizerError("6-D rotation has a zero first column")
    a = a / np.linalg.norm(a)
    b = b - a * float(a @ b)
    if np.linalg.norm(b) < 1e-6:
        helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        b = helper - a * float(a @ helper)
    b = b / np.linalg.norm(b)
    return np.column_stack([a, b, np.cross(a, b)])


def value_names(spec) -> tuple[str, ...]:
    """Names of a hand's grasp values: the wrist's nine, then its independent joints."""
    return WRIST_VALUE_NAMES + tuple(spec.independent_joint_names)


def grasp_values(record: GraspRecord, spec) -> np.ndarray:
    """A record's grasp values (see the module docstring), shape (9 + independent joints,)."""
    if record.hand != spec.name:
        raise TokenizerError(f"record is for hand '{record.hand}', codec spec is '{spec.name}'")
    R = record.X_OH().rotation().matrix()
    q_ind = spec.reduce(np.array([record.joints[name] for name in spec.joint_names], dtype=float))
    return np.concatenate([np.asarray(record.position_m, float), rotation_to_6d(R), q_ind])


def record_from_values(values: np.ndarray, spec, object_ref: ObjectRef, **fields: Any) -> GraspRecord:
    """Inverse of `grasp_values`: a record with followers recomputed and joints clipped to limits."""
    values = np.asarray(values, dtype=float).reshape(-1)
    expected = len(WRIST_VALUE_NAMES) + spec.num_independent
    if values.size != expected:
        raise TokenizerError(f"a '{spec.name}' grasp has {expected} values, got {values.size}")
    if not np.all(np.isfinite(values)):
        raise TokenizerError("grasp values contain NaN or infinity")
    from pydrake.math import RigidTransform, RotationMatrix

    X_OH = RigidTransform(RotationMatrix(rotation_from_6d(values[3:9])), values[:3])
    _, position, wxyz = stored_pose(X_OH)
    joints = np.clip(spec.expand(values[9:]), spec.lower, spec.upper)
    return vector_to_record(np.concatenate([position, wxyz, joints]), spec, object_ref, **fields)


# ----------------------------------------------------------------------------- bounds and bins


@dataclass(frozen=True)
class HandBounds:
    """Per-value bin range of one hand: ``lower[i] <= value i <= upper[i]`` (units of each value)."""

    hand: str
    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray

    def __post_init__(self):
        lower, upper = np.asarray(self.lower, float), np.asarray(self.upper, float)
        if lower.shape != (len(self.names),) or upper.shape != lower.shape:
            raise TokenizerError(f"{self.hand}: bounds need {len(self.names)} lower and upper values")
        if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper)) and np.all(upper > lower)):
            raise TokenizerError(f"{self.hand}: bounds must be finite with upper > lower")
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)

    def to_json(self) -> dict[str, Any]:
        return {"hand": self.hand, "names": list(self.names), "lower": self.lower.tolist(), "upper": self.upper.tolist()}

    @staticmethod
    def from_json(data: Mapping[str, Any]) -> "HandBounds":
        return HandBounds(str(data["hand"]), tuple(data["names"]), np.array(data["lower"]), np.array(data["upper"]))


def default_bounds(spec) -> HandBounds:
    """Bounds for a hand without data: +-DEFAULT_POSITION_BOUND_M, [-1, 1] rotation, joint limits."""
    index = {name: i for i, name in enumerate(spec.joint_names)}
    ind = [index[name] for name in spec.independent_joint_names]
    lower = np.concatenate([np.full(3, -DEFAULT_POSITION_BOUND_M), np.full(6, -1.0), spec.lower[ind]])
    upper = np.concatenate([np.full(3, DEFAULT_POSITION_BOUND_M), np.full(6, 1.0), spec.upper[ind]])
    return HandBounds(spec.name, value_names(spec), lower, upper)


def fit_bounds(spec, values: np.ndarray, margin: float = 0.05) -> HandBounds:
    """Bounds that cover ``values`` (M, n) widened by ``margin`` x range on each side.

    Rotation values stay within [-1, 1] and joints within their limits; a value with no spread
    (e.g. a joint never moved) keeps the default range. With no rows, `default_bounds`.
    """
    fallback = default_bounds(spec)
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        return fallback
    if values.ndim != 2 or values.shape[1] != len(fallback.names):
        raise TokenizerError(f"{spec.name}: expected values of shape (M, {len(fallback.names)}), got {values.shape}")
    low, high = values.min(axis=0), values.max(axis=0)
    spread = high - low
    lower = np.maximum(low - margin * spread, np.where(np.arange(low.size) < 3, -np.inf, fallback.lower))
    upper = np.minimum(high + margin * spread, np.where(np.arange(low.size) < 3, np.inf, fallback.upper))
    flat = upper - lower < 1e-6
    lower[flat], upper[flat] = fallback.lower[flat], fallback.upper[flat]
    return HandBounds(spec.name, fallback.names, lower, upper)


def to_bins(values: np.ndarray, bounds: HandBounds, num_bins: int = NUM_BINS) -> np.ndarray:
    """Bin index of each value (clipped into [0, num_bins)), as int64."""
    values = np.asarray(values, dtype=float)
    if values.shape != bounds.lower.shape:
        raise TokenizerError(f"{bounds.hand}: expected {bounds.lower.size} values, got {values.shape}")
    if not np.all(np.isfinite(values)):
        raise TokenizerError(f"{bounds.hand}: grasp values contain NaN or infinity")
    width = (bounds.upper - bounds.lower) / num_bins
    return np.clip(np.floor((values - bounds.lower) / width), 0, num_bins - 1).astype(np.int64)


def from_bins(bins: Sequence[int], bounds: HandBounds, num_bins: int = NUM_BINS) -> np.ndarray:
    """Bin centres of ``bins`` (the inverse of `to_bins` up to half a bin width)."""
    bins = np.asarray(bins)
    if bins.shape != bounds.lower.shape:
        raise TokenizerError(f"{bounds.hand}: a grasp has {bounds.lower.size} bins, got {bins.size}")
    if not np.issubdtype(bins.dtype, np.integer) or bins.min() < 0 or bins.max() >= num_bins:
        raise TokenizerError(f"bins must be integers in [0, {num_bins})")
    width = (bounds.upper - bounds.lower) / num_bins
    return bounds.lower + (bins + 0.5) * width


@dataclass(frozen=True)
class GraspCodec:
    """Grasps <-> bins for several hands. ``bounds`` by hand name; ``num_bins`` per value."""

    bounds: Mapping[str, HandBounds]
    num_bins: int = NUM_BINS

    @property
    def hands(self) -> tuple[str, ...]:
        return tuple(sorted(self.bounds))

    def num_values(self, hand: str) -> int:
        return len(self._bounds(hand).names)

    def _bounds(self, hand: str) -> HandBounds:
        if hand not in self.bounds:
            raise TokenizerError(f"the codec has no bounds for hand '{hand}'; it knows {list(self.hands)}")
        return self.bounds[hand]

    def encode(self, record: GraspRecord, spec) -> np.ndarray:
        """A record's bins, shape (num_values(hand),)."""
        return to_bins(grasp_values(record, spec), self._bounds(record.hand), self.num_bins)

    def decode(self, hand: str, bins: Sequence[int], spec, object_ref: ObjectRef, **fields: Any) -> GraspRecord:
        """Bins back to a record (wrist pose in O, joints within limits)."""
        return record_from_values(from_bins(bins, self._bounds(hand), self.num_bins), spec, object_ref, **fields)

    def to_json(self) -> dict[str, Any]:
        return {"version": CODEC_VERSION, "num_bins": self.num_bins,
                "bounds": [self.bounds[h].to_json() for h in self.hands]}

    @staticmethod
    def from_json(data: Mapping[str, Any]) -> "GraspCodec":
        if data.get("version") != CODEC_VERSION:
            raise TokenizerError(f"grasp codec version {data.get('version')!r} is not {CODEC_VERSION}")
        bounds = {b["hand"]: HandBounds.from_json(b) for b in data["bounds"]}
        return GraspCodec(bounds, int(data["num_bins"]))


def yaw_matrix(angle_rad: float) -> np.ndarray:
    """The rotation (3, 3) by ``angle_rad`` about z."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotate_about_z(values: np.ndarray, angle_rad: float) -> np.ndarray:
    """Grasp values of the same grasp on the object turned by ``angle_rad`` about O's z axis
    (wrist position and both rotation columns turn; joints do not)."""
    Rz = yaw_matrix(angle_rad)
    out = np.array(values, dtype=float)
    for start in (0, 3, 6):
        out[start:start + 3] = Rz @ out[start:start + 3]
    return out


# Indices of the values that a turn about z mixes: x, y of the position and of both rotation columns.
_YAW_POSITION = (0, 1)
_YAW_ROTATION = (3, 4, 6, 7)


def yaw_symmetric(bounds: HandBounds, values: np.ndarray, margin: float = 0.05) -> HandBounds:
    """``bounds`` widened to cover every turn of ``values`` (M, n) about z: x and y get the
    symmetric range of the largest horizontal wrist distance, the rotations' x/y parts [-1, 1]."""
    lower, upper = bounds.lower.copy(), bounds.upper.copy()
    if len(values):
        radius = float(np.max(np.hypot(values[:, 0], values[:, 1]))) * (1.0 + margin)
    else:
        radius = DEFAULT_POSITION_BOUND_M
    lower[list(_YAW_POSITION)], upper[list(_YAW_POSITION)] = -radius, radius
    lower[list(_YAW_ROTATION)], upper[list(_YAW_ROTATION)] = -1.0, 1.0
    return HandBounds(bounds.hand, bounds.names, lower, upper)


def fit_codec(records: Iterable[GraspRecord], specs: Mapping[str, Any], num_bins: int = NUM_BINS,
              margin: float = 0.05, yaw_invariant: bool = False) -> GraspCodec:
    """A codec whose bounds cover ``records`` (normally the training split); hands in ``specs``
    without records get `default_bounds`. ``yaw_invariant``: the bounds also cover the grasps
    turned by any angle about z (training with yaw augmentation, see `rotate_about_z`)."""
    values: dict[str, list[np.ndarray]] = {hand: [] for hand in specs}
    for record in records:
        if record.hand not in specs:
            raise TokenizerError(f"record {record.record_id} is for hand '{record.hand}', which has no spec here")
        values[record.hand].append(grasp_values(record, specs[record.hand]))
    bounds = {}
    for hand, rows in values.items():
        table = np.array(rows) if rows else np.empty((0, len(value_names(specs[hand]))))
        bounds[hand] = fit_bounds(specs[hand], table, margin)
        if yaw_invariant:
            bounds[hand] = yaw_symmetric(bounds[hand], table, margin)
    return GraspCodec(bounds, num_bins)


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
            + [f"<scale_{k}>" for k in range(NUM_SCALE_BINS)] + [bin_token(i) for i in range(num_bins)])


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
    """Token ids of the special tokens in one tokenizer."""

    point_cloud: int
    bins: tuple[int, ...]
    hands: Mapping[str, int]
    scales: tuple[int, ...]
    eos: int
    pad: int
    bos: int | None = None
    _bin_index: Mapping[int, int] = field(default_factory=dict, repr=False, compare=False)

    def bin_of(self, token_id: int) -> int | None:
        """Bin index of a token id, or None if it is not a bin token."""
        return self._bin_index.get(int(token_id))

    def hand_of(self, token_id: int) -> str | None:
        for hand, tid in self.hands.items():
            if tid == int(token_id):
                return hand
        return None


def special_ids(tokenizer, hands: Iterable[str], num_bins: int = NUM_BINS) -> SpecialIds:
    """Look the special tokens up in ``tokenizer``.

    Raises:
        TokenizerError: a token is missing (the tokenizer was not prepared with `add_special_tokens`).
    """
    def one(token: str) -> int:
        ids = tokenizer.convert_tokens_to_ids([token])
        if not ids or ids[0] is None or ids[0] == tokenizer.unk_token_id:
            raise TokenizerError(f"tokenizer has no special token {token}: prepare it with add_special_tokens()")
        return int(ids[0])

    bins = tuple(one(bin_token(i)) for i in range(num_bins))
    if tokenizer.eos_token_id is None:
        raise TokenizerError("tokenizer has no eos token")
    return SpecialIds(
        point_cloud=one(POINT_CLOUD_TOKEN), bins=bins, hands={h: one(hand_token(h)) for h in sorted(hands)},
        scales=tuple(one(f"<scale_{k}>") for k in range(NUM_SCALE_BINS)), eos=int(tokenizer.eos_token_id),
        pad=int(tokenizer.pad_token_id if tokenizer.pad_token_id is not None else tokenizer.eos_token_id),
        bos=tokenizer.bos_token_id, _bin_index={tid: i for i, tid in enumerate(bins)})


# ----------------------------------------------------------------------------- conversations -> ids


def _text_ids(tokenizer, text: str) -> list[int]:
    return list(tokenizer(text, add_special_tokens=False)["input_ids"]) if text else []


def _human_ids(tokenizer, ids: SpecialIds, text: str, scale: str, first: bool) -> list[int]:
    """``USER: <point_cloud><scale_k>\n...\n`` (the point and scale tokens only in the first turn)."""
    if POINT_CLOUD_TOKEN in text:
        if not first or text.count(POINT_CLOUD_TOKEN) != 1:
            raise TokenizerError("the point cloud token belongs once, in the first human turn")
        before, after = text.split(POINT_CLOUD_TOKEN)
        head = f"{USER} {before.strip()}" if before.strip() else USER
        out = _text_ids(tokenizer, head) + [ids.point_cloud] + _text_ids(tokenizer, scale)
        return out + _text_ids(tokenizer, after.rstrip() + "\n")
    if first:
        raise TokenizerError("the first human turn must contain the point cloud token")
    return _text_ids(tokenizer, f"{USER} {text.strip()}\n")


def _answer_ids(tokenizer, ids: SpecialIds, text: str, grasp_bins: list[np.ndarray]) -> list[int]:
    """Assistant text (after ``ASSISTANT:``, with its leading space) with each GRASP_PLACEHOLDER
    replaced by the next grasp's bin tokens, then eos."""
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
    tokens, then eos. Call it with the ids generated so far; returns the allowed ids (list)."""

    ids: SpecialIds
    num_values: Mapping[str, int]
    hands: tuple[str, ...]
    text_ids: tuple[int, ...]
    max_text: int = 24

    def __call__(self, generated: Sequence[int]) -> list[int]:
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
    special = set(tokenizer.all_special_ids) | set(ids.bins) | set(ids.hands.values()) | set(ids.scales) | {ids.point_cloud}
    text_ids = tuple(t for t in range(len(tokenizer)) if t not in special)
    return GraspConstraint(ids, {h: codec.num_values(h) for h in hands}, hands, text_ids, max_text)


def parse_answer(generated: Sequence[int], ids: SpecialIds, codec: GraspCodec) -> tuple[str, np.ndarray]:
    """``(hand, bins)`` of the first complete grasp in generated ids.

    Raises:
        TokenizerError: no hand token, or fewer bins after it than the hand needs.
    """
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


def save_codec(codec: GraspCodec) -> str:
    """JSON text of a codec (stored next to a model)."""
    return json.dumps(codec.to_json(), indent=1)
