"""Export a run to the tools people already use: glTF/GLB animation, FOLD (multi-frame), OBJ/STL."""
