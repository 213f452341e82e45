"""Solvers of the spring-hinge model: semi-implicit dynamics, projection relaxation, rigidity, and the
explicit step's stability limit measured rather than assumed."""
import numpy as np
import pytest

from conftest import perturbed
from guarded_steps import closed_pleat_drift, energies_never_rising
from origami_anim import correct, interpolate, resolve_keyframes
from origami_anim.model import generators as gen
from origami_anim.metrics.gaps import gap_energy, gap_stats
from origami_anim.model.kinematics import forward
from origami_anim.model.pattern import CreasePattern
from origami_anim.model.poses import orthonormality_error, quat_to_matrix
from origami_anim.solvers.projection import ProjectionState, projection_step
from origami_anim.solvers.spring_hinge import DynamicsState, explicit_step, semi_implicit_step, stability_bound

PAPER = dict(stiffness=1.0, damping=1.0, rotation_share=0.7)


def two_faces(x=0.5):
    return CreasePattern([[0, 0], [x, 0], [1, 0], [1, 1], [x, 1], [0, 1]], [[0, 1, 4, 5], [1, 2, 3, 4]], {(1, 4): "V"})


def hinge_at_90(pattern):
    return forward(pattern, np.full((1, pattern.n_creases), np.pi / 2))


def gap_growth(pattern, start, step, dt, steps, k=1.0, d=1.0, s=0.7):
    """Worst gap after `steps` steps over the worst gap at the start (inf if it overflowed)."""
    state = DynamicsState(pattern, start)
    before = gap_stats(pattern, state.corners())[0].max()
    with np.errstate(all="ignore"):
        for _ in range(steps):
            step(state, k, d, dt, s)
    after = gap_stats(pattern, state.corners())[0].max()
    return after / before if np.isfinite(after) else np.inf


@pytest.fixture(scope="module")
def petal_raw(petal_scene):
    return interpolate(petal_scene, resolve_keyframes(petal_scene))


# ------------------------------------------------------------------ semi-implicit
def test_semi_implicit_follows_explicit_where_both_are_accurate(petal_scene, petal_raw):
    p = petal_scene.pattern
    start = perturbed(petal_raw[::30], 0.03, 0.1, seed=5)
    a, b = DynamicsState(p, start), DynamicsState(p, start)
    for _ in range(200):
        explicit_step(a, dt=0.001, **PAPER)
        semi_implicit_step(b, dt=0.001, **PAPER)
    e0, ea, eb = (gap_energy(p, x) for x in (start.corners(p), a.corners(), b.corners()))
    assert (ea < 0.9 * e0).all()
    assert np.allclose(eb, ea, rtol=0.02)  # both first order: they differ by O(dt) only


@pytest.mark.parametrize("dt", [0.1, 1.0, 10.0])
def test_semi_implicit_is_stable_far_beyond_the_explicit_limit(dt):
    p = two_faces(0.1)  # a light face: explicit limit 0.048 at k = D = 1 (measured below)
    start = perturbed(hinge_at_90(p), 0.02, 0.05, seed=1)
    assert gap_growth(p, start, semi_implicit_step, dt, 300) < 0.5
    assert gap_growth(p, start, explicit_step, dt, 300) > 10


def test_semi_implicit_takes_the_paper_dt_without_substeps_and_large_dt_closes_gaps(petal_scene, petal_raw):
    s = petal_scene.correction.with_(carry=False, iterations=10)
    raw_gap = gap_stats(petal_scene.pattern, petal_raw.corners(petal_scene.pattern))[0]
    explicit = correct(petal_scene, petal_raw, s.with_(solver="explicit"))
    semi = correct(petal_scene, petal_raw, s.with_(solver="semi-implicit"))
    assert explicit.substeps == 2 and semi.substeps == 1 and "any dt" in semi.stability
    gap_e, gap_s = (gap_stats(petal_scene.pattern, r.corners)[0] for r in (explicit, semi))
    assert np.allclose(gap_s, gap_e, rtol=0.02, atol=1e-12)  # same accuracy, half the steps
    # The trade-off it wins: dt = 1 is stable, and 10 iterations then close what 10 at dt = 0.01 cannot.
    large = correct(petal_scene, petal_raw, s.with_(solver="semi-implicit", dt=1.0))
    gap_l = gap_stats(petal_scene.pattern, large.corners)[0]
    assert large.substeps == 1
    assert gap_l.max() < 0.05 * raw_gap.max() and gap_e.max() > 0.9 * raw_gap.max()


def test_semi_implicit_keeps_a_closed_fold_still(petal_scene):
    key = resolve_keyframes(petal_scene)[1].poses
    state = DynamicsState(petal_scene.pattern, key)
    for _ in range(50):
        semi_implicit_step(state, dt=1.0, **PAPER)
    assert np.abs(state.corners() - key.corners(petal_scene.pattern)).max() < 1e-12


# ------------------------------------------------------------------ projection
def perturbed_grid():
    grid = gen.square_grid(6, 6)
    return grid, gen.perturbed(gen.folded_poses(grid, gen.grid_pleat_angles(grid, 1.2)[None]), 0.03, 0.1, seed=4)


def projection_energies(pattern, start, relaxation, iterations):
    state = ProjectionState(pattern, start)
    energies = [gap_energy(pattern, state.corners())]
    for _ in range(iterations):
        projection_step(state, relaxation)
        energies.append(gap_energy(pattern, state.corners()))
    return np.array(energies)


def perturbed_case(case, petal_scene, petal_raw):
    """A pattern and opened-up start poses: the petal fold's frames, or a perturbed grid."""
    if case == "petal":
        return petal_scene.pattern, perturbed(petal_raw[::10], 0.05, 0.2, seed=3)
    return perturbed_grid()


@pytest.mark.parametrize("case", ["petal", "grid"])
def test_projection_energy_never_rises(case, petal_scene, petal_raw):
    pattern, start = perturbed_case(case, petal_scene, petal_raw)
    e = projection_energies(pattern, start, 1.0, 30)
    assert (np.diff(e, axis=0) <= 1e-12 * e[:-1] + 1e-15).all()
    assert (e[-1] < 0.01 * e[0]).all()


@pytest.mark.parametrize("case", ["petal", "grid"])
def test_over_relaxation_converges_and_1_5_beats_1_per_iteration(case, petal_scene, petal_raw):
    pattern, start = perturbed_case(case, petal_scene, petal_raw)
    final = {w: projection_energies(pattern, start, w, 10)[-1].sum() for w in (0.5, 1.0, 1.5, 1.9)}
    e0 = gap_energy(pattern, start.corners(pattern)).sum()
    assert all(e < 0.2 * e0 for e in final.values())  # every w in (0, 2) converges
    assert final[1.5] < 0.6 * final[1.0] < 0.6 * final[0.5]  # 1.5 helps per iteration, 0.5 hurts
    assert final[1.9] > final[1.5]  # too close to 2 overshoots


def accelerated_energies(pattern, start, iterations, **acceleration):
    state = ProjectionState(pattern, start)
    energies = [gap_energy(pattern, state.corners())]
    for _ in range(iterations):
        projection_step(state, **acceleration)
        energies.append(gap_energy(pattern, state.corners()))
    return np.array(energies)


@pytest.mark.parametrize("case", ["petal", "grid"])
@pytest.mark.parametrize("acceleration", [{"anderson": 5}, {"momentum": 0.7}, {"momentum": 0.95}])
def test_accelerated_projection_never_raises_the_energy_and_beats_the_plain_step(case, acceleration, petal_scene,
                                                                                petal_raw):
    """The guard: whatever the acceleration mixes, a step that would raise E is replaced by the plain one."""
    pattern, start = perturbed_case(case, petal_scene, petal_raw)
    e = accelerated_energies(pattern, start, 30, **acceleration)
    assert (np.diff(e, axis=0) <= 1e-12 * e[:-1] + 1e-15).all()
    plain = projection_energies(pattern, start, 1.0, 30)
    assert e[-1].sum() < plain[-1].sum()


def test_the_energy_the_guard_compares_is_the_gap_energy(petal_scene, petal_raw):
    """The fused pass's energy (about the targets, no cancellation) is the gap energy of the poses."""
    pattern, start = perturbed_case("petal", petal_scene, petal_raw)
    state = ProjectionState(pattern, start)
    for _ in range(5):
        projection_step(state, anderson=4)
        assert np.allclose(state.energy, gap_energy(pattern, state.corners()), rtol=1e-9, atol=1e-30)


def test_inactive_frames_keep_their_poses_and_history(petal_scene, petal_raw):
    pattern, start = perturbed_case("petal", petal_scene, petal_raw)
    state = ProjectionState(pattern, start)
    projection_step(state, momentum=0.7)
    active = np.arange(state.n_frames) % 2 == 0
    before, energy = state.rows, state.energy.copy()
    projection_step(state, momentum=0.7, active=active)
    assert np.array_equal(state.rows[~active], before[~active]) and np.array_equal(state.energy[~active], energy[~active])
    assert not np.allclose(state.rows[active], before[active])


@pytest.mark.parametrize("settings", [{}, {"anderson": 3}, {"momentum": 0.0}])
def test_compiled_carried_loop_is_the_frame_by_frame_loop(settings, petal_scene, petal_raw):
    """correction.py's carried mode through the projection solver's compiled loop gives what its
    Python frame loop gives (start moved by the carried correction, iterations, correction read back)."""
    from origami_anim import correction
    from origami_anim.interpolation import schedule

    scene = petal_scene.with_correction(solver="projection", carry=True, iterations=7, **settings)
    keys = resolve_keyframes(scene)
    solver = scene.correction.method.prepare(scene.pattern, petal_raw, None)
    weights = schedule(scene, keys).carry_weights[:petal_raw.n_frames]
    fast = solver.carried(scene.pattern, petal_raw, weights, 7)  # (None, poses, iterations): corners are the poses'
    _, poses, iterations = correction._carried_by_frame(solver, scene.pattern, petal_raw, weights, scene.correction)
    corners = poses.corners(scene.pattern)
    assert np.abs(fast[1].corners(scene.pattern) - corners).max() < 1e-12 and (fast[2] == iterations).all()
    assert np.abs(correct(scene, petal_raw).corners - corners).max() < 1e-12


# ------------------------------------------------------------------ rigidity
@pytest.mark.parametrize("solver", ["explicit", "semi-implicit", "projection"])
def test_rotations_stay_orthonormal_after_1000_iterations(solver, petal_scene, petal_raw):
    scene = petal_scene.with_correction(solver=solver, iterations=1000, carry=False)
    result = correct(scene, perturbed(petal_raw[::40], 0.05, 0.2, seed=7))
    assert orthonormality_error(result.poses.rot) < 1e-12
    assert np.allclose(np.linalg.norm(result.poses.rot, axis=-1), 1.0, atol=1e-14)
    m = quat_to_matrix(result.poses.rot)
    assert np.allclose(np.linalg.det(m), 1.0, atol=1e-12)


def test_projection_state_matrices_are_orthonormal(petal_scene, petal_raw):
    state = ProjectionState(petal_scene.pattern, perturbed(petal_raw[::40], 0.05, 0.2, seed=7))
    for _ in range(1000):
        projection_step(state)
    m = state.mat
    assert np.abs(np.einsum("...ji,...jk->...ik", m, m) - np.eye(3)).max() < 1e-12


# ------------------------------------------------------------------ explicit stability, measured
def test_explicit_threshold_on_two_faces_is_measured_not_the_bound():
    """Two equal faces, k = D = 1, s = 0.7: the step blows up between dt 0.145 and 0.155 (the
    linearised step's spectral radius crosses 1 at 0.1506). The bound is safe, with a margin."""
    p = two_faces(0.5)
    start = perturbed(hinge_at_90(p), 1e-4, 1e-4, seed=1)
    assert gap_growth(p, start, explicit_step, 0.145, 600) < 1e-3
    assert gap_growth(p, start, explicit_step, 0.155, 600) > 10
    bound = stability_bound(p, 1.0, 1.0)
    assert gap_growth(p, start, explicit_step, 0.5 * bound, 600) < 1e-3
    assert gap_growth(p, start, explicit_step, 2.0 * bound, 600) > 10
    assert 0.145 / 2.5 < bound < 0.145  # sufficient, and within a factor 2.5 of the true limit


def test_explicit_threshold_on_the_petal_fold_is_just_above_the_bound(petal_scene):
    """The petal fold at k = D = 1: measured limit 0.00734, the bound 0.0071: tight there."""
    p = petal_scene.pattern
    start = perturbed(resolve_keyframes(petal_scene)[1].poses, 1e-5, 1e-5, seed=2)
    bound = stability_bound(p, 1.0, 1.0)
    assert bound < 0.0073
    assert gap_growth(p, start, explicit_step, 0.95 * bound, 1500) < 0.1
    assert gap_growth(p, start, explicit_step, 0.0080, 1500) > 10


# ------------------------------------------------------------------ projection, coupled global step
def mid_fold_inbetweens(family: str, n: int, frames: int = 4):
    """In-betweens of two keys by fold angles (benchmarks/scale.py's `mid-fold` frames): the Miura-ori
    between two states of its rigid motion, the grid pleated along x then along y."""
    pattern, keys = gen.mid_fold_keys(family, n)
    scene = gen.fold_scene(pattern, keys, inbetweens=frames)
    return pattern, interpolate(scene, resolve_keyframes(scene))[1:-1]


def share_left(pattern, start, iterations=10, global_step="means", **acceleration):
    """Worst gap after `iterations` as a share of the worst before (worst frame)."""
    state = ProjectionState(pattern, start, global_step)
    for _ in range(iterations):
        projection_step(state, **acceleration)
    before = gap_stats(pattern, start.corners(pattern))[0]
    return float(np.max(gap_stats(pattern, state.corners())[0] / before))


@pytest.mark.parametrize("case", ["petal", "grid"])
@pytest.mark.parametrize("acceleration", [{"momentum": 0.0}, {"anderson": 5}, {"momentum": 0.7}])
def test_the_coupled_step_never_raises_the_energy_and_beats_the_means(case, acceleration, petal_scene, petal_raw):
    pattern, start = perturbed_case(case, petal_scene, petal_raw)
    e = energies_never_rising(pattern, start, "laplacian", 30, acceleration)
    assert e[-1].sum() < accelerated_energies(pattern, start, 30, **acceleration)[-1].sum()


@pytest.mark.parametrize("family", ["miura", "grid"])
def test_the_coupled_step_leaves_under_1_percent_of_a_mid_fold_gap_at_1024_faces(family):
    """Issue 12 target 2 on real in-betweens: 10 iterations, anderson 5 (the means leave ~10 %)."""
    pattern, start = mid_fold_inbetweens(family, 32)
    coupled = share_left(pattern, start, global_step="laplacian", anderson=5)
    assert coupled <= 0.01
    assert share_left(pattern, start, momentum=0.7) > 5 * coupled


def test_the_coupled_step_leaves_a_third_of_what_the_means_leave_of_a_perturbed_fold():
    """Perturbed faces (0.01 of a cell, 0.01 rad): 1.3-1.9 % left, not the 1 % of target 2, but
    well under the means' 3.6-4.5 %."""
    pattern = gen.miura_ori(32, 32)
    start = gen.perturbed(gen.folded_poses(pattern, gen.miura_fold_angles(pattern, np.full(4, 1.5))), 0.01, 0.01,
                          seed=32)
    coupled = share_left(pattern, start, global_step="laplacian", anderson=5)
    assert coupled < 0.02 and 2.5 * coupled < share_left(pattern, start, momentum=0.7)


def test_the_coupled_step_keeps_a_closed_fold_where_it_is(petal_scene, petal_raw):
    """Keys met: a closed frame does not drift (the free translation, which the solve's rounding
    would move by 1e-8, is held)."""
    assert closed_pleat_drift("laplacian", 32, {"anderson": 5}) < 1e-10
    from origami_anim.interpolation import schedule

    keys = schedule(petal_scene, resolve_keyframes(petal_scene)).key_frames
    for carry in (False, True):
        scene = petal_scene.with_correction(solver="projection", global_step="laplacian", anderson=5, carry=carry)
        result = correct(scene, petal_raw)
        assert np.abs(result.corners[keys] - petal_raw.corners(scene.pattern)[keys]).max() < 1e-12
        bare = correct(scene.with_correction(global_step="means", anderson=0), petal_raw)
        assert gap_stats(scene.pattern, result.corners)[0].max() < 0.5 * gap_stats(scene.pattern, bare.corners)[0].max()


def test_the_coupled_step_keeps_inactive_frames_and_their_targets(petal_scene, petal_raw):
    pattern, start = perturbed_case("petal", petal_scene, petal_raw)
    state = ProjectionState(pattern, start, "laplacian")
    projection_step(state, anderson=3)
    active = np.arange(state.n_frames) % 2 == 0
    before, targets = state.rows, state.g.copy()
    projection_step(state, anderson=3, active=active)
    assert np.array_equal(state.rows[~active], before[~active]) and np.array_equal(state.g[..., ~active], targets[..., ~active])
    assert not np.allclose(state.rows[active], before[active])


def test_the_coupled_step_is_factorised_once_per_pattern(petal_scene, petal_raw):
    pattern, start = perturbed_case("grid", petal_scene, petal_raw)
    assert ProjectionState(pattern, start, "laplacian").coupled is ProjectionState(pattern, start[:1], "laplacian").coupled
    assert ProjectionState(pattern, start).coupled is None
    held = ProjectionState(pattern, start, "laplacian", held=[2, 0]).coupled
    assert held is ProjectionState(pattern, start, "laplacian", held=(0, 2)).coupled and held.held.sum() == 2
    with pytest.raises(ValueError, match="means | laplacian"):
        ProjectionState(pattern, start, "cholesky")
