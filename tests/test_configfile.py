"""`graspopt.configfile.load_config`: YAML to typed, nested, frozen dataclasses; mistakes named."""

import dataclasses

import pytest

import graspopt  # noqa: F401
from graspopt.candidate import LiftScreenConfig
from graspopt.cli import UserError
from graspopt.configfile import load_config
from graspopt.refine import RefineConfig
from graspopt.synthesize import SynthesisConfig


def test_nested_dataclasses_tuples_and_floats_are_built_from_yaml(tmp_path):
    path = tmp_path / "refine.yaml"
    path.write_text("restarts: 2\nfar_m: 1\nprogram: {max_iterations: 50}\nacceptance: {max_fc_residual: 0.2}\n")
    config = load_config(path, RefineConfig)
    assert config.restarts == 2 and config.far_m == 1.0 and isinstance(config.far_m, float)
    assert config.program.max_iterations == 50 and config.program.standoff_m == RefineConfig().program.standoff_m
    assert config.acceptance.max_fc_residual == 0.2
    assert load_config({}, RefineConfig) == RefineConfig()


@pytest.mark.parametrize("text, message", [
    ("restartz: 2\n", r"refine.yaml: unknown keys \['restartz'\]"),
    ("program: {max_iterations: many}\n", r"refine.yaml: program.max_iterations: expected int, got 'many'"),
    ("restarts: true\n", "restarts: expected int, got True"),
    ("acceptance: 3\n", "acceptance: expected a mapping of AcceptanceConfig keys"),
    ("program: {unknown: 1}\n", r"unknown keys \['program.unknown'\]"),
])
def test_unknown_keys_and_wrong_types_name_the_file_and_the_key(tmp_path, text, message):
    path = tmp_path / "refine.yaml"
    path.write_text(text)
    with pytest.raises(UserError, match=message):
        load_config(path, RefineConfig)


def test_literals_optionals_and_mappings_of_the_synthesis_config():
    config = load_config({"starts": "antipodal", "part": None, "contacts": {"thumb": "handle"},
                          "antipodal": {"advance": True}}, SynthesisConfig)
    assert config.starts == "antipodal" and config.contacts == {"thumb": "handle"} and config.antipodal.advance
    with pytest.raises(UserError, match="starts: 'sideways' is not one of auto, surface, antipodal"):
        load_config({"starts": "sideways"}, SynthesisConfig)
    with pytest.raises(UserError, match="contacts: expected"):
        load_config({"contacts": ["thumb"]}, SynthesisConfig)


def test_a_nested_key_changes_only_that_key_of_the_enclosing_default():
    config = load_config({"program": {"max_iterations": 40}, "screen": {"min_score": 1}}, SynthesisConfig)
    assert config.program == dataclasses.replace(SynthesisConfig().program, max_iterations=40)
    assert config.program.quality == "wrench" and config.screen.candidates == 5 and config.screen.min_score == 1
    assert config.screen.simulate == 5


def test_lowering_the_candidates_alone_keeps_the_screen_valid():
    config = load_config({"screen": {"candidates": 1}}, SynthesisConfig)
    assert config.screen == LiftScreenConfig(candidates=1)  # the legacy screen, as the mini config pins it


def test_a_missing_file_is_a_user_error(tmp_path):
    with pytest.raises(UserError, match="config file not found"):
        load_config(tmp_path / "absent.yaml", RefineConfig)
