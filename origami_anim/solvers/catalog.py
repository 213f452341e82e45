"""The registered solvers: one frozen dataclass per model/solver pair, wrapping its kernel module.

Each holds its own settings (nothing else is one of its settings: `momentum` is the projection
solver's alone) and implements `protocol.Solver`. The numerical kernels are in
spring_hinge.py, spring_mesh.py, projection.py, kinematic.py and newton.py; they are imported when used.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, ClassVar

import numpy as np

from origami_anim.errors import CorrectionError, KinematicError, SettingProblem
from origami_anim.solvers.protocol import (DeformingFrames, DynamicsSolver, RigidFrames, Solver, run_field,
                                           setting)

STABILITY_POLICIES = ("substep", "refuse")
KINEMATIC_MAX_FACES = 400  # as solvers/kinematic.py's MAX_FACES (its kernel refuses the same)


def _rotation_share() -> Any:
    return setting(0.7, "a number with 0 < s <= 1", gt=0, le=1)


def _stability_policy() -> Any:
    return setting("substep", " | ".join(STABILITY_POLICIES), choices=STABILITY_POLICIES)


class ContactHooks:
    """The contact effect for a rigid solver whose state holds face poses (`effects.contact.ContactRun`):
    bound for a run by `prepare`, applied at each frame's start (`contact_begin`, from `init`), after
    each iteration (`contact_after_step`) and when the frame is stored. The class declares a
    `contact` run field; without the effect it is None and every hook returns at once."""

    def prepare(self, pattern, raw, schedule):
        solver = super().prepare(pattern, raw, schedule)
        term = next((t for t in self.effects if t.kind == "contact"), None)
        if term is None:
            return solver
        from origami_anim.effects.contact_barrier import ClosedContactRun
        from origami_anim.effects.contact_pin import contact_for
        from origami_anim.effects.contact_term import RESOLVE_EVERY

        root = 0 if schedule is None else schedule.root
        if solver.held is not None:  # the closing's gauge: a pinned face (it never moves), not another one
            root = int(solver.held.faces[0])
        return replace(solver, contact=ClosedContactRun(contact_for(pattern, term.thickness, self.effects),
                                                        RESOLVE_EVERY, root, term.start_orders))

    def effect_seconds(self) -> dict[str, float]:
        """Wall time this run spent in each effect that keeps its own clock (contact)."""
        return {} if self.contact is None else {"contact": self.contact.seconds}

    def contact_begin(self, state):
        if self.contact is not None:
            if len(state.corners()) != 1:
                raise CorrectionError("effects: contact reaches each frame from the one before: it needs carry: true")
            _place(state, self.contact.begin(state.corners()[0]))
        return state

    def contact_after_step(self, state) -> None:
        if self.contact is not None:
            moved = self.contact.after_step(state.corners()[0])
            if moved is not None:
                _place(state, moved)

    def store(self, out, j: int, state) -> None:
        if self.contact is not None:
            _place(state, self.contact.finish(state.corners()[0]))
        super().store(out, j, state)


class PinHooks:
    """The pin effect (`effects.pin`): bound for a run by `prepare` (the pinned faces' raw poses),
    applied at each frame's start (`pin_start`, from `init`), after each iteration (the class's
    `step`) and to every stored frame (`store`, `finish`), which takes the raw pose itself. The
    class declares a `held` run field; without the effect it is None and every hook returns at once."""

    max_pinned: ClassVar[int | None] = None  # how many faces the solver can hold (None: any)

    def problems(self, pattern, effects=None) -> list[SettingProblem]:
        out = super().problems(pattern, effects)
        effects = self.effects if effects is None else tuple(effects)
        for i, term in enumerate(effects):
            if term.kind == "pin" and not term.problems(()):
                out += self.pin_problems(pattern, term, ("effects", i, "pin"), effects)
        return out

    def pin_problems(self, pattern, term, where: tuple, effects) -> list[SettingProblem]:
        found = term.pattern_problems(pattern, where)
        if found:
            return found
        held = term.pinned_faces(pattern)
        if self.max_pinned is not None and len(held) > self.max_pinned:
            return [SettingProblem(where, (
                f"solver {self.name} holds {self.max_pinned} face still (its tree's root), this pin holds "
                f"{len(held)} (faces {held[:6].tolist()}{', ...' if len(held) > 6 else ''}); pin one face, or use "
                "solver: projection or newton"))]
        return []

    def prepare(self, pattern, raw, schedule):
        return self.bind_pin(super().prepare(pattern, raw, schedule), pattern, raw)

    def bind_pin(self, solver, pattern, raw):
        """`solver` (this one, prepared) holding the pinned faces of `raw`; a solver with a root face
        (the one its step never moves) takes the first pinned face as its root."""
        term = next((t for t in self.effects if t.kind == "pin"), None)
        if term is None:
            return solver
        from origami_anim.effects.pin import Held

        held = Held.of(pattern, term, raw)
        changes = {"root": int(held.faces[0])} if hasattr(solver, "root") else {}
        return replace(solver, held=held, **changes)

    def restricted(self, frames: slice):
        """For one chunk of the run's frames: the pinned faces' raw poses of those frames only."""
        solver = super().restricted(frames)
        return solver if self.held is None else replace(solver, held=self.held.restricted(frames))

    def pin_start(self, start, frames: slice):
        if self.held is None:
            return start
        return self.held.start_poses(start, frames) if self.rigid else self.held.start_corners(start, frames)

    def store(self, out, j: int, state) -> None:
        super().store(out, j, state)
        if self.held is not None:
            if self.rigid:
                self.held.store_poses(out[0][j], out[1][j], j)
            else:
                self.held.store_corners(out[j], j)

    def finish(self, pattern, state):
        corners, poses = super().finish(pattern, state)
        if self.held is None:
            return corners, poses
        frames = state.pin_frames
        if poses is None:
            corners = np.array(corners)
            self.held.store_corners(corners, frames)
            return corners, None
        from origami_anim.model.poses import Poses

        rot, pos = poses.rot.copy(), poses.pos.copy()
        self.held.store_poses(rot, pos, frames)
        poses = Poses(rot, pos)
        return poses.corners(pattern), poses


def _pinned(state, frames: slice):
    """A state that remembers which raw frames it holds (the pin effect puts them back there; gravity
    scales its pull on each, `DynamicsSolver.frame_gravity`)."""
    state.pin_frames = frames
    return state


def _place(state, corners) -> None:
    """A one-frame state moved to where contact put its faces. The projection solver's momentum
    starts over; a dynamics state's faces that contact moved stop (an inelastic contact)."""
    from origami_anim.effects.contact import rigid_motions

    rot, pos = rigid_motions(state.pattern, corners)
    if hasattr(state, "rows"):  # projection: set_poses starts its acceleration over
        state.set_poses(rot[None], pos[None])
        return
    from origami_anim.model.rotations import matrix_to_quat

    before = state.corners()[0]
    state.rot, state.pos = matrix_to_quat(rot)[None], pos[None]
    shift = np.linalg.norm(state.corners()[0] - before, axis=1)
    moved = np.bincount(state.pattern.face_of_corner, shift > 1e-12 * state.pattern.sheet_size,
                        minlength=state.pattern.n_faces) > 0
    state.vel[0, moved] = 0.0
    state.omega[0, moved] = 0.0


# ------------------------------------------------------------------ spring-hinge
@dataclass(frozen=True)
class _HingeDynamics(ContactHooks, PinHooks, RigidFrames, DynamicsSolver):
    """What the two spring-hinge dynamics solvers share: rigid faces, the rotation share, gravity
    and contact; they differ in how one sub-step integrates (`substep`)."""

    model: ClassVar[str] = "spring-hinge"
    accepts: ClassVar[frozenset[str]] = frozenset({"gravity", "contact", "pin"})
    contact: Any = run_field(None)  # with the contact effect: its `ContactRun` over this run's frames
    held: Any = run_field(None)  # with the pin effect: the pinned faces' raw poses (`effects.pin.Held`)

    rotation_share: float = _rotation_share()

    def init(self, pattern, start, frames: slice = slice(None)):
        from origami_anim.solvers import spring_hinge

        state = _pinned(spring_hinge.DynamicsState(pattern, self.pin_start(start, frames)), frames)
        return self.contact_begin(state)

    def step(self, state, active=None) -> None:
        super().step(state, active)
        if self.held is not None:
            self.held.hold_dynamics(state, state.pin_frames)
        self.contact_after_step(state)


@dataclass(frozen=True)
class HingeExplicit(_HingeDynamics):
    """The paper's explicit Euler (sec. 3, eq. 5-9); sub-steps an unstable dt or refuses it."""

    name: ClassVar[str] = "explicit"
    explicit: ClassVar[bool] = True

    stability: str = _stability_policy()

    def stability_check(self, pattern):
        from origami_anim.solvers import spring_hinge

        return spring_hinge.check_stability(pattern, self.stiffness, self.damping, self.dt)

    def substep(self, state, h: float, active) -> None:
        from origami_anim.solvers import spring_hinge

        spring_hinge.explicit_step(state, self.stiffness, self.damping, h, self.rotation_share,
                                   self.frame_gravity(state), active)


@dataclass(frozen=True)
class HingeSemiImplicit(_HingeDynamics):
    """Each face's own springs implicit (a 6 x 6 solve per face): stable at any dt."""

    name: ClassVar[str] = "semi-implicit"

    def substep(self, state, h: float, active) -> None:
        from origami_anim.solvers import spring_hinge

        spring_hinge.semi_implicit_step(state, self.stiffness, self.damping, h, self.rotation_share,
                                        self.frame_gravity(state), active)


GLOBAL_STEPS = ("means", "laplacian", "gauss-newton")
"""projection's `global_step`: each vertex's target the mean of its copies (diagonal), all targets
solved together from the faces' rotations (`solvers.projection.LaplacianSystem`), or solved together
with the faces' small turns (a Gauss-Newton step, `solvers.rotation_step.RotationSystem`)."""


@dataclass(frozen=True)
class HingeProjection(ContactHooks, PinHooks, RigidFrames, Solver):
    """Alternating projection onto rigid faces, heavy-ball accelerated (Anderson with `anderson: h`):
    no step size, and the energy never rises. `global_step: laplacian` solves the vertex targets
    together (a Laplacian factorised once per pattern) instead of averaging each vertex's copies;
    `global_step: gauss-newton` solves the faces' small turns with them (conjugate gradients on the
    same factor), the guard falling back to the Laplacian step where that would raise the energy."""

    model: ClassVar[str] = "spring-hinge"
    name: ClassVar[str] = "projection"

    accepts: ClassVar[frozenset[str]] = frozenset({"contact", "pin"})
    bench_variants: ClassVar[tuple[dict, ...]] = ({"global_step": "laplacian", "anderson": 5},
                                                  {"global_step": "gauss-newton"})

    relaxation: float = setting(1.0, "a number with 0 < w < 2", gt=0, lt=2)
    momentum: float = setting(0.7, "a number with 0 <= b < 1", ge=0, lt=1)  # the heavy ball's, with anderson: 0
    anderson: int = setting(0, "a whole number with 0 <= h <= 20", ge=0, le=20)  # past steps mixed
    global_step: str = setting("means", " | ".join(GLOBAL_STEPS), choices=GLOBAL_STEPS)  # targets: means or solved
    contact: Any = run_field(None)  # with the contact effect: its `ContactRun` over this run's frames
    held: Any = run_field(None)  # with the pin effect: the pinned faces' raw poses (`effects.pin.Held`)

    def init(self, pattern, start, frames: slice = slice(None)):
        from origami_anim.solvers import projection

        held = () if self.held is None else self.held.faces
        state = _pinned(projection.ProjectionState(pattern, self.pin_start(start, frames), self.global_step, held),
                        frames)
        return self.contact_begin(state)

    def step(self, state, active=None) -> None:
        from origami_anim.solvers import projection

        projection.projection_step(state, self.relaxation, active, self.momentum, self.anderson)
        if self.held is not None:
            self.held.hold_projection(state, state.pin_frames)
        self.contact_after_step(state)

    def carried(self, pattern, raw, weights, iterations: int):
        """The carried (frame-by-frame) correction in one compiled loop: (None, poses, iterations) (the
        corners are the poses' own, `correct` makes them), or None where it does not apply
        (over-relaxation, the coupled global step, contact and pin run frame by frame through `step`)."""
        from origami_anim.errors import DivergenceError
        from origami_anim.model.poses import Poses
        from origami_anim.solvers import projection

        if self.relaxation != 1.0 or self.global_step != "means" or self.contact is not None or self.held is not None:
            return None
        arrays = projection.ProjectionArrays.of(pattern)
        poses = Poses(*projection.carried(arrays, pattern.n_vertices, raw, weights, iterations, self.anderson,
                                          self.momentum))
        if not (np.isfinite(poses.rot).all() and np.isfinite(poses.pos).all()):
            raise DivergenceError(f"correction ({self.label()}): the solver produced NaN/Inf in the carried frames")
        return None, poses, np.full(len(weights), iterations)  # corners: made from the poses where needed


@dataclass(frozen=True)
class HingeKinematic(PinHooks, RigidFrames, Solver):
    """Gauss-Newton on the fold angles of a spanning tree: faces rigid, tree creases closed."""

    model: ClassVar[str] = "spring-hinge"
    name: ClassVar[str] = "kinematic"
    accepts: ClassVar[frozenset[str]] = frozenset({"pin", "contact"})
    max_pinned: ClassVar[int | None] = 1  # the tree's root: a pinned face is the root

    root: int = run_field(0)  # the face the keys hold still most often
    sides: Any = run_field(None)  # (N, K) each crease's side on every raw frame
    held: Any = run_field(None)  # with the pin effect: the pinned face's raw poses (`effects.pin.Held`)
    contact: Any = run_field(None)  # with the contact effect: a `contact_barrier.NewtonContact` each frame ends with

    def setting_problems(self, pattern) -> list[SettingProblem]:
        if pattern.n_faces > KINEMATIC_MAX_FACES:
            return [SettingProblem(("correction", "solver"), (
                f"kinematic handles up to {KINEMATIC_MAX_FACES} faces, this pattern has {pattern.n_faces}; "
                "use solver: projection"), KinematicError)]
        return []

    def prepare(self, pattern, raw, schedule) -> "HingeKinematic":
        """Crease sides followed from the first key along the raw frames, so a flat fold starts on its side."""
        from origami_anim.metrics.measure import continuous_fold_angles

        sides = np.sign(continuous_fold_angles(pattern, raw.corners(pattern), schedule.first_angles))
        return self.bind_pin(replace(self, root=schedule.root, sides=sides, contact=_newton_contact(pattern, self.effects)),
                             pattern, raw)

    def restricted(self, frames: slice):
        solver = super().restricted(frames)
        return solver if solver.sides is None else replace(solver, sides=solver.sides[frames])

    def init(self, pattern, start, frames: slice = slice(None)):
        from origami_anim.solvers import kinematic

        hint = None if self.sides is None else self.sides[frames]
        return _pinned(kinematic.KinematicState(pattern, self.pin_start(start, frames), self.root, hint), frames)

    def step(self, state, active=None) -> None:
        from origami_anim.solvers import kinematic

        kinematic.kinematic_step(state, active)

    def store(self, out, j: int, state) -> None:
        """With contact, each frame the tree angles reach is then reached by the Newton solver with the
        barrier from the last stored frame (`contact_barrier.close`): free of crossings, closed to 1e-10."""
        if self.contact is None:
            return super().store(out, j, state)
        from origami_anim.effects.contact_barrier import close

        if len(state.angles) != 1:
            raise CorrectionError("effects: contact reaches each frame from the one before: it needs carry: true")
        done = close(self.contact, state.corners()[0], self.root).poses()
        out[0][j], out[1][j] = done.rot[0], done.pos[0]
        if self.held is not None:  # the pinned face (the root: the closing never moved it) exactly at its raw pose
            self.held.store_poses(out[0][j], out[1][j], j)


NEWTON_BACKENDS = ("auto", "pardiso", "cholmod", "cholespy", "splu")


def _newton_contact(pattern, effects):
    """The contact effect's run state for the Newton solver (its barrier on x), or None without it."""
    term = next((t for t in effects if t.kind == "contact"), None)
    if term is None:
        return None
    from origami_anim.effects.contact_barrier import NewtonContact
    from origami_anim.effects.contact_pin import contact_for

    return NewtonContact(contact_for(pattern, term.thickness, effects), start_orders=term.start_orders)


@dataclass(frozen=True)
class HingeNewton(PinHooks, RigidFrames, Solver):
    """Levenberg-Marquardt over all face poses, sparse Cholesky: faces rigid, loops closed at scale."""

    model: ClassVar[str] = "spring-hinge"
    name: ClassVar[str] = "newton"
    accepts: ClassVar[frozenset[str]] = frozenset({"pin", "contact"})

    tolerance: float = setting(1e-9, "a gap > 0, in units of the sheet's size, every frame must reach, or the run "
                                     "is refused as not converged", gt=0)
    backend: str = setting("auto", " | ".join(NEWTON_BACKENDS), choices=NEWTON_BACKENDS)
    root: int = run_field(0)  # the face the keys hold still most often: the gauge
    sides: Any = run_field(None)  # (N, K) each crease's side on every raw frame
    holdable: Any = run_field(None)  # (K,) creases near flat on some raw frame: a step may hold them flat
    held: Any = run_field(None)  # with the pin effect: the pinned faces' raw poses (`effects.pin.Held`)
    contact: Any = run_field(None)  # with the contact effect: its `contact_barrier.NewtonContact` over the run

    def setting_problems(self, pattern) -> list[SettingProblem]:
        from origami_anim.solvers import newton

        found = newton.available_backends()
        if self.backend != "auto" and self.backend not in found:
            return [SettingProblem(("correction", "backend"), (
                f"{self.backend} is not installed here (available: {', '.join(found)}); use backend: auto"))]
        return []

    def prepare(self, pattern, raw, schedule) -> "HingeNewton":
        """As the kinematic solver: the root face held, each crease's side followed along the raw
        frames; and the creases near flat on any of them, which a step may have to hold flat."""
        from origami_anim.metrics.measure import continuous_fold_angles
        from origami_anim.solvers import newton

        angles = continuous_fold_angles(pattern, raw.corners(pattern), schedule.first_angles)
        prepared = replace(self, root=schedule.root, sides=np.sign(angles), holdable=newton.holdable_creases(angles),
                           contact=_newton_contact(pattern, self.effects))
        return self.bind_pin(prepared, pattern, raw)

    def restricted(self, frames: slice):
        solver = super().restricted(frames)
        return solver if solver.sides is None else replace(solver, sides=solver.sides[frames])

    def init(self, pattern, start, frames: slice = slice(None)):
        from origami_anim.solvers import newton

        hint = None if self.sides is None else self.sides[frames]
        backend = None if self.backend == "auto" else self.backend
        prestart = self.held is None and self.contact is None  # the projection's iterations would move pinned faces
        state = newton.NewtonState(pattern, self.pin_start(start, frames), self.root, hint, backend, self.holdable,
                                   prestart)
        if self.held is not None:
            state.fixed = self.held.faces  # the pinned faces: steps leave them where they are, as the root
        if self.contact is not None:  # with pin too: its PinnedContact moves only the others
            self.contact.begin(state)
        return _pinned(state, frames)

    def step(self, state, active=None) -> None:
        if self.contact is not None:
            from origami_anim.effects.contact_barrier import barrier_step

            barrier_step(state, self.contact, active)
            return
        from origami_anim.solvers import newton

        newton.newton_step(state, active)

    def finish(self, pattern, state):
        self.check_converged(state)
        return super().finish(pattern, state)

    def store(self, out, j: int, state) -> None:
        if self.contact is not None:  # the iterations' steps may not have settled a frame that contact moved
            from origami_anim.effects.contact_barrier import settle

            settle(state, self.contact)
        self.check_converged(state, first_frame=j)
        if self.contact is not None:
            self.contact.finish(state)
        super().store(out, j, state)

    def check_converged(self, state, first_frame: int = 0) -> None:
        from origami_anim.solvers import newton

        newton.check_converged(state, self.tolerance, first_frame)

    def describe_stability(self) -> str:
        return f"{self.name}: no step size; Levenberg-Marquardt damping adapted per frame, gap to {self.tolerance:g}"


# ------------------------------------------------------------------ spring-mesh
@dataclass(frozen=True)
class MeshExplicit(PinHooks, DeformingFrames, DynamicsSolver):
    """The spring-mesh model (faces deform) by symplectic Euler; sub-steps an unstable dt or refuses it."""

    model: ClassVar[str] = "spring-mesh"
    name: ClassVar[str] = "explicit"
    explicit: ClassVar[bool] = True
    accepts: ClassVar[frozenset[str]] = frozenset({"gravity", "pin"})

    stability: str = _stability_policy()
    held: Any = run_field(None)  # with the pin effect: the pinned faces' raw corners (`effects.pin.Held`)

    def stability_check(self, pattern):
        from origami_anim.solvers import spring_mesh

        return spring_mesh.check_stability(pattern, self.stiffness, self.damping, self.dt)

    def init(self, pattern, start, frames: slice = slice(None)):
        from origami_anim.solvers import spring_mesh

        return _pinned(spring_mesh.MeshState(pattern, corners=self.pin_start(start, frames)), frames)

    def substep(self, state, h: float, active) -> None:
        from origami_anim.solvers import spring_mesh

        spring_mesh.explicit_step(state, self.stiffness, self.damping, h, self.frame_gravity(state), active)
        if self.held is not None:
            self.held.hold_mesh(state, state.pin_frames)


@dataclass(frozen=True)
class MeshSemiImplicit(PinHooks, DeformingFrames, DynamicsSolver):
    """The spring-mesh model with each corner's own springs implicit: stable at any dt."""

    model: ClassVar[str] = "spring-mesh"
    name: ClassVar[str] = "semi-implicit"
    accepts: ClassVar[frozenset[str]] = frozenset({"gravity", "pin"})

    held: Any = run_field(None)  # with the pin effect: the pinned faces' raw corners (`effects.pin.Held`)

    def init(self, pattern, start, frames: slice = slice(None)):
        from origami_anim.solvers import spring_mesh

        return _pinned(spring_mesh.MeshState(pattern, corners=self.pin_start(start, frames)), frames)

    def substep(self, state, h: float, active) -> None:
        from origami_anim.solvers import spring_mesh

        spring_mesh.semi_implicit_step(state, self.stiffness, self.damping, h, self.frame_gravity(state), active)
        if self.held is not None:
            self.held.hold_mesh(state, state.pin_frames)


ALL = (HingeExplicit, HingeSemiImplicit, HingeProjection, HingeKinematic, HingeNewton, MeshExplicit, MeshSemiImplicit)
