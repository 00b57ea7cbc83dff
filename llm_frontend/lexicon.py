"""The instruction parser's word tables: lexicon phrases as whole-word regexes, built once.

`llm_frontend.instruction.parse_instruction` reads text through these tables. Every hand, finger,
part and category phrase of the shared lexicon (`graspopt.annotate`) becomes one whole-word regex
in which longer phrases win. Compiling them costs milliseconds (hundreds of alternatives), more
than the parse itself, so they are cached: `hand_tables` per hand set (names and fingers, in the
order given), `object_lexicons` per (part names, category), `foreign_lexicons` once. Cached tables
are shared between calls: callers read them and never modify them. No torch import.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Iterator, Mapping, Sequence

from graspopt.annotate import (
    FINGER_SYNONYMS, PAD_WORDS, category_phrases, finger_phrases, hand_phrases, part_phrases)
from graspopt.record import PALM
from llm_frontend import vocabulary as vocab

DETERMINERS = ("the", "a", "an", "this", "that", "these", "those", "its", "it", "your", "my", "our",
               "their", "his", "her")
# Bare finger names that count as fingers when listed or placed ("thumb and index"), and their full phrase.
BARE_FINGERS = {"index": "index finger", "middle": "middle finger", "ring": "ring finger",
                "little": "little finger", "pointer": "pointer finger"}
_NEVER = re.compile(r"(?!x)x")
_TABLE_CACHE_SIZE = 32  # distinct hand sets / objects kept compiled


@dataclass(frozen=True)
class Mention:
    """A lexicon phrase found in the normalised text, and what it stands for."""

    start: int
    end: int
    phrase: str
    value: Any
    kind: str  # what the lexicon it came from names: "hand", "finger", "part" or "category"


def normalize(text: str) -> str:
    """Lower case; hyphens and underscores become spaces; "&" and "+" become "and"; punctuation that
    links words (, ; : ( ) . ! ?) stays as separate tokens; other symbols go; "finger2" -> "finger 2";
    single spaces."""
    text = re.sub(r"[&+]", " and ", re.sub(r"[-_]", " ", text.lower()))
    text = re.sub(r"([a-z])(\d)", r"\1 \2", text)
    text = re.sub(r"([,;:().!?])", r" \1 ", text)
    return " ".join(re.sub(r"[^a-z0-9,;:().!?]+", " ", text).split())


def phrase_pattern(phrase: str, plural: bool) -> str:
    """The regex of one normalised phrase: its words with any spacing between them, and with
    ``plural`` an optional "s"/"es" after the last word."""
    words = [re.escape(w) for w in phrase.split()]
    if plural and phrase[-1:].isalpha():
        words[-1] += "(?:e?s)?"
    return r"\s+".join(words)


@dataclass(frozen=True)
class Lexicon:
    """Normalised phrase -> value, searched as one whole-word regex in which longer phrases win."""

    kind: str
    values: dict[str, Any]
    pattern: re.Pattern

    @classmethod
    def build(cls, kind: str, values: Mapping[str, Any], *, plural: bool = False,
              not_before: Sequence[str] = ()) -> "Lexicon":
        """`plural`: also match the last word + "s"/"es"; `not_before`: words that must not follow
        (a part word followed by "the" is a verb: "grip the mug", "handle it")."""
        phrases = sorted(values, key=lambda p: (-len(p), p))
        if not phrases:
            return cls(kind, {}, _NEVER)
        guard = rf"(?!\s+(?:{'|'.join(not_before)})(?![a-z0-9]))" if not_before else ""
        alternatives = "|".join(f"(?P<p{i}>{phrase_pattern(p, plural)})" for i, p in enumerate(phrases))
        pattern = re.compile(rf"(?<![a-z0-9])(?:{alternatives})(?![a-z0-9]){guard}")
        return cls(kind, {f"p{i}": (p, values[p]) for i, p in enumerate(phrases)}, pattern)

    def find(self, text: str) -> Iterator[Mention]:
        for match in self.pattern.finditer(text):
            phrase, value = self.values[match.lastgroup]
            yield Mention(match.start(), match.end(), phrase, value, self.kind)


def mask(text: str, mentions: Sequence[Mention]) -> str:
    """Blank out the mentions' spans (keeping offsets) so that no later lexicon matches inside them."""
    for mention in mentions:
        text = text[: mention.start] + " " * (mention.end - mention.start) + text[mention.end:]
    return text


# ----------------------------------------------------------------------------- per hand set


@dataclass(frozen=True)
class HandTables:
    """The tables of one set of hands.

    Attributes:
        words: distinctive hand word -> hand (`vocabulary.hand_words`), for fused and misspelt hands.
        hands: hand phrases -> hand name.
        fingers: finger phrases -> {hand: finger} (`finger_table`), plural forms included.
        finger_phrases: every normalised finger phrase (the keys of the finger table).
        listed_nouns: "index and middle fingers" (a list sharing one trailing noun, `PAD_WORDS`),
            with group 1 the list's head and group 2 the noun; None if no phrase ends in such a noun.
        listed_bare: one bare name inside such a list's head (group 1).
        finger_elements: a full finger phrase (group "full") or a bare name (group "bare").
    """

    words: dict[str, str]
    hands: Lexicon
    fingers: Lexicon
    finger_phrases: tuple[str, ...]
    listed_nouns: re.Pattern | None
    listed_bare: re.Pattern | None
    finger_elements: re.Pattern


def hand_tables(hands: Mapping[str, Any]) -> HandTables:
    """The (cached) tables of ``hands`` (hand name -> spec; only ``fingers`` is read)."""
    return _hand_tables(tuple((str(name), tuple(spec.fingers)) for name, spec in hands.items()))


@lru_cache(maxsize=_TABLE_CACHE_SIZE)
def _hand_tables(fingers_by_hand: tuple[tuple[str, tuple[str, ...]], ...]) -> HandTables:
    names = [name for name, _ in fingers_by_hand]
    table = finger_table(dict(fingers_by_hand))
    phrases = tuple(table)
    listed, bare = _listed_noun_patterns(phrases)
    full = sorted(phrases, key=lambda p: (-len(p), p))
    elements = re.compile(rf"(?<![a-z0-9])(?:(?P<full>{'|'.join(phrase_pattern(p, True) for p in full)})"
                          rf"|(?P<bare>{'|'.join(BARE_FINGERS)}))(?![a-z0-9])")
    return HandTables(vocab.hand_words(names, normalize), hand_lexicon(names),
                      Lexicon.build("finger", table, plural=True), phrases, listed, bare, elements)


def hand_lexicon(hand_names: Sequence[str]) -> Lexicon:
    """Every hand phrase without its determiner, again without a trailing "hand"/"gripper", and each
    distinctive word of them alone ("Kinova")."""
    values = {}
    for name in hand_names:
        for phrase in map(normalize, hand_phrases(name)):
            bare = re.sub(r"^(?:the|a|an) ", "", phrase)
            values[bare] = name
            values.setdefault(re.sub(rf" (?:{'|'.join(vocab.HAND_NOUNS)})$", "", bare), name)
    for word, name in vocab.hand_words(hand_names, normalize).items():
        values.setdefault(word, name)
    return Lexicon.build("hand", values)


def finger_table(fingers_by_hand: Mapping[str, Sequence[str]]) -> dict[str, dict[str, str]]:
    """Finger phrase -> {hand: finger}. The anthropomorphic names are known even for hands that lack
    them (so "little finger" on an Allegro is an error, not an unknown word); every hand has a palm.
    Reader-only names (`vocabulary.READER_FINGER_SYNONYMS`: "pinkie", "first finger") come last."""
    table: dict[str, dict[str, str]] = {normalize(p): {} for phrases in FINGER_SYNONYMS.values() for p in phrases}
    for name, fingers in fingers_by_hand.items():
        two_pad = len(fingers) == 2
        for finger in (*fingers, PALM):
            for phrase in finger_phrases(finger, two_pad=two_pad):
                table.setdefault(normalize(phrase), {})[name] = finger
        for finger, phrases in vocab.READER_FINGER_SYNONYMS.items():
            for phrase in phrases:  # "first finger" is a numbered hand's finger_1, so only where free
                if finger in fingers:
                    table.setdefault(normalize(phrase), {}).setdefault(name, finger)
                else:
                    table.setdefault(normalize(phrase), {})
    return table


def _listed_noun_patterns(phrases: Sequence[str]) -> tuple[re.Pattern | None, re.Pattern | None]:
    """The `HandTables.listed_nouns` and `listed_bare` patterns of these finger phrases."""
    bares = sorted({p.rsplit(" ", 1)[0] for p in phrases if " " in p and p.rsplit(" ", 1)[1] in PAD_WORDS},
                   key=lambda b: (-len(b), b))
    if not bares:
        return None, None
    bare = "|".join(map(re.escape, bares))
    separator = r"(?:\s+,\s+(?:(?:and|or)\s+)?|\s+(?:and|or)\s+)(?:(?:the|your)\s+)?"
    nouns = "|".join(PAD_WORDS)
    listed = re.compile(rf"(?<![a-z0-9])((?:(?:{bare}){separator})+)(?:{bare})\s+({nouns})(?:e?s)?(?![a-z0-9])")
    return listed, re.compile(rf"(?<![a-z0-9])({bare})(?![a-z0-9])")


# ----------------------------------------------------------------------------- per object, and the library


@lru_cache(maxsize=_TABLE_CACHE_SIZE)
def _object_lexicons(part_names: tuple[str, ...], category: str | None) -> tuple[Lexicon, Lexicon]:
    nouns = {normalize(p): category for p in category_phrases(category)} if category else {}
    parts = {normalize(phrase): part
             for part in part_names for phrase in part_phrases(part, part_names, category or "")}
    return (Lexicon.build("category", nouns, plural=True),
            Lexicon.build("part", parts, plural=True, not_before=DETERMINERS))


def object_lexicons(part_names: Sequence[str], category: str | None) -> tuple[Lexicon, Lexicon]:
    """(the category's nouns, the parts' nouns) of one object (cached per part names and category)."""
    return _object_lexicons(tuple(part_names), category)


@lru_cache(maxsize=_TABLE_CACHE_SIZE)
def other_category_lexicon(category: str) -> Lexicon:
    """The nouns of every library category but ``category``, its own nouns and its loose names
    (`vocabulary.LOOSE_CATEGORY_NAMES`): "hammer" for a mug, not "cup with a handle" nor "cup";
    each only right after a determiner ("the can", never "can you")."""
    from graspopt.objects import list_categories

    own = {normalize(p) for p in category_phrases(category)}
    others = set(list_categories()) - {category} - vocab.LOOSE_CATEGORY_NAMES.get(category, frozenset())
    phrases = {f"{determiner} {normalize(p)}": normalize(category_phrases(other)[0])
               for other in sorted(others) for p in category_phrases(other)
               if normalize(p) not in own for determiner in DETERMINERS if determiner not in ("it", "its")}
    return Lexicon.build("category", phrases, plural=True)


@lru_cache(maxsize=1)
def foreign_lexicons() -> tuple[Lexicon, Lexicon]:
    """(part nouns of the whole library, `vocabulary.COMMON_PART_WORDS`): for parts an object lacks."""
    phrases = {normalize(p): normalize(p) for p in vocab.library_part_phrases()}
    return (Lexicon.build("foreign", phrases, plural=True, not_before=DETERMINERS),
            Lexicon.build("foreign", {w: w for w in vocab.COMMON_PART_WORDS}, plural=True, not_before=DETERMINERS))
