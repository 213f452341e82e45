"""The scene: a crease pattern, keyframe specifications, settings and effects.

Plain immutable data, built by `scene_file.load_scene` from YAML or directly in Python. Angles
here are in degrees (as in files); everything downstream converts to radians once.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Mapping

import numpy as np

from origami_anim.model.pattern import CreasePattern

INTERPOLATIONS = ("linear", "nlerp", "slerp", "fold-angles")
MODELS = ("spring-hinge", "spring-mesh", "none")
SOLVERS = ("explicit", "semi-implicit", "projection", "kinematic")
STABILITY_POLICIES = ("substep", "refuse")
EFFECTS = ("gravity",)
EASINGS = ("linear", "ease-in", "ease-out", "ease-in-out")


@dataclass(frozen=True)
class AnimationSettings:
    inbetweens: int = 60
    fps: int = 30
    interpolation: str = "slerp"
    easing: str = "linear"  # timing of each segment's in-betweens (interpolate.EASING), never their shape
    hold: float = 0.0  # seconds every key is held for (repeated frames), unless the key says otherwise


@dataclass(frozen=True)
class CorrectionSettings:
    model: str = "spring-hinge"
    solver: str = "projection"  # `bench` shows it on the gap/time Pareto front; explicit is the paper's
    iterations: int = 10
    until_gap: float | None = None  # `iterations: {until: gap, max: n}`: stop once the worst gap is below
    max_iterations: int = 1000
    stiffness: float = 1.0
    damping: float = 1.0
    dt: float = 0.01
    rotation_share: float = 0.7
    relaxation: float = 1.0  # projection solver's over-relaxation factor
    momentum: float = 0.7  # projection solver's heavy-ball acceleration (0: plain alternating projection)
    carry: bool = True
    stability: str = "substep"  # explicit solvers: split an unstable dt into sub-steps, or refuse

    def with_(self, **changes) -> "CorrectionSettings":
        return replace(self, **changes)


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
    """

    name: str = ""
    fold_angles: Mapping[str, float] = field(default_factory=dict)
    faces: Mapping[int, FacePose] = field(default_factory=dict)
    flat: bool = False
    root: int = 0
    interpolation: str | None = None
    inbetweens: int | None = None
    easing: str | None = None
    hold: float | None = None


@dataclass(frozen=True)
class Scene:
    name: str
    pattern: CreasePattern
    keyframes: tuple[KeyframeSpec, ...]
    animation: AnimationSettings = AnimationSettings()
    correction: CorrectionSettings = CorrectionSettings()
    effects: tuple[Effect, ...] = ()
    source: Path | None = None

    def with_correction(self, **changes) -> "Scene":
        return replace(self, correction=replace(self.correction, **changes))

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
