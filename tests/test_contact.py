"""Contact with thickness (issue 8): frames reached without crossing, layers held about T apart."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import ipctk
import numpy as np
import pytest

from origami_anim.effects.contact import Contact, ContactError, rigid_fit, rigid_motions
from origami_anim.interpolation import interpolate
from origami_anim.io.scene_file import load_scene
from origami_anim.metrics.gaps import gap_stats
from origami_anim.metrics.measure import continuous_fold_angles
from origami_anim.metrics.penetration import penetration
from origami_anim.metrics.thickness import added_crossings, thickness
from origami_anim.model import generators
from origami_anim.model.keyframes import resolve_keyframes
from origami_anim.model.pattern import CreasePattern
from origami_anim.model.poses import Poses
from origami_anim.model.scene import KeyframeSpec
from origami_anim.solvers import projection

ipctk.set_logger_level(ipctk.LoggerLevel.error)
ROOT = Path(__file__).resolve().parent.parent


def two_squares() -> CreasePattern:
    """Two unit squares that share no vertex: two separate layers."""
    square = [[0, 0], [1, 0], [1, 1], [0, 1]]
    return CreasePattern(np.array(square + square, dtype=float), ((0, 1, 2, 3), (4, 5, 6, 7)))


def layers_at(pattern: CreasePattern, heights) -> np.ndarray:
    """Frames (N, C, 3): the first square at z = 0, the second at each height, shifted a little in x
    so no corner lies exactly above another."""
    frames = np.zeros((len(heights), pattern.n_corners, 3))
    frames[:, :, :2] = pattern.corner_xy
    frames[:, 4:, 0] += 0.01
    frames[:, 4:, 2] = np.asarray(heights)[:, None]
    return frames


def accordion(nx: int, steps: int = 25) -> tuple[CreasePattern, np.ndarray]:
    """A square grid pleated as an accordion from flat to flat-folded (rho 0 -> 180 degrees): on the
    rigid motion, so the raw frames close every hinge and stack all nx layers in one plane at the end."""
    pattern = generators.square_grid(nx, 1)
    angles = generators.grid_pleat_angles(pattern, np.linspace(0.0, np.pi, steps), 0)
    return pattern, generators.folded_poses(pattern, angles).corners(pattern)


def test_two_layers_pushed_through_each_other_stay_a_thickness_apart():
    pattern, t = two_squares(), 0.01
    raw = layers_at(pattern, np.linspace(0.05, -0.05, 11))  # the top layer driven down through the bottom one
    assert penetration(pattern, raw).pairs.sum() == 0  # zero thickness: a static test per frame sees nothing
    contact = Contact(pattern, t)
    out = contact.sequence(raw)
    measured = thickness(pattern, out, t)
    assert measured.min_distance.min() >= 0.9 * t
    assert (out[:, 4:, 2].mean(axis=1) > out[:, :4, 2].mean(axis=1)).all()  # the top layer stays on top
    assert not any(contact.crossing(frame) for frame in out)


def test_a_fast_layer_cannot_tunnel_between_two_frames():
    pattern = two_squares()
    raw = layers_at(pattern, [0.05, -0.05])  # one step from above to below: no frame in between
    out = Contact(pattern, 0.01).sequence(raw)
    assert out[1, 4:, 2].min() > out[1, :4, 2].max()


def test_an_accordion_folds_flat_with_every_frame_free_and_its_stack_a_thickness_per_layer():
    pattern, raw = accordion(4)
    t = 0.01
    contact = Contact(pattern, t)
    out = contact.sequence(raw)
    assert penetration(pattern, out).pairs.sum() == 0
    assert not any(contact.crossing(frame) for frame in out)
    angles = np.abs(continuous_fold_angles(pattern, out))
    assert angles.max() <= np.pi  # the hinges stop at 180: thickness opens them a little
    assert angles[-1][angles[-1] > 0].min() > np.radians(170)  # ... and only a little
    height = np.ptp(out[-1] @ np.array([1.0, 0.0, 0.0]))  # the stack's layers are planes x = const
    assert height >= 0.9 * 3 * t  # 4 layers: 3 thicknesses tall
    assert thickness(pattern, out, t).min_distance.min() >= 0.5 * t


def test_layer_order_is_the_order_the_fold_built():
    pattern, raw = accordion(4)
    out = Contact(pattern, 0.01).sequence(raw)
    x_raw = raw[-8, :, 0].reshape(4, 4).mean(axis=1)  # each face's place across the stack, near the end
    x_out = out[-1, :, 0].reshape(4, 4).mean(axis=1)
    assert (np.argsort(x_out) == np.argsort(x_raw)).all()


def test_the_first_frame_must_start_free():
    pattern = two_squares()
    touching = layers_at(pattern, [0.0, 0.0])
    with pytest.raises(ContactError, match="first frame has layers that touch"):
        Contact(pattern, 0.01).sequence(touching)
    crossing = layers_at(pattern, [0.0])
    crossing[0, 4:, 2] = np.linspace(-0.1, 0.1, 4)  # the second square tilted through the first
    with pytest.raises(ContactError, match="passing through each other"):
        Contact(pattern, 0.01).check_start(crossing[0])


def test_a_scene_starting_from_a_flat_stack_is_refused_in_one_line(tmp_path, capsys):
    from origami_anim.cli import main

    scene = tmp_path / "stack.yaml"
    scene.write_text((ROOT / "keyframes" / "petal_fold.yaml").read_text().replace("effects: []", "effects: [{contact: {thickness: 0.005}}]")
                     .replace("solver: kinematic", "solver: projection").replace("inbetweens: 60", "inbetweens: 2"))
    assert main(["report", str(scene), "-o", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "contact: the first frame" in err and "flat sheet" in err and "Traceback" not in err


def test_a_crease_never_folds_past_180():
    pattern = generators.square_grid(2, 1)
    rho = np.radians(np.linspace(150.0, 200.0, 11))  # the raw fold goes 20 degrees through itself
    raw = generators.folded_poses(pattern, generators.grid_pleat_angles(pattern, rho, 0)).corners(pattern)
    contact = Contact(pattern, 1e-3)
    limited = np.array([contact.crease_limit(raw[0], frame) for frame in raw])
    assert (limited[rho <= np.pi] == 1.0).all() and (limited[-1] < 1.0).all()
    out = contact.sequence(raw)
    assert np.abs(continuous_fold_angles(pattern, out)).max() <= np.pi


def test_rigid_fit_returns_rigid_corners_unchanged_and_makes_others_rigid():
    pattern = generators.miura_ori(3, 2)
    corners = generators.folded_poses(pattern, generators.miura_fold_angles(pattern, 1.0)).corners(pattern)[0]
    np.testing.assert_allclose(rigid_fit(pattern, corners), corners, atol=1e-12)
    noisy = corners + np.random.default_rng(0).normal(scale=1e-2, size=corners.shape)
    fitted = rigid_fit(pattern, noisy)
    np.testing.assert_allclose(rigid_fit(pattern, fitted), fitted, atol=1e-12)


def test_added_crossings_are_those_the_raw_frame_lacks():
    from origami_anim.correction import correct_scene

    scene = load_scene(ROOT / "keyframes" / "petal_fold.yaml")
    scene = dataclasses.replace(scene, animation=dataclasses.replace(scene.animation, inbetweens=10),
                                correction=scene.correction.with_(solver="projection"))
    raw = interpolate(scene, resolve_keyframes(scene))
    before = penetration(scene.pattern, raw.corners(scene.pattern))
    after = penetration(scene.pattern, correct_scene(scene, raw).corners)
    counts, rows = added_crossings(before, after)
    assert counts.sum() > 0  # the projection solver tilts layers through each other (issue 8)
    assert counts.sum() <= after.pairs.sum() and (counts <= after.pairs).all()
    raw_keys = {tuple(r) for r in before.offending}
    assert all(tuple(r) not in raw_keys for r in rows)
    assert added_crossings(after, after)[0].sum() == 0


def petal_from_flat(inbetweens: int):
    scene = load_scene(ROOT / "keyframes" / "petal_fold.yaml")
    flat = KeyframeSpec(name="flat sheet", fold_angles={}, root=scene.keyframes[0].root)
    moving = tuple(dataclasses.replace(k, hold=None, easing=None) for k in scene.keyframes)  # the motion, untimed
    scene = dataclasses.replace(scene, keyframes=(flat,) + moving,
                                animation=dataclasses.replace(scene.animation, inbetweens=inbetweens, hold=0.0,
                                                              easing="linear", interpolation="fold-angles"))
    return scene, interpolate(scene, resolve_keyframes(scene)).corners(scene.pattern)


def set_corners(state, corners: np.ndarray) -> None:
    """A one-frame projection state placed at (rigid) corners."""
    rot, pos = rigid_motions(state.pattern, corners)
    state.set_poses(rot[None], pos[None])


def projection_iterations(pattern: CreasePattern, iterations: int = 5):
    """The projection solver's gap closing as `solve(corners) -> corners`, for contact to alternate with."""
    state = projection.ProjectionState(pattern, Poses.flat(pattern))

    def solve(corners: np.ndarray) -> np.ndarray:
        set_corners(state, corners)
        state.previous_rows = state.energy = None
        for _ in range(iterations):
            projection.projection_step(state, 1.0, None, 0.7)
        return state.corners()[0]
    return solve


def test_the_petal_fold_from_the_flat_sheet_never_crosses_with_the_projection_solver():
    scene, raw = petal_from_flat(inbetweens=8)
    pattern, t = scene.pattern, 0.005
    contact = Contact(pattern, t)
    assert any(contact.crossing(frame) for frame in raw)  # the raw frames' sheet does cross
    out = contact.sequence(raw, projection_iterations(pattern))
    assert not any(contact.crossing(frame) for frame in out)
    assert thickness(pattern, out, t).min_distance.min() > 0.1 * t
    assert gap_stats(pattern, out)[0].max() < 0.05  # the solver still closes the hinges it alternates with


def test_crossings_split_by_whether_the_faces_share_a_vertex():
    from origami_anim.metrics.thickness import crossings_at_shared_vertex

    scene, raw = petal_from_flat(inbetweens=6)
    pattern = scene.pattern
    solve = projection_iterations(pattern)
    bare = np.stack([raw[0]] + [solve(solve(frame)) for frame in raw[1:]])
    with_contact = Contact(pattern, 0.005).sequence(raw, solve)
    faces = [set(f) for f in pattern.faces]
    for corners in (bare, with_contact):
        result = penetration(pattern, corners)
        at_vertex, apart = crossings_at_shared_vertex(pattern, result)
        expected = sum(bool(faces[a] & faces[b]) for _, a, b in result.offending)
        assert at_vertex.sum() == expected and (at_vertex + apart == result.pairs).all()
    assert crossings_at_shared_vertex(pattern, penetration(pattern, bare))[1].sum() > 0  # the bare solver crosses
    assert crossings_at_shared_vertex(pattern, penetration(pattern, with_contact))[1].sum() == 0  # contact: never


def test_forces_push_close_layers_apart_and_vanish_beyond_the_thickness():
    pattern, t = two_squares(), 0.01
    close, far = layers_at(pattern, [0.5 * t, 2.0 * t])
    force = Contact(pattern, t).forces(close, stiffness=1.0)
    assert (force[4:, 2] > 0).all() and (force[:4, 2] < 0).all()  # the top layer up, the bottom one down
    np.testing.assert_allclose(force.sum(axis=0), 0.0, atol=1e-9 * np.abs(force).max())  # action = reaction
    assert not Contact(pattern, t).forces(far, stiffness=1.0).any()


def test_contact_does_not_make_the_petal_fold_pop():
    from origami_anim.interpolation import key_frame_indices
    from origami_anim.metrics.smoothness import STEP_LIMIT, corner_steps, step_ratio

    scene, raw = petal_from_flat(inbetweens=8)
    out = Contact(scene.pattern, 0.005).sequence(raw, projection_iterations(scene.pattern))
    ratio = step_ratio(raw, out, key_frame_indices(scene))
    assert ratio.max() <= STEP_LIMIT
    jumped = raw.copy()
    jumped[5] += 1.0  # one frame thrown a sheet away: the measure sees it
    assert step_ratio(raw, jumped, key_frame_indices(scene)).max() > STEP_LIMIT
    assert corner_steps(raw)[0] == 0.0 and (corner_steps(raw)[1:] > 0).all()


def test_a_contact_run_driven_like_a_solver_keeps_every_frame_free():
    from origami_anim.effects.contact import ContactRun

    scene, raw = petal_from_flat(inbetweens=6)
    pattern = scene.pattern
    run = ContactRun(Contact(pattern, 0.005), every=5)
    state = projection.ProjectionState(pattern, Poses.flat(pattern))
    out = []
    for frame in raw:  # what a solver does with it: start, iterate, finish, frame after frame
        set_corners(state, run.begin(frame))
        state.previous_rows = state.energy = None
        for _ in range(10):
            projection.projection_step(state, 1.0, None, 0.7)
            moved = run.after_step(state.corners()[0])
            if moved is not None:
                set_corners(state, moved)
                state.previous_rows = state.energy = None
        out.append(run.finish(state.corners()[0]))
    out = np.stack(out)
    contact = run.contact
    assert not any(contact.crossing(frame) for frame in out)
    assert thickness(pattern, out, 0.005).min_distance.min() > 0.1 * 0.005
    assert gap_stats(pattern, out)[0].max() < 0.05


# ------------------------------------------------------------------ the scene-file effect
def effect_scene(tmp_path, correction: str, effects: str):
    from test_protocol import scene_file

    return scene_file(tmp_path, correction, effects)


def refused_line(tmp_path, capsys, correction: str, effects: str) -> str:
    from origami_anim.cli import main

    path = effect_scene(tmp_path, correction, effects)
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err.replace(str(path), "scene.yaml")


def test_contact_needs_a_positive_thickness_the_projection_solver_and_carry(tmp_path, capsys):
    assert "scene.yaml:9:26: effects[0].contact.thickness: input should be greater than 0" in refused_line(
        tmp_path, capsys, "correction: {solver: projection}\n", "effects:\n  - contact: {thickness: 0}\n")
    assert "scene.yaml:9:14: effects[0].contact.thickness" in refused_line(
        tmp_path, capsys, "correction: {solver: projection}\n", "effects:\n  - contact: {}\n")
    err = refused_line(tmp_path, capsys, "correction: {model: spring-mesh, solver: semi-implicit}\n",
                       "effects:\n  - contact: {thickness: 0.01}\n")
    assert "effects[0].contact: contact moves rigid faces: it needs the spring-hinge model with solver projection, newton, kinematic" in err
    err = refused_line(tmp_path, capsys, "correction: {solver: projection, carry: false}\n",
                       "effects:\n  - contact: {thickness: 0.01}\n")
    assert "correction.carry: contact reaches each frame from the one before" in err


def test_the_petal_fold_contact_scene_never_crosses_and_keeps_its_gap():
    from origami_anim import pipeline
    from origami_anim.metrics.thickness import crossings_at_shared_vertex

    scene = load_scene(ROOT / "keyframes" / "petal_fold_contact.yaml")
    scene = dataclasses.replace(scene, animation=dataclasses.replace(scene.animation, inbetweens=10))
    t = scene.effects[0].params["thickness"]
    with_contact = pipeline.run(scene, with_metrics=False)
    bare = pipeline.run(dataclasses.replace(scene, effects=()), with_metrics=False)
    out, pattern = with_contact.corrected_corners(), scene.pattern
    contact = Contact(pattern, t)
    assert not any(contact.crossing(frame) for frame in out)  # the sheet: in every frame ...
    at_vertex, apart = crossings_at_shared_vertex(pattern, penetration(pattern, out))
    assert apart.sum() == 0 and at_vertex.sum() == 0  # ... and the faces, at a shared vertex too (frames closed)
    assert any(contact.crossing(frame) for frame in bare.corrected_corners())  # without contact they cross
    assert thickness(pattern, out, t).min_distance.min() > 0.5 * t
    gap, bare_gap = gap_stats(pattern, out)[0].max(), gap_stats(pattern, bare.corrected_corners())[0].max()
    assert gap <= max(2.0 * bare_gap, t)  # issue 8's rule for the gap


def test_contact_off_is_the_bare_projection_solver_bit_for_bit():
    from origami_anim import correction as correction_module
    from origami_anim import pipeline
    from origami_anim.solvers import catalog
    from origami_anim.solvers.protocol import RigidFrames

    scene = load_scene(ROOT / "keyframes" / "petal_fold_contact.yaml")
    scene = dataclasses.replace(scene, effects=(), animation=dataclasses.replace(scene.animation, inbetweens=4))
    assert scene.correction.method.contact is None and scene.correction.method.prepare(scene.pattern, None, None) \
        == catalog.HingeProjection()
    result = pipeline.run(scene, with_metrics=False)
    raw = interpolate(scene, resolve_keyframes(scene))
    weights = correction_module.carry_weights(scene)
    frames = RigidFrames()  # the carry loop by hand around the bare kernel
    out, carried = frames.new_output(raw), frames.no_correction(raw)
    for j in range(raw.n_frames):
        state = projection.ProjectionState(scene.pattern, frames.carried_start(raw, j, carried, weights[j]))
        for _ in range(10):
            projection.projection_step(state, 1.0, None, 0.7)
        frames.store(out, j, state)
        carried = frames.correction_of(raw, j, out)
    assert np.array_equal(result.corrected_corners(), frames.carried_result(scene.pattern, out)[1].corners(scene.pattern))


def test_the_report_has_contact_columns_only_when_the_scene_has_contact(tmp_path):
    import csv as csv_module
    import json

    from origami_anim.cli import main

    scene = tmp_path / "petal.yaml"
    scene.write_text((ROOT / "keyframes" / "petal_fold_contact.yaml").read_text().replace("inbetweens: 30", "inbetweens: 4"))
    assert main(["report", str(scene), "-o", str(tmp_path)]) == 0
    rows = list(csv_module.DictReader((tmp_path / "petal.csv").open()))
    assert all(int(r["contact_crossings_apart"]) == 0 for r in rows)
    assert all(float(r["contact_min_distance"]) > 0 for r in rows)
    data = json.loads((tmp_path / "petal.json").read_text())
    assert len(data["contact"]["thickness_violations"]) == len(rows) and data["effects"][0]["kind"] == "contact"
    bare = tmp_path / "bare.yaml"
    bare.write_text(scene.read_text().replace("effects:\n  - contact: {thickness: 0.005}", "effects: []"))
    assert main(["report", str(bare), "-o", str(tmp_path)]) == 0
    assert not any(k.startswith("contact_") for k in next(csv_module.DictReader((tmp_path / "bare.csv").open())))


@pytest.mark.parametrize("solver", ["semi-implicit", "explicit"])
def test_the_dynamics_solvers_take_contact_too(solver):
    from origami_anim import pipeline
    from origami_anim.metrics.thickness import crossings_at_shared_vertex

    scene = load_scene(ROOT / "keyframes" / "petal_fold_contact.yaml").with_correction(solver=solver)
    scene = dataclasses.replace(scene, animation=dataclasses.replace(scene.animation, inbetweens=4))
    out = pipeline.run(scene, with_metrics=False).corrected_corners()
    bare = pipeline.run(dataclasses.replace(scene, effects=()), with_metrics=False).corrected_corners()
    pattern, contact = scene.pattern, Contact(scene.pattern, 0.005)
    assert not any(contact.crossing(frame) for frame in out)
    at_vertex, apart = crossings_at_shared_vertex(pattern, penetration(pattern, out))
    assert apart.sum() == 0 and at_vertex.sum() == 0  # their frames end closed by the barrier too
    assert crossings_at_shared_vertex(pattern, penetration(pattern, bare))[0].sum() > 0  # bare, faces cross there
    assert gap_stats(pattern, out)[0].max() <= 2.0 * gap_stats(pattern, bare)[0].max()


# ------------------------------------------------------------------ the shortcuts that skip CCD
def test_a_region_lets_small_moves_through_without_ccd_and_refuses_one_that_would_cross():
    from origami_anim.effects.contact import Region

    pattern, t = two_squares(), 0.01
    contact = Contact(pattern, t)
    start = contact.points(layers_at(pattern, [0.02])[0])  # the top layer 2 thicknesses above
    region = Region.at(contact, start, 0.0)
    assert 0 < region.floor <= 0.1 * t and (region.room > 0).all()
    nudged = start.copy()
    nudged[4:, 2] -= 0.5 * region.room[4:]  # down, within its room: free without CCD ...
    assert contact.free_without_ccd(start, nudged)
    found = ipctk.Candidates()
    found.build(contact.mesh, start, nudged, t)
    assert found.compute_collision_free_stepsize(contact.mesh, start, nudged, 0.0, ipctk.AdditiveCCD()) == 1.0  # ... as CCD says
    through = start.copy()
    through[4:, 2] -= 0.04  # down through the bottom layer: the region must not let it pass
    assert not region.holds(through) and not contact.free_without_ccd(start, through)
    out = contact.resolve(layers_at(pattern, [0.02])[0], layers_at(pattern, [-0.02])[0])
    assert out[4:, 2].min() > out[:4, 2].max()  # CCD stopped it above


def test_a_region_room_keeps_every_pair_above_the_floor_when_both_sides_use_it():
    from origami_anim.effects.contact import Region

    pattern, t = two_squares(), 0.01
    contact = Contact(pattern, t)
    start = contact.points(layers_at(pattern, [0.02])[0])
    region = Region.at(contact, start, 0.0)

    def toward_each_other(share):
        moved = start.copy()
        moved[4:, 2] -= share * region.room[4:]
        moved[:4, 2] += share * region.room[:4]
        return moved

    held = toward_each_other(0.99)
    assert region.holds(held)
    assert (held[4:, 2] - held[:4, 2]).min() >= region.floor  # both used their room: still above the floor
    assert not region.holds(toward_each_other(1.01))


def test_rigid_motions_are_kabsch_rotations_and_an_inverted_face_is_still_a_rotation():
    pattern = generators.miura_ori(4, 3)
    corners = generators.folded_poses(pattern, generators.miura_fold_angles(pattern, 1.2)).corners(pattern)[0]
    noisy = corners + np.random.default_rng(1).normal(scale=1e-2, size=corners.shape)
    rot, pos = rigid_motions(pattern, noisy)
    f = pattern.face_of_corner
    p = pattern.corner_local - (pattern.corner_to_face @ pattern.corner_local / pattern.face_sizes[:, None])[f]
    q = noisy - (pattern.corner_to_face @ noisy / pattern.face_sizes[:, None])[f]
    u, _, vt = np.linalg.svd((pattern.corner_to_face @ (p[:, :, None] * q[:, None, :]).reshape(-1, 9)).reshape(-1, 3, 3))
    d = np.sign(np.linalg.det(np.einsum("fij,fjk->fik", u, vt)))
    vt[:, 2] *= d[:, None]
    np.testing.assert_allclose(rot, np.einsum("fji,fkj->fik", vt, u), atol=1e-9)  # Kabsch by SVD
    inverted = corners.copy()
    a, b = pattern.corner_offsets[0], pattern.corner_offsets[1]
    inverted[a:b] = inverted[a:b][::-1]  # face 0's corners in mirrored order
    rot, _ = rigid_motions(pattern, inverted)
    np.testing.assert_allclose(np.einsum("fji,fjk->fik", rot, rot), np.broadcast_to(np.eye(3), rot.shape), atol=1e-12)
    assert np.linalg.det(rot).min() > 0.999


def test_closest_point_weights_are_ipctks_own():
    pattern = generators.miura_ori(6, 6)
    contact = Contact(pattern, 0.02)
    corners = generators.folded_poses(pattern, generators.miura_fold_angles(pattern, 3.1)).corners(pattern)[0]
    corners = corners + np.random.default_rng(0).normal(scale=0.003, size=corners.shape)
    points = contact.points(corners)
    found = contact.collisions(points, 0.05)
    ids, weights = contact.stencils(found, points)
    edges, faces = contact.mesh.edges, contact.mesh.faces
    every = [c for group in (found.vv_collisions, found.ev_collisions, found.ee_collisions, found.fv_collisions)
             for c in group]
    assert len(every) == len(ids) > 100 and {len(c.vertex_ids(edges, faces)) for c in every} == {4}
    kinds = {type(c).__name__ for c in every}
    assert {"EdgeEdgeNormalCollision", "FaceVertexNormalCollision"} <= kinds
    theirs = np.stack([c.vertex_ids(edges, faces) for c in every])
    np.testing.assert_array_equal(np.where(theirs < 0, 0, theirs), ids)
    vector = np.einsum("pk,pki->pi", weights, points[ids])
    for c, mine in zip(every, vector):
        w = c.compute_coefficients(points, edges, faces)
        reference = np.einsum("k,ki->i", w, points[np.maximum(c.vertex_ids(edges, faces)[:len(w)], 0)])
        np.testing.assert_allclose(np.abs(mine), np.abs(reference), atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(mine), np.sqrt(c.compute_distance(points, edges, faces)), atol=1e-12)
