"""Broad phase over a sheet's faces: a box hierarchy built once per topology, refit every frame.

The faces of one crease pattern keep their neighbours whatever the fold does, and frames of one
sequence move little, so the hierarchy is built once, on the flat sheet (`face_tree`: faces split
at the median of their flat centroids along the longer side, down to `LEAF_FACES` a leaf, cached
on the pattern), and every frame only refits its boxes bottom-up from the faces' boxes (`refit`,
linear) and walks it against itself (`overlapping_pairs`): two nodes are opened only where their
boxes meet, so the cost grows with the faces and the pairs found, never with all pairs.
`box_pairs` is the whole of it for one frame from Python.

A parent's box is the exact union (min, max) of its children's, so a pair of leaf boxes that meet
is always found: the pairs are exactly those of `all_box_pairs` (every pair, tested), in another
order. Boxes are (F, 3) `lo` and `hi` arrays; two meet when lo_a <= hi_b and lo_b <= hi_a on every
axis (raise `hi` by a tolerance to find boxes within it). Compiled (numba); `refit` and
`overlapping_pairs` can be called from other compiled code (`penetration` does), once a frame:
numba counts references to the arrays passed to a call it does not inline and to an array a
loop replaces, so the loops here replace none and call only tests small enough to be inlined.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from origami_anim.model.pattern import CreasePattern


LEAF_FACES = 4
"""Faces at most in a leaf: a leaf's faces are tested against each other and another leaf's pair
by pair, which costs less than walking the last levels of the hierarchy."""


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
        """Fresh arrays for `refit` to fill: the nodes' boxes (M, 6) and the faces' (F, 6)."""
        return np.empty((self.n_nodes, 6)), np.empty((len(self.order), 6))

    def tables(self):
        return self.left, self.first, self.last, self.order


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
    """Every node's box (M, 6: lo, hi) and the faces' boxes in the tree's order (F, 6), from the
    faces' boxes lo, hi (F, 3): children are numbered after their parent."""
    for k in range(len(order)):
        f = order[k]
        for i in range(3):
            face_boxes[k, i], face_boxes[k, 3 + i] = lo[f, i], hi[f, i]
    for node in range(len(left) - 1, -1, -1):
        a = left[node]
        if a < 0:
            for i in range(6):
                boxes[node, i] = face_boxes[first[node], i]
            for k in range(first[node] + 1, last[node]):
                for i in range(3):
                    boxes[node, i] = min(boxes[node, i], face_boxes[k, i])
                    boxes[node, 3 + i] = max(boxes[node, 3 + i], face_boxes[k, 3 + i])
        else:
            for i in range(3):
                boxes[node, i] = min(boxes[a, i], boxes[a + 1, i])
                boxes[node, 3 + i] = max(boxes[a, 3 + i], boxes[a + 1, 3 + i])


@njit(cache=True)
def _nodes_meet(boxes, a, b):
    for i in range(3):
        if boxes[a, i] > boxes[b, 3 + i] or boxes[b, i] > boxes[a, 3 + i]:
            return False
    return True


@njit(cache=True)
def _meet(lo, hi, a, b):
    for i in range(3):
        if lo[a, i] > hi[b, i] or lo[b, i] > hi[a, i]:
            return False
    return True


@njit(cache=True)
def overlapping_pairs(left, first, last, order, boxes, face_boxes):
    """(P, 2) face pairs (a < b) whose boxes meet, each once, in no particular order: the hierarchy
    (`refit` to the faces' boxes) walked against itself."""
    pairs = np.empty((max(4 * len(order), 16), 2), dtype=np.int64)
    if len(order) == 0:
        return pairs[:0]
    stack = np.empty((_stack_rows(left), 2), dtype=np.int64)
    stack[0, 0], stack[0, 1] = 0, 0
    top, k = 1, 0
    while True:  # the walk stops when `pairs` may not hold another leaf pair's; grown here, not inside it
        top, k = _walk(left, first, last, order, boxes, face_boxes, stack, top, pairs, k)
        if not top:
            for p in range(k):  # positions in the tree's order to faces, the smaller first
                fa, fb = order[pairs[p, 0]], order[pairs[p, 1]]
                pairs[p, 0], pairs[p, 1] = min(fa, fb), max(fa, fb)
            return pairs[:k]
        bigger = np.empty((2 * len(pairs), 2), dtype=np.int64)
        bigger[:k] = pairs[:k]
        pairs = bigger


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
def _walk(left, first, last, order, boxes, face_boxes, stack, top, pairs, k):
    """Pop node pairs off `stack` and push the pairs of their children whose boxes meet, writing the
    pairs of leaves' faces whose boxes meet into `pairs` from row k, as positions in the tree's
    order (without a branch: a leaf's faces are tested all at once, and a branch per test would be
    mispredicted about half the time); stop when done (top = 0) or when `pairs` may not
    hold the next leaf pair's. Returns (top, k). No array is made or replaced here: a loop that
    replaces one pays numba's reference counting at every step."""
    while top:
        a, b = stack[top - 1, 0], stack[top - 1, 1]
        leaf_a, leaf_b = left[a] < 0, left[b] < 0
        if leaf_a and leaf_b:  # two leaves, or one against itself: face by face
            if len(pairs) - k < (last[a] - first[a]) * (last[b] - first[b]):
                return top, k
            top -= 1
            for i in range(first[a], last[a]):
                # face i's box in numbers: the stores below could alias it, so it would be read again each time
                lx, ly, lz, hx, hy, hz = (face_boxes[i, 0], face_boxes[i, 1], face_boxes[i, 2], face_boxes[i, 3],
                                          face_boxes[i, 4], face_boxes[i, 5])
                for j in range(first[b] if a != b else i + 1, last[b]):
                    pairs[k, 0], pairs[k, 1] = i, j  # positions in the tree's order, made faces once kept
                    k += ((lx <= face_boxes[j, 3]) & (face_boxes[j, 0] <= hx) & (ly <= face_boxes[j, 4])
                          & (face_boxes[j, 1] <= hy) & (lz <= face_boxes[j, 5]) & (face_boxes[j, 2] <= hz))
            continue
        top -= 1
        if a == b:  # an inner node against itself: each half against itself and the two against each other
            c = left[a]
            stack[top, 0], stack[top, 1] = c, c
            stack[top + 1, 0], stack[top + 1, 1] = c + 1, c + 1
            top += 2
            if _nodes_meet(boxes, c, c + 1):
                stack[top, 0], stack[top, 1] = c, c + 1
                top += 1
            continue
        if leaf_b or (not leaf_a and last[a] - first[a] >= last[b] - first[b]):  # open the larger node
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


def box_pairs(pattern: CreasePattern, lo: np.ndarray, hi: np.ndarray, leaf_faces: int | None = None) -> np.ndarray:
    """(P, 2) face pairs (a < b) whose boxes (F, 3) meet, sorted: the hierarchy's pairs of one frame."""
    tree = face_tree(pattern, leaf_faces)
    lo, hi = np.ascontiguousarray(lo, dtype=float), np.ascontiguousarray(hi, dtype=float)
    boxes, face_boxes = tree.node_boxes()
    refit(*tree.tables(), lo, hi, boxes, face_boxes)
    pairs = overlapping_pairs(*tree.tables(), boxes, face_boxes)
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
