"""FOLD import, on the real files in ../shared/examples and on small made-up ones."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from origami_anim.errors import SceneError
from origami_anim.io.fold_format import JsonLocator, parse_fold, read_fold
from origami_anim.io.pattern_checks import pattern_problems

EXAMPLES = Path(__file__).resolve().parents[2] / "shared" / "examples"
needs_examples = pytest.mark.skipif(not EXAMPLES.is_dir(), reason="shared/examples not present")
DIAGONAL = {"file_spec": 1.1, "frame_classes": ["creasePattern"],
            "vertices_coords": [[0, 0], [1, 0], [1, 1], [0, 1]],
            "edges_vertices": [[0, 1], [1, 2], [2, 3], [3, 0], [3, 1]],
            "edges_assignment": ["B", "B", "B", "B", "V"],
            "edges_foldAngle": [None, None, None, None, 180],
            "faces_vertices": [[0, 1, 3], [1, 2, 3]]}


def fold_text(**changes) -> str:
    return json.dumps({**DIAGONAL, **changes}, indent=1)


def problems_of(text: str) -> list:
    with pytest.raises(SceneError) as caught:
        parse_fold(text, "t.fold")
    return caught.value.problems


# ------------------------------------------------------------ real files
@needs_examples
def test_fold_spec_crease_pattern():
    result = read_fold(EXAMPLES / "fold-spec" / "diagonal-cp.fold")
    assert result.pattern.n_faces == 2 and result.pattern.crease_names == ("1-3",)
    assert result.fold_angles == {"1-3": 180.0}
    assert result.assignments["1-3"] == "V" and result.assignments["0-1"] == "B"
    assert result.notes == ()


@needs_examples
@pytest.mark.parametrize("name, faces", [("BoxPleatPyramid.fold", 2601), ("BoxPleatTessellation.fold", 5625)])
def test_origami_simulator_exports_in_the_xz_plane(name, faces):
    path = EXAMPLES / "origami-simulator" / name
    result = read_fold(path)  # geometry checked too
    pattern = result.pattern
    assert pattern.n_faces == faces
    assert (pattern.signed_areas > 0).all()
    assert any("dropped the constant y axis" in n for n in result.notes)
    raw = json.loads(path.read_text())
    x, z = np.array(raw["vertices_coords"])[:, [0, 2]].T
    assert np.array_equal(pattern.vertices, np.c_[x, z])
    # every non-null foldAngle of a crease is kept; the nulls (boundary edges) are ignored
    angles = [a for a in raw["edges_foldAngle"] if a is not None]
    assert len(result.fold_angles) == len(angles) == pattern.n_creases
    assert set(result.fold_angles.values()) <= {0.0, 180.0, -180.0}


@needs_examples
@pytest.mark.parametrize("name", ["box.fold", "squaretwist.fold", "simple.fold"])
def test_3d_folded_forms_are_rejected(name):
    with pytest.raises(SceneError) as caught:
        read_fold(EXAMPLES / "fold-spec" / name)
    (problem,) = caught.value.problems
    assert "3D folded form" in problem.message and "not a crease pattern" in problem.message
    assert problem.field == "vertices_coords" and problem.line is not None


@needs_examples
def test_flat_folded_form_is_read_through_its_unfolded_coordinates():
    result = read_fold(EXAMPLES / "fold-spec" / "diagonal-folded.fold")
    assert np.array_equal(result.pattern.vertices, [[0, 0], [1, 0], [1, 1], [0, 1]])
    assert "vertices_flatUnfoldCoords" in result.notes[0]


# ---------------------------------------------------------- made-up files
def test_clockwise_faces_are_reversed_and_reading_goes_on():
    result = parse_fold(fold_text(faces_vertices=[[3, 1, 0], [1, 2, 3]]))
    assert result.pattern.faces == ((0, 1, 3), (1, 2, 3))
    assert "reversed" in result.notes[0]
    assert result.fold_angles == {"1-3": 180.0}


def test_sheet_seen_from_below_in_3d_is_mirrored_not_reversed():
    coords = [[0, 0, 0], [0, 0, 1], [1, 0, 1], [1, 0, 0]]  # x-z plane, faces clockwise in (x, z)
    result = parse_fold(fold_text(vertices_coords=coords))
    assert (result.pattern.signed_areas > 0).all()
    assert result.pattern.faces == ((0, 1, 3), (1, 2, 3))
    assert any("mirrored" in n for n in result.notes)


def test_tilted_flat_sheet_is_projected_onto_its_plane():
    c = np.sqrt(0.5)
    coords = [[0, 0, 0], [c, 0, c], [c, 1, c], [0, 1, 0]]
    result = parse_fold(fold_text(vertices_coords=coords))
    assert np.isclose(result.pattern.total_area, 1.0)
    assert pattern_problems(result.pattern) == []


def test_folded_top_frame_with_crease_pattern_frame():
    folded = [[0, 0, 0], [1, 0, 0], [0.5, 0.5, 0.7], [0, 1, 0]]
    frame = {"frame_classes": ["creasePattern"], "frame_inherit": True, "frame_parent": 0,
             "vertices_coords": DIAGONAL["vertices_coords"]}
    result = parse_fold(fold_text(vertices_coords=folded, frame_classes=["foldedForm"], file_frames=[frame]))
    assert np.array_equal(result.pattern.vertices, DIAGONAL["vertices_coords"])
    assert "file_frames[0]" in result.notes[0]
    assert result.fold_angles == {"1-3": 180.0}


def test_join_assignment_reads_as_flat_and_lowercase_is_accepted():
    result = parse_fold(fold_text(edges_assignment=["b", "B", "B", "B", "J"]))
    assert result.pattern.assignments[(1, 3)] == "F" and result.assignments["0-1"] == "B"


def test_unknown_assignment_names_edge_and_allowed_values():
    (problem,) = problems_of(fold_text(edges_assignment=["B", "B", "X", "B", "V"]))
    assert problem.field == "edges_assignment[2]"
    assert "edge 2 (2-3)" in problem.message and "'X'" in problem.message
    assert "M (mountain)" in problem.message and "V (valley)" in problem.message
    text = fold_text(edges_assignment=["B", "B", "X", "B", "V"])
    assert problem.line == text[:text.index('"X"')].count("\n") + 1


def test_missing_faces_vertices():
    data = {k: v for k, v in DIAGONAL.items() if k != "faces_vertices"}
    (problem,) = problems_of(json.dumps(data))
    assert problem.field == "faces_vertices" and "no faces_vertices" in problem.message


def test_json_syntax_error_has_line_and_column():
    (problem,) = problems_of('{\n  "vertices_coords": [[0, 0],\n  ]\n}')
    assert (problem.line, problem.column) == (3, 3) and "not valid JSON" in problem.message


def test_non_finite_and_out_of_range_values():
    text = fold_text(edges_foldAngle=[None, None, None, None, 200]).replace("[\n   1,\n   1\n  ]", "[NaN, 1]")
    messages = " | ".join(p.message for p in problems_of(text))
    assert "finite" in messages
    (problem,) = problems_of(fold_text(edges_foldAngle=[None, None, None, None, 200]))
    assert "outside -180..180" in problem.message


def test_edge_that_is_no_side_of_a_face_is_ignored():
    result = parse_fold(fold_text(edges_vertices=DIAGONAL["edges_vertices"][:4] + [[0, 2]]))
    assert result.fold_angles == {} and "not a side of any face" in result.notes[0]


def test_geometry_problems_point_at_the_face_in_the_json():
    text = fold_text(faces_vertices=[[0, 1, 3], [1, 2, 3], [0, 1, 2]])
    problems = problems_of(text)
    assert {p.field for p in problems} == {"faces_vertices[2]"}
    assert problems[0].line == text[:text.rindex("[\n   0,\n   1,\n   2")].count("\n") + 1


def test_json_locator():
    text = '{"a": {"b": [10, [1, 2],\n  {"c": 3}]}, "d": "x"}'
    locator = JsonLocator(text)
    assert locator.locate(["a", "b", 2, "c"]) == (2, 9)
    assert locator.locate(["d"]) == (2, 20)
    assert locator.locate(["a", "b", 9]) == (None, None)
