"""SVG crease patterns in Origami Simulator's convention: real files and small made-up ones."""
from __future__ import annotations

import numpy as np
import pytest

import origami_anim as oa
from origami_anim.cli import main
from origami_anim.errors import SceneError
from origami_anim.io.svg import read_svg

from conftest import ROOT

EXAMPLES = next((p / "shared" / "examples" for p in (ROOT.parent, ROOT.parents[1])
                 if (p / "shared" / "examples").is_dir()), ROOT.parent / "shared" / "examples")
SIMULATOR = EXAMPLES / "origami-simulator"
SIMULATOR_SVGS = sorted(SIMULATOR.glob("*.svg"))
needs_examples = pytest.mark.skipif(not SIMULATOR_SVGS, reason="shared/examples/origami-simulator not present")

SQUARE = '<rect x="0" y="0" width="100" height="100" fill="none" stroke="#000000"/>'


def _svg(tmp_path, body: str, name: str = "cp.svg") -> str:
    path = tmp_path / name
    path.write_text('<?xml version="1.0"?>\n<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 200 200">\n'
                    f'{body}\n</svg>\n')
    return str(path)


@needs_examples
@pytest.mark.parametrize("path", SIMULATOR_SVGS, ids=lambda p: p.stem)
def test_every_origami_simulator_svg_loads(path):
    svg = read_svg(path)
    scene = oa.load_scene(path)
    assert scene.pattern.n_faces > 1 and svg.fold_angles
    assert np.ptp(scene.pattern.vertices, axis=0).max() == pytest.approx(1.0, rel=1e-3)  # snapped vertices


@needs_examples
def test_bird_base_reads_its_colours_and_opacities():
    svg = read_svg(SIMULATOR / "birdBase.svg")
    assert (svg.pattern.n_faces, svg.pattern.n_creases) == (16, 20)
    letters = svg.pattern.crease_assignment
    angles = np.array([svg.fold_angles[n] for n in svg.pattern.crease_names])
    assert set(angles[np.array(letters) == "M"]) == {-180.0}
    # the drawn valleys: two diagonal halves at opacity 0.5 (90 degrees), the rest fully folded
    assert sorted(set(angles[np.array(letters) == "V"])) == [90.0, 180.0]


@needs_examples
def test_bird_base_folds_to_its_targets_with_the_kinematic_solver():
    scene = oa.load_scene(SIMULATOR / "birdBase.svg").with_correction(solver="kinematic")
    run = oa.run(scene)
    target = np.array([scene.keyframes[-1].fold_angles[n] for n in scene.pattern.crease_names])
    assert run.corrected_metrics.gap_max.max() < 1e-9
    np.testing.assert_allclose(run.corrected_metrics.fold_angles[-1], target, atol=1e-6)


def test_crossing_lines_are_split_and_faces_traced(tmp_path):
    body = SQUARE + ('<line x1="0" y1="0" x2="100" y2="100" stroke="#0000FF"/>'
                     '<line x1="100" y1="0" x2="0" y2="100" stroke="#FF0000" stroke-opacity="0.5"/>')
    svg = read_svg(_svg(tmp_path, body))
    assert svg.pattern.n_faces == 4 and svg.pattern.n_vertices == 5 and svg.pattern.n_creases == 4
    assert sorted(svg.fold_angles.values()) == [-90.0, -90.0, 180.0, 180.0]
    centre = np.flatnonzero(np.all(np.isclose(svg.pattern.vertices, 0.5), axis=1))
    assert len(centre) == 1


def test_transforms_polylines_paths_and_t_junctions(tmp_path):
    plain = SQUARE + ('<line x1="50" y1="0" x2="50" y2="100" stroke="#0000FF"/>'
                      '<polyline points="50,50 100,50" fill="none" stroke="#FF0000"/>')
    moved = ('<g transform="translate(30 40) scale(0.5)">'
             '<path d="M0 0 H100 V100 H0 Z" fill="none" stroke="#000000"/>'
             '<path d="M50 0 l0 100" stroke="#0000ff"/>'
             '<polyline points="50,50 100,50" fill="none" stroke="#ff0000"/></g>')
    a, b = read_svg(_svg(tmp_path, plain, "a.svg")), read_svg(_svg(tmp_path, moved, "b.svg"))
    assert a.pattern.n_faces == b.pattern.n_faces == 3  # the mountain ends on the valley: a T-junction
    order = lambda p: p.vertices[np.lexsort(p.vertices.T[::-1])]  # noqa: E731
    np.testing.assert_allclose(order(a.pattern), order(b.pattern), atol=1e-12)
    assert sorted(a.pattern.crease_assignment) == sorted(b.pattern.crease_assignment) == ["M", "V", "V"]


def test_a_crease_drawn_over_the_outline_stays_outline(tmp_path):
    body = SQUARE + ('<line x1="0" y1="0" x2="100" y2="0" stroke="#FF0000"/>'
                     '<line x1="50" y1="0" x2="50" y2="100" stroke="#0000FF"/>')
    svg = read_svg(_svg(tmp_path, body))
    assert svg.pattern.n_faces == 2 and svg.pattern.crease_assignment == ("V",)


@pytest.mark.parametrize("body, message", [
    (SQUARE + '<line x1="0" y1="50" x2="100" y2="50" stroke="#00FF00"/>', "cut"),
    (SQUARE + '<line x1="0" y1="50" x2="100" y2="50" stroke="#888888"/>', "not a crease colour"),
    (SQUARE + '<path d="M0 50 Q50 0 100 50" stroke="#FF0000"/>', "curved"),
    (SQUARE + '<circle cx="50" cy="50" r="10" stroke="#FF0000"/>', "is not read"),
])
def test_unsupported_drawings_are_refused_at_their_line(tmp_path, body, message):
    with pytest.raises(SceneError, match=message) as e:
        read_svg(_svg(tmp_path, body))
    (problem,) = e.value.problems
    assert (problem.line, problem.column) == (3, 74)  # the element's own place in the file, after the rect


def test_broken_svg_files_are_refused_in_one_line(tmp_path, capsys):
    path = tmp_path / "broken.svg"
    path.write_text("<svg><line></svg>")
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "not valid SVG" in err and err.startswith(f"{path}:1:")
    empty = _svg(tmp_path, '<text x="0" y="0">nothing drawn</text>', "empty.svg")
    with pytest.raises(SceneError, match="no crease lines"):
        read_svg(empty)


def test_scene_file_takes_an_svg_pattern_and_its_folded_pose(tmp_path):
    body = SQUARE + '<line x1="50" y1="0" x2="50" y2="100" stroke="#0000FF" opacity="0.5"/>'
    _svg(tmp_path, body, "valley.svg")
    scene_path = tmp_path / "scene.yaml"
    scene_path.write_text("origami-anim: 1\npattern: {svg: valley.svg}\nkeyframes:\n  - pose: flat\n"
                          "  - pose: folded\n")
    scene = oa.load_scene(scene_path)
    assert scene.pattern.n_faces == 2 and list(scene.keyframes[1].fold_angles.values()) == [90.0]
    missing = tmp_path / "missing.yaml"
    missing.write_text("origami-anim: 1\npattern: {svg: nowhere.svg}\nkeyframes:\n  - pose: flat\n  - pose: folded\n")
    with pytest.raises(SceneError, match="SVG file not found") as e:
        oa.load_scene(missing)
    assert e.value.problems[0].line == 2


def test_a_face_that_is_not_convex_is_cut_into_triangles_by_flat_creases(tmp_path):
    outline = '<polygon points="0,0 100,0 100,50 50,50 50,100 0,100" fill="none" stroke="#000000"/>'
    svg = read_svg(_svg(tmp_path, outline + '<line x1="0" y1="75" x2="50" y2="75" stroke="#0000FF"/>'))
    assert any("non-convex" in note for note in svg.notes)
    assert svg.pattern.total_area == pytest.approx(0.75)  # the L-shaped sheet, scaled to a longest side of 1
    assert "F" in svg.pattern.crease_assignment and svg.pattern.crease_assignment.count("V") == 1
    assert all(svg.fold_angles[n] == 0.0 for n, a in zip(svg.pattern.crease_names, svg.pattern.crease_assignment)
               if a == "F")
