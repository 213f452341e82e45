"""The spring-mesh model (faces as spring networks between corner point masses) and the
flatness / edge-length measurements that say how far its faces are from rigid."""
from dataclasses import replace

import numpy as np
import pytest

from conftest import perturbed, valley_scene
from origami_anim import correct, interpolate, resolve_keyframes, run
from origami_anim.solvers import spring_mesh as sm
from origami_anim.correction import SOLVERS
from origami_anim.metrics.deformation import edge_length_error, face_corner_pairs, face_flatness, face_flatness_error
from origami_anim.research.experiments import convergence_pattern
from origami_anim.metrics.gaps import gap_stats
from origami_anim.model.kinematics import forward
from origami_anim.model.poses import Poses
from origami_anim.model.scene import Effect
from origami_anim.solvers.spring_hinge import StabilityError


@pytest.fixture(scope="module")
def petal_raw(petal_scene):
    return interpolate(petal_scene, resolve_keyframes(petal_scene))


def mesh_scene(scene, **changes):
    return scene.with_correction(model="spring-mesh", solver=changes.pop("solver", "explicit"), **changes)


# ------------------------------------------------------------------ measurements
def test_face_pairs_are_every_pair_of_a_faces_corners(petal_scene):
    square = convergence_pattern("A")
    assert len(face_corner_pairs(square)) == 2 * 6  # a quad: 4 edges and 2 diagonals
    assert len(face_corner_pairs(petal_scene.pattern)) == 16 * 3


def test_rigid_poses_measure_flat_and_unstretched(petal_scene, petal_raw):
    corners = petal_raw.corners(petal_scene.pattern)
    assert face_flatness_error(petal_scene.pattern, corners).max() < 1e-14
    assert edge_length_error(petal_scene.pattern, corners).max() < 1e-13


def test_measurements_of_a_known_deformation():
    p = convergence_pattern("A")
    corners = Poses.flat(p).corners(p).copy()
    corners[0, 0, 2] = 1e-3  # lift one corner of the first square
    flat = face_flatness(p, corners)[0]
    assert flat[1] == 0.0 and np.isclose(flat[0], 2.5e-4, rtol=1e-3)  # best-fit plane halfway: h / 4
    stretched = Poses.flat(p).corners(p) * [1.01, 1.0, 1.0]  # 1 % longer along x: edges along x and diagonals
    assert np.isclose(edge_length_error(p, stretched).max(), 0.01)


# ------------------------------------------------------------------ the model
def test_a_closed_fold_at_rest_stays_put(petal_scene):
    key = resolve_keyframes(petal_scene)[1].poses
    for step in (sm.explicit_step, sm.semi_implicit_step):
        state = sm.MeshState(petal_scene.pattern, key)
        for _ in range(100):
            step(state, 1.0, 1.0, 0.005)
        assert np.abs(state.corners() - key.corners(petal_scene.pattern)).max() < 1e-12


@pytest.mark.parametrize("solver", ["explicit", "semi-implicit"])
@pytest.mark.parametrize("carry", [False, True])
def test_correction_with_the_mesh_shrinks_every_inbetween_gap(petal_scene, petal_raw, solver, carry):
    scene = mesh_scene(petal_scene, solver=solver, carry=carry)
    result = correct(scene, petal_raw)
    assert result.poses is None and result.corners.shape == (petal_raw.n_frames, petal_scene.pattern.n_corners, 3)
    raw_gap = gap_stats(petal_scene.pattern, petal_raw.corners(petal_scene.pattern))[0]
    gap = gap_stats(petal_scene.pattern, result.corners)[0]
    inbetween = raw_gap > 1e-9
    assert (gap[inbetween] < raw_gap[inbetween]).all()
    assert gap[~inbetween].max() < 1e-12  # keys stay exact
    # Triangles cannot bend: every petal face stays flat, only its edges stretch a little.
    assert face_flatness_error(petal_scene.pattern, result.corners).max() < 1e-12
    assert edge_length_error(petal_scene.pattern, result.corners).max() < 0.1


def test_carry_accumulates_the_mesh_correction(petal_scene, petal_raw):
    p = petal_scene.pattern
    carried = correct(mesh_scene(petal_scene, carry=True), petal_raw)
    alone = correct(mesh_scene(petal_scene, carry=False), petal_raw)
    assert gap_stats(p, carried.corners)[0].mean() < 0.7 * gap_stats(p, alone.corners)[0].mean()


def test_carry_off_corrects_every_frame_alone(petal_scene, petal_raw):
    scene = mesh_scene(petal_scene, carry=False)
    together = correct(scene, petal_raw).corners
    alone = correct(scene, petal_raw[40:41]).corners
    assert np.allclose(together[40], alone[0], atol=1e-12)


def test_until_gap_works_for_the_mesh(petal_scene, petal_raw):
    scene = mesh_scene(petal_scene, solver="semi-implicit", dt=0.3, carry=False, until_gap=1e-3, max_iterations=2000)
    result = correct(scene, petal_raw[::10])
    assert gap_stats(petal_scene.pattern, result.corners)[0].max() < 1e-3
    assert result.iterations.max() > result.iterations.min()


def test_quads_twist_where_rigid_faces_cannot():
    p = convergence_pattern("A")
    folded = forward(p, np.full((1, 1), np.pi / 2))
    start = perturbed(folded, 0.05, 0.2, seed=2)
    state = sm.MeshState(p, start)
    for _ in range(300):
        sm.explicit_step(state, 1.0, 1.0, 0.01)
    assert face_flatness_error(p, state.corners()).max() > 1e-3


def test_pipeline_runs_the_mesh_and_measures_its_corners(petal_scene):
    result = run(mesh_scene(petal_scene, iterations=5))
    assert result.corrected is None
    assert result.corrected_metrics.gap_max.max() < result.raw_metrics.gap_max.max()


def test_gravity_pulls_the_mesh_down():
    scene = valley_scene(90, inbetweens=1, interpolation="fold-angles", model="spring-mesh", solver="explicit",
                         carry=False, iterations=20)
    raw = interpolate(scene, resolve_keyframes(scene))
    still = correct(scene, raw)
    falling = correct(replace(scene, effects=(Effect("gravity", {"acceleration": 9.81}),)), raw)
    assert np.allclose(still.corners, raw.corners(scene.pattern), atol=1e-12)
    assert (falling.corners[1, :, 2] < raw.corners(scene.pattern)[1, :, 2] - 1e-4).all()  # the in-between falls
    assert np.abs(falling.corners[[0, 2]] - raw.corners(scene.pattern)[[0, 2]]).max() <= 1e-9  # keys as written


# ------------------------------------------------------------------ stability
def test_mesh_bound_is_safe_and_tight():
    """Measured limits (k = D = 1): pattern A 0.0535, B 0.0265, the petal fold 0.0104; the bound
    stays below each, within 16 %."""
    p = convergence_pattern("A")
    start = perturbed(forward(p, np.full((1, 1), np.pi / 2)), 1e-5, 1e-5, seed=1)
    bound = sm.stability_bound(p, 1.0, 1.0)
    assert 0.0535 / 1.2 < bound < 0.0535

    def speed_after(dt):
        state = sm.MeshState(p, start)
        with np.errstate(all="ignore"):
            for _ in range(1500):
                sm.explicit_step(state, 1.0, 1.0, dt)
        return np.nan_to_num(np.abs(state.vel).max(), nan=np.inf)

    assert speed_after(0.95 * bound) < 1e-6
    assert speed_after(0.056) > 1e-3


def test_refuse_and_substep_policies_cover_the_mesh(petal_scene, petal_raw):
    scene = mesh_scene(petal_scene, carry=False)  # dt 0.01 > the mesh bound 0.009 on this pattern
    assert correct(scene, petal_raw[:3]).substeps == 2
    with pytest.raises(StabilityError, match="stability bound"):
        correct(mesh_scene(petal_scene, stability="refuse"), petal_raw[:3])
    assert correct(mesh_scene(petal_scene, solver="semi-implicit", dt=1.0), petal_raw[:3]).substeps == 1


def test_solvers_are_registered():
    assert {("spring-mesh", "explicit"), ("spring-mesh", "semi-implicit"), ("spring-hinge", "semi-implicit")} <= set(SOLVERS)
    assert not SOLVERS["spring-mesh", "explicit"].rigid
