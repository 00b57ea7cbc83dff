"""Read a grasp instruction back: which hand, which object part, which finger on which part.

`parse_instruction` is the inverse of the template grammar in `graspopt.conversation`, built from
the same lexicon (`graspopt.annotate`): every hand, finger, part and category phrase becomes a
whole-word regex, so a new hand, part or synonym needs no change here. Beyond the templates it
reads bare finger names ("thumb and index"), exclusions ("not the blade", "avoid the spout") and
position words ("the top of the bottle"), near-synonyms of a part the object has ("the bottle's
lid" is its cap, with a note), and it refuses what it cannot honour: a misspelt hand, a
part the object does not have, an instruction of which nothing but the hand is understood
(word lists: `llm_frontend.vocabulary`; the compiled, cached phrase tables: `llm_frontend.lexicon`).
No torch import.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from graspopt.annotate import PAD_WORDS, finger_sort_key, part_phrases
from graspopt.record import ANY_PART, InstructionTarget
from llm_frontend import vocabulary as vocab
from llm_frontend.lexicon import (
    BARE_FINGERS, HandTables, Lexicon, Mention, foreign_lexicons, hand_tables, mask, normalize, object_lexicons,
    other_category_lexicon, phrase_pattern)

# Words between a finger group and the next part that tie the group to that part ("thumb on the
# handle", "the thumb touches the rim") ...
_FORWARD_CUES = frozenset({"on", "onto", "upon", "at", "against", "touch", "touches", "touching", "rest",
                           "rests", "resting", "contact", "contacts", "contacting", "hold", "holds",
                           "holding", "grasp", "grasps", "grasping", "press", "presses", "pressing", "around",
                           "wrap", "wraps", "wrapping", "wrapped", "under", "underneath", "beneath", "below", "over",
                           "across", "along", "behind", "pinch", "pinches", "pinching", "grip", "grips", "gripping"})
# ... and words between a part and the next finger group that tie them ("the handle held by the
# thumb", "by its handle with thumb and index finger", "on the handle (thumb, index finger)").
_BACKWARD_CUES = frozenset({"by", "with", "using", "(", ":"})


class InstructionError(ValueError):
    """The instruction cannot be honoured as written: it contradicts itself or the hand (two hands,
    a finger the hand lacks, a part both asked for and excluded), names a part the object does not
    have, misspells a hand, or nothing in it but the hand is understood."""


class UnreadInstruction(InstructionError):
    """Nothing in the instruction but (perhaps) the hand is understood, e.g. it is not in English;
    ``allow_unrecognised`` answers it anyway."""


@dataclass(frozen=True)
class ParsedInstruction:
    """What an instruction asks for.

    Attributes:
        hand: the hand named (registry name), or None.
        part: the object part asked for (canonical name; the first one when several are), or None.
            Never one of `excluded_parts`.
        contacts: finger -> part, for the fingers the instruction places on a part (canonical
            finger order); fingers are the hand's spec names (or "palm"). No finger is placed on an
            excluded part. A finger named when no part is asked for ("grasp the mug with thumb and
            index finger") is placed on `graspopt.record.ANY_PART`: it must touch, on any part.
        parts_mentioned: every part asked for, canonical names, in text order, without repeats
            (excluded parts are not in it).
        level: "high" with contacts, else "mid" with a part, else "low".
        excluded_parts: parts the instruction says to keep off ("not the blade", "avoid the spout",
            "don't touch the handle"), canonical names, in text order.
        notes: what was read but cannot be acted on, for the user to see (e.g. a part to avoid
            that the object does not have).
        idle_fingers: fingers that must not touch the object (canonical order): ruled out on their
            own ("without the little finger", "don't use the thumb"; not a finger kept off a part,
            "never put the thumb on the rim"), or every finger but the named ones ("thumb and
            index only", "just the thumb and middle finger"). Never a finger in `contacts`.
    """

    hand: str | None
    part: str | None
    contacts: dict[str, str]
    parts_mentioned: tuple[str, ...]
    level: str
    excluded_parts: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()
    idle_fingers: tuple[str, ...] = ()

    def target(self, fingers) -> InstructionTarget:
        """What this asks of a grasp by a hand with these ``fingers`` (`InstructionTarget`: the
        record's ``instruction_target``; fingers of other hands dropped)."""
        return InstructionTarget(self.part, self.contacts, self.excluded_parts, self.parts_mentioned,
                                 self.idle_fingers).on_hand(fingers)

    def summary(self) -> str:
        """What was read, in one line for the user: "allegro hand; part handle; thumb on the handle,
        index on any part; keep off the blade" (the level in front)."""
        pieces = [f"{self.hand} hand" if self.hand else "hand not named"]
        if self.parts_mentioned:
            pieces.append(("part " if len(self.parts_mentioned) == 1 else "parts ") + ", ".join(self.parts_mentioned))
        if self.contacts:
            pieces.append(", ".join(f"{finger} on {'any part' if part == ANY_PART else 'the ' + part}"
                                    for finger, part in self.contacts.items()))
        if self.excluded_parts:
            pieces.append("keep off the " + ", ".join(self.excluded_parts))
        if self.idle_fingers:
            pieces.append("not touching: " + ", ".join(self.idle_fingers))
        return f"{self.level} level: " + "; ".join(pieces)


# ----------------------------------------------------------------------------- mentions -> meaning


def _refusing_cue(text: str, mention: Mention, fingers: Sequence[Mention]) -> re.Match | None:
    """The negation cue that rules this hand mention out ("do not use the Allegro", "without the
    Shadow hand", "any hand but the Allegro"), or None. Only hand-choosing words may sit between
    the cue and the hand, so "never let the Allegro touch the rim" still names the Allegro, and a
    hand followed by one of its finger mentions ("not the Allegro's thumb") rules out the finger
    only."""
    gap = re.match(r"(?:\s+s)?\s+", text[mention.end:])  # "allegro hand s thumb": the possessive's "s"
    if gap and _mention_at(fingers, mention.end + gap.end()) is not None:
        return None
    return next((cue for cue in _NEGATION.finditer(text[: mention.start])
                 if set(text[cue.end(): mention.start].split()) <= vocab.HAND_CHOICE_WORDS), None)


def _named_hand(text: str, lexicon: Lexicon, fingers: Sequence[Mention],
                explicit_hand: str | None = None) -> tuple[str | None, list[Mention]]:
    """(the hand the instruction names (registry name) or None, the negation cues spent on ruling
    hands out, which then exclude no part). Refuses two hands, and a hand it only rules out ("do not
    use the Allegro") when nothing else names one. ``fingers``: the text's finger mentions."""
    mentions = list(lexicon.find(text))
    cues = {m.start: _refusing_cue(text, m, fingers) for m in mentions}
    refused = list(dict.fromkeys(m.value for m in mentions if cues[m.start] is not None))
    named = list(dict.fromkeys(m.value for m in mentions if cues[m.start] is None))
    if len(named) > 1:
        raise InstructionError(f"the instruction names two hands ({' and '.join(named)}); name one")
    if explicit_hand in refused:
        raise InstructionError(f"--hand {explicit_hand}, but the instruction says not to use the {explicit_hand} hand")
    if refused and not named and explicit_hand is None:
        raise InstructionError(f"the instruction says not to use the {refused[0]} hand but names no hand to use: "
                               "name one (e.g. 'with the Shadow hand') or pass --hand")
    spent = [Mention(c.start(), c.end(), c[0], None, "cue") for c in cues.values() if c is not None]
    return (named[0] if named else None), spent


# "the Robotiq gripper", "the robo2f hand" (normalised "robo 2f": a name with digits, split again).
_BRAND_BEFORE_HAND = re.compile(r"(?<![a-z0-9])(?:the|a|an|with|using|use)\s+([a-z][a-z0-9]*(?:\s+\d[a-z0-9]*)?)\s+"
                                r"(?:robot\s+|robotic\s+)?(?:hand|gripper)s?(?![a-z0-9])")


def _unknown_hand_note(text: str, words: Mapping[str, str], hands: Sequence[str]) -> str | None:
    """A note when the text names a hand or gripper by a word that is no hand's ("the Robotiq
    gripper"); None when there is no such phrase."""
    for match in _BRAND_BEFORE_HAND.finditer(text):
        names = match[1].split()
        if names[0] not in vocab.NOT_HAND_NAMES and not set(names) & set(words):
            return (f"'{match[0].split(None, 1)[1]}' is not a hand this model knows (its hands: "
                    f"{', '.join(sorted(hands))}); the hand is the model's choice, or pass --hand")
    return None


def _other_object_note(masked: str, category: str | None) -> str | None:
    """A note when the text names another library category than the object's ("grasp the hammer"
    for a mug): the object given is grasped, whatever the text calls it."""
    if not category or category == "imported":
        return None
    for mention in other_category_lexicon(category).find(masked):
        return (f"the instruction names a {mention.value}, but the object is a {_object_noun(category)}; "
                f"grasping the {_object_noun(category)}")
    return None


def _linked(text: str, start: int, end: int, cues: frozenset[str]) -> bool:
    return bool(cues.intersection(text[start:end].split()))


def _finger_groups(mentions: Sequence[Mention]) -> list[tuple[int, int]]:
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


def _group_part(text: str, mentions: Sequence[Mention], first: int, stop: int, parts: set[str],
                excluded: set[int]) -> str | None:
    """The part a finger group is placed on: the next part if a forward cue links them, else the
    previous part if a backward cue does, else the only part asked for, else `ANY_PART` when no
    part is asked for ("grasp the mug with thumb and index finger": they touch it, anywhere), else
    None (several parts asked for and none linked). A linked part the instruction excludes ("thumb
    and index, not on the handle") is passed over: the fingers are still the ones to use. (A finger
    kept off a part itself, "never let the thumb touch the rim", is negated and never reaches here.)"""
    after = mentions[stop] if stop < len(mentions) else None
    before = mentions[first - 1] if first > 0 else None
    if after is not None and _linked(text, mentions[stop - 1].end, after.start, _FORWARD_CUES):
        linked = after
    elif before is not None and _linked(text, before.end, mentions[first].start, _BACKWARD_CUES):
        linked = before
    else:
        linked = None
    if linked is None or linked.start in excluded:  # "thumb and index, not on the handle": still used
        return next(iter(parts)) if len(parts) == 1 else None if parts else ANY_PART
    return linked.value


def _clause_split(text: str, mentions: Sequence[Mention], first: int, stop: int) -> list[tuple[int, int]]:
    """A finger run cut where a comma or semicolon ends one clause and starts the next: "hold the
    body with index and middle, thumb on the handle" is (index, middle) tied back to the body and
    (thumb) tied forward to the handle. Cut only when both sides have their own part, and not inside
    a list that an "and"/"or" closes after the comma; else the run."""
    before = mentions[first - 1] if first > 0 else None
    after = mentions[stop] if stop < len(mentions) else None
    if (before is None or after is None or before.kind != "part" or after.kind != "part"
            or not _linked(text, before.end, mentions[first].start, _BACKWARD_CUES)
            or not _linked(text, mentions[stop - 1].end, after.start, _FORWARD_CUES)):
        return [(first, stop)]
    gaps = [set(text[mentions[i - 1].end: mentions[i].start].split()) for i in range(first + 1, stop)]
    for cut, gap in enumerate(gaps, first + 1):  # not inside a list an "and" closes later ("thumb, index and middle")
        if {",", ";"} & gap and not any(vocab.LIST_JOINERS & later for later in gaps[cut - first:]):
            return [(first, cut), (cut, stop)]
    return [(first, stop)]


def _placements(text: str, mentions: Sequence[Mention], excluded: set[int]) -> list[tuple[Mention, str]]:
    """(finger mention, part) for every finger mention that can be tied to a part the instruction
    asks for (`excluded`: starts of the part mentions it excludes; a finger tied to one is not placed)."""
    parts = {m.value for m in mentions if m.kind == "part" and m.start not in excluded}
    placed = []
    for run in _finger_groups(mentions):
        for first, stop in _clause_split(text, mentions, *run):
            part = _group_part(text, mentions, first, stop, parts, excluded)
            if part is not None:
                placed += [(mention, part) for mention in mentions[first:stop]]
    return placed


def _resolve_finger(mention: Mention, hand: str | None, hands: Mapping[str, Any]) -> str | None:
    """The finger a phrase names on `hand`; with no hand, the one finger name it has on any hand."""
    by_hand: dict[str, str] = mention.value
    if hand is None:
        names = set(by_hand.values())
        return names.pop() if len(names) == 1 else None
    if hand not in by_hand:
        raise InstructionError(f"the instruction names the {mention.phrase!r}, which the {hand} hand does not "
                               f"have; its fingers: {', '.join(hands[hand].fingers)}")
    return by_hand[hand]


# "the other fingers", "the others", "the remaining two", "the rest": every finger of the hand that
# the instruction places nowhere else (`_REST` as the mention's value).
_REST = "<the other fingers>"
_REST_PHRASE = re.compile(r"(?<![a-z0-9])(?:(?:(?:the|its|your)\s+)?(?:(?:other|remaining)\s+(?:(?:two|three|four)"
                          r"(?:\s+fingers?)?|fingers?)|others)|the\s+rest(?:\s+of\s+the\s+fingers)?)(?![a-z0-9])")


# "all fingers", "every finger", "all four fingers", "each of its fingers", "the whole hand": every
# finger of the hand, with or without fingers named besides (`_ALL` as the mention's value).
_ALL = "<all the fingers>"
_ALL_PHRASE = re.compile(r"(?<![a-z0-9])(?:(?:all|every|each)\s+(?:of\s+)?(?:(?:the|its|your|their|his|her)\s+)?"
                         r"(?:(?:two|three|four|five|2|3|4|5)\s+)?"
                         r"(?:(?!other\s|remaining\s)[a-z]+\s+)?"  # one free word: "all three Barrett fingers"
                         r"fingers?|(?:the|its|your)\s+whole\s+hand)(?![a-z0-9])")


# "with two fingers", "a three-finger grasp": a count of fingers, which names none of them.
_COUNT_PHRASE = re.compile(r"(?<![a-z0-9])(?:one|two|three|four|five|[1-5])[\s-]+fingers?(?![a-z0-9])")


def _count(phrase: str) -> int:
    word = phrase.replace("-", " ").split()[0]
    return int(word) if word.isdigit() else _NUMBER_WORDS[word]


def _count_note(text: str, fingers: Sequence[Mention], resolved: Mapping[int, str | None]) -> str | None:
    """A note for a count of fingers when the instruction names none ("grasp it with two
    fingers"): which ones is not read, so the request is answered without finger contacts."""
    if any(resolved.get(m.start) not in (_REST, _ALL) for m in fingers):
        return None
    match = _COUNT_PHRASE.search(mask(text, fingers))  # "the other two fingers" is a mention, not a count
    return None if match is None else (f"{match[0]!r} does not say which fingers, so no finger is asked for; "
                                       f"name them (e.g. 'with thumb and index finger')")


# "all fingers except the thumb", "all fingers but the little finger", "the fingers except the
# thumb": the fingers after are ruled out ("fingers" alone is all of them only before such a word).
# "But" counts after "all fingers" only: "hold it with the fingers but put the thumb on the rim".
_EXCEPT = r"(?:except|excepting|save|other\s+than|apart\s+from|besides)"
_FINGERS = r"(?<![a-z0-9])(?:(?:the|its|your)\s+)?fingers"
_FINGERS_EXCEPT = re.compile(rf"{_FINGERS}(?=\s+{_EXCEPT}\s)")
_ALL_BEFORE = re.compile(_ALL_PHRASE.pattern + r"\s*$")
_FINGERS_BEFORE_EXCEPT = re.compile(rf"{_FINGERS}\s+{_EXCEPT}\s*$")
_ALL_EXCEPT = re.compile(rf"(?:{_ALL_PHRASE.pattern}\s+(?:but|{_EXCEPT})|{_FINGERS}\s+{_EXCEPT})(?:\s+for)?\s+")


# "both pads", "both fingers", "both jaws": every finger of a two-finger hand.
_BOTH_PHRASE = re.compile(rf"(?<![a-z0-9])both\s+(?:of\s+)?(?:(?:the|its|your)\s+)?(?:{'|'.join(PAD_WORDS)})s?(?![a-z0-9])")


def _rest_mentions(text: str, taken: Sequence[Mention], hand_fingers: Sequence[str]) -> list[Mention]:
    """The phrases naming the hand's other fingers (value `_REST`) or all of them (`_ALL`: "all
    fingers", "the fingers except ...", a count equal to the hand's ("five fingers" on the Shadow),
    and "both pads" on a two-finger hand), outside the mentions already ``taken``."""
    spans = [(m.start, m.end) for m in taken]
    phrases = [(_REST, _REST_PHRASE), (_ALL, _ALL_PHRASE), (_ALL, _FINGERS_EXCEPT)]
    if len(hand_fingers) == 2:
        phrases.append((_ALL, _BOTH_PHRASE))
    found = [Mention(match.start(), match.end(), match[0], value, "finger")
             for value, phrase in phrases for match in phrase.finditer(text)]
    found += [Mention(match.start(), match.end(), match[0], _ALL, "finger") for match in _COUNT_PHRASE.finditer(text)
              if _count(match[0]) == len(hand_fingers)]  # "the Jaco's three fingers": all of them
    return [m for m in found if not any(start < m.end and m.start < end for start, end in spans)]


def _contacts(placed, resolved: Mapping[int, str | None], hand_fingers: Sequence[str] = ()) -> dict[str, str]:
    """finger -> part from the placed finger mentions (`resolved`: mention start -> finger, or None
    when unresolved; {} if any placed mention is). A mention of the other fingers (`_REST`) places
    each of ``hand_fingers`` that no other mention places."""
    contacts: dict[str, str] = {}
    rest = every = None
    for mention, part in placed:
        finger = resolved[mention.start]
        if finger is None:
            return {}  # Assumes: with no hand named, one ambiguous finger makes the whole plan unreliable.
        if finger == _REST:
            rest = part
        elif finger == _ALL:
            every = part
        elif contacts.setdefault(finger, part) != part:
            raise InstructionError(f"the instruction puts the {finger} on both the {contacts[finger]} and the {part}")
    if rest is not None and contacts:  # "the other fingers" of fingers named: never the whole hand alone
        contacts.update({finger: rest for finger in hand_fingers if finger not in contacts})
    if every is not None:  # "all fingers on the body": each finger not placed elsewhere
        contacts.update({finger: every for finger in hand_fingers if finger not in contacts})
    return {f: contacts[f] for f in sorted(contacts, key=finger_sort_key)}


_PART_CONTEXT = re.compile(r"(?<![a-z0-9])(?:by|at|on)\s+(?:the|its|their)\s+$")


def _not_a_grip(text: str, mention: Mention) -> bool:
    """Is this part mention the word "grip" used for a grasp ("a firm grip on the body", "a pinch
    grip", "use a power grip") rather than for a part (the handle's grip, "index finger on grip")?
    The word before it is a kind of grasp (`vocabulary.GRIP_KIND_WORDS`), or one of the two words
    before it is "a" or "an"."""
    if mention.phrase.split()[-1] not in ("grip", "grips"):
        return False
    before = text[: mention.start].split()
    return bool(before[-1:] and before[-1] in vocab.GRIP_KIND_WORDS) or bool({"a", "an"} & set(before[-2:]))


def _foreign_parts(masked: str) -> list[Mention]:
    """Part nouns of the whole library (`vocabulary.library_part_phrases`) in the text the object's
    own lexicons left (`masked`): parts the object does not have. Common words among them
    (`vocabulary.COMMON_PART_WORDS`) only count right after "by/at/on the/its"."""
    library, common = foreign_lexicons()
    found = list(library.find(masked))
    found += [m for m in common.find(mask(masked, found)) if _PART_CONTEXT.search(masked[: m.start])]
    return found


def _stand_ins(foreign: Sequence[Mention], own: Sequence[Mention], part_names: Sequence[str],
               category: str | None) -> tuple[list[Mention], list[str]]:
    """Foreign part nouns with a near-synonym the object has (`vocabulary.STAND_IN_PARTS`) become
    mentions of that part, each with a note saying so; the others are returned unchanged. A stand-in
    the text also names in its own words is not used ("the cap, not the lid" stays a refusal)."""
    named = {m.value for m in own}
    mentions, notes = [], []
    for mention in foreign:
        options = vocab.STAND_IN_PARTS.get(mention.value, ())
        part = next((p for p in options if p in part_names and p not in named), None)
        if part is None:
            mentions.append(mention)
            continue
        mentions.append(Mention(mention.start, mention.end, mention.phrase, part, "part"))
        notes.append(f"the {_object_noun(category)} has no part '{mention.phrase}'; read as its {part}")
    return mentions, list(dict.fromkeys(notes))


def _share_finger_nouns(text: str, tables: HandTables) -> str:
    """Spell out a shared trailing noun: "index and middle fingers" -> "index finger and middle fingers",
    "left and right pads" -> "left pad and right pads" (nouns: `PAD_WORDS`; text normalised)."""
    if tables.listed_nouns is None:
        return text

    def spell_out(match: re.Match) -> str:
        noun, head = match[2], match[1]
        head = tables.listed_bare.sub(rf"\1 {noun}", head)
        return head + match[0][len(match[1]):]

    return tables.listed_nouns.sub(spell_out, text)


# ----------------------------------------------------------------------------- beyond the templates


def _word_spans(text: str) -> list[tuple[int, int, str]]:
    return [(m.start(), m.end(), m[0]) for m in re.finditer(r"\S+", text)]


def _split_fused_hands(text: str, words: Mapping[str, str]) -> str:
    """ "allegrohand" -> "allegro hand" (also for a misspelt stem, which the typo check then names)."""
    return " ".join(vocab.split_fused_hand(w, words) or w for w in text.split())


def _check_hand_spelling(text: str, hand: str | None, words: Mapping[str, str]) -> None:
    """Refuse a word that looks like a misspelt hand other than the one named ("alegro")."""
    for word in text.split():
        guess = vocab.hand_typo(word, words)
        if guess is not None and guess[1] != hand:
            known, name = guess
            meant = name if known == name else f"{known} (the {name} hand)"
            raise InstructionError(f"unknown hand '{word}' in the instruction: did you mean {meant}? "
                                   f"(fix the spelling or pass --hand)")


_KEYBOARD = ("qwertyuiop", "asdfghjkl", "zxcvbnm")


def _neighbours(a: str, b: str) -> bool:
    """Are the two letters next to each other on a QWERTY keyboard (same or adjacent row)?"""
    where = {c: (row, col) for row, keys in enumerate(_KEYBOARD) for col, c in enumerate(keys)}
    if a not in where or b not in where:
        return False
    (ra, ca), (rb, cb) = where[a], where[b]
    return abs(ra - rb) <= 1 and abs(ca - cb) <= 1


def _one_slip(word: str, noun: str) -> bool:
    """Is ``word`` ``noun`` typed with one slip of the fingers: two neighbouring letters swapped
    ("handel", "hnadle"), a letter doubled ("neckk", "boddy"), a letter left out ("thum", "indx"),
    or a letter replaced by a key next to it ("thunb")? Other one-letter changes make ordinary words
    ("side" / "size", "foot" / "food", "back" / "black"), so they do not count."""
    if len(word) == len(noun):
        diffs = [i for i, (a, b) in enumerate(zip(word, noun)) if a != b]
        if len(diffs) == 2 and diffs[1] == diffs[0] + 1:
            i = diffs[0]
            return word[i] == noun[i + 1] and word[i + 1] == noun[i]
        return len(diffs) == 1 and _neighbours(word[diffs[0]], noun[diffs[0]])
    if len(word) == len(noun) + 1:  # a doubled letter
        return any(word[:i] + word[i + 1:] == noun and word[i] == word[i - 1] for i in range(1, len(word)))
    if len(word) == len(noun) - 1:  # a letter left out
        return any(noun[:i] + noun[i + 1:] == word for i in range(len(noun)))
    return False


def _related_word(word: str, noun: str) -> bool:
    """An English form of the noun or of a word it starts with: "handles", "faced", "hands",
    "handed", "pointed", "pointy" (not typos of handle, face, pointer)."""
    for ending in ("s", "es", "ed", "d", "ing", "er", "y", "ly"):
        stem = word[: -len(ending)]
        if word.endswith(ending) and len(stem) >= 3 and noun.startswith(stem):
            return True
    return noun.startswith(word) and len(noun) - len(word) >= 2  # "hand" of "handle", "point" of "pointer"


def _misspelt(word: str, nouns: Sequence[str]) -> str | None:
    """The part or finger noun ``word`` looks like a misspelling of ("handel" -> handle, "tumb" ->
    thumb), or None: one slip of the fingers away (`_one_slip`), not a related English form
    (`_related_word`) and not `vocabulary.NOT_MISSPELT`."""
    if len(word) < 4 or not word.isalpha() or word in vocab.NOT_MISSPELT:
        return None
    for noun in nouns:
        if len(noun) >= 4 and word != noun and not _related_word(word, noun) and _one_slip(word, noun):
            return noun
    return None


def _spelling_notes(unread: str, part_names: Sequence[str], category: str | None) -> list[str]:
    """Notes for words no lexicon read that look like a misspelt part or finger noun: the
    instruction is answered without them, so the user should know."""
    nouns = [*dict.fromkeys(w for p in part_names for phrase in part_phrases(p, part_names, category or "")
                            for w in [normalize(phrase)] if " " not in w), *vocab.FINGER_WORDS]
    notes = []
    for word in dict.fromkeys(unread.split()):
        noun = _misspelt(word, nouns)
        if noun is not None:
            notes.append(f"'{word}' was not understood and is ignored; if you meant '{noun}', fix the spelling")
    return notes


_LIST_SEPARATORS = frozenset({",", "and", "or", "the", "your", "its"})
_NUMBER_WORDS = {"one": 1, "two": 2, "three": 3, "four": 4, "five": 5, "six": 6, "seven": 7, "eight": 8, "nine": 9}
_NUMBER = rf"(?:\d+|{'|'.join(_NUMBER_WORDS)})"
_NUMBERED_FINGERS = re.compile(rf"(?<![a-z0-9])fingers?\s+({_NUMBER}(?:\s*(?:,|and|or)\s*(?:and\s+)?{_NUMBER})*)(?![a-z0-9])")


def _spell_out_numbered_fingers(text: str) -> str:
    """ "fingers 1 and 2" -> "finger 1 and finger 2", "fingers one, two and three" -> "finger 1,
    finger 2 and finger 3", "finger one" -> "finger 1": numbered fingers, one noun for several
    (text normalised)."""

    def spell_out(match: re.Match) -> str:
        def one(number: re.Match) -> str:
            return f"finger {_NUMBER_WORDS.get(number[0], number[0])}"
        return re.sub(_NUMBER, one, match[1])

    return _NUMBERED_FINGERS.sub(spell_out, text)


def _spell_out_bare_fingers(text: str, element: re.Pattern) -> str:
    """ "thumb and index" -> "thumb and index finger": a bare finger name (index, middle, ring,
    little, pointer) becomes a finger when it is listed with another finger ("with the thumb and the
    middle") or directly placed ("index on the rim"); otherwise it stays a word ("the middle")."""
    found = list(element.finditer(text))
    runs: list[list[re.Match]] = []
    for match in found:
        gap = text[runs[-1][-1].end(): match.start()].split() if runs else None
        if gap and len(gap) <= 3 and set(gap) <= _LIST_SEPARATORS and set(gap) & {",", "and", "or"}:
            runs[-1].append(match)
        else:
            runs.append([match])
    spelled = []
    for run in runs:
        bare = [m for m in run if m["bare"]]
        listed = len(run) > 1 and (len(bare) < len(run) or len({m[0] for m in bare}) > 1)
        for match in bare:
            placed = re.match(r"\s+(?:on|onto|at|against|touches|touching|rests|contacts)(?![a-z0-9])",
                              text[match.end():])
            if listed or placed:
                spelled.append(match)
    for match in reversed(spelled):
        text = text[: match.start()] + BARE_FINGERS[match[0]] + text[match.end():]
    return text


_POSITION = re.compile(rf"(?<![a-z0-9])({'|'.join(vocab.POSITION_PARTS)})s?(?![a-z0-9])")
_OF = re.compile(r"\s+of\s+(?:(?:the|its|this|that|your)\s+)?")


def _mention_at(mentions: Sequence[Mention], start: int) -> Mention | None:
    return next((m for m in mentions if m.start == start), None)


def _mention_ending(mentions: Sequence[Mention], text: str, end: int) -> Mention | None:
    """The mention that ends right before `end`, skipping spaces (and a possessive "s")."""
    head = re.sub(r"(?:\s+s)?\s*$", "", text[:end])
    return next((m for m in mentions if m.end == len(head)), None)


def _is_part_reference(text: str, match: re.Match, taken: Sequence[Mention]) -> bool:
    """Does this position word stand for a part of the object ("the top of the bottle", "at the
    bottom", "the bottle's top") rather than qualify another word ("the top rim", "the tip of the
    thumb", "thumb tip", "in the end")?"""
    following = re.match(r"\s+", text[match.end():])
    nxt = _mention_at(taken, match.end() + (following.end() if following else 0))
    previous = _mention_ending(taken, text, match.start())
    if (nxt is not None and nxt.kind in ("part", "finger")) or (previous is not None and previous.kind != "category"):
        return False  # "the top rim", "the handle end", "thumb tip"
    of = _OF.match(text[match.end():])
    if of:
        target = _mention_at(taken, match.end() + of.end())
        if target is not None:
            return target.kind == "category"
        return bool(re.match(r"(?:it|object|item)(?![a-z0-9])", text[match.end() + of.end():]))
    if previous is not None:
        return True  # "the bottle's top"
    before = text[: match.start()].split()
    if match[1] == "end" and before[-2:] == ["in", "the"]:
        return False
    return bool(before) and before[-1] in ("the", "its", "their")


def _positions(text: str, masked: str, taken: Sequence[Mention], part_names: Sequence[str]) -> list[Mention]:
    """Position words that stand for a part, as part mentions of the first part `POSITION_PARTS`
    lists for them that the object has (kind "position", value None when it has none)."""
    found = []
    for match in _POSITION.finditer(masked):
        if _is_part_reference(text, match, taken):
            part = next((p for p in vocab.POSITION_PARTS[match[1]] if p in part_names), None)
            found.append(Mention(match.start(), match.end(), match[1], part, "part" if part else "position"))
    return found


_NEGATION = re.compile(rf"(?<![a-z0-9])(?:{'|'.join(re.escape(c) for c in vocab.NEGATION_CUES)})(?![a-z0-9])")
_CUE_REACH = 6  # words a cue may be from the first part it excludes ("don't let it touch the rim")
_CUE_STOPS = frozenset({",", ";", ":", ".", "!", "?", "(", ")", "and", "or", "but", "then", "so", "instead"})


def _listed(text: str, mentions: Sequence[Mention], index: int) -> list[int]:
    """Indices of the mentions listed with mentions[index] (same kind: fingers or parts) after it:
    "the handle or the rim"; a comma-only gap counts when an "and"/"or" closes the list
    ("the handle, rim and base")."""
    chain, tentative = [index], []
    for j in range(index + 1, len(mentions)):
        gap = set(text[mentions[j - 1].end: mentions[j].start].split())
        if not gap <= vocab.LIST_GAP_WORDS or (mentions[j].kind == "finger") != (mentions[index].kind == "finger"):
            break
        if gap & vocab.LIST_JOINERS:
            chain += [*tentative, j]
            tentative = []
        elif "," in gap:
            tentative.append(j)
        else:
            break
    return chain


def _negated(text: str, mentions: Sequence[Mention]) -> set[int]:
    """Starts of the mentions (text order) that a negation cue excludes: the first mention within
    `_CUE_REACH` words of the cue and the ones listed with it ("not the handle or the rim"); when
    those are fingers, also the parts they are put on in the same clause ("never put the thumb on
    the rim" excludes the thumb and the rim; so does "keep the thumb off the rim")."""
    excluded: set[int] = set()
    for cue in _NEGATION.finditer(text):
        index = next((i for i, m in enumerate(mentions) if m.start >= cue.end()), None)
        if index is None:
            continue
        gap = text[cue.end(): mentions[index].start].split()
        if len(gap) > _CUE_REACH or _CUE_STOPS.intersection(gap):
            continue
        chain = _listed(text, mentions, index)
        after = chain[-1] + 1
        excepted = (_ALL_BEFORE.search(text[: cue.start()])  # "all fingers except the thumb on the body"
                    or _FINGERS_BEFORE_EXCEPT.search(text[: cue.end()]))
        if mentions[index].kind == "finger" and not excepted and after < len(mentions):
            gap = text[mentions[chain[-1]].end: mentions[after].start].split()
            if not _CUE_STOPS.intersection(gap) and _FORWARD_CUES.intersection(gap):
                chain += _listed(text, mentions, after)
        excluded.update(mentions[i].start for i in chain)
    for match in _ALL_EXCEPT.finditer(text):  # "all fingers but the little finger": those fingers only
        index = next((i for i, m in enumerate(mentions) if m.start >= match.end()), None)
        if index is not None and mentions[index].kind == "finger" and re.fullmatch(
                r"(?:(?:the|its|your)\s+)?", text[match.end(): mentions[index].start]):
            excluded.update(mentions[i].start for i in _listed(text, mentions, index) if mentions[i].kind == "finger")
    # "keep the thumb off the rim": a finger kept off the next part of its clause (both excluded).
    for index, mention in enumerate(mentions[:-1]):
        if mention.kind == "finger" and re.match(r"\s+off(?![a-z0-9])", text[mention.end:]):
            after = mentions[index + 1]
            gap = text[mention.end: after.start].split()
            if after.kind == "part" and len(gap) <= _CUE_REACH and not _CUE_STOPS.intersection(gap):
                excluded.update({mention.start, after.start})
    return excluded | _negated_after(text, mentions)


_MODAL = r"(?:(?:should|must|may|will|shall|can|could|would|does|do|is|are|has\s+to|have\s+to|needs?\s+to|to)\s+)?"
_NEGATED_AFTER = re.compile(r"\s+" + _MODAL + "(?:" + "|".join(
    phrase_pattern(p, False) for p in sorted(vocab.NEGATION_AFTER, key=lambda p: (-len(p), p))) + r")(?![a-z0-9])")


_BARE_NEGATIONS = frozenset({"not", "never", "t", "cannot", "no"})  # "don t" ends in "t" once normalised
_SINGULAR = re.compile(r"\s+(?:is|isn\s+t|does|doesn\s+t|has|needs|stays)(?![a-z0-9])")


def _negated_after(text: str, mentions: Sequence[Mention]) -> set[int]:
    """Starts of the mentions ruled out by what follows them ("the ring finger should not touch the
    mug", "index and middle excluded", "the blade must not be touched", "keep the index finger off"):
    a list of fingers or parts followed by `vocabulary.NEGATION_AFTER` (after an optional modal), when
    no finger or part follows in the rest of the clause ("the index, not the thumb" and "the thumb
    must not touch the rim" are read by the cues before a mention). A bare "not"/"never" must end
    the clause or come before a contact verb (`vocabulary.CONTACT_VERBS`: "should not touch", "not
    be touched"), so "the handle is not important" rules nothing out."""
    excluded: set[int] = set()
    for index in range(len(mentions)):
        chain = _listed(text, mentions, index)
        end = mentions[chain[-1]].end
        match = _NEGATED_AFTER.match(text[end:])
        if match is None:
            continue
        clause = re.split(r"(?:^|\s)(?:[,;:.!?()]|and|or|but|then|so)(?=\s|$)", text[end + match.end():], maxsplit=1)[0]
        later = end + match.end() + len(clause)
        bare = match[0].split()[-1] in _BARE_NEGATIONS  # "not", "never", "don t": what is negated must follow
        following = [word for word in clause.split() if word not in ("to", "be", "being", "ever")][:1]
        if bare and following and following[0] not in vocab.CONTACT_VERBS:
            continue  # "the handle is not important" says nothing about touching it
        where = re.sub(r"^(?:stays?|remains?|(?:be\s+)?left)\s+", "", " ".join(match[0].split()[-3:]))
        placing = next((w for w in vocab.NEGATION_AFTER_FINGER_ONLY if where == w or where.endswith(" " + w)), None)
        objectish = vocab.OBJECT_WORDS | vocab.category_words() | {"the", "this", "that", "of", "a", "an"}
        if placing and (mentions[index].kind != "finger" or not set(clause.split()) <= objectish):
            continue  # "take the cap off the bottle", "the thumb free to move"; not "finger 3 stays off the object"
        if not any(end + match.end() <= m.start < later for m in mentions):
            # A singular verb after "and" takes the last mention alone ("by the handle and the
            # blade isn't to be touched"); otherwise the whole list ("index and middle excluded").
            joined = len(chain) > 1 and "and" in text[mentions[chain[-2]].end: mentions[chain[-1]].start].split()
            if joined and _SINGULAR.match(text[end:]):
                chain = chain[-1:]
            excluded.update(mentions[i].start for i in chain)
    return excluded


_ONLY_BEFORE = re.compile(r"(?<![a-z0-9])(?:only|just|solely)(?:\s+(?:with|using|use|the|your|its|my))*\s+$")
_ONLY_AFTER = re.compile(r"^\s+(?:fingers?\s+)?(?:only|alone)(?![a-z0-9])")


def _idle_fingers(text: str, fingers: Sequence[Mention], parts: Sequence[Mention], negated: set[int],
                  resolved: Mapping[int, str | None], hand_fingers: Sequence[str],
                  contacts: Mapping[str, str]) -> tuple[str, ...]:
    """The fingers that must not touch (`ParsedInstruction.idle_fingers`): each finger ruled out
    with no part after it in its clause (a finger kept off a part excludes the part instead), and,
    when a list of named fingers is marked as the only ones ("only the thumb and index", "thumb
    and index alone"), every other finger of ``hand_fingers``; never a finger named or placed
    (``contacts``)."""
    named = [m for m in fingers if resolved.get(m.start) not in (None, _REST, _ALL)]
    idle = set()
    for mention in named:
        if mention.start not in negated:
            continue
        following = next((p for p in parts if p.start >= mention.end), None)
        paired = (following is not None and following.start in negated
                  and not _CUE_STOPS.intersection(text[mention.end: following.start].split()))
        if not paired:
            idle.add(resolved[mention.start])
    used = {resolved[m.start] for m in named if m.start not in negated}
    others_out = any(m.start in negated and resolved.get(m.start) == _REST for m in fingers)
    if others_out and used and hand_fingers:  # "thumb on the handle, the others don't touch"
        idle.update(hand_fingers)
    only = any(_ONLY_BEFORE.search(text[: m.start]) or _ONLY_AFTER.match(text[m.end:]) for m in named
               if m.start not in negated)
    if only and hand_fingers:
        idle.update(finger for finger in hand_fingers if finger not in used)
    return tuple(sorted(idle - used - set(contacts), key=finger_sort_key))


def _object_noun(category: str | None) -> str:
    return category.replace("_", " ") if category and category != "imported" else "object"


def _refuse_missing_parts(part_like: Sequence[Mention], excluded: set[int], part_names: Sequence[str],
                          category: str | None) -> list[str]:
    """Raise for a part asked for that the object lacks; return notes for lacking parts to avoid."""
    noun, notes = _object_noun(category), []
    listing = f"its parts are: {', '.join(part_names)}" if part_names else "it has no named parts"
    for mention in part_like:
        if mention.kind == "part":
            continue
        what = f"part '{mention.phrase}'" if mention.kind == "foreign" else f"part at its {mention.phrase}"
        if mention.start in excluded or not part_names:
            notes.append(f"the {noun} has no {what}; nothing to "
                         + ("avoid" if mention.start in excluded else "target, the model reads it as text only"))
        else:
            raise InstructionError(f"the {noun} has no {what}; {listing}")
    return notes


def _asked_and_excluded(parts: Sequence[Mention], negated: set[int]) -> tuple[list[str], tuple[str, ...]]:
    """(parts asked for, parts excluded), canonical names in text order; refuses a part that is both."""
    asked = list(dict.fromkeys(m.value for m in parts if m.start not in negated))
    excluded = tuple(dict.fromkeys(m.value for m in parts if m.start in negated))
    both = [p for p in asked if p in excluded]
    if both:
        raise InstructionError(f"the instruction both asks for the {both[0]} and excludes it")
    return asked, excluded


def _understood_beyond_hand(text: str, mentions: Sequence[Mention]) -> bool:
    """Is anything but a hand understood: a finger, part or position, an object noun, a grasp verb?"""
    if any(m.kind != "hand" for m in mentions):
        return True
    words = set(text.split())
    return bool(words & (vocab.GRASP_VERBS | vocab.OBJECT_WORDS | vocab.category_words()))


def parse_instruction(text: str, *, hands: Mapping[str, Any], part_names: Sequence[str],
                      category: str | None, explicit_hand: str | None = None,
                      allow_unrecognised: bool = False) -> ParsedInstruction:
    """Parse a grasp instruction ("use the Allegro hand to grasp the mug by its handle with thumb and
    index finger") into hand, part, per-finger contacts and excluded parts.

    Matching is whole-word and ignores case, punctuation, hyphens, plurals and unknown words; where
    phrases overlap the longest wins ("loop handle" over "handle"). Fingers and the object's own
    category phrases are read first and hide their words from the parts ("cup with a handle" names a
    mug, not its handle; "left jaw" is a pad, not a wrench's jaw). Bare finger names count when
    listed with a finger or placed ("thumb and index", "index on the rim"); fingers named when no
    part is asked for are placed on any part (`ANY_PART`); a negation cue ("not",
    "avoid", "don't touch", "without", ...) excludes the parts it is followed by; a position word
    (top, middle, bottom, end, tip) standing for a part becomes the part `vocabulary.POSITION_PARTS`
    names for it on this object ("the top of the bottle" -> cap); a part noun the object lacks stands
    for a near-synonym it has (`vocabulary.STAND_IN_PARTS`: "the bottle's lid" -> cap), with a note.

    Args:
        text: the instruction.
        hands: hand name -> HandSpec (`fingers` is read) of every hand the text may name.
        part_names: the object's part names.
        category: the object's category (category-specific part synonyms, e.g. "loop" for a mug's
            handle), or None.
        explicit_hand: the hand the user chose outside the text (``--hand``), if any, one of
            ``hands``: a word that looks like a misspelt hand is then not an error, and fingers are
            checked against it when the text names no hand.
        allow_unrecognised: answer an instruction of which nothing but a hand is understood (e.g.
            in another language) with a note instead of an error.

    Returns:
        The parsed instruction.

    Raises:
        InstructionError: ``explicit_hand`` is not one of ``hands``; two different hands are named;
            a word looks like a misspelt hand (without `explicit_hand`); a finger the hand does not
            have is named; one finger is placed on two parts; a part (or position) the object does
            not have, and no near-synonym of, is asked for (the message lists its parts); a part is
            both asked for and excluded; or nothing beyond a hand is understood (without
            `allow_unrecognised`).
    """
    if explicit_hand is not None and explicit_hand not in hands:
        raise InstructionError(f"unknown hand {explicit_hand!r}; the hands: {', '.join(sorted(hands))}")
    tables = hand_tables(hands)
    text = _split_fused_hands(normalize(text), tables.words)
    text = _spell_out_bare_fingers(_share_finger_nouns(_spell_out_numbered_fingers(text), tables),
                                   tables.finger_elements)
    fingers = list(tables.fingers.find(text))
    hand, spent_cues = _named_hand(text, tables.hands, fingers, explicit_hand)
    if explicit_hand is None:
        _check_hand_spelling(text, hand, tables.words)
    unknown_hand = None if hand or explicit_hand else _unknown_hand_note(text, tables.words, list(hands))
    acting_hand = hand or explicit_hand
    resolved = {m.start: _resolve_finger(m, acting_hand, hands) for m in fingers}  # raises first
    hand_fingers = tuple(hands[acting_hand].fingers) if acting_hand in hands else ()
    if hand_fingers:  # "the other fingers" mean something only on a known hand
        groups = _rest_mentions(text, fingers, hand_fingers)
        fingers = sorted([*fingers, *groups], key=lambda m: m.start)
        resolved.update({m.start: m.value for m in groups})
    category_lexicon, part_lexicon = object_lexicons(part_names, category)
    categories = list(category_lexicon.find(text))
    parts = [m for m in part_lexicon.find(mask(text, [*fingers, *categories])) if not _not_a_grip(text, m)]
    taken = [*fingers, *categories, *parts, *tables.hands.find(text)]
    positions = _positions(text, mask(text, taken), taken, part_names)
    rest = mask(text, [*taken, *positions])  # what no lexicon of this hand set and object read
    foreign, notes = _stand_ins(_foreign_parts(rest), [*parts, *positions], part_names, category)
    notes += [note for note in (unknown_hand, _other_object_note(rest, category), _count_note(text, fingers, resolved))
              if note]
    notes += _spelling_notes(mask(rest, foreign), part_names, category)
    part_like = sorted([*parts, *positions, *foreign], key=lambda m: m.start)
    # Cues inside category nouns ("cup without a handle") negate nothing.
    negated = _negated(mask(text, [*categories, *spent_cues]), sorted([*fingers, *part_like], key=lambda m: m.start))
    notes += _refuse_missing_parts(part_like, negated, part_names, category)
    if not _understood_beyond_hand(text, [*taken, *part_like]):
        problem = ("only the hand was understood" if hand else "nothing was understood") + " in this instruction"
        if not allow_unrecognised:
            raise UnreadInstruction(f"{problem} (no object, part, finger or grasp verb); instructions are read in "
                                   "English, e.g. 'grasp the mug by its handle with the Allegro hand'")
        notes.append(f"{problem}; answering it anyway")
    own = [m for m in part_like if m.kind == "part"]
    asked, excluded_parts = _asked_and_excluded(own, negated)
    placeable = [m for m in fingers if m.start not in negated]  # "not the index finger" places no finger
    mentions = sorted([*placeable, *own], key=lambda m: m.start)
    ruled_out = {resolved[m.start] for m in fingers if m.start in negated}
    contacts = _contacts(_placements(text, mentions, negated), resolved,  # "the others" are never ruled out
                         [finger for finger in hand_fingers if finger not in ruled_out])
    idle = _idle_fingers(text, fingers, part_like, negated, resolved, hand_fingers, contacts)
    part = asked[0] if asked else None
    level = "high" if contacts else "mid" if part else "low"
    return ParsedInstruction(hand, part, contacts, tuple(asked), level, excluded_parts, tuple(notes), idle)
