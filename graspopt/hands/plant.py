"""A hand as a Drake MultibodyPlant: parse its SDF (floating root H, couplings as SAP couplers)
and check that the plant and the spec agree."""

from __future__ import annotations

import re

import numpy as np
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import DiscreteContactSolver, MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

from graspopt.hands.spec import SPEC_FILE, HandError, HandSpec

def _supports_couplers(plant: MultibodyPlant) -> bool:
    return plant.time_step() > 0 and plant.get_discrete_contact_solver() == DiscreteContactSolver.kSap


def add_hand_to_plant(plant: MultibodyPlant, spec: HandSpec, model_name: str | None = None, *,
                      allow_uncoupled: bool = False) -> ModelInstanceIndex:
    """Parses the hand SDF into `plant` (not finalized); the root body H stays free (floating base).

    Couplings become Drake coupler constraints, which need a discrete plant using the SAP solver
    (`MultibodyPlant(time_step > 0)`; Drake 1.51's default approximation kLagged already uses SAP).

    Args:
        plant: an unfinalized plant, registered with a SceneGraph if geometry is needed.
        spec: the hand spec.
        model_name: model instance name (default: the SDF model name); needed for several copies.
        allow_uncoupled: on a plant without SAP, parse without coupler constraints instead of
            raising (for optimisation in reduced coordinates, where `coupling_matrix` holds them).

    Returns:
        The hand's model instance.
    """
    if plant.is_finalized():
        raise HandError("add_hand_to_plant needs an unfinalized plant")
    parser = Parser(plant)
    if spec.couplings and not _supports_couplers(plant):
        if not allow_uncoupled:
            raise HandError(f"hand '{spec.name}' has couplings, which need a discrete SAP plant: use "
                            "MultibodyPlant(time_step=...) with DiscreteContactApproximation kSap/kLagged/kSimilar, "
                            "or pass allow_uncoupled=True")
        text = _absolute_uris(re.sub(r"<drake:mimic\b[^>]*?(?:/>|>\s*</drake:mimic>)", "", spec.sdf_path.read_text()), spec.sdf_path.parent)
        models = _parsed(spec, lambda: parser.AddModelsFromString(text, "sdf"))
    else:
        models = _parsed(spec, lambda: parser.AddModels(str(spec.sdf_path)))
    if len(models) != 1:
        raise HandError(f"{spec.sdf_path}: expected exactly one <model>, got {len(models)}")
    model = models[0]
    if model_name is not None:
        plant.RenameModelInstance(model, model_name)
    _check_plant_matches_spec(plant, model, spec)
    return model


def _absolute_uris(sdf_text: str, folder) -> str:
    """The SDF text with each relative ``<uri>`` (a mesh file) made an absolute path under
    ``folder``: text parsed from a string has no folder of its own to resolve them against."""
    def absolute(match: re.Match) -> str:
        uri = match[1].strip()
        if "://" in uri or uri.startswith("/"):
            return match[0]
        return f"<uri>file://{(folder / uri).resolve()}</uri>"

    return re.sub(r"<uri>([^<]*)</uri>", absolute, sdf_text)


def _parsed(spec: HandSpec, parse):
    """Drake's parse of the hand SDF; its refusal (a missing mesh, a lower limit above the upper,
    malformed XML) becomes a `HandError` naming the file, not a traceback."""
    try:
        return parse()
    except RuntimeError as error:
        detail = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise HandError(f"{spec.sdf_path}: Drake could not parse the hand: {detail}") from None


def _check_plant_matches_spec(plant: MultibodyPlant, model: ModelInstanceIndex, spec: HandSpec) -> None:
    if not plant.HasBodyNamed(spec.hand_frame, model):
        raise HandError(f"{spec.sdf_path}: no link named hand_frame '{spec.hand_frame}'")
    for j in spec.joints:
        if not plant.HasJointNamed(j.name, model):
            raise HandError(f"{spec.sdf_path}: spec joint '{j.name}' is not in the SDF")
        joint = plant.GetJointByName(j.name, model)
        sdf_limits = (joint.position_lower_limits()[0], joint.position_upper_limits()[0])
        if not np.allclose(sdf_limits, (j.lower, j.upper), atol=1e-9):
            raise HandError(f"{spec.folder / SPEC_FILE}: limits of {j.name} {(j.lower, j.upper)} differ from SDF {sdf_limits}")
    _check_mimics_match_couplings(spec)
    body_names = {plant.get_body(b).name() for b in plant.GetBodyIndices(model)}
    for link in {c.link for c in spec.contact_candidates} | {t[0] for t in spec.fingertips.values()} | \
            {link for links in spec.fingers.values() for link in links}:
        if link not in body_names:
            raise HandError(f"{spec.folder / SPEC_FILE}: link '{link}' is not in {spec.sdf_path.name}")


# Either quote, and a mimic element written self-closed or with a closing tag.
_JOINT = re.compile(r"""<joint\b[^>]*\bname=(["'])(.+?)\1[^>]*>(.*?)</joint>""", re.S)
_MIMIC = re.compile(r"<drake:mimic\b([^>]*?)/?>")
_ATTRIBUTE = re.compile(r"""(\w+)\s*=\s*(["'])(.*?)\2""")


def _check_mimics_match_couplings(spec: HandSpec) -> None:
    """The SDF's ``drake:mimic`` elements (simulated as couplers) must be the spec's couplings
    (used by the program and written into the records): the same follower, leader, ratio, offset."""
    mimics = {}
    for _, name, body in _JOINT.findall(spec.sdf_path.read_text()):
        mimic = _MIMIC.search(body)
        if mimic:
            attributes = {key: value for key, _, value in _ATTRIBUTE.findall(mimic[1])}
            mimics[name] = (attributes.get("joint"), float(attributes.get("multiplier", 1.0)),
                            float(attributes.get("offset", 0.0)))
    couplings = {c.follower: (c.leader, c.ratio, c.offset) for c in spec.couplings}
    for follower in sorted(set(mimics) | set(couplings)):
        sdf, ours = mimics.get(follower), couplings.get(follower)
        if sdf is None or ours is None or sdf[0] != ours[0] or not np.allclose(sdf[1:], ours[1:], atol=1e-9):
            def said(value):
                return "nothing" if value is None else f"{follower} = {value[1]:g} * {value[0]} + {value[2]:g}"
            raise HandError(f"{spec.folder / SPEC_FILE}: coupling of {follower}: the spec says {said(ours)}, the SDF's "
                            f"drake:mimic says {said(sdf)}; they must agree (the simulation follows the SDF)")


def joint_position_indices(plant: MultibodyPlant, model: ModelInstanceIndex, spec: HandSpec) -> np.ndarray:
    """Index in the plant's full q of each spec joint, in spec order; (num_joints,) int."""
    return np.array([plant.GetJointByName(n, model).position_start() for n in spec.joint_names], dtype=int)


# ----------------------------------------------------------------------------- kinematics
