"""glTF/GLB export: read back with pygltflib, checked by Khronos' glTF-Validator and by Blender."""
from __future__ import annotations

import numpy as np
import pygltflib
import pytest
import trimesh

import origami_anim as oa
from origami_anim.export.gltf import export_gltf
from origami_anim.export.mesh import export_mesh
from origami_anim.render.style import Style, _srgb

from clients import blender_json, gltf_validator_issues
from conftest import shipped_scenes, valley_scene


@pytest.fixture(scope="module")
def petal_run(petal_scene):
    return oa.run(petal_scene)


def _accessor_array(doc: pygltflib.GLTF2, index: int) -> np.ndarray:
    accessor = doc.accessors[index]
    view = doc.bufferViews[accessor.bufferView]
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[accessor.type]
    blob = doc.binary_blob()
    start = view.byteOffset + accessor.byteOffset
    return np.frombuffer(blob, dtype=np.float32, count=accessor.count * width, offset=start).reshape(accessor.count, width)


def _assert_valid(path) -> None:
    report = gltf_validator_issues(path)
    assert (report["numErrors"], report["numWarnings"]) == (0, 0), report["messages"][:5]


@pytest.mark.parametrize("scene_path", shipped_scenes(), ids=lambda p: p.stem)
def test_every_shipped_scene_exports_a_valid_glb_and_an_obj(scene_path, tmp_path):
    run = oa.run(oa.load_scene(scene_path), with_metrics=False)
    out = export_gltf(run, tmp_path / f"{scene_path.stem}.glb", sequences=("corrected", "raw"))
    _assert_valid(out)
    mesh = trimesh.load(export_mesh(run, tmp_path / f"{scene_path.stem}.obj"), process=False)
    pattern = run.scene.pattern
    assert mesh.vertices.shape == (pattern.n_vertices, 3) and len(mesh.faces) == len(pattern.triangles)


def test_glb_holds_the_run_poses_one_node_per_face(petal_run, tmp_path):
    out = export_gltf(petal_run, tmp_path / "petal.glb", sequences=("corrected", "raw"))
    doc = pygltflib.GLTF2().load(str(out))
    pattern, poses = petal_run.scene.pattern, petal_run.corrected
    assert [n.name for n in doc.nodes[1:]] == [f"face_{f}" for f in range(pattern.n_faces)]
    assert [a.name for a in doc.animations] == ["corrected", "raw"]
    assert doc.asset.extras["fps"] == petal_run.scene.animation.fps
    assert "sheet units" in doc.asset.extras["units"]
    for animation, expected in zip(doc.animations, (poses, petal_run.raw)):
        times = _accessor_array(doc, animation.samplers[0].input)[:, 0]
        np.testing.assert_allclose(times, np.arange(expected.n_frames) / 30, atol=1e-6)
        for channel in animation.channels:
            values = _accessor_array(doc, animation.samplers[channel.sampler].output)
            face = channel.target.node - 1
            if channel.target.path == "translation":
                np.testing.assert_allclose(values, expected.pos[:, face], atol=1e-6)
            else:  # the same rotation, up to the sign a quaternion may take
                dots = np.abs(np.sum(values * expected.rot[:, face], axis=1))
                np.testing.assert_allclose(dots, 1.0, atol=1e-6)


def test_materials_are_the_renderer_colours_and_lines_the_assignment_colours(petal_run, tmp_path):
    doc = pygltflib.GLTF2().load(str(export_gltf(petal_run, tmp_path / "petal.glb")))
    style = Style()
    front, back, lines = doc.materials
    np.testing.assert_allclose(front.pbrMetallicRoughness.baseColorFactor[:3], _srgb(style.front) ** 2.2)
    np.testing.assert_allclose(back.pbrMetallicRoughness.baseColorFactor[:3], _srgb(style.back) ** 2.2)
    assert not front.doubleSided and "KHR_materials_unlit" in lines.extensions
    primitive = doc.meshes[0].primitives[2]
    assert primitive.mode == pygltflib.LINES
    colours = _accessor_array(doc, primitive.attributes.COLOR_0)
    palette = np.array([_srgb(getattr(style, k)) ** 2.2 for k in ("mountain", "valley", "boundary")])
    nearest = np.abs(colours[:, None] - palette[None]).max(axis=2)  # (vertices, palette)
    assert (nearest.min(axis=1) < 1e-6).all()
    assert len(np.unique(nearest.argmin(axis=1))) >= 2  # creases and outline differ


def test_gltf_text_file_is_valid(petal_run, tmp_path):
    _assert_valid(export_gltf(petal_run, tmp_path / "petal.gltf"))


def test_deforming_model_exports_morph_targets_that_replay_its_corners(tmp_path):
    scene = valley_scene(90.0, inbetweens=6, model="spring-mesh", solver="semi-implicit")
    run = oa.run(scene)
    assert run.corrected is None
    out = export_gltf(run, tmp_path / "mesh.glb")
    _assert_valid(out)
    doc = pygltflib.GLTF2().load(str(out))
    pattern, corners = scene.pattern, run.corrected_corners()
    for f in range(pattern.n_faces):
        top = doc.meshes[f].primitives[0]
        base = _accessor_array(doc, top.attributes.POSITION)
        first, n = pattern.corner_offsets[f], pattern.face_sizes[f]
        for k, target in enumerate(top.targets):
            shown = base + _accessor_array(doc, target["POSITION"])  # weights one-hot at frame k
            np.testing.assert_allclose(shown, corners[k, first:first + n], atol=1e-6)


def test_both_sequences_of_a_deforming_model_are_refused(tmp_path):
    run = oa.run(valley_scene(90.0, inbetweens=2, model="spring-mesh", solver="semi-implicit"))
    with pytest.raises(ValueError, match="one sequence"):
        export_gltf(run, tmp_path / "x.glb", sequences=("corrected", "raw"))
    assert not list(tmp_path.iterdir())


def test_blender_imports_the_animation_and_every_face(petal_run, tmp_path):
    out = export_gltf(petal_run, tmp_path / "petal.glb")
    fps = petal_run.scene.animation.fps
    result = blender_json(
        "import bpy, json\n"
        "bpy.ops.wm.read_factory_settings(use_empty=True)\n"
        f"bpy.context.scene.render.fps = {fps}\n"
        f"bpy.ops.import_scene.gltf(filepath={str(out)!r})\n"
        "meshes = [o for o in bpy.data.objects if o.type == 'MESH']\n"
        "ranges = sorted({tuple(a.frame_range) for a in bpy.data.actions})\n"
        "print('RESULT ' + json.dumps({'faces': len(meshes), 'ranges': ranges, "
        "'names': sorted(o.name for o in meshes)}))\n")
    n = petal_run.scene.pattern.n_faces
    assert result["faces"] == n
    assert sorted(result["names"]) == sorted(f"face_{f}" for f in range(n))
    assert result["ranges"] == [[0.0, float(petal_run.scene.n_frames - 1)]]


def test_blender_imports_a_deforming_model_as_shape_keys(tmp_path):
    run = oa.run(valley_scene(90.0, inbetweens=6, model="spring-mesh", solver="semi-implicit"))
    out = export_gltf(run, tmp_path / "mesh.glb")
    result = blender_json(
        "import bpy, json\n"
        "bpy.ops.wm.read_factory_settings(use_empty=True)\n"
        f"bpy.context.scene.render.fps = {run.scene.animation.fps}\n"
        f"bpy.ops.import_scene.gltf(filepath={str(out)!r})\n"
        "meshes = [o for o in bpy.data.objects if o.type == 'MESH']\n"
        "keys = sorted({len(o.data.shape_keys.key_blocks) for o in meshes if o.data.shape_keys})\n"
        "ranges = sorted({tuple(a.frame_range) for a in bpy.data.actions})\n"
        "print('RESULT ' + json.dumps({'faces': len(meshes), 'keys': keys, 'ranges': ranges}))\n")
    n = run.scene.n_frames
    assert result == {"faces": run.scene.pattern.n_faces, "keys": [n + 1], "ranges": [[0.0, float(n - 1)]]}
