"""Instruction conversations for the language front end: an offline, deterministic template grammar.

Each grasp record becomes several LLaVA-style conversations (single_round, multi_round_mix,
multi_round_grasp, caption) whose instructions come at three levels: low (object + hand), mid (+ the
part) and high (+ per-finger contacts). A fixed hash holds out ~20 % of the templates of every kind
for testing unseen phrasing. Format and protocol: docs/conversations.md.
"""

from __future__ import annotations

import hashlib
import math
import re
import string
from dataclasses import dataclass
from itertools import cycle, islice
from typing import Any, Mapping, Sequence

import numpy as np

from graspopt.annotate import (
    GraspAnnotation, annotate, category_phrases, finger_phrases, hand_phrases, join_words, number_word,
    part_phrases)
from graspopt.tokens import GRASP_PLACEHOLDER, POINT_CLOUD_TOKEN, hand_token

LEVELS = ("low", "mid", "high")
CONVERSATION_TYPES = ("single_round", "multi_round_mix", "multi_round_grasp", "caption")
OBJECT_KINDS = ("category", "parts", "size", "caption")  # questions about the object itself
HELDOUT_FRACTION = 0.2
# After one single_round per supported level, a grasp's remaining conversations follow this cycle.
FOLLOWING_TYPES = ("multi_round_mix", "multi_round_grasp", "caption", "multi_round_mix", "single_round",
                   "multi_round_grasp", "single_round", "multi_round_mix")

# ----------------------------------------------------------------------------- templates (data)
# Slots: {hand} {obj} {verb} {verbing} {part}; high level: {contacts} (noun phrase, after "with" or a
# colon), {placement} (after "placing"/"put"), {contact_clause} (a full clause).
_TEMPLATE_TEXTS: dict[str, tuple[str, ...]] = {
    "low": (
        "How should {hand} {verb} {obj}?", "How can {hand} {verb} {obj}?", "How do you {verb} {obj} using {hand}?",
        "How would you {verb} {obj} with {hand}?", "Use {hand} to {verb} {obj}.",
        "Please use {hand} to {verb} {obj}.", "{verb} {obj} with {hand}.", "Could you {verb} {obj} with {hand}?",
        "Can you show me how {hand} would {verb} {obj}?", "Show a grasp of {obj} for {hand}.",
        "Generate a grasp for {hand} on {obj}.", "What is a good way for {hand} to {verb} {obj}?",
        "I need {hand} to {verb} {obj}. How should it do that?", "Demonstrate how {hand} can {verb} {obj}.",
        "With {hand}, {verb} {obj}.", "Would you {verb} {obj} using {hand}, please?",
        "Predict a grasp pose of {hand} for {obj}.", "What pose should {hand} take to {verb} {obj}?",
        "Find a stable grasp on {obj} for {hand}.", "{hand} should {verb} {obj}. Show the grasp.",
        "Here is {obj}. What grasp should {hand} use?", "Help {hand} {verb} {obj}.",
        "Kindly {verb} {obj} with {hand}.", "Tell me how to {verb} {obj} with {hand}.",
        "Which hand pose lets {hand} {verb} {obj}?", "I want to {verb} {obj}; how should {hand} be posed?",
        "Using {hand}, how do I {verb} {obj}?", "How is {obj} best grasped by {hand}?", "Let {hand} {verb} {obj}.",
        "Could {hand} {verb} {obj}? Show me how.", "Your task: {verb} {obj} with {hand}.",
        "Grasp request: {hand}, {obj}.", "Position {hand} to {verb} {obj}.",
        "Please show a way of {verbing} {obj} with {hand}.", "What would {verbing} {obj} with {hand} look like?",
        "{hand} needs to {verb} {obj}. What is the grasp?", "I'd like {hand} to {verb} {obj}, please.",
        "Is there a way for {hand} to {verb} {obj}? Please show it.",
    ),
    "mid": (
        "How should {hand} {verb} {obj} by its {part}?", "How can {hand} {verb} {obj} by the {part}?",
        "How do you {verb} the {part} of {obj} using {hand}?", "Use {hand} to {verb} {obj} by its {part}.",
        "Please use {hand} to {verb} {obj} at the {part}.", "{verb} {obj} by the {part} with {hand}.",
        "Could you {verb} {obj} by its {part} using {hand}?", "Show how {hand} would {verb} {obj} at its {part}.",
        "Generate a grasp for {hand} on the {part} of {obj}.",
        "What is a good way for {hand} to {verb} {obj} by the {part}?",
        "I need {hand} to hold the {part} of {obj}. How should it do that?",
        "Demonstrate how {hand} can {verb} {obj} by its {part}.", "With {hand}, {verb} {obj} by the {part}.",
        "Would you {verb} the {part} of {obj} with {hand}, please?",
        "Predict a grasp pose of {hand} on the {part} of {obj}.",
        "Find a stable grasp on the {part} of {obj} for {hand}.",
        "{hand} should {verb} {obj} by the {part}. Show the grasp.",
        "Here is {obj}. What grasp should {hand} use on its {part}?", "Kindly {verb} {obj} by its {part} with {hand}.",
        "Tell me how to {verb} {obj} at its {part} with {hand}.", "Using {hand}, how do I {verb} {obj} by the {part}?",
        "Let {hand} {verb} {obj} by its {part}.", "Your task: {verb} {obj} by the {part} with {hand}.",
        "Grasp request: {hand}, {obj}, part: {part}.", "Position {hand} on the {part} of {obj}.",
        "Please show a way of {verbing} {obj} by its {part} with {hand}.",
        "Touching only the {part}, {verb} {obj} with {hand}.",
        "Make {hand} {verb} {obj}, keeping its fingers on the {part}.",
        "The {part} of {obj} is where {hand} should hold it. How?",
        "Focus on the {part}: how should {hand} {verb} {obj}?", "I'd like {hand} to {verb} {obj} by the {part}, please.",
        "Can {hand} {verb} {obj} by holding the {part}? Show me.", "Aim for the {part}: {verb} {obj} with {hand}.",
        "How is {obj} grasped at the {part} by {hand}?", "Grip {obj} on its {part} using {hand}.",
        "What grasp lets {hand} {verb} {obj} by its {part}?",
        "Is there a way for {hand} to {verb} {obj} by the {part}? Please show it.",
        "Bring {hand} to the {part} of {obj} and close the grasp there.",
    ),
    "high": (
        "How should {hand} {verb} {obj} with {contacts}?", "{verb} {obj} with {hand}: {contacts}.",
        "Use {hand} to {verb} {obj} so that {contact_clause}.", "Show how {hand} can {verb} {obj} with {contacts}.",
        "Grasp {obj} using {hand}, with {contacts}.", "Please {verb} {obj} with {hand}, placing {placement}.",
        "Could you {verb} {obj} with {hand} so that {contact_clause}?",
        "Generate a grasp for {hand} on {obj}: {contacts}.", "What grasp of {hand} on {obj} has {contacts}?",
        "I want {hand} to {verb} {obj} with {contacts}. How?", "Put {placement}, then {verb} {obj} with {hand}.",
        "Predict the pose of {hand} {verbing} {obj} where {contact_clause}.",
        "Contact plan for {hand} on {obj}: {contacts}. Give the grasp.", "{hand} should {verb} {obj}, with {contacts}.",
        "Using {hand}, {verb} {obj} so that {contact_clause}.", "Kindly have {hand} {verb} {obj} with {contacts}.",
        "Let {hand} {verb} {obj}; {contact_clause}.", "Show a grasp of {obj} by {hand} in which {contact_clause}.",
        "Form a grasp on {obj} with {hand}, placing {placement}.",
        "How would {hand} {verb} {obj} if {contact_clause}?", "Please position {hand} on {obj} with {contacts}.",
        "Your task: {verb} {obj} with {hand}, {contacts}.", "Make {hand} {verb} {obj} by placing {placement}.",
        "Finger contacts for {hand} on {obj}: {contacts}. What is the grasp?",
        "Tell me the grasp of {hand} for {obj} in which {contact_clause}.",
        "Can {hand} {verb} {obj} with {contacts}? Show me.", "Describe a grasp of {obj} by {hand} with {contacts}.",
        "With {hand}, {verb} {obj}: {contacts}.", "I'd like {hand} to {verb} {obj}, placing {placement}.",
        "{verb} {obj} using {hand} such that {contact_clause}.", "Grasp request: {hand}, {obj}; contacts: {contacts}.",
        "Is there a grasp of {obj} for {hand} in which {contact_clause}? Please show it.",
        "Show the best pose of {hand} to {verb} {obj}, with {contacts}.",
        "Have {hand} {verb} {obj}, where {contact_clause}.", "Place {placement} to {verb} {obj} with {hand}.",
        "How do you {verb} {obj} with {hand} so that {contact_clause}?",
        "Which pose of {hand} holds {obj} with {contacts}?", "Hold {obj} with {hand}, keeping {placement}.",
        "Arrange {hand} on {obj} so that {contact_clause}.",
    ),
    "category": (
        "What is this object?", "What kind of object is this?", "Can you identify this object?",
        "What am I looking at?", "Name this object.", "Which object does this point cloud show?",
        "What is shown here?", "Tell me what this is.",
    ),
    "parts": (
        "What parts does this object have?", "Which parts can you see on this object?",
        "Name the parts of this object.", "What is this object made of, part by part?",
        "List the parts of the object.", "Break this object down into its parts.",
        "Which components does this object consist of?", "What are the object's parts?",
    ),
    "size": (
        "How big is this object?", "What are the dimensions of this object?", "Roughly how large is it?",
        "Give me the approximate size of the object.", "How long, wide and tall is this object?",
        "Estimate the size of this object in centimetres.",
    ),
    "caption": (
        "Describe this object.", "Give a short description of this object.",
        "What can you tell me about this object?", "Caption this point cloud.", "Briefly describe what you see.",
        "Describe the object, its parts and its size.", "Write a caption for this object.",
        "Summarize this object in one sentence.", "What is this, and what does it consist of?",
        "Tell me about the object in front of you.",
    ),
}
# Answers are not split: only the human side's phrasing is held out.
_OBJECT_ANSWERS: dict[str, tuple[str, ...]] = {
    "category": ("It is {a_cat}.", "This is {a_cat}.", "{A_cat}."),
    "parts": ("It has {parts_a}.", "Its parts are {parts_the}.", "The {cat} consists of {parts_the}."),
    "size": ("It is about {L} cm long, {W} cm wide and {H} cm tall.",
             "Roughly {L} x {W} x {H} cm (length x width x height)."),
    "caption": ("This is {a_cat}, about {L} cm long, {W} cm wide and {H} cm tall; its parts are {parts_the}.",
                "{A_cat} with {parts_a}, roughly {L} x {W} x {H} cm (length x width x height).",
                "It is {a_cat}. It has {parts_a} and measures about {L} by {W} by {H} cm.",
                "The point cloud shows {a_cat} of about {L} x {W} x {H} cm, made of {parts_the}."),
}
_GRASP_ANSWERS = ("{token} {grasp}", "Sure. {token} {grasp}", "Here is the grasp: {token} {grasp}",
                  "Here is a grasp for {hand}: {token} {grasp}", "This pose works for {hand}: {token} {grasp}",
                  "One way for {hand} to do it: {token} {grasp}")
_FOLLOW_UPS = ("", "Next, ", "Now, ", "And now, ", "Also, ", "Then ")
VERBS = (("grasp", "grasping"), ("grab", "grabbing"), ("pick up", "picking up"), ("hold", "holding"),
         ("take", "taking"), ("lift", "lifting"), ("seize", "seizing"), ("get hold of", "getting hold of"),
         ("take hold of", "taking hold of"), ("grip", "gripping"), ("clasp", "clasping"))
PLURAL_PARTS = frozenset({"pages", "bristles"})  # take no article ("the pages", "pages")
_REQUIRED = {"low": {"hand", "obj"}, "mid": {"hand", "obj", "part"}, "high": {"hand", "obj"}}
_CONTACT_SLOTS = {"contacts", "placement", "contact_clause"}


@dataclass(frozen=True)
class Template:
    """One human-turn phrasing. `template_id` = kind + 8 hex digits of the text's hash (stable)."""

    template_id: str
    kind: str
    text: str
    heldout: bool

    @property
    def slots(self) -> frozenset[str]:
        return frozenset(name for _, name, _, _ in string.Formatter().parse(self.text) if name)


def _digest(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def _check_slots(kind: str, text: str, slots: frozenset[str]) -> None:
    if kind in OBJECT_KINDS:
        if slots:
            raise ValueError(f"object question {text!r} must not have slots, has {sorted(slots)}")
        return
    missing = _REQUIRED[kind] - slots
    contact = slots & _CONTACT_SLOTS
    if missing or (kind == "high") != bool(contact) or (kind == "low" and "part" in slots):
        raise ValueError(f"{kind} template {text!r}: slots {sorted(slots)} do not fit the level")


def _build_templates() -> dict[str, tuple[Template, ...]]:
    """Every kind's templates; the ceil(20 %) with the smallest hash of ("heldout", text) are held out."""
    templates = {}
    for kind, texts in _TEMPLATE_TEXTS.items():
        if len(set(texts)) != len(texts):
            raise ValueError(f"duplicate {kind} templates")
        ranked = sorted(texts, key=lambda t: _digest(f"heldout:{t}"))
        heldout = set(ranked[: math.ceil(HELDOUT_FRACTION * len(texts))])
        templates[kind] = tuple(Template(f"{kind}-{_digest(t)[:8]}", kind, t, t in heldout) for t in texts)
        for template in templates[kind]:
            _check_slots(kind, template.text, template.slots)
    return templates


TEMPLATES: dict[str, tuple[Template, ...]] = _build_templates()


def template_inventory() -> dict[str, dict[str, int]]:
    """kind (the three levels, then the object questions) -> {"train": n, "heldout": n}."""
    return {kind: {"train": sum(not t.heldout for t in items), "heldout": sum(t.heldout for t in items)}
            for kind, items in TEMPLATES.items()}


def supported_levels(annotation: GraspAnnotation) -> tuple[str, ...]:
    """low always; mid once something touches a part; high for finger contacts of a hand that is not a
    two-pad gripper (whose two symmetric pads carry no finger-level information)."""
    levels = ["low"]
    if annotation.fingers_by_part:
        levels.append("mid")
    if annotation.num_fingers > 0 and not annotation.two_pad:
        levels.append("high")
    return tuple(levels)


# ----------------------------------------------------------------------------- rendering


def _pick(rng: np.random.Generator, options: Sequence[Any]) -> Any:
    return options[int(rng.integers(len(options)))]


def _groups(annotation: GraspAnnotation, info: Mapping[str, Any], rng) -> list[tuple[str, list[str]]]:
    """(part words, [finger words]) per contacted part, one synonym drawn per part and per finger."""
    parts = tuple(info["part_names"])
    return [(_pick(rng, part_phrases(part, parts, info["category"])),
             [_pick(rng, finger_phrases(f, two_pad=annotation.two_pad)) for f in fingers])
            for part, fingers in annotation.fingers_by_part.items()]


def _fingers(words: list[str], determiner: str = "the") -> str:
    """ "the thumb and index finger"; a numbered label takes no article ("finger 1 and second finger")."""
    listed = join_words(words)
    return listed if re.match(r"finger \d", words[0]) else f"{determiner} {listed}"


def _agree(fingers: list[str], singular: str, plural: str) -> str:
    return plural if len(fingers) > 1 else singular


def _contact_noun_phrase(groups, rng) -> str:
    style = int(rng.integers(4))
    if style == 0:
        return join_words([f"{_fingers(f)} on the {p}" for p, f in groups])
    if style == 1:
        head = [f"the {groups[0][0]} held by {_fingers(groups[0][1])}"]
        return join_words(head + [f"the {p} by {_fingers(f)}" for p, f in groups[1:]])
    if style == 2:
        return ", ".join(f"{finger} on {part}" for part, fingers in groups for finger in fingers)
    if len(groups) == 1 and len(groups[0][1]) > 1:
        part, fingers = groups[0]
        return f"{number_word(len(fingers))} fingers on the {part} ({join_words(fingers)})"
    return join_words([f"{_fingers(f)} on the {p}" for p, f in groups])


def _placement(groups, rng) -> str:
    determiner = _pick(rng, ("the", "your"))
    return join_words([f"{_fingers(f, determiner)} on the {p}" for p, f in groups])


def _contact_clause(groups, rng) -> str:
    style = int(rng.integers(4))
    if style == 0:
        return join_words([f"{_fingers(f)} {_agree(f, 'touches', 'touch')} the {p}" for p, f in groups])
    if style == 1:
        return join_words([f"{_fingers(f)} {_agree(f, 'rests', 'rest')} on the {p}" for p, f in groups])
    if style == 2:
        head = [f"the {groups[0][0]} is held by {_fingers(groups[0][1])}"]
        return join_words(head + [f"the {p} by {_fingers(f)}" for p, f in groups[1:]])
    return join_words([f"{_fingers([finger])} contacts the {part}" for part, fingers in groups for finger in fingers])


def _sentence(text: str) -> str:
    return text[:1].upper() + text[1:]


def _follow_up(text: str, rng) -> str:
    """Prefix a later turn with a connective ("Next, how should ..."), keeping "I" upper case."""
    prefix = _pick(rng, _FOLLOW_UPS)
    if not prefix:
        return text
    first_word = text.split(" ", 1)[0]
    body = text if first_word in ("I", "I'd") else text[:1].lower() + text[1:]
    return prefix + body


def render_instruction(template: Template, annotation: GraspAnnotation, info: Mapping[str, Any], rng) -> str:
    """Fill a low/mid/high template for one grasp (synonyms drawn with `rng`)."""
    slots, words = template.slots, {}
    verb, verbing = _pick(rng, VERBS)
    words.update(verb=verb, verbing=verbing, hand=_pick(rng, hand_phrases(annotation.hand)),
                 obj=f"{_pick(rng, ('the', 'this'))} {_pick(rng, category_phrases(info['category']))}")
    if slots & ({"part"} | _CONTACT_SLOTS):
        groups = _groups(annotation, info, rng)
        words["part"] = join_words([part for part, _ in groups])
        if "contacts" in slots:
            words["contacts"] = _contact_noun_phrase(groups, rng)
        if "placement" in slots:
            words["placement"] = _placement(groups, rng)
        if "contact_clause" in slots:
            words["contact_clause"] = _contact_clause(groups, rng)
    return _sentence(template.text.format_map(words))


def grasp_answer(hand: str, rng) -> str:
    """The assistant's grasp turn: an optional lead-in, the hand token and one GRASP_PLACEHOLDER."""
    answer = _pick(rng, _GRASP_ANSWERS).format(token=hand_token(hand), grasp=GRASP_PLACEHOLDER,
                                              hand=hand_phrases(hand)[0])
    return _sentence(answer)


def _with_article(noun: str) -> str:
    return noun if noun in PLURAL_PARTS else f"{'an' if noun[:1] in 'aeiou' else 'a'} {noun}"


def object_answer(kind: str, info: Mapping[str, Any], rng) -> str:
    """Answer a category / parts / size / caption question from the object's info (canonical words)."""
    category = category_phrases(info["category"])[0]
    parts = [part_phrases(p)[0] for p in info["part_names"]]
    extent_cm = [max(1, math.floor(100 * float(x) + 0.5)) for x in info["extent_m"]]  # half up, >= 1 cm
    length, width = max(extent_cm[:2]), min(extent_cm[:2])
    a_cat = _with_article(category)
    return _pick(rng, _OBJECT_ANSWERS[kind]).format(
        cat=category, a_cat=a_cat, A_cat=_sentence(a_cat), L=length, W=width, H=extent_cm[2],
        parts_a=join_words([_with_article(p) for p in parts]),
        parts_the=join_words([f"the {p}" for p in parts]))


# ----------------------------------------------------------------------------- conversations


@dataclass
class _Grasp:
    """A record ready for the grammar."""

    record_id: str
    hand: str
    object_id: str
    annotation: GraspAnnotation
    levels: tuple[str, ...]


@dataclass
class _Dialogue:
    """One conversation being written (with the record's rng and its template pool)."""

    rng: np.random.Generator
    pool: Mapping[str, Sequence[Template]]
    used: set
    turns: list
    template_ids: list

    def template(self, kind: str) -> Template:
        """A template of `kind`, preferring ones this record has not used yet."""
        options = [t for t in self.pool[kind] if t.template_id not in self.used] or list(self.pool[kind])
        chosen = _pick(self.rng, options)
        self.used.add(chosen.template_id)
        self.template_ids.append(chosen.template_id)
        return chosen

    def ask(self, text: str, answer: str) -> None:
        if not self.turns:
            text = f"{POINT_CLOUD_TOKEN}\n{text}"
        self.turns += [{"from": "human", "value": text}, {"from": "gpt", "value": answer}]

    def ask_grasp(self, grasp: _Grasp, level: str, info: Mapping[str, Any]) -> None:
        text = render_instruction(self.template(level), grasp.annotation, info, self.rng)
        self.ask(_follow_up(text, self.rng) if self.turns else text, grasp_answer(grasp.hand, self.rng))

    def ask_object(self, kind: str, info: Mapping[str, Any]) -> None:
        self.ask(self.template(kind).text, object_answer(kind, info, self.rng))


def _stable_int(*parts: Any) -> int:
    return int.from_bytes(hashlib.sha256(":".join(map(str, parts)).encode()).digest()[:8], "little")


def _object_id(record: Mapping[str, Any]) -> str:
    ref = record["object"]
    return ref if isinstance(ref, str) else str(ref.get("id") or ref.get("path"))


def _prepare(record: Mapping[str, Any], objects_info, hand_fingers) -> _Grasp:
    record_id, object_id = record.get("id"), _object_id(record)
    if not record_id:
        raise ValueError(f"a grasp on {object_id} has no 'id'; conversations need stable record ids")
    if object_id not in objects_info:
        raise KeyError(f"record {record_id}: object {object_id!r} is missing from objects_info")
    info = objects_info[object_id]
    annotation = annotate(record, info["category"], hand_fingers=tuple(hand_fingers[record["hand"]]))
    unknown = set(annotation.fingers_by_part) - set(info["part_names"])
    if unknown:
        raise ValueError(f"record {record_id} touches parts {sorted(unknown)} that {object_id} does not have "
                         f"(its parts: {list(info['part_names'])})")
    return _Grasp(str(record_id), str(record["hand"]), object_id, annotation, supported_levels(annotation))


def _partners(grasp: _Grasp, same_object: list[_Grasp], seed: int, count: int) -> list[_Grasp]:
    """Other grasps of the object, other hands first, ranked by a hash of (seed, both ids)."""
    others = [g for g in same_object if g.record_id != grasp.record_id]
    others.sort(key=lambda g: (g.hand == grasp.hand, _stable_int(seed, grasp.record_id, g.record_id)))
    return others[:count]


def _conversation(kind: str, level: str | None, grasp: _Grasp, dialogue: _Dialogue, info, partners) -> dict:
    """Write one conversation of type `kind` into `dialogue`; returns its metadata."""
    rng, grasps = dialogue.rng, [grasp]
    if kind == "multi_round_grasp" and not partners:
        kind = "multi_round_mix"  # the object has a single grasp; said so in the "type" field
    level = level or _pick(rng, grasp.levels)
    levels = [level]
    if kind == "caption":
        dialogue.ask_object("caption", info)
        grasps, levels = [], []
    elif kind == "single_round":
        dialogue.ask_grasp(grasp, level, info)
    elif kind == "multi_round_mix":
        dialogue.ask_object(_pick(rng, OBJECT_KINDS), info)
        dialogue.ask_grasp(grasp, level, info)
    else:
        grasps += partners[: 1 + int(rng.integers(len(partners[:2])))]
        levels += [_pick(rng, g.levels) for g in grasps[1:]]
        for g, g_level in zip(grasps, levels):
            dialogue.ask_grasp(g, g_level, info)
    hands = [g.hand for g in grasps]
    return {"type": kind, "level": levels[0] if levels else None, "levels": levels,
            "hand": (hands if kind == "multi_round_grasp" else hands[0]) if hands else None,
            "grasp_ids": [g.record_id for g in grasps]}


def make_conversations(records: list[dict], objects_info: Mapping[str, Mapping[str, Any]], *, seed: int,
                       split: str, per_grasp: int = 8, phrasing: str = "seen",
                       hand_fingers: Mapping[str, Sequence[str]] | None = None) -> list[dict]:
    """Conversations for every grasp record, `per_grasp` each.

    A grasp gets one single_round per level it supports (low, mid, high; no high for two-pad
    grippers), then conversations following `FOLLOWING_TYPES`. Everything drawn for a record uses
    default_rng(hash(seed, record id)), so adding records leaves other records' conversations alone
    (except which partner grasps a multi_round_grasp picks, ranked by a hash too).

    Args:
        records: grasp records as JSON dicts (docs/grasp_record.md); each needs an `id`.
        objects_info: object id -> {"category", "part_names", "extent_m" (3,) metres}.
        seed: base seed.
        split: "train" (never a held-out template) or "test".
        per_grasp: conversations per record.
        phrasing: "seen" (train templates) or "heldout" (held-out templates only; test split only).
        hand_fingers: hand -> finger names; default: each hand's spec in the registry.

    Returns:
        LLaVA-style dicts (docs/conversations.md), grouped by record in input order.
    """
    if split not in ("train", "test") or phrasing not in ("seen", "heldout"):
        raise ValueError(f"split must be 'train' or 'test' and phrasing 'seen' or 'heldout'; "
                         f"got {split!r}, {phrasing!r}")
    if split == "train" and phrasing == "heldout":
        raise ValueError("held-out phrasing is for the test split only")
    if per_grasp < 1:
        raise ValueError(f"per_grasp must be at least 1, got {per_grasp}")
    if hand_fingers is None:
        from graspopt.hands import load_hand_spec

        hand_fingers = {hand: tuple(load_hand_spec(hand).fingers) for hand in {str(r["hand"]) for r in records}}
    heldout = phrasing == "heldout"
    pool = {kind: tuple(t for t in items if t.heldout == heldout) for kind, items in TEMPLATES.items()}
    grasps = [_prepare(record, objects_info, hand_fingers) for record in records]
    by_object: dict[str, list[_Grasp]] = {}
    for grasp in grasps:
        by_object.setdefault(grasp.object_id, []).append(grasp)
    conversations = []
    for grasp in grasps:
        rng = np.random.default_rng(_stable_int(seed, grasp.record_id))
        info, used = objects_info[grasp.object_id], set()
        partners = _partners(grasp, by_object[grasp.object_id], seed, 2)
        schedule = [("single_round", level) for level in grasp.levels]
        schedule += [(kind, None) for kind in islice(cycle(FOLLOWING_TYPES), per_grasp)]
        for index, (kind, level) in enumerate(schedule[:per_grasp]):
            dialogue = _Dialogue(rng, pool, used, [], [])
            meta = _conversation(kind, level, grasp, dialogue, info, partners)
            conversations.append({"id": f"{grasp.record_id}-{index:02d}", "type": meta["type"],
                                  "level": meta["level"], "levels": meta["levels"], "object_id": grasp.object_id,
                                  "hand": meta["hand"], "grasp_ids": meta["grasp_ids"],
                                  "template_ids": dialogue.template_ids, "heldout_phrasing": heldout,
                                  "conversations": dialogue.turns})
    return conversations
