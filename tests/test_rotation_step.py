"""projection's `global_step: gauss-newton` (solvers/rotation_step.py): the faces' small turns in the
global step, solved by conjugate gradients preconditioned with the Laplacian factor."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from origami_anim import correct, interpolate, resolve_keyframes
from origami_anim.metrics.gaps import gap_energy, gap_stats
from origami_anim.model import generators as gen
from origami_anim.solvers import rotation_step
from origami_anim.solvers.projection import PROXIMAL, ProjectionState, projection_step

from guarded_steps import closed_pleat_drift, energies_never_rising


def perturbed_miura(n, frames=4, seed=None):
    pattern = gen.miura_ori(n, n)
    exact = gen.folded_poses(pattern, gen.miura_fold_angles(pattern, np.full(frames, 1.5)))
    return pattern, gen.perturbed(exact, 0.01, 0.01, seed=n if seed is None else seed)


def mid_fold(family, n, frames=4):
    pattern, keys = gen.mid_fold_keys(family, n)
    scene = gen.fold_scene(pattern, keys, inbetweens=frames)
    return pattern, interpolate(scene, resolve_keyframes(scene))[1:-1]


def perturbed_grid(n, frames=4):
    pattern = gen.square_grid(n, n)
    exact = gen.folded_poses(pattern, gen.grid_pleat_angles(pattern, np.full(frames, 1.5)))
    return pattern, gen.perturbed(exact, 0.01, 0.01, seed=n)


def share_left(pattern, start, global_step, iterations=10, **acceleration):
    state = ProjectionState(pattern, start, global_step)
    for _ in range(iterations):
        projection_step(state, **acceleration)
    before = gap_stats(pattern, start.corners(pattern))[0]
    return float(np.max(gap_stats(pattern, state.corners())[0] / before))


def schur_matrix(state, frame):
    """The kernel's S = A - B H^-1 B^T of one frame, column by column (unit targets)."""
    v = state.pattern.n_vertices
    unit, out = np.zeros((v, 3, state.n_frames)), np.empty((v, 3, state.n_frames))
    columns = []
    for i in range(3 * v):
        unit[:] = 0.0
        unit[i // 3, i % 3, frame] = 1.0
        state.rotations._rotation_part(state.x, unit, out, 1.0, -1.0)
        columns.append(out[:, :, frame].ravel().copy())
    return np.array(columns).T


def reference_schur(pattern, poses, frame):
    """The same matrix from its definition, independently: the least squares over targets m,
    translations t and small turns w (corner motions by finite differences of scipy rotations) of
    sum_c |r_c(t, w) - m_v|^2 + mu K |m - g|^2, with t and w eliminated from the normal matrix."""
    c, v, f = pattern.n_corners, pattern.n_vertices, pattern.n_faces
    face, vertex = pattern.face_of_corner, pattern.vertex_of_corner
    local = np.c_[pattern.corner_local[:, :2], np.zeros(c)]
    rot = Rotation.from_quat(poses.rot[frame])
    jac = np.zeros((3 * c, 3 * v + 6 * f))
    h = 1e-6
    for k in range(3):
        turn = np.zeros((f, 3))
        turn[:, k] = h
        moved = (rot[face] * Rotation.from_rotvec(turn[face])).apply(local)
        minus = (rot[face] * Rotation.from_rotvec(-turn[face])).apply(local)
        derivative = (moved - minus) / (2 * h)  # (C, 3): corner c's motion under face f's turn about local axis k
        for d in range(3):
            jac[3 * np.arange(c) + d, 3 * v + 3 * f + 3 * face + k] = derivative[:, d]
    for d in range(3):
        jac[3 * np.arange(c) + d, 3 * vertex + d] = -1.0
        jac[3 * np.arange(c) + d, 3 * v + 3 * face + d] = 1.0
    normal = jac.T @ jac
    copies = np.bincount(vertex, minlength=v).astype(float)
    normal[:3 * v, :3 * v] += np.diag(np.repeat(PROXIMAL * np.maximum(copies, 1), 3))
    mm, mr, rr = normal[:3 * v, :3 * v], normal[:3 * v, 3 * v:], normal[3 * v:, 3 * v:]
    return mm - mr @ np.linalg.solve(rr, mr.T)


def test_the_kernels_schur_complement_is_the_gauss_newton_normal_matrix_eliminated():
    pattern, start = perturbed_miura(3, frames=2, seed=1)
    state = ProjectionState(pattern, start, "gauss-newton")
    for frame in range(2):
        s = schur_matrix(state, frame)
        ref = reference_schur(pattern, start, frame)
        assert np.abs(s - ref).max() < 1e-7 * np.abs(ref).max()
        assert np.allclose(s, s.T, atol=1e-12)  # B^T is B's adjoint


@pytest.mark.parametrize("acceleration", [{"momentum": 0.0}, {"momentum": 0.7}, {"anderson": 5}])
def test_the_gauss_newton_step_never_raises_the_energy(acceleration):
    pattern, start = perturbed_miura(8)
    e = energies_never_rising(pattern, start, "gauss-newton", 20, acceleration)
    laplacian = ProjectionState(pattern, start, "laplacian")
    for _ in range(20):
        projection_step(laplacian, **acceleration)
    assert (e[-1] < 0.1 * gap_energy(pattern, laplacian.corners())).all()


def test_a_step_that_would_raise_the_energy_takes_the_laplacian_step(monkeypatch):
    """The guard: with the Gauss-Newton targets spoiled (noise of a tenth of a cell added), every
    frame's fit to them raises E, so every step is the Laplacian step's exactly."""
    pattern, start = perturbed_miura(6)
    real, noise = rotation_step.RotationSystem.solve_targets, np.random.default_rng(0)

    def spoiled_targets(self, arrays, x, g, rhs, out, safe):
        real(self, arrays, x, g, rhs, out, safe)
        out += 0.1 * noise.standard_normal(out.shape)

    monkeypatch.setattr(rotation_step.RotationSystem, "solve_targets", spoiled_targets)
    spoiled, laplacian = ProjectionState(pattern, start, "gauss-newton"), ProjectionState(pattern, start, "laplacian")
    rejected = 0
    for _ in range(5):
        energy = spoiled.energy.copy()
        projection_step(spoiled, momentum=0.0)
        projection_step(laplacian, momentum=0.0)
        rejected += int(spoiled.work[0][3].sum())
        assert (spoiled.energy <= energy).all()
    assert rejected == 5 * start.n_frames
    assert np.abs(spoiled.corners() - laplacian.corners()).max() < 1e-9


@pytest.mark.parametrize("case", ["perturbed miura", "perturbed grid", "mid-fold miura", "mid-fold grid"])
def test_ten_gauss_newton_steps_leave_under_1_percent_of_the_gap_at_1024_faces(case):
    """Issue 12 target 2: the Laplacian step leaves 1.3-1.9 % of a perturbed gap; with the turns in
    the solve 0.2-0.5 % (defaults: heavy ball 0.7), mid-fold 0.1-0.2 %."""
    kind, family = case.split()
    pattern, start = (perturbed_miura(32) if family == "miura" else perturbed_grid(32)) if kind == "perturbed" \
        else mid_fold(family, 32)
    left = share_left(pattern, start, "gauss-newton", momentum=0.7)
    assert left <= 0.01
    assert share_left(pattern, start, "laplacian", anderson=5) > 1.5 * left


def test_the_gauss_newton_step_keeps_a_closed_fold_and_the_petal_folds_keys(petal_scene):
    assert closed_pleat_drift("gauss-newton", 16, {"momentum": 0.7}) < 1e-10
    from origami_anim.interpolation import schedule

    raw = interpolate(petal_scene, resolve_keyframes(petal_scene))
    keys = schedule(petal_scene, resolve_keyframes(petal_scene)).key_frames
    gaps = {}
    for step in ("laplacian", "gauss-newton"):
        acceleration = {"anderson": 5} if step == "laplacian" else {}  # each at its best
        scene = petal_scene.with_correction(solver="projection", global_step=step, carry=False, **acceleration)
        result = correct(scene, raw)
        assert np.abs(result.corners[keys] - raw.corners(scene.pattern)[keys]).max() < 1e-12
        gaps[step] = gap_stats(scene.pattern, result.corners)[0].max()
    assert gaps["gauss-newton"] < 0.3 * gaps["laplacian"]  # 0.00011 against 0.0010


def test_the_rotation_system_is_made_once_per_pattern_and_held_faces_do_not_turn():
    pattern, start = perturbed_miura(4)
    one = ProjectionState(pattern, start, "gauss-newton").rotations
    assert one is ProjectionState(pattern, start[:1], "gauss-newton").rotations
    assert one.laplacian is ProjectionState(pattern, start, "laplacian").coupled
    held = ProjectionState(pattern, start, "gauss-newton", held=[3]).rotations
    assert held is not one and not held.h_inv[3].any() and held.h_inv[2].any()
    assert ProjectionState(pattern, start, "laplacian").rotations is None


def test_a_scene_file_selects_the_gauss_newton_step(tmp_path):
    """keyframes/petal_fold.yaml with `solver: projection, global_step: gauss-newton, carry: false`:
    the file's setting reaches the solver (under 1 % of the raw worst gap left, 0.04 % measured;
    the means leave 1.1 %)."""
    from pathlib import Path

    from origami_anim.io.scene_file import load_scene

    text = (Path(__file__).resolve().parent.parent / "keyframes" / "petal_fold.yaml").read_text()
    text = text.replace("  solver: kinematic\n", "  solver: projection\n  global_step: gauss-newton\n")
    path = tmp_path / "petal_gn.yaml"
    path.write_text(text.replace("  carry: true\n", "  carry: false\n"))
    scene = load_scene(path)
    assert scene.correction.global_step == "gauss-newton"
    raw = interpolate(scene, resolve_keyframes(scene))
    before = gap_stats(scene.pattern, raw.corners(scene.pattern))[0].max()
    after = gap_stats(scene.pattern, correct(scene, raw).corners)[0].max()
    means = gap_stats(scene.pattern, correct(scene.with_correction(global_step="means"), raw).corners)[0].max()
    assert after < 0.01 * before and after < 0.2 * means
