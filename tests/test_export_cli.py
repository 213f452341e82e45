"""`origami-anim export` and `--save-scene`; scenes written back to YAML load to equal scenes."""
from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
import trimesh

import origami_anim as oa
from origami_anim.cli import main
from origami_anim.model.generators import grid_scene, miura_scene
from origami_anim.model.scene import Effect, FacePose, KeyframeSpec

from clients import gltf_validator_issues
from conftest import KEYFRAMES, shipped_scenes, valley_scene

PETAL = KEYFRAMES / "petal_fold.yaml"


def test_export_writes_each_format(tmp_path, capsys):
    for name in ("petal.glb", "petal.gltf", "petal.fold"):
        assert main(["export", str(PETAL), "-o", str(tmp_path / name)]) == 0
    assert main(["export", str(PETAL), "--frame", "60", "-o", str(tmp_path / "petal_60.fold")]) == 0
    assert main(["export", str(PETAL), "--frame", "60", "-o", str(tmp_path / "petal.obj")]) == 0
    assert main(["export", str(PETAL), "-o", str(tmp_path / "petal.stl")]) == 0
    assert "wrote" in capsys.readouterr().out
    report = gltf_validator_issues(tmp_path / "petal.glb")
    assert (report["numErrors"], report["numWarnings"]) == (0, 0)
    frames = json.loads((tmp_path / "petal.fold").read_text())["file_frames"]
    assert len(frames) == oa.load_scene(PETAL).n_frames
    assert json.loads((tmp_path / "petal_60.fold").read_text())["frame_classes"] == ["foldedForm"]


def test_obj_and_stl_hold_the_frame_as_one_sheet(tmp_path):
    scene = oa.load_scene(PETAL)
    run = oa.run(scene)
    main(["export", str(PETAL), "--frame", "60", "-o", str(tmp_path / "petal.obj")])
    main(["export", str(PETAL), "--frame", "60", "-o", str(tmp_path / "petal.stl")])
    obj = trimesh.load(tmp_path / "petal.obj", process=False)
    assert obj.vertices.shape == (scene.pattern.n_vertices, 3)
    assert len(obj.faces) == len(scene.pattern.triangles)
    from origami_anim.metrics.gaps import vertex_means

    np.testing.assert_allclose(obj.vertices, vertex_means(scene.pattern, run.corrected_corners()[60:61])[0], atol=1e-6)
    stl = trimesh.load(tmp_path / "petal.stl")
    assert len(stl.faces) == len(scene.pattern.triangles)
    np.testing.assert_allclose(stl.area, scene.pattern.total_area, rtol=1e-6)  # rigid faces keep their area


@pytest.mark.parametrize("args, message", [
    (["-o", "{d}/petal.png"], "is not one of"),
    (["-o", "{d}/petal.glb", "--frame", "3"], "--frame"),
    (["-o", "{d}/petal.obj", "--frame", "999"], "is not a frame"),
    (["-o", "{d}/petal.fold", "--sequence", "both"], "glTF only"),
    ([], "give -o"),
])
def test_bad_export_requests_exit_2_in_one_line_writing_nothing(tmp_path, capsys, args, message):
    code = main(["export", str(PETAL), *[a.format(d=tmp_path) for a in args]])
    err = capsys.readouterr().err.strip()
    assert code == 2 and message in err and len(err.splitlines()) == 1
    assert not list(tmp_path.iterdir())


def test_save_scene_from_the_cli_applies_overrides(tmp_path):
    out = tmp_path / "saved.yaml"
    assert main(["export", str(PETAL), "--solver", "projection", "--iterations", "7", "--save-scene", str(out)]) == 0
    saved = oa.load_scene(out)
    assert (saved.correction.solver, saved.correction.iterations) == ("projection", 7)
    _assert_same_scene(saved, replace(oa.load_scene(PETAL)).with_correction(solver="projection", iterations=7))


def _assert_same_scene(a, b) -> None:
    np.testing.assert_array_equal(a.pattern.vertices, b.pattern.vertices)
    assert a.pattern.faces == b.pattern.faces and a.pattern.assignments == b.pattern.assignments
    assert (a.name, a.animation, a.correction, a.keyframes) == (b.name, b.animation, b.correction, b.keyframes)
    assert len(a.effects) == len(b.effects)
    for x, y in zip(a.effects, b.effects):
        assert x.kind == y.kind and x.params.keys() == y.params.keys()
        for k in x.params:
            np.testing.assert_allclose(x.params[k], y.params[k], rtol=1e-15)


def _generated_scenes():
    quarter = FacePose(quaternion=(0.0, 0.0, np.sin(np.pi / 8), np.cos(np.pi / 8)), position=(0.75, 0.5, 0.1))
    valley = valley_scene(90.0, inbetweens=4)
    posed = replace(valley, keyframes=valley.keyframes + (
        KeyframeSpec(name="turned", faces={1: quarter}, root=1, interpolation="nlerp", inbetweens=3),),
        effects=(Effect("gravity", {"acceleration": 2.5, "direction": (0.0, 0.6, -0.8),
                                    "vector": (0.0, 1.5, -2.0)}),)).with_correction(solver="explicit")  # gravity: dynamics
    tuned = posed.with_correction(solver="explicit", iterations=50, until_gap=1e-5, max_iterations=50, dt=1e-3, carry=False)
    return {"valley posed": posed, "until gap": tuned, "miura": miura_scene(3, 2), "grid": grid_scene(2, 2)}


@pytest.mark.parametrize("scene_path", shipped_scenes(), ids=lambda p: p.stem)
def test_every_shipped_scene_round_trips_through_yaml(scene_path, tmp_path):
    scene = oa.load_scene(scene_path)
    _assert_same_scene(oa.load_scene(scene.to_yaml(tmp_path / "scene.yaml")), scene)


@pytest.mark.parametrize("name", list(_generated_scenes()))
def test_generated_scenes_round_trip_through_yaml(name, tmp_path):
    scene = _generated_scenes()[name]
    _assert_same_scene(oa.load_scene(scene.to_yaml(tmp_path / "scene.yaml")), scene)


_EXAMPLES = next((p / "shared" / "examples" for p in (KEYFRAMES.parent.parent, KEYFRAMES.parents[2])
                  if (p / "shared" / "examples").is_dir()), None)


@pytest.mark.skipif(_EXAMPLES is None, reason="shared/examples not present")
@pytest.mark.parametrize("name", ["origami-simulator/birdBase.svg", "fold-spec/box.fold",
                                  "origami-simulator/BoxPleatPyramid.fold"])
def test_imported_scenes_save_as_scene_files_that_load_back_equal(name, tmp_path):
    out = tmp_path / "imported.yaml"
    assert main(["export", str(_EXAMPLES / name), "--save-scene", str(out)]) == 0
    _assert_same_scene(oa.load_scene(out), oa.load_scene(_EXAMPLES / name))
