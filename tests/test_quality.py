"""Grasp quality inside the program (`graspopt.quality`): the force-closure energy, its gradient,
the smooth normal field, and the `ProgramConfig.quality` switch."""

import dataclasses

import numpy as np
import pytest

from graspopt.quality import NormalField, wrench_energy
from graspopt.synthesis import ProgramConfig, ProgramFailure


def sphere_field(radius=0.05, count=4000, sigma=0.004):
    rng = np.random.default_rng(0)
    normals = rng.normal(size=(count, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return NormalField(radius * normals, normals, sigma), radius


def numeric_gradient(function, x, step=1e-7):
    gradient = np.zeros_like(x)
    for index in np.ndindex(x.shape):
        delta = np.zeros_like(x)
        delta[index] = step
        gradient[index] = (function(x + delta) - function(x - delta)) / (2 * step)
    return gradient


def test_wrench_energy_gradient_matches_finite_differences():
    rng = np.random.default_rng(1)
    points, normals = rng.normal(size=(3, 3)) * 0.04, rng.normal(size=(3, 3))
    center, rho = np.array([0.01, -0.02, 0.0]), 0.05
    _, d_points, d_normals = wrench_energy(points, normals, center, rho)
    assert np.allclose(d_points, numeric_gradient(lambda p: wrench_energy(p, normals, center, rho)[0], points), atol=1e-6)
    assert np.allclose(d_normals, numeric_gradient(lambda n: wrench_energy(points, n, center, rho)[0], normals), atol=1e-6)


def test_antipodal_pair_has_lower_energy_than_a_same_side_pair():
    center = np.zeros(3)
    antipodal = wrench_energy(np.array([[0.03, 0, 0], [-0.03, 0, 0]]), np.array([[1.0, 0, 0], [-1.0, 0, 0]]), center, 0.03)
    same_side = wrench_energy(np.array([[0.03, 0.01, 0], [0.03, -0.01, 0]]), np.array([[1.0, 0, 0], [1.0, 0, 0]]),
                              center, 0.03)
    assert antipodal[0] == pytest.approx(0.0, abs=1e-12)
    assert same_side[0] > 0.9


def test_normal_field_is_radial_on_a_sphere_and_its_jacobian_matches_finite_differences():
    field, radius = sphere_field()
    p = radius * np.array([0.6, 0.0, 0.8])
    n, dn_dp = field.evaluate(p)
    assert np.degrees(np.arccos(np.clip(n @ np.array([0.6, 0.0, 0.8]), -1, 1))) < 3.0
    numeric = np.column_stack([(field.evaluate(p + 1e-7 * e)[0] - field.evaluate(p - 1e-7 * e)[0]) / 2e-7 for e in np.eye(3)])
    assert np.allclose(dn_dp, numeric, atol=1e-4)
    # On a sphere the normal turns at 1/radius per metre along the surface.
    tangent = np.array([0.8, 0.0, -0.6])
    assert np.linalg.norm(dn_dp @ tangent) == pytest.approx(1.0 / radius, rel=0.2)


def test_normal_field_far_from_the_surface_falls_back_to_the_nearest_normal():
    field, radius = sphere_field()
    n, dn_dp = field.evaluate(np.array([0.0, 0.0, 3 * radius]))
    assert n @ np.array([0.0, 0.0, 1.0]) > 0.99 and not dn_dp.any()


def test_program_config_rejects_an_unknown_quality_method():
    assert ProgramConfig().quality == "none"
    with pytest.raises(ValueError, match="wrench"):
        ProgramConfig(quality="epsilon")
    with pytest.raises(ValueError):
        ProgramConfig(quality="wrench", quality_weight=-1.0)


@pytest.fixture(scope="module")
def panda_mug_start():
    from graspopt import objects
    from graspopt.synthesis import grip_direction
    from graspopt.workbench import get_workbench

    bench = get_workbench("panda", objects.make_object("mug", 0).object_id)
    program = bench.program
    surface = bench.surface
    body = np.flatnonzero(np.asarray(surface.part_names)[surface.labels] == "body")
    for pick in body[::97]:
        p, n = surface.points_O[pick], surface.normals_O[pick]
        grip = grip_direction(surface.points_O[body], p, n, normals_O=surface.normals_O[body])
        start = program.initialise(p, n, [0.0, np.pi], grip)
        if isinstance(start, ProgramFailure):
            continue
        targets = program.contact_targets(start)
        if len(targets) == 2:
            return bench, start, targets
    pytest.skip("no two-finger start on the mug")


def _positions(program, pose):
    plant = program.scene.plant
    return program.scene.plant_positions(pose.X_OH, pose.q, base=plant.GetPositions(program.plant_context))


def _cost_at(program, pose, targets):
    """(q, the program's quality cost with its contacts carried from ``pose``)."""
    q = _positions(program, pose)
    program.scene.plant.SetPositions(program.plant_context, q)
    return q, program.quality_cost(targets)


def test_wrench_cost_gradient_matches_finite_differences_in_float_and_autodiff(panda_mug_start):
    from pydrake.autodiffutils import InitializeAutoDiff

    bench, start, targets = panda_mug_start
    program = bench.program
    q, cost = _cost_at(program, start, targets)
    value, gradient = cost.energy_and_gradient(q)
    assert cost(q) == pytest.approx(value)
    numeric = numeric_gradient(lambda x: cost.energy_and_gradient(x)[0], q, step=1e-6)
    assert np.allclose(gradient, numeric, rtol=1e-3, atol=1e-4)
    autodiff = cost(InitializeAutoDiff(q).reshape(-1))
    assert autodiff.value() == pytest.approx(value) and np.allclose(autodiff.derivatives(), gradient)


def test_quality_switch_adds_the_energy_and_lowers_it(panda_mug_start, monkeypatch):
    bench, start, targets = panda_mug_start
    program = bench.program
    original = program.config
    try:
        program.config = ProgramConfig()
        calls = []
        monkeypatch.setattr(program, "quality_cost", lambda t: calls.append(t) or (_ for _ in ()).throw(AssertionError))
        plain = program.project(start, targets)
        assert not isinstance(plain, ProgramFailure) and not calls  # "none" never builds the energy
        monkeypatch.undo()
        program.config = dataclasses.replace(ProgramConfig(), quality="wrench")
        improved = program.project(start, targets)
        assert not isinstance(improved, ProgramFailure)
        _, cost = _cost_at(program, plain, targets)  # the quality NLP carries the contacts from the plain projection
        assert cost.energy_and_gradient(_positions(program, improved))[0] < cost.energy_and_gradient(_positions(program, plain))[0]
        assert bench.analyzer.measure(improved.X_OH, improved.q)["penetration_cm"] <= 0.1
    finally:
        program.config = original


def test_a_judge_that_prefers_the_plain_projection_keeps_it(panda_mug_start):
    bench, start, targets = panda_mug_start
    program = bench.program_for(ProgramConfig(quality="wrench"))
    plain = bench.program_for(ProgramConfig()).project(start, targets)
    ratings = iter([1.0, 0.0])  # project asks for the plain pose first, then the quality pose
    kept = program.project(start, targets, judge=lambda pose: next(ratings))
    assert np.allclose(kept.X_OH.GetAsMatrix4(), plain.X_OH.GetAsMatrix4()) and np.allclose(kept.q, plain.q)


def test_synthesis_runs_the_program_with_its_program_config(monkeypatch):
    from graspopt import objects
    from graspopt.synthesis import GraspProgram
    from graspopt.synthesize import BatchTask, SynthesisConfig, run_batch

    seen = []
    original = GraspProgram.project
    monkeypatch.setattr(GraspProgram, "project", lambda self, *a, **k: seen.append(self.config) or original(self, *a, **k))
    config = SynthesisConfig(attempts_per_batch=2, program=ProgramConfig(quality="wrench", quality_weight=0.5))
    run_batch(BatchTask("barrett", objects.make_object("can", 0).object_id, 0, 0, config))
    assert seen and all(c == config.program for c in seen)


@pytest.mark.parametrize("rounds", [0, True, 1.5])
def test_quality_rounds_must_be_a_positive_integer(rounds):
    with pytest.raises(ValueError, match="quality_rounds"):
        ProgramConfig(quality="wrench", quality_rounds=rounds)


def test_further_quality_rounds_run_only_while_again_says_so_each_from_the_last_pose(panda_mug_start, monkeypatch):
    bench, start, targets = panda_mug_start
    program = bench.program_for(ProgramConfig(quality="wrench", quality_rounds=3))
    guesses, asked = [], []
    original = type(program)._solve

    def counting(self, start, targets, guess, stage="quality", **kwargs):
        solved = original(self, start, targets, guess, stage, **kwargs)
        guesses.append((guess, solved))
        return solved

    monkeypatch.setattr(type(program), "_solve", counting)
    program.project(start, targets, again=lambda pose: asked.append(pose) or True)
    assert len(guesses) == 4 and len(asked) == 2  # the plain NLP, then three quality rounds
    for (_, before), (guess, _) in zip(guesses[1:], guesses[2:]):
        assert guess is before  # each round starts from the pose the last one returned
    guesses.clear()
    program.project(start, targets, again=lambda pose: False)
    assert len(guesses) == 2
    guesses.clear()
    program.project(start, targets)  # no again: one quality NLP, as before quality_rounds
    assert len(guesses) == 2
