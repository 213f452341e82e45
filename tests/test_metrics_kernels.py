"""The compiled passes measuring uses (gap statistics, face normals, crease angles) against their
whole-array numpy forms, on random and on folded frames."""
import numpy as np
import pytest

from origami_anim.metrics.gaps import face_sums, gap_stats, pair_distances
from origami_anim.metrics.measure import _crease_reach, _crease_reach_of
from origami_anim.model import generators as gen
from origami_anim.model import kinematics


def frames(kind: str):
    pattern = gen.miura_ori(6, 5)
    if kind == "random":
        return pattern, np.random.default_rng(7).normal(size=(5, pattern.n_corners, 3))
    angles = np.linspace(0.2, 2.8, 5)[:, None] * np.sign(gen.miura_fold_angles(pattern, 1.0))[None]
    poses = gen.perturbed(gen.folded_poses(pattern, angles), distance=0.05, angle=0.05, seed=2)
    return pattern, poses.corners(pattern)


@pytest.mark.parametrize("kind", ["random", "folded"])
def test_gap_stats_are_the_pair_distances_largest_and_rms(kind):
    pattern, corners = frames(kind)
    d = pair_distances(pattern, corners)
    largest, rms = gap_stats(pattern, corners)
    assert np.allclose(largest, d.max(axis=1), rtol=1e-14, atol=0)
    assert np.allclose(rms, np.sqrt(np.mean(d * d, axis=1)), rtol=1e-13, atol=0)


@pytest.mark.parametrize("kind", ["random", "folded"])
def test_face_normals_are_newell_sums(kind):
    pattern, corners = frames(kind)
    n = face_sums(pattern, np.cross(corners, corners[:, pattern.next_corner]))
    expected = n / np.linalg.norm(n, axis=-1, keepdims=True)
    assert np.allclose(kinematics.face_normals(pattern, corners), expected, rtol=0, atol=1e-13)


@pytest.mark.parametrize("kind", ["random", "folded"])
def test_crease_angles_are_atan2_of_the_normals(kind):
    pattern, corners = frames(kind)
    normals = kinematics.face_normals(pattern, corners)
    left, right = pattern.crease_faces.T
    ends = pattern.crease_corners[:, 0]
    e = corners[:, ends[:, 1]] - corners[:, ends[:, 0]]
    e /= np.linalg.norm(e, axis=-1, keepdims=True)
    sin = np.einsum("nki,nki->nk", normals[:, right], np.cross(normals[:, left], e))
    cos = np.einsum("nki,nki->nk", normals[:, right], normals[:, left])
    assert np.allclose(kinematics.crease_angles(pattern, corners), np.arctan2(sin, cos), rtol=0, atol=1e-13)


def test_folded_frames_measure_their_fold_angles():
    pattern = gen.miura_ori(6, 5)
    angles = gen.miura_fold_angles(pattern, 1.3)
    corners = gen.folded_poses(pattern, angles).corners(pattern)
    assert np.allclose(kinematics.fold_angles_from_corners(pattern, corners), angles[None], atol=1e-12)


def test_crease_reach_is_cached_on_the_pattern():
    pattern = gen.miura_ori(4, 4)
    assert _crease_reach(pattern) is _crease_reach(pattern)
    assert np.array_equal(_crease_reach(pattern), _crease_reach_of(pattern))


def test_non_finite_corners_give_non_finite_gaps_and_degenerate_faces_nan_normals():
    pattern, corners = frames("folded")
    corners = corners.copy()
    corners[1, 3, 0], corners[2, 5, 1] = np.nan, np.inf
    largest, rms = gap_stats(pattern, corners)
    assert np.isfinite(largest[[0, 3, 4]]).all() and np.isnan(largest[1]) and np.isnan(rms[1])
    assert not np.isfinite(largest[2]) and not np.isfinite(rms[2])
    flat = corners[:1].copy()
    flat[0, pattern.corner_offsets[0]:pattern.corner_offsets[1]] = 0.0  # face 0 collapsed to a point
    with np.errstate(invalid="ignore"):
        assert np.isnan(kinematics.face_normals(pattern, flat)[0, 0]).all()


@pytest.mark.parametrize("frames, across", [(1, 20), (2, 20), (9, 20), (9, 150)])
def test_followed_angles_are_sided_unwrapped_and_folded_through_as_the_numpy_forms(frames, across):
    # across: creases that cross +-pi every frame (150: all 112, more folded through than the
    # kernel's first list holds, so it is made larger and run again)
    # angles near +-pi (flat: sides from the hint, else the nearest frame), crossing +-pi between
    # frames (unwrapped past 180: folded through), hints of either sign and none, a NaN
    from origami_anim.metrics.measure import folded_through, followed_angles

    pattern = gen.miura_ori(8, 8)
    rng = np.random.default_rng(11)
    k = pattern.n_creases
    rho = rng.uniform(-np.pi, np.pi, size=(frames, k))
    near_pi = rng.random((frames, k)) < 0.4
    rho[near_pi] = np.sign(rho[near_pi]) * (np.pi - rng.uniform(0, 3e-4, near_pi.sum()))
    rho[:, :across] = np.where(np.arange(frames)[:, None] % 2, -1, 1) * (np.pi - 1e-3)  # across +-pi every frame
    if frames > 2:
        rho[1, 25] = np.nan
    hint = rng.choice([-1.0, 0.0, 1.0], size=k)
    degrees, through, depth = followed_angles(pattern, rho, hint)
    radians = np.unwrap(kinematics.sided_angles(rho, hint), axis=0)
    expected_through, expected_depth = folded_through(pattern, radians)
    assert np.array_equal(degrees, np.degrees(radians), equal_nan=True)
    assert np.array_equal(through, expected_through) and np.array_equal(depth, expected_depth)
    assert frames == 1 or expected_through.sum() > 0


def test_crossings_kept_by_chunks_are_the_whole_sequence_s():
    # measured in parts and joined (as the pipeline's chunks are), the kept crossing pairs are those
    # of the whole sequence, frames renumbered
    from origami_anim.metrics.measure import combine, measure, measure_part
    from origami_anim.metrics.penetration import penetration

    pattern = gen.miura_ori(6, 6)
    angles = np.linspace(0.4, 2.6, 7)[:, None] * np.sign(gen.miura_fold_angles(pattern, 1.0))[None]
    corners = gen.perturbed(gen.folded_poses(pattern, angles), distance=0.3, angle=0.3, seed=4).corners(pattern)
    whole = penetration(pattern, corners)
    assert whole.pairs.sum() > 5
    parts = [measure_part(pattern, corners[s], False, keep_crossings=True) for s in (slice(0, 3), slice(3, 7))]
    joined = combine(pattern, parts).crossings
    assert joined.offending.tolist() == whole.offending.tolist()
    assert np.array_equal(joined.pair_depth, whole.pair_depth) and np.array_equal(joined.pairs, whole.pairs)
    assert measure(pattern, corners).crossings is None  # kept only where asked for
