import numpy as np
import pytest

from origami_anim import forward
from origami_anim.metrics.gaps import gap_stats
from origami_anim.model.keyframes import resolve_keyframes
from origami_anim.model.kinematics import FLAT_TOLERANCE, fold_angles, fold_angles_from_corners, fold_sides
from origami_anim.model.poses import orthonormality_error


def test_valley_90_places_the_right_half_upright(valley_pattern):
    k = valley_pattern.crease_index["1-4"]
    angles = np.zeros((1, 1))
    angles[0, k] = np.radians(90)
    poses = forward(valley_pattern, angles, root=0)
    corners = poses.corners(valley_pattern)[0]
    right = corners[valley_pattern.face_of_corner == 1]
    assert np.allclose(right[:, 0], 0.5)  # folded up onto the plane x = 0.5
    assert right[:, 2].max() == pytest.approx(0.5)  # a valley lifts toward +z
    normals = poses.normals()[0]
    assert np.degrees(np.arccos(normals[0] @ normals[1])) == pytest.approx(90)


def test_petal_keyframes_close_exactly(petal_scene):
    p = petal_scene.pattern
    for key in resolve_keyframes(petal_scene):
        gap_max, _ = gap_stats(p, key.poses.corners(p))
        assert gap_max[0] < 1e-12
        assert orthonormality_error(key.poses.rot) < 1e-12


def test_petal_half_lifted_tip_height(petal_scene):
    keys = resolve_keyframes(petal_scene)
    p = petal_scene.pattern
    corners = keys[1].poses.corners(p)[0]
    assert np.allclose(corners[p.vertex_of_corner == 0, 2], 0.5)  # tip c1 stands 0.5 above the base


@pytest.mark.parametrize("measure", ["poses", "corners"])
def test_fold_angles_round_trip_with_flat_sides(petal_scene, measure):
    p = petal_scene.pattern
    for key in resolve_keyframes(petal_scene):
        hint = np.sign(key.angles)
        if measure == "poses":
            got = fold_angles(p, key.poses, hint)[0]
        else:
            got = fold_angles_from_corners(p, key.poses.corners(p), hint)[0]
        assert np.allclose(got, key.angles, atol=1e-9)


def test_forward_is_vectorised_over_frames(valley_pattern):
    angles = np.radians(np.linspace(0, 180, 7))[:, None]
    poses = forward(valley_pattern, angles)
    assert poses.rot.shape == (7, 2, 4)
    got = fold_angles(valley_pattern, poses, hint=np.ones(1))[:, 0]
    assert np.allclose(got, angles[:, 0])


def test_fold_sides_take_a_flat_folds_side_from_the_hint_then_the_nearest_frame():
    near = np.pi - 0.5 * FLAT_TOLERANCE  # flat: its sign is the residual's lean, not a side
    angles = np.array([[near, -near, 1.0, near],
                       [-near, near, -1.0, -near],
                       [-2.0, near, -1.0, near],
                       [-near, near, -1.0, -near]])
    hint = np.array([0.0, -1.0, 1.0, 0.0])
    sides = fold_sides(angles, hint)
    assert sides[:, 1].tolist() == [-1, -1, -1, -1]  # flat throughout: the hint
    assert sides[:, 2].tolist() == [1, -1, -1, -1]  # decided by the angle: the hint does not overrule it
    assert sides[:, 0].tolist() == [-1, -1, -1, -1]  # no hint: the nearest decided frame, here the next
    assert sides[:, 3].tolist() == [1, 1, 1, 1]  # never decided: valley
    decisive = np.pi - 2.0 * FLAT_TOLERANCE
    assert fold_sides(np.array([[-decisive]]), np.ones(1)).tolist() == [[-1]]


def test_a_flat_fold_measured_a_hair_past_pi_keeps_its_hinted_side(valley_pattern):
    angles = np.array([[np.pi - 0.5 * FLAT_TOLERANCE], [np.pi + 0.5 * FLAT_TOLERANCE]])
    poses = forward(valley_pattern, angles)
    for hint in (1.0, -1.0):
        got = fold_angles(valley_pattern, poses, hint=np.full(1, hint))[:, 0]
        assert np.allclose(got, hint * (np.pi - 0.5 * FLAT_TOLERANCE), atol=1e-12)
