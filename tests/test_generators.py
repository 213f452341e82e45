"""Generated patterns: counts, orientation, assignments, and rigid motions that close exactly."""
import numpy as np
import pytest

from origami_anim.model import generators as gen
from origami_anim.metrics.gaps import gap_stats
from origami_anim.interpolation import interpolate
from origami_anim.model.keyframes import resolve_keyframes
from origami_anim.model.kinematics import assignment_signs
from origami_anim.metrics.penetration import penetration

RHOS = np.linspace(0.0, 0.999 * np.pi, 9)


def worst_gap(pattern, poses):
    return gap_stats(pattern, poses.corners(pattern))[0].max()


def maekawa_excess(pattern):
    """|#M - #V| at every interior vertex (4 creases)."""
    signs = assignment_signs(pattern)
    i, j = pattern.creases.T
    total = np.bincount(i, signs, pattern.n_vertices) + np.bincount(j, signs, pattern.n_vertices)
    degree = np.bincount(i, minlength=pattern.n_vertices) + np.bincount(j, minlength=pattern.n_vertices)
    return np.abs(total[degree == 4])


@pytest.mark.parametrize("nx, ny, alpha", [(5, 4, np.pi / 3), (3, 6, 0.3), (4, 4, 1.4)])
def test_miura_closes_along_its_whole_rigid_motion(nx, ny, alpha):
    pattern = gen.miura_ori(nx, ny, width=1.3, side=0.7, sector_angle=alpha)
    angles = gen.miura_fold_angles(pattern, RHOS)
    assert angles.shape == (len(RHOS), pattern.n_creases)
    assert worst_gap(pattern, gen.folded_poses(pattern, angles)) < 1e-13 * pattern.sheet_size


def test_miura_counts_orientation_and_assignments():
    nx, ny, alpha = 5, 4, np.pi / 3
    pattern = gen.miura_ori(nx, ny, sector_angle=alpha)
    assert (pattern.n_faces, pattern.n_vertices) == (nx * ny, (nx + 1) * (ny + 1))
    assert pattern.n_creases == (nx - 1) * ny + nx * (ny - 1)
    assert np.allclose(pattern.signed_areas, np.sin(alpha))  # counter-clockwise unit parallelograms
    assert set(pattern.crease_assignment) == {"M", "V"}
    assert (maekawa_excess(pattern) == 2).all()


def test_miura_folds_flat_at_pi_and_single_angle_is_one_row():
    pattern = gen.miura_ori(3, 3)
    flat = gen.miura_fold_angles(pattern, np.pi)
    assert flat.shape == (pattern.n_creases,)
    assert np.allclose(np.abs(flat), np.pi)
    assert np.allclose(gen.miura_fold_angles(pattern, 0.0), 0.0)


def test_miura_mid_fold_does_not_pass_through_itself():
    pattern = gen.miura_ori(4, 4)
    poses = gen.folded_poses(pattern, gen.miura_fold_angles(pattern, np.array([1.0, 2.0, 2.8])))
    assert penetration(pattern, poses.corners(pattern)).pairs.sum() == 0


@pytest.mark.parametrize("diagonals", [False, True])
def test_square_grid_counts_orientation_and_pleats(diagonals):
    nx, ny = 4, 3
    pattern = gen.square_grid(nx, ny, diagonals)
    cells = nx * ny
    assert pattern.n_faces == (2 * cells if diagonals else cells)
    assert pattern.n_vertices == (nx + 1) * (ny + 1)
    assert np.allclose(pattern.signed_areas, 0.5 if diagonals else 1.0)
    lines = (nx - 1) * ny + nx * (ny - 1)
    assert pattern.n_creases == lines + (cells if diagonals else 0)
    assert pattern.crease_assignment.count("F") == (cells if diagonals else 0)
    for axis in (0, 1):
        angles = gen.grid_pleat_angles(pattern, RHOS, axis)
        assert np.count_nonzero(angles[-1]) == ((nx - 1) * ny if axis == 0 else nx * (ny - 1))
        assert worst_gap(pattern, gen.folded_poses(pattern, angles)) < 1e-13 * pattern.sheet_size


def test_ten_thousand_faces_build_and_close():
    miura = gen.miura_ori(100, 100)
    grid = gen.square_grid(71, 71, diagonals=True)
    assert miura.n_faces == 10_000 and grid.n_faces == 10_082
    poses = gen.folded_poses(miura, gen.miura_fold_angles(miura, 1.5))
    assert worst_gap(miura, poses) < 1e-13 * miura.sheet_size


def test_perturbed_keeps_faces_rigid_and_opens_hinges():
    pattern = gen.miura_ori(4, 4)
    exact = gen.folded_poses(pattern, gen.miura_fold_angles(pattern, np.array([1.0, 2.0])))
    moved = gen.perturbed(exact, distance=0.01, angle=0.02, seed=3)
    assert np.allclose(np.linalg.norm(moved.pos - exact.pos, axis=-1), 0.01)
    assert np.allclose(np.linalg.norm(moved.rot, axis=-1), 1.0)
    assert 0.005 < worst_gap(pattern, moved) < 0.1
    again = gen.perturbed(exact, distance=0.01, angle=0.02, seed=3)
    assert np.array_equal(moved.pos, again.pos)


def test_miura_scene_keys_close_and_inbetweens_open():
    scene = gen.miura_scene(4, 3, rhos=(0.2, 2.5), inbetweens=5)
    keys = resolve_keyframes(scene)
    raw = interpolate(scene, keys)
    assert raw.n_frames == scene.n_frames == 7
    gaps = gap_stats(scene.pattern, raw.corners(scene.pattern))[0]
    assert gaps[[0, -1]].max() < 1e-12
    assert gaps[1:-1].min() > 1e-3  # linear fold angles leave the rigid motion


def test_grid_scene_and_keyframe_degrees():
    scene = gen.grid_scene(3, 3, rho=np.pi / 2, inbetweens=2)
    assert len(scene.keyframes) == 3
    assert scene.keyframes[1].root == gen.center_face(scene.pattern) == 4
    assert sorted(set(np.abs(list(scene.keyframes[1].fold_angles.values())))) == [0.0, 90.0]


@pytest.mark.parametrize("call", [lambda: gen.miura_ori(0, 3), lambda: gen.square_grid(2.5, 2),
                                  lambda: gen.miura_ori(2, 2, sector_angle=np.pi / 2)])
def test_bad_sizes_say_what_is_allowed(call):
    with pytest.raises(ValueError, match="nx, ny|sector_angle"):
        call()
