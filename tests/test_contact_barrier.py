"""Contact through the Newton solver's barrier (issue 8): every rigid solver's frames closed, 0 crossings."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import ipctk
import numpy as np
import pytest

from origami_anim import pipeline
from origami_anim.effects import contact_barrier
from origami_anim.effects.contact import Contact
from origami_anim.io.scene_file import load_scene
from origami_anim.metrics.gaps import gap_stats
from origami_anim.metrics.measure import continuous_fold_angles
from origami_anim.metrics.penetration import penetration
from origami_anim.metrics.thickness import crossings_at_shared_vertex, thickness

from test_contact import layers_at, two_squares

ipctk.set_logger_level(ipctk.LoggerLevel.error)
ROOT = Path(__file__).resolve().parent.parent
T = 0.005


def petal_contact(solver: str, inbetweens: int = 4):
    scene = load_scene(ROOT / "keyframes" / "petal_fold_contact.yaml").with_correction(solver=solver)
    return dataclasses.replace(scene, animation=dataclasses.replace(scene.animation, inbetweens=inbetweens))


def free_between_frames(contact: Contact, frames: np.ndarray) -> bool:
    """Each corrected frame's sheet moved straight to the next one's without any crossing on the way.
    AdditiveCCD is conservative (it stops short of near contacts), so where it doubts, Tight-Inclusion
    CCD decides (measured: it is slow only for layers moving through each other, which these do not)."""
    exact = ipctk.TightInclusionCCD(1e-6, 100_000)
    for a, b in zip(frames[:-1], frames[1:]):
        start, end = contact.points(a), contact.points(b)
        if not ipctk.is_step_collision_free(contact.mesh, start, end, narrow_phase_ccd=contact.ccd) and \
                not ipctk.is_step_collision_free(contact.mesh, start, end, narrow_phase_ccd=exact):
            return False
    return True


@pytest.mark.parametrize("solver", ["newton", "kinematic", "projection", "semi-implicit", "explicit"])
def test_every_rigid_solver_with_contact_leaves_no_crossing_of_any_kind_on_the_petal_fold(solver):
    scene = petal_contact(solver)
    out = pipeline.run(scene, with_metrics=False).corrected_corners()
    pattern, contact = scene.pattern, Contact(scene.pattern, T)
    at_vertex, apart = crossings_at_shared_vertex(pattern, penetration(pattern, out))
    assert apart.sum() == 0 and at_vertex.sum() == 0
    assert thickness(pattern, out, T).min_distance.min() >= 0.5 * T
    assert gap_stats(pattern, out)[0].max() <= 1e-9 * pattern.sheet_size  # closed: faces are the sheet
    assert np.abs(continuous_fold_angles(pattern, out)).max() <= np.pi + 1e-4  # no crease past 180
    assert free_between_frames(contact, out)


def test_without_the_barrier_the_same_frames_do_cross():
    """Which closed state bare newton reaches is its path's (since its geodesic acceleration its
    frames no longer cross, the way between them does); the projection solver's frames cross."""
    scene = petal_contact("newton")
    bare = pipeline.run(dataclasses.replace(scene, effects=()), with_metrics=False).corrected_corners()
    contact = Contact(scene.pattern, T)
    assert not free_between_frames(contact, bare[1:])  # what the check between frames above would catch
    projected = petal_contact("projection")
    bare = pipeline.run(dataclasses.replace(projected, effects=()), with_metrics=False).corrected_corners()
    assert penetration(projected.pattern, bare).pairs.sum() > 0  # ... and the crossing check too


def test_two_layers_driven_through_each_other_stay_apart_through_the_newton_barrier():
    pattern = two_squares()
    raw = layers_at(pattern, np.linspace(0.05, -0.05, 11))  # the top layer driven down through the bottom one
    run = contact_barrier.NewtonContact(Contact(pattern, 0.01))
    out = np.stack([contact_barrier.close(run, frame).corners()[0] for frame in raw])
    assert thickness(pattern, out, 0.01).min_distance.min() >= 0.9 * 0.01
    assert (out[:, 4:, 2].mean(axis=1) > out[:, :4, 2].mean(axis=1)).all()  # the top layer stays on top
    assert free_between_frames(run.contact, out)
    one_jump = np.stack([contact_barrier.close(contact_barrier.NewtonContact(Contact(pattern, 0.01)), f).corners()[0]
                         for f in raw[[0, -1]]])  # each frame alone: nothing to come from, so it ends below
    assert one_jump[1, 4:, 2].mean() < one_jump[1, :4, 2].mean()


def test_newton_without_contact_is_the_bare_kernel_bit_for_bit():
    from origami_anim import correction as correction_module
    from origami_anim.interpolation import interpolate, schedule
    from origami_anim.model.keyframes import resolve_keyframes
    from origami_anim.solvers import newton
    from origami_anim.solvers.protocol import RigidFrames

    scene = dataclasses.replace(petal_contact("newton"), effects=())
    result = pipeline.run(scene, with_metrics=False)
    keys = resolve_keyframes(scene)
    raw = interpolate(scene, keys)
    solver = scene.correction.method.prepare(scene.pattern, raw, schedule(scene, keys))
    assert solver.contact is None
    weights = correction_module.carry_weights(scene)
    frames = RigidFrames()  # the carry loop by hand around the bare kernel
    out, carried = frames.new_output(raw), frames.no_correction(raw)
    for j in range(raw.n_frames):
        state = newton.NewtonState(scene.pattern, frames.carried_start(raw, j, carried, weights[j]), solver.root,
                                   solver.sides[j:j + 1], None, solver.holdable)
        for _ in range(scene.correction.iterations):
            newton.newton_step(state)
        frames.store(out, j, state)
        carried = frames.correction_of(raw, j, out)
    corners = frames.carried_result(scene.pattern, out)[1].corners(scene.pattern)  # rigid frames are poses
    assert np.array_equal(result.corrected_corners(), corners)


def test_the_barrier_hessian_couples_the_vertices_in_contact():
    pattern = two_squares()
    run = contact_barrier.NewtonContact(Contact(pattern, 0.01))
    close = layers_at(pattern, [0.004])[0]
    x = run.contact.points(close)
    run._build(x, x)
    gradient, hessian = run.derivatives(x)
    h = hessian.tocoo()
    assert ((h.row // 3 < 4) & (h.col // 3 >= 4)).any()  # the two squares' vertices are coupled
    assert (gradient[4:, 2] < 0).all() and (gradient[:4, 2] > 0).all()  # descent pushes them apart
    far = run.contact.points(layers_at(pattern, [0.02])[0])
    assert not run.derivatives(far)[0].any()


def test_keys_are_met_as_closely_as_thickness_allows():
    from origami_anim.interpolation import key_frame_indices

    scene = petal_contact("newton")
    run = pipeline.run(scene, with_metrics=False)
    keys = key_frame_indices(scene)
    moved = np.degrees(np.abs(continuous_fold_angles(scene.pattern, run.corrected_corners())[keys]
                              - continuous_fold_angles(scene.pattern, run.raw_corners())[keys])).max(axis=1)
    assert moved[0] == 0.0  # the flat sheet, free: untouched
    assert moved[1] < 8.0  # the preliminary base: layers fanned by thickness, not a branch of the mechanism
    assert moved.max() < 20.0  # the petal folded: its stack of layers T apart (23 and 38 without the pull)


def test_the_contact_factor_solves_the_sum_and_analyses_again_only_for_a_new_pattern():
    pytest.importorskip("sksparse.cholmod")
    from scipy import sparse
    from scipy.sparse.linalg import spsolve

    rng = np.random.default_rng(2)
    n = 30
    layout = sparse.diags([np.full(n - 1, -1.0), np.full(n, 4.0), np.full(n - 1, -1.0)], [-1, 0, 1], format="csc")

    def coupling(a: int, b: int):  # a PSD block coupling unknowns a and b
        return sparse.coo_matrix(([1.0, -1.0, -1.0, 1.0], ([a, a, b, b], [a, b, a, b])), shape=(n, n)).tocsc()

    factor = object.__new__(contact_barrier.BarrierFactor)
    factor._key = factor._symbolic = None
    rhs = rng.random(n)
    solve = factor._coupled(layout, coupling(0, 20))
    assert np.allclose(solve(rhs), spsolve((layout + coupling(0, 20)).tocsc(), rhs))
    first = factor._symbolic
    solve = factor._coupled(layout, 3.0 * coupling(0, 20))  # the same pairs: the analysis is kept
    assert factor._symbolic is first and np.allclose(solve(rhs), spsolve((layout + 3.0 * coupling(0, 20)).tocsc(), rhs))
    solve = factor._coupled(layout, coupling(3, 25))  # new pairs: analysed again
    assert factor._symbolic is not first and np.allclose(solve(rhs), spsolve((layout + coupling(3, 25)).tocsc(), rhs))


def test_the_closing_finds_its_pairs_and_clips_its_steps_by_their_own_broad_phases():
    """Pairs within T at each sheet by a broad phase of the sheet's own, a step's CCD over the step's
    own swept boxes: the top layer driven through the bottom one stops above the floor, a move that
    stays clear is taken whole, and the pairs found are exactly the pairs within T."""
    pattern = two_squares()
    run = contact_barrier.NewtonContact(Contact(pattern, 0.01))
    start, through = (run.contact.points(f) for f in layers_at(pattern, [0.006, -0.006]))
    share = run.step_size(start, through)
    assert 0.0 < share < 0.5  # stopped before the layers meet (at half the way)
    stop = start + share * (through - start)
    assert run.closest(stop) >= 0.5 * contact_barrier.MIN_SHARE * 0.01 and not run.contact.crossing(
        stop[pattern.vertex_of_corner])
    lifted = start + np.array([0.0, 0.0, 0.5]) * (np.arange(pattern.n_vertices) >= 4)[:, None] * 0.01
    assert run.step_size(start, lifted) == 1.0
    for height, pairs in ((0.006, True), (0.011, False)):  # within T, and just beyond it
        x = run.contact.points(layers_at(pattern, [height])[0])
        assert (len(run.collisions(x)) > 0) == pairs
        assert np.isclose(run.closest(x), min(height, 0.01))


def test_a_right_angled_degree_four_vertex_closes_only_with_one_of_its_lines_flat():
    """Why BoxPleatPyramid (a 51 x 51 square grid, 1,024 vertices with pleats in both directions)
    cannot be closed: at a degree-4 vertex whose sector angles are all 90 degrees, the fold angles
    of its two lines obey tan(rho_1 / 2) = p tan(rho_2 / 2) with p = cos((a + b) / 2) / cos((a - b) / 2)
    = 0, so with rigid faces one line stays flat while the other folds. Folding both at once (the
    pleat's in-betweens) leaves gaps no rigid solver can close; closing picks one line."""
    from origami_anim.model import generators

    pattern = generators.square_grid(2, 2)  # one interior vertex, lines x = 1 and y = 1
    both = generators.grid_pleat_angles(pattern, np.radians(90), 0) + generators.grid_pleat_angles(pattern, np.radians(90), 1)
    scene = generators.fold_scene(pattern, [np.zeros(pattern.n_creases), both], inbetweens=3)
    run = pipeline.run(scene.with_correction(solver="newton", carry=True, iterations=40), with_metrics=False)
    out = run.corrected_corners()
    lines = generators.grid_pleat_angles(pattern, 1.0, 0) != 0  # the creases of line x = 1
    angles = np.abs(continuous_fold_angles(pattern, out))
    raw_gaps = gap_stats(pattern, run.raw_corners())[0]
    assert (raw_gaps[1:] > 0.1).all()  # both lines folding at once: the raw frames' hinges open wide
    assert gap_stats(pattern, out)[0].max() <= 1e-9 * pattern.sheet_size  # closed ...
    assert (np.minimum(angles[:, lines].max(axis=1), angles[:, ~lines].max(axis=1)) < 1e-6).all()  # ... one line flat
    assert angles[1:].max(axis=1).min() > np.radians(10)  # while the other folds


def test_settle_stops_a_frame_whose_acceptable_gap_has_stalled_and_not_one_still_closing(monkeypatch):
    from origami_anim.solvers import newton

    pattern = two_squares()
    run = contact_barrier.NewtonContact(Contact(pattern, 0.01))  # acceptable: below 1e-8 (1e-6 T)
    gaps = {"now": 4.4e-9}
    steps = []

    def step(state, run_):
        steps.append(1)
        gaps["now"] *= gaps.get("factor", 1.0)

    monkeypatch.setattr(contact_barrier, "barrier_step", step)
    monkeypatch.setattr(contact_barrier, "end_game", lambda state, run_, steps, keep=True: False)  # newton's own steps do not close it
    monkeypatch.setattr(newton, "worst_gaps", lambda state: np.array([gaps["now"]]))
    monkeypatch.setattr(contact_barrier.NewtonContact, "settled", lambda self, state: gaps["now"] <= 1e-12)
    contact_barrier.settle(None, run)  # stuck at 4.4e-9 (BoxPleatPyramid's first in-between): stops
    assert len(steps) == contact_barrier.STALL_STEPS
    steps.clear()
    gaps.update(now=4.4e-9, factor=0.7)  # falling 30 % a step: goes on until closed (24 steps)
    contact_barrier.settle(None, run)
    assert 4 * contact_barrier.STALL_STEPS < len(steps) < contact_barrier.CLOSING_STEPS
    steps.clear()
    gaps.update(now=1e-6, factor=1.0)  # stuck, but far above what a closed frame may keep: all its steps
    contact_barrier.settle(None, run)
    assert len(steps) == contact_barrier.CLOSING_STEPS and not run.acceptable(1e-6) and run.acceptable(4.4e-9)


def test_a_barrier_system_that_loses_definiteness_is_tried_again_at_more_damping(monkeypatch):
    from origami_anim.errors import ConvergenceError

    pattern = two_squares()
    raw = layers_at(pattern, np.linspace(0.03, -0.01, 5))  # the top layer pressed onto the bottom one
    failures = {"left": 3}
    factorise = contact_barrier.BarrierFactor.factorise

    def flaky(self, matrix):
        if failures["left"]:
            failures["left"] -= 1
            raise ConvergenceError("newton: the damped system with contact is not positive definite (test)")
        return factorise(self, matrix)

    monkeypatch.setattr(contact_barrier.BarrierFactor, "factorise", flaky)
    run = contact_barrier.NewtonContact(Contact(pattern, 0.01))
    out = np.stack([contact_barrier.close(run, frame).corners()[0] for frame in raw])
    assert failures["left"] == 0  # the refusals happened ...
    assert thickness(pattern, out, 0.01).min_distance.min() >= 0.9 * 0.01  # ... and the frames still stand apart
    assert (out[:, 4:, 2].mean(axis=1) > out[:, :4, 2].mean(axis=1)).all()


def test_the_end_game_closes_a_frame_by_newtons_own_steps_and_keeps_its_layers_apart():
    """A folded grid whose faces were turned off their hinges (gap ~1e-3): newton's own steps close
    it to 1e-10 (no barrier step), the sheet reached by a straight path the line search lets through."""
    from origami_anim.model import generators
    from origami_anim.model.poses import Poses
    from origami_anim.model.rotations import matrix_to_quat
    from origami_anim.solvers import newton

    pattern = generators.square_grid(3, 3, diagonals=True)
    folded = generators.folded_poses(pattern, generators.grid_pleat_angles(pattern, np.radians(60), 0))
    rot, pos = contact_barrier.rigid_motions(pattern, folded.corners(pattern)[0])
    pos = pos + 1e-3 * np.random.default_rng(0).standard_normal(pos.shape)  # hinges opened
    run = contact_barrier.NewtonContact(Contact(pattern, 0.02))
    state = newton.NewtonState(pattern, Poses(matrix_to_quat(rot)[None], pos[None]), 0)
    run.begin(state, here=True)
    start = run.x.copy()
    assert newton.worst_gaps(state)[0] > 1e-4
    assert contact_barrier.end_game(state, run, contact_barrier.CHECK_STEPS) is True
    assert newton.worst_gaps(state)[0] <= contact_barrier.CLOSED * pattern.sheet_size and run.settled(state)
    assert np.allclose(run.x, run.contact.points(state.corners()[0])) and not np.array_equal(run.x, start)
    assert run.finished == 1 and run.steps == 0


def test_a_frame_newtons_own_steps_cannot_close_is_given_up_before_any_barrier_step(monkeypatch):
    """No closed rigid pose near (here: newton given no steps to find one): `settle` takes no
    barrier step, and the frame counts as given up."""
    pattern = two_squares()
    raw = layers_at(pattern, [0.02, 0.0105])
    run = contact_barrier.NewtonContact(Contact(pattern, 0.01))
    contact_barrier.close(run, raw[0])
    steps = []
    monkeypatch.setattr(contact_barrier, "barrier_step", lambda state, run_: steps.append(1))
    monkeypatch.setattr(contact_barrier, "end_game", lambda state, run_, n, keep=True: None)
    monkeypatch.setattr(contact_barrier.NewtonContact, "settled", lambda self, state: False)
    contact_barrier.close(run, raw[1])
    assert steps == [] and run.given_up == 1


def test_frames_the_closing_leaves_open_are_named_and_keep_their_nearer_free_sheet(monkeypatch):
    """Every frame given up at once (CHECK_STEPS 0): each open frame is warned about and listed with
    its gap, and what stands is free of crossings between faces sharing no vertex, frame to frame."""
    import warnings

    monkeypatch.setattr(contact_barrier, "CHECK_STEPS", 0)
    scene = petal_contact("projection")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run = pipeline.run(scene, with_metrics=False)
    out, pattern = run.corrected_corners(), scene.pattern
    named = [w for w in caught if issubclass(w.category, contact_barrier.ContactWarning)]
    gaps = gap_stats(pattern, out)[0]
    open_frames = int((gaps > 1e-9 * pattern.sheet_size).sum())
    assert open_frames > 0 and len(named) >= open_frames
    assert "could not be closed" in str(named[0].message)
    at_vertex, apart = crossings_at_shared_vertex(pattern, penetration(pattern, out))
    assert apart.sum() == 0 and free_between_frames(Contact(pattern, T), out)


def test_an_open_frame_is_named_by_its_number_in_the_sequence_not_in_its_chunk(monkeypatch):
    """A chunk's contact run (`ContactHooks.restricted`) numbers its frames from the chunk's first, so
    the warning names the sequence's frame (every frame left open here: `acceptable` refuses all)."""
    import re
    import warnings

    from origami_anim.correction import prepared_solver
    from origami_anim.interpolation import interpolate, schedule
    from origami_anim.model.keyframes import resolve_keyframes

    scene = petal_contact("projection")
    keys = resolve_keyframes(scene)
    raw = interpolate(scene, keys)
    chunk = prepared_solver(scene.pattern, raw, schedule(scene, keys), scene.correction).restricted(slice(7, 9))
    assert chunk.contact.first_frame == 7

    pattern = two_squares()
    frames = layers_at(pattern, [0.02, 0.03])
    run = contact_barrier.ClosedContactRun(Contact(pattern, 0.01), every=5)
    run.first_frame = 7
    monkeypatch.setattr(contact_barrier.NewtonContact, "acceptable", lambda self, gap: False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for j, frame in enumerate(frames):
            run.finish(run.begin(frame), j)
    named = [int(re.search(r"frame (\d+) could not be closed", str(w.message)).group(1)) for w in caught
             if issubclass(w.category, contact_barrier.ContactWarning)]
    assert named == [7, 8] and [frame for frame, _ in run.unclosed_frames] == [7, 8]


def test_a_closing_from_a_free_sheet_tries_newtons_own_steps_while_the_pull_is_on(monkeypatch):
    """`settle`: the check before the first barrier step keeps nothing (the pull is on), then every
    END_EVERY barrier steps newton's own steps may finish the frame, the pull still on (END_MOVE)."""
    from origami_anim.solvers import newton

    pattern = two_squares()
    run = contact_barrier.NewtonContact(Contact(pattern, 0.01))
    run.ends_by_newton, run.mu = True, contact_barrier.PULL
    calls, steps = [], []

    def barrier_step(state, run_):
        steps.append(1)
        run_.mu *= contact_barrier.PULL_DECAY

    def end_game(state, run_, n, keep=True):
        calls.append((len(steps), keep, run_.mu > 0.0))
        return len(calls) == 3  # the third try closes it

    monkeypatch.setattr(contact_barrier, "barrier_step", barrier_step)
    monkeypatch.setattr(contact_barrier, "end_game", end_game)
    monkeypatch.setattr(contact_barrier.NewtonContact, "settled", lambda self, state: False)
    monkeypatch.setattr(newton, "worst_gaps", lambda state: np.array([1e-3]))  # open, not stalled
    contact_barrier.settle(None, run)
    every = contact_barrier.END_EVERY
    assert calls == [(0, False, True), (every - 1, True, True), (2 * every - 1, True, True)]


def test_the_check_whether_a_closed_pose_is_near_stops_once_its_answer_is_known(monkeypatch):
    """Kept or not (`keep`), newton's own steps end once they have halved the gap when nothing is kept:
    the check's answer (a closed pose is near) is known then; kept, they go on until closed."""
    from origami_anim.model import generators
    from origami_anim.model.poses import Poses
    from origami_anim.model.rotations import matrix_to_quat
    from origami_anim.solvers import newton

    pattern = generators.square_grid(3, 3, diagonals=True)
    folded = generators.folded_poses(pattern, generators.grid_pleat_angles(pattern, np.radians(60), 0))
    rot, pos = contact_barrier.rigid_motions(pattern, folded.corners(pattern)[0])
    pos = pos + 1e-3 * np.random.default_rng(0).standard_normal(pos.shape)  # hinges opened
    counted = {"steps": 0}
    step = newton.newton_step

    def counting(state, active=None):
        counted["steps"] += 1
        return step(state, active)

    monkeypatch.setattr(newton, "newton_step", counting)
    taken = {}
    for keep in (False, True):
        run = contact_barrier.NewtonContact(Contact(pattern, 0.02))
        state = newton.NewtonState(pattern, Poses(matrix_to_quat(rot)[None], pos[None]), 0)
        run.begin(state, here=True)
        counted["steps"] = 0
        assert contact_barrier.end_game(state, run, contact_barrier.CHECK_STEPS, keep=keep) is keep
        taken[keep] = counted["steps"]
    assert 1 <= taken[False] < taken[True]
