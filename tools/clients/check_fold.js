// The FOLD format's reference library reads every frame of a FOLD file (used by tests/test_export_fold.py).
// Per frame (file_frames merged onto their parent where frame_inherit is true) it prints the counts the
// library finds, the edges it derives from the faces, its crease filters, and each edge's length.
const fs = require("fs");
const FOLD = require("fold");
const file = JSON.parse(fs.readFileSync(process.argv[2], "utf8"));
const top = Object.fromEntries(Object.entries(file).filter(([k]) => k !== "file_frames"));
const frames = [top];
for (const frame of file.file_frames || []) {
  const parent = frames[frame.frame_parent ?? 0];
  frames.push(frame.frame_inherit ? { ...parent, ...frame } : frame);
}
const report = frames.map((raw) => {
  const fold = FOLD.convert.deepCopy(raw);
  const derived = FOLD.convert.faces_vertices_to_edges(FOLD.convert.deepCopy({ faces_vertices: fold.faces_vertices }));
  const lengths = fold.edges_vertices.map(([a, b]) => FOLD.geom.dist(fold.vertices_coords[a], fold.vertices_coords[b]));
  const dims = fold.vertices_coords[0].length;
  const normals = dims === 3 ? fold.faces_vertices.map((f) => FOLD.geom.polygonNormal(f.map((v) => fold.vertices_coords[v]))) : [];
  if (dims === 2) FOLD.convert.edges_vertices_to_vertices_vertices_sorted(fold);
  return {
    classes: fold.frame_classes,
    dims,
    vertices: FOLD.filter.numVertices(fold),
    edges: FOLD.filter.numEdges(fold),
    faces: FOLD.filter.numFaces(fold),
    derived_edges: derived.edges_vertices.length,
    mountains: FOLD.filter.mountainEdges(fold).length,
    valleys: FOLD.filter.valleyEdges(fold).length,
    boundary: FOLD.filter.boundaryEdges(fold).length,
    derived_boundary: derived.edges_assignment.filter((a) => a === "B").length,
    fold_angles: fold.edges_foldAngle || null,
    lengths,
    normals_finite: normals.every((n) => n.every(Number.isFinite)),
    sorted_neighbours: dims === 2 ? fold.vertices_vertices.length : null,
  };
});
console.log(JSON.stringify(report));
