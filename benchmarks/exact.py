"""Exact at scale (issue 12, target 3): the newton solver at 100, 1,000, 2,500 and 10,000 faces.

    .venv/bin/python benchmarks/exact.py [--repeats 3] [--sizes 10 32 50 100] [--families miura-ori "square grid"]
                                         [--cases perturbed mid-fold] [--json renders/exact.json]

For a Miura-ori and a square grid of n x n cells (n = 10, 32, 50, 100: 100, 1,024, 2,500 and
10,000 faces), the two starts benchmarks/scale.py uses:
- `perturbed`: an exact rigid folded state, every face moved by 0.01 of a cell and turned by
  0.01 rad about a random axis (4 frames corrected at once, carry: false);
- `mid-fold`: 4 in-betweens of two keys interpolated by fold angles (Miura-ori: two states of its
  rigid motion; grid: pleated along x, then along y);
each corrected by `solver: newton` until the worst gap is <= 1e-9 (`iterations: {until: 1e-9,
max: 30}`; a frame left above 1e-9 shows as such, where a scene run would be refused). Printed per frame:
the wall time `correct()` reports and the CPU time of the call (time.process_time: the machine is
shared, so CPU time is the figure to judge), the iterations, the worst gap before and after, the
creases folded through (`measure`'s count, which must be 0) and the worst rotation
orthonormality error. Beside it, in the same run, the kinematic solver at the sizes it takes
(<= 400 faces), with the same loop. Medians over the repeats, one thread. The target (<= 100 ms
per frame at 10,000 faces, gap <= 1e-9, nothing folded through) is reported, not asserted.
"""
import os

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_name] = "1"  # before numpy loads: one core, as the targets are stated

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from origami_anim import correct  # noqa: E402
from origami_anim.interpolation import interpolate  # noqa: E402
from origami_anim.metrics.gaps import gap_stats  # noqa: E402
from origami_anim.metrics.measure import continuous_fold_angles, folded_through  # noqa: E402
from origami_anim.model import generators as gen  # noqa: E402
from origami_anim.model.keyframes import resolve_keyframes  # noqa: E402
from origami_anim.model.poses import orthonormality_error  # noqa: E402
from origami_anim.model.scene import Correction  # noqa: E402
from origami_anim.solvers import newton  # noqa: E402
from origami_anim.solvers.catalog import KINEMATIC_MAX_FACES  # noqa: E402

SIZES = (10, 32, 50, 100)  # n x n cells: 100, 1,024, 2,500, 10,000 faces
FRAMES = 4
GAP = 1e-9
TARGET_MS = 100.0
MAX_ITERATIONS = 30


def settings(solver: str) -> Correction:
    """Until the worst gap is <= GAP, at most 30 iterations; newton's own refusal of a frame left
    open is turned off here (tolerance 1) so the figure shows how far such a frame got."""
    extra = {"tolerance": 1.0} if solver == "newton" else {}
    return Correction.from_flat(solver=solver, until_gap=GAP, max_iterations=MAX_ITERATIONS, carry=False, **extra)


def angles_of(family: str, pattern):
    if family == "miura-ori":
        return lambda *a: gen.miura_fold_angles(pattern, *a)
    return lambda *a: gen.grid_pleat_angles(pattern, *a)


def pattern_of(family: str, n: int):
    return gen.miura_ori(n, n) if family == "miura-ori" else gen.square_grid(n, n)


def perturbed_case(family: str, n: int):
    pattern = pattern_of(family, n)
    angles = angles_of(family, pattern)
    exact = gen.folded_poses(pattern, angles(np.full(FRAMES, 1.5)))
    frames = gen.perturbed(exact, distance=0.01, angle=0.01, seed=n)
    return gen.fold_scene(pattern, [angles(1.5)] * 2, inbetweens=0, correction=settings("newton")), frames


def mid_fold_case(family: str, n: int):
    pattern = pattern_of(family, n)
    angles = angles_of(family, pattern)
    keys = [angles(0.3), angles(2.4)] if family == "miura-ori" else [angles(1.5, 0), angles(1.5, 1)]
    scene = gen.fold_scene(pattern, keys, inbetweens=FRAMES, correction=settings("newton"))
    raw = interpolate(scene, resolve_keyframes(scene))
    return scene, raw[1:-1]  # the in-betweens only: the keys are closed already


def measure_solver(scene, frames, solver: str, repeats: int) -> dict:
    pattern = scene.pattern
    before = gap_stats(pattern, frames.corners(pattern))[0]
    wall, cpu, result = [], [], None
    for _ in range(repeats):
        start = time.process_time()
        result = correct(scene, frames, settings(solver))
        cpu.append(1000.0 * (time.process_time() - start) / frames.n_frames)
        wall.append(result.ms_per_frame)
    after = gap_stats(pattern, result.corners)[0]
    first_key = resolve_keyframes(scene)[0].angles
    through = folded_through(pattern, continuous_fold_angles(pattern, result.corners, first_key))[0]
    return {"solver": solver, "faces": pattern.n_faces, "frames": frames.n_frames,
            "ms_per_frame": float(np.median(wall)), "cpu_ms_per_frame": float(np.median(cpu)),
            "iterations": int(result.iterations.max()), "gap_before": float(before.max()),
            "gap_after": float(after.max()), "folded_through": int(through.max()),
            "orthonormality": float(orthonormality_error(result.poses.rot))}


FAMILIES = ("miura-ori", "square grid")
CASES = ("perturbed", "mid-fold")


def run(sizes, repeats: int, families=FAMILIES, cases=CASES) -> list[dict]:
    rows = []
    makers = {"perturbed": perturbed_case, "mid-fold": mid_fold_case}
    for family in families:
        for case in cases:
            make = makers[case]
            for n in sizes:
                scene, frames = make(family, n)
                solvers = ["newton"] + (["kinematic"] if scene.pattern.n_faces <= KINEMATIC_MAX_FACES else [])
                for solver in solvers:
                    correct(scene, frames[:1], settings(solver))  # warm the caches (layouts, analyses, trees)
                    row = {"pattern": family, "case": case, **measure_solver(scene, frames, solver, repeats)}
                    print(f"  {family:12s} {case:10s} {row['faces']:6d} faces  {solver:9s} {row['ms_per_frame']:9.2f} ms/frame "
                          f"wall {row['cpu_ms_per_frame']:9.2f} cpu  {row['iterations']:2d} iterations  worst gap "
                          f"{row['gap_before']:.3g} -> {row['gap_after']:.3g}  folded through {row['folded_through']}  "
                          f"orthonormality {row['orthonormality']:.1e}", flush=True)
                    rows.append(row)
    return rows


def report_targets(rows: list[dict]) -> list[str]:
    lines = []
    for r in rows:
        if r["solver"] != "newton" or r["faces"] < 10_000:
            continue
        met = r["cpu_ms_per_frame"] <= TARGET_MS and r["gap_after"] <= GAP and r["folded_through"] == 0
        lines.append(f"  [{'met' if met else 'NOT met'}] {r['pattern']} {r['case']} {r['faces']} faces: "
                     f"{r['cpu_ms_per_frame']:.1f} ms/frame cpu ({r['ms_per_frame']:.1f} wall), gap {r['gap_after']:.2g}, "
                     f"folded through {r['folded_through']} (target <= {TARGET_MS:g} ms, gap <= {GAP:g}, none through)")
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per case; the median is reported")
    parser.add_argument("--sizes", type=int, nargs="+", default=list(SIZES), help="n of the n x n patterns")
    parser.add_argument("--families", nargs="+", default=list(FAMILIES), choices=FAMILIES)
    parser.add_argument("--cases", nargs="+", default=list(CASES), choices=CASES)
    parser.add_argument("--json", type=Path, help="also write every figure to this JSON file")
    args = parser.parse_args(argv)
    print(f"newton solver (sparse Cholesky: {newton.best_backend()}), until the worst gap <= {GAP:g}; "
          f"{FRAMES} frames at once, one thread, median of {args.repeats} runs")
    rows = run(args.sizes, args.repeats, args.families, args.cases)
    print("targets:")
    print("\n".join(report_targets(rows)) or "  (no 10,000-face case run)")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
