from dataclasses import replace

import numpy as np
import pytest

from conftest import valley_scene
from origami_anim import interpolate, resolve_keyframes
from origami_anim.metrics.gaps import gap_stats
from origami_anim.interpolate import key_frame_indices, slerp
from origami_anim.metrics.measure import measure
from origami_anim.model.scene import INTERPOLATIONS

METHODS = INTERPOLATIONS


@pytest.mark.parametrize("method", METHODS)
def test_keys_are_reproduced_exactly(petal_scene, method):
    scene = replace(petal_scene, animation=replace(petal_scene.animation, interpolation=method))
    keys = resolve_keyframes(scene)
    raw = interpolate(scene, keys)
    assert raw.n_frames == scene.n_frames == 3 + 2 * 60 + scene.key_holds().sum()
    for key, frame in zip(keys, key_frame_indices(scene)):
        assert np.array_equal(raw.rot[frame], key.poses.rot[0])
        assert np.array_equal(raw.pos[frame], key.poses.pos[0])


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("angle, side", [(180.0, 1.0), (-180.0, -1.0)])
def test_a_flap_folding_flat_follows_its_fold(method, angle, side):
    """q0 . q1 is ~1e-16 at a 180-degree turn: the side must come from the fold, not rounding."""
    scene = valley_scene(angle, inbetweens=9, interpolation=method)
    raw = interpolate(scene, resolve_keyframes(scene))
    normal_x = raw.normals()[1:-1, 1, 0]
    # The flap turns about the crease x = 0.5: a valley lifts it over the top (its top side
    # tilts toward -x), a mountain swings it under (toward +x). Mid-way it stands upright.
    assert (-side * normal_x > 0).all()
    assert -side * normal_x[4] == pytest.approx(1.0)


@pytest.mark.parametrize("method", METHODS)
def test_petal_flaps_never_fold_through(petal_scene, method):
    scene = replace(petal_scene, animation=replace(petal_scene.animation, interpolation=method))
    keys = resolve_keyframes(scene)
    raw = interpolate(scene, keys)
    metrics = measure(scene.pattern, raw.corners(scene.pattern), keys[0].angles)
    assert metrics.creases_folded_through.max() == 0


def test_fold_angle_path_keeps_tree_creases_closed_on_a_single_crease():
    scene = valley_scene(120, inbetweens=20, interpolation="fold-angles")
    raw = interpolate(scene, resolve_keyframes(scene))
    gap_max, _ = gap_stats(scene.pattern, raw.corners(scene.pattern))
    assert gap_max.max() < 1e-12


def test_pose_methods_open_the_hinge_mid_way():
    scene = valley_scene(90, inbetweens=9, interpolation="linear")
    raw = interpolate(scene, resolve_keyframes(scene))
    gap_max, _ = gap_stats(scene.pattern, raw.corners(scene.pattern))
    assert gap_max[5] > 0.01 and gap_max[0] < 1e-12 and gap_max[-1] < 1e-12


def test_slerp_turns_past_180_when_the_sign_says_so():
    q0 = np.array([0.0, 0.0, 0.0, 1.0])
    q1 = np.array([0.0, 0.0, np.sin(np.radians(135)), np.cos(np.radians(135))])  # 270 degrees about z
    path = slerp(q0, q1, np.array([0.5]))[0]
    assert np.isclose(2 * np.degrees(np.arctan2(path[2], path[3])), 135.0)


def test_nlerp_and_linear_stay_unit(petal_scene):
    scene = replace(petal_scene, animation=replace(petal_scene.animation, interpolation="linear"))
    raw = interpolate(scene, resolve_keyframes(scene))
    assert np.allclose(np.linalg.norm(raw.rot, axis=-1), 1.0, atol=1e-14)


@pytest.mark.parametrize("assignment, side", [("V", 1.0), ("M", -1.0)])
@pytest.mark.parametrize("w_sign", [1.0, -1.0])
def test_a_face_pose_key_at_exactly_180_takes_its_side_from_the_assignment(assignment, side, w_sign):
    """[0, 1, 0, 0] and [0, -1, 0, 0] are the same half turn: q0 . q1 is exactly 0 either way."""
    from origami_anim import CreasePattern, FacePose, KeyframeSpec, Scene

    pattern = CreasePattern([[0, 0], [0.5, 0], [1, 0], [1, 1], [0.5, 1], [0, 1]], [[0, 1, 4, 5], [1, 2, 3, 4]],
                            {(1, 4): assignment})
    folded = FacePose(quaternion=(0.0, w_sign, 0.0, 0.0), position=(0.25, 0.5, 0.0))
    scene = Scene("flat fold", pattern, (KeyframeSpec(flat=True), KeyframeSpec(faces={1: folded})))
    keys = resolve_keyframes(scene)
    assert keys[1].angles[0] == pytest.approx(side * np.pi)
    raw = interpolate(scene, keys)
    assert (-side * raw.normals()[1:-1, 1, 0] > 0).all()
