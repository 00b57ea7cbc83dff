"""Read a grasp instruction back: which hand, which object part, which finger on which part.

`parse_instruction` is the inverse of the template grammar in `graspopt.conversation`, built from
the same lexicon (`graspopt.annotate`): every hand, finger, part and category phrase becomes a
whole-word regex, so a new hand, part or synonym needs no change here. No torch import.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Iterator, Mapping, Sequence

from graspopt.annotate import (
    FINGER_SYNONYMS, PAD_WORDS, PALM, category_phrases, finger_phrases, finger_sort_key, hand_phrases,
    part_phrases)

_DETERMINERS = ("the", "a", "an", "this", "that", "these", "those", "its", "it", "your", "my", "our",
                "their", "his", "her")
_HAND_NOUNS = ("hand", "gripper")  # "the Franka gripper" may also be said "the Franka"
# Words between a finger group and the next part that tie the group to that part ("thumb on the
# handle", "the thumb touches the rim") ...
_FORWARD_CUES = frozenset({"on", "onto", "upon", "at", "against", "touch", "touches", "touching", "rest",
                           "rests", "resting", "contact", "contacts", "contacting", "hold", "holds",
                           "holding", "grasp", "grasps", "grasping", "press", "presses", "pressing"})
# ... and words between a part and the next finger group that tie them ("the handle held by the
# thumb", "by its handle with thumb and index finger", "on the handle (thumb, index finger)").
_BACKWARD_CUES = frozenset({"by", "with", "using", "(", ":"})
_NEVER = re.compile(r"(?!x)x")


class InstructionError(ValueError):
    """The instruction contradicts itself or the hand (two hands, a finger the hand lacks, ...)."""


@dataclass(frozen=True)
class ParsedInstruction:
    """What an instruction asks for.

    Attributes:
        hand: the hand named (registry name), or None.
        part: the object part named (canonical name; the first one when several are named), or None.
        contacts: finger -> part, for the fingers the instruction places on a part (canonical
            finger order); fingers are the hand's spec names (or "palm").
        parts_mentioned: every part named, canonical names, in text order, without repeats.
        level: "high" with contacts, else "mid" with a part, else "low".
    """

    hand: str | None
    part: str | None
    contacts: dict[str, str]
    parts_mentioned: tuple[str, ...]
    level: str


@dataclass(frozen=True)
class _Mention:
    """A lexicon phrase found in the normalised text, and what it stands for."""

    start: int
    end: int
    phrase: str
    value: Any
    kind: str  # what the lexicon it came from names: "hand", "finger", "part" or "category"


# ----------------------------------------------------------------------------- phrases -> regexes


def normalize(text: str) -> str:
    """Lower case; hyphens and underscores become spaces; punctuation that links words (, ; : ( ) . ! ?)
    stays as separate tokens; other symbols go; "finger2" -> "finger 2"; single spaces."""
    text = re.sub(r"[-_]", " ", text.lower())
    text = re.sub(r"([a-z])(\d)", r"\1 \2", text)
    text = re.sub(r"([,;:().!?])", r" \1 ", text)
    return " ".join(re.sub(r"[^a-z0-9,;:().!?]+", " ", text).split())


def _phrase_pattern(phrase: str, plural: bool) -> str:
    words = [re.escape(w) for w in phrase.split()]
    if plural and phrase[-1:].isalpha():
        words[-1] += "(?:e?s)?"
    return r"\s+".join(words)


@dataclass(frozen=True)
class _Lexicon:
    """Normalised phrase -> value, searched as one whole-word regex in which longer phrases win."""

    kind: str
    values: dict[str, Any]
    pattern: re.Pattern

    @classmethod
    def build(cls, kind: str, values: Mapping[str, Any], *, plural: bool = False,
              not_before: Sequence[str] = ()) -> "_Lexicon":
        """`plural`: also match the last word + "s"/"es"; `not_before`: words that must not follow
        (a part word followed by "the" is a verb: "grip the mug", "handle it")."""
        phrases = sorted(values, key=lambda p: (-len(p), p))
        if not phrases:
            return cls(kind, {}, _NEVER)
        guard = rf"(?!\s+(?:{'|'.join(not_before)})(?![a-z0-9]))" if not_before else ""
        alternatives = "|".join(f"(?P<p{i}>{_phrase_pattern(p, plural)})" for i, p in enumerate(phrases))
        pattern = re.compile(rf"(?<![a-z0-9])(?:{alternatives})(?![a-z0-9]){guard}")
        return cls(kind, {f"p{i}": (p, values[p]) for i, p in enumerate(phrases)}, pattern)

    def find(self, text: str) -> Iterator[_Mention]:
        for match in self.pattern.finditer(text):
            phrase, value = self.values[match.lastgroup]
            yield _Mention(match.start(), match.end(), phrase, value, self.kind)


def _hand_lexicon(hand_names: Sequence[str]) -> _Lexicon:
    """Every hand phrase without its determiner, and again without a trailing "hand"/"gripper"."""
    values = {}
    for name in hand_names:
        for phrase in map(normalize, hand_phrases(name)):
            bare = re.sub(r"^(?:the|a|an) ", "", phrase)
            values[bare] = name
            values.setdefault(re.sub(rf" (?:{'|'.join(_HAND_NOUNS)})$", "", bare), name)
    return _Lexicon.build("hand", values)


def _finger_table(hands: Mapping[str, Any]) -> dict[str, dict[str, str]]:
    """Finger phrase -> {hand: finger}. The anthropomorphic names are known even for hands that lack
    them (so "little finger" on an Allegro is an error, not an unknown word); every hand has a palm."""
    table: dict[str, dict[str, str]] = {normalize(p): {} for phrases in FINGER_SYNONYMS.values() for p in phrases}
    for name, spec in hands.items():
        two_pad = len(spec.fingers) == 2
        for finger in (*spec.fingers, PALM):
            for phrase in finger_phrases(finger, two_pad=two_pad):
                table.setdefault(normalize(phrase), {})[name] = finger
    return table


def _share_finger_nouns(text: str, phrases: Sequence[str]) -> str:
    """Spell out a shared trailing noun: "index and middle fingers" -> "index finger and middle fingers",
    "left and right pads" -> "left pad and right pads" (nouns: `PAD_WORDS`; text normalised)."""
    bares = sorted({p.rsplit(" ", 1)[0] for p in phrases if " " in p and p.rsplit(" ", 1)[1] in PAD_WORDS},
                   key=lambda b: (-len(b), b))
    if not bares:
        return text
    bare = "|".join(map(re.escape, bares))
    separator = r"(?:\s+,\s+(?:(?:and|or)\s+)?|\s+(?:and|or)\s+)(?:(?:the|your)\s+)?"
    nouns = "|".join(PAD_WORDS)
    listed = re.compile(rf"(?<![a-z0-9])((?:(?:{bare}){separator})+)(?:{bare})\s+({nouns})(?:e?s)?(?![a-z0-9])")

    def spell_out(match: re.Match) -> str:
        noun, head = match[2], match[1]
        head = re.sub(rf"(?<![a-z0-9])({bare})(?![a-z0-9])", rf"\1 {noun}", head)
        return head + match[0][len(match[1]):]

    return listed.sub(spell_out, text)


def _mask(text: str, mentions: Sequence[_Mention]) -> str:
    """Blank out the mentions' spans (keeping offsets) so that no later lexicon matches inside them."""
    for mention in mentions:
        text = text[: mention.start] + " " * (mention.end - mention.start) + text[mention.end:]
    return text


# ----------------------------------------------------------------------------- mentions -> meaning


def _named_hand(text: str, lexicon: _Lexicon) -> str | None:
    named = list(dict.fromkeys(m.value for m in lexicon.find(text)))
    if len(named) > 1:
        raise InstructionError(f"the instruction names two hands ({' and '.join(named)}); name one")
    return named[0] if named else None


def _linked(text: str, start: int, end: int, cues: frozenset[str]) -> bool:
    return bool(cues.intersection(text[start:end].split()))


def _finger_groups(mentions: Sequence[_Mention]) -> list[tuple[int, int]]:
    """(first, last + 1) index ranges of the runs of finger mentions between part mentions."""
    groups, start = [], None
    for index, mention in enumerate([*mentions, None]):
        is_finger = mention is not None and mention.kind == "finger"
        if is_finger and start is None:
            start = index
        elif not is_finger and start is not None:
            groups.append((start, index))
            start = None
    return groups


def _group_part(text: str, mentions: Sequence[_Mention], first: int, stop: int, parts: set[str]) -> str | None:
    """The part a finger group is placed on: the next part if a forward cue links them, else the
    previous part if a backward cue does, else the only part named, else None."""
    after = mentions[stop] if stop < len(mentions) else None
    before = mentions[first - 1] if first > 0 else None
    if after is not None and _linked(text, mentions[stop - 1].end, after.start, _FORWARD_CUES):
        return after.value
    if before is not None and _linked(text, before.end, mentions[first].start, _BACKWARD_CUES):
        return before.value
    return next(iter(parts)) if len(parts) == 1 else None


def _placements(text: str, mentions: Sequence[_Mention]) -> list[tuple[_Mention, str]]:
    """(finger mention, part) for every finger mention that can be tied to a part."""
    parts = {m.value for m in mentions if m.kind == "part"}
    placed = []
    for first, stop in _finger_groups(mentions):
        part = _group_part(text, mentions, first, stop, parts)
        if part is not None:
            placed += [(mention, part) for mention in mentions[first:stop]]
    return placed


def _resolve_finger(mention: _Mention, hand: str | None, hands: Mapping[str, Any]) -> str | None:
    """The finger a phrase names on `hand`; with no hand, the one finger name it has on any hand."""
    by_hand: dict[str, str] = mention.value
    if hand is None:
        names = set(by_hand.values())
        return names.pop() if len(names) == 1 else None
    if hand not in by_hand:
        raise InstructionError(f"the instruction names the {mention.phrase!r}, which the {hand} hand does not "
                               f"have; its fingers: {', '.join(hands[hand].fingers)}")
    return by_hand[hand]


def _contacts(placed, resolved: Mapping[int, str | None]) -> dict[str, str]:
    """finger -> part from the placed finger mentions (`resolved`: mention start -> finger, or None
    when unresolved; {} if any placed mention is)."""
    contacts: dict[str, str] = {}
    for mention, part in placed:
        finger = resolved[mention.start]
        if finger is None:
            return {}  # Assumes: with no hand named, one ambiguous finger makes the whole plan unreliable.
        if contacts.setdefault(finger, part) != part:
            raise InstructionError(f"the instruction puts the {finger} on both the {contacts[finger]} and the {part}")
    return {f: contacts[f] for f in sorted(contacts, key=finger_sort_key)}


def _object_lexicons(part_names: Sequence[str], category: str | None) -> tuple[_Lexicon, _Lexicon]:
    """(the category's nouns, the parts' nouns) of one object."""
    nouns = {normalize(p): category for p in category_phrases(category)} if category else {}
    parts = {normalize(phrase): part
             for part in part_names for phrase in part_phrases(part, part_names, category or "")}
    return (_Lexicon.build("category", nouns, plural=True),
            _Lexicon.build("part", parts, plural=True, not_before=_DETERMINERS))


def parse_instruction(text: str, *, hands: Mapping[str, Any], part_names: Sequence[str],
                      category: str | None) -> ParsedInstruction:
    """Parse a grasp instruction ("use the Allegro hand to grasp the mug by its handle with thumb and
    index finger") into hand, part and per-finger contacts.

    Matching is whole-word and ignores case, punctuation, hyphens, plurals and unknown words; where
    phrases overlap the longest wins ("loop handle" over "handle"). Fingers and the object's own
    category phrases are read first and hide their words from the parts ("cup with a handle" names a
    mug, not its handle; "left jaw" is a pad, not a wrench's jaw).

    Args:
        text: the instruction.
        hands: hand name -> HandSpec (`fingers` is read) of every hand the text may name.
        part_names: the object's part names.
        category: the object's category (category-specific part synonyms, e.g. "loop" for a mug's
            handle), or None.

    Returns:
        The parsed instruction.

    Raises:
        InstructionError: two different hands are named, a finger the named hand does not have is
            named, or one finger is placed on two parts.
    """
    text = normalize(text)
    hand = _named_hand(text, _hand_lexicon(list(hands)))
    finger_table = _finger_table(hands)
    text = _share_finger_nouns(text, list(finger_table))
    fingers = list(_Lexicon.build("finger", finger_table, plural=True).find(text))
    resolved = {mention.start: _resolve_finger(mention, hand, hands) for mention in fingers}  # raises first
    category_lexicon, part_lexicon = _object_lexicons(part_names, category)
    parts = list(part_lexicon.find(_mask(text, [*fingers, *category_lexicon.find(text)])))
    mentions = sorted([*fingers, *parts], key=lambda m: m.start)
    contacts = _contacts(_placements(text, mentions), resolved)
    parts_mentioned = tuple(dict.fromkeys(m.value for m in parts))
    part = parts_mentioned[0] if parts_mentioned else None
    level = "high" if contacts else "mid" if part else "low"
    return ParsedInstruction(hand, part, contacts, parts_mentioned, level)
