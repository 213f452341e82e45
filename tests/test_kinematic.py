from dataclasses import replace

import numpy as np
import pytest

from conftest import perturbed
from origami_anim import interpolate, measure, resolve_keyframes
from origami_anim.metrics.gaps import gap_stats
from origami_anim.model.generators import square_grid
from origami_anim.solvers.kinematic import MAX_FACES, KinematicError, KinematicState, kinematic_step
from origami_anim.model.poses import Poses, orthonormality_error


def petal_raw(petal_scene, method):
    scene = replace(petal_scene, animation=replace(petal_scene.animation, interpolation=method))
    keys = resolve_keyframes(scene)
    return scene, keys, interpolate(scene, keys)


def test_closes_the_petal_fold_to_rounding_without_fold_through(petal_scene):
    scene, keys, raw = petal_raw(petal_scene, "fold-angles")
    state = KinematicState(scene.pattern, raw, root=3, hint=keys[0].angles)
    for _ in range(10):
        kinematic_step(state)
    corners = state.corners()
    m = measure(scene.pattern, corners, keys[0].angles)
    assert m.gap_max.max() < 1e-9
    assert m.penetrations.max() == 0
    assert np.abs(m.fold_angles).max() <= 180 + 1e-9
    assert orthonormality_error(state.poses().rot) < 1e-12


def test_energy_never_rises(petal_scene):
    scene, keys, raw = petal_raw(petal_scene, "slerp")
    state = KinematicState(scene.pattern, raw[::6], root=3, hint=keys[0].angles)
    gaps = [gap_stats(scene.pattern, state.corners())[1]]
    for _ in range(8):
        kinematic_step(state)
        gaps.append(gap_stats(scene.pattern, state.corners())[1])
    assert (np.diff(np.array(gaps), axis=0) <= 1e-15).all()


def test_keeps_the_root_face_where_the_frame_has_it(petal_scene):
    scene, keys, raw = petal_raw(petal_scene, "slerp")
    start = perturbed(raw[50:53], 0.02, 0.05)
    state = KinematicState(scene.pattern, start, root=3, hint=keys[0].angles)
    for _ in range(5):
        kinematic_step(state)
    poses = state.poses()
    assert np.allclose(poses.pos[:, 3], start.pos[:, 3]) and np.allclose(poses.rot[:, 3], start.rot[:, 3])


def test_refuses_patterns_too_large_for_a_dense_jacobian():
    pattern = square_grid(21, 20)
    assert pattern.n_faces > MAX_FACES
    with pytest.raises(KinematicError, match="projection"):
        KinematicState(pattern, Poses.flat(pattern))
