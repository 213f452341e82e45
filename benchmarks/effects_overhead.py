"""With `effects: []`, a scene's correction costs what the bare solver costs (issue 8): ratio in one run.

Two solvers correct the same raw frames through the same `correct()`, interleaved repeat by repeat:

- scene: the registered solver as a scene with `effects: []` runs it (`HingeProjection`, the
  spring-hinge semi-implicit solver): its effect hooks are there and return at once;
- bare: a solver class made here with the same kernel calls and nothing else: no effect hooks, no
  effect fields (`BareProjection`, `BareSemiImplicit`).

So the ratio scene / bare is what the effects machinery costs a run without effects. Cases: the
projection solver carried (`carry: true`, its compiled frame loop), the projection solver on all
frames at once (`carry: false`) and the semi-implicit dynamics solver (`carry: false`), on the
Petal fold (keyframes/petal_fold.yaml: 16 faces, 183 frames) and on a 10,000-face Miura-ori
(`generators.miura_scene(100, 100)`, 10 frames). Times are CPU time per frame (one thread: the
machine is shared, and wall time moves with its load), each timed block repeating a run for about
0.2 s, median over `--repeats` blocks; the target is a
ratio within 1 +- 0.02, and the bare runs' spread (interquartile range over the median) says how
far the noise reaches. The outputs are checked identical.

    PYTHONPATH=$PWD python benchmarks/effects_overhead.py [--repeats 41] [--iterations 10]
"""
from __future__ import annotations

import os

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_name] = "1"  # before numpy loads: one core

import argparse  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import ClassVar  # noqa: E402

import numpy as np  # noqa: E402

from origami_anim.correction import correct  # noqa: E402
from origami_anim.interpolation import interpolate, schedule  # noqa: E402
from origami_anim.io.scene_file import load_scene  # noqa: E402
from origami_anim.model import generators  # noqa: E402
from origami_anim.model.keyframes import resolve_keyframes  # noqa: E402
from origami_anim.model.poses import Poses  # noqa: E402
from origami_anim.model.scene import Correction  # noqa: E402
from origami_anim.solvers.protocol import DynamicsSolver, RigidFrames, Solver  # noqa: E402

import record  # noqa: E402  (benchmarks/record.py)

ROOT = Path(__file__).resolve().parent.parent
TARGET = 0.02
BLOCK_SECONDS = 0.2
"""Each timed block repeats a run until it lasts about this long: a 3 ms run alone is below the noise."""


@dataclass(frozen=True)
class BareProjection(RigidFrames, Solver):
    """The projection solver's kernel calls alone (its defaults), as HingeProjection makes them."""

    model: ClassVar[str] = "spring-hinge"
    name: ClassVar[str] = "projection (bare)"

    def init(self, pattern, start, frames: slice = slice(None)):
        from origami_anim.solvers import projection

        return projection.ProjectionState(pattern, start)

    def step(self, state, active=None) -> None:
        from origami_anim.solvers import projection

        projection.projection_step(state, 1.0, active, 0.7, 0)

    def carried(self, pattern, raw, weights, iterations: int):
        from origami_anim.solvers import projection

        arrays = projection.ProjectionArrays.of(pattern)
        poses = Poses(*projection.carried(arrays, pattern.n_vertices, raw, weights, iterations, 0, 0.7))
        return poses.corners(pattern), poses, np.full(len(weights), iterations)


@dataclass(frozen=True)
class BareSemiImplicit(RigidFrames, DynamicsSolver):
    """The spring-hinge semi-implicit step alone (its defaults)."""

    model: ClassVar[str] = "spring-hinge"
    name: ClassVar[str] = "semi-implicit (bare)"

    def init(self, pattern, start, frames: slice = slice(None)):
        from origami_anim.solvers import spring_hinge

        return spring_hinge.DynamicsState(pattern, start)

    def substep(self, state, h: float, active) -> None:
        from origami_anim.solvers import spring_hinge

        spring_hinge.semi_implicit_step(state, self.stiffness, self.damping, h, 0.7, None, active)


CASES = (("projection, carry: true", "projection", True, BareProjection()),
         ("projection, carry: false", "projection", False, BareProjection()),
         ("semi-implicit, carry: false", "semi-implicit", False, BareSemiImplicit()))


def scenes():
    return {"Petal fold": load_scene(ROOT / "keyframes" / "petal_fold.yaml"),
            "Miura-ori 100 x 100": generators.miura_scene(100, 100, rhos=(0.3, 2.0), inbetweens=8)}


def measure(scene, solver: str, carry: bool, bare_solver, iterations: int, repeats: int) -> dict:
    settings = scene.correction.with_(model="spring-hinge", solver=solver, carry=carry, iterations=iterations)
    assert not settings.method.effects  # effects: []
    bare_settings = Correction(method=bare_solver, iterations=iterations, carry=carry)
    keys = resolve_keyframes(scene)
    raw, plan = interpolate(scene, keys), schedule(scene, keys)
    runs = {"scene": lambda: correct(scene.pattern, raw, plan, settings),
            "bare": lambda: correct(scene.pattern, raw, plan, bare_settings)}
    same = np.array_equal(runs["scene"]().corners, runs["bare"]().corners)  # also compiles and warms both
    start = time.process_time()
    runs["bare"]()
    batch = max(1, int(np.ceil(BLOCK_SECONDS / max(time.process_time() - start, 1e-6))))  # runs per timed block
    times = {k: [] for k in runs}
    for r in range(repeats):
        for label in (("scene", "bare") if r % 2 else ("bare", "scene")):  # alternate who goes first
            start = time.process_time()
            for _ in range(batch):
                runs[label]()
            times[label].append((time.process_time() - start) / batch)
    scene_ms, bare_ms = (1e3 * float(np.median(times[k])) / raw.n_frames for k in ("scene", "bare"))
    q75, q25 = np.percentile(times["bare"], [75, 25])
    return dict(faces=scene.pattern.n_faces, frames=raw.n_frames, scene_ms=scene_ms, bare_ms=bare_ms,
                ratio=scene_ms / bare_ms, spread=float((q75 - q25) / np.median(times["bare"])), identical=same)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=41)
    parser.add_argument("--iterations", type=int, default=10)
    record.add_arguments(parser)
    args = parser.parse_args()
    print(f"CPU ms per frame, one thread, median of {args.repeats} interleaved repeats, {args.iterations} iterations")
    print(f"{'scene':<20} {'case':<28} {'faces':>6} {'frames':>6} {'scene ms':>9} {'bare ms':>9} {'ratio':>7} "
          f"{'bare IQR':>8} {'same':>5}")
    worst, rows = 0.0, []
    for name, scene in scenes().items():
        for label, solver, carry, bare_solver in CASES:
            r = measure(scene, solver, carry, bare_solver, args.iterations, args.repeats)
            rows.append({**r, "scene": name, "case": label})
            worst = max(worst, abs(r["ratio"] - 1.0))
            print(f"{name:<20} {label:<28} {r['faces']:>6} {r['frames']:>6} {r['scene_ms']:>9.4f} {r['bare_ms']:>9.4f} "
                  f"{r['ratio']:>7.3f} {100 * r['spread']:>7.1f}% {str(r['identical']):>5} "
                  f"{'[met]' if abs(r['ratio'] - 1.0) <= TARGET else '[NOT met]'}", flush=True)
    print(f"target: with effects: [], time per frame within 2 % of the bare solver's: worst |ratio - 1| "
          f"{100 * worst:.1f} % {'[met]' if worst <= TARGET else '[NOT met]'}")
    record.write("effects_overhead", recorded_targets(rows, args.iterations), args)


def recorded_targets(rows: list[dict], iterations: int) -> list[record.Target]:
    """Issue 8's no-cost figure as benchmarks/results/effects_overhead.json records it: the case furthest from 1."""
    cases = [record.Case(what=f"{r['scene']}, {r['case']} (bare runs' spread {100 * r['spread']:.0f} %)",
                         figure=r["scene_ms"], baseline_figure=r["bare_ms"], met=abs(r["ratio"] - 1.0) <= TARGET)
             for r in rows]
    return record.headline("8.effects", f"correct() with effects: [] ({iterations} iterations), the furthest from the bare "
                           "solver", cases, unit="ms per frame (CPU)", goal=f"within {100 * TARGET:g} % of the bare solver's",
                           baseline="a bare solver class of the same kernel calls, no effect hooks",
                           by=lambda c: abs(record.over_baseline(c) - 1.0))


if __name__ == "__main__":
    main()
