"""Contact with thickness: corrected frames reached without any crossing, layers held ~T apart.

The sheet contact sees is the paper itself: one point per crease-pattern vertex, at the mean of
its face copies (the place the rigid solvers pull every copy toward), and the faces' fan
triangles over those points. Primitives that share a vertex are never tested (IPC's
distance-constraint convention, Li et al. 2020): faces that share a crease or a vertex meet only
there, and every corner and triangle, every two edges, that share no vertex keep apart.

One operation, whichever solver calls it: `Contact.resolve(previous, proposed)` takes a
collision-free frame and a proposed next one (corners (C, 3) each) and returns the frame reached
from `previous` toward `proposed` without crossing, with layers pushed toward `thickness` apart:

1. Crease limit: a face whose crease would fold past +-180 degrees stops at 180 (cheap, exact).
2. Advance: a move whose points all stay within their rooms of the current `Region` (one broad
   phase reused across the moves of a frame while the sheet stays near it; rooms from ipctk's
   per-vertex safe distances) is free without CCD; one that leaves the rooms for a few faces moves
   the others first and checks those few by CCD. Otherwise continuous collision detection of the
   linear motion: the whole move if it is free; else the faces at the first time of impact stop
   there and the others go on, checked again (`MAX_ROUNDS`), so one contact does not stall the
   whole sheet (ipctk's collision-free step size, the sweep's candidates built once per move).
3. Separate: every pair closer than the thickness is projected apart along the vector between its
   closest points (position-based, averaged Jacobi, `PUSH_ROUNDS` times; a barrier's Newton step
   was measured to grow a tiny distance only by sqrt 2 per step), each face is refitted rigidly to
   its pushed corners, and that move goes through steps 1-2 too. The solver's gap closing pulls
   copies together; this pushes layers apart: a solver alternates the two (`ContactRun`,
   `Contact.frame`). Dynamics solvers may add `forces` (IPC's barrier gradient) as well.

What is guaranteed is about the sheet of vertex means: no crossing, on every frame and between
frames. Each rigid face sits off that sheet by its hinge gaps, so two faces that meet at a vertex
can cross near it by up to the gap there (`metrics.thickness.crossings_at_shared_vertex` counts
them apart), and where gaps exceed the thickness faces that share no vertex can too.

Narrow phase: ipctk's `AdditiveCCD` (Li et al. 2021), chosen by measurement (issue 8 and
benchmarks/contact.py): the default Tight-Inclusion CCD took 13.9 s on two parallel squares moving
through each other (exactly how origami layers move: parallel, T apart), AdditiveCCD 0.2 ms.
AdditiveCCD stops short of the impact, which is what "never cross" needs, provided the pair starts
clear of the floor it is given: measured with ipctk 1.6.1, a pair starting exactly at the floor
was let through, so the floor is at most half of any pair's distance (`_floor`). Broad phase:
ipctk's default (a BVH); the floor (`MIN_SHARE * thickness`) keeps layers apart even where the
push has not acted yet.
"""
from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import cached_property
from operator import attrgetter

import ipctk
import numpy as np
from numba import njit

from origami_anim.errors import CorrectionError
from origami_anim.model import kinematics
from origami_anim.model.pattern import CreasePattern

MIN_SHARE = 0.1
"""The continuous check keeps layers at least this share of the thickness apart."""

MAX_ROUNDS = 6
"""Rounds of stopping the faces in contact and checking the rest again; after them the whole
remaining move is scaled by the last collision-free step (always safe)."""

PUSH_ROUNDS = 3
"""Thickness projections per `resolve`; each closes most of the remaining shortfall."""

OVER_RELAXATION = 1.5
"""Averaged Jacobi under-corrects a point held by several pairs; 1.5 as in position-based
dynamics (Macklin et al. 2014)."""

CONTACT_SHARE = 1.5
"""Points closer than this times the check's floor after a clipped step are the ones that stopped."""

REGION_REACH = 2.0
"""A region's broad phase finds every pair within this many thicknesses of its reference points;
a move farther than that is left to CCD (`Contact.region_at`)."""

HELD_SHARE = 0.25
"""A move whose points leave their rooms beyond this share is checked by one CCD of the whole move,
not split into a free leg and a CCD leg of the faces held back."""

POLAR_ITERATIONS = 30
"""At most this many Newton steps of the polar decomposition in `rigid_motions` (it stops when converged)."""


class ContactError(CorrectionError):
    """A sequence contact cannot start from (a first frame whose faces already cross or touch)."""


@dataclass(frozen=True, eq=False)
class Contact:
    """Contact of one pattern at one thickness (sheet units)."""

    pattern: CreasePattern
    thickness: float
    ccd: object = field(default_factory=lambda: ipctk.AdditiveCCD())
    _memo: dict = field(default_factory=dict, init=False, repr=False, compare=False)  # the current `Region`

    def __post_init__(self):
        if not np.isfinite(self.thickness) or self.thickness <= 0:
            raise ValueError(f"thickness: {self.thickness!r} must be a positive length (sheet units)")

    # ------------------------------------------------------------ the sheet
    @cached_property
    def triangles(self) -> np.ndarray:
        """The faces' fan triangles over pattern vertices, (T, 3) int32."""
        return np.ascontiguousarray(self.pattern.vertex_of_corner[self.pattern.triangles], dtype=np.int32)

    @cached_property
    def mesh(self) -> ipctk.CollisionMesh:
        rest = np.zeros((self.pattern.n_vertices, 3))
        rest[:, :2] = self.pattern.vertices
        return ipctk.CollisionMesh(rest, ipctk.edges(self.triangles), self.triangles)

    @cached_property
    def _edges_faces(self) -> tuple[np.ndarray, np.ndarray]:
        """The mesh's edges and faces as arrays (ipctk copies them on every read)."""
        return np.asarray(self.mesh.edges), np.asarray(self.mesh.faces)

    @cached_property
    def _mean_weights(self) -> np.ndarray:
        return 1.0 / np.maximum(self.pattern.copy_count, 1)[:, None]

    def points(self, corners: np.ndarray) -> np.ndarray:
        """The sheet's points: each vertex at the mean of its copies, (V, 3), from corners (C, 3)."""
        return np.asfortranarray(self.pattern.corner_to_vertex @ corners * self._mean_weights)

    # ------------------------------------------------------------ checks
    def crossing(self, corners: np.ndarray) -> bool:
        """Whether any two triangles that share no vertex intersect (ipctk's static test)."""
        return bool(ipctk.has_intersections(self.mesh, self.points(corners)))

    def collisions(self, points: np.ndarray, reach: float) -> ipctk.NormalCollisions:
        """Primitive pairs (sharing no vertex) closer than `reach`."""
        found = ipctk.NormalCollisions()
        found.build(self.mesh, points, reach)
        return found

    def min_distance(self, corners: np.ndarray, reach: float | None = None) -> float:
        """The smallest distance between primitives that share no vertex, up to `reach` (thickness):
        `reach` when none is closer."""
        reach = self.thickness if reach is None else reach
        points = self.points(corners)
        found = self.collisions(points, reach)
        if len(found) == 0:
            return float(reach)
        return float(np.sqrt(found.compute_minimum_distance(self.mesh, points)))

    def check_start(self, corners: np.ndarray) -> None:
        """A sequence starts free: no crossing and no two layers touching."""
        if self.min_distance(corners) <= 0.0:
            raise ContactError("contact: the first frame has layers that touch (a flat stack at zero thickness); "
                               "start from the flat sheet, so the fold builds the layer order, or state the first key's "
                               "layer order (face_orders)")
        if self.crossing(corners):
            raise ContactError("contact: the first frame already has faces passing through each other; "
                               "start from a frame that is free of crossings (e.g. the flat sheet), or state a flat "
                               "folded first key's layer order (face_orders)")

    def layered_start(self, corners: np.ndarray, face_orders) -> np.ndarray:
        """A flat folded first frame (corners (C, 3)) stacked free: each face moved `thickness` x its
        level in the stated order (FOLD faceOrders) along the stack's normal, so the layers start
        apart in that order (`io.face_orders.order_levels`)."""
        return layered(self.pattern, corners, face_orders, self.thickness)

    # ------------------------------------------------------------ the operation
    def resolve(self, previous: np.ndarray, proposed: np.ndarray, push_rounds: int = PUSH_ROUNDS) -> np.ndarray:
        """The frame reached from collision-free `previous` toward `proposed` (corners (C, 3))
        without crossing, then pushed toward `thickness` apart; faces stay rigid except a face
        stopped part-way through a turn (its corners interpolated: off rigid by ~angle^2 / 8)."""
        current = self.move(previous, proposed)
        for _ in range(push_rounds):
            pushed = self.separated(current)
            if pushed is None:
                break
            current = self.move(current, pushed)
        return current

    def move(self, previous: np.ndarray, proposed: np.ndarray) -> np.ndarray:
        """`previous` moved toward `proposed` as far as each face can go without crossing."""
        share = self.crease_limit(previous, proposed)
        share *= self.advance(previous, _toward(self.pattern, previous, proposed, share))
        return _toward(self.pattern, previous, proposed, share)

    def advance(self, previous: np.ndarray, proposed: np.ndarray) -> np.ndarray:
        """Per face, the share of its linear move from `previous` to `proposed` that is free of
        crossings (1 where nothing is in the way), (F,).

        The path is checked in up to two legs: the faces whose points stay within the region's
        rooms move first, shown free without CCD (`Region.holds`); the others (`held_back`) then
        move from there, checked by CCD, which has few candidates when only they move."""
        start, end = self.points(previous), self.points(proposed)
        region = self.region_at(start, end)
        if region is None:
            return self.advance_by_ccd(previous, proposed)
        if region.holds(end):
            return np.ones(self.pattern.n_faces)
        held = self.held_back(region, previous, proposed)
        if held is None:
            return self.advance_by_ccd(previous, proposed)
        share = np.ones(self.pattern.n_faces)
        share[held] = self.advance_by_ccd(_toward(self.pattern, previous, proposed, (~held).astype(float)), proposed)[held]
        return share

    def advance_by_ccd(self, previous: np.ndarray, proposed: np.ndarray) -> np.ndarray:
        """`advance` by continuous collision detection of the whole linear move (ipctk, AdditiveCCD):
        the faces at the first time of impact stop there and the others go on, checked again."""
        pattern = self.pattern
        share = np.ones(pattern.n_faces)
        start, end = self.points(previous), self.points(proposed)
        floor = self._floor(start)
        candidates = ipctk.Candidates()
        # every path below lies in this sweep; ipctk pairs primitives whose boxes inflated by the radius
        # overlap (pairs within twice it): the floor CCD keeps, as its own step size builds them
        candidates.build(self.mesh, start, end, 0.5 * floor)
        for _ in range(MAX_ROUNDS):
            stop = self._step(candidates, start, self.points(_toward(pattern, previous, proposed, share)), floor)
            if stop >= 1.0:
                return share
            at = start + stop * (self.points(_toward(pattern, previous, proposed, share)) - start)
            touching = self._faces_touching(at, floor)
            if not touching.any():
                break
            share[touching] *= stop
        ends = self.points(_toward(pattern, previous, proposed, share))
        return share * self._step(candidates, start, ends, floor)

    def region_at(self, points: np.ndarray, toward: np.ndarray | None = None) -> "Region | None":
        """The current region if it holds `points` (collision-free), else a new one made there when
        the move `toward` stays within `REGION_REACH` thicknesses (a farther move would leave the
        rooms anyway: None, CCD decides, without a broad phase spent on a region)."""
        region = self._memo.get("region")
        if region is not None and region.holds(points):
            return region
        reach = REGION_REACH * self.thickness
        if toward is not None and _distance_squared(toward, points).max(initial=0.0) > reach ** 2:
            return None
        region = self._memo["region"] = Region.at(self, points, reach)
        return region

    def free_without_ccd(self, start: np.ndarray, end: np.ndarray) -> bool:
        """Whether the linear move of the sheet's points from `start` (collision-free) to `end` is
        shown free by a region (`Region.holds`), so needs no CCD."""
        region = self.region_at(start, end)
        return region is not None and region.holds(end)

    def held_back(self, region: "Region", previous: np.ndarray, proposed: np.ndarray) -> np.ndarray | None:
        """Faces (F,) bool to hold at `previous` so that every point of the others' move stays within
        its room (grown ring by ring from the faces of the points that leave it); None when that
        would hold back more than `HELD_SHARE` of the points (then one CCD of the whole move)."""
        pattern = self.pattern
        leaving = ~region.within(self.points(proposed))
        held = np.zeros(pattern.n_faces, dtype=bool)
        for _ in range(4):
            if leaving.mean() > HELD_SHARE:
                return None
            held |= np.bincount(pattern.face_of_corner, leaving[pattern.vertex_of_corner], minlength=pattern.n_faces) > 0
            leaving = ~region.within(self.points(_toward(pattern, previous, proposed, (~held).astype(float))))
            if not leaving.any():
                return held
        return None

    def separated(self, corners: np.ndarray) -> np.ndarray | None:
        """Corners after one projection of the thickness constraints |d| >= T (position-based, Jacobi
        with averaging: each pair closer than T moves its points apart along its distance vector by
        the shortfall, shared by the stencil's barycentric weights), faces refitted rigidly; None
        when no two primitives are closer than the thickness."""
        points = self.points(corners)
        ids, coefficients = self.stencils(self.collisions(points, self.thickness), points)
        if not len(ids):
            return None
        vector = np.einsum("pk,pki->pi", coefficients, points[ids])  # between the closest points
        distance = np.linalg.norm(vector, axis=1)
        keep = distance > 0  # a pair already touching has no direction to part along (the check keeps a floor)
        normal = vector[keep] / distance[keep, None]
        scale = (self.thickness - distance[keep]) / np.einsum("pk,pk->p", coefficients[keep], coefficients[keep])
        delta = (scale[:, None] * coefficients[keep])[:, :, None] * normal[:, None, :]  # (P, 4, 3)
        n = self.pattern.n_vertices
        flat = ids[keep].ravel()
        total = np.stack([np.bincount(flat, delta[:, :, k].ravel(), minlength=n) for k in range(3)], axis=1)
        count = np.bincount(flat, (coefficients[keep] != 0).ravel(), minlength=n)  # pairs moving each point
        push = OVER_RELAXATION * total / np.maximum(count, 1)[:, None]
        return rigid_fit(self.pattern, corners + push[self.pattern.vertex_of_corner])

    def stencils(self, found: ipctk.NormalCollisions, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each collision's four vertex ids (unused slots: vertex 0 with weight 0) and the weights c
        whose sum c_i x_i is the vector between its closest points, (P, 4) each: the ids read once
        per pair, the closest points whole-array (`closest_point_weights`)."""
        ids, kind = self.collision_ids(found)
        coefficients = closest_point_weights(points, ids, kind)
        ids[ids < 0] = 0
        return ids, coefficients

    def collision_ids(self, found: ipctk.NormalCollisions) -> tuple[np.ndarray, np.ndarray]:
        """(P, 4) vertex ids of every collision in ipctk's stencil order, -1 in unused slots, and
        each one's kind (P,): vertex-vertex (v0, v1), edge-vertex (v, e0, e1), edge-edge
        (a0, a1, b0, b1), face-vertex (v, f0, f1, f2). Read from the collisions' own ids (ipctk's `vertex_ids` copies the mesh's
        edges and faces on every call: ~20 us a pair at 10,000 faces)."""
        edges, faces = self._edges_faces

        def pairs(group, first: str, second: str) -> np.ndarray:
            return np.array(list(map(attrgetter(first, second), group)), dtype=np.int64).reshape(-1, 2)

        vv = pairs(found.vv_collisions, "vertex0_id", "vertex1_id")
        ev = pairs(found.ev_collisions, "vertex_id", "edge_id")
        ee = pairs(found.ee_collisions, "edge0_id", "edge1_id")
        fv = pairs(found.fv_collisions, "vertex_id", "face_id")
        unused = lambda n, k: np.full((n, k), -1, dtype=np.int64)
        ids = np.concatenate([
            np.hstack([vv, unused(len(vv), 2)]),
            np.hstack([ev[:, :1], edges[ev[:, 1]], unused(len(ev), 1)]),
            np.hstack([edges[ee[:, 0]], edges[ee[:, 1]]]),
            np.hstack([fv[:, :1], faces[fv[:, 1]]]),
        ]).astype(np.int64)
        kind = np.repeat([VV, EV, EE, FV], [len(vv), len(ev), len(ee), len(fv)])
        return ids, kind

    def crease_limit(self, previous: np.ndarray, proposed: np.ndarray) -> np.ndarray:
        """Per face, the share of its move before any of its creases folds past +-180 degrees, (F,)."""
        pattern = self.pattern
        share = np.ones(pattern.n_faces)
        if pattern.n_creases == 0:
            return share
        before = kinematics.fold_angles_from_corners(pattern, previous[None], kinematics.assignment_signs(pattern))[0]
        after = kinematics.fold_angles_from_corners(pattern, proposed[None], np.sign(before))[0]
        after = before + np.angle(np.exp(1j * (after - before)))  # continuous from `before`
        grows = np.abs(after) > np.abs(before)
        past = grows & (np.abs(after) > np.pi)
        if not past.any():
            return share
        room = np.clip((np.pi - np.abs(before[past])) / (np.abs(after[past]) - np.abs(before[past])), 0.0, 1.0)
        faces = pattern.crease_faces[past]
        np.minimum.at(share, faces[:, 0], room)
        np.minimum.at(share, faces[:, 1], room)
        return share

    # ------------------------------------------------------------ helpers
    def _floor(self, points: np.ndarray) -> float:
        """The check's minimum distance: a share of the thickness, at most half of any pair's distance.

        Pairs within a reach are found by a broad phase of their own, here and wherever contact asks
        for them, not read from a move's or a region's candidates: at 10,082 faces in flat stacks,
        reading the swept or 2 T candidates took 200-220 ms, a broad phase of its own 90-130 ms."""
        floor = MIN_SHARE * self.thickness
        found = self.collisions(points, 2.0 * floor)  # the check needs room above its floor: below it, AdditiveCCD misses
        if len(found):
            floor = min(floor, 0.5 * float(np.sqrt(found.compute_minimum_distance(self.mesh, points))))
        return floor

    def _step(self, candidates: ipctk.Candidates, start: np.ndarray, end: np.ndarray, floor: float) -> float:
        return float(candidates.compute_collision_free_stepsize(self.mesh, start, np.asfortranarray(end), floor, self.ccd))

    def _faces_touching(self, points: np.ndarray, floor: float) -> np.ndarray:
        """Faces with a vertex in a pair within `CONTACT_SHARE` floors at `points`: those that stopped."""
        found = self.collisions(points, CONTACT_SHARE * floor + 1e-12 * self.pattern.sheet_size)
        ids = self.collision_ids(found)[0].ravel()
        touching = np.zeros(self.pattern.n_vertices, dtype=bool)
        touching[ids[ids >= 0]] = True
        return np.bincount(self.pattern.face_of_corner, touching[self.pattern.vertex_of_corner],
                           minlength=self.pattern.n_faces) > 0

    # ------------------------------------------------------------ for dynamics
    def forces(self, corners: np.ndarray, stiffness: float) -> np.ndarray:
        """Contact forces on every corner (C, 3): minus the gradient of IPC's barrier (activation
        distance = thickness, `stiffness` its scale) on the sheet's points, each point's force shared
        by its copies (a point is their mean). Zero for pairs farther apart than the thickness."""
        points = self.points(corners)
        found = self.collisions(points, self.thickness)
        if len(found) == 0:
            return np.zeros_like(corners)
        barrier = ipctk.BarrierPotential(self.thickness, float(stiffness))
        force = -barrier.gradient(found, self.mesh, points).reshape(-1, 3)
        return (force * self._mean_weights)[self.pattern.vertex_of_corner]

    # ------------------------------------------------------------ with a solver
    def frame(self, previous: np.ndarray, start: np.ndarray, solve, rounds: int = 2) -> np.ndarray:
        """One corrected frame: from collision-free `previous` toward the solver's `start`, then
        `rounds` times the solver's gap closing (`solve(corners) -> corners`) and contact in turn."""
        current = self.resolve(previous, start)
        for _ in range(rounds):
            current = self.resolve(current, solve(current))
        return current

    def sequence(self, frames: np.ndarray, solve=None, rounds: int = 2) -> np.ndarray:
        """Every frame (N, C, 3) corrected in turn from the first (checked free), each reached from the
        one before; `solve` None: the frames' own motion with contact alone."""
        self.check_start(frames[0])
        out = np.empty_like(frames)
        out[0] = frames[0]
        for j in range(1, len(frames)):  # sequential by nature: frame j is reached from frame j - 1
            if solve is None:
                out[j] = self.resolve(out[j - 1], frames[j])
            else:
                out[j] = self.frame(out[j - 1], frames[j], solve, rounds)
        return out


@dataclass(frozen=True, eq=False)
class Region:
    """One broad phase reused while the sheet stays near where it was made (the trust region of
    offset geometric contact, Chen et al. 2025, with ipctk's per-vertex safe distances).

    At `reference` (collision-free points), the candidates hold every pair closer than `reach`;
    `room[v]` is half of what point v may travel before any pair it belongs to comes closer than
    `floor` (ipctk: the pair's distance minus the floor, capped at reach - floor, the least over v's
    pairs). A pair's distance is 1-Lipschitz in the largest move of each of its two primitives'
    points, so while every point stays within its room of the reference, every pair stays at least
    `floor` apart, on any path there: a linear move whose two ends both lie within the rooms is
    free (each room is a ball, so the whole segment lies in it), with no CCD."""

    reference: np.ndarray  # (V, 3)
    candidates: ipctk.Candidates
    reach: float
    floor: float
    room: np.ndarray  # (V,)

    @classmethod
    def at(cls, contact: "Contact", points: np.ndarray, reach: float) -> "Region":
        reach = max(float(reach), REGION_REACH * contact.thickness)
        candidates = ipctk.Candidates()
        candidates.build(contact.mesh, points, reach)  # boxes inflated by `reach`: every pair within it is found
        floor = contact._floor(points)
        room = 0.5 * candidates.compute_per_vertex_safe_distances(contact.mesh, points, reach, floor).ravel()
        return cls(points, candidates, reach, floor, room)

    def within(self, points: np.ndarray) -> np.ndarray:
        """Per point (V,) bool: within its room of the reference."""
        return _distance_squared(points, self.reference) <= self.room ** 2

    def holds(self, points: np.ndarray) -> bool:
        """Every point within its room of the reference."""
        return bool(self.within(points).all())


def _distance_squared(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = a - b
    return np.einsum("vi,vi->v", d, d)


class ContactRun:
    """Contact over one run's frames, corrected in order: what a solver holds to apply it.

    `begin(corners)` at each frame's start (the first frame is checked free; later ones are reached
    from the last corrected frame), `after_step(corners)` after each solver iteration (contact every
    `every` iterations, None in between), `finish(corners)` once the frame's iterations are done; each
    returns the corners the solver continues from. Every call's frame is reached from the one before
    without crossing, so the whole run is (frame to frame, and within each frame).
    """

    def __init__(self, contact: Contact, every: int = 5, start_orders=()):
        self.contact = contact
        self.every = int(every)
        self.start_orders = start_orders  # the first key's stated face orders (a flat folded start)
        self.previous: np.ndarray | None = None  # the last corrected frame
        self.reference: np.ndarray | None = None  # this frame's last collision-free corners
        self.steps = 0
        self.seconds = 0.0  # wall time spent in contact over the run (the bench's `contact %`)
        self.first_frame = 0  # the sequence's number of this run's first frame (a chunk's start)

    def begin(self, corners: np.ndarray) -> np.ndarray:
        with self._clock():
            if self.previous is None:
                if len(self.start_orders):
                    corners = self.contact.layered_start(corners, self.start_orders)
                self.contact.check_start(corners)
                self.reference = corners
            else:
                self.reference = self.contact.resolve(self.previous, corners)
            self.steps = 0
            return self.reference

    def after_step(self, corners: np.ndarray) -> np.ndarray | None:
        self.steps += 1
        if self.steps % self.every:
            return None
        with self._clock():
            self.reference = self.contact.resolve(self.reference, corners)
            return self.reference

    def finish(self, corners: np.ndarray, frame: int | None = None) -> np.ndarray:
        """`frame`: the frame's index in its chunk's run (`ContactHooks.store`), for what names it."""
        with self._clock():
            if self.steps % self.every or self.steps == 0:
                self.reference = self.contact.resolve(self.reference, corners)
            self.previous = self.reference
            return self.reference

    def mark(self) -> dict:
        """This run's state between frames (`rewind` comes back to it: a segment corrected again);
        the clock keeps running."""
        return {k: v for k, v in vars(self).items() if k != "seconds"}

    def rewind(self, mark: dict) -> None:
        vars(self).update(mark)

    @contextmanager
    def _clock(self):
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds += time.perf_counter() - start


VV, EV, EE, FV = range(4)
"""Stencil kinds (`Contact.collision_ids`)."""


def closest_point_weights(points: np.ndarray, ids: np.ndarray, kind: np.ndarray) -> np.ndarray:
    """For stencils (P, 4) of vertex ids of each `kind` (P,) (`Contact.collision_ids`), the weights
    c (P, 4) whose sum c_i x_i is the vector from the second primitive's closest point to the
    first's: vertex-vertex, point-segment, segment-segment (clamped; parallel edges too) and
    point-triangle (the plane's foot where it falls inside, else the nearest edge point)."""
    x = points[np.maximum(ids, 0)]  # (P, 4, 3)
    c = np.zeros(ids.shape)
    vv, ev, ee, fv = (kind == k for k in (VV, EV, EE, FV))
    c[vv, 0], c[vv, 1] = 1.0, -1.0
    t = _segment_parameter(x[ev, 0], x[ev, 1], x[ev, 2])
    c[ev, 0], c[ev, 1], c[ev, 2] = 1.0, t - 1.0, -t
    s, t = _segment_segment(x[ee, 0], x[ee, 1], x[ee, 2], x[ee, 3])
    c[ee] = np.stack([1.0 - s, s, t - 1.0, -t], axis=1)
    c[fv, 0] = 1.0
    c[fv, 1:] = -_triangle_weights(x[fv, 0], x[fv, 1], x[fv, 2], x[fv, 3])
    return c


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("pi,pi->p", a, b)


def _segment_parameter(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """t in [0, 1] of the point of segment a-b closest to p, (P,)."""
    d = b - a
    return np.clip(_dot(p - a, d) / np.maximum(_dot(d, d), 1e-300), 0.0, 1.0)


def _segment_segment(a0, a1, b0, b1) -> tuple[np.ndarray, np.ndarray]:
    """Parameters (s, t) of the closest points a0 + s (a1 - a0), b0 + t (b1 - b0) (Ericson 2005, 5.1.9)."""
    d1, d2, r = a1 - a0, b1 - b0, a0 - b0
    a, e, f, c, b = _dot(d1, d1), _dot(d2, d2), _dot(d2, r), _dot(d1, r), _dot(d1, d2)
    denom = a * e - b * b
    parallel = denom <= 1e-12 * a * e
    s = np.where(parallel, 0.0, np.clip((b * f - c * e) / np.where(parallel, 1.0, denom), 0.0, 1.0))
    t = (b * s + f) / np.maximum(e, 1e-300)
    below, above = t < 0.0, t > 1.0
    s = np.where(below, np.clip(-c / np.maximum(a, 1e-300), 0.0, 1.0), s)
    s = np.where(above, np.clip((b - c) / np.maximum(a, 1e-300), 0.0, 1.0), s)
    return s, np.clip(t, 0.0, 1.0)


def _triangle_weights(p, t0, t1, t2) -> np.ndarray:
    """Barycentric weights (P, 3) of the point of triangle t0 t1 t2 closest to p."""
    e1, e2, r = t1 - t0, t2 - t0, p - t0
    d11, d12, d22, r1, r2 = _dot(e1, e1), _dot(e1, e2), _dot(e2, e2), _dot(r, e1), _dot(r, e2)
    denom = np.maximum(d11 * d22 - d12 * d12, 1e-300)
    u, v = (d22 * r1 - d12 * r2) / denom, (d11 * r2 - d12 * r1) / denom
    weights = np.stack([1.0 - u - v, u, v], axis=1)
    outside = (u < 0) | (v < 0) | (u + v > 1)
    if outside.any():  # the nearest of the three edges' closest points
        q, corners = p[outside], (t0[outside], t1[outside], t2[outside])
        best = np.full(len(q), np.inf)
        chosen = np.zeros((len(q), 3))
        for i, j in ((0, 1), (1, 2), (2, 0)):
            t = _segment_parameter(q, corners[i], corners[j])
            gap = q - (corners[i] + t[:, None] * (corners[j] - corners[i]))
            distance = _dot(gap, gap)
            closer = distance < best
            best = np.where(closer, distance, best)
            edge = np.zeros((len(q), 3))
            edge[:, i], edge[:, j] = 1.0 - t, t
            chosen[closer] = edge[closer]
        weights[outside] = chosen
    return weights


def layered(pattern: CreasePattern, corners: np.ndarray, face_orders, thickness: float) -> np.ndarray:
    """Corners (C, 3) with each face moved `thickness` x its level in `face_orders` along the normal
    of the first face the order names (levels centred on the stack's middle)."""
    from origami_anim.io.face_orders import order_levels

    normals = kinematics.face_normals(pattern, corners[None])[0]
    levels = order_levels(pattern.n_faces, face_orders, normals)
    reference = normals[int(np.asarray(face_orders).reshape(-1, 3)[0, 0])]
    lift = thickness * (levels - levels.mean())
    return corners + (lift[:, None] * reference)[pattern.face_of_corner]


def _toward(pattern: CreasePattern, previous: np.ndarray, proposed: np.ndarray, share: np.ndarray) -> np.ndarray:
    """Each face's corners `share` of the way from `previous` to `proposed`."""
    return previous + share[pattern.face_of_corner][:, None] * (proposed - previous)


def rigid_motions(pattern: CreasePattern, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each face's rigid motion that best fits its corners to `targets` (C, 3): rotation matrices
    (F, 3, 3) and centroid positions (F, 3), as `Poses` and the solvers' states hold them.

    The rotation is the orthogonal factor of the face's cross-covariance sum q p^T (the Kabsch
    rotation), whose third column, empty for a flat face, is filled with the targets' own normal
    (scaled like the face's spread) so the factor is a proper rotation; one compiled pass over the
    faces finds it by the scaled Newton iteration of the polar decomposition (Higham 1986): a few
    steps for near-rigid targets, where numpy's batched SVD and the whole-array sums before it cost
    ~10x more at 10,000 faces (contact fits every face several times a frame). Faces whose targets
    turn inside out (no proper factor near) take the SVD with its sign fix."""
    targets = np.ascontiguousarray(targets, dtype=float)
    rot = np.empty((pattern.n_faces, 3, 3))
    pos = np.empty((pattern.n_faces, 3))
    cross, p_bar = np.empty((pattern.n_faces, 3, 3)), np.empty((pattern.n_faces, 3))
    bad = _fit_faces(pattern.corner_offsets, pattern.corner_local, targets, rot, pos, cross, p_bar)
    if bad.any():  # pos holds their targets' centroid
        rot[bad] = _kabsch(cross[bad])
        pos[bad] -= np.einsum("fij,fj->fi", rot[bad], p_bar[bad])
    return rot, pos


@njit(cache=True)
def _fit_faces(offsets, local, targets, rot, pos, cross, p_bar):
    """Per face: rotation (polar factor of the augmented cross-covariance) and position; `cross`
    gets the augmented matrix, `p_bar` the local corners' mean, and `pos` the targets' centroid
    for the faces flagged in the result (no proper factor found)."""
    n_faces = len(offsets) - 1
    bad = np.zeros(n_faces, dtype=np.bool_)
    x, y, m = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    pb, qb, normal = np.empty(3), np.empty(3), np.empty(3)
    for f in range(n_faces):
        a, b = offsets[f], offsets[f + 1]
        pb[:] = 0.0
        qb[:] = 0.0
        for c in range(a, b):
            for i in range(3):
                pb[i] += local[c, i]
                qb[i] += targets[c, i]
        for i in range(3):
            pb[i] /= b - a
            qb[i] /= b - a
            p_bar[f, i] = pb[i]
            pos[f, i] = qb[i]
        m[:, :] = 0.0
        normal[:] = 0.0
        spread = 0.0
        for c in range(a, b):
            d = c + 1 if c + 1 < b else a
            for i in range(3):
                for j in range(3):
                    m[i, j] += (targets[c, i] - qb[i]) * (local[c, j] - pb[j])
                spread += 0.5 * (local[c, i] - pb[i]) ** 2
            normal[0] += targets[c, 1] * targets[d, 2] - targets[c, 2] * targets[d, 1]
            normal[1] += targets[c, 2] * targets[d, 0] - targets[c, 0] * targets[d, 2]
            normal[2] += targets[c, 0] * targets[d, 1] - targets[c, 1] * targets[d, 0]
        length = np.sqrt(normal[0] ** 2 + normal[1] ** 2 + normal[2] ** 2)
        if length > 0.0:
            for i in range(3):
                m[i, 2] += spread / length * normal[i]
        norm = 0.0
        for i in range(3):
            for j in range(3):
                cross[f, i, j] = m[i, j]
                norm += m[i, j] ** 2
        norm = np.sqrt(norm)
        if not norm > 0.0:
            bad[f] = True
            continue
        for i in range(3):
            for j in range(3):
                x[i, j] = m[i, j] / norm
        if not _polar_in_place(x, y):
            bad[f] = True
            continue
        for i in range(3):
            pos[f, i] = qb[i] - (x[i, 0] * pb[0] + x[i, 1] * pb[1] + x[i, 2] * pb[2])
            for j in range(3):
                rot[f, i, j] = x[i, j]
    return bad


@njit(cache=True)
def _polar_in_place(x, y) -> bool:
    """x (3 x 3, det > 0) replaced by its orthogonal factor (scaled Newton: x <- (g x + x^-T / g) / 2);
    False when it does not converge or the determinant is not positive. y: scratch."""
    for _ in range(POLAR_ITERATIONS):
        for k in range(3):  # y = cofactor(x), by columns: (c1 x c2, c2 x c0, c0 x c1)
            k1, k2 = (k + 1) % 3, (k + 2) % 3
            y[0, k] = x[1, k1] * x[2, k2] - x[2, k1] * x[1, k2]
            y[1, k] = x[2, k1] * x[0, k2] - x[0, k1] * x[2, k2]
            y[2, k] = x[0, k1] * x[1, k2] - x[1, k1] * x[0, k2]
        det = x[0, 0] * y[0, 0] + x[1, 0] * y[1, 0] + x[2, 0] * y[2, 0]
        if not det > 0.0:
            return False
        xx, yy = 0.0, 0.0
        for i in range(3):
            for j in range(3):
                y[i, j] /= det
                xx += x[i, j] ** 2
                yy += y[i, j] ** 2
        gamma = np.sqrt(np.sqrt(yy / xx))
        change = 0.0
        for i in range(3):
            for j in range(3):
                v = 0.5 * (gamma * x[i, j] + y[i, j] / gamma)
                change = max(change, abs(v - x[i, j]))
                x[i, j] = v
        if change <= 1e-13:
            return True
    return False


def _kabsch(cross: np.ndarray) -> np.ndarray:
    """The nearest proper rotation to each matrix by SVD (the reflection's sign fixed)."""
    u, _, vt = np.linalg.svd(cross)
    d = np.sign(np.linalg.det(np.einsum("fij,fjk->fik", u, vt)))
    u[:, :, 2] *= d[:, None]
    return np.einsum("fij,fjk->fik", u, vt)


def rigid_fit(pattern: CreasePattern, targets: np.ndarray) -> np.ndarray:
    """Each face placed rigidly where it best fits its corners' `targets` (C, 3), as corners."""
    rot, pos = rigid_motions(pattern, targets)
    f = pattern.face_of_corner
    return np.einsum("cij,cj->ci", rot[f], pattern.corner_local) + pos[f]
