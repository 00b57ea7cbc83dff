"""One acceptance rule for a projected grasp, shared by synthesis and the post-solver.

A grasp the Drake program returns is kept (synthesis) or called refined (refine) only if its
static measurements (`graspopt.evaluate.GraspAnalyzer.measure`) pass `check`: no penetration
beyond a limit (two-sided, see `graspopt.metrics.Penetration`), a force-closure QP residual below
a limit with enough fingers in contact, and, when an instruction asks for them, the part and the
finger-to-part contacts. The simulated lift (`graspopt.verification`) comes after, and only for
grasps that pass here.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from graspopt.record import ANY_PART, part_matches

# The project's physical constants that more than one layer uses.
FRICTION = 0.6  # Coulomb friction of every hand/object pair: program, force closure, simulation
MAX_PENETRATION_CM = 0.1  # two-sided penetration of an accepted grasp, cm
MAX_FC_RESIDUAL = 0.3  # force-closure QP residual of an accepted grasp (unit normal force)
MIN_CONTACT_FINGERS = 2  # distinct fingers (palm excluded) in contact, capped at the hand's count


@dataclass(frozen=True)
class AcceptanceConfig:
    """Limits of the acceptance rule.

    Attributes:
        max_penetration_cm: accepted grasps penetrate at most this much (cm), measured both ways
            (hand samples inside the object, object samples inside the hand).
        max_fc_residual: accepted grasps have a force-closure QP residual at most this.
        min_contact_fingers: accepted grasps touch the object with at least this many fingers
            (capped at the hand's finger count; the palm counts as one).
        min_epsilon: if set, accepted grasps have a Ferrari-Canny epsilon (`measured["epsilon"]`,
            unit normal forces, torques in metres) above this: 0 asks for force closure proper,
            not only a small QP residual. None: epsilon is not tested.
    """

    max_penetration_cm: float = MAX_PENETRATION_CM
    max_fc_residual: float = MAX_FC_RESIDUAL
    min_contact_fingers: int = MIN_CONTACT_FINGERS
    min_epsilon: float | None = None

    def needed_fingers(self, num_fingers: int) -> int:
        return min(self.min_contact_fingers, num_fingers)


@dataclass(frozen=True)
class Rejection:
    """Why a grasp was not accepted: a statistics ``key`` and a sentence for people."""

    key: str
    message: str

    def __str__(self) -> str:
        return self.message


def check(measured: Mapping[str, Any], config: AcceptanceConfig, num_fingers: int, *,
          part: str | None = None, contacts: Mapping[str, str] | None = None,
          other_parts: Sequence[str] = (), idle_fingers: Sequence[str] = (),
          excluded_parts: Sequence[str] = ()) -> Rejection | None:
    """The first acceptance test ``measured`` fails, or None if it passes them all.

    Args:
        measured: `GraspAnalyzer.measure` output (penetration_cm, fc_residual, epsilon, contacts,
            contact_details).
        config: the limits.
        num_fingers: the hand's finger count.
        part: if set, every finger (and the palm, if it touches) must touch this part more than
            any other (`graspopt.metrics.finger_part_map`).
        other_parts: with ``part``, further parts the instruction asks for ("by the body, bottom
            and rim"): each finger may touch one of them most instead, and ``part`` must still be
            the part some finger (or the palm) touches most.
        contacts: if set, finger -> part contacts the grasp must make (`graspopt.record.ANY_PART`:
            the finger touches the object, on any part).
        idle_fingers: fingers that must not touch the object ("without the little finger").
        excluded_parts: parts no link of the hand (palm included) may touch at all ("not by the
            blade"): one contact on one of them rejects the grasp, even where the link touches
            another part more.
    """
    if measured["penetration_cm"] > config.max_penetration_cm:
        return Rejection("penetrating", f"penetration {measured['penetration_cm']:.3f} cm > "
                                        f"{config.max_penetration_cm:g} cm")
    # Assumes: links without a finger count as one "palm" finger, as synthesis always counted them.
    in_contact = set(measured["contacts"])
    needed = config.needed_fingers(num_fingers)
    if len(in_contact) < needed:
        return Rejection("not_force_closure", f"{len(in_contact)} fingers in contact < {needed}")
    if measured["fc_residual"] > config.max_fc_residual:
        return Rejection("not_force_closure", f"force-closure residual {measured['fc_residual']:.3f} > "
                                              f"{config.max_fc_residual:g}")
    if config.min_epsilon is not None and not measured["epsilon"] > config.min_epsilon:
        return Rejection("not_force_closure", f"Ferrari-Canny epsilon {measured['epsilon']:.4f} <= "
                                              f"{config.min_epsilon:g}")
    if part:  # as the dataset's mid-level annotation reads a grasp: each finger by the part it touches most
        asked = {part, *other_parts}
        off = sorted({touched for touched in measured["contacts"].values() if touched not in asked})
        if off:
            return Rejection("off_part", f"fingers touch {', '.join(off)}, not only the {' or '.join([part, *other_parts])}")
        held = set(measured["contacts"].values())
        if part not in held:  # the first part asked for is held, as the annotation would describe the grasp
            return Rejection("off_part", f"no finger holds the {part} (they hold the {', '.join(sorted(held))})")
    if contacts:
        wrong = {finger: want for finger, want in contacts.items() if not part_matches(want, measured["contacts"].get(finger))}
        if wrong:
            return Rejection("wrong_contacts", "missing contacts " + ", ".join(
                f"{f}:{'any part' if p == ANY_PART else p}" for f, p in sorted(wrong.items())))
    on_excluded = sorted({detail["part"] for detail in measured["contact_details"]} & set(excluded_parts)) \
        if excluded_parts else []
    if on_excluded:
        return Rejection("off_part", f"touches the {', '.join(on_excluded)}, asked to keep off")
    touching = [finger for finger in idle_fingers if finger in measured["contacts"]]
    if touching:
        return Rejection("wrong_contacts", f"{', '.join(touching)} touching, asked not to")
    return None
