"""Export a run to the tools people already use: glTF/GLB animation, FOLD (multi-frame), OBJ/STL.

    import origami_anim as oa
    from origami_anim.export import export_fold, export_gltf, export_mesh
    run = oa.run(oa.load_scene("keyframes/petal_fold.yaml"))
    export_gltf(run, "petal.glb")            # one node per face, animated at the scene's fps
    export_fold(run, "petal.fold")           # crease pattern + one folded-form frame per frame
    export_mesh(run, "petal.obj", frame=60)  # one frame as a mesh (.stl, .ply, .off likewise)
"""
from origami_anim.export.fold import export_fold
from origami_anim.export.gltf import export_gltf
from origami_anim.export.mesh import export_mesh

__all__ = ["export_fold", "export_gltf", "export_mesh"]
