"""Pressing inside the grasp program (`graspopt.press`, ``ProgramConfig.press``): the closing
direction, the press cosine and its Jacobian, and the switch that keeps a projected grasp's
closing motion pointed into the surface."""

import dataclasses

import numpy as np
import pytest

from graspopt import hands, press
from graspopt.synthesis import ProgramConfig, ProgramFailure
from tests.test_quality import numeric_gradient, panda_mug_start  # noqa: F401  (a fixture)


def test_press_is_off_by_default_and_unknown_settings_are_rejected():
    assert ProgramConfig().press == "none"
    with pytest.raises(ValueError, match="constraint"):
        ProgramConfig(press="squeeze")
    with pytest.raises(ValueError):
        ProgramConfig(press="constraint", press_cosine=1.5)
    with pytest.raises(ValueError):
        ProgramConfig(press="cost", press_normal="vertex")


def test_closing_velocity_moves_each_follower_by_its_coupling_ratio_in_the_closing_direction():
    spec = hands.load_hand_spec("barrett")
    velocity = press.closing_velocity(spec, prismatic=set())
    names = list(spec.joint_names)
    closing = np.asarray(spec.closed_pose) - np.asarray(spec.open_pose)
    for coupling in spec.couplings:
        leader, follower = names.index(coupling.leader), names.index(coupling.follower)
        assert velocity[follower] == pytest.approx(coupling.ratio * velocity[leader])
    moving = [names.index(n) for n in spec.independent_joint_names if abs(closing[names.index(n)]) > 1e-9]
    assert moving and all(np.sign(velocity[i]) == np.sign(closing[i]) for i in moving)
    assert all(abs(velocity[i]) == pytest.approx(press.CLOSING_STEP_RAD) for i in moving)


def test_hinge_cost_charges_only_the_shortfall_and_its_gradient_matches_finite_differences():
    jacobian = np.array([[1.0, 2.0], [0.5, -1.0]])
    value, gradient = press.hinge_cost(np.array([0.2, 0.9]), jacobian, minimum=0.5, weight=10.0)
    assert value == pytest.approx(10.0 * 0.3 ** 2)
    cost = lambda x: press.hinge_cost(np.array([0.2, 0.9]) + jacobian @ x, jacobian, 0.5, 10.0)[0]  # noqa: E731
    assert np.allclose(gradient, numeric_gradient(cost, np.zeros(2), step=1e-7), atol=1e-6)


def _terms_at(program, pose, targets, normal):
    plant = program.scene.plant
    q = program.scene.plant_positions(pose.X_OH, pose.q, base=plant.GetPositions(program.plant_context))
    plant.SetPositions(program.plant_context, q)
    program.config = dataclasses.replace(ProgramConfig(), press="constraint", press_normal=normal)
    return q, press.press_terms(program, targets)


@pytest.mark.parametrize("normal", ["mesh", "field"])
def test_press_cosine_jacobian_matches_finite_differences_in_float_and_autodiff(panda_mug_start, normal):  # noqa: F811
    from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

    bench, start, targets = panda_mug_start
    program = bench.program
    original = program.config
    try:
        q, terms = _terms_at(program, start, targets, normal)
        cosines, jacobian = terms.cosines_and_jacobian(q)
        assert len(cosines) == 2 and np.all(np.abs(cosines) <= 1.0 + 1e-9)
        numeric = np.array([numeric_gradient(lambda x, i=i: terms.cosines_and_jacobian(x)[0][i], q, step=1e-6)
                            for i in range(len(cosines))])
        assert np.allclose(jacobian, numeric, rtol=1e-3, atol=1e-4)
        autodiff = terms.constraint(InitializeAutoDiff(q).reshape(-1))
        assert np.allclose(ExtractValue(autodiff).reshape(-1), cosines)
        assert np.allclose(ExtractGradient(autodiff), jacobian)
    finally:
        program.config = original


def test_press_cosine_equals_the_static_pressing_feature_on_a_prismatic_finger(panda_mug_start):  # noqa: F811
    """A Panda finger slides along one prismatic joint, so the carried closing direction is exact
    and the NLP's cosine (mesh normals) is `candidate.pressing` of the projected grasp."""
    from graspopt.candidate import pressing

    bench, start, targets = panda_mug_start
    program = bench.program
    original = program.config
    try:
        program.config = ProgramConfig()
        projected = program.project(start, targets)
        q, terms = _terms_at(program, projected, targets, "mesh")
        cosines = dict(zip([name.split("/")[0] for name in terms.names], terms.cosines_and_jacobian(q)[0]))
        measured = bench.analyzer.measure(projected.X_OH, projected.q)
        feature = pressing(bench.kinematics, bench.spec, projected.X_OH, projected.q, measured["contact_details"],
                           prismatic=set(bench.spec.joint_names))
        assert set(cosines) == set(feature) == {"left", "right"}
        assert all(cosines[finger] == pytest.approx(feature[finger], abs=1e-3) for finger in cosines)
    finally:
        program.config = original


def test_press_constraint_raises_the_press_cosine_of_a_projected_grasp_without_penetration():
    """On seeded attempts of the Jaco on the book, the first projection whose target contacts
    slide (a cosine below 0.45) and that the press NLP solves ends with every cosine >= 0.5, no
    penetration beyond the acceptance limit and every target still within 1 mm."""
    from graspopt import objects
    from graspopt.attempt import BatchTask, _start, _tools, batch_seed
    from graspopt.synthesize import SynthesisConfig

    task = BatchTask("jaco", objects.make_object("book", 0).object_id, 0, 0, SynthesisConfig())
    tools = _tools(task)
    bench, rng = tools[3], batch_seed(task)
    plain_program = bench.program_for(ProgramConfig())
    press_program = bench.program_for(ProgramConfig(press="constraint", press_cosine=0.5))
    for attempt in range(8):
        _, closed = _start(task, rng, attempt, tools)
        if closed is None or isinstance(closed, ProgramFailure):
            continue
        targets = plain_program.contact_targets(closed[0])
        plain = plain_program.project(closed[0], targets)
        if len(targets) < 2 or isinstance(plain, ProgramFailure):
            continue
        q_plain, terms = _terms_at(plain_program, plain, targets, "mesh")  # as the press NLP builds them
        plain_program.config = ProgramConfig()
        before = terms.cosines_and_jacobian(q_plain)[0]
        if before.min() >= 0.45:
            continue
        pressed = press_program.project(closed[0], targets)
        q_pressed = press_program.scene.plant_positions(pressed.X_OH, pressed.q, base=q_plain)
        after = terms.cosines_and_jacobian(q_pressed)[0]
        if np.allclose(after, before):
            continue  # the press NLP did not solve; the plain projection was kept
        assert after.min() >= 0.5 - 1e-4 and after.min() > before.min() + 0.05
        assert bench.analyzer.measure(pressed.X_OH, pressed.q)["penetration_cm"] <= 0.1
        distances = {(pair.hand_geometry, pair.object_geometry): pair.distance_m
                     for pair in bench.query.hand_object_distances(pressed.X_OH, pressed.q, 0.01)}
        gaps = [distances[t.hand_geometry, t.object_geometry] for t in targets]
        # [0, 1 mm] up to 0.1 mm: the stalled point SNOPT keeps is feasible to its scaled tolerance,
        # and the wrist quaternion is renormalised after the solve.
        assert all(-1e-4 <= gap <= 1e-3 + 1e-4 for gap in gaps), gaps
        return
    pytest.fail("no sliding projection that the press NLP solved in 8 attempts")


def test_press_none_never_builds_the_press_terms(panda_mug_start, monkeypatch):  # noqa: F811
    bench, start, targets = panda_mug_start
    monkeypatch.setattr(press, "add_press_terms", lambda *a: (_ for _ in ()).throw(AssertionError))
    assert not isinstance(bench.program_for(ProgramConfig()).project(start, targets), ProgramFailure)
