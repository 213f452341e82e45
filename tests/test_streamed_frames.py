"""The render drawn from a run's poses a frame at a time, and the pipeline's arrays made piece by
piece (issue 12 target 6): the same numbers as made whole, bit for bit."""
import json
import math

import numpy as np
import pytest

from origami_anim.model import generators as gen


def _whole_sequence_drawn(pattern, corners):
    """What the renderer drew before streaming: every frame's normals, angles and sides at once, and
    one solve of every frame with a flat crease (its columns in one block)."""
    from origami_anim.model.kinematics import assignment_signs, face_normals, fold_angles_from_corners, fold_sides
    from origami_anim.render.paper_mesh import LAYER_OFFSET, _crease_incidence, _crease_laplacian_solver

    lift = LAYER_OFFSET * pattern.sheet_size
    normals = face_normals(pattern, corners)
    angles = fold_angles_from_corners(pattern, corners, normals=normals)
    sides = fold_sides(angles, assignment_signs(pattern))
    t = np.clip((np.abs(angles) - 2 * math.pi / 3) / (math.pi / 3 - 0.15), 0.0, 1.0)
    flatness = t * t * (3 - 2 * t)
    offsets = np.zeros(normals.shape)
    folded = flatness.any(axis=1)
    left, _ = pattern.crease_faces.T
    target = normals[folded].transpose(1, 0, 2)[left]
    target *= (lift * flatness[folded] * sides[folded]).T[..., None]
    rhs = np.ascontiguousarray(_crease_incidence(pattern) @ target.reshape(len(left), -1))
    solution = np.empty_like(rhs)
    _crease_laplacian_solver(pattern).solve(rhs, solution)
    offsets[folded] = solution.reshape(pattern.n_faces, -1, 3).transpose(1, 0, 2)
    return corners + offsets[:, pattern.face_of_corner], normals, folded


@pytest.mark.parametrize("frames", [7, 23])  # a group of 4 frames cut short, and several groups
def test_drawn_frames_from_poses_are_those_of_the_whole_sequence(frames):
    from origami_anim.render.frames import CornerSource
    from origami_anim.render.paper_mesh import DrawnSequence

    pattern = gen.miura_ori(6, 5)
    poses = gen.folded_poses(pattern, gen.miura_fold_angles(pattern, np.linspace(0.0, 0.99 * np.pi, frames)))
    corners = poses.corners(pattern)
    expected, normals, folded = _whole_sequence_drawn(pattern, corners)
    assert folded.any() and not folded.all()  # frames with and without flat creases
    for source in (CornerSource.of(pattern, poses), CornerSource.of(pattern, corners)):
        drawn = DrawnSequence(pattern, source)
        for i in [*range(frames), 3, 0]:  # in order, then back (a group solved again)
            lifted, frame_normals = drawn.frame(i)
            assert np.array_equal(lifted, expected[i]) and np.array_equal(frame_normals, normals[i])


def test_a_source_refuses_poses_of_another_pattern_or_not_finite():
    from origami_anim.model.poses import Poses
    from origami_anim.render.frames import CornerSource

    pattern = gen.miura_ori(2, 2)
    poses = Poses.flat(pattern, 3)
    with pytest.raises(ValueError, match="raw_corners: expected poses of"):
        CornerSource.of(gen.miura_ori(3, 2), poses, "raw_corners")
    poses.pos[1, 0, 2] = np.nan
    with pytest.raises(ValueError, match="frame 1 has NaN"):
        CornerSource.of(pattern, poses, "raw_corners")


def test_video_frames_from_poses_equal_those_from_corners(petal_scene):
    from origami_anim.pipeline import run
    from origami_anim.render.comparison import _Comparison, Extras
    from origami_anim.render.quality import get_quality
    from origami_anim.render.style import Style

    result = run(petal_scene)
    shown = slice(40, 52)  # the flap lifts: layers lifted apart
    images = []
    for raw, corrected in ((result.raw[shown], result.corrected[shown]),
                           (result.raw_corners()[shown], result.corrected_corners()[shown])):
        with _Comparison(petal_scene.pattern, raw, corrected, get_quality("l"), None, None, None, Style(),
                         Extras(shadow=True)) as comparison:
            images.append(np.stack([comparison.frame(i) for i in range(12)]))
    assert np.array_equal(images[0], images[1])


def test_run_corners_of_some_frames_are_those_of_every_frame(petal_scene):
    from origami_anim.pipeline import run

    result = run(petal_scene, with_metrics=False)
    keys = result.key_frames
    assert np.array_equal(result.corrected_corners(keys), result.corrected_corners()[keys])
    assert np.array_equal(result.raw_corners(keys), result.raw_corners()[keys])


def test_interpolation_in_pieces_equals_each_segment_whole(petal_scene):
    from origami_anim.interpolation import PIECE_FRAMES, interpolate, interpolate_segment, segment_times
    from origami_anim.model.keyframes import resolve_keyframes
    from origami_anim.model.poses import Poses

    keys = resolve_keyframes(petal_scene)
    counts, holds = petal_scene.segment_inbetweens(), petal_scene.key_holds()
    assert max(counts) > PIECE_FRAMES
    parts = []
    for k, key in enumerate(keys):
        parts.append(Poses(np.repeat(key.poses.rot, holds[k] + 1, axis=0), np.repeat(key.poses.pos, holds[k] + 1, axis=0)))
        if k + 1 < len(keys) and counts[k]:
            parts.append(interpolate_segment(petal_scene, key, keys[k + 1],
                                             segment_times(counts[k], petal_scene.segment_easing()[k]),
                                             petal_scene.segment_interpolation()[k]))
    whole, pieces = Poses.concatenate(parts), interpolate(petal_scene, keys)
    assert np.array_equal(whole.rot, pieces.rot) and np.array_equal(whole.pos, pieces.pos)


def test_report_json_written_row_by_row_is_the_same_text(petal_scene, tmp_path):
    from origami_anim.pipeline import run
    from origami_anim.report import report_dict, strict_json, write_strict_json

    result = run(petal_scene)
    write_strict_json(report_dict(result, rows_when_written=True), tmp_path / "r.json")
    assert (tmp_path / "r.json").read_text() == strict_json(report_dict(result)) + "\n"
    assert json.loads((tmp_path / "r.json").read_text())["fold_angles_corrected"] == \
        np.round(result.corrected_metrics.fold_angles, 9).tolist()
