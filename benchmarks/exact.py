"""Exact at scale (issue 12, target 3): the newton solver at 100, 1,000, 2,500 and 10,000 faces.

    .venv/bin/python benchmarks/exact.py [--repeats 3] [--sizes 10 32 50 100] [--families miura-ori "square grid"]
                                         [--cases perturbed mid-fold carried] [--baseline main] [--json renders/exact.json]

For a Miura-ori and a square grid of n x n cells (n = 10, 32, 50, 100: 100, 1,024, 2,500 and
10,000 faces), the two starts benchmarks/scale.py uses:
- `perturbed`: an exact rigid folded state, every face moved by 0.01 of a cell and turned by
  0.01 rad about a random axis (4 frames corrected at once, carry: false);
- `mid-fold`: 4 in-betweens of two keys interpolated by fold angles (Miura-ori: two states of its
  rigid motion; grid: pleated along x, then along y);
(and, with `--cases carried`, the mid-fold keys with 8 in-betweens corrected frame by frame,
carry: true: each frame starts from the one before, corrected, a warm start); each corrected by
`solver: newton` until the worst gap is <= 1e-9 (`iterations: {until: 1e-9,
max: 30}`; a frame left above 1e-9 shows as such, where a scene run would be refused). Printed per frame:
the wall time `correction.correct()` reports and the CPU time of the call (time.process_time: the
machine is shared, so CPU time is the figure to judge; the scene's keys are resolved once, outside
the timing, as a run of many frames does), the iterations, the vertex-system factorisations (one
frame's matrix each: a kernel that factorises all frames' block-diagonal system at once counts
the frames), chord steps (steps on a frame's previous factor) and refused steps (all frames together), the
worst gap before and after, the rms distance of the closed corners from the start, the creases folded through
(`measure`'s count, which must be 0) and the worst rotation orthonormality error. Beside it, in
the same run and interleaved repeat by repeat: the baseline, `origami_anim/solvers/newton.py` of
git revision `--baseline` (default main: the branch this work is merged into) read with `git show` into a
temporary module of its own, on the same inputs; and the kinematic solver at the sizes it takes
(<= 400 faces). Medians over the repeats (a solver whose run takes over 5 s is timed once), one
thread. The target (<= 100 ms per frame at 10,000 faces, gap <= 1e-9, nothing folded through) is
reported, not asserted.
"""
import os

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_name] = "1"  # before numpy loads: one core, as the targets are stated

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import inspect  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from origami_anim import correction  # noqa: E402
from origami_anim.interpolation import interpolate, schedule  # noqa: E402
from origami_anim.metrics.gaps import gap_stats  # noqa: E402
from origami_anim.metrics.measure import continuous_fold_angles, folded_through  # noqa: E402
from origami_anim.model import generators as gen  # noqa: E402
from origami_anim.model.keyframes import resolve_keyframes  # noqa: E402
from origami_anim.model.poses import orthonormality_error  # noqa: E402
from origami_anim.model.scene import Correction  # noqa: E402
from origami_anim.solvers import newton  # noqa: E402
from origami_anim.solvers.catalog import KINEMATIC_MAX_FACES  # noqa: E402

import record  # noqa: E402
from baseline_source import module_at  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent

SIZES = (10, 32, 50, 100)  # n x n cells: 100, 1,024, 2,500, 10,000 faces
FRAMES = 4
GAP = 1e-9
TARGET_MS = 100.0
MAX_ITERATIONS = 30
TIMED_ONCE_S = 5.0
BACKEND = ["auto"]  # --backend: the sparse Cholesky of both newton rows (auto: each kernel's best installed)


def settings(solver: str, carry: bool = False) -> Correction:
    """Until the worst gap is <= GAP, at most 30 iterations; newton's own refusal of a frame left
    open is turned off here (tolerance 1) so the figure shows how far such a frame got."""
    extra = {"tolerance": 1.0, "backend": BACKEND[0]} if solver == "newton" else {}
    return Correction.from_flat(solver=solver, until_gap=GAP, max_iterations=MAX_ITERATIONS, carry=carry, **extra)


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


CARRIED_INBETWEENS = 8


def carried_case(family: str, n: int):
    """The mid-fold keys with 8 in-betweens, corrected frame by frame (carry: true): each frame starts
    from the one before corrected plus the raw frames' change, a warm start."""
    pattern = pattern_of(family, n)
    angles = angles_of(family, pattern)
    keys = [angles(0.3), angles(2.4)] if family == "miura-ori" else [angles(1.5, 0), angles(1.5, 1)]
    scene = gen.fold_scene(pattern, keys, inbetweens=CARRIED_INBETWEENS, correction=settings("newton", carry=True))
    return scene, interpolate(scene, resolve_keyframes(scene))


# ------------------------------------------------------------------ the baseline solver
def load_baseline(revision: str):
    """The newton module of `revision`, as a module of its own (its layouts cached on the pattern
    under keys of their own, its numba cache in a temp dir)."""
    module = module_at(revision, "origami_anim/solvers/newton.py", "newton_baseline")

    def vertex_system(pattern, frames, holdable):
        key = ("newton-system baseline", frames, np.packbits(holdable).tobytes())
        return pattern.cached(key, lambda p: module.VertexSystem(p, frames, holdable))

    module.vertex_system = vertex_system
    return module


def counting(method, kernel):
    """`method` (a HingeNewton) running `kernel` (this tree's newton module or the baseline's); each
    finished state's factorisations and refused steps are added to its `counts`."""

    @dataclasses.dataclass(frozen=True)
    class Counting(type(method)):
        def init(self, pattern, start, frames=slice(None)):
            if kernel is newton:
                return super().init(pattern, start, frames)
            hint = None if self.sides is None else self.sides[frames]
            backend = self.backend if self.backend in kernel.available_backends() else None  # else its best
            # a kernel that starts from the projection's iterations does so here as the solver has it
            # run (no pin, no contact in these cases); older kernels have no such start
            prestart = {"prestart": True} if "prestart" in inspect.signature(kernel.NewtonState).parameters else {}
            return kernel.NewtonState(pattern, start, self.root, hint, backend, self.holdable, **prestart)

        def step(self, state, active=None):
            kernel.newton_step(state, active)

        def check_converged(self, state, first_frame: int = 0):
            kernel.check_converged(state, self.tolerance, first_frame)

        def finish(self, pattern, state):
            _count(state)
            return super().finish(pattern, state)

        def store(self, out, j, state):  # a carried run's frame (finish is not called there)
            _count(state)
            return super().store(out, j, state)

    fields = {f.name: getattr(method, f.name) for f in dataclasses.fields(method) if f.init}
    return Counting(**fields)


COUNTS = [{"factorisations": 0, "refused": 0, "held": 0, "chords": 0}]


def _count(state) -> None:
    # per frame: this tree factorises each open frame's matrix; older kernels all frames' at once
    per_solve = 1 if hasattr(state, "factors") else len(state.rot)
    COUNTS[-1]["factorisations"] += getattr(state, "factorisations", 0) * per_solve
    COUNTS[-1]["refused"] += getattr(state, "refused", 0)
    COUNTS[-1]["held"] += state.held_count
    COUNTS[-1]["chords"] += getattr(state, "chords", 0)  # steps on a frame's previous factor (none before them)


# ------------------------------------------------------------------ measuring
def solvers_for(scene, baseline) -> dict:
    """name -> Correction for this scene: newton (this tree), newton at the baseline, kinematic."""
    current = settings("newton", carry=scene.correction.carry)
    out = {"newton": dataclasses.replace(current, method=counting(current.method, newton))}
    if baseline is not None:
        out["baseline"] = dataclasses.replace(current, method=counting(current.method, baseline))
    if scene.pattern.n_faces <= KINEMATIC_MAX_FACES:
        out["kinematic"] = settings("kinematic", carry=scene.correction.carry)
    return out


def measure_case(scene, frames, baseline, repeats: int) -> list[dict]:
    """Every solver on the same frames, interleaved repeat by repeat; a row per solver."""
    pattern = scene.pattern
    keys = resolve_keyframes(scene)
    plan = schedule(scene, keys)
    runs = solvers_for(scene, baseline)
    for name, c in runs.items():  # warm the caches: numba, and newton's layout and analysis for these frames
        warm = frames[:1] if name == "kinematic" else frames
        correction.correct(pattern, warm, plan, dataclasses.replace(c, iterations=1, until_gap=None))
    cpu = {name: [] for name in runs}
    wall = {name: [] for name in runs}
    results, counts = {}, {}
    for _ in range(repeats):
        for name, c in runs.items():
            if cpu[name] and cpu[name][0] * frames.n_frames > 1000.0 * TIMED_ONCE_S:
                continue
            COUNTS.append({"factorisations": 0, "refused": 0, "held": 0, "chords": 0})
            start = time.process_time()
            results[name] = correction.correct(pattern, frames, plan, c)
            cpu[name].append(1000.0 * (time.process_time() - start) / frames.n_frames)
            wall[name].append(results[name].ms_per_frame)
            counts[name] = COUNTS.pop()
    start = frames.corners(pattern)
    before = gap_stats(pattern, start)[0]
    rows = []
    for name, result in results.items():
        after = gap_stats(pattern, result.corners)[0]
        move = float(np.sqrt(np.mean((result.corners - start) ** 2)))  # how far the closed state is from the start
        through = folded_through(pattern, continuous_fold_angles(pattern, result.corners, keys[0].angles))[0]
        rows.append({"solver": name, "faces": pattern.n_faces, "frames": frames.n_frames,
                     "ms_per_frame": float(np.median(wall[name])), "cpu_ms_per_frame": float(np.median(cpu[name])),
                     "runs": len(cpu[name]), "iterations": int(result.iterations.max()),
                     **(counts[name] if name in ("newton", "baseline") else {}),
                     "gap_before": float(before.max()), "gap_after": float(after.max()), "rms_move": move,
                     "folded_through": int(through.max()), "orthonormality": float(orthonormality_error(result.poses.rot))})
    return rows


FAMILIES = ("miura-ori", "square grid")
CASES = ("perturbed", "mid-fold")
EXTRA_CASES = ("carried",)  # only when asked (--cases carried)


def run(sizes, repeats: int, families=FAMILIES, cases=CASES, baseline=None) -> list[dict]:
    rows = []
    makers = {"perturbed": perturbed_case, "mid-fold": mid_fold_case, "carried": carried_case}
    for family in families:
        for case in cases:
            for n in sizes:
                scene, frames = makers[case](family, n)
                case_rows = measure_case(scene, frames, baseline, repeats)
                ours = case_rows[0]
                for row in case_rows:
                    row.update(pattern=family, case=case)
                    ratio = ""
                    if row["solver"] != "newton":
                        ratio = f" ({row['cpu_ms_per_frame'] / ours['cpu_ms_per_frame']:5.1f}x newton's)"
                    counts = (f"  {row['factorisations']:3d} frame factorisations {row['chords']:2d} chord steps "
                              f"{row['refused']:2d} refused {row['held']:3d} held" if "factorisations" in row else "")
                    print(f"  {family:12s} {case:10s} {row['faces']:6d} faces  {row['solver']:9s} "
                          f"{row['cpu_ms_per_frame']:9.2f} ms/frame cpu ({row['ms_per_frame']:9.2f} wall){ratio}  "
                          f"{row['iterations']:2d} iterations{counts}  worst gap {row['gap_before']:.3g} -> "
                          f"{row['gap_after']:.3g}  rms move {row['rms_move']:.4g}  folded through {row['folded_through']}  "
                          f"orthonormality {row['orthonormality']:.1e}", flush=True)
                    rows.append(row)
    return rows


def report_targets(rows: list[dict]) -> list[str]:
    lines = []
    for r in rows:
        if r["solver"] != "newton" or r["faces"] < 10_000:
            continue
        met = r["cpu_ms_per_frame"] <= TARGET_MS and r["gap_after"] <= GAP and r["folded_through"] == 0
        base = next((b for b in rows if b["solver"] == "baseline" and b["pattern"] == r["pattern"]
                     and b["case"] == r["case"] and b["faces"] == r["faces"]), None)
        against = (f", baseline {base['cpu_ms_per_frame']:.0f} ms ({base['cpu_ms_per_frame'] / r['cpu_ms_per_frame']:.1f}x)"
                   if base else "")
        lines.append(f"  [{'met' if met else 'NOT met'}] {r['pattern']} {r['case']} {r['faces']} faces: "
                     f"{r['cpu_ms_per_frame']:.1f} ms/frame cpu ({r['ms_per_frame']:.1f} wall){against}, gap "
                     f"{r['gap_after']:.2g}, folded through {r['folded_through']} (target <= {TARGET_MS:g} ms, "
                     f"gap <= {GAP:g}, none through)")
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per case; the median is reported")
    parser.add_argument("--sizes", type=int, nargs="+", default=list(SIZES), help="n of the n x n patterns")
    parser.add_argument("--families", nargs="+", default=list(FAMILIES), choices=FAMILIES)
    parser.add_argument("--cases", nargs="+", default=list(CASES), choices=CASES + EXTRA_CASES)
    parser.add_argument("--baseline", default="main", help="git revision whose newton.py is the baseline "
                                                               "('none': no baseline)")
    parser.add_argument("--json", type=Path, help="also write every figure to this JSON file")
    parser.add_argument("--backend", default="auto", choices=("auto", "pardiso", "cholmod", "cholespy", "splu"),
                        help="newton's sparse Cholesky, for this tree and the baseline (auto: each its best installed; "
                             "a baseline without the one named falls back to its best)")
    record.add_arguments(parser)
    args = parser.parse_args(argv)
    BACKEND[0] = args.backend
    baseline_name = record.resolved(args.baseline)  # a branch's commit as it is when loaded, not when recorded
    baseline = None if args.baseline == "none" else load_baseline(args.baseline)
    load = os.getloadavg()
    chosen = newton.best_backend() if args.backend == "auto" else args.backend
    print(f"newton solver (sparse Cholesky: {chosen}), until the worst gap <= {GAP:g}; "
          f"{FRAMES} frames at once (carried: {CARRIED_INBETWEENS + 2} frames one by one), one thread, median of {args.repeats} runs; baseline: newton.py of "
          f"{args.baseline}; load average {load[0]:.1f} on {os.cpu_count()} cores")
    rows = run(args.sizes, args.repeats, args.families, args.cases, baseline)
    print("targets:")
    print("\n".join(report_targets(rows)) or "  (no 10,000-face case run)")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=2) + "\n")
    record.write("exact", recorded_targets(rows, baseline_name), args)
    return 0


def recorded_targets(rows: list[dict], baseline: str) -> list[record.Target]:
    """Target 3 as benchmarks/results/exact.json records it: the slowest 10,000-face case of newton."""
    def base_ms(r):
        return next((b["cpu_ms_per_frame"] for b in rows if b["solver"] == "baseline" and b["pattern"] == r["pattern"]
                     and b["case"] == r["case"] and b["faces"] == r["faces"]), None)

    cases = [record.Case(what=f"{r['pattern']} {r['case']} {r['faces']:,} faces, gap {r['gap_after']:.2g}, "
                              f"folded through {r['folded_through']}", figure=r["cpu_ms_per_frame"], baseline_figure=base_ms(r),
                         met=r["cpu_ms_per_frame"] <= TARGET_MS and r["gap_after"] <= GAP and r["folded_through"] == 0)
             for r in rows if r["solver"] == "newton" and r["faces"] >= 10_000]
    return record.headline("12.3", f"newton until the gap <= {GAP:g}, 10,000 faces", cases, unit="ms per frame (CPU)",
                           goal=f"<= {TARGET_MS:g} ms, gap <= {GAP:g}, no crease folded through",
                           baseline=f"newton.py of {baseline}")


if __name__ == "__main__":
    sys.exit(main())
