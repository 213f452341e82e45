"""Solvers: one object per model/solver pair, one protocol, one registry.

A solver is a frozen dataclass holding its own settings (`HingeExplicit(dt=0.005)`); the
registry `SOLVERS` maps (model, solver name) to its class. The protocol (`protocol.Solver`):

    problems(pattern, effects=None) -> [SettingProblem]   what a run would refuse, located
    with_effects(terms) -> solver                         assembled with the scene's effects, once
    prepare(pattern, raw, schedule) -> solver             bound to one run (sub-steps, crease sides)
    init(pattern, start, frames) -> state                 start: Poses, or corners for a deforming model
    step(state, active)                                   one iteration in place (all frames or `active`)
    corners(state) -> (N, C, 3)                           and poses(state) for rigid solvers
    describe_stability() -> str                           what it found about its step size and did

`correction.correct` drives any of them the same way (one iteration loop, one carry loop: the
`RigidFrames` / `DeformingFrames` mixin says what a frame and a carried correction are).
`validate` runs `problems()` of the scene's solver, so a run refuses nothing validate let by.

Adding a solver: write its kernel in a module of its own here; in `catalog.py` add a frozen
dataclass subclassing `RigidFrames` or `DeformingFrames` and `Solver` (or `DynamicsSolver` for a
time-stepped one, which brings stiffness, damping, dt and gravity), with `model` and `name`,
its settings as `setting(default, "what is allowed", gt=..., le=..., choices=...)` fields,
`init` and `step` (plus `setting_problems` for what it cannot take, `prepare` for per-run
tables); add the class to `catalog.ALL`. The scene-file schema (`correction:` with
`solver: <name>`) is derived from the dataclass fields, so a new setting is one field here.

Effects (`origami_anim.effects`): a solver lists the effect kinds it takes in `accepts`, and
`with_effects` precomputes what its step needs (the dynamics solvers: the gravity vector, None
without gravity, so `effects: []` runs exactly the bare kernels); every other kind is refused
by `problems()` at the effect's own line.
"""
from __future__ import annotations

from origami_anim.errors import CorrectionError
from origami_anim.solvers.catalog import ALL
from origami_anim.solvers.protocol import MAX_SUBSTEPS, DynamicsSolver, Solver

SOLVERS: dict[tuple[str, str], type[Solver]] = {cls.key(): cls for cls in ALL}
"""(model, solver name) -> solver class."""

MODELS = ("spring-hinge", "spring-mesh", "none")
DEFAULT_SOLVER = {"spring-hinge": "projection", "spring-mesh": "explicit"}
"""The solver a model runs when none is named: `bench` shows projection on the gap/time Pareto front
for the rigid model; the paper's explicit solver for the spring-mesh model."""


def solver_names(model: str | None = None) -> tuple[str, ...]:
    names = [n for m, n in SOLVERS if model is None or m == model]
    return tuple(dict.fromkeys(names))


def solver_class(model: str, name: str | None = None) -> type[Solver]:
    """The registered class of `model`/`name` (the model's default solver if no name)."""
    name = name or DEFAULT_SOLVER.get(model)
    cls = SOLVERS.get((model, name))
    if cls is None:
        known = ", ".join(f"{m}/{v}" for m, v in SOLVERS)
        raise CorrectionError(f"correction: no solver {name!r} for model {model!r} (available: {known})")
    return cls


__all__ = ["DEFAULT_SOLVER", "MAX_SUBSTEPS", "MODELS", "SOLVERS", "DynamicsSolver", "Solver", "solver_class",
           "solver_names"]
