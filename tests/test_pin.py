"""The pin effect: pinned faces stay bit for bit at their interpolated pose on every solver that
takes it, the others still close their gaps, and bad pins are refused at their line."""
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from conftest import KEYFRAMES
from origami_anim.cli import main
from origami_anim.correction import correct
from origami_anim.interpolation import interpolate
from origami_anim.io.scene_file import load_scene
from origami_anim.metrics.gaps import gap_stats
from origami_anim.model.keyframes import resolve_keyframes
from origami_anim.model.scene import Effect
from origami_anim.pipeline import run

SOLVERS = [("spring-hinge", "projection"), ("spring-hinge", "explicit"), ("spring-hinge", "semi-implicit"),
           ("spring-hinge", "kinematic"), ("spring-hinge", "newton"), ("spring-mesh", "explicit"),
           ("spring-mesh", "semi-implicit")]


def pinned(scene, faces, **correction):
    return replace(scene.with_correction(**correction), effects=(Effect("pin", {"faces": tuple(faces)}),))


def held_corners(pattern, faces):
    return np.isin(pattern.face_of_corner, faces)


@pytest.mark.parametrize("model, solver", SOLVERS)
@pytest.mark.parametrize("carry", [True, False])
def test_pinned_faces_do_not_move_at_all_and_the_others_close_gaps(petal_scene, model, solver, carry):
    faces = [0]
    extra = {"iterations": 40} if solver == "newton" else {}
    scene = petal_scene if solver != "newton" else load_scene(KEYFRAMES / "valley_pinned.yaml")
    scene = pinned(scene, faces, model=model, solver=solver, carry=carry, **extra)
    raw = interpolate(scene, resolve_keyframes(scene))
    result = correct(scene.pattern, raw, *_schedule_and_correction(scene))
    p = scene.pattern
    raw_corners = raw.corners(p)
    held = held_corners(p, faces)
    assert np.array_equal(result.corners[:, held], raw_corners[:, held])  # bit for bit
    if result.poses is not None:
        assert np.array_equal(result.poses.rot[:, faces], raw.rot[:, faces])
        assert np.array_equal(result.poses.pos[:, faces], raw.pos[:, faces])
    assert not np.allclose(result.corners[:, ~held], raw_corners[:, ~held])  # the others moved
    raw_gap, gap = gap_stats(p, raw_corners)[0], gap_stats(p, result.corners)[0]
    opened = raw_gap > 1e-3
    assert (gap[opened] < raw_gap[opened]).all()


@pytest.mark.parametrize("carry", [True, False])
@pytest.mark.parametrize("global_step", ["laplacian", "gauss-newton"])
def test_the_coupled_global_step_holds_pinned_faces_too(petal_scene, carry, global_step):
    """projection with `global_step: laplacian` (or gauss-newton, whose pinned faces do not turn in
    the solve either): the solve holds the pinned faces' corners as fixed targets, and the targets
    are solved again after each hold. Worst gap on the Petal fold: 0.0060 against the means' 0.024
    carried, 0.028 against 0.066 all at once."""
    scene = pinned(petal_scene, [0], solver="projection", global_step=global_step, anderson=5, carry=carry)
    raw = interpolate(scene, resolve_keyframes(scene))
    result = correct(scene.pattern, raw, *_schedule_and_correction(scene))
    held = held_corners(scene.pattern, [0])
    assert np.array_equal(result.corners[:, held], raw.corners(scene.pattern)[:, held])
    raw_gap, gap = gap_stats(scene.pattern, raw.corners(scene.pattern))[0], gap_stats(scene.pattern, result.corners)[0]
    opened = raw_gap > 1e-3
    assert (gap[opened] < 0.5 * raw_gap[opened]).all()
    means = pinned(petal_scene, [0], solver="projection", carry=carry)
    means_gap = gap_stats(scene.pattern, correct(scene.pattern, raw, *_schedule_and_correction(means)).corners)[0]
    assert gap.max() < 0.5 * means_gap.max()


def _schedule_and_correction(scene):
    from origami_anim.interpolation import schedule

    return schedule(scene, resolve_keyframes(scene)), scene.correction


def test_pinning_a_vertex_holds_every_face_touching_it(petal_scene):
    scene = replace(petal_scene.with_correction(solver="projection"), effects=(Effect("pin", {"vertices": (0,)}),))
    raw = interpolate(scene, resolve_keyframes(scene))
    result = correct(scene.pattern, raw, *_schedule_and_correction(scene))
    faces = np.unique(scene.pattern.face_of_corner[scene.pattern.vertex_of_corner == 0])
    assert len(faces) == 3
    held = held_corners(scene.pattern, faces)
    assert np.array_equal(result.corners[:, held], raw.corners(scene.pattern)[:, held])


def test_shipped_pinned_scene_holds_the_right_half_and_the_left_one_follows():
    result = run(load_scene(KEYFRAMES / "valley_pinned.yaml"))
    p = result.scene.pattern
    held = held_corners(p, [1])
    raw, corrected = result.raw_corners(), result.corrected_corners()
    assert np.array_equal(corrected[:, held], raw[:, held])
    assert result.raw_metrics.gap_max.max() > 0.1 and result.corrected_metrics.gap_max.max() < 1e-3
    assert np.abs(corrected[:, ~held] - raw[:, ~held]).max() > 0.05  # the left half moved to meet the held one
    bare = run(replace(result.scene, effects=()))
    assert np.abs(bare.corrected_corners()[:, held] - raw[:, held]).max() > 0.02  # without the pin the held half moves


def test_pin_off_runs_the_bare_solver_bit_for_bit(petal_scene):
    scene = petal_scene.with_correction(solver="projection")
    raw = interpolate(scene, resolve_keyframes(scene))
    bare = correct(scene.pattern, raw, *_schedule_and_correction(scene))
    again = correct(scene.pattern, raw, *_schedule_and_correction(replace(scene, effects=())))
    assert np.array_equal(bare.corners, again.corners)


VALLEY = """origami-anim: 1
pattern:
  vertices: [[0, 0], [0.5, 0], [1, 0], [1, 1], [0.5, 1], [0, 1]]
  faces: [[0, 1, 4, 5], [1, 2, 3, 4]]
  assignments: {"1-4": V}
animation: {inbetweens: 4}
"""
KEYS = """keyframes:
  - pose: flat
  - fold_angles: {"1-4": 90}
"""


def refused(tmp_path, capsys, body: str) -> str:
    path = tmp_path / "scene.yaml"
    path.write_text(VALLEY + body + KEYS)
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err.replace(str(path), "scene.yaml").strip()


def test_an_unknown_face_is_refused_at_its_place_in_the_list(tmp_path, capsys):
    err = refused(tmp_path, capsys, "effects:\n  - pin: {faces: [1, 7]}\n")
    assert err == ("scene.yaml:8:22: effects[0].pin.faces[1]: 7 is not a face index of this pattern; allowed: 0..1")


def test_an_unknown_vertex_is_refused(tmp_path, capsys):
    err = refused(tmp_path, capsys, "effects:\n  - pin: {vertices: [6]}\n")
    assert err.startswith("scene.yaml:8:") and "effects[0].pin.vertices[0]: 6 is not a vertex index" in err


def test_an_empty_pin_is_refused(tmp_path, capsys):
    err = refused(tmp_path, capsys, "effects:\n  - pin: {faces: []}\n")
    assert err.startswith("scene.yaml:8:") and "effects[0].pin: pin needs the paper it holds" in err


def test_kinematic_holding_two_faces_is_refused(tmp_path, capsys):
    err = refused(tmp_path, capsys, "correction: {solver: kinematic}\neffects:\n  - pin: {faces: [0, 1]}\n")
    assert "effects[0].pin: solver kinematic holds 1 face still" in err and "projection or newton" in err


# ------------------------------------------------------------------ pin with contact
RIGID_SOLVERS = ["projection", "explicit", "semi-implicit", "kinematic", "newton"]


def pinned_petal_with_contact(solver, faces, inbetweens=4):
    scene = load_scene(KEYFRAMES / "petal_fold_contact.yaml").with_correction(solver=solver)
    return replace(scene, animation=replace(scene.animation, inbetweens=inbetweens),
                   effects=scene.effects + (Effect("pin", {"faces": tuple(faces)}),))


@pytest.mark.parametrize("solver", RIGID_SOLVERS)
def test_pinned_faces_with_contact_stay_at_their_raw_pose_and_nothing_crosses(solver):
    from origami_anim.metrics.penetration import penetration
    from origami_anim.metrics.thickness import crossings_at_shared_vertex, thickness

    faces = [0]  # a corner flap: it turns 180 degrees on its raw path, into the preliminary base's stack
    scene = pinned_petal_with_contact(solver, faces)
    result = run(scene, with_metrics=False)
    p, out, raw = scene.pattern, result.corrected_corners(), result.raw_corners()
    held = held_corners(p, faces)
    assert np.abs(raw[:, held] - raw[0, held]).max() > 0.5  # the pinned face moves (it is no still root)
    assert np.array_equal(out[:, held], raw[:, held])  # bit for bit
    assert not np.allclose(out[:, ~held], raw[:, ~held])  # contact and the closing moved the others
    at_vertex, apart = crossings_at_shared_vertex(p, penetration(p, out))
    assert apart.sum() == 0 and at_vertex.sum() == 0
    assert thickness(p, out, 0.005).min_distance.min() >= 0.5 * 0.005
    assert gap_stats(p, out)[0].max() <= 1e-9 * p.sheet_size


def test_pin_with_contact_runs_from_the_scene_file_and_an_impossible_pin_is_one_line(tmp_path, capsys):
    text = (KEYFRAMES / "petal_fold_contact.yaml").read_text().replace("inbetweens: 30", "inbetweens: 2")
    scene = tmp_path / "pinned.yaml"
    scene.write_text(text.replace("  - contact: {thickness: 0.005}\n", "  - contact: {thickness: 0.005}\n  - pin: {faces: [12]}\n"))
    assert main(["validate", str(scene)]) == 0
    loaded = load_scene(scene)
    result = run(loaded, with_metrics=False)
    held = held_corners(loaded.pattern, [12])
    assert np.array_equal(result.corrected_corners()[:, held], result.raw_corners()[:, held])
    # faces 0 and 3 both held: the raw preliminary base lays them into one plane (zero thickness), so
    # one of them would have to give way: refused, not passed through
    both = tmp_path / "both.yaml"
    both.write_text(text.replace("  - contact: {thickness: 0.005}\n", "  - contact: {thickness: 0.005}\n  - pin: {faces: [0, 3]}\n"))
    capsys.readouterr()
    assert main(["report", str(both), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "a pinned face (of faces [0, 3]) would pass through other paper" in err[0]
    assert not list((tmp_path / "out").glob("both.*"))  # nothing half-written


def test_contact_carries_the_sheet_with_the_pinned_faces_and_refuses_one_it_cannot_hold():
    from origami_anim.effects.contact import ContactError
    from origami_anim.effects.contact_pin import PinnedContact

    from test_contact import layers_at, two_squares

    pattern, t = two_squares(), 0.01  # face 0 below, face 1 above
    contact = PinnedContact(pattern, t, pinned=np.array([1]))
    start = layers_at(pattern, [0.02])[0]
    turned = start.copy()  # the pinned top layer turned 30 degrees about the vertical and lowered near the other
    c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
    turned[4:] = start[4:] @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T - [0.0, 0.0, 0.016]
    out = contact.resolve(start, turned)
    assert np.array_equal(out[4:], turned[4:])  # the pinned face where it was sent
    assert out[:4, 2].max() < 0.0  # the other one pushed down out of its way (only it moves) ...
    assert out[4:, 2].min() - out[:4, 2].max() >= 0.5 * t  # ... toward a thickness below it
    through = layers_at(pattern, [-0.02])[0]  # the pinned top layer driven down through the bottom one
    down = PinnedContact(pattern, t, pinned=np.array([1]))
    out = down.resolve(start, through)
    assert np.array_equal(out[4:], through[4:]) and out[:4, 2].max() < out[4:, 2].min()  # carried: pushed below it
    both = PinnedContact(pattern, t, pinned=np.array([0, 1]))  # both held, one driven through the other
    with pytest.raises(ContactError, match="a pinned face"):
        both.resolve(start, through)
