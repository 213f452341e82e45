"""Effects: physical terms a solver is assembled with once, when the scene is built.

A scene lists the effects it wants (`Scene.effects`, as `Effect(kind, params)` records the file or
a script gives). Each kind has a term class here: a frozen dataclass built from those params by
`term(effect)`, with `problems()` for what is wrong with the effect itself. A solver says which
kinds it takes (`Solver.accepts`); `Solver.with_effects(terms)` returns the solver assembled with
them, and any other kind is refused by `Solver.problems` at validate time, at the effect's line.
A scene without effects runs the bare solver: nothing is looked up inside the iteration loop.

To add an effect (pinning, contact, ...): write its term class in a module of its own here with
`kind`, its parameters and `problems()`, register it in `EFFECT_TERMS`, give its scene-file schema
in `io/scene_file.py` (`EffectEntry`), and teach the solvers that take it (their `accepts` and what
`with_effects` precomputes for their step).
"""
from __future__ import annotations

from dataclasses import dataclass

from origami_anim.effects.contact_term import ContactEffect
from origami_anim.effects.gravity import Gravity
from origami_anim.effects.pin import Pin
from origami_anim.errors import SettingProblem

EFFECT_TERMS = {Gravity.kind: Gravity, ContactEffect.kind: ContactEffect, Pin.kind: Pin}
"""Effect kind -> its term class."""


def term(effect):
    """The term of one `Effect(kind, params)` (an unknown kind becomes a term that says so)."""
    cls = EFFECT_TERMS.get(effect.kind)
    return UnknownEffect(effect.kind) if cls is None else cls.from_params(effect.params)


@dataclass(frozen=True)
class UnknownEffect:
    kind: str

    def problems(self, where: tuple) -> list[SettingProblem]:
        return [SettingProblem(where, f"unknown effect {self.kind!r}; allowed: {', '.join(EFFECT_TERMS)}")]


def terms(effects) -> tuple:
    return tuple(term(e) for e in effects)


__all__ = ["EFFECT_TERMS", "ContactEffect", "Gravity", "Pin", "term", "terms"]
