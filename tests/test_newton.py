"""The newton solver: face poses closed exactly by Levenberg-Marquardt with a sparse Cholesky, faces
rigid, no crease folded through; it agrees with the kinematic solver where both run, and what it
cannot do is refused (located) or reported."""
from dataclasses import replace

import numpy as np
import pytest

from conftest import valley_scene
from origami_anim import errors, measure
from origami_anim.cli import main
from origami_anim.correction import correct_scene
from origami_anim.interpolation import interpolate, schedule
from origami_anim.metrics.gaps import gap_stats
from origami_anim.model import generators as gen
from origami_anim.model import kinematics
from origami_anim.model.keyframes import resolve_keyframes
from origami_anim.model.poses import orthonormality_error
from origami_anim.model.scene import Correction
from origami_anim.solvers import catalog, newton, pardiso

PERTURBED = dict(distance=0.01, angle=0.01)


def newton_settings(**flat) -> Correction:
    return Correction.from_flat(**{"solver": "newton", "iterations": 10, "carry": False, **flat})


def folded_case(family: str, n: int = 6, frames: int = 3, seed: int = 1):
    """A Miura-ori or grid folded at 1.5 and every face perturbed: the scene and the start frames."""
    pattern = gen.miura_ori(n, n) if family == "miura" else gen.square_grid(n, n)
    angles = (lambda t: gen.miura_fold_angles(pattern, t)) if family == "miura" else (
        lambda t: gen.grid_pleat_angles(pattern, t))
    exact = gen.folded_poses(pattern, angles(np.full(frames, 1.5)))
    scene = gen.fold_scene(pattern, [angles(1.5)] * 2, inbetweens=0, correction=newton_settings())
    return scene, gen.perturbed(exact, seed=seed, **PERTURBED)


def check_exact(scene, result, first_angles=None, gap=1e-9):
    m = measure(scene.pattern, result.corners, first_angles)
    assert m.gap_max.max() <= gap
    assert m.creases_folded_through.max() == 0
    assert orthonormality_error(result.poses.rot) < 1e-12
    return m


# ------------------------------------------------------------------ exact, rigid, within 180
@pytest.mark.parametrize("family", ["miura", "grid"])
def test_closes_perturbed_folds_to_rounding(family):
    scene, start = folded_case(family)
    before = gap_stats(scene.pattern, start.corners(scene.pattern))[0]
    assert before.min() > 1e-3  # really open
    result = correct_scene(scene, start, newton_settings(iterations=6))
    check_exact(scene, result)


@pytest.mark.parametrize("family", ["miura", "grid"])
def test_closes_mid_fold_inbetweens(family):
    pattern, keys = gen.mid_fold_keys(family, 5)
    scene = gen.fold_scene(pattern, keys, inbetweens=3, correction=newton_settings())
    raw = interpolate(scene, resolve_keyframes(scene))
    assert gap_stats(pattern, raw.corners(pattern))[0].max() > 0.1
    result = correct_scene(scene, raw, newton_settings(until_gap=1e-10, max_iterations=30))
    check_exact(scene, result, resolve_keyframes(scene)[0].angles)


def test_closes_the_petal_fold_without_folding_a_crease_through(petal_scene):
    """All frames at once (fold-angle in-betweens): its flat layers are held at 180, never passed."""
    scene = replace(petal_scene, animation=replace(petal_scene.animation, interpolation="fold-angles"))
    keys = resolve_keyframes(scene)
    raw = interpolate(scene, keys)[::4]
    result = correct_scene(scene, raw, newton_settings(iterations=10))
    m = check_exact(scene, result, keys[0].angles)
    assert np.abs(m.fold_angles).max() <= 180 + 1e-4


@pytest.mark.slow
def test_the_petal_fold_scene_carried_frame_by_frame(petal_scene):
    """The shipped scene's frames (linear in-betweens), carried, each iterated until closed."""
    keys = resolve_keyframes(petal_scene)
    raw = interpolate(petal_scene, keys)
    result = correct_scene(petal_scene, raw, newton_settings(carry=True, until_gap=1e-10, max_iterations=30))
    check_exact(petal_scene, result, keys[0].angles)


def test_a_flat_fold_pushed_past_180_comes_back_to_it_not_through():
    """One valley at 179.9 degrees, its free face turned further: the closest closed state is the
    fold at 180 held there, not the hinge closed at 180.1 (folded through)."""
    scene = valley_scene(angle=179.9, inbetweens=0, solver="newton", carry=False)
    keys = resolve_keyframes(scene)
    raw = interpolate(scene, keys)[-1:]
    from scipy.spatial.transform import Rotation

    turn = Rotation.from_rotvec([0.0, 0.004, 0.0])  # about the crease's direction (x = 0.5, along y)
    rot = raw.rot.copy()
    rot[0, 1] = (turn * Rotation.from_quat(rot[0, 1])).as_quat()
    start = type(raw)(rot, raw.pos)
    result = correct_scene(scene, start, newton_settings(iterations=10))
    m = check_exact(scene, result, keys[0].angles)
    assert np.abs(m.fold_angles).max() <= 180 + 1e-4


def test_keeps_the_root_face_where_the_frame_has_it():
    scene, start = folded_case("miura")
    root = schedule(scene, resolve_keyframes(scene)).root
    result = correct_scene(scene, start, newton_settings(iterations=6))
    assert np.allclose(result.poses.pos[:, root], start.pos[:, root], atol=1e-15)
    assert np.allclose(result.poses.rot[:, root], start.rot[:, root], atol=1e-15)


def test_energy_never_rises():
    scene, start = folded_case("grid", frames=2)
    state = newton.NewtonState(scene.pattern, start, root=0)
    energies = [newton.energy(scene.pattern, state.corners())]
    for _ in range(5):
        newton.newton_step(state)
        energies.append(newton.energy(scene.pattern, state.corners()))
    floor = scene.pattern.n_corners * (newton.ROUNDING * scene.pattern.sheet_size) ** 2
    assert (np.diff(np.array(energies), axis=0) <= floor).all()


# ------------------------------------------------------------------ agreement
@pytest.mark.parametrize("family", ["miura", "grid"])
def test_agrees_with_the_kinematic_solver(family):
    """Same energy, same root, same start: both close every frame, and newton's closed state is no
    farther from the start than the kinematic solver's (rms over corners). They are not the same
    state: a mechanism's free directions (Miura-ori's one, a grid's many) are resolved by each
    solver's own damping, poses here, tree angles there (they differ by 20-45 % of the move)."""
    scene, start = folded_case(family, n=4, frames=2)
    ours = correct_scene(scene, start, newton_settings(iterations=8))
    theirs = correct_scene(scene, start, Correction.from_flat(solver="kinematic", iterations=8, carry=False))
    for r in (ours, theirs):
        check_exact(scene, r)
    first = start.corners(scene.pattern)

    def rms_move(r):
        return np.sqrt(np.mean((r.corners - first) ** 2))

    assert rms_move(ours) <= 1.01 * rms_move(theirs)
    assert np.abs(ours.corners - theirs.corners).max() < 0.5 * np.abs(theirs.corners - first).max()


@pytest.mark.parametrize("backend", newton.available_backends())
def test_every_installed_backend_gives_the_same_fold(backend):
    scene, start = folded_case("miura", n=4, frames=2)
    """Each closes the fold; they agree to 1e-6 of the sheet (not to rounding: in the mechanism's
    free directions the damping is 1e-12, where solves' rounding differences move the state)."""
    reference = correct_scene(scene, start, newton_settings(iterations=6, backend="splu"))
    result = correct_scene(scene, start, newton_settings(iterations=6, backend=backend))
    check_exact(scene, result)
    assert np.abs(result.corners - reference.corners).max() < 1e-6 * scene.pattern.sheet_size


def test_the_symbolic_analysis_is_made_once_per_pattern():
    """One frame's layout serves every frame and state of the pattern: one analysis, numeric factors per frame."""
    scene, start = folded_case("grid", n=4, frames=2)
    state = newton.NewtonState(scene.pattern, start, root=0)
    newton.newton_step(state)
    again = newton.NewtonState(scene.pattern, start[::-1], root=0)
    assert again.system is state.system and again.system.frames == 1
    shared = {f.shared for f in state.factors + again.factors}
    assert len(shared) == 1  # one analysis for both states' frames
    assert len({id(f) for f in state.factors}) == 2  # each frame its own numeric factor
    if state.backend == "cholmod":
        analysis = state.factor.shared._symbolic
        newton.newton_step(again)
        assert again.factor.shared._symbolic is analysis
    if state.backend == "pardiso":  # one handle (one analysis), a factor slot per frame, slots handed back
        pool = state.factor.shared._pool
        newton.newton_step(again)
        assert again.factor.shared._pool is pool and len(pool.handles) == 1
        assert len({f._numeric.mnum for f in state.factors + again.factors}) == 4
        del state, again
        import gc

        gc.collect()
        assert len(pool.handles[0].free) == pardiso.SLOTS


def test_only_the_open_frames_are_factorised():
    """A frame already closed (or not active) costs no factorisation; the others close as alone."""
    scene, start = folded_case("miura", n=4, frames=3)
    state = newton.NewtonState(scene.pattern, start, root=0)
    closed = state.corners()[0].copy()
    newton.newton_step(state, active=np.array([False, True, True]))
    assert state.factorisations == 2
    assert np.array_equal(state.corners()[0], closed)  # the inactive frame untouched
    alone = newton.NewtonState(scene.pattern, start[1:2], root=0)
    newton.newton_step(alone)
    assert np.abs(alone.corners()[0] - state.corners()[1]).max() < 1e-12 * scene.pattern.sheet_size
    for _ in range(8):
        newton.newton_step(state)
    count = state.factorisations
    newton.newton_step(state)  # all closed to rounding: nothing factorised
    assert state.factorisations == count and (newton.worst_gaps(state) <= 1e-12 * scene.pattern.sheet_size).all()


# ------------------------------------------------------------------ refused and reported
def test_a_frame_left_open_is_reported_not_passed_on():
    scene, start = folded_case("miura")
    with pytest.raises(errors.ConvergenceError, match=r"frame 0, 1, 2 still has a gap of .* > tolerance 1e-09"):
        correct_scene(scene, start, newton_settings(iterations=1))
    assert errors.ConvergenceError.exit_code == 3


def test_a_backend_not_installed_is_refused_where_it_is_named(monkeypatch):
    monkeypatch.setattr(newton, "available_backends", lambda: ("splu",))
    problems = catalog.HingeNewton(backend="cholmod").problems(gen.square_grid(2, 2))
    assert [str(p) for p in problems] == [
        "correction.backend: cholmod is not installed here (available: splu); use backend: auto"]
    assert catalog.HingeNewton(backend="auto").problems(gen.square_grid(2, 2)) == []


VALLEY = """origami-anim: 1
pattern:
  vertices: [[0, 0], [0.5, 0], [1, 0], [1, 1], [0.5, 1], [0, 1]]
  faces: [[0, 1, 4, 5], [1, 2, 3, 4]]
  assignments: {"1-4": V}
animation: {inbetweens: 4}
correction:
  solver: newton
"""
KEYS = """keyframes:
  - pose: flat
  - fold_angles: {"1-4": 90}
"""


def test_scene_file_settings_are_checked_with_their_line(tmp_path, capsys):
    path = tmp_path / "scene.yaml"
    path.write_text(VALLEY + "  backend: magma\n" + KEYS)
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}:9:12: correction.backend:" in err and "auto | pardiso | cholmod | cholespy | splu" in err
    path.write_text(VALLEY + "  tolerance: 0\n" + KEYS)
    assert main(["validate", str(path)]) == 2
    assert f"{path}:9:14: correction.tolerance:" in capsys.readouterr().err
    path.write_text(VALLEY + KEYS)
    assert main(["validate", str(path)]) == 0


def test_gravity_is_refused_at_the_effects_line(tmp_path, capsys):
    path = tmp_path / "scene.yaml"
    path.write_text(VALLEY + "effects:\n  - gravity: {}\n" + KEYS)
    assert main(["validate", str(path)]) == 2
    assert f"{path}:10:14: effects[0].gravity: gravity is a force: it needs a dynamics solver" in capsys.readouterr().err


def test_the_bench_shows_a_frame_left_open_as_not_converged():
    from origami_anim import bench

    scene = valley_scene(angle=90.0, inbetweens=3)
    rows = bench.bench(scene, iterations=(0, 5), until=None, repeats=1, peers=False, solvers=["spring-hinge/newton"])
    status = {r["iterations"]: (r["status"], r.get("note", "")) for r in rows}
    assert status[0][0] == "not converged" and "tolerance 1e-09" in status[0][1]
    assert status[5][0] == "ok"


# ------------------------------------------------------------------ step logic
def test_a_step_that_overshoots_is_halved_not_refused(monkeypatch):
    """A step three times too long (the energy rises, as along a soft mode at small damping) is
    halved until it lowers the energy: kept without a new factorisation, and the damping grows."""
    scene, start = folded_case("grid", frames=2)
    state = newton.NewtonState(scene.pattern, start, root=0)
    exact_step = newton._step
    monkeypatch.setattr(newton, "_step", lambda s, grad: 3.0 * exact_step(s, grad))
    before = newton.energy(scene.pattern, state.corners())
    damping = state.damping.copy()
    newton.newton_step(state)
    assert state.halved == 2 and state.refused == 0 and state.factorisations == 2  # one a frame
    assert (newton.energy(scene.pattern, state.corners()) < 0.5 * before).all()
    assert (state.damping > damping).all()


def test_a_step_that_holds_nothing_solves_the_layout_without_the_holds(petal_scene):
    """Room for holds costs fill in the factor: only a step that holds a crease pays for it."""
    scene, start = folded_case("miura", n=4, frames=2)
    every = np.ones(scene.pattern.n_creases, dtype=bool)
    state = newton.NewtonState(scene.pattern, start, root=0, holdable=every)
    assert state.free_system.nnz < state.system.nnz and state.free_system.hold_creases.size == 0
    newton.newton_step(state)
    assert state.held_count == 0 and state.linear.system is state.free_system
    # the Petal fold's flat layers (fold-angle in-betweens) are held: those steps use the full layout
    flat = replace(petal_scene, animation=replace(petal_scene.animation, interpolation="fold-angles"))
    keys = resolve_keyframes(flat)
    raw = interpolate(flat, keys)[::8]
    held = catalog.HingeNewton().prepare(flat.pattern, raw, schedule(flat, keys)).init(flat.pattern, raw)
    layouts = []
    for _ in range(3):
        count = held.held_count
        newton.newton_step(held)
        layouts.append((held.held_count > count, held.linear.system is held.system))
    assert any(h for h, _ in layouts) and all(h == on_hold_layout for h, on_hold_layout in layouts)


def test_the_first_damping_falls_with_the_pattern_size():
    small, large = gen.square_grid(4, 4), gen.square_grid(100, 100)
    assert newton.initial_damping(small) == 1e-8
    assert newton.initial_damping(large) == pytest.approx(1e-10)


# ------------------------------------------------------------------ geodesic acceleration and the gain test
def mid_fold_grid(n: int = 10, frames: int = 4):
    """A square grid's in-betweens between a pleat along x and one along y (benchmarks/exact.py's mid-fold)."""
    pattern, keys = gen.mid_fold_keys("grid", n)
    scene = gen.fold_scene(pattern, keys, inbetweens=frames, correction=newton_settings())
    return scene, interpolate(scene, resolve_keyframes(scene))[1:-1]


def until_closed(**flat) -> Correction:
    return newton_settings(until_gap=1e-9, max_iterations=30, **flat)


def test_the_geodesic_acceleration_closes_in_fewer_iterations(monkeypatch):
    """The steps' second-order term (one more solve, same factor) closes the grid's mid-fold
    in-betweens exactly in fewer iterations than the plain steps."""
    scene, raw = mid_fold_grid()
    accelerated = correct_scene(scene, raw, until_closed())
    check_exact(scene, accelerated, resolve_keyframes(scene)[0].angles)
    monkeypatch.setattr(newton, "GEODESIC", False)
    plain = correct_scene(scene, raw, until_closed())
    check_exact(scene, plain, resolve_keyframes(scene)[0].angles)
    assert accelerated.iterations.sum() < plain.iterations.sum()


def test_an_acceleration_too_large_or_not_finite_is_dropped(monkeypatch):
    """Where the second-order term is not small against the step (the quadratic model fails), or
    its solve gives NaN, the plain step is taken: the frames still close, none accelerated."""
    scene, start = folded_case("grid", frames=2)
    for patch in ("ratio", "nan"):
        state = newton.NewtonState(scene.pattern, start, root=0)
        if patch == "ratio":
            monkeypatch.setattr(newton, "ACCELERATION_RATIO", 0.0)
        else:
            monkeypatch.undo()
            exact_step = newton._step
            calls = iter(range(1000))
            monkeypatch.setattr(newton, "_step", lambda s, g: exact_step(s, g) * (np.nan if next(calls) % 2 else 1.0))
        for _ in range(6):
            newton.newton_step(state)
        assert state.accelerated == 0
        assert (newton.worst_gaps(state) <= 1e-9 * scene.pattern.sheet_size).all()
        assert np.isfinite(state.rot).all() and np.isfinite(state.pos).all()


def test_a_step_that_falls_short_of_its_model_raises_the_damping(monkeypatch):
    """The linear model's promise is what a small step removes (to 1 %); a kept step that removed
    less than GAIN_LOW of it raises the damping instead of lowering it."""
    scene, start = folded_case("grid", frames=2)
    state = newton.NewtonState(scene.pattern, start, root=0)
    measured = []
    gain = newton._gain

    def recorded(*args):
        removed, promised = gain(*args)
        measured.append(removed / promised)
        return removed, promised

    monkeypatch.setattr(newton, "_gain", recorded)
    damping = state.damping.copy()
    newton.newton_step(state)
    assert np.all(np.abs(measured[0] - 1.0) < 0.01) and (state.damping < damping).all()
    monkeypatch.setattr(newton, "_gain", lambda *args: (0.5 * gain(*args)[1], gain(*args)[1]))
    damping = state.damping.copy()
    before = newton.energy(scene.pattern, state.corners())
    newton.newton_step(state)
    assert (newton.energy(scene.pattern, state.corners()) < before).all()  # kept
    assert (state.damping > damping).all()


def test_a_pose_that_is_not_finite_is_reported():
    """NaN in a start frame is refused by the run (exit 3), not closed over or passed on."""
    scene, start = folded_case("miura", n=4, frames=2)
    start.pos[1, 3, 0] = np.nan
    with pytest.raises(errors.ConvergenceError, match="newton: frame 1 has a face pose that is not finite") as caught:
        correct_scene(scene, start, newton_settings(iterations=3))
    assert caught.value.exit_code == 3
    with pytest.raises(errors.DivergenceError, match=r"NaN/Inf in pos \(frames \[1\]") as caught:
        correct_scene(scene, start, until_closed())  # never active (its gap is NaN): the run's own check
    assert caught.value.exit_code == 3


# ------------------------------------------------------------------ fewer factorisations
def test_a_projected_start_is_nearer_closure_with_the_root_where_the_frame_has_it():
    """The projection's iterations before the first step lower every frame's gap; the whole frame is
    moved back rigidly so the root face keeps its pose exactly, and the faces stay rigid."""
    scene, start = folded_case("miura", n=6, frames=2)
    pattern = scene.pattern
    angles = newton.NewtonState(pattern, start, root=3).angles
    moved, took, _ = newton.projected_start(pattern, start, 3, angles)
    assert took.all()
    assert (gap_stats(pattern, moved.corners(pattern))[0] < 0.1 * gap_stats(pattern, start.corners(pattern))[0]).all()
    assert np.array_equal(moved.rot[:, 3], start.rot[:, 3]) and np.array_equal(moved.pos[:, 3], start.pos[:, 3])
    assert np.allclose(np.linalg.norm(moved.rot, axis=-1), 1.0, atol=1e-15)


def test_a_projected_start_that_would_fold_a_crease_through_or_is_not_finite_is_not_taken():
    """A frame whose crease the projection would carry past flat (here: a crease said to be at -179
    degrees that it finds at +29) keeps its own start, as does a frame that is not finite (its NaN
    is then refused by the first step)."""
    scene, start = folded_case("miura", n=6, frames=3)
    pattern = scene.pattern
    angles = newton.NewtonState(pattern, start, root=0).angles.copy()
    crease = np.argmin(np.abs(np.abs(angles[1]) - 0.5))
    angles[1, crease] = -np.sign(angles[1, crease]) * (np.pi - 1e-3)
    start.pos[2, 5, 1] = np.nan
    moved, took, moved_angles = newton.projected_start(pattern, start, 0, angles)
    assert took.tolist() == [True, False, False]
    assert np.array_equal(moved.pos[1], start.pos[1]) and np.array_equal(moved.rot[1], start.rot[1])
    assert np.isnan(moved.pos[2]).any()
    assert np.array_equal(moved_angles[1:], angles[1:])  # the frames not taken keep their angles
    # the taken frame's angles are its moved poses', followed continuously from its own
    refolded = kinematics.fold_angles(pattern, moved, np.sign(angles))[0]
    assert np.abs(moved_angles[0] - refolded).max() < 1e-12 and np.abs(moved_angles[0] - angles[0]).max() < 0.1


def test_the_projected_start_closes_large_patterns_in_fewer_factorisations(monkeypatch):
    """From PRESTART_FACES faces the solver starts each frame from the projection's iterations (no
    pin, no contact): the mid-fold grid closes with fewer factorisations, exactly, root held, no
    crease through; a NaN frame is still refused."""
    pattern, keys = gen.mid_fold_keys("grid", 8)
    scene = gen.fold_scene(pattern, keys, inbetweens=3, correction=newton_settings())
    raw = interpolate(scene, resolve_keyframes(scene))[1:-1]
    root = schedule(scene, resolve_keyframes(scene)).root
    counts = {}
    solve = newton._linearise
    for faces in (10 ** 9, 0):
        monkeypatch.setattr(newton, "PRESTART_FACES", faces)
        factorisations = []
        monkeypatch.setattr(newton, "_linearise", lambda state, *a: (factorisations.append(len(a[0])), solve(state, *a)))
        result = correct_scene(scene, raw, until_closed())
        check_exact(scene, result, resolve_keyframes(scene)[0].angles)
        assert np.array_equal(result.poses.pos[:, root], raw.pos[:, root])
        counts[faces] = sum(factorisations)
    assert counts[0] < counts[10 ** 9]
    raw.pos[1, 2, 0] = np.nan
    with pytest.raises(errors.ConvergenceError, match="newton: frame 1 has a face pose that is not finite"):
        correct_scene(scene, raw, newton_settings(iterations=3))


def test_a_chord_step_near_closure_saves_a_factorisation():
    """A frame whose gap is within CHORD_GAP takes the step of its previous factor: energy down to
    CHORD_GAIN or less, no new factorisation; far from closure the same step would raise the
    energy, so it is refused there and the frame takes its full step."""
    scene, start = folded_case("miura", n=6, frames=2)
    pattern = scene.pattern
    state = newton.NewtonState(pattern, start, root=0)
    while (newton.worst_gaps(state) > newton.CHORD_GAP * pattern.sheet_size).any():
        newton.newton_step(state)
    count, before = state.factorisations, newton.energy(pattern, state.corners())
    newton.newton_step(state)
    assert state.chords == 2 and state.factorisations == count
    assert (newton.energy(pattern, state.corners()) <= newton.CHORD_GAIN * before).all()


def test_a_chord_step_far_from_closure_is_refused_for_a_full_step(monkeypatch):
    scene, start = folded_case("grid", n=6, frames=2)
    pattern = scene.pattern
    state = newton.NewtonState(pattern, start, root=0)
    newton.newton_step(state)
    monkeypatch.setattr(newton, "CHORD_GAP", 1.0)
    tried = []
    chord = newton._chord_step
    monkeypatch.setattr(newton, "_chord_step", lambda s, floor: tried.append(chord(s, floor)) or tried[-1])
    count, before = state.factorisations, newton.energy(pattern, state.corners())
    newton.newton_step(state)
    assert len(tried) == 1 and not tried[0].any() and state.chords == 0
    assert state.factorisations > count and (newton.energy(pattern, state.corners()) < before).all()
    assert state.chordless.all()
    newton.newton_step(state)
    assert len(tried) == 1  # a frame refused once takes full steps only


def test_no_projected_start_where_an_effect_moves_faces(monkeypatch):
    """The pin effect holds faces the projection's iterations would move: with it the frames start
    where they are (the pinned face bit for bit), without it the same frames start projected."""
    from conftest import KEYFRAMES
    from origami_anim.io.scene_file import load_scene
    from origami_anim.model.scene import Effect

    monkeypatch.setattr(newton, "PRESTART_FACES", 0)
    called = []
    real = newton.projected_start
    monkeypatch.setattr(newton, "projected_start", lambda *a, **k: called.append(1) or real(*a, **k))
    scene = load_scene(KEYFRAMES / "valley_pinned.yaml").with_correction(solver="newton", iterations=40, carry=False)
    pinned = replace(scene, effects=(Effect("pin", {"faces": (1,)}),))
    raw = interpolate(pinned, resolve_keyframes(pinned))
    result = correct_scene(pinned, raw, pinned.correction)
    assert not called
    assert np.array_equal(result.poses.pos[:, 1], raw.pos[:, 1]) and np.array_equal(result.poses.rot[:, 1], raw.rot[:, 1])
    free = replace(scene, effects=())
    correct_scene(free, raw, free.correction)
    assert called


def test_the_compiled_residual_pass_is_the_gradient_and_energy_of_the_vertex_means():
    """`_residual_terms` against the whole-array definitions: rho = x_c - mean of v's copies,
    E = sum |rho|^2, g_f = [sum rho_c, sum a_c x rho_c]; `_moved_linearly` against the step's
    linear model and its second-order term."""
    from origami_anim.metrics.gaps import to_vertex_mean
    from origami_anim.model.rotations import cross

    scene, start = folded_case("miura", n=4, frames=2)
    pattern = scene.pattern
    rng = np.random.default_rng(3)
    corners = start.corners(pattern) + 0.01 * rng.standard_normal((2, pattern.n_corners, 3))
    arms = rng.standard_normal(corners.shape)
    rho = -to_vertex_mean(pattern, corners)
    e, grad = newton._residual_terms(pattern, corners, arms)
    assert np.allclose(e, np.einsum("nci,nci->n", rho, rho), rtol=1e-12, atol=0)
    assert np.allclose(grad, newton._face_gradient(pattern, arms, rho), rtol=1e-12, atol=1e-15)
    delta = rng.standard_normal((2, pattern.n_faces, 6))
    f = pattern.face_of_corner
    moved, curve = np.empty(corners.shape), np.empty(corners.shape)
    newton._moved_linearly(corners, arms, delta, f, False, moved)
    newton._moved_linearly(corners, arms, delta, f, True, curve)
    assert np.allclose(moved, corners + delta[:, f, :3] + cross(delta[:, f, 3:], arms), rtol=1e-13, atol=1e-15)
    assert np.allclose(curve, cross(delta[:, f, 3:], cross(delta[:, f, 3:], arms)), rtol=1e-13, atol=1e-15)


def test_pardiso_runs_on_one_thread_where_it_is_installed():
    """MKL's threading layer is set to sequential before its first call: the project's parallelism
    is worker processes, as CHOLMOD's serial BLAS assumes."""
    if not pardiso.available():
        pytest.skip("pypardiso (MKL) is not installed")
    from pypardiso.pardiso_wrapper import PyPardisoSolver

    assert PyPardisoSolver().libmkl.MKL_Get_Max_Threads() == 1
