"""What the spring-hinge solvers trade: semi-implicit against explicit dynamics, the explicit
step's stability limit measured against its bound, and the projection solver's over-relaxation.

    .venv/bin/python benchmarks/solvers.py [--repeats 5] [--quick]

Prints three tables (the figures quoted in the README and the issue-3 notes):
1. Petal fold, its 123 raw (slerp) frames, 10 iterations per frame, no carry: worst and mean
   gap left and milliseconds per frame, explicit (sub-stepped to its bound) and semi-implicit,
   for dt from 0.005 to 3.
2. The explicit step's stability: `stability_bound` against the dt where a perturbed closed
   fold starts to grow (bisection on growth over 600 steps), and the semi-implicit step at dt
   far past it.
3. Projection over-relaxation w: gap energy and worst gap left after 10 iterations, time per
   iteration, and whether the energy ever rose.
"""
import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from origami_anim import correct, interpolate, resolve_keyframes  # noqa: E402
from origami_anim.model import generators as gen  # noqa: E402
from origami_anim.metrics.gaps import gap_energy, gap_stats  # noqa: E402
from origami_anim.model.kinematics import forward  # noqa: E402
from origami_anim.model.pattern import CreasePattern  # noqa: E402
from origami_anim.solvers.projection import ProjectionState, projection_step  # noqa: E402
from origami_anim.io.scene_file import load_scene  # noqa: E402
from origami_anim.solvers.spring_hinge import DynamicsState, explicit_step, semi_implicit_step, stability_bound  # noqa: E402

PETAL = Path(__file__).resolve().parent.parent / "keyframes" / "petal_fold.yaml"


def median_ms(fn, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return 1000 * float(np.median(times)), out


def dynamics_table(scene, raw, repeats, dts):
    p = scene.pattern
    raw_gap = gap_stats(p, raw.corners(p))[0]
    print(f"1. petal fold, {raw.n_frames} raw frames (worst gap {raw_gap.max():.4f}, mean {raw_gap.mean():.4f}), "
          "10 iterations, carry off, k = D = 1")
    print(f"{'dt':>6} {'solver':14} {'substeps':>8} {'worst gap':>10} {'mean gap':>9} {'ms/frame':>9}")
    for dt in dts:
        for solver in ("explicit", "semi-implicit"):
            s = scene.correction.with_(solver=solver, dt=dt, carry=False, iterations=10)
            ms, result = median_ms(lambda: correct(scene, raw, s), repeats)
            gap = gap_stats(p, result.corners)[0]
            print(f"{dt:6g} {solver:14} {result.substeps:8d} {gap.max():10.4f} {gap.mean():9.4f} {ms / raw.n_frames:9.4f}")


def growth(pattern, start, step, dt, k, steps=600):
    state = DynamicsState(pattern, start)
    before = gap_stats(pattern, state.corners())[0].max()
    with np.errstate(all="ignore"):
        for _ in range(steps):
            step(state, k, 1.0, dt, 0.7)
    after = gap_stats(pattern, state.corners())[0].max()
    return after / before if np.isfinite(after) else np.inf


def measured_limit(pattern, start, k, lo, hi, rounds=22):
    for _ in range(rounds):
        mid = np.sqrt(lo * hi)
        lo, hi = (lo, mid) if growth(pattern, start, explicit_step, mid, k) > 1.0 else (mid, hi)
    return lo


def two_faces(x):
    return CreasePattern([[0, 0], [x, 0], [1, 0], [1, 1], [x, 1], [0, 1]], [[0, 1, 4, 5], [1, 2, 3, 4]], {(1, 4): "V"},
                         name=f"two faces, crease x={x}")


def stability_table(scene, quick):
    from conftest import perturbed

    cases = [(two_faces(0.5), None), (two_faces(0.1), None), (scene.pattern, resolve_keyframes(scene)[1].poses)]
    print("\n2. explicit stability (rotation share 0.7, D = 1): the bound and the measured limit "
          "(perturbed closed fold grows over 600 steps)")
    print(f"{'pattern':26} {'k':>6} {'m/(6D), D/k':>12} {'bound':>9} {'measured':>9} {'measured/bound':>14} "
          f"{'semi-implicit at 100x bound':>28}")
    for pattern, closed in cases:
        closed = closed or forward(pattern, np.full((1, pattern.n_creases), np.pi / 2))
        start = perturbed(closed, 1e-5, 1e-5, seed=1)
        for k in ((1.0,) if quick else (1.0, 1000.0)):
            bound = stability_bound(pattern, k, 1.0)
            notes = min(pattern.masses.min() / 6.0, 1.0 / k)
            limit = measured_limit(pattern, start, k, bound / 4, bound * 8)
            semi = growth(pattern, start, semi_implicit_step, 100 * bound, k)
            verdict = f"{'decays' if semi < 1 else 'GROWS'} ({semi:.1e})"
            print(f"{pattern.name[:26]:26} {k:6g} {notes:12.4g} {bound:9.4g} {limit:9.4g} {limit / bound:14.2f} "
                  f"{verdict:>28}")


def relaxation_table(scene, raw):
    from conftest import perturbed

    grid = gen.square_grid(8, 8)
    miura = gen.miura_ori(10, 10)
    cases = {
        "petal, 123 raw frames": (scene.pattern, raw),
        "petal, 13 perturbed frames": (scene.pattern, perturbed(raw[::10], 0.05, 0.2, seed=3)),
        "grid 8x8 pleated, perturbed": (grid, gen.perturbed(gen.folded_poses(grid, gen.grid_pleat_angles(grid, 1.0)[None]),
                                                             0.02, 0.1, seed=1)),
        "miura 10x10, perturbed": (miura, gen.perturbed(gen.folded_poses(miura, gen.miura_fold_angles(miura, np.array([1.0]))),
                                                         0.02, 0.1, seed=2)),
    }
    print("\n3. projection over-relaxation w, 10 iterations (E: gap energy, summed over frames)")
    print(f"{'case':28} {'w':>4} {'E10/E0':>9} {'worst10/worst0':>14} {'ms/iteration':>12} {'E rose':>7}")
    for name, (pattern, start) in cases.items():
        e0 = gap_energy(pattern, start.corners(pattern))
        g0 = gap_stats(pattern, start.corners(pattern))[0].max()
        for w in (0.5, 1.0, 1.2, 1.5, 1.7, 1.9):
            state = ProjectionState(pattern, start)
            energies, seconds = [e0], 0.0
            for _ in range(10):
                t = time.perf_counter()
                projection_step(state, w)
                seconds += time.perf_counter() - t
                energies.append(gap_energy(pattern, state.corners()))
            e = np.array(energies)
            rose = bool((np.diff(e, axis=0) > 1e-12 * e[:-1] + 1e-15).any())
            worst = gap_stats(pattern, state.corners())[0].max()
            print(f"{name:28} {w:4g} {e[-1].sum() / e0.sum():9.2e} {worst / g0:14.3f} {100 * seconds:12.4f} {str(rose):>7}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--quick", action="store_true", help="fewer cases (a smoke run)")
    args = parser.parse_args(argv)
    scene = load_scene(PETAL)
    raw = interpolate(scene, resolve_keyframes(scene))
    dts = (0.01, 1.0) if args.quick else (0.005, 0.01, 0.05, 0.1, 0.3, 1.0, 3.0)
    dynamics_table(scene, raw, args.repeats, dts)
    stability_table(scene, args.quick)
    relaxation_table(scene, raw)
    return 0


if __name__ == "__main__":
    sys.exit(main())
