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
def test_the_coupled_global_step_holds_pinned_faces_too(petal_scene, carry):
    """projection with `global_step: laplacian`: the solve holds the pinned faces' corners as fixed
    targets, and the targets are solved again after each hold. Worst gap on the Petal fold: 0.0060
    against the means' 0.024 carried, 0.028 against 0.066 all at once."""
    scene = pinned(petal_scene, [0], solver="projection", global_step="laplacian", anderson=5, carry=carry)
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


def test_pin_with_contact_is_refused(tmp_path, capsys):
    err = refused(tmp_path, capsys, "effects:\n  - contact: {thickness: 0.01}\n  - pin: {faces: [0]}\n")
    assert "effects[1].pin: pin and contact together are not supported yet" in err
