"""FOLD export (multi-frame and one folded form), read by the FOLD reference library and read back;
FOLD folded forms imported as scenes that fold from flat to the file's shape."""
from __future__ import annotations

import json

import numpy as np
import pytest

import origami_anim as oa
from origami_anim.errors import SceneError
from origami_anim.export.fold import edge_assignments, export_fold
from origami_anim.io.folded_form import read_fold_frames, read_folded_form
from origami_anim.metrics.gaps import vertex_means

from clients import node_json
from conftest import ROOT, shipped_scenes

# ../shared beside the clone (CI), or two levels up from a worktree in /work/wt/NAME
EXAMPLES = next((p / "shared" / "examples" for p in (ROOT.parent, ROOT.parents[1])
                 if (p / "shared" / "examples").is_dir()), ROOT.parent / "shared" / "examples")
FOLD_SPEC = EXAMPLES / "fold-spec"
needs_examples = pytest.mark.skipif(not FOLD_SPEC.is_dir(), reason="shared/examples (the FOLD spec's files) not present")


@pytest.fixture(scope="module")
def petal_run(petal_scene):
    return oa.run(petal_scene)


def _fold_library(path) -> list[dict]:
    return node_json("check_fold.js", path, package="fold")


@pytest.mark.parametrize("scene_path", shipped_scenes(), ids=lambda p: p.stem)
def test_every_shipped_scene_exports_frames_the_fold_library_reads(scene_path, tmp_path):
    run = oa.run(oa.load_scene(scene_path))
    out = export_fold(run, tmp_path / f"{scene_path.stem}.fold")
    frames = _fold_library(out)
    pattern = run.scene.pattern
    assert len(frames) == 1 + run.scene.n_frames
    assert frames[0]["classes"] == ["creasePattern"] and frames[0]["dims"] == 2
    assert frames[0]["sorted_neighbours"] == pattern.n_vertices
    assert all(f["classes"] == ["foldedForm"] and f["dims"] == 3 and f["normals_finite"] for f in frames[1:])
    for f in frames:
        assert (f["vertices"], f["edges"], f["faces"]) == (pattern.n_vertices, len(pattern.edges), pattern.n_faces)
        assert f["derived_edges"] == f["edges"] and f["derived_boundary"] == f["boundary"]
    # Rigid faces keep every edge's length; vertices are the mean of their copies, so up to the gap.
    flat = np.array(frames[0]["lengths"])
    gap = run.corrected_metrics.gap_max.max()
    for f in frames[1:]:
        assert np.abs(np.array(f["lengths"]) - flat).max() <= 2 * gap + 1e-9


def test_multi_frame_fold_round_trips(petal_run, tmp_path):
    out = export_fold(petal_run, tmp_path / "petal.fold")
    back = read_fold_frames(out)
    pattern = petal_run.scene.pattern
    np.testing.assert_array_equal(back.pattern.vertices, pattern.vertices)
    assert back.pattern.faces == pattern.faces and back.pattern.crease_assignment == pattern.crease_assignment
    assert back.fps == petal_run.scene.animation.fps
    np.testing.assert_allclose(back.vertices, vertex_means(pattern, petal_run.corrected_corners()), rtol=0, atol=1e-12)
    angles = np.clip(petal_run.corrected_metrics.fold_angles, -180, 180)
    np.testing.assert_allclose(back.edge_fold_angles[:, pattern.crease_edges], angles, rtol=0, atol=1e-12)
    doc = json.loads(out.read_text())
    assert doc["file_frames"][5]["frame_inherit"] is True and doc["file_frames"][5]["frame_parent"] == 0
    assert doc["edges_assignment"] == edge_assignments(pattern)


def test_one_frame_is_a_plain_folded_form_that_imports_back(petal_run, tmp_path):
    out = export_fold(petal_run, tmp_path / "petal_60.fold", frame=60)
    doc = json.loads(out.read_text())
    assert doc["frame_classes"] == ["foldedForm"] and "file_frames" not in doc
    (frame,) = _fold_library(out)
    assert frame["dims"] == 3 and frame["faces"] == petal_run.scene.pattern.n_faces
    form = read_folded_form(out)  # unfolded again: the same sheet, folded the same way
    pattern = petal_run.scene.pattern
    assert form.pattern.faces == pattern.faces
    np.testing.assert_allclose(form.pattern.areas, pattern.areas, atol=1e-9)
    angles = np.array([form.fold_angles[n] for n in pattern.crease_names])
    np.testing.assert_allclose(angles, petal_run.corrected_metrics.fold_angles[60], atol=1e-6)


def _rigid_fit_error(a: np.ndarray, b: np.ndarray) -> float:
    """Largest distance between point sets a and b after the best rotation and translation (Kabsch)."""
    a, b = a - a.mean(axis=0), b - b.mean(axis=0)
    u, _, vt = np.linalg.svd(a.T @ b)
    d = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))])
    return float(np.abs(a @ (u @ d @ vt) - b).max())


@needs_examples
@pytest.mark.parametrize("name, tolerance", [("box", 1e-12), ("simple", 1e-12), ("squaretwist", 1e-5)])
def test_fold_spec_folded_forms_fold_from_flat_to_their_shape(name, tolerance):
    path = FOLD_SPEC / f"{name}.fold"
    scene = oa.load_scene(path)
    form = read_folded_form(path)
    assert scene.keyframes[0].flat and scene.pattern.n_faces == len(json.loads(path.read_text())["faces_vertices"])
    run = oa.run(scene)
    assert _rigid_fit_error(run.raw_corners()[-1], form.folded_corners) < tolerance
    assert _rigid_fit_error(run.corrected_corners()[-1], form.folded_corners) < max(tolerance, 1e-6)
    first = run.raw_corners()[0]
    assert np.ptp(first[:, 2]) < 1e-12  # the first key is the flat sheet


@needs_examples
def test_box_keeps_the_file_assignments_on_its_creases():
    path = FOLD_SPEC / "box.fold"
    data = json.loads(path.read_text())
    form = read_folded_form(path)
    given = {tuple(sorted(e)): a for e, a in zip(data["edges_vertices"], data["edges_assignment"])}
    for (i, j), a in zip(form.pattern.creases, form.pattern.crease_assignment):
        assert given[(int(i), int(j))] == a
    signs = np.sign([form.fold_angles[n] for n in form.pattern.crease_names])
    expected = np.array([{"V": 1, "M": -1}[a] for a in form.pattern.crease_assignment])
    assert (signs == expected).all()


def _write(tmp_path, name, coords, faces) -> str:
    path = tmp_path / name
    path.write_text(json.dumps({"file_spec": 1.1, "frame_classes": ["foldedForm"], "vertices_coords": coords,
                                "faces_vertices": faces}, indent=1))
    return str(path)


def test_a_cone_that_does_not_unfold_flat_is_refused_in_one_line(tmp_path):
    apex, h = [0, 0, 1], 1.0
    coords = [apex, [1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0]]
    faces = [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1]]  # a closed pyramid top: 4 x 70.5 degrees at the apex
    with pytest.raises(SceneError, match="does not unfold flat") as e:
        oa.load_scene(_write(tmp_path, "cone.fold", coords, faces))
    assert len(e.value.problems) == 1 and e.value.problems[0].line is not None


def test_an_unfolding_that_overlaps_itself_is_refused(tmp_path):
    rays = [[1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0], [0, 0, 1], [1, 0, 0.0001]]  # 5 x 90 degrees
    coords = [[0, 0, 0]] + rays
    faces = [[0, k, k + 1] for k in range(1, 6)]
    with pytest.raises(SceneError, match="overlaps"):
        oa.load_scene(_write(tmp_path, "fan.fold", coords, faces))


def test_a_face_off_its_plane_is_refused(tmp_path):
    coords = [[0, 0, 0], [1, 0, 0], [1, 1, 0.3], [0, 1, 0], [0, 0, 1]]
    faces = [[0, 1, 2, 3], [0, 4, 1]]
    with pytest.raises(SceneError, match="not planar") as e:
        oa.load_scene(_write(tmp_path, "warped.fold", coords, faces))
    assert "faces_vertices[0]" in str(e.value)


@pytest.mark.parametrize("angle, side", [(180.0, 1), (-180.0, -1)])
def test_with_contact_each_frame_gives_its_layer_order(angle, side, tmp_path):
    from dataclasses import replace

    from conftest import valley_scene
    from origami_anim.model.scene import Effect

    scene = valley_scene(angle, inbetweens=10)
    run = oa.run(replace(scene, effects=(Effect("contact", {"thickness": 0.01}),)))
    frames = json.loads(export_fold(run, tmp_path / "layers.fold").read_text())["file_frames"]
    # Folded flat, face 1 lies over face 0 (valley) or under it (mountain), its normal turned down:
    # face 0 is on the side face 1's normal points to for a valley, the other side for a mountain.
    assert frames[-1]["faceOrders"] == [[0, 1, side]]
    assert frames[0]["faceOrders"] == []  # flat: no layers
    assert "faceOrders" not in json.loads(export_fold(oa.run(scene), tmp_path / "bare.fold").read_text())["file_frames"][-1]
