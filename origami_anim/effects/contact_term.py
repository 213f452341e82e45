"""The `contact` effect's term: thickness, as a scene file or a script gives it.

`effects: [{contact: {thickness: T}}]`: every corrected frame is reached from the previous one
without any face passing through another, with layers held about T apart (T in the pattern's
units). The operator itself is `effects.contact.Contact` (it loads ipctk; this module does not,
so reading a scene file stays light).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from origami_anim.errors import SettingProblem

RESOLVE_EVERY = 5
"""Contact acts after every this many solver iterations of a frame, and once when the frame ends."""


@dataclass(frozen=True)
class ContactEffect:
    kind: ClassVar[str] = "contact"
    thickness: float  # the paper's thickness, in the pattern's units
    start_orders: tuple = ()  # the first key's stated face orders: a flat folded start is stacked by them

    @classmethod
    def from_params(cls, params) -> "ContactEffect":
        return cls(float(params.get("thickness", math.nan)))

    def problems(self, where: tuple) -> list[SettingProblem]:
        if not (math.isfinite(self.thickness) and self.thickness > 0):
            return [SettingProblem(where + ("thickness",), "thickness must be a length > 0 in the pattern's units, "
                                   "e.g. 0.005 for a unit sheet")]
        return []

    @staticmethod
    def refusal(solver_name: str) -> str:
        return (f"contact moves rigid faces: it needs the spring-hinge model with solver projection, explicit or "
                f"semi-implicit, not {solver_name}")

    @staticmethod
    def loop_problems(correction) -> list[SettingProblem]:
        """What contact refuses in the iteration loop around the solver."""
        if not correction.carry:
            return [SettingProblem(("correction", "carry"), "contact reaches each frame from the one before: "
                                   "it needs carry: true")]
        return []
