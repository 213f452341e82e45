"""The crease pattern: immutable 2D geometry and everything derived from it once.

A `CreasePattern` is the static model (MuJoCo's MjModel): vertices in the sheet's plane, convex
counter-clockwise faces, and the crease assignments. Poses (the state) live in `poses.Poses`.

Corners are the flat list of (face, vertex) incidences, face by face in each face's vertex order:
corner c belongs to face `face_of_corner[c]` and is a copy of vertex `vertex_of_corner[c]`. Every
per-corner array in the package uses this order, so one corner array of shape (N, C, 3) holds the
world positions of all copies of all vertices for N frames.

Derived arrays are computed lazily and cached (as trimesh does) and never per frame: topology
tables as read-only cached properties here, a solver's own tables through `pattern.cached(key,
build)`, so every derived table lives in one place and the pattern stays immutable to its users.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any, Callable, Hashable, Mapping

import numpy as np

if TYPE_CHECKING:  # scipy loads on first use of a sparse table, not with the pattern
    from scipy import sparse

ASSIGNMENTS = ("M", "V", "F", "U", "B", "C")
"""FOLD edge assignments: mountain, valley, flat (facet), unassigned, boundary, cut."""


from origami_anim.errors import PatternError  # noqa: E402  (one hierarchy: errors.py)


def crease_key(i: int, j: int) -> tuple[int, int]:
    """The canonical key of the crease between vertices i and j (smaller index first)."""
    return (i, j) if i < j else (j, i)


def crease_name(i: int, j: int) -> str:
    a, b = crease_key(i, j)
    return f"{a}-{b}"


def face_sides(faces) -> set[tuple[int, int]]:
    """The crease keys of every side of every face (vertex-index lists, in order around each face)."""
    return {crease_key(a, b) for f in faces for a, b in zip(f, f[1:] + f[:1])}


def pairs_within_groups(order: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Every pair (i < j by position) inside each group of `order`, groups of `counts` items in turn, (P, 2).

    One loop step per distinct group size (a handful per pattern), each a whole-array step.
    """
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    pairs = []
    for n in np.unique(counts[counts > 1]):
        group = np.flatnonzero(counts == n)
        i, j = np.triu_indices(n, k=1)
        base = order[starts[group][:, None] + np.arange(n)]  # (G, n) items per group
        pairs.append(np.stack([base[:, i].ravel(), base[:, j].ravel()], axis=1))
    if not pairs:
        return np.zeros((0, 2), dtype=np.int64)
    return np.concatenate(pairs)


def _frozen(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class CreasePattern:
    """Vertices (V, 2), faces (CCW vertex-index tuples) and crease assignments ("i-j" -> M/V/F/U)."""

    vertices: np.ndarray
    faces: tuple[tuple[int, ...], ...]
    assignments: Mapping[tuple[int, int], str] = field(default_factory=dict)
    name: str = "pattern"

    def __post_init__(self):
        verts = np.array(self.vertices, dtype=float)
        if verts.ndim != 2 or verts.shape[1] != 2 or len(verts) < 3:
            raise PatternError("vertices", f"expected a list of at least 3 [x, y] points, got shape {verts.shape}")
        if not np.isfinite(verts).all():
            raise PatternError("vertices", "coordinates must be finite numbers (found NaN or infinity)")
        faces = tuple(tuple(int(v) for v in f) for f in self.faces)
        if not faces:
            raise PatternError("faces", "a pattern needs at least one face")
        for k, f in enumerate(faces):
            if len(f) < 3:
                raise PatternError(f"faces[{k}]", f"a face needs at least 3 vertices, got {len(f)}")
            if min(f) < 0 or max(f) >= len(verts):
                raise PatternError(f"faces[{k}]", f"vertex index out of range 0..{len(verts) - 1}")
            if len(set(f)) != len(f):
                raise PatternError(f"faces[{k}]", "a face lists the same vertex twice")
        assignments = {crease_key(*k): str(v).upper() for k, v in dict(self.assignments).items()}
        for key, value in assignments.items():
            if value not in ASSIGNMENTS:
                raise PatternError(f"assignments[{crease_name(*key)}]", f"{value!r} is not one of {', '.join(ASSIGNMENTS)}")
        object.__setattr__(self, "vertices", _frozen(verts))
        object.__setattr__(self, "faces", faces)
        object.__setattr__(self, "assignments", assignments)

    def __getstate__(self) -> dict:
        """Pickled (to send to workers) as its defining fields: derived tables are rebuilt where used."""
        return {"vertices": self.vertices, "faces": self.faces, "assignments": self.assignments, "name": self.name}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self.vertices.setflags(write=False)

    # ----------------------------------------------------------------- sizes
    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    @property
    def n_faces(self) -> int:
        return len(self.faces)

    @property
    def n_corners(self) -> int:
        return int(self.corner_offsets[-1])

    @cached_property
    def face_sizes(self) -> np.ndarray:
        return _frozen(np.array([len(f) for f in self.faces], dtype=np.int64))

    @cached_property
    def corner_offsets(self) -> np.ndarray:
        """corner_offsets[f]:corner_offsets[f + 1] are the corners of face f."""
        return _frozen(np.concatenate([[0], np.cumsum(self.face_sizes)]))

    # --------------------------------------------------------------- corners
    @cached_property
    def vertex_of_corner(self) -> np.ndarray:
        return _frozen(np.fromiter((v for f in self.faces for v in f), dtype=np.int64, count=int(self.face_sizes.sum())))

    @cached_property
    def face_of_corner(self) -> np.ndarray:
        return _frozen(np.repeat(np.arange(self.n_faces), self.face_sizes))

    @cached_property
    def next_corner(self) -> np.ndarray:
        """The corner after each corner around its face (counter-clockwise)."""
        c = np.arange(self.n_corners)
        start = self.corner_offsets[self.face_of_corner]
        return _frozen(start + (c - start + 1) % self.face_sizes[self.face_of_corner])

    @cached_property
    def previous_corner(self) -> np.ndarray:
        """The corner before each corner around its face."""
        prev = np.empty(self.n_corners, dtype=np.int64)
        prev[self.next_corner] = np.arange(self.n_corners)
        return _frozen(prev)

    @cached_property
    def padded_face_corners(self) -> tuple[np.ndarray, np.ndarray]:
        """Every face's corners as a (F, S) table, S the largest face size, padded with the face's
        first corner (which changes no max and no Newell sum); and the (F, S) mask of real slots."""
        size = self.face_sizes
        slot = np.arange(size.max())
        real = slot < size[:, None]
        return _frozen(self.corner_offsets[:-1, None] + np.where(real, slot, 0)), _frozen(real)

    @cached_property
    def face_corner_pairs(self) -> np.ndarray:
        """Every pair of corners of the same face (its edges and all diagonals), (S, 2)."""
        return _frozen(pairs_within_groups(np.arange(self.n_corners), self.face_sizes))  # faces are contiguous runs

    @cached_property
    def face_corner_pair_lengths(self) -> np.ndarray:
        """Crease-pattern distance between the two corners of every face corner pair, (S,)."""
        i, j = self.face_corner_pairs.T
        return _frozen(np.linalg.norm(self.corner_xy[j] - self.corner_xy[i], axis=1))

    @cached_property
    def corner_xy(self) -> np.ndarray:
        """Crease-pattern coordinates of every corner, (C, 2)."""
        return _frozen(self.vertices[self.vertex_of_corner])

    # ------------------------------------------------------ areas, centroids
    @cached_property
    def _fan(self) -> tuple[np.ndarray, np.ndarray]:
        """Signed area and area-weighted centroid of each corner's shoelace term."""
        p, q = self.corner_xy, self.corner_xy[self.next_corner]
        cross = p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0]
        return cross, cross[:, None] * (p + q)

    @cached_property
    def signed_areas(self) -> np.ndarray:
        cross, _ = self._fan
        return _frozen(0.5 * np.bincount(self.face_of_corner, cross, minlength=self.n_faces))

    @cached_property
    def areas(self) -> np.ndarray:
        return _frozen(np.abs(self.signed_areas))

    @cached_property
    def centroids(self) -> np.ndarray:
        """Area centroids of the faces in crease-pattern coordinates, (F, 2)."""
        _, weighted = self._fan
        sums = np.stack([np.bincount(self.face_of_corner, weighted[:, k], minlength=self.n_faces) for k in (0, 1)], axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            return _frozen(sums / (6.0 * self.signed_areas[:, None]))

    @cached_property
    def corner_local(self) -> np.ndarray:
        """Each corner relative to its face's centroid, in the face's own frame (z = 0), (C, 3)."""
        local = np.zeros((self.n_corners, 3))
        local[:, :2] = self.corner_xy - self.centroids[self.face_of_corner]
        return _frozen(local)

    @cached_property
    def total_area(self) -> float:
        return float(self.areas.sum())

    @cached_property
    def masses(self) -> np.ndarray:
        """Face masses: proportional to area, total mass 1 (the paper's setting)."""
        return _frozen(self.areas / self.total_area)

    @cached_property
    def inertia_body(self) -> np.ndarray:
        """Inertia tensor of each face about its centroid in its own frame, for its mass, (F, 3, 3).

        A planar lamina has Ixx = m<y^2>, Iyy = m<x^2>, Ixy = -m<xy> and Izz = Ixx + Iyy: the
        in-plane moments are smaller than the polar one, so a scalar inertia would be wrong.
        """
        p = self.corner_local[:, :2]
        q = self.corner_local[self.next_corner, :2]
        cross = p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0]
        # Second moments of a polygon about its centroid (triangle-fan form, exact).
        sxx = cross * (p[:, 0] ** 2 + p[:, 0] * q[:, 0] + q[:, 0] ** 2) / 12.0
        syy = cross * (p[:, 1] ** 2 + p[:, 1] * q[:, 1] + q[:, 1] ** 2) / 12.0
        sxy = cross * (2 * p[:, 0] * p[:, 1] + p[:, 0] * q[:, 1] + q[:, 0] * p[:, 1] + 2 * q[:, 0] * q[:, 1]) / 24.0
        f, n = self.face_of_corner, self.n_faces
        ixx = np.bincount(f, syy, minlength=n)  # integral of y^2 dA
        iyy = np.bincount(f, sxx, minlength=n)
        ixy = np.bincount(f, sxy, minlength=n)
        with np.errstate(divide="ignore", invalid="ignore"):
            density = self.masses / self.signed_areas
        tensor = np.zeros((n, 3, 3))
        tensor[:, 0, 0] = ixx * density
        tensor[:, 1, 1] = iyy * density
        tensor[:, 0, 1] = tensor[:, 1, 0] = -ixy * density
        tensor[:, 2, 2] = tensor[:, 0, 0] + tensor[:, 1, 1]
        return _frozen(tensor)

    @cached_property
    def inertia_body_inverse(self) -> np.ndarray:
        """Inverse of each face's body inertia tensor, (F, 3, 3): once, not per frame."""
        return _frozen(np.linalg.inv(self.inertia_body))

    @cached_property
    def sheet_size(self) -> float:
        """Diagonal of the pattern's bounding box: the length scale for tolerances."""
        return float(np.linalg.norm(np.ptp(self.vertices, axis=0)))

    # ----------------------------------------------------------------- edges
    @cached_property
    def _corner_edge_ends(self) -> tuple[np.ndarray, np.ndarray]:
        """The vertex at each corner and at the next corner: the directed side a -> b it starts."""
        return self.vertex_of_corner, self.vertex_of_corner[self.next_corner]

    @cached_property
    def _edge_table(self):
        a, b = self._corner_edge_ends
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        keys = lo * self.n_vertices + hi
        unique, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
        return unique, inverse, counts

    @cached_property
    def edges(self) -> np.ndarray:
        """All edges as sorted vertex pairs, (E, 2)."""
        unique, _, _ = self._edge_table
        return _frozen(np.stack([unique // self.n_vertices, unique % self.n_vertices], axis=1))

    @cached_property
    def edge_of_corner(self) -> np.ndarray:
        """The edge from each corner to the next corner of its face."""
        return _frozen(self._edge_table[1])

    @cached_property
    def edge_face_count(self) -> np.ndarray:
        return _frozen(self._edge_table[2])

    @cached_property
    def crease_edges(self) -> np.ndarray:
        """Indices into `edges` of the creases: edges run once each way by two faces.

        Two counter-clockwise faces that share an edge run it in opposite directions; an edge
        two faces run the same way (one of them clockwise) is not a crease (validation says so).
        """
        a, b = self._corner_edge_ends
        forward = np.bincount(self.edge_of_corner[a < b], minlength=len(self.edges))
        backward = np.bincount(self.edge_of_corner[a > b], minlength=len(self.edges))
        return _frozen(np.flatnonzero((forward == 1) & (backward == 1)))

    @cached_property
    def creases(self) -> np.ndarray:
        """Crease vertex pairs (i < j), (K, 2)."""
        return _frozen(self.edges[self.crease_edges])

    @property
    def n_creases(self) -> int:
        return len(self.crease_edges)

    @cached_property
    def crease_names(self) -> tuple[str, ...]:
        return tuple(f"{i}-{j}" for i, j in self.creases)

    @cached_property
    def crease_index(self) -> dict[str, int]:
        return {name: k for k, name in enumerate(self.crease_names)}

    @cached_property
    def crease_faces(self) -> np.ndarray:
        """(K, 2): the face on the left of the directed crease i -> j (i < j), then the one on its right.

        A face is counter-clockwise, so it holds its own edges' directed form i -> j on its left.
        """
        return _frozen(self.face_of_corner[self.crease_corners[:, :, 0]])

    @cached_property
    def crease_of_corner(self) -> np.ndarray:
        """The crease along the side from each corner to the next one, -1 on the sheet's outline, (C,)."""
        edge_to_crease = np.full(len(self.edges), -1)
        edge_to_crease[self.crease_edges] = np.arange(self.n_creases)
        return _frozen(edge_to_crease[self.edge_of_corner])

    @cached_property
    def crease_corners(self) -> np.ndarray:
        """(K, 2, 2) corner indices: [side (left, right), end (i, j)] of every crease i -> j."""
        a, b = self._corner_edge_ends
        k = self.crease_of_corner
        c = np.arange(self.n_corners)
        out = np.full((self.n_creases, 2, 2), -1)
        forward = (k >= 0) & (a < b)  # the left face runs i -> j: this corner is i, the next is j
        out[k[forward], 0, 0] = c[forward]
        out[k[forward], 0, 1] = self.next_corner[forward]
        backward = (k >= 0) & (a > b)  # the right face runs j -> i: this corner is j, the next is i
        out[k[backward], 1, 1] = c[backward]
        out[k[backward], 1, 0] = self.next_corner[backward]
        return _frozen(out)

    @cached_property
    def crease_assignment(self) -> tuple[str, ...]:
        return tuple(self.assignments.get((int(i), int(j)), "U") for i, j in self.creases)

    @cached_property
    def boundary_edges(self) -> np.ndarray:
        return _frozen(self.edges[self.edge_face_count == 1])

    # ---------------------------------------------------- copies of vertices
    @cached_property
    def copy_count(self) -> np.ndarray:
        """How many corners (face copies) each vertex has, (V,)."""
        return _frozen(np.bincount(self.vertex_of_corner, minlength=self.n_vertices))

    @cached_property
    def own_copy_weight(self) -> np.ndarray:
        """Each corner's own weight in its vertex's mean, 1 - 1/copies, (C,)."""
        return _frozen(1.0 - 1.0 / self.copy_count[self.vertex_of_corner])

    @cached_property
    def corner_to_vertex(self) -> sparse.csr_matrix:
        """Sparse (V, C) incidence: row v sums the corners that are copies of v."""
        from scipy import sparse

        c = self.n_corners
        return sparse.csr_matrix((np.ones(c), (self.vertex_of_corner, np.arange(c))), shape=(self.n_vertices, c))

    @cached_property
    def corner_to_face(self) -> sparse.csr_matrix:
        """Sparse (F, C) incidence: row f sums the corners of face f."""
        from scipy import sparse

        c = self.n_corners
        return sparse.csr_matrix((np.ones(c), (self.face_of_corner, np.arange(c))), shape=(self.n_faces, c))

    @cached_property
    def copy_pairs(self) -> np.ndarray:
        """Every pair of corners that are copies of the same vertex, (P, 2); gaps are measured on these."""
        order = np.argsort(self.vertex_of_corner, kind="stable")
        return _frozen(pairs_within_groups(order, self.copy_count))

    # ------------------------------------------------------------- triangles
    @cached_property
    def triangles(self) -> np.ndarray:
        """Fan triangulation of every face as corner indices, (T, 3)."""
        first = self.corner_offsets[self.face_of_corner]
        c = np.arange(self.n_corners)
        local = c - first
        keep = (local >= 1) & (local <= self.face_sizes[self.face_of_corner] - 2)
        return _frozen(np.stack([first[keep], c[keep], c[keep] + 1], axis=1))

    @cached_property
    def triangle_face(self) -> np.ndarray:
        return _frozen(self.face_of_corner[self.triangles[:, 0]])

    # -------------------------------------------------- adjacency and trees
    @cached_property
    def face_adjacency(self) -> sparse.csr_matrix:
        """Sparse (F, F) adjacency across creases; entry = crease index + 1."""
        from scipy import sparse

        left, right = self.crease_faces.T
        k = np.arange(self.n_creases) + 1
        rows = np.concatenate([left, right])
        cols = np.concatenate([right, left])
        return sparse.csr_matrix((np.concatenate([k, k]), (rows, cols)), shape=(self.n_faces, self.n_faces))

    def spanning_tree(self, root: int = 0) -> "SpanningTree":
        """Breadth-first spanning tree of faces from `root` (cached per root)."""
        return self.cached(("spanning_tree", root), lambda pattern: SpanningTree.build(pattern, root))

    # ------------------------------------------------------ solvers' tables
    @cached_property
    def _solver_tables(self) -> dict:
        return {}

    def cached(self, key: Hashable, build: Callable[["CreasePattern"], Any]) -> Any:
        """The table `build(self)` under `key`, built on first use and kept with the pattern.

        For tables that belong to one solver or measure (not to the pattern's topology, which has
        its own properties above). Keys are tuples led by the owner's name, e.g.
        ("kinematic", root). Build read-only arrays: every caller shares them.
        """
        tables = self._solver_tables
        if key not in tables:
            tables[key] = build(self)
        return tables[key]


@dataclass(frozen=True, eq=False)
class SpanningTree:
    """Faces in breadth-first order from a root, with the crease that joins each to its parent."""

    root: int
    order: np.ndarray  # faces, breadth-first (root first)
    parent: np.ndarray  # (F,) parent face, -1 for the root and unreached faces
    crease: np.ndarray  # (F,) crease joining face to parent, -1 for the root
    depth: np.ndarray  # (F,) tree depth, -1 if unreached
    levels: tuple[np.ndarray, ...]  # faces at depth 1, 2, ...: each level placed in one array step

    @staticmethod
    def build(pattern: CreasePattern, root: int) -> "SpanningTree":
        n = pattern.n_faces
        adj = pattern.face_adjacency
        parent = np.full(n, -1)
        crease = np.full(n, -1)
        depth = np.full(n, -1)
        depth[root] = 0
        order = [root]
        queue = deque([root])
        while queue:  # once per pattern, cached: not a hot path
            f = queue.popleft()
            lo, hi = adj.indptr[f], adj.indptr[f + 1]
            for g, k in sorted(zip(adj.indices[lo:hi], adj.data[lo:hi])):
                if depth[g] < 0:
                    depth[g] = depth[f] + 1
                    parent[g] = f
                    crease[g] = k - 1
                    order.append(g)
                    queue.append(g)
        order = np.array(order)
        levels = tuple(order[depth[order] == d] for d in range(1, int(depth.max()) + 1))
        for a in (order, parent, crease, depth):
            a.setflags(write=False)
        return SpanningTree(root, order, parent, crease, depth, levels)

    @property
    def tree_creases(self) -> np.ndarray:
        return self.crease[self.crease >= 0]
