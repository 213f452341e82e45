"""Stress suite (issue 4, section 1): the inputs that break naive simulators stay numerically stable.

Every case runs every model/solver in `solvers.SOLVERS` (found in the registry, so solvers added
later are stressed too) and checks the invariants all of them owe:
- no NaN or Inf in any pose, corner or metric;
- rigid models keep every face exactly rigid (rotations orthonormal to 1e-12); a model whose faces
  deform (spring-mesh: its solvers say `rigid=False`) is checked for everything else;
- the projection solver's gap energy never rises from one iteration to the next (run one at a time),
  nor any other step-size-free solver's from its first iteration on (the kinematic solver's first
  move is onto the tree mechanism, which may open loop creases: from heavily disturbed faces it can
  end above its input's energy, 3.71 -> 3.91 in a case hypothesis found);
- a dynamic (time-stepped) solver either sub-steps to stability or, with `stability: refuse`, stops
  with `StabilityError` naming the bound; it never explodes silently (the gap energy may not grow).
  Where sub-stepping a case in full would take more than `STEP_BUDGET` steps, the sub-step size it
  chose is probed instead: `PROBE_STEPS` steps at exactly that size.
"""
from __future__ import annotations

import functools
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from origami_anim import CreasePattern, KeyframeSpec, Scene, correct, interpolate, measure, resolve_keyframes, run
from origami_anim import correction
from origami_anim.metrics.gaps import gap_energy, gap_stats
from origami_anim.interpolation import key_frame_indices
from origami_anim.model.kinematics import assignment_signs, forward
from origami_anim.metrics.measure import continuous_fold_angles
from origami_anim.model.poses import Poses, orthonormality_error, quat_to_matrix
from origami_anim.model.scene import AnimationSettings, Correction, FacePose
from origami_anim.model.generators import grid_pleat_angles, perturbed, square_grid
from origami_anim.solvers.spring_hinge import StabilityError, stability_bound

SOLVER_KEYS = sorted(correction.SOLVERS)
SOLVER_IDS = [f"{m}/{s}" for m, s in SOLVER_KEYS]
METHODS = ("linear", "nlerp", "slerp", "fold-angles")
STEP_BUDGET = 1000
"""Most (sub)steps a dynamic solver runs in one case before its sub-step size is probed instead."""
PROBE_STEPS = 150
RIGID = 1e-12
DEFORMING_MODELS = ("spring-mesh",)
"""Models whose faces bend and twist by design: no rigidity check, every other one still applies."""


# ----------------------------------------------------------------------------- patterns
def strips(widths, length=1.0, assignment=None, name="strips") -> CreasePattern:
    """Rectangles side by side along x, creased between them: an accordion or a chain of flaps.

    `assignment(i)` gives crease i's letter (crease i joins strip i and i + 1); default
    alternating valley, mountain.
    """
    xs = np.concatenate([[0.0], np.cumsum(widths)])
    n = len(widths)
    vertices = [[x, 0.0] for x in xs] + [[x, length] for x in xs]
    faces = [(i, i + 1, n + 2 + i, n + 1 + i) for i in range(n)]
    letter = assignment or (lambda i: "V" if i % 2 == 0 else "M")
    return CreasePattern(vertices, faces, {(i + 1, n + 2 + i): letter(i) for i in range(n - 1)}, name)


def accordion(n=20) -> CreasePattern:
    return strips([1.0 / n] * n, name=f"accordion of {n}")


def chain(n=4) -> CreasePattern:
    """Unit squares in a row, every crease a valley: folded 90 degrees each, the tip turns 270."""
    return strips([1.0] * n, assignment=lambda i: "V", name=f"chain of {n}")


def tiny_corner(area=1e-8) -> CreasePattern:
    """A unit sheet whose corner triangle has `area` (of the sheet), beside two large faces."""
    a = np.sqrt(2.0 * area)
    vertices = [[0, 0], [a, 0], [0.5, 0], [1, 0], [1, 1], [0.5, 1], [0, 1], [0, a]]
    return CreasePattern(vertices, [(0, 1, 7), (1, 2, 5, 6, 7), (2, 3, 4, 5)], {(1, 7): "V", (2, 5): "M"}, "tiny corner")


def sliver(aspect=1e4) -> CreasePattern:
    """Two half sheets with a strip of aspect ratio `aspect` (1 long) between them."""
    w = 1.0 / aspect
    vertices = [[0, 0], [0.5, 0], [0.5 + w, 0], [1 + w, 0], [1 + w, 1], [0.5 + w, 1], [0.5, 1], [0, 1]]
    return CreasePattern(vertices, [(0, 1, 6, 7), (1, 2, 5, 6), (2, 3, 4, 5)], {(1, 6): "V", (2, 5): "V"}, "sliver")


def grid(nx, ny):
    return square_grid(nx, ny)


def pleated(pattern, rho=0.5 * np.pi):
    """Fold angles: every crease across x by +-rho (by assignment, else alternating), others flat."""
    if pattern.assignments:
        return grid_pleat_angles(pattern, rho, 0)
    i, j = pattern.creases.T
    across = np.isclose(pattern.vertices[i, 0], pattern.vertices[j, 0])
    return np.where(across, rho * np.where(np.round(pattern.vertices[i, 0]) % 2 == 0, 1.0, -1.0), 0.0)


def scaled(pattern: CreasePattern, factor: float) -> CreasePattern:
    return CreasePattern(pattern.vertices * factor, pattern.faces, pattern.assignments, pattern.name)


@functools.lru_cache(maxsize=1)
def petal_pattern():
    """The shipped Petal fold scene (immutable, so read once)."""
    from conftest import KEYFRAMES
    from origami_anim.io.scene_file import load_scene

    return load_scene(KEYFRAMES / "petal_fold.yaml")


# ------------------------------------------------------------------------------ running
def bare_scene(pattern, s: Correction) -> Scene:
    return Scene(pattern.name, pattern, (KeyframeSpec(flat=True), KeyframeSpec(flat=True)), correction=s)


LOOSE = 1e300
"""newton's tolerance in these cases: they check its invariants, not that it closes every frame."""


def loose(key) -> dict:
    return {"tolerance": LOOSE} if key == ("spring-hinge", "newton") else {}


def solver_settings(key, **changes) -> Correction:
    """The solver `key` with those of `changes` it has (each solver holds only its own settings)."""
    model, solver = key
    own = {f.name for f in correction.SOLVERS[key].settings_fields()} | {"iterations", "until_gap", "max_iterations", "carry"}
    # newton refuses a frame it leaves open; these cases run it an iteration at a time and check its
    # invariants (closure to 1e-9 is tests/test_newton.py's)
    defaults = {"carry": False, **({"tolerance": LOOSE} if "tolerance" in own else {})}
    return Correction.from_flat(model=model, solver=solver, **{**defaults, **{k: v for k, v in changes.items() if k in own}})


def planned_substeps(pattern, s: Correction) -> int:
    """The explicit sub-steps per step the solver plans on this pattern (1 for the others)."""
    return s.method.prepare(pattern, None, None).substeps_per_step


def rigid_model(model: str) -> bool:
    """A model whose faces must stay exactly rigid: as its solvers say, else by name."""
    said = {getattr(solver, "rigid", None) for (m, _), solver in correction.SOLVERS.items() if m == model} - {None}
    return said == {True} if said else model not in DEFORMING_MODELS


def assert_finite_result(pattern, result, model="spring-hinge"):
    assert np.isfinite(result.corners).all(), "corners hold NaN/Inf"
    if result.poses is not None:
        assert np.isfinite(result.poses.rot).all() and np.isfinite(result.poses.pos).all()
        if rigid_model(model):  # faces must stay exactly rigid
            assert orthonormality_error(result.poses.rot) < RIGID
    m = measure(pattern, result.corners)
    for name in ("gap_max", "gap_rms", "penetration_depth", "fold_angles"):
        assert np.isfinite(getattr(m, name)).all(), f"metric {name} holds NaN/Inf"


def iterate_one_at_a_time(pattern, start: Poses, s: Correction, iterations: int, from_input=True):
    """Run `iterations` single iterations, asserting the gap energy never rises; the last result.

    `from_input=False`: not checked across the first, for a solver that first moves the input
    onto its own coordinates (the kinematic solver onto the tree mechanism, which closes the tree
    creases but may open the others further)."""
    scene = bare_scene(pattern, s)
    energy = gap_energy(pattern, start.corners(pattern)) if from_input else np.inf
    slack = 1e-26 * pattern.sheet_size ** 2  # rounding of energies at the noise floor
    current, result = start, None
    for _ in range(iterations):
        result = correct(scene, current, s.with_(iterations=1))
        new = gap_energy(pattern, result.corners)
        assert (new <= energy * (1 + 1e-12) + slack).all(), f"gap energy rose: {energy} -> {new}"
        energy, current = new, result.poses
    return result


def run_case(pattern, start: Poses, key, iterations=3, probe_steps=PROBE_STEPS, **changes) -> str:
    """Correct `start` with one registered solver, check every invariant, say what the solver did."""
    s = solver_settings(key, iterations=iterations, **changes)
    scene = bare_scene(pattern, s)
    solver = correction.SOLVERS[key]
    e0 = gap_energy(pattern, start.corners(pattern))
    if not solver.dynamic and getattr(solver, "rigid", True):  # no step size: E never rises, step by step
        result = iterate_one_at_a_time(pattern, start, s, iterations, from_input=key[1] == "projection")
        outcome = "ok"
    elif solver.dynamic:
        planned = planned_substeps(pattern, s)
        if planned > 1:
            with pytest.raises(StabilityError, match="stability bound"):
                correct(scene, start, s.with_(stability="refuse"))
        if planned > correction.MAX_SUBSTEPS:  # refused even when sub-stepping is allowed: it would grind for hours
            with pytest.raises(StabilityError, match="semi-implicit, projection or kinematic"):
                correct(scene, start, s)
        if planned * iterations <= STEP_BUDGET:
            result = correct(scene, start, s)
            assert result.substeps == planned
            outcome = "ok" if planned == 1 else f"substeps {planned}"
        else:  # too many to run here: run the very sub-step it chose, PROBE_STEPS times
            result = correct(scene, start, s.with_(dt=s.dt / planned, iterations=probe_steps))
            assert result.substeps == 1, "the chosen sub-step is not within the bound it was chosen by"
            outcome = f"substeps {planned} (probed)"
        if planned > 1:
            outcome += " / refused"
    else:
        result = correct(scene, start, s)
        outcome = "ok"
    assert_finite_result(pattern, result, key[0])
    if solver.dynamic or key[1] == "projection":  # a time-stepped solver must not explode silently
        e1 = gap_energy(pattern, result.corners)
        assert (e1 <= 1.05 * e0 + 1e-24 * pattern.sheet_size ** 2).all(), f"{key}: gap energy grew {e0} -> {e1}"
    return outcome


def raw_frames(scene):
    return interpolate(scene, resolve_keyframes(scene))


def animated(pattern, keys, method="slerp", inbetweens=5, key=("spring-hinge", "projection"), **changes) -> Scene:
    s = solver_settings(key, carry=True, **changes)
    return Scene(pattern.name, pattern, tuple(keys), AnimationSettings(inbetweens=inbetweens, interpolation=method), s)


def fold_key(pattern, degrees, root=0, name="") -> KeyframeSpec:
    """A key giving every crease's angle: a number for all, or an array per crease."""
    d = np.broadcast_to(np.asarray(degrees, dtype=float), (pattern.n_creases,))
    return KeyframeSpec(name=name, fold_angles=dict(zip(pattern.crease_names, d.tolist())), root=root)


def assert_run_sound(result):
    """A whole pipeline run: raw and corrected frames and metrics finite, rigid faces rigid."""
    assert np.isfinite(result.raw.rot).all() and np.isfinite(result.raw.pos).all()
    assert orthonormality_error(result.raw.rot) < RIGID
    assert_finite_result(result.scene.pattern, result.correction, result.scene.correction.model)
    for m in (result.raw_metrics, result.corrected_metrics):
        assert np.isfinite(m.gap_max).all() and np.isfinite(m.fold_angles).all()


solvers = pytest.mark.parametrize("key", SOLVER_KEYS, ids=SOLVER_IDS)
NOT_EQUIVARIANT = pytest.mark.xfail(strict=True, reason=(
    "newton: in a mechanism's free directions its damping is 1e-8..1e-12, so rounding differences of a "
    "moved or scaled input grow with the iterations (7e-11 after one, 3e-7 after ten on the short Petal "
    "fold) and can tip a hold decision: each result is rigid and within 180, not equal to the other to 1e-9"))
equivariant_solvers = pytest.mark.parametrize(
    "key", [pytest.param(k, marks=NOT_EQUIVARIANT) if k == ("spring-hinge", "newton") else k for k in SOLVER_KEYS],
    ids=SOLVER_IDS)


def reduced(values, fast):
    """A grid axis whose values outside `fast` run only in the slow suite (`make test-all`): the
    fast run keeps each family's extremes, the full grid fills in between."""
    return [v if v in fast else pytest.param(v, marks=pytest.mark.slow) for v in values]


# ------------------------------------------------------------------- stiff springs, big dt
def petal_lifted():
    scene = petal_pattern()
    return scene.pattern, perturbed(resolve_keyframes(scene)[1].poses, 0.02, 0.05, seed=1)


def grid_pleated():
    p = grid(4, 4)
    return p, perturbed(forward(p, pleated(p)[None], root=5), 0.02, 0.05, seed=1)


@solvers
@pytest.mark.parametrize("dt", reduced([0.01, 0.1, 0.5], fast=[0.01, 0.5]))
@pytest.mark.parametrize("stiffness", reduced([1.0, 1e2, 1e4, 1e6], fast=[1.0, 1e6]))
@pytest.mark.parametrize("case", [petal_lifted, grid_pleated], ids=["petal", "grid"])
def test_stiff_springs_and_large_steps(case, key, stiffness, dt):
    p, start = case()
    run_case(p, start, key, iterations=10, stiffness=stiffness, dt=dt)


@solvers
@pytest.mark.parametrize("dt", reduced([0.1, 0.5], fast=[0.5]))
@pytest.mark.parametrize("stiffness", reduced([1e2, 1e4, 1e6], fast=[1e2, 1e6]))
@pytest.mark.parametrize("name", ["tiny", "sliver"])
def test_stiff_springs_on_tiny_faces_and_slivers(name, key, stiffness, dt):
    """The two hardest together: the lightest faces are where an explicit term blows up first
    (spring-mesh/semi-implicit grew up to 3e7-fold here, silently, until stretched springs'
    sideways stiffness was taken implicitly too)."""
    pattern = tiny_corner(1e-8) if name == "tiny" else sliver(1e4)
    start = perturbed(Poses.flat(pattern), 0.01, 0.02, seed=2)
    run_case(pattern, start, key, iterations=10, stiffness=stiffness, dt=dt)


def test_refusal_names_the_bound_and_the_ways_out():
    scene = petal_pattern()
    s = solver_settings(("spring-hinge", "explicit"), stiffness=1e6, dt=0.5, stability="refuse")
    with pytest.raises(StabilityError) as e:
        correct(bare_scene(scene.pattern, s), resolve_keyframes(scene)[1].poses)
    message = str(e.value)
    assert "correction.dt: 0.5" in message and "stability: substep" in message and "projection" in message


@pytest.mark.parametrize("stiffness", [1.0, 1e2])
def test_explicit_substeps_decay_on_many_cornered_faces(stiffness):
    """An octagon ringed by trapezoids: faces with many corners are the stiffest per unit mass.
    Sub-stepped to the bound the gap must shrink, not grow (it grew 1e21-fold under the old bound)."""
    n = 8
    t = 2 * np.pi * np.arange(n) / n
    ring = np.concatenate([0.3 * np.stack([np.cos(t), np.sin(t)], 1), np.stack([np.cos(t), np.sin(t)], 1)])
    faces = [tuple(range(n))] + [(i, n + i, n + (i + 1) % n, (i + 1) % n) for i in range(n)]
    p = CreasePattern(ring, faces, {}, "octagon ring")
    start = perturbed(Poses.flat(p), 0.01, 0.02, seed=2)
    s = solver_settings(("spring-hinge", "explicit"), stiffness=stiffness, dt=0.5, iterations=5)
    result = correct(bare_scene(p, s), start)
    assert result.substeps > 1
    assert gap_energy(p, result.corners)[0] < 0.5 * gap_energy(p, start.corners(p))[0]


# -------------------------------------------------------------------- tiny faces, slivers
@solvers
@pytest.mark.parametrize("area", reduced([1e-4, 1e-6, 1e-8], fast=[1e-8]))
def test_tiny_face_beside_large_ones(key, area):
    p = tiny_corner(area)
    start = perturbed(forward(p, np.radians([[90.0, -60.0]]), root=1), 1e-3, 0.01, seed=3)
    run_case(p, start, key)


@solvers
@pytest.mark.parametrize("aspect", [1e2, 1e4])
def test_sliver_between_half_sheets(key, aspect):
    p = sliver(aspect)
    start = perturbed(forward(p, np.radians([[90.0, 90.0]]), root=0), 1e-3, 0.01, seed=4)
    run_case(p, start, key)


@pytest.mark.parametrize("pattern", [tiny_corner(1e-8), sliver(1e4)], ids=["tiny", "sliver"])
@pytest.mark.parametrize("method", METHODS)
def test_tiny_and_sliver_animations_stay_finite(pattern, method):
    keys = [KeyframeSpec(flat=True), fold_key(pattern, [90.0, 90.0]), fold_key(pattern, [180.0, 180.0])]
    result = run(animated(pattern, keys, method, inbetweens=4, iterations=5))
    assert_run_sound(result)


# ---------------------------------------------------------------- flat folds, many layers
def flat_accordion():
    p = accordion(20)
    angles = np.pi * assignment_signs(p)
    return p, angles, forward(p, angles[None], root=10)


def test_flat_accordion_is_exactly_closed_and_not_penetrating():
    p, angles, poses = flat_accordion()
    m = measure(p, poses.corners(p), angles)
    assert m.gap_max[0] < 1e-15
    assert m.penetrations[0] == 0 and m.creases_folded_through[0] == 0  # stacked layers are contact
    assert np.allclose(m.fold_angles[0], 180 * assignment_signs(p))


@solvers
def test_flat_accordion_is_a_fixed_point(key):
    """20 layers at exactly 180 degrees, with 200 pairs of distinct pattern vertices at one place in
    3D: a closed fold stays as it is (copies of other vertices attract nothing)."""
    p, _, poses = flat_accordion()
    corners = poses.corners(p)
    where = np.zeros((p.n_vertices, 3))
    where[p.vertex_of_corner] = corners[0]
    d = np.linalg.norm(where[:, None] - where[None], axis=-1)
    assert (d[np.triu_indices(p.n_vertices, 1)] < 1e-12).sum() >= 200  # layers touch at distinct vertices
    result = correct(bare_scene(p, solver_settings(key, iterations=5)), poses)
    assert np.abs(result.corners - corners).max() < 1e-12
    assert_finite_result(p, result, key[0])


@solvers
@pytest.mark.parametrize("factor", [1e-3, 1.0, 1e3])
def test_closed_free_flaps_stay_put_at_any_size(key, factor):
    """Creases no loop constrains (a chain of flaps) have nothing to correct: every solver must
    leave them as they are, however small the sheet (the kinematic solver's step on such a crease
    was rounding noise over rounding noise: it swung a flap from 48 to 180 degrees)."""
    p = scaled(chain(3), factor)
    turned = Rotation.from_rotvec([0.3, -0.7, 1.1])  # off the axes, so the closed hinges carry rounding
    poses = forward(p, np.radians([[48.0, -123.0]]), root=1).transformed(turned, np.array([0.2, 0.1, -0.3]) * factor)
    result = correct(bare_scene(p, solver_settings(key, iterations=5)), poses)
    assert np.abs(result.corners - poses.corners(p)).max() < 1e-12 * p.sheet_size


@solvers
def test_flat_accordion_disturbed(key):
    p, _, poses = flat_accordion()
    run_case(p, perturbed(poses, 0.01, 0.02, seed=5), key, iterations=5)


@pytest.mark.parametrize("method", METHODS)
def test_folding_flat_and_back_follows_each_crease(method):
    """Flat -> 20 layers flat-folded -> flat -> folded again: every crease turns its own way, never
    past 180 and never the other way (the double cover must not pick the side by rounding)."""
    p = accordion(20)
    folded = fold_key(p, 180.0 * assignment_signs(p), root=10)
    keys = [KeyframeSpec(flat=True), folded, KeyframeSpec(flat=True), replace(folded, root=0)]
    result = run(animated(p, keys, method, inbetweens=5, iterations=3))
    signed = np.degrees(continuous_fold_angles(p, result.raw_corners(), np.zeros(p.n_creases))) * assignment_signs(p)
    assert signed.min() > -1e-6 and signed.max() < 180 + 1e-6
    assert result.raw_metrics.creases_folded_through.max() == 0
    assert_run_sound(result)


# ----------------------------------------------------------- turns of 180 and beyond
def valley(n_faces=2):
    return chain(n_faces)


def turn_about_y(poses: Poses, face: int) -> np.ndarray:
    """How far (degrees, unwrapped over frames) a face's local x axis has turned in the xz plane."""
    x = quat_to_matrix(poses.rot[:, face])[:, :, 0]
    return np.degrees(np.unwrap(np.arctan2(x[:, 2], x[:, 0])))


@pytest.mark.parametrize("method", METHODS)
def test_half_turn_back_and_forth_stays_a_valley(method):
    p = valley()
    keys = [KeyframeSpec(flat=True), fold_key(p, 180), fold_key(p, 0), fold_key(p, 180), fold_key(p, 90)]
    result = run(animated(p, keys, method, inbetweens=6, iterations=3))
    angles = np.degrees(continuous_fold_angles(p, result.raw_corners(), np.zeros(1)))[:, 0]
    assert angles.min() > -1e-6 and angles.max() < 180 + 1e-6  # never mountain-wise, never through
    keys_at = key_frame_indices(result.scene)
    for a, b in zip(keys_at[:-1], keys_at[1:]):  # each segment moves one way only
        step = np.diff(angles[a:b + 1])
        assert (step >= -1e-6).all() or (step <= 1e-6).all()
    assert_run_sound(result)


@pytest.mark.parametrize("method", METHODS)
def test_chain_turns_its_tip_270_degrees_the_way_it_folds(method):
    """Three valleys of 90 degrees: the tip face turns 270 in the world, the long way round from
    its start; the short way (-90) would swing it through the sheet. Then back, then again."""
    p = chain(4)
    keys = [KeyframeSpec(flat=True), fold_key(p, 90), fold_key(p, 0), fold_key(p, 90)]
    result = run(animated(p, keys, method, inbetweens=9, iterations=3))
    turn = turn_about_y(result.raw, 3)
    k = key_frame_indices(result.scene)
    assert np.allclose(turn[k], [0, 270, 0, 270], atol=1e-9)
    assert (np.diff(turn[k[0]:k[1] + 1]) > 0).all() and (np.diff(turn[k[1]:k[2] + 1]) < 0).all()
    assert_run_sound(result)


@pytest.mark.parametrize("method", METHODS)
def test_crease_through_flat_turns_225_degrees_not_135(method):
    """From mountain 90 to valley 135: the face turns 225 degrees through the flat sheet; the
    short way round (135) would fold it through the other face."""
    p = valley()
    keys = [fold_key(p, -90), fold_key(p, 135)]
    result = run(animated(p, keys, method, inbetweens=9, iterations=3))
    angles = np.degrees(continuous_fold_angles(p, result.raw_corners(), np.radians([-90.0])))[:, 0]
    assert (np.diff(angles) > 0).all() and np.isclose(angles[-1], 135)
    assert result.raw_metrics.creases_folded_through.max() == 0


@pytest.mark.parametrize("method", METHODS)
def test_valley_to_mountain_flat_fold_is_a_full_turn(method):
    """+180 to -180 is the same pose and a 360-degree turn: fold-angle interpolation opens the fold
    and closes it the other way; pose interpolation cannot show a full turn and must keep the face
    still (it once flashed flat for one frame, or gave NaN for exactly opposite quaternions)."""
    p = valley()
    result = run(animated(p, [fold_key(p, 180), fold_key(p, -180)], method, inbetweens=9, iterations=3))
    angles = np.degrees(continuous_fold_angles(p, result.raw_corners(), np.radians([180.0])))[:, 0]
    if method == "fold-angles":
        assert np.allclose(angles, np.linspace(180, -180, len(angles)))
    else:
        assert np.allclose(np.abs(angles), 180)
    assert_run_sound(result)


def keyframe_cases():
    """The keyframe stress cases above, as (name, pattern, keys), for every solver to correct."""
    v, c, a = valley(), chain(4), accordion(20)
    folded = fold_key(a, 180.0 * assignment_signs(a), root=10)
    same = fold_key(c, [45, -120, 90])
    return [
        ("half turn back and forth", v, [KeyframeSpec(flat=True), fold_key(v, 180), fold_key(v, 0), fold_key(v, 180)]),
        ("tip turned 270", c, [KeyframeSpec(flat=True), fold_key(c, 90), fold_key(c, 0), fold_key(c, 90)]),
        ("through flat, 225", v, [fold_key(v, -90), fold_key(v, 135)]),
        ("valley to mountain, 360", v, [fold_key(v, 180), fold_key(v, -180)]),
        ("20 layers flat and back", a, [KeyframeSpec(flat=True), folded, KeyframeSpec(flat=True), replace(folded, root=0)]),
        ("identical keys", c, [same, same, same, KeyframeSpec(flat=True), KeyframeSpec(flat=True)]),
    ]


@solvers
@pytest.mark.parametrize("method", ["slerp", "fold-angles"])
def test_keyframe_cases_correct_cleanly_with_every_solver(key, method):
    for name, pattern, keys in keyframe_cases():
        result = run(animated(pattern, keys, method, inbetweens=4, key=key, iterations=3))
        assert_run_sound(result)
        k = key_frame_indices(result.scene)
        gap = result.corrected_metrics.gap_max
        assert gap[k].max() < 1e-9 * pattern.sheet_size, f"{name}: a key is not met after correction"


# -------------------------------------------------------- many keys, identical keys
@pytest.mark.parametrize("key", SOLVER_KEYS, ids=SOLVER_IDS)
@pytest.mark.parametrize("method", METHODS)
def test_many_keys_in_a_row(method, key):
    p = strips([1.0, 0.7, 0.5, 0.3, 0.2])
    rng = np.random.default_rng(6)
    keys = [KeyframeSpec(flat=True)] + [fold_key(p, rng.uniform(-180, 180, p.n_creases), root=int(rng.integers(5)))
                                        for _ in range(24)]
    result = run(animated(p, keys, method, inbetweens=2, key=key, iterations=3))
    assert_run_sound(result)
    resolved = resolve_keyframes(result.scene)
    at = key_frame_indices(result.scene)
    for frame, k in zip(at, resolved):  # every key is met exactly
        assert np.abs(result.raw[int(frame)].corners(p) - k.poses.corners(p)).max() < 1e-12


@pytest.mark.parametrize("method", METHODS)
def test_identical_consecutive_keys_hold_still(method):
    p = chain(3)
    a, b = fold_key(p, 90), fold_key(p, [45, -120])
    result = run(animated(p, [a, a, a, b, b, KeyframeSpec(flat=True), KeyframeSpec(flat=True)], method, inbetweens=3))
    assert_run_sound(result)
    at = key_frame_indices(result.scene)
    corners = result.raw_corners()
    for start in (0, 1, 3, 5):  # zero-length segments: every in-between is the key itself
        segment = corners[at[start]:at[start + 1] + 1]
        assert np.abs(segment - segment[0]).max() < 1e-12


@pytest.mark.parametrize("method", METHODS)
def test_identical_keys_written_with_opposite_quaternion_signs(method):
    """q and -q are one rotation: the segment between them must hold still, not pass through the
    zero quaternion (NaN) halfway."""
    p = valley()
    place = tuple(p.centroids[1]) + (0.0,)
    for q in ((0.0, 0.0, 0.0, 1.0), (0.0, 1.0, 0.0, 0.0), tuple(Rotation.from_rotvec([0.3, 1.0, -0.2]).as_quat())):
        minus = tuple(-x for x in q)
        keys = [KeyframeSpec(faces={1: FacePose(q, place)}), KeyframeSpec(faces={1: FacePose(minus, place)})]
        scene = animated(p, keys, method, inbetweens=9)
        raw = raw_frames(scene)
        assert np.isfinite(raw.rot).all()
        corners = raw.corners(p)
        assert np.abs(corners - corners[0]).max() < 1e-12


# ------------------------------------------------------------ layers touching in 3D
@solvers
def test_touching_loop_is_a_fixed_point(key):
    """Four unit squares folded 90 degrees thrice: the last face's free edge lands on the first
    face's, distinct pattern vertices at one point; the closed fold is left as it is."""
    p = chain(4)
    poses = forward(p, np.radians([[90.0, 90.0, 90.0]]), root=0)
    corners = poses.corners(p)
    assert np.abs(corners[0, p.vertex_of_corner == 0] - corners[0, p.vertex_of_corner == 4]).max() < 1e-12
    m = measure(p, corners)
    assert m.gap_max[0] < 1e-15 and m.penetrations[0] == 0
    result = correct(bare_scene(p, solver_settings(key, iterations=5)), poses)
    assert np.abs(result.corners - corners).max() < 1e-12


@solvers
def test_touching_loop_disturbed(key):
    p = chain(4)
    start = perturbed(forward(p, np.radians([[90.0, 90.0, 90.0]]), root=0), 0.01, 0.02, seed=7)
    run_case(p, start, key, iterations=5)


# --------------------------------------------------------------------- a large pattern
@pytest.fixture(scope="module")
def large():
    p = grid(100, 100)
    assert p.n_faces == 10_000
    poses = forward(p, pleated(p)[None], root=5050)
    return p, perturbed(poses, 0.01, 0.02, seed=8)


@solvers
def test_ten_thousand_faces_for_a_few_iterations(large, key):
    p, start = large
    bound = stability_bound(p, 1.0, 1.0)  # explicit: one step within the bound; the plan is probed above
    try:
        run_case(p, start, key, iterations=3, dt=0.9 * bound, probe_steps=3)
    except ValueError as e:  # a solver made for smaller patterns must say so at once, not grind or run wild
        assert "faces" in str(e) and not isinstance(e, StabilityError), e
        return
    if correction.SOLVERS[key].dynamic:  # at the default dt it must sub-step or refuse, not run wild
        s = solver_settings(key, stability="refuse")
        planned = planned_substeps(p, s)
        if planned > 1:
            with pytest.raises(StabilityError):
                correct(bare_scene(p, s), start)


# ------------------------------------------------------------------- scale and motion
@pytest.fixture(scope="module")
def petal_short():
    scene = petal_pattern()
    return replace(scene, animation=replace(scene.animation, inbetweens=8))


@equivariant_solvers
@pytest.mark.parametrize("factor", [1e-3, 1e3])
def test_results_equal_up_to_scale(petal_short, key, factor):
    scene = petal_short.with_correction(model=key[0], solver=key[1], **loose(key))
    base = run(scene)
    big = run(replace(scene, pattern=scaled(scene.pattern, factor)))
    assert np.abs(big.corrected_corners() / factor - base.corrected_corners()).max() < 1e-9
    for name in ("raw_metrics", "corrected_metrics"):
        a, b = getattr(base, name), getattr(big, name)
        assert np.allclose(b.gap_max / factor, a.gap_max, rtol=1e-9, atol=1e-12)
        assert np.allclose(b.penetration_depth / factor, a.penetration_depth, rtol=1e-9, atol=1e-12)
        assert (b.penetrations == a.penetrations).all()
        assert np.allclose(b.fold_angles, a.fold_angles, atol=1e-7)


def test_metrics_unchanged_by_moving_the_whole_fold(petal_short):
    p = petal_short.pattern
    raw = raw_frames(petal_short)
    first = resolve_keyframes(petal_short)[0].angles
    before = measure(p, raw.corners(p), first)
    assert before.penetrations.max() > 0  # a sequence with something to count
    for rotvec, shift in (([0.3, -1.2, 2.0], (3.0, -2.0, 5.0)), ([np.pi, 0, 0], (0, 0, 0)), ([0, 0, 0], (1e3, 0, -1e3))):
        after = measure(p, raw.transformed(Rotation.from_rotvec(rotvec), shift).corners(p), first)
        assert np.allclose(after.gap_max, before.gap_max, rtol=1e-9, atol=1e-11)
        assert (after.penetrations == before.penetrations).all()
        assert np.allclose(after.penetration_depth, before.penetration_depth, rtol=1e-9, atol=1e-11)
        assert np.allclose(after.fold_angles, before.fold_angles, atol=1e-7)


@equivariant_solvers
def test_correction_moves_with_the_fold(petal_short, key):
    """The whole raw sequence of its own scene, so flat folds take their sides from its keys (a lone
    frame at exactly 180 degrees has no side but rounding's)."""
    p = petal_short.pattern
    raw = raw_frames(petal_short)
    scene = replace(petal_short, correction=solver_settings(key, iterations=5))
    turn, shift = Rotation.from_rotvec([0.4, 0.9, -1.6]), np.array([2.0, -1.0, 0.5])
    here = correct(scene, raw).corners
    there = correct(scene, raw.transformed(turn, shift)).corners
    assert np.abs(turn.apply(here.reshape(-1, 3)).reshape(here.shape) + shift - there).max() < 1e-9
    a, b = measure(p, here), measure(p, there)
    assert np.allclose(a.gap_max, b.gap_max, atol=1e-12) and (a.penetrations == b.penetrations).all()


# ------------------------------------------------------------------ property-based tests
@st.composite
def folded_grids(draw):
    """A grid of up to 3 x 3 cells, interior vertices moved (faces stay convex), a random subset of
    creases folded by random angles (flat folds included), the faces then disturbed at random."""
    nx, ny = draw(st.integers(1, 3)), draw(st.integers(1, 3))
    if nx * ny == 1:
        nx = 2
    p = grid(nx, ny)
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    v = p.vertices.copy()
    interior = (v[:, 0] > 0) & (v[:, 0] < nx) & (v[:, 1] > 0) & (v[:, 1] < ny)
    v[interior] += rng.uniform(-0.2, 0.2, (interior.sum(), 2))
    p = CreasePattern(v, p.faces, {}, "jittered grid")
    choices = np.array([-180.0, -90.0, 0.0, 45.0, 180.0])
    angles = np.where(rng.random(p.n_creases) < 0.5, rng.choice(choices, p.n_creases), rng.uniform(-180, 180, p.n_creases))
    poses = forward(p, np.radians(angles)[None], root=int(rng.integers(p.n_faces)))
    size = draw(st.sampled_from([0.0, 1e-3, 0.05]))
    return p, perturbed(poses, size, 10 * size, seed=int(rng.integers(1000)))


@st.composite
def folded_strips(draw):
    """A chain of 2-8 strips of widths down to 1e-3 (slivers), folded by random angles, disturbed."""
    widths = draw(st.lists(st.sampled_from([1e-3, 0.01, 0.1, 0.5, 1.0]), min_size=2, max_size=8))
    p = strips(widths)
    angles = draw(st.lists(st.floats(-180, 180), min_size=p.n_creases, max_size=p.n_creases))
    poses = forward(p, np.radians([angles]), root=draw(st.integers(0, p.n_faces - 1)))
    return p, perturbed(poses, 0.01, 0.05, seed=draw(st.integers(0, 1000)))


property_settings = settings(max_examples=8, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])


@solvers
@property_settings
@given(case=st.one_of(folded_grids(), folded_strips()))
def test_property_every_solver_stays_finite_rigid_and_calm(key, case):
    p, start = case
    run_case(p, start, key, iterations=3, probe_steps=40)


@property_settings
@given(case=folded_grids(), rotvec=st.lists(st.floats(-4, 4), min_size=3, max_size=3),
       shift=st.lists(st.floats(-100, 100), min_size=3, max_size=3))
def test_property_metrics_ignore_rigid_motion(case, rotvec, shift):
    p, poses = case
    before = measure(p, poses.corners(p))
    after = measure(p, poses.transformed(Rotation.from_rotvec(rotvec), shift).corners(p))
    assert np.allclose(after.gap_max, before.gap_max, rtol=1e-9, atol=1e-11)
    assert (after.penetrations == before.penetrations).all()
    assert np.allclose(after.penetration_depth, before.penetration_depth, rtol=1e-9, atol=1e-11)


@equivariant_solvers
@property_settings
@given(case=st.one_of(folded_grids(), folded_strips()), exponent=st.sampled_from([-3, 3]))
def test_property_correction_scales_with_the_sheet(key, case, exponent):
    p, start = case
    factor = 10.0 ** exponent
    big = scaled(p, factor)
    start_big = Poses(start.rot, start.pos * factor)
    s = solver_settings(key, iterations=2, dt=0.5 * stability_bound(p, 1.0, 1.0))
    small_result = correct(bare_scene(p, s), start)
    big_result = correct(bare_scene(big, s), start_big)
    assert np.abs(big_result.corners / factor - small_result.corners).max() < 1e-9 * p.sheet_size
    g_small, g_big = gap_stats(p, small_result.corners)[0], gap_stats(big, big_result.corners)[0]
    assert np.allclose(g_big / factor, g_small, rtol=1e-6, atol=1e-12 * p.sheet_size)


# ------------------------------------------- issue 9: bounded work, and the extremes that validate
import json  # noqa: E402
import tracemalloc  # noqa: E402
from pathlib import Path  # noqa: E402

from origami_anim.io import scene_file  # noqa: E402
from origami_anim.model.generators import grid_scene  # noqa: E402

KEYFRAMES_DIR = Path(__file__).resolve().parent.parent / "keyframes"


def test_a_100_by_100_grid_with_10000_inbetweens_is_refused_with_the_estimate():
    """It died in an _ArrayMemoryError traceback; the estimate is made before any frame is."""
    scene = grid_scene(100, 100, inbetweens=10_000)
    said = scene_file.over_budget(scene)
    assert said and f"{scene.n_frames:,} frames of 10,000 faces" in said and "MB in memory" in said
    assert f"{scene_file.BUDGET_VARIABLE}=" in said


def test_the_budget_can_be_raised(monkeypatch):
    scene = grid_scene(100, 100, inbetweens=10_000)
    need = scene_file.estimated_bytes(scene) / 1e6
    monkeypatch.setenv(scene_file.BUDGET_VARIABLE, str(int(need) + 1))
    assert scene_file.over_budget(scene) is None
    monkeypatch.setenv(scene_file.BUDGET_VARIABLE, str(int(need) - 1))
    assert scene_file.over_budget(scene) is not None


def test_the_shipped_scenes_are_well_within_the_budget():
    for path in sorted(KEYFRAMES_DIR.glob("*.yaml")):
        scene = scene_file.load_scene(path)
        assert scene_file.estimated_bytes(scene) < scene_file.memory_budget() / 20, path


def peak_bytes_of_a_run(scene) -> int:
    from origami_anim.report import report_dict

    tracemalloc.start()
    try:
        json.dumps(report_dict(run(scene)))
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def at_inbetweens(scene, n):
    return replace(scene, animation=replace(scene.animation, inbetweens=n),
                   keyframes=tuple(replace(k, inbetweens=None) for k in scene.keyframes))


@pytest.mark.parametrize("case", ["petal", "grid 30x30"])
def test_the_memory_estimate_is_not_below_what_a_run_holds_per_frame(case):
    """The budget's estimate per frame, against what a real run and its report allocate per
    frame: the growth of the peak Python allocation from 5 to 25 in-betweens a segment."""
    base = (scene_file.load_scene(KEYFRAMES_DIR / "petal_fold.yaml") if case == "petal"
            else grid_scene(30, 30).with_correction(solver="projection"))
    small, large = at_inbetweens(base, 5), at_inbetweens(base, 25)
    peak_small, peak_large = peak_bytes_of_a_run(small), peak_bytes_of_a_run(large)
    per_frame = (peak_large - peak_small) / (large.n_frames - small.n_frames)
    estimate = scene_file.estimated_bytes(large) / large.n_frames
    assert per_frame <= estimate, (per_frame, estimate)


@pytest.mark.parametrize("key", SOLVER_KEYS, ids="/".join)
def test_a_single_face_without_creases_runs_with_every_solver(key):
    """The kinematic solver failed with `cannot reshape array of size 0` on a pattern with no crease."""
    pattern = CreasePattern([[0, 0], [1, 0], [1, 1], [0, 1]], [[0, 1, 2, 3]])
    lifted = KeyframeSpec(name="up", faces={0: FacePose(quaternion=(0, 0, 0, 1), position=(0.5, 0.5, 1.0))})
    scene = replace(bare_scene(pattern, solver_settings(key)), keyframes=(KeyframeSpec(flat=True), lifted))
    result = run(scene)
    assert np.isfinite(result.corrected_corners()).all() and result.corrected_metrics.gap_max.max() == 0


EXTREMES = {  # each at the edge of what validate accepts: it must run, finite, with every solver
    "largest stiffness, damping and step": "stiffness: 1e6, damping: 1e6, dt: 10, ",
    "largest stiffness, tiniest step": "stiffness: 1e6, dt: 1e-300, ",
    "tiniest stiffness": "stiffness: 1e-300, ",
}


@pytest.mark.parametrize("scale", [1.01e-6, 1.0, 1e6])  # the smallest sheet validate accepts is 1e-6 across
@pytest.mark.parametrize("extreme", sorted(EXTREMES))
@pytest.mark.parametrize("key", SOLVER_KEYS, ids="/".join)
def test_the_extremes_that_validate_run_finite(tmp_path, key, extreme, scale):
    """Before issue 9, stiffness or damping 1e308 and sheets of 1e-50 validated and then failed with
    ZeroDivisionError, LinAlgError or NaN. Solvers without springs get only the sheet's scale."""
    from origami_anim.errors import SceneError
    from origami_anim.report import report_dict
    from origami_anim.solvers import SOLVERS as SOLVER_CLASSES

    vertices = [[x * scale, y * scale] for x, y in [[0, 0], [0.5, 0], [1, 0], [1, 1], [0.5, 1], [0, 1]]]
    springs = "stiffness" in {f.name for f in SOLVER_CLASSES[key].settings_fields()}
    path = tmp_path / "s.yaml"
    model, solver = key
    path.write_text(f"origami-anim: 1\npattern:\n  vertices: {vertices}\n  faces: [[0, 1, 4, 5], [1, 2, 3, 4]]\n"
                    f"animation: {{inbetweens: 3}}\ncorrection: {{{EXTREMES[extreme] if springs else ''}"
                    f"model: {model}, solver: {solver}, iterations: 20}}\n"
                    "keyframes:\n  - pose: flat\n  - fold_angles: {'1-4': 90}\n")
    try:
        scene = scene_file.load_scene(path)
    except SceneError as e:  # an explicit solver refusing the sub-steps it would need: located, not a crash
        assert "sub-steps" in str(e) and e.problems[0].line is not None, str(e)
        return
    result = run(scene)
    json.dumps(report_dict(result), allow_nan=False)  # strict JSON: no NaN anywhere
    assert np.isfinite(result.corrected_corners()).all()
