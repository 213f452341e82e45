"""Scene files: what a valid file becomes, YAML details (floats, positions, duplicates), and checks."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from origami_anim.errors import Problem, SceneError
from origami_anim.model.pattern import CreasePattern
from origami_anim.io.pattern_checks import candidate_pairs, pattern_problems
from origami_anim.io.scene_file import load_scene, validate_scene
from origami_anim.io.yaml_source import parse_yaml

DATA = Path(__file__).parent / "data"
VALLEY = (DATA / "valley.yaml").read_text()
MINIMAL = """origami-anim: 1
pattern:
  vertices: [[0, 0], [0.5, 0], [1, 0], [1, 1], [0.5, 1], [0, 1]]
  faces: [[0, 1, 4, 5], [1, 2, 3, 4]]
keyframes:
  - pose: flat
  - fold_angles: {"1-4": 90}
"""


def write(tmp_path, text: str, name: str = "scene.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def errors_of(path) -> SceneError:
    with pytest.raises(SceneError) as caught:
        load_scene(path)
    return caught.value


# ------------------------------------------------------------ valid files
def test_valley_example_loads():
    scene = load_scene(DATA / "valley.yaml")
    assert scene.name == "Valley fold"
    assert scene.pattern.n_faces == 2 and scene.pattern.crease_names == ("1-4",)
    assert scene.pattern.assignments == {(1, 4): "V"}
    assert [k.fold_angles for k in scene.keyframes] == [{"1-4": 0.0}, {"1-4": 90.0}]
    assert scene.animation.inbetweens == 10 and scene.animation.fps == 30
    assert scene.correction.iterations == 10 and scene.correction.carry is True
    assert scene.n_frames == 12


def test_dt_written_as_1e_minus_3_is_the_number_0_001():
    dt = load_scene(DATA / "valley.yaml").correction.dt
    assert isinstance(dt, float) and dt == 0.001


@pytest.mark.parametrize("text, value", [("1e-3", 0.001), ("1E5", 1e5), ("-2.5e+3", -2500.0), ("+1.5", 1.5),
                                         (".5", 0.5), ("1.", 1.0), ("1_000.5", 1000.5), ("1.0e-3", 0.001)])
def test_yaml_12_floats(text, value):
    data = parse_yaml(f"x: {text}\n").data
    assert isinstance(data["x"], float) and data["x"] == value


def test_inf_and_nan_stay_floats_and_other_scalars_keep_their_types():
    data = parse_yaml("a: .inf\nb: -.inf\nc: .nan\nd: 7\ne: 1-4\nf: true\ng: '1e-3'\nh: .\n").data
    assert data["a"] == math.inf and data["b"] == -math.inf and math.isnan(data["c"])
    assert data["d"] == 7 and isinstance(data["d"], int)
    assert data["e"] == "1-4" and data["f"] is True and data["g"] == "1e-3" and data["h"] == "."


def test_minimal_scene_takes_defaults_and_file_stem(tmp_path):
    scene = load_scene(write(tmp_path, MINIMAL, "my_fold.yaml"))
    assert scene.name == "my_fold"
    assert scene.animation.inbetweens == 60 and scene.animation.interpolation == "slerp"
    assert scene.correction.model == "spring-hinge" and scene.correction.solver == "projection"
    assert scene.correction.momentum == 0.7  # each solver holds its own settings: the default's are projection's
    assert scene.keyframes[0].flat and not scene.keyframes[1].flat
    assert scene.effects == ()
    assert scene.source == tmp_path / "my_fold.yaml"


def test_empty_values_count_as_absent(tmp_path):
    scene = load_scene(write(tmp_path, MINIMAL + "animation:\ncorrection:\n  solver: explicit\n  dt:\neffects:\n"))
    assert scene.animation.fps == 30 and scene.correction.dt == 0.01


def test_settings_and_per_key_segments(tmp_path):
    text = MINIMAL.replace("  - pose: flat\n", "  - pose: flat\n    interpolation: Linear\n    inbetweens: 0\n") + (
        "animation: {inbetweens: 0, fps: 240, interpolation: fold-angles}\n"
        "correction:\n  solver: projection\n  iterations: {until: 1e-6, max: 50}\n  relaxation: 1.9\n  carry: false\n")
    scene = load_scene(write(tmp_path, text))
    c = scene.correction
    assert (c.solver, c.until_gap, c.max_iterations, c.iterations) == ("projection", 1e-6, 50, 50)
    assert (c.relaxation, c.carry) == (1.9, False)
    explicit = load_scene(write(tmp_path, text.replace("  relaxation: 1.9\n", "  stiffness: 1e6\n  damping: 0\n"
                                                       "  rotation_share: 1\n  stability: refuse\n  dt: 1e-9\n")
                                .replace("solver: projection", "solver: explicit"))).correction
    assert (explicit.stiffness, explicit.damping, explicit.rotation_share, explicit.carry, explicit.stability) == (
        1e6, 0.0, 1.0, False, "refuse")
    assert scene.segment_interpolation() == ("linear",)
    assert scene.segment_inbetweens().tolist() == [0]


def test_crease_names_in_either_order_and_lowercase_assignments(tmp_path):
    text = MINIMAL.replace('{"1-4": 90}', '{"4-1": -45}').replace(
        "  faces: [[0, 1, 4, 5], [1, 2, 3, 4]]\n", "  faces: [[0, 1, 4, 5], [1, 2, 3, 4]]\n  assignments: {4-1: m}\n")
    scene = load_scene(write(tmp_path, text))
    assert scene.keyframes[1].fold_angles == {"1-4": -45.0}
    assert scene.pattern.assignments == {(1, 4): "M"}


def test_face_poses_quaternion_normalised_and_axis_angle(tmp_path):
    text = MINIMAL + ("  - faces:\n"
                      "      0: {position: [0.25, 0.5, 0], quaternion: [0, 0, 0, 1.0005]}\n"
                      "      1: {position: [0.75, 0.5, 0.1], axis: [2, 0, 0], angle: 90}\n")
    pose = load_scene(write(tmp_path, text)).keyframes[2].faces
    assert np.allclose(pose[0].quaternion, [0, 0, 0, 1]) and pose[0].position == (0.25, 0.5, 0.0)
    half = math.sqrt(0.5)
    assert np.allclose(pose[1].quaternion, [half, 0, 0, half])
    assert pose[1].position == (0.75, 0.5, 0.1)


def test_effects_gravity_forms(tmp_path):
    explicit = MINIMAL + "correction: {solver: explicit}\n"
    (first,) = load_scene(write(tmp_path, explicit + "effects:\n  - gravity:\n")).effects
    text = explicit + "effects:\n  - gravity: {acceleration: 2, direction: [0, -2, 0]}\n"
    (second,) = load_scene(write(tmp_path, text)).effects
    assert first.kind == "gravity" and first.params == {"sag": 0.005, "direction": (0.0, 0.0, -1.0)}
    assert second.params["direction"] == (0.0, -1.0, 0.0) and second.params["vector"] == (0.0, -2.0, 0.0)


def test_gravity_given_as_both_sag_and_acceleration_is_refused(tmp_path, capsys):
    from origami_anim.cli import main

    path = write(tmp_path, MINIMAL + "correction: {solver: explicit}\neffects:\n  - gravity: {sag: 0.01, acceleration: 2}\n")
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}:" in err and "give sag (a share of the sheet's size, e.g. sag: 0.005) or acceleration" in err


def test_pattern_from_fold_file_and_pose_folded():
    scene = load_scene(DATA / "valley_from_fold.yaml")
    assert scene.name == "valley_from_fold"
    assert scene.pattern.crease_names == ("1-4",) and scene.pattern.assignments[(1, 4)] == "V"
    flat, folded, posed = scene.keyframes
    assert flat.flat and folded.fold_angles == {"1-4": 90.0} and folded.interpolation == "fold-angles"
    assert np.allclose(posed.faces[1].quaternion, [0, -math.sqrt(0.5), 0, math.sqrt(0.5)])
    assert scene.effects[0].kind == "gravity"


def test_fold_file_as_a_scene():
    scene = validate_scene(DATA / "valley.fold")
    assert [k.name for k in scene.keyframes] == ["flat", "folded"]
    assert scene.keyframes[1].fold_angles == {"1-4": 90.0}


def test_fold_pattern_problems_point_into_the_fold_file(tmp_path):
    bad = Path(__file__).parent / "bad_inputs" / "fold_overlapping_faces.fold"
    scene = MINIMAL.replace("pattern:\n  vertices: [[0, 0], [0.5, 0], [1, 0], [1, 1], [0.5, 1], [0, 1]]\n"
                            "  faces: [[0, 1, 4, 5], [1, 2, 3, 4]]\n", f"pattern: {{fold: {bad}}}\n")
    error = errors_of(write(tmp_path, scene.replace('{"1-4": 90}', '{"1-3": 90}')))
    overlap = [p for p in error.problems if "overlaps" in p.message]
    assert overlap and overlap[0].path == str(bad) and overlap[0].line == 71
    assert overlap[0].field == "faces_vertices[2]"


# --------------------------------------------------------------- positions
def test_positions_of_keys_values_and_missing_fields():
    doc = parse_yaml("a: 1\nkeyframes:\n  - faces:\n      5: {quaternion: [0, 0, 0, 1]}\n", "f.yaml")
    loc = ("keyframes", 0, "faces", 5, "quaternion")
    assert doc.field_name(loc) == "keyframes[0].faces.5.quaternion"
    assert doc.locate(loc) == (4, 23)
    assert doc.locate(loc, key=True) == (4, 11)
    assert doc.locate(("keyframes", 0, "faces", 5, "position")) == (4, 10)  # the mapping that lacks it
    assert doc.locate(("keyframes",)) == (2, 1)  # a block collection: its key's line
    assert doc.problem(("a",), "bad").line == 1


def test_duplicate_keys_are_reported_at_the_second_one():
    with pytest.raises(SceneError) as caught:
        parse_yaml("a: 1\nb:\n  c: 1\n  d: 2\n  c: 3\n", "f.yaml")
    (problem,) = caught.value.problems
    assert (problem.line, problem.column, problem.field) == (5, 3, "b.c")
    assert "first given at line 3" in problem.message


def test_merge_keys_are_not_duplicates():
    assert parse_yaml("base: &b {x: 1, y: 2}\nc:\n  <<: *b\n  y: 3\n").data["c"] == {"x": 1, "y": 3}


def test_problem_and_error_formatting():
    p = Problem("s.yaml", 3, 7, "correction.dt", "input should be greater than 0")
    assert str(p) == "s.yaml:3:7: correction.dt: input should be greater than 0"
    assert str(Problem("s.yaml", None, None, "", "the file is empty")) == "s.yaml: the file is empty"
    assert str(Problem("s.fold", 4, None, "faces_vertices", "m")) == "s.fold:4: faces_vertices: m"
    error = SceneError([Problem("s.yaml", 9, 1, "b", "second"), Problem("s.yaml", 2, 1, "a", "first")])
    assert str(error).splitlines() == ["s.yaml:2:1: a: first", "s.yaml:9:1: b: second"]


# ------------------------------------------------------------ pattern checks
def square_grid(n: int) -> CreasePattern:
    x, y = np.meshgrid(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1))
    i, j = np.meshgrid(np.arange(n), np.arange(n))
    b = (j * (n + 1) + i).ravel()
    return CreasePattern(np.c_[x.ravel(), y.ravel()], np.c_[b, b + 1, b + n + 2, b + n + 1])


def test_large_valid_pattern_has_no_problems_and_is_checked_fast():
    import time
    pattern = square_grid(100)
    start = time.perf_counter()
    assert pattern_problems(pattern) == []
    assert time.perf_counter() - start < 2.0


@pytest.mark.parametrize("scale", [1e-3, 1.0, 1e3])
def test_checks_are_relative_to_sheet_size(scale):
    tiny_face = [[0, 0], [1, 0], [1, 1], [0, 1], [1 + 1e-4, 0], [1 + 1e-4, 1]]  # a 1e-4 wide sliver
    pattern = CreasePattern(np.array(tiny_face) * scale, [[0, 1, 2, 3], [1, 4, 5, 2]])
    assert pattern_problems(pattern) == []


def test_many_problems_of_one_kind_are_summed_up():
    pattern = square_grid(6)
    flipped = CreasePattern(pattern.vertices, [f[::-1] for f in pattern.faces])
    problems = pattern_problems(flipped)
    assert len(problems) == 11 and "26 more faces" in problems[-1][1]


def test_candidate_pairs_find_a_small_disc_inside_a_large_one():
    centers = np.array([[0.0, 0.0], [0.9, 0.0], [5.0, 5.0]])
    radii = np.array([1.0, 0.01, 0.01])
    assert candidate_pairs(centers, radii).tolist() == [[0, 1]]


def test_a_face_crowded_by_three_faces_on_one_edge():
    v = [[0, 0], [1, 0], [0.5, 1], [0.5, -1], [0.5, 0.5]]
    problems = pattern_problems(CreasePattern(v, [[0, 1, 2], [1, 0, 3], [0, 1, 4]]))
    assert any("is a side of 3 faces" in m for _, m in problems)


def test_unknown_key_with_empty_value_is_still_reported(tmp_path):
    error = errors_of(write(tmp_path, MINIMAL + "corection:\n"))
    (problem,) = error.problems
    assert problem.line == 8 and "did you mean 'correction'" in problem.message


def test_a_tab_inside_a_line_reads_as_a_space_but_not_in_indentation():
    assert parse_yaml("dt:\t1e-3\n").data == {"dt": 0.001}
    with pytest.raises(SceneError) as caught:
        parse_yaml("correction:\n\tdt: 1e-3\n", "s.yaml")
    assert str(caught.value) == ("s.yaml:2:1: tab character in indentation; YAML indents with spaces only "
                                 "(replace the tab with spaces)")
