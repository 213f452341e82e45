import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from conftest import perturbed, valley_scene
from origami_anim import forward, interpolate, measure, resolve_keyframes
from origami_anim.metrics.gaps import gap_energy, gap_stats, pair_distances


def test_gap_is_pairwise_copy_distance(valley_pattern):
    poses = forward(valley_pattern, np.zeros((1, 1)))
    corners = poses.corners(valley_pattern).copy()
    moving = valley_pattern.face_of_corner == 1
    corners[0, moving] += [0, 0, 0.3]
    gap_max, gap_rms = gap_stats(valley_pattern, corners)
    assert gap_max[0] == pytest.approx(0.3) and gap_rms[0] == pytest.approx(0.3)
    assert gap_energy(valley_pattern, corners)[0] == pytest.approx(4 * 0.15**2)
    assert pair_distances(valley_pattern, corners).shape == (1, 2)


def test_closed_flat_fold_has_no_penetration_and_no_fold_through():
    scene = valley_scene(180, inbetweens=8, interpolation="fold-angles")
    keys = resolve_keyframes(scene)
    raw = interpolate(scene, keys)
    m = measure(scene.pattern, raw.corners(scene.pattern), keys[0].angles)
    assert m.penetrations.max() == 0 and m.gap_max.max() < 1e-12
    assert np.allclose(m.fold_angles[:, 0], np.linspace(0, 180, 10))


def test_a_crease_folded_past_180_counts_as_penetration(valley_pattern):
    angles = np.radians(np.array([[150.0], [175.0], [185.0], [200.0]]))
    poses = forward(valley_pattern, angles)
    m = measure(valley_pattern, poses.corners(valley_pattern), angles[0])
    assert m.creases_folded_through.tolist() == [0, 0, 1, 1]
    assert m.penetrations.tolist() == [0, 0, 1, 1]
    assert m.penetration_depth[3] == pytest.approx(0.5 * np.sin(np.radians(20)))
    assert np.allclose(m.fold_angles[:, 0], [150, 175, 185, 200])


def test_metrics_do_not_move_with_the_whole_fold(petal_scene):
    keys = resolve_keyframes(petal_scene)
    raw = perturbed(interpolate(petal_scene, keys)[::15], 0.02, 0.05)
    p = petal_scene.pattern
    moved = raw.transformed(Rotation.from_euler("xyz", [30, -50, 120], degrees=True), [3.0, -2.0, 7.0])
    a = measure(p, raw.corners(p), keys[0].angles)
    b = measure(p, moved.corners(p), keys[0].angles)
    assert np.allclose(a.gap_max, b.gap_max, atol=1e-12)
    assert np.allclose(a.gap_rms, b.gap_rms, atol=1e-12)
    assert (a.penetrations == b.penetrations).all()
    assert np.allclose(a.fold_angles, b.fold_angles, atol=1e-9)


def test_nan_is_reported_not_measured(valley_pattern):
    corners = forward(valley_pattern, np.zeros((1, 1))).corners(valley_pattern)
    corners[0, 0, 0] = np.nan
    with pytest.raises(FloatingPointError, match="NaN"):
        measure(valley_pattern, corners)


def test_crossings_and_creases_folded_through_are_counted_apart():
    import warnings

    from origami_anim.metrics.measure import Metrics
    n = np.zeros(2)
    m = Metrics(n, n, np.array([2, 0]), n, np.zeros((2, 1)), np.array([1, 3]), n, n)
    assert m.penetrations.tolist() == [3, 3]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert m.penetrating_pairs.tolist() == [3, 3]  # the old name still works, and says it is old
    assert any(issubclass(w.category, DeprecationWarning) for w in caught)


def test_rigid_frames_skip_the_deformation_metrics(valley_pattern):
    corners = forward(valley_pattern, np.radians([[30.0], [90.0]])).corners(valley_pattern)
    corners[1, valley_pattern.face_of_corner == 1] *= 1.1  # a stretched face, which only `deforming` sees
    measured, skipped = measure(valley_pattern, corners), measure(valley_pattern, corners, deforming=False)
    assert measured.deformation_measured and measured.edge_length_error[1] > 0.05
    assert not skipped.deformation_measured and skipped.summary()["deformation_measured"] is False
    assert (skipped.face_flatness == 0).all() and (skipped.edge_length_error == 0).all()
    assert np.array_equal(skipped.gap_max, measured.gap_max)
    assert np.array_equal(skipped.penetrations, measured.penetrations)


@pytest.mark.parametrize("model, solver, deforming", [("spring-hinge", "projection", False), ("spring-mesh", "explicit", True)])
def test_the_pipeline_measures_deformation_only_for_a_deforming_solver(model, solver, deforming):
    from origami_anim.pipeline import run

    result = run(valley_scene(90, inbetweens=3, model=model, solver=solver))
    assert not result.raw_metrics.deformation_measured  # raw frames are rigid poses
    assert result.corrected_metrics.deformation_measured is deforming
