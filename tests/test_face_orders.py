"""FOLD faceOrders (issue 8): read from real FOLD files and from a scene key, checked at their line,
used as the renderer's layer order at that key and as contact's layered start, written back on export."""
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import origami_anim as oa
from conftest import SHARED
from origami_anim.cli import main
from origami_anim.effects.contact import ContactError
from origami_anim.export.fold import export_fold
from origami_anim.interpolation import frame_schedule, key_face_orders
from origami_anim.io.face_orders import order_levels
from origami_anim.io.folded_form import read_folded_form
from origami_anim.io.scene_file import load_scene
from origami_anim.model.kinematics import face_normals
from origami_anim.model.scene import Effect

EXAMPLES = (SHARED if SHARED.exists() else Path("/work/shared")) / "examples" / "fold-spec"

ACCORDION = {  # a strip of three faces, valley then mountain: folded flat, three layers
    "file_spec": 1.1, "frame_classes": ["creasePattern"],
    "vertices_coords": [[0, 0], [1, 0], [1.8, 0], [3, 0], [3, 1], [1.8, 1], [1, 1], [0, 1]],
    "faces_vertices": [[0, 1, 6, 7], [1, 2, 5, 6], [2, 3, 4, 5]],
    "edges_vertices": [[0, 1], [1, 2], [2, 3], [3, 4], [4, 5], [5, 6], [6, 7], [7, 0], [1, 6], [2, 5]],
    "edges_assignment": ["B"] * 8 + ["V", "M"],
    "edges_foldAngle": [0] * 8 + [180, -180],
    # face 1 lies over face 0 (its normal, +z, points up) and under face 2 (face 1 is turned over)
    "faceOrders": [[1, 0, 1], [2, 1, -1], [2, 0, 1]],
}


def write_fold(tmp_path, data, name="accordion.fold") -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(data, indent=1))
    return path


def scene_file(tmp_path, keys: str, effects: str = "") -> Path:
    write_fold(tmp_path, ACCORDION)
    path = tmp_path / "scene.yaml"
    path.write_text("origami-anim: 1\npattern: {fold: accordion.fold}\nanimation: {inbetweens: 8, "
                    "interpolation: fold-angles}\n" + effects + "keyframes:\n" + keys)
    return path


@pytest.mark.skipif(not EXAMPLES.exists(), reason="shared/examples not present")
@pytest.mark.parametrize("name", ["simple", "box"])
def test_real_folded_forms_give_their_face_orders_to_the_folded_key(name):
    path = EXAMPLES / f"{name}.fold"
    given = json.loads(path.read_text())["faceOrders"]
    form = read_folded_form(path)
    assert len(form.face_orders) == len(given)
    # restated along the unfolded faces' top sides: the same pairs, s flipped where a face was turned over
    assert [t[:2] for t in form.face_orders] == [t[:2] for t in given]
    scene = load_scene(path)
    assert [list(t) for t in scene.keyframes[-1].face_orders] == form.face_orders
    frames = key_face_orders(scene)
    assert list(frames) == [scene.n_frames - 1]


def test_a_flat_fold_files_face_orders_stack_its_faces_in_that_order(tmp_path):
    scene = load_scene(scene_file(tmp_path, "  - pose: flat\n  - pose: folded\n"))
    orders = np.array(scene.keyframes[-1].face_orders)
    assert orders.tolist() == ACCORDION["faceOrders"]
    run = oa.run(scene)
    last = run.corrected_corners()[-1]
    normals = face_normals(scene.pattern, last[None])[0]
    assert order_levels(3, orders, normals, reference=[0, 0, 1]).tolist() == [0, 1, 2]


def test_a_keys_face_orders_hold_on_its_held_copies(tmp_path):
    keys = "  - pose: flat\n  - pose: folded\n    hold: 0.2\n"
    scene = load_scene(scene_file(tmp_path, keys))
    frames = key_face_orders(scene)
    schedule = frame_schedule(scene)
    assert len(frames) > 1 and all(schedule.at_key[j] for j in frames)


def test_contact_starts_at_a_flat_folded_key_stacked_by_its_order(tmp_path):
    keys = "  - pose: folded\n  - pose: flat\n"
    effects = "effects:\n  - contact: {thickness: 0.01}\n"
    scene = load_scene(scene_file(tmp_path, keys, effects))
    run = oa.run(scene)
    first = run.corrected_corners()[0]
    f = scene.pattern.face_of_corner
    heights = np.bincount(f, first[:, 2]) / scene.pattern.face_sizes
    assert heights[0] < heights[1] < heights[2]  # in the stated order, bottom to top
    assert 0.015 < heights[2] - heights[0] < 0.025  # about two thicknesses: three layers
    from origami_anim.metrics.thickness import contact_measures

    measures = contact_measures(scene.pattern, run.raw_corners(), run.corrected_corners(), run.key_frames, 0.01)
    assert int(measures["crossings_apart"].sum()) == 0
    # the run kept both sequences' crossing pairs (contact on): the report's figures from them are the same
    kept = contact_measures(scene.pattern, run.raw_corners(), run.corrected_corners(), run.key_frames, 0.01,
                            run.raw_metrics.crossings, run.corrected_metrics.crossings)
    assert run.raw_metrics.crossings is not None and run.corrected_metrics.crossings is not None
    assert all(np.array_equal(kept[k], measures[k]) for k in measures)
    unordered = replace(scene, keyframes=(replace(scene.keyframes[0], face_orders=()),) + scene.keyframes[1:])
    with pytest.raises(ContactError, match="face_orders"):
        oa.run(unordered)


def test_export_writes_the_stated_order_at_its_key(tmp_path):
    scene = load_scene(scene_file(tmp_path, "  - pose: flat\n  - pose: folded\n"))
    frames = json.loads(export_fold(oa.run(scene), tmp_path / "out.fold").read_text())["file_frames"]
    assert frames[-1]["faceOrders"] == ACCORDION["faceOrders"]
    assert "faceOrders" not in frames[0]
    single = json.loads(export_fold(oa.run(scene), tmp_path / "one.fold", frame=-1).read_text())
    assert single["faceOrders"] == ACCORDION["faceOrders"]


def test_scene_key_face_orders_are_checked_at_their_line(tmp_path, capsys):
    keys = "  - pose: flat\n  - fold_angles: {\"1-6\": 180}\n    face_orders: [[1, 0, 1], [7, 0, 1], [1, 1, 1], [1, 0, 2]]\n"
    path = scene_file(tmp_path, keys)
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert f"{path}:7:30: keyframes[1].face_orders[1]: face 7 does not exist (faces are 0..2)" in err
    assert "keyframes[1].face_orders[2]: [1, 1, 1] orders a face against itself" in err
    assert "keyframes[1].face_orders[3]: s must be -1 (f below g), 0 (unknown) or 1" in err


def test_fold_face_orders_are_checked_at_their_line(tmp_path, capsys):
    path = tmp_path / "accordion.fold"
    path.write_text(json.dumps(dict(ACCORDION, faceOrders=[[1, 0, 1], [1, 9, 1]])))  # one line
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}:1:{path.read_text().index('[1, 9, 1]') + 1}: " in err
    assert "faceOrders[1]: face 9 does not exist (faces are 0..2)" in err and "Traceback" not in err
