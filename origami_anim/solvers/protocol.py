"""The one shape every solver has (see the package docstring for how to add one).

A solver is a frozen dataclass: its fields made with `setting()` are its settings (what a scene
file's `correction:` mapping may hold for it, with their ranges); fields marked `RUN` are filled
in for one run (`with_effects`, `prepare`) and are never settings. Kernels (the modules beside
this one) are imported where they are used, so reading a scene file loads no solver kernel.
"""
from __future__ import annotations

from dataclasses import Field, dataclass, field, fields, replace
from typing import Any, ClassVar

import numpy as np

from origami_anim.errors import SettingProblem, StabilityError

RUN = {"run": True}
"""Field metadata: bound for one run (effects, sub-steps, crease sides), not a setting."""

MAX_SUBSTEPS = 10_000
"""Beyond this many explicit sub-steps per step (a 1e-8 face needs millions) the run is refused:
it would grind for hours without a word."""


def setting(default, description: str, **constraints) -> Any:
    """A solver setting: its default, what is allowed (said in errors), and pydantic-style bounds
    (gt, ge, lt, le) or `choices=(...)`, from which the scene-file schema is derived."""
    return field(default=default, metadata={"description": description, "constraints": constraints})


def run_field(default=None) -> Any:
    return field(default=default, repr=False, compare=False, metadata=RUN)


@dataclass(frozen=True)
class Solver:
    """Settings of one model/solver pair and the steps that use them.

    The protocol, for a run over frames of `pattern`:
        problems(pattern)            what a run would refuse (validate refuses it first)
        prepare(pattern, raw, schedule) -> solver bound to this run (sub-steps, crease sides, ...)
        init(pattern, start, frames) -> state of those frames
        step(state, active)          one iteration, in place, on all frames or the `active` ones
        corners(state)               (N, C, 3); rigid solvers also poses(state)
    """

    model: ClassVar[str]
    name: ClassVar[str]
    rigid: ClassVar[bool] = True  # faces stay rigid: the state has poses
    dynamic: ClassVar[bool] = False  # integrates forces over a time step
    accepts: ClassVar[frozenset[str]] = frozenset()  # the effect kinds it can be assembled with
    bench_variants: ClassVar[tuple[dict, ...]] = ()  # settings `bench` also runs, each its own rows

    effects: tuple = run_field(())

    # ------------------------------------------------------------ settings
    @classmethod
    def settings_fields(cls) -> list[Field]:
        return [f for f in fields(cls) if "description" in f.metadata]

    @classmethod
    def key(cls) -> tuple[str, str]:
        return (cls.model, cls.name)

    def settings(self) -> dict:
        return {f.name: getattr(self, f.name) for f in self.settings_fields()}

    def with_effects(self, terms) -> "Solver":
        """This solver assembled with the scene's effect terms (once, when the scene is built)."""
        return replace(self, effects=tuple(terms))

    # ------------------------------------------------------------ checks
    def problems(self, pattern, effects=None) -> list[SettingProblem]:
        """Everything a run of this solver on `pattern` with `effects` (default: its own) would refuse."""
        effects = self.effects if effects is None else tuple(effects)
        out = []
        for i, term in enumerate(effects):
            where = ("effects", i, term.kind)
            own = term.problems(where)
            out += own
            if not own and term.kind not in self.accepts:
                out.append(SettingProblem(where, term.refusal(self.name)))
        return out + self.setting_problems(pattern)

    def setting_problems(self, pattern) -> list[SettingProblem]:
        return []

    # ------------------------------------------------------------ one run
    def prepare(self, pattern, raw, schedule) -> "Solver":
        """This solver bound to one run over `raw` (Poses) with `schedule`; by default itself."""
        return self

    def restricted(self, frames: slice) -> "Solver":
        """This prepared solver for the frames `frames` of its run alone (one chunk of a run, its
        frames renumbered from 0): per-frame tables that `prepare` made are cut to them."""
        return self

    @property
    def splittable(self) -> bool:
        """Whether chunks of frames (keys to keys when carried) may be corrected apart; an effect
        that follows the sheet from frame to frame (contact) keeps a run whole."""
        return not any(t.kind == "contact" for t in self.effects)

    def effect_seconds(self) -> dict[str, float]:
        """After a run of the prepared solver: wall seconds spent in each effect that keeps its own
        clock (effects computed inside the solver's own step, as gravity, have none)."""
        return {}

    def carry_mark(self):
        """What a carried run holds from frame to frame besides the correction (an effect's state,
        as contact's last corrected sheet), to come back to with `carry_rewind` and correct a
        segment again; None when it holds nothing (then a segment is never corrected twice)."""
        run = getattr(self, "contact", None)
        return None if run is None else run.mark()

    def carry_rewind(self, mark) -> None:
        self.contact.rewind(mark)

    def describe_stability(self) -> str:
        """What the prepared solver found about its step size and did."""
        return f"{self.name}: no step size, unconditionally stable"

    @property
    def substeps_per_step(self) -> int:
        return 1

    def init(self, pattern, start, frames: slice = slice(None)):
        raise NotImplementedError

    def step(self, state, active=None) -> None:
        raise NotImplementedError

    def corners(self, state) -> np.ndarray:
        return state.corners()

    @classmethod
    def label(cls) -> str:
        return f"{cls.model}/{cls.name}"


class RigidFrames:
    """For solvers whose faces stay rigid: frames are Poses, a carried correction a rigid motion."""

    rigid = True

    def frames(self, pattern, raw):
        return raw

    def poses(self, state):
        return state.poses()

    def finish(self, pattern, state):
        return state.corners(), state.poses()

    def no_correction(self, raw):
        d_rot = np.zeros_like(raw.rot[0])
        d_rot[:, 3] = 1.0
        return d_rot, np.zeros_like(raw.pos[0])

    def carried_start(self, raw, j: int, correction, weight, toward=None):
        """Frame j's raw pose moved by `weight` of the carried correction (slerped from identity, or
        from the correction `toward`, the next key's as corrected: the rest of the way is its)."""
        from origami_anim.interpolation import slerp
        from origami_anim.model.poses import Poses, quat_multiply

        d_rot, d_pos = correction
        key_rot, key_pos = self.no_correction(raw) if toward is None else toward
        w = np.array([weight])
        start_rot = quat_multiply(slerp(key_rot, d_rot, w)[0], raw.rot[j])
        return Poses(start_rot[None], (raw.pos[j] + key_pos + w[0] * (d_pos - key_pos))[None])

    def carried_corners(self, pattern, out, frames: slice) -> np.ndarray:
        """Corners (n, C, 3) of the stored frames `frames` of a carried run's output."""
        from origami_anim.model.poses import Poses

        return Poses(out[0][frames], out[1][frames]).corners(pattern)

    def new_output(self, raw):
        return raw.rot.copy(), raw.pos.copy()

    def copy_frames(self, out, frames: slice):
        """Copies of the stored frames `frames` of a carried run's output (`put_frames` puts them back)."""
        return out[0][frames].copy(), out[1][frames].copy()

    def put_frames(self, out, part, frames: slice) -> None:
        out[0][frames], out[1][frames] = part

    def store(self, out, j: int, state) -> None:
        done = state.poses()
        out[0][j], out[1][j] = done.rot[0], done.pos[0]

    def correction_of(self, raw, j: int, out):
        from origami_anim.model.poses import quat_conjugate, quat_multiply

        d_rot = quat_multiply(out[0][j], quat_conjugate(raw.rot[j]))
        d_rot = np.where(d_rot[:, 3:] < 0, -d_rot, d_rot)  # the short way: a correction is a small turn
        return d_rot, out[1][j] - raw.pos[j]

    def carried_result(self, pattern, out):
        """(None, poses): the corners are the poses' own, made where they are needed (`correct`)."""
        from origami_anim.model.poses import Poses

        return None, Poses(*out)


class DeformingFrames:
    """For solvers whose faces deform: frames are corners, a carried correction each corner's offset."""

    rigid = False

    def frames(self, pattern, raw):
        return raw.corners(pattern)

    def finish(self, pattern, state):
        return state.corners(), None

    def no_correction(self, raw):
        return np.zeros_like(raw[0])

    def carried_start(self, raw, j: int, correction, weight, toward=None):
        key = 0.0 if toward is None else toward
        return (raw[j] + key + weight * (correction - key))[None]

    def carried_corners(self, pattern, out, frames: slice) -> np.ndarray:
        return out[frames]

    def new_output(self, raw):
        return raw.copy()

    def copy_frames(self, out, frames: slice):
        return out[frames].copy()

    def put_frames(self, out, part, frames: slice) -> None:
        out[frames] = part

    def store(self, out, j: int, state) -> None:
        out[j] = state.corners()[0]

    def correction_of(self, raw, j: int, out):
        return out[j] - raw[j]

    def carried_result(self, pattern, out):
        return out, None


@dataclass(frozen=True)
class DynamicsSolver(Solver):
    """Integrates spring forces over a time step; takes gravity."""

    dynamic: ClassVar[bool] = True
    accepts: ClassVar[frozenset[str]] = frozenset({"gravity"})
    explicit: ClassVar[bool] = False  # conditionally stable: checked against the stability bound

    # Upper bounds (issue 9): with dt <= 10 the implicit systems stay solvable (k dt^2 <= 1e8); 1e308 overflowed.
    stiffness: float = setting(1.0, "a number > 0, at most 1e6", gt=0, le=1e6)
    damping: float = setting(1.0, "a number >= 0, at most 1e6", ge=0, le=1e6)
    dt: float = setting(0.01, "a time step > 0, at most 10, e.g. 0.01", gt=0, le=10.0)
    substeps: int = run_field(1)
    stability_note: str = run_field("")
    gravity: Any = run_field(None)  # the acceleration (3,), None without gravity; a `sag` is turned into one by prepare
    gravity_scale: Any = run_field(None)  # (N,) share of `gravity` each frame of the run feels (the carry weights), None: all

    def __post_init__(self):
        if self.gravity is None:
            vectors = [np.asarray(t.vector, dtype=float) for t in self.effects
                       if t.kind == "gravity" and t.vector is not None]
            object.__setattr__(self, "gravity", vectors[0] if vectors else None)

    def with_effects(self, terms) -> "Solver":
        return replace(self, effects=tuple(terms), gravity=None)

    @property
    def substeps_per_step(self) -> int:
        return self.substeps

    def describe_stability(self) -> str:
        return self.stability_note or (f"{self.name}: dt {self.dt:g}, each face's own springs taken implicitly: "
                                       "stable at any dt")

    def stability_check(self, pattern):
        """The explicit-Euler bound for this pattern (explicit solvers only)."""
        raise NotImplementedError

    def setting_problems(self, pattern) -> list[SettingProblem]:
        if not self.explicit:
            return []
        from origami_anim.solvers.spring_hinge import STABILITY_MARGIN

        check = self.stability_check(pattern)
        where = ("correction", "dt")
        if check.substeps > MAX_SUBSTEPS:
            return [SettingProblem(where, (
                f"{self.dt:g} would need {check.substeps} explicit sub-steps per step (stability bound "
                f"{check.bound:.3g} for this pattern's stiffest face at k {self.stiffness:g}, D {self.damping:g}), more "
                f"than the {MAX_SUBSTEPS} a run can afford; use solver: semi-implicit, projection or kinematic, "
                f"or dt < {MAX_SUBSTEPS * check.bound * STABILITY_MARGIN:.3g}"), StabilityError)]
        if not check.stable and getattr(self, "stability", "substep") == "refuse":
            return [SettingProblem(where, (
                f"{self.dt:g} exceeds the explicit-Euler stability bound {check.bound:.3g} for this pattern "
                f"(4 / (mu (D + sqrt(D^2 + 4 k / mu))) with stiffest face rate mu {check.rate:.3g}, D {self.damping:g}, "
                f"k {self.stiffness:g}); use dt < {check.bound:.3g}, or stability: substep, or solver: semi-implicit "
                "or projection"), StabilityError)]
        return []

    def prepare(self, pattern, raw, schedule) -> "Solver":
        solver = self.with_gravity(pattern, schedule, None if raw is None else raw.n_frames)
        if not self.explicit:
            return solver
        check = solver.stability_check(pattern)
        return replace(solver, substeps=check.substeps, stability_note=check.describe())

    def with_gravity(self, pattern, schedule=None, n_frames=None) -> "Solver":
        """This solver with its gravity term's acceleration for `pattern` (a `sag` needs the pattern)
        and, given the run's `schedule`, the share of it each of its `n_frames` frames feels: its
        carry weight, so gravity fades out toward each key as the carried correction does and a key
        (and its held copies, weight 0) feels none: keys are the animator's, met as written."""
        term = next((t for t in self.effects if t.kind == "gravity"), None)
        if term is None:
            return self
        scale = None if schedule is None else np.asarray(schedule.carry_weights[:n_frames], dtype=float)
        return replace(self, gravity=term.acceleration_vector(pattern, self.stiffness), gravity_scale=scale)

    def restricted(self, frames: slice) -> "Solver":
        solver = super().restricted(frames)
        if self.gravity_scale is None:
            return solver
        return replace(solver, gravity_scale=self.gravity_scale[frames])

    def frame_gravity(self, state):
        """The acceleration on each frame of `state` (the run's frames `state.pin_frames`): (3,), or
        (n, 1, 3) scaled per frame; None without gravity (the bare step is untouched)."""
        if self.gravity is None or self.gravity_scale is None:
            return self.gravity
        return self.gravity * self.gravity_scale[state.pin_frames][:, None, None]

    def step(self, state, active=None) -> None:
        h = self.dt / self.substeps
        for _ in range(self.substeps):
            self.substep(state, h, active)

    def substep(self, state, h: float, active) -> None:
        raise NotImplementedError
