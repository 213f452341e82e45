"""The rotation math in its two forms (numpy whole-array, numba scalar) against each other and
against scipy.spatial.transform.Rotation, on the same random stacks with their edge cases, as
scipy's own tests run every backend through the same assertions."""
from __future__ import annotations

import numpy as np
import pytest
from numba import njit
from scipy.spatial.transform import Rotation

from origami_anim.metrics.gaps import gap_energy
from origami_anim.model import rotations as r
from origami_anim.model.poses import Poses
from origami_anim.solvers import projection

TOLERANCE = 1e-12

_multiply = r.compiled(r.multiply_one)
_rotate = r.compiled(r.rotate_one)
_first_columns = r.compiled(r.first_columns_one)
_from_first_columns = r.compiled(r.quat_from_first_columns_one)
_axis_angle = r.compiled(r.axis_angle_one)
_power = r.compiled(r.power_one)


# ------------------------------------------------------------ the compiled forms over a stack
@njit
def _multiply_stack(a, b, out):
    for i in range(len(a)):
        out[i] = _multiply(a[i], b[i])


@njit
def _rotate_stack(q, v, out):
    for i in range(len(q)):
        out[i] = _rotate(q[i], v[i])


@njit
def _first_columns_stack(q, out):
    for i in range(len(q)):
        c = _first_columns(q[i, 0], q[i, 1], q[i, 2], q[i, 3])
        out[i, 0, 0], out[i, 0, 1], out[i, 0, 2], out[i, 1, 0], out[i, 1, 1], out[i, 1, 2] = c


@njit
def _from_first_columns_stack(columns, out):
    for i in range(len(columns)):
        c = columns[i]
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = _from_first_columns(c[0, 0], c[0, 1], c[0, 2], c[1, 0], c[1, 1], c[1, 2])


@njit
def _axis_angle_stack(axes, angles, out):
    for i in range(len(axes)):
        out[i] = _axis_angle(axes[i], angles[i])


@njit
def _power_stack(q, t, out):
    for i in range(len(q)):
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = _power(q[i, 0], q[i, 1], q[i, 2], q[i, 3], t[i])


# ------------------------------------------------------------ inputs
def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def quaternions(seed: int) -> np.ndarray:
    """Random unit quaternions and the hard ones: identity, 180-degree turns about the axes and
    about random axes, near-zero turns; each also as -q."""
    rng = np.random.default_rng(seed)
    axes = np.concatenate([np.eye(3), _unit(rng.normal(size=(5, 3)))])
    half_turns = np.concatenate([axes, np.zeros((len(axes), 1))], axis=1)
    tiny = Rotation.from_rotvec(_unit(rng.normal(size=(4, 3))) * np.array([[1e-15], [1e-10], [1e-6], [2e-4]])).as_quat()
    q = np.concatenate([[[0.0, 0.0, 0.0, 1.0]], half_turns, tiny, Rotation.random(40, random_state=seed).as_quat()])
    return np.concatenate([q, -q])


def rotation_vectors(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit axes and angles from 0 through near-zero and SMALL_ROTATION's neighbourhood to pi."""
    rng = np.random.default_rng(seed)
    special = np.array([0.0, 1e-15, 1e-9, 0.99e-4, 1e-4, 1.01e-4, 1e-3, np.pi / 2, np.pi - 1e-9, np.pi])
    angles = np.concatenate([special, -special, rng.uniform(-np.pi, np.pi, 30)])
    return _unit(rng.normal(size=(len(angles), 3))), angles


def _same_rotation(a: np.ndarray, b: np.ndarray) -> bool:
    """q and -q are the same rotation."""
    return bool(np.minimum(np.abs(a - b).max(axis=-1), np.abs(a + b).max(axis=-1)).max() < TOLERANCE)


# ------------------------------------------------------------ the cases: numpy form, numba form, scipy
def _multiply_case(seed):
    a = quaternions(seed)
    b = np.roll(quaternions(seed + 1), 3, axis=0)  # every hard case against others, q against -q too
    compiled = np.empty_like(a)
    _multiply_stack(a, b, compiled)
    scipy = (Rotation.from_quat(a) * Rotation.from_quat(b)).as_quat()
    return r.quat_multiply(a, b), compiled, scipy, "quaternion"


def _rotate_case(seed):
    q = quaternions(seed)
    v = np.random.default_rng(seed).normal(size=(len(q), 3))
    compiled = np.empty_like(v)
    _rotate_stack(q, v, compiled)
    return r.quat_rotate(q, v), compiled, Rotation.from_quat(q).apply(v), "vector"


def _to_matrix_case(seed):
    q = quaternions(seed)
    columns = np.empty((len(q), 2, 3))
    _first_columns_stack(q, columns)
    full = r.quat_to_matrix(q)
    return full[..., :2], np.swapaxes(columns, 1, 2), Rotation.from_quat(q).as_matrix()[..., :2], "vector"


def _from_matrix_case(seed):
    m = Rotation.from_quat(quaternions(seed)).as_matrix()
    compiled = np.empty((len(m), 4))
    _from_first_columns_stack(np.ascontiguousarray(np.swapaxes(m[..., :2], 1, 2)), compiled)
    return r.matrix_to_quat(m), compiled, Rotation.from_matrix(m).as_quat(), "quaternion"


def _from_rotvec_case(seed):
    axes, angles = rotation_vectors(seed)
    compiled = np.empty((len(axes), 4))
    _axis_angle_stack(axes, angles, compiled)
    v = axes * angles[:, None]
    return r.quat_from_rotvec(v), compiled, Rotation.from_rotvec(v).as_quat(), "quaternion"


def _rotvec_case(seed):
    q = quaternions(seed)
    short = np.where(q[:, 3:] < 0, -q, q)  # scipy's rotation vector is the short way; rotvec_of keeps the sign
    mine = r.rotvec_of(short)
    long_way = r.rotvec_of(-short)  # the same turn the other way round: the same rotation
    back = Rotation.from_rotvec(long_way).as_quat()
    assert _same_rotation(back, short)
    scipy = Rotation.from_quat(short).as_rotvec()
    # a half turn about a and about -a are one rotation: either vector is right there
    half_turn = np.isclose(np.linalg.norm(scipy, axis=-1), np.pi, rtol=0, atol=TOLERANCE)
    scipy[half_turn] *= np.sign(np.einsum("ij,ij->i", mine[half_turn], scipy[half_turn]))[:, None]
    return mine, None, scipy, "vector"


def _power_case(seed):
    """q^t (the carried correction's share of a turn): slerp from identity, as interpolate.slerp."""
    from origami_anim.interpolation import slerp

    q = quaternions(seed)
    t = np.random.default_rng(seed).uniform(0.0, 1.0, len(q))
    t[:3] = (0.0, 1.0, 0.5)
    compiled = np.empty_like(q)
    _power_stack(q, t, compiled)
    identity = np.tile([0.0, 0.0, 0.0, 1.0], (len(q), 1))
    whole = np.stack([slerp(identity[i], q[i], np.array([t[i]]))[0] for i in range(len(q))])
    short = np.where(q[:, 3:] < 0, -q, q)
    scipy = np.stack([(Rotation.from_quat(short[i]) ** t[i]).as_quat() for i in range(len(q))])
    # rotvec_of keeps q's sign (the long way round, which scipy's power does not take); a half
    # turn about a and about -a are one rotation, but their powers are not: those against slerp
    ambiguous = (q[:, 3] < 0) | (np.abs(q[:, 3]) < TOLERANCE)
    scipy[ambiguous] = whole[ambiguous]
    return whole, compiled, scipy, "quaternion"


CASES = {
    "power": _power_case,
    "multiply": _multiply_case,
    "rotate": _rotate_case,
    "to matrix": _to_matrix_case,
    "from matrix": _from_matrix_case,
    "from rotation vector": _from_rotvec_case,
    "to rotation vector": _rotvec_case,
}


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("case", sorted(CASES))
def test_numpy_and_compiled_forms_agree_with_each_other_and_with_scipy(case, seed):
    numpy_form, compiled_form, scipy_form, kind = CASES[case](seed)
    if compiled_form is not None:  # the two forms do the same arithmetic: equal, sign included
        assert np.abs(numpy_form - compiled_form).max() < TOLERANCE
    if kind == "quaternion":
        assert _same_rotation(numpy_form, scipy_form)
    else:
        assert np.abs(numpy_form - scipy_form).max() < TOLERANCE


def test_projection_rows_round_trip_and_compiled_energy_match_the_numpy_forms(petal_scene):
    """The projection solver's compiled rows (matrix columns, Shepperd back) and its gap energy
    against the whole-array forms, on random poses of the Petal fold."""
    pattern = petal_scene.pattern
    rng = np.random.default_rng(3)
    rot = Rotation.random(5 * pattern.n_faces, random_state=3).as_quat().reshape(5, pattern.n_faces, 4)
    poses = Poses(rot, rng.normal(size=(5, pattern.n_faces, 3)))
    state = projection.ProjectionState(pattern, poses)
    assert np.abs(state.mat - r.quat_to_matrix(rot)).max() < TOLERANCE
    assert _same_rotation(state.poses().rot, rot)
    assert np.abs(state.corners() - poses.corners(pattern)).max() < TOLERANCE
    energy = projection.energies(state, state.rows)
    assert np.allclose(energy, gap_energy(pattern, poses.corners(pattern)), rtol=1e-12, atol=0)
