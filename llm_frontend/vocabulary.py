"""Word lists the instruction parser needs beyond the shared lexicon (`graspopt.annotate`), as data.

* `hand_words` / `hand_typo`: the distinctive words of every hand phrase, and a typo check that
  finds words one or two edits away from them ("alegro" -> allegro), leaving ordinary English alone.
* `library_part_phrases`: every part noun of every object category in the library, with its
  synonyms and a few part nouns no category has, so that a part the object lacks ("the mug's
  spout") is recognised and refused instead of ignored.
* `POSITION_PARTS`: which part names a position word (top, middle, bottom, end, tip) may stand for,
  in order of preference; a table per part name, not per category.
* `NEGATION_CUES`, `GRASP_VERBS`, `OBJECT_WORDS`: words that mark exclusions and what counts as
  understood.

No torch import.
"""

from __future__ import annotations

import re
from functools import lru_cache
from typing import Iterable, Mapping

from graspopt.annotate import CATEGORY_SYNONYMS, PART_SYNONYMS, PART_SYNONYMS_BY_CATEGORY, hand_phrases

# Words of hand phrases that do not identify a hand ("the Allegro robot hand").
_GENERIC_HAND_WORDS = frozenset({"the", "a", "an", "hand", "gripper", "robot", "dexterous", "emika"})
HAND_NOUNS = ("hand", "gripper")
# English words within the typo distance of a hand word that must never be read as a typo.
_NOT_TYPOS = frozenset({"shadows", "shadowy", "shadowed", "frank", "franks", "barrette", "barrettes", "jacob",
                        "pandas", "panada", "allegri", "allegra", "kinovas"})
_MIN_TYPO_LENGTH = 5  # shorter words are too often English words one letter off ("jack" for jaco)

# Part nouns that no library category has, but that name a part of some object; recognised so that
# they are refused with the object's parts listed rather than skipped.
EXTRA_PART_NOUNS = ("spout", "mouth", "opening", "hilt", "pommel", "cork", "stopper", "label", "strap", "hinge",
                    "leg", "legs", "wheel", "pull tab", "tab", "wick", "plug", "lever")
# Library part words that are also ordinary English in instructions ("a firm grip", "from the side",
# "switch hands", "palm facing"): on objects without that part they count as a part (to refuse)
# only right after "by/at/on the/its" ("by its grip").
COMMON_PART_WORDS = frozenset({"side", "back", "face", "edge", "switch", "button", "cover", "foot", "grip"})

# Position word -> the part names it may stand for, most likely first; the first the object has wins.
POSITION_PARTS: dict[str, tuple[str, ...]] = {
    "top": ("cap", "lid", "rim", "head", "neck"),
    "bottom": ("base", "tail"),
    "middle": ("body", "shaft", "stem"),
    "centre": ("body", "shaft", "stem"),
    "center": ("body", "shaft", "stem"),
    "end": ("tail", "tip"),
    "tip": ("tip", "nozzle", "blade", "head"),
}

# Part noun -> parts of other names that it most plausibly means on an object lacking a part of
# that name, most likely first; the first the object has stands in, with a note ("the bottle's lid"
# -> its cap, "the knife's hilt" -> its handle). Only near-synonyms: a word with no close stand-in
# is refused with the object's parts listed, never guessed.
STAND_IN_PARTS: dict[str, tuple[str, ...]] = {
    "lid": ("cap",),
    "cap": ("lid",),
    "screw cap": ("cap", "lid"),
    "cork": ("cap", "lid"),
    "stopper": ("cap", "lid"),
    "knob": ("lid",),
    "hilt": ("handle", "grip"),
    "pommel": ("handle", "grip"),
    "shaft": ("handle", "grip"),
    "handle": ("grip",),
    "grip": ("handle",),
    "mouth": ("rim",),
    "opening": ("rim",),
    "spout": ("nozzle",),
    "nozzle": ("spout",),
    "neck": ("stem",),
    "stem": ("neck",),
    "body": ("bowl",),
}

# Words that may stand between a negation cue and a hand it rules out ("do not use the Allegro",
# "not with the Shadow hand", "without the Barrett").
HAND_CHOICE_WORDS = frozenset({"use", "using", "with", "the", "a", "an", "by", "via", "pick", "choose", "employ",
                               "take", "any"})
# Words before "hand"/"gripper" that do not name a hand ("the robot hand", "your left hand").
NOT_HAND_NAMES = frozenset("""the a an this that my your our their his her its any each either other another same
    robot robotic dexterous left right second free human whole open closed one two three four five 2 3 4 5 finger
    fingered parallel jaw soft rigid multi by in of and or with which what whose new given chosen current real
    simulated both""".split())

# Library categories whose nouns loosely name another's objects ("the cup" for a mug, "the pot" for
# a teapot): naming them is not naming a different object.
LOOSE_CATEGORY_NAMES: dict[str, frozenset[str]] = {
    "mug": frozenset({"cup"}), "cup": frozenset({"mug", "wine_glass"}), "wine_glass": frozenset({"cup"}),
    "teapot": frozenset({"pot"}), "pot": frozenset({"teapot", "pan"}), "pan": frozenset({"pot"}),
    "spray_bottle": frozenset({"bottle"}), "bottle": frozenset({"spray_bottle"}),
}

# Words that start an exclusion ("not the blade", "avoid the spout", "don't touch the handle"); text
# normalised ("don't" -> "don t"). Multi-word cues are matched as phrases.
NEGATION_CUES = ("any hand but", "any gripper but", "anything but", "anywhere but", "any part but", "w o",
                 "not", "never", "avoid", "avoids", "avoiding", "without", "except", "excluding", "nor", "no",
                 "dont", "doesnt", "cannot", "don t", "doesn t", "didn t", "shouldn t", "mustn t", "can t", "won t",
                 "isn t", "aren t",
                 "away from", "instead of", "rather than", "other than", "apart from", "keep off", "stay off",
                 "clear of", "fingers off", "finger off", "hands off", "hand off", "nothing on", "nothing touches",
                 "nothing touching", "nothing should touch")
# What, right after a finger or part (or a list of them), rules it out when no part follows in the
# clause, after an optional modal or "is"/"are" ("should", "must", "does", ...): "the ring finger
# should not touch the mug", "thumb excluded", "the blade must not be touched", "the handle is off
# limits", "keep the index finger off", "leaving the middle free"; text normalised
# (`_NEGATED_AFTER` in llm_frontend.instruction).
NEGATION_AFTER = ("not", "never", "shouldn t", "mustn t", "doesn t", "don t", "isn t", "aren t", "won t", "can t",
                  "cannot", "excluded", "unused", "not used", "idle", "off limits", "out of bounds", "off", "out",
                  "out of it", "out of the way", "free", "away", "tucked away", "tucked in", "untouched", "no",
                  ": do not touch", ": don t touch",
                  *(f"{verb} {where}" for verb in ("stay", "stays", "remain", "remains", "left", "be left")
                    for where in ("off", "out", "clear", "free", "away", "idle", "untouched")))
# Of those, the words that also say where a part goes ("take the cap off", "handle out", "free of
# soap"): after a part they rule nothing out, and after a finger only at the end of its clause
# ("keep the index finger off", but not "with the thumb free to move").
NEGATION_AFTER_FINGER_ONLY = frozenset({"off", "out", "free", "away", "idle", "unused", "tucked away", "tucked in",
                                        "out of it", "out of the way"})
# Verbs a bare negation after a finger or part may rule out ("should not touch", "not be touched").
CONTACT_VERBS = frozenset("""touch touches touched touching contact contacts contacted contacting be used use go
    come rest press hold grip grasp grab""".split())
# Finger names only the parser reads (conversations never write them): finger -> phrases.
READER_FINGER_SYNONYMS: dict[str, tuple[str, ...]] = {
    "index": ("first finger", "fore finger"),
    "little": ("pinkie", "pinkie finger", "pinkey", "baby finger"),
}
# Finger words a misspelling is checked against (with the object's own part nouns), and ordinary
# English words one slip from a part or finger noun ("pink" / pinky), never flagged as misspelt.
FINGER_WORDS = ("thumb", "index", "middle", "little", "pinky", "pointer", "forefinger")
NOT_MISSPELT = frozenset("""pink held heat heal heap hear heed heady handled handler handily bode bony bold bods bass
    bash baste based basis bare bake nick rung rang rink rind thump spot sprout step stew seem know knot knit grid
    grin gripe shift shalt spin spiny spite cove coven covet fact fade fake fame fare blame blaze bows bowel nuzzle
    swatch muddle meddle riddle tilt lithe thumbs indexes""".split())
# Words that make "grip" a grasp ("a firm grip", "a pinch grip") rather than a part (a handle's grip).
GRIP_KIND_WORDS = frozenset("""pinch power precision firm tight strong secure good gentle light loose solid
    tripod lateral hook cylindrical spherical fingertip overhand underhand finger fingered""".split())
# Words that may sit between the parts of one excluded list ("not the handle or the rim").
LIST_GAP_WORDS = frozenset({"the", "its", "a", "an", "it", "their", "this", "that", "of", "by", "on", "at", "to",
                            "from", "near", "around", "or", "and", "nor", "either", "neither", "any", ","})
LIST_JOINERS = frozenset({"or", "and", "nor"})

# Content words that show an instruction was understood beyond a hand name (with any object,
# part, finger or position word).
GRASP_VERBS = frozenset("""grasp grasps grasped grasping grab grabs grabbed grabbing grip grips gripped gripping
    hold holds held holding pick picks picked picking lift lifts lifted lifting take takes took taking seize seizes
    seized seizing clasp clasps clasped clasping get gets getting catch catches clutch clutches carry carries
    raise raises pinch pinches pinching squeeze squeezes wrap wraps use uses using place put touch touches
    touching contact contacts move moves pull push fetch bring bringing hug cradle""".split())
OBJECT_WORDS = frozenset({"object", "item", "thing", "it", "one"})


def edit_distance(a: str, b: str) -> int:
    """Optimal-string-alignment distance: insertions, deletions, substitutions and adjacent swaps."""
    previous2, previous = None, list(range(len(b) + 1))
    for i, ca in enumerate(a, 1):
        current = [i] + [0] * len(b)
        for j, cb in enumerate(b, 1):
            current[j] = min(previous[j] + 1, current[j - 1] + 1, previous[j - 1] + (ca != cb))
            if previous2 is not None and i > 1 and j > 1 and ca == b[j - 2] and a[i - 2] == cb:
                current[j] = min(current[j], previous2[j - 2] + 1)
        previous2, previous = previous, current
    return previous[-1]


def hand_words(hand_names: Iterable[str], normalize) -> dict[str, str]:
    """Distinctive word -> hand for every hand phrase (`normalize`d): allegro, franka, barretthand, ..."""
    words: dict[str, str] = {}
    for name in hand_names:
        for phrase in hand_phrases(name):
            for word in normalize(phrase).split():
                if word not in _GENERIC_HAND_WORDS and not word.isdigit():
                    words.setdefault(word, name)
    return words


def split_fused_hand(word: str, words: Mapping[str, str]) -> str | None:
    """ "allegrohand" -> "allegro hand" when the stem is a hand word or near one; else None."""
    for noun in HAND_NOUNS:
        stem = word[: -len(noun)]
        if word.endswith(noun) and len(stem) >= 3 and (stem in words or hand_typo(stem, words)):
            return f"{stem} {noun}"
    return None


def hand_typo(word: str, words: Mapping[str, str]) -> tuple[str, str] | None:
    """(hand word, hand) that `word` is a likely misspelling of ("kinnova" -> ("kinova", "jaco")), or None.

    A word is a typo when it is not itself a hand word, has at least `_MIN_TYPO_LENGTH` letters, is
    not a plural of a hand word or a listed English word, and is within 1 edit of a hand word of up
    to 7 letters (2 edits for longer ones: "barethand").
    """
    if word in words or len(word) < _MIN_TYPO_LENGTH or not word.isalpha() or word in _NOT_TYPOS:
        return None
    best = None
    for known, hand in words.items():
        if word in (known + "s", known + "es"):
            return None
        limit = 1 if len(known) <= 7 else 2
        if abs(len(word) - len(known)) > limit:  # the distance is at least the length difference
            continue
        distance = edit_distance(word, known)
        if distance <= limit and (best is None or distance < best[0]):
            best = (distance, known, hand)
    return best[1:] if best else None


@lru_cache(maxsize=1)
def library_part_phrases() -> frozenset[str]:
    """Every part noun known anywhere (unnormalised, "_" as space): each library category's parts
    with their synonyms, generic synonyms and `EXTRA_PART_NOUNS`, minus `COMMON_PART_WORDS` and the
    position words (those are read through `POSITION_PARTS`)."""
    from graspopt.annotate import part_phrases
    from graspopt.objects import category_info

    phrases = set(EXTRA_PART_NOUNS)
    for entry in category_info():
        for part in entry["parts"]:
            phrases.update(part_phrases(part, entry["parts"], entry["name"]))
    for part, synonyms in PART_SYNONYMS.items():
        phrases.update((part, *synonyms))
    for synonyms in PART_SYNONYMS_BY_CATEGORY.values():
        phrases.update(synonyms)
    phrases = {re.sub(r"_", " ", p) for p in phrases}
    return frozenset(phrases - COMMON_PART_WORDS - set(POSITION_PARTS))


@lru_cache(maxsize=1)
def category_words() -> frozenset[str]:
    """Every word of every category noun ("mug", "coffee", "wine", "glass", ...)."""
    return frozenset(word for phrases in CATEGORY_SYNONYMS.values() for phrase in phrases
                     for word in re.split(r"[\s_-]+", phrase.lower()) if len(word) > 2 and word not in {"with", "without"})
