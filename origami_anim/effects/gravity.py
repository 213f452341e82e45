"""Gravity: a uniform acceleration on every mass (m g on each face, g on each corner).

In units a user can reason about: `sag` (the default form, `- gravity: {}` is sag 0.005) is the
gap gravity would open, as a share of the sheet's size, at the hinges of the face its springs hold
least well for its weight (the face with the fewest shared corners per unit mass), pulled straight
off them at rest: a corner spring k (mean - r) shared by two faces holds m g = k n gap / 2, so
    g = sag x sheet size x k x min over faces (n_shared / (2 m)).
No hinge opens more than about `sag` of the sheet under it; where a hinge can turn, a flap
swings down about it instead (the spring-hinge model has no bending stiffness), by what the
frame's iterations integrate. A uniform field moves a free sheet as one body (it falls, nothing
bends): gravity shows where something holds the paper, e.g. the pin effect.

Keys are the animator's: a frame feels its carry weight of the pull (`DynamicsSolver.frame_gravity`,
the share of the previous frame's correction it keeps: 0 on a key and its held copies, shrinking
toward the next key), so a key frame is met as written and the trail behind the path blends into
it (valley_gravity.yaml: up to 0.13 below the path, keys moved 0, worst step 1.63x raw).
The older form, `acceleration` (sheet units per s^2, 9.81 tore the default hinge: k = 1), still
runs as written.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from origami_anim.errors import SettingProblem

DEFAULT_SAG = 0.005
DEFAULT_DIRECTION = (0.0, 0.0, -1.0)
MAX_SAG = 0.5


@dataclass(frozen=True)
class Gravity:
    kind: ClassVar[str] = "gravity"
    vector: tuple[float, float, float] | None  # acceleration times the unit direction, sheet units per s^2
    sag: float | None = None  # the `sag` form: the vector follows from the pattern and the stiffness
    direction: tuple[float, float, float] = DEFAULT_DIRECTION  # unit

    @classmethod
    def from_params(cls, params) -> "Gravity":
        """From a scene's params: `vector` as the scene file gives it, `acceleration` and direction,
        else `sag` (default DEFAULT_SAG) and direction."""
        direction = np.asarray(params.get("direction", DEFAULT_DIRECTION), dtype=float)
        length = float(np.linalg.norm(direction))
        unit = tuple(float(x) for x in direction / length) if length > 0 else (math.nan,) * 3  # refused by problems()
        if "vector" in params:
            return cls(tuple(float(x) for x in params["vector"]))
        if "acceleration" in params and "sag" not in params:
            return cls(tuple(float(params["acceleration"]) * x for x in unit), direction=unit)
        return cls(None, float(params.get("sag", DEFAULT_SAG)), unit)

    def problems(self, where: tuple) -> list[SettingProblem]:
        if not np.isfinite(self.vector if self.vector is not None else self.direction).all():
            return [SettingProblem(where + ("direction",), "direction has length 0; give a nonzero direction "
                                   "[x, y, z], e.g. [0, 0, -1]")]
        if self.sag is not None and not 0 <= self.sag <= MAX_SAG:
            return [SettingProblem(where + ("sag",), f"sag is a share of the sheet's size, 0..{MAX_SAG:g}, e.g. "
                                   f"{DEFAULT_SAG:g}")]
        return []

    def acceleration_vector(self, pattern, stiffness: float) -> np.ndarray:
        """The acceleration (3,) this term gives a run of `pattern` at spring `stiffness`."""
        if self.vector is not None:
            return np.asarray(self.vector, dtype=float)
        return sag_acceleration(pattern, self.sag, stiffness) * np.asarray(self.direction)

    @staticmethod
    def refusal(solver_name: str) -> str:
        return (f"gravity is a force: it needs a dynamics solver (correction.solver: explicit or semi-implicit), "
                f"not {solver_name}")


def sag_acceleration(pattern, sag: float, stiffness: float) -> float:
    """g for which the least-held face's hinges open `sag` sheet sizes at rest (module docstring)."""
    shared = pattern.copy_count[pattern.vertex_of_corner] > 1
    n_shared = np.bincount(pattern.face_of_corner, shared, minlength=pattern.n_faces)
    held = n_shared > 0
    if not held.any():  # a single face: nothing holds it, it only falls
        return sag * pattern.sheet_size * stiffness
    return float(sag * pattern.sheet_size * stiffness * np.min(n_shared[held] / (2.0 * pattern.masses[held])))
