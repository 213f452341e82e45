"""Gravity: a uniform acceleration on every mass (m g on each face, g on each corner)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from origami_anim.errors import SettingProblem

DEFAULT_ACCELERATION = 9.81
DEFAULT_DIRECTION = (0.0, 0.0, -1.0)


@dataclass(frozen=True)
class Gravity:
    kind: ClassVar[str] = "gravity"
    vector: tuple[float, float, float]  # acceleration times the unit direction, sheet units per s^2

    @classmethod
    def from_params(cls, params) -> "Gravity":
        """From a scene's params: `vector` as the scene file gives it, else acceleration and direction."""
        if "vector" in params:
            return cls(tuple(float(x) for x in params["vector"]))
        g = float(params.get("acceleration", DEFAULT_ACCELERATION))
        direction = np.asarray(params.get("direction", DEFAULT_DIRECTION), dtype=float)
        length = float(np.linalg.norm(direction))
        if length == 0.0:
            return cls((math.nan, math.nan, math.nan))  # refused by problems()
        return cls(tuple(float(x) for x in g * direction / length))

    def problems(self, where: tuple) -> list[SettingProblem]:
        if not np.isfinite(self.vector).all():
            return [SettingProblem(where + ("direction",), "direction has length 0; give a nonzero direction "
                                   "[x, y, z], e.g. [0, 0, -1]")]
        return []

    @staticmethod
    def refusal(solver_name: str) -> str:
        return (f"gravity is a force: it needs a dynamics solver (correction.solver: explicit or semi-implicit), "
                f"not {solver_name}")
