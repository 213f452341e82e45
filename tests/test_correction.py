import numpy as np
import pytest

from conftest import perturbed, valley_scene
from origami_anim import correct, interpolate, resolve_keyframes, run
from origami_anim.correction import CorrectionError, carry_weights
from origami_anim.metrics.gaps import gap_energy, gap_stats
from origami_anim.interpolation import frame_schedule, key_frame_indices
from origami_anim.model.poses import orthonormality_error
from origami_anim.model.scene import Effect
from origami_anim.solvers.spring_hinge import StabilityError


def raw_frames(scene):
    return interpolate(scene, resolve_keyframes(scene))


@pytest.mark.parametrize("which", ["petal_scene", "paper_scene"])
def test_shipped_petal_settings_shrink_the_gap_on_every_inbetween(which, request):
    result = run(request.getfixturevalue(which))
    raw, corrected = result.raw_metrics.gap_max, result.corrected_metrics.gap_max
    inbetween = ~frame_schedule(result.scene).at_key  # not a key nor a held copy of one
    assert (corrected[inbetween] < raw[inbetween]).all()
    assert corrected[result.key_frames].max() < 1e-12  # keys stay exact


@pytest.mark.parametrize("solver", ["explicit", "projection"])
def test_faces_stay_exactly_rigid(petal_scene, solver):
    scene = petal_scene.with_correction(solver=solver, iterations=300, carry=False)
    raw = raw_frames(scene)
    result = correct(scene, perturbed(raw[::20], 0.05, 0.2))
    assert orthonormality_error(result.poses.rot) < 1e-12
    assert np.allclose(np.linalg.norm(result.poses.rot, axis=-1), 1, atol=1e-14)


@pytest.mark.parametrize("solver", ["explicit", "projection"])
def test_carry_off_corrects_every_frame_alone(petal_scene, solver):
    scene = petal_scene.with_correction(solver=solver, carry=False)
    raw = raw_frames(scene)
    together = correct(scene, raw).corners
    alone = correct(scene, raw[30:31]).corners
    assert np.allclose(together[30], alone[0], atol=1e-12)


def test_carry_weights_reach_zero_at_keys(petal_scene):
    w = carry_weights(petal_scene)
    assert len(w) == petal_scene.n_frames
    assert (w[key_frame_indices(petal_scene)] == 0).all()
    schedule = frame_schedule(petal_scene)
    first = int(np.argmin(schedule.at_key))  # the first in-between, after the first key's hold
    assert (w[:first] == 0).all() and np.isclose(w[first], 1 - schedule.t[first])  # keeps all but its share of the way


def test_carry_accumulates_the_correction(petal_scene):
    raw = raw_frames(petal_scene)
    carried = correct(petal_scene, raw, petal_scene.correction.with_(carry=True))
    alone = correct(petal_scene, raw, petal_scene.correction.with_(carry=False))
    p = petal_scene.pattern
    assert gap_stats(p, carried.corners)[0].mean() < gap_stats(p, alone.corners)[0].mean()


def test_projection_energy_never_rises(petal_scene):
    scene = petal_scene.with_correction(solver="projection", carry=False)
    start = perturbed(raw_frames(scene)[::10], 0.05, 0.2, seed=3)
    p = scene.pattern
    energies = [gap_energy(p, start.corners(p))]
    current = start
    for _ in range(25):
        current = correct(scene, current, scene.correction.with_(iterations=1)).poses
        energies.append(gap_energy(p, current.corners(p)))
    energies = np.array(energies)
    assert (np.diff(energies, axis=0) <= 1e-12 * energies[:-1] + 1e-15).all()
    assert (energies[-1] < 0.05 * energies[0]).all()


def test_until_gap_stops_each_frame_when_closed(petal_scene):
    scene = petal_scene.with_correction(solver="projection", carry=False, until_gap=1e-3, max_iterations=500)
    result = correct(scene, raw_frames(scene))
    gap_max, _ = gap_stats(scene.pattern, result.corners)
    assert gap_max.max() < 1e-3 and result.iterations.max() < 500
    assert result.iterations.max() > result.iterations.min()  # frames stop on their own
    assert result.iterations[key_frame_indices(scene)].max() == 0  # keys are closed already


def test_refuse_policy_names_the_bound(paper_scene):
    scene = paper_scene.with_correction(stability="refuse")  # dt 0.01 > bound ~0.0072 on this pattern
    with pytest.raises(StabilityError, match="stability bound"):
        correct(scene, raw_frames(scene))


def test_substep_policy_says_what_it_did(paper_scene):
    result = correct(paper_scene, raw_frames(paper_scene)[:3])
    assert result.substeps == 2 and "sub-steps" in result.stability


def test_gravity_only_when_the_scene_lists_it():
    scene = valley_scene(90, inbetweens=1, interpolation="fold-angles", solver="explicit", carry=False, iterations=20)
    raw = raw_frames(scene)
    still = correct(scene, raw)
    from dataclasses import replace

    falling = correct(replace(scene, effects=(Effect("gravity", {"acceleration": 9.81}),)), raw)
    assert np.allclose(still.corners, raw.corners(scene.pattern), atol=1e-12)  # closed fold: nothing moves
    assert (falling.corners[1, :, 2] < raw.corners(scene.pattern)[1, :, 2] - 1e-4).all()  # the in-between falls
    assert np.abs(falling.corners[[0, 2]] - raw.corners(scene.pattern)[[0, 2]]).max() <= 1e-9  # keys as written
    assert falling.effects == ("gravity",)


def test_gravity_is_refused_by_the_projection_solver():
    from dataclasses import replace

    scene = replace(valley_scene(90, solver="projection"), effects=(Effect("gravity", {}),))
    with pytest.raises(CorrectionError, match="gravity"):
        correct(scene, raw_frames(scene))


def test_gravity_pulls_along_the_scene_files_direction():
    from dataclasses import replace

    scene = valley_scene(90, inbetweens=1, interpolation="fold-angles", solver="explicit", carry=False, iterations=20)
    raw = raw_frames(scene)
    sideways = Effect("gravity", {"acceleration": 9.81, "direction": (1.0, 0.0, 0.0), "vector": (9.81, 0.0, 0.0)})
    moved = correct(replace(scene, effects=(sideways,)), raw).corners[1] - raw.corners(scene.pattern)[1]
    assert (moved[..., 0] > 1e-4).all() and np.abs(moved[..., 2]).max() < 1e-9


def test_a_step_needing_millions_of_substeps_is_refused_with_alternatives(paper_scene):
    from origami_anim.correction import MAX_SUBSTEPS

    scene = paper_scene.with_correction(stiffness=1e6, dt=5.0)  # 46,860 sub-steps of the bound
    with pytest.raises(StabilityError, match="semi-implicit, projection or kinematic") as e:
        correct(scene, raw_frames(scene)[:2])
    assert str(MAX_SUBSTEPS) in str(e.value)


def test_a_finite_blow_up_is_reported(paper_scene):
    from dataclasses import replace

    from origami_anim.solvers import spring_hinge
    from origami_anim.correction import iterate

    scene = paper_scene.with_correction(iterations=40, carry=False, dt=0.05)
    unguarded = replace(scene.correction.method, substeps=1)  # dt 0.05 without the sub-steps its bound asks for
    start = perturbed(raw_frames(scene)[60:61], 0.01, 0.01)
    with pytest.raises(spring_hinge.DivergenceError, match="blew up"):
        iterate(unguarded, scene.pattern, start, scene.correction)