"""The scene: a crease pattern, keyframe specifications, settings and effects.

Plain immutable data, built by `scene_file.load_scene` from YAML or directly in Python. Angles
here are in degrees (as in files); everything downstream converts to radians once.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Mapping

import numpy as np

from origami_anim.effects import EFFECT_TERMS, terms
from origami_anim.errors import CorrectionError
from origami_anim.model.pattern import CreasePattern
from origami_anim.solvers import MODELS as SOLVER_MODELS, SOLVERS as SOLVER_CLASSES, Solver, catalog, solver_class, solver_names

INTERPOLATIONS = ("linear", "nlerp", "slerp", "fold-angles")
MODELS = SOLVER_MODELS
SOLVERS = solver_names()
STABILITY_POLICIES = catalog.STABILITY_POLICIES
EFFECTS = tuple(EFFECT_TERMS)
LOOP_SETTINGS = ("iterations", "until_gap", "max_iterations", "carry")
"""The settings of the iteration loop around any solver (the rest belong to the solver)."""
EASINGS = ("linear", "ease-in", "ease-out", "ease-in-out")


@dataclass(frozen=True)
class AnimationSettings:
    inbetweens: int = 60
    fps: int = 30
    interpolation: str = "slerp"
    easing: str = "linear"  # timing of each segment's in-betweens (interpolate.EASING), never their shape
    hold: float = 0.0  # seconds every key is held for (repeated frames), unless the key says otherwise


@dataclass(frozen=True)
class Correction:
    """How frames are corrected: a solver object (its own settings; None for `model: none`) and the
    iteration loop around it. `model` and `solver` name the registered pair; a solver setting reads
    as an attribute too (`correction.dt`), and `with_` takes the flat names a scene file uses."""

    method: Solver | None = field(default_factory=lambda: solver_class("spring-hinge")())
    iterations: int = 10
    until_gap: float | None = None  # `iterations: {until: gap, max: n}`: stop once the worst gap is below
    max_iterations: int = 1000
    carry: bool = True

    @property
    def model(self) -> str:
        return "none" if self.method is None else self.method.model

    @property
    def solver(self) -> str | None:
        return None if self.method is None else self.method.name

    def __getattr__(self, name: str):  # a solver setting, e.g. correction.dt
        method = self.__dict__.get("method")
        if method is not None and not name.startswith("_") and name in method.settings():
            return getattr(method, name)
        raise AttributeError(f"{type(self).__name__!s} has no attribute {name!r}" + (
            f" (solver {method.label()} has settings: {', '.join(method.settings()) or 'none'})" if method else ""))

    @classmethod
    def from_flat(cls, model: str = "spring-hinge", solver: str | None = None, **flat) -> "Correction":
        """From the flat names of a scene file's `correction:` mapping; the solver defaults by model."""
        return cls(method=None).with_(model=model, solver=solver, **flat)

    def with_(self, **changes) -> "Correction":
        """A copy with loop settings and solver settings changed by name. A new model or solver
        keeps the settings the new solver shares with the old one (dt from explicit to
        semi-implicit); a model without `solver` keeps the solver if the model has it, else its default."""
        loop = {k: changes.pop(k) for k in LOOP_SETTINGS if k in changes}
        model = changes.pop("model", self.model)
        name = changes.pop("solver", None) or (self.solver if (model, self.solver) in SOLVER_CLASSES else None)
        method = self.method
        if model == "none":
            if changes:
                raise CorrectionError(f"correction: model none corrects nothing and takes no solver settings "
                                      f"(got {', '.join(changes)})")
            method = None
        elif method is None or (model, name) != method.key():
            cls = solver_class(model, name)
            names = {f.name for f in cls.settings_fields()}
            kept = {k: v for k, v in (method.settings() if method else {}).items() if k in names}
            method = cls(**kept, effects=method.effects if method else ())
        if changes:
            own = method.settings()
            unknown = [k for k in changes if k not in own]
            if unknown:
                raise CorrectionError(_not_a_setting(unknown[0], method))
            method = replace(method, **changes)
        return replace(self, method=method, **loop)

    def as_dict(self) -> dict:
        """The flat settings, as a scene file's `correction:` mapping holds them."""
        out = {"model": self.model, "solver": self.solver, "iterations": self.iterations,
               "until_gap": self.until_gap, "max_iterations": self.max_iterations, "carry": self.carry}
        return {**out, **(self.method.settings() if self.method else {})}


def _not_a_setting(name: str, method: Solver) -> str:
    owners = [f"{m}/{s}" for (m, s), cls in SOLVER_CLASSES.items() if name in {f.name for f in cls.settings_fields()}]
    where = f"; it is a setting of {', '.join(owners)}" if owners else ""
    return (f"correction.{name}: not a setting of solver {method.label()} (its settings: "
            f"{', '.join(method.settings()) or 'none'}){where}")


def CorrectionSettings(**flat) -> Correction:  # noqa: N802 (the old class name, kept callable)
    """Deprecated: the flat bag of every solver's settings. Use `Correction.from_flat(**flat)` (or
    `Correction(method=HingeExplicit(dt=...))`); this still works and warns."""
    warnings.warn("CorrectionSettings is deprecated: use origami_anim.Correction.from_flat(...) or "
                  "Scene.with_correction(...)", DeprecationWarning, stacklevel=2)
    return Correction.from_flat(**flat)


@dataclass(frozen=True)
class Effect:
    """A physical effect the scene asks for; nothing else is simulated."""

    kind: str
    params: Mapping[str, object] = field(default_factory=dict)


@dataclass(frozen=True)
class FacePose:
    quaternion: tuple[float, float, float, float]  # scalar-last, unit
    position: tuple[float, float, float]


@dataclass(frozen=True)
class KeyframeSpec:
    """One keyframe as written: fold angles (degrees) and/or explicit face poses, or `pose: flat`.

    `interpolation`, `inbetweens` and `easing` apply to the segment that starts at this key (as
    Blender's keys own the segment after them); `hold` is the seconds the key itself stays on screen
    (repeated frames) before its segment starts. None means the scene's default.

    A driven key (`solve="rest"`, or any `fold`) holds the creases `fold_angles` lists and finds the
    others so the key closes (model/closure.py). `fold` is the fraction of every crease's target
    angle (`fold_targets` in degrees by crease, else M -180 and V +180) the key starts the others
    from, `fold_except` the fraction of particular creases, held there as if listed.
    """

    name: str = ""
    fold_angles: Mapping[str, float] = field(default_factory=dict)
    faces: Mapping[int, FacePose] = field(default_factory=dict)
    flat: bool = False
    root: int = 0
    solve: str = "none"  # "rest": the creases fold_angles does not list are solved so the key closes
    fold: float | None = None
    fold_except: Mapping[str, float] = field(default_factory=dict)
    fold_targets: Mapping[str, float] | None = None
    interpolation: str | None = None
    inbetweens: int | None = None
    easing: str | None = None
    hold: float | None = None
    face_orders: tuple = ()  # FOLD faceOrders [f, g, s] of this key's flat stacks (io/face_orders.py)

    @property
    def driven(self) -> bool:
        return self.solve == "rest" or self.fold is not None


@dataclass(frozen=True)
class Scene:
    name: str
    pattern: CreasePattern
    keyframes: tuple[KeyframeSpec, ...]
    animation: AnimationSettings = AnimationSettings()
    correction: Correction = field(default_factory=Correction)
    effects: tuple[Effect, ...] = ()
    source: Path | None = None

    def __post_init__(self):
        # Effects are assembled into the solver here, once, whenever a scene is made or replaced.
        method = self.correction.method
        if method is not None:
            assembled = method.with_effects(self._terms())
            object.__setattr__(self, "correction", replace(self.correction, method=assembled))

    def _terms(self) -> tuple:
        """The effects' terms; contact also takes the first key's stated face orders (its start)."""
        first = self.keyframes[0].face_orders if self.keyframes else ()
        return tuple(replace(t, start_orders=tuple(first)) if first and t.kind == "contact" else t
                     for t in terms(self.effects))

    def problems(self) -> list:
        """What a run of this scene would refuse: its solver's and effects' `SettingProblem`s."""
        method = self.correction.method
        if method is None:
            return []
        loop = [p for t in method.effects for p in getattr(t, "loop_problems", lambda c: [])(self.correction)]
        return method.problems(self.pattern) + loop

    def with_correction(self, **changes) -> "Scene":
        """A copy with correction settings changed by their scene-file names (`solver=`, `dt=`, ...)."""
        return replace(self, correction=self.correction.with_(**changes))

    def segment_inbetweens(self) -> np.ndarray:
        """In-between frame count of each segment (K - 1,)."""
        return np.array([k.inbetweens if k.inbetweens is not None else self.animation.inbetweens
                         for k in self.keyframes[:-1]], dtype=np.int64)

    def segment_interpolation(self) -> tuple[str, ...]:
        return tuple(k.interpolation or self.animation.interpolation for k in self.keyframes[:-1])

    def segment_easing(self) -> tuple[str, ...]:
        return tuple(k.easing or self.animation.easing for k in self.keyframes[:-1])

    def key_holds(self) -> np.ndarray:
        """Extra frames each key is repeated for (K,): its hold in seconds at the scene's fps."""
        seconds = [k.hold if k.hold is not None else self.animation.hold for k in self.keyframes]
        return np.round(np.array(seconds, dtype=float) * self.animation.fps).astype(np.int64)

    @property
    def n_frames(self) -> int:
        return len(self.keyframes) + int(self.key_holds().sum()) + int(self.segment_inbetweens().sum())

    def to_yaml(self, path) -> Path:
        """Write this scene as a scene file (pattern inline) that loads back to an equal scene."""
        from origami_anim.io.scene_writer import save_scene

        return save_scene(self, path)
