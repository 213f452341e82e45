"""Broad phase over a sheet's faces: a box hierarchy built once per topology, refit every frame.

The faces of one crease pattern keep their neighbours whatever the fold does, and frames of one
sequence move little, so the hierarchy is built once, on the flat sheet (`face_tree`: faces split
at the median of their flat centroids along the longer side, down to `LEAF_FACES` a leaf, cached
on the pattern), and every frame only refits its boxes bottom-up from the faces' boxes (`refit`,
linear) and walks it against itself (`next_pairs`, `overlapping_pairs`): two nodes are opened
only where their boxes meet, so the cost grows with the faces and the pairs found, never with all
pairs. Neighbouring patches of a connected sheet always meet, so the walk would open every pair
of neighbouring nodes down to the leaves; instead two distinct nodes of at most `CUT_FACES` faces
each are closed there: only the faces of each that meet the box the two have in common (about
those along their seam) are tested pair by pair. `box_pairs` is the whole of it for one frame
from Python.

A parent's box is the exact union (min, max) of its children's, and two faces' boxes that meet
do so inside their nodes' common box, so every pair of face boxes that meet is found: the pairs
are exactly those of `all_box_pairs` (every pair, tested), in another order. Boxes are (F, 3)
`lo` and `hi` arrays; two meet when lo_a <= hi_b and lo_b <= hi_a on every axis (raise `hi` by a
tolerance to find boxes within it). Compiled (numba); `refit` and `next_pairs` can be called
from other compiled code (`penetration` does), once a frame:
numba counts references to the arrays passed to a call it does not inline and to an array a
loop replaces, so the loops here replace none and call only tests small enough to be inlined.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numba import njit

from origami_anim.model.pattern import CreasePattern


LEAF_FACES = 4
"""Faces at most in a leaf: a leaf's faces are tested against each other pair by pair, which
costs less than walking the last levels of the hierarchy."""

CUT_FACES = 32
"""Two distinct nodes of at most this many faces each are not opened further: the faces of each
that meet their common box are tested pair by pair (`next_pairs`)."""


@dataclass(frozen=True, eq=False)
class FaceTree:
    """A binary hierarchy over the faces, nodes in pre-order (every child after its parent). A
    node holds the faces order[first[node]:last[node]]; a leaf has no children (left = -1), and
    an inner node's children are left[node] and left[node] + 1."""

    left: np.ndarray  # (M,) int64: first child, -1 at a leaf
    first: np.ndarray  # (M,) int64
    last: np.ndarray  # (M,) int64
    order: np.ndarray  # (F,) int64: the faces, each leaf's consecutive

    @property
    def n_nodes(self) -> int:
        return len(self.left)

    def node_boxes(self) -> tuple[np.ndarray, np.ndarray]:
        """Fresh arrays for `refit` to fill: the nodes' boxes (6, M) and the faces' (6, F)."""
        return np.empty((6, self.n_nodes)), np.empty((6, len(self.order)))

    def tables(self):
        return self.left, self.first, self.last, self.order

    @functools.cached_property
    def _walk_sizes(self) -> tuple[int, int]:
        return int(_stack_rows(self.left)), int((self.last - self.first)[self.left < 0].max(initial=1))

    def walk_sizes(self) -> tuple[int, int]:
        """The rows the walk's stack needs and the largest leaf's faces (made once)."""
        return self._walk_sizes


def face_tree(pattern: CreasePattern, leaf_faces: int | None = None) -> FaceTree:
    """The pattern's hierarchy (built on first use and kept with the pattern)."""
    leaf = LEAF_FACES if leaf_faces is None else leaf_faces
    return pattern.cached(("broad phase", "face tree", leaf), lambda p: _build(p, leaf))


def _build(pattern: CreasePattern, leaf_faces: int) -> FaceTree:
    return FaceTree(*_median_split_tree(np.ascontiguousarray(pattern.centroids, dtype=float), max(1, leaf_faces)))


@njit(cache=True)
def _median_split_tree(centroids, leaf_faces):
    """Split the faces at the median of their centroids along the longer side of their extent,
    recursively, down to at most `leaf_faces` a leaf; nodes numbered in pre-order."""
    n = len(centroids)
    order = np.arange(n)
    m = max(2 * n - 1, 1)
    left, first, last = np.full(m, -1, dtype=np.int64), np.zeros(m, dtype=np.int64), np.zeros(m, dtype=np.int64)
    starts, ends, nodes = np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64), np.empty(m, dtype=np.int64)
    starts[0], ends[0], nodes[0] = 0, n, 0
    top, made = 1, 1
    while top:
        top -= 1
        s, e, node = starts[top], ends[top], nodes[top]
        first[node], last[node] = s, e
        if e - s <= leaf_faces:
            continue
        part = order[s:e]
        span_x = centroids[part, 0].max() - centroids[part, 0].min()
        span_y = centroids[part, 1].max() - centroids[part, 1].min()
        axis = 0 if span_x >= span_y else 1
        order[s:e] = part[np.argsort(centroids[part, axis], kind="mergesort")]
        mid = (s + e) // 2
        left[node] = made
        # the second child is pushed first so the first is split next: pre-order numbering
        starts[top], ends[top], nodes[top] = mid, e, made + 1
        starts[top + 1], ends[top + 1], nodes[top + 1] = s, mid, made
        top += 2
        made += 2
    return left[:made].copy(), first[:made].copy(), last[:made].copy(), order


@njit(cache=True)
def refit(left, first, last, order, lo, hi, boxes, face_boxes):
    """Every node's box (6, M: lo x, y, z, hi x, y, z) and the faces' boxes in the tree's order
    (6, F), from the faces' boxes lo, hi (F, 3): children are numbered after their parent. Laid out
    by coordinate, so the walk's tests of one face against a run of faces read each coordinate
    from one contiguous row."""
    for k in range(len(order)):
        f = order[k]
        for i in range(3):
            face_boxes[i, k], face_boxes[3 + i, k] = lo[f, i], hi[f, i]
    for node in range(len(left) - 1, -1, -1):
        a = left[node]
        if a < 0:
            for i in range(6):
                boxes[i, node] = face_boxes[i, first[node]]
            for k in range(first[node] + 1, last[node]):
                for i in range(3):
                    boxes[i, node] = min(boxes[i, node], face_boxes[i, k])
                    boxes[3 + i, node] = max(boxes[3 + i, node], face_boxes[3 + i, k])
        else:
            for i in range(3):
                boxes[i, node] = min(boxes[i, a], boxes[i, a + 1])
                boxes[3 + i, node] = max(boxes[3 + i, a], boxes[3 + i, a + 1])


@njit(cache=True, inline="always")
def _nodes_meet(boxes, a, b):
    return ((boxes[0, a] <= boxes[3, b]) & (boxes[0, b] <= boxes[3, a]) & (boxes[1, a] <= boxes[4, b])
            & (boxes[1, b] <= boxes[4, a]) & (boxes[2, a] <= boxes[5, b]) & (boxes[2, b] <= boxes[5, a]))


@njit(cache=True)
def _meet(lo, hi, a, b):
    for i in range(3):
        if lo[a, i] > hi[b, i] or lo[b, i] > hi[a, i]:
            return False
    return True


def walk_buffers(tree: FaceTree, cut_faces: int | None = None):
    """Fresh working arrays for `next_pairs` (its stack, the pair buffer: rows enough for the
    largest single node pair's and a frame's usual pairs, two scratch lists) and the cut size."""
    cut = CUT_FACES if cut_faces is None else max(1, cut_faces)
    stack_rows, largest_leaf = tree.walk_sizes()
    largest = max(cut, largest_leaf)
    stack = np.empty((stack_rows, 2), dtype=np.int64)
    pairs = np.empty((max(4 * len(tree.order), 16, largest * largest), 2), dtype=np.int64)
    return stack, pairs, np.empty(largest, dtype=np.int64), np.empty(largest, dtype=np.int64), cut


@njit(cache=True)
def overlapping_pairs(left, first, last, order, boxes, face_boxes, stack, pairs, scratch_a, scratch_b, cut):
    """(P, 2) face pairs (a < b) whose boxes meet, each once, in no particular order: the hierarchy
    (`refit` to the faces' boxes) walked against itself (`next_pairs`), into `pairs` (made larger
    when the walk needs more room)."""
    k, top = 0, 1
    stack[0, 0], stack[0, 1] = 0, 0
    while True:
        top, k = next_pairs(left, first, last, boxes, face_boxes, stack, top, pairs, k, scratch_a, scratch_b, cut)
        if not top:
            break
        pairs = _grown(pairs, k)
    for p in range(k):  # positions in the tree's order to faces, the smaller first
        fa, fb = order[pairs[p, 0]], order[pairs[p, 1]]
        pairs[p, 0], pairs[p, 1] = min(fa, fb), max(fa, fb)
    return pairs[:k]


@njit(cache=True)
def _grown(pairs, k):
    """`pairs` with its first k rows in twice the rows."""
    bigger = np.empty((2 * len(pairs), 2), dtype=np.int64)
    bigger[:k] = pairs[:k]
    return bigger


@njit(cache=True)
def _stack_rows(left):
    """Enough room for the walk's stack: each step opens one node of a pair one level down and
    leaves at most two pairs waiting, so it holds at most 2 pairs a level of either node, and 3."""
    depth = np.zeros(len(left), dtype=np.int64)
    for node in range(len(left)):  # a parent comes before its children
        if left[node] >= 0:
            depth[left[node]] = depth[left[node] + 1] = depth[node] + 1
    return 4 * (depth.max() + 1) + 3


@njit(cache=True)
def next_pairs(left, first, last, boxes, face_boxes, stack, top, pairs, k, scratch_a, scratch_b, cut):
    """Walk on from the node pairs on `stack` (top of them; start with (0, 0), top = 1), writing
    the pairs of faces whose boxes meet into `pairs` from row k, as positions in the tree's order
    (i, j), until the walk is done or `pairs` may not hold the next node pair's: returns (top, k),
    top = 0 when done. The caller makes room (or takes the pairs) and calls again.

    A node against itself is opened down to its leaves, whose faces are tested pair by pair. Two
    distinct nodes are opened (the larger first) until both hold at most `cut` faces (or neither
    can be opened); then only the faces of each that meet the box the two nodes' boxes have in
    common can meet a face of the other (two boxes that meet do so inside it), so those of each are
    listed first (`scratch_a`, `scratch_b`) and only they are tested pair by pair: of two adjacent
    patches of a sheet, about the faces along their seam. The tests are written without a branch
    (a pair's row is written, and kept by counting it), as a branch per test would be mispredicted
    about half the time. No array is made or replaced here: a loop that replaces one pays numba's
    reference counting at every step."""
    while top:
        a, b = stack[top - 1, 0], stack[top - 1, 1]
        leaf_a, leaf_b = left[a] < 0, left[b] < 0
        size_a, size_b = last[a] - first[a], last[b] - first[b]
        if a == b:
            if leaf_a:
                if len(pairs) - k < size_a * size_a:
                    return top, k
                top -= 1
                k = _leaf_against_itself(first[a], last[a], face_boxes, pairs, k)
                continue
            top -= 1
            c = left[a]
            stack[top, 0], stack[top, 1] = c, c
            stack[top + 1, 0], stack[top + 1, 1] = c + 1, c + 1
            top += 2
            if _nodes_meet(boxes, c, c + 1):
                stack[top, 0], stack[top, 1] = c, c + 1
                top += 1
            continue
        if (size_a <= cut and size_b <= cut) or (leaf_a and leaf_b):
            if len(pairs) - k < size_a * size_b:
                return top, k
            top -= 1
            k = _seam_pairs(first[a], last[a], first[b], last[b], a, b, boxes, face_boxes, pairs, k,
                            scratch_a, scratch_b)
            continue
        top -= 1
        if leaf_b or (not leaf_a and size_a >= size_b):  # open the larger node
            c, other = left[a], b
        else:
            c, other = left[b], a
        if _nodes_meet(boxes, c, other):
            stack[top, 0], stack[top, 1] = c, other
            top += 1
        if _nodes_meet(boxes, c + 1, other):
            stack[top, 0], stack[top, 1] = c + 1, other
            top += 1
    return top, k


@njit(cache=True, inline="always")  # inlined: a call would count references to its arrays
def _leaf_against_itself(start, end, face_boxes, pairs, k):
    for i in range(start, end):
        # face i's box in numbers: the stores below could alias it, so it would be read again each time
        lx, ly, lz, hx, hy, hz = (face_boxes[0, i], face_boxes[1, i], face_boxes[2, i], face_boxes[3, i],
                                  face_boxes[4, i], face_boxes[5, i])
        for j in range(i + 1, end):
            pairs[k, 0], pairs[k, 1] = i, j
            k += ((lx <= face_boxes[3, j]) & (face_boxes[0, j] <= hx) & (ly <= face_boxes[4, j])
                  & (face_boxes[1, j] <= hy) & (lz <= face_boxes[5, j]) & (face_boxes[2, j] <= hz))
    return k


@njit(cache=True, inline="always")
def _seam_pairs(start_a, end_a, start_b, end_b, a, b, boxes, face_boxes, pairs, k, scratch_a, scratch_b):
    """The pairs of faces of nodes a and b (positions start:end of each) whose boxes meet, testing
    pair by pair only the faces that meet the two nodes' common box."""
    x0, y0, z0 = max(boxes[0, a], boxes[0, b]), max(boxes[1, a], boxes[1, b]), max(boxes[2, a], boxes[2, b])
    x1, y1, z1 = min(boxes[3, a], boxes[3, b]), min(boxes[4, a], boxes[4, b]), min(boxes[5, a], boxes[5, b])
    n_a = _faces_in_box(start_a, end_a, face_boxes, x0, y0, z0, x1, y1, z1, scratch_a)
    n_b = _faces_in_box(start_b, end_b, face_boxes, x0, y0, z0, x1, y1, z1, scratch_b)
    for p in range(n_a):
        i = scratch_a[p]
        lx, ly, lz, hx, hy, hz = (face_boxes[0, i], face_boxes[1, i], face_boxes[2, i], face_boxes[3, i],
                                  face_boxes[4, i], face_boxes[5, i])
        for q in range(n_b):
            j = scratch_b[q]
            pairs[k, 0], pairs[k, 1] = i, j
            k += ((lx <= face_boxes[3, j]) & (face_boxes[0, j] <= hx) & (ly <= face_boxes[4, j])
                  & (face_boxes[1, j] <= hy) & (lz <= face_boxes[5, j]) & (face_boxes[2, j] <= hz))
    return k


@njit(cache=True, inline="always")
def _faces_in_box(start, end, face_boxes, x0, y0, z0, x1, y1, z1, listed):
    """The positions start:end whose boxes meet the box (x0, y0, z0)-(x1, y1, z1), into `listed`; how many."""
    n = 0
    for i in range(start, end):
        listed[n] = i
        n += ((face_boxes[0, i] <= x1) & (x0 <= face_boxes[3, i]) & (face_boxes[1, i] <= y1)
              & (y0 <= face_boxes[4, i]) & (face_boxes[2, i] <= z1) & (z0 <= face_boxes[5, i]))
    return n


@njit(cache=True)
def all_box_pairs(lo, hi):
    """(P, 2) pairs (a < b) of boxes that meet, every pair tested: the reference and the small case."""
    n = len(lo)
    pairs = np.empty((max(n * (n - 1) // 2, 1), 2), dtype=np.int64)
    k = 0
    for a in range(n):
        for b in range(a + 1, n):
            if _meet(lo, hi, a, b):
                pairs[k, 0], pairs[k, 1] = a, b
                k += 1
    return pairs[:k]


def box_pairs(pattern: CreasePattern, lo: np.ndarray, hi: np.ndarray, leaf_faces: int | None = None,
              cut_faces: int | None = None) -> np.ndarray:
    """(P, 2) face pairs (a < b) whose boxes (F, 3) meet, sorted: the hierarchy's pairs of one frame."""
    tree = face_tree(pattern, leaf_faces)
    lo, hi = np.ascontiguousarray(lo, dtype=float), np.ascontiguousarray(hi, dtype=float)
    boxes, face_boxes = tree.node_boxes()
    refit(*tree.tables(), lo, hi, boxes, face_boxes)
    pairs = overlapping_pairs(*tree.tables(), boxes, face_boxes, *walk_buffers(tree, cut_faces))
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
