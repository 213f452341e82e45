"""Issue 12's targets 1, 2 and 4 for the projection solver, each beside a baseline run in the same process.

    .venv/bin/python benchmarks/projection.py [--repeats 7] [--baseline f3e77d9] [--json renders/projection.json]
        [--coupled-only | --cg-iterations 1 2 3 4]

The baseline is the kernel before the fused iteration: `origami_anim/solvers/projection.py` of
git revision `--baseline` (default f3e77d9, the main branch before this work), read with
`git show` into a temporary module and run on the same inputs, interleaved with the current
kernel repeat by repeat (a noisy machine slows both alike).

1. Speed: Miura-ori and square grid, n x n cells (n = 10, 32, 100: 100, 1,024, 10,000 faces),
   `perturbed` and `mid-fold` frames as benchmarks/scale.py makes them, 8 frames at once, 10
   iterations at the solver's defaults: CPU ms per frame (and wall), the baseline's, their ratio,
   how many frame-steps the energy guard sent back to the plain step (each costs one more fit
   pass), the growth exponent, and the memory-bandwidth bound measured here (both cases of a size
   and both kernels interleaved repeat by repeat, so the cases meet the same load): a numpy copy of a 64 MB
   array gives the machine's bandwidth (the best of the repeats), and one iteration of one frame must at least read the
   poses and targets, write the new poses and means, and read the pattern's corner tables.
2. Convergence: the worst gap after 10 iterations as a share of the worst before (worst frame),
   at the defaults (heavy-ball momentum 0.7), with Anderson acceleration (`anderson: 5`), and the
   baseline's.
2b. The coupled global step (`global_step: laplacian`: vertex targets solved together from the
   faces' rotations, a Laplacian factorised once per pattern) and its Gauss-Newton form
   (`global_step: gauss-newton`: the faces' small turns solved with them, conjugate gradients
   preconditioned by the same factor) beside the means (the default), each with heavy-ball
   momentum 0.7 and with `anderson: 5`: CPU ms per frame for 10 iterations (the
   four settings and both cases interleaved repeat by repeat), the gap left, the guard's
   rejections and whether the energy rose at any iteration (it must not), at 1,024 and 10,000
   faces, and on the Petal fold (`correct()`, carry false and true: the worst gap of the
   sequence after over before, ms per frame). `--coupled-only` runs this part alone;
   `--cg-iterations 1 2 3 4` instead runs gauss-newton (heavy ball) at each count of
   conjugate-gradient iterations per step, both cases, 1,024 and 10,000 faces.
3. Carried correction of the Petal fold (`carry: true`, 10 iterations, the demo's frames):
   `correct()`'s time per frame, which runs the solver's compiled frame loop, against the Python
   frame loop driving the baseline kernel (what `correct()` did before); the paper's 4-7 ms per
   frame over ours.

Times are per frame, medians over the repeats, one thread (OMP_NUM_THREADS and kin set to 1
before numpy loads). `cpu` is the process's CPU time (time.process_time), which the machine's
other load inflates less than wall time; targets are judged on cpu. The load average is printed.
"""
import os

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_name] = "1"  # before numpy loads: one core, as the targets are stated

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import scale  # noqa: E402  (the same test frames as benchmarks/scale.py)

from origami_anim import correction  # noqa: E402
from origami_anim.interpolation import interpolate, schedule  # noqa: E402
from origami_anim.metrics.gaps import gap_stats  # noqa: E402
from origami_anim.model.keyframes import resolve_keyframes  # noqa: E402
from origami_anim.solvers import projection  # noqa: E402
from origami_anim.solvers.catalog import HingeProjection  # noqa: E402

from baseline_source import module_at  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
ITERATIONS = 10
DEFAULTS = HingeProjection()
ANDERSON = 5
PAPER_MS = (4.0, 7.0)  # the paper's correction, per frame (shared/reference/paper-notes.md)
TARGET_MS, TARGET_BOUND_RATIO, TARGET_RESIDUAL, TARGET_CARRIED_MS, TARGET_PAPER_RATIO = 6.0, 4.0, 0.01, 0.05, 80.0


# ------------------------------------------------------------------ the baseline kernel
def load_baseline(revision: str):
    """The projection module of `revision`, as a module of its own (its numba cache in a temp dir)."""
    module = module_at(revision, "origami_anim/solvers/projection.py", "projection_baseline")
    arrays = module.ProjectionArrays  # its own cache entry on the pattern: the current kernel's arrays differ
    arrays.of = staticmethod(lambda pattern: pattern.cached(("projection", "baseline arrays"), arrays))
    return module


def baseline_solver(old):
    """HingeProjection at its defaults running the baseline kernel, through the Python frame loop."""

    @dataclasses.dataclass(frozen=True)
    class Baseline(HingeProjection):
        carried = None  # no compiled carried loop: correction.py runs its frame loop

        def init(self, pattern, start, frames=slice(None)):
            return old.ProjectionState(pattern, start)

        def step(self, state, active=None):
            old.projection_step(state, self.relaxation, active, self.momentum)

    return Baseline()


# ------------------------------------------------------------------ the machine
def bandwidth_gb_per_s(repeats: int, megabytes: int = 64) -> float:
    """Bytes moved (read + written) per second by numpy copying a large array: the best of the
    repeats, what the machine can do (a median would measure the other helpers' load)."""
    a = np.ones(megabytes * 2 ** 20 // 8)
    b = np.empty_like(a)
    np.copyto(b, a)
    times = []
    for _ in range(max(repeats, 5)):
        start = time.perf_counter()
        np.copyto(b, a)
        times.append(time.perf_counter() - start)
    return 2 * a.nbytes / min(times) / 1e9


def bytes_per_iteration(pattern) -> int:
    """What one iteration of one frame must move at least: poses read and written (9 numbers a
    face), targets read and means written (3 a vertex), and the pattern's corner tables read."""
    arrays = projection.ProjectionArrays.of(pattern)
    tables = sum(a.nbytes for a in arrays.kernel_args)
    return 8 * (2 * 9 * pattern.n_faces + 2 * 3 * pattern.n_vertices) + tables


# ------------------------------------------------------------------ measuring
def run_current(pattern, frames, rejections=None, **acceleration):
    """10 iterations from `frames`; `rejections` (a list) gets how many frames the energy guard sent
    back to the plain step at each iteration."""
    state = projection.ProjectionState(pattern, frames)
    settings = {"momentum": DEFAULTS.momentum, "anderson": DEFAULTS.anderson, **acceleration}
    for _ in range(ITERATIONS):
        projection.projection_step(state, **settings)
        if rejections is not None:
            rejections.append(int(state.work[0][3].sum()))  # the kernel's `redo` flags of this step
    return state.poses()


def run_baseline(old, pattern, frames):
    state = old.ProjectionState(pattern, frames)
    for _ in range(ITERATIONS):
        old.projection_step(state, momentum=DEFAULTS.momentum)
    return state.poses()


def timed(fn, n_frames: int) -> tuple[float, float]:
    """(cpu, wall) ms per frame of one call."""
    cpu, wall = time.process_time(), time.perf_counter()
    fn()
    return 1000.0 * (time.process_time() - cpu) / n_frames, 1000.0 * (time.perf_counter() - wall) / n_frames


def residual(pattern, frames, poses) -> float:
    before = gap_stats(pattern, frames.corners(pattern))[0]
    return float(np.max(gap_stats(pattern, poses.corners(pattern))[0] / before))


def speed_rows(old, family: str, n: int, repeats: int, bandwidth: float) -> list[dict]:
    """Both cases of one pattern and size, the current and the baseline kernel, all four interleaved
    repeat by repeat: the cases are compared under the same load."""
    cases = {"perturbed": scale.perturbed_scene_and_frames(family, n), "mid-fold": scale.mid_fold_scene_and_frames(family, n)}
    runs = {}
    for case, (scene, frames) in cases.items():
        pattern = scene.pattern
        run_current(pattern, frames[:1]), run_baseline(old, pattern, frames[:1])  # compile and warm the caches
        runs[(case, "new")] = (lambda p=pattern, f=frames: run_current(p, f), frames.n_frames)
        runs[(case, "base")] = (lambda p=pattern, f=frames: run_baseline(old, p, f), frames.n_frames)
    times = {key: [] for key in runs}
    for _ in range(repeats):
        for key, (fn, n_frames) in runs.items():
            times[key].append(timed(fn, n_frames))
    rows = []
    for case, (scene, frames) in cases.items():
        pattern = scene.pattern
        new, base = np.median(times[(case, "new")], axis=0), np.median(times[(case, "base")], axis=0)
        bound = ITERATIONS * bytes_per_iteration(pattern) / (bandwidth * 1e9) * 1000.0
        rejected = []
        poses = run_current(pattern, frames, rejected)
        rows.append({"pattern": family, "case": case, "faces": pattern.n_faces, "frames": frames.n_frames,
                     "cpu_ms": float(new[0]), "wall_ms": float(new[1]), "baseline_cpu_ms": float(base[0]),
                     "baseline_wall_ms": float(base[1]), "speedup_cpu": float(base[0] / new[0]), "bound_ms": float(bound),
                     "over_bound": float(new[0] / bound), "guard_rejections": int(sum(rejected)),
                     "residual": residual(pattern, frames, poses),
                     "residual_anderson": residual(pattern, frames, run_current(pattern, frames, anderson=ANDERSON)),
                     "baseline_residual": residual(pattern, frames, run_baseline(old, pattern, frames))})
    return rows


def growth(rows: list[dict], key: str) -> float:
    return float(np.polyfit(np.log([r["faces"] for r in rows]), np.log([r[key] for r in rows]), 1)[0])


def carried_rows(old, repeats: int) -> dict:
    from origami_anim.io.scene_file import load_scene

    scene = load_scene(ROOT / "keyframes" / "petal_fold.yaml").with_correction(solver="projection", carry=True,
                                                                                 iterations=ITERATIONS)
    keys = resolve_keyframes(scene)
    raw, plan = interpolate(scene, keys), schedule(scene, keys)
    current = scene.correction
    baseline = dataclasses.replace(current, method=baseline_solver(old))

    def pipeline():  # interpolation and correction, as `report` runs them
        k = resolve_keyframes(scene)
        correction.correct(scene.pattern, interpolate(scene, k), schedule(scene, k), current)

    runs = {"current": lambda: correction.correct(scene.pattern, raw, plan, current),
            "baseline": lambda: correction.correct(scene.pattern, raw, plan, baseline), "pipeline": pipeline}
    for fn in runs.values():
        fn()
    times = {name: [] for name in runs}
    for _ in range(repeats):
        for name, fn in runs.items():
            times[name].append(timed(fn, raw.n_frames))
    out = {name: dict(zip(("cpu_ms", "wall_ms"), map(float, np.median(t, axis=0)))) for name, t in times.items()}
    gaps = {name: float(gap_stats(scene.pattern, correction.correct(scene.pattern, raw, plan, c).corners)[0].max())
            for name, c in (("current", current), ("baseline", baseline))}
    return {"frames": raw.n_frames, **out, "worst_gap": gaps}


# ------------------------------------------------------------------ the coupled global step
COUPLED = {"means, heavy ball": ("means", {"momentum": DEFAULTS.momentum}),
           "means, anderson 5": ("means", {"anderson": ANDERSON}),
           "laplacian, heavy ball": ("laplacian", {"momentum": DEFAULTS.momentum}),
           "laplacian, anderson 5": ("laplacian", {"anderson": ANDERSON}),
           "gauss-newton, heavy ball": ("gauss-newton", {"momentum": DEFAULTS.momentum}),
           "gauss-newton, anderson 5": ("gauss-newton", {"anderson": ANDERSON})}
TARGET_SETTINGS = ("laplacian, anderson 5", "gauss-newton, heavy ball", "gauss-newton, anderson 5")
COUPLED_SIZES = (32, 100)  # 1,024 and 10,000 faces


def run_setting(pattern, frames, global_step: str, acceleration: dict, record=None):
    """10 iterations at one setting; `record` (a dict) gets the guard's rejections and whether the
    energy rose at any iteration."""
    state = projection.ProjectionState(pattern, frames, global_step)
    rejected, rose, energy = 0, False, None
    for _ in range(ITERATIONS):
        projection.projection_step(state, **acceleration)
        if record is not None:
            rejected += int(state.work[0][3].sum())
            rose |= energy is not None and bool((state.energy > energy * (1 + 1e-12) + 1e-300).any())
            energy = state.energy.copy()
    if record is not None:
        record.update(guard_rejections=rejected, energy_rose=rose)
    return state.poses()


def coupled_rows(family: str, n: int, repeats: int) -> list[dict]:
    cases = {"perturbed": scale.perturbed_scene_and_frames(family, n), "mid-fold": scale.mid_fold_scene_and_frames(family, n)}
    runs = {}
    for case, (scene, frames) in cases.items():
        for name, (step, acceleration) in COUPLED.items():
            fn = (lambda p=scene.pattern, f=frames, s=step, a=acceleration: run_setting(p, f, s, a))
            run_setting(scene.pattern, frames[:1], step, acceleration)  # compile, factorise, warm the caches
            runs[(case, name)] = fn
    times = {key: [] for key in runs}
    for _ in range(repeats):
        for key, fn in runs.items():
            times[key].append(timed(fn, cases[key[0]][1].n_frames)[0])
    pattern = cases["perturbed"][0].pattern
    start = time.process_time()
    projection.LaplacianSystem(pattern)
    factorise_ms = 1000.0 * (time.process_time() - start)
    rows = []
    for (case, name), t in times.items():
        scene, frames = cases[case]
        step, acceleration = COUPLED[name]
        record = {}
        poses = run_setting(scene.pattern, frames, step, acceleration, record)
        rows.append({"pattern": family, "case": case, "faces": scene.pattern.n_faces, "setting": name,
                     "cpu_ms": float(np.median(t)), "residual": residual(scene.pattern, frames, poses),
                     "factorise_ms": factorise_ms, **record})
    return rows


def coupled_petal_rows(repeats: int) -> list[dict]:
    """The Petal fold through `correct()`: worst gap of the sequence after over before, ms per frame."""
    from origami_anim.io.scene_file import load_scene

    scene = load_scene(ROOT / "keyframes" / "petal_fold.yaml")
    keys = resolve_keyframes(scene)
    raw, plan = interpolate(scene, keys), schedule(scene, keys)
    before = float(gap_stats(scene.pattern, raw.corners(scene.pattern))[0].max())
    settings = {(name, carry): scene.with_correction(solver="projection", carry=carry, iterations=ITERATIONS,
                                                     global_step=step, momentum=a.get("momentum", 0.0),
                                                     anderson=a.get("anderson", 0)).correction
                for carry in (False, True) for name, (step, a) in COUPLED.items()}
    for c in settings.values():
        correction.correct(scene.pattern, raw, plan, c)
    times = {key: [] for key in settings}
    for _ in range(repeats):
        for key, c in settings.items():
            times[key].append(timed(lambda c=c: correction.correct(scene.pattern, raw, plan, c), raw.n_frames)[0])
    rows = []
    for (name, carry), c in settings.items():
        after = float(gap_stats(scene.pattern, correction.correct(scene.pattern, raw, plan, c).corners)[0].max())
        rows.append({"setting": name, "carry": carry, "cpu_ms": float(np.median(times[(name, carry)])),
                     "worst_gap": after, "residual": after / before, "frames": raw.n_frames})
    return rows


def cg_sweep_rows(family: str, n: int, counts: list[int], repeats: int) -> list[dict]:
    """`global_step: gauss-newton` with the heavy ball at each count of conjugate-gradient iterations
    per step (`rotation_step.CG_ITERATIONS`), both cases, interleaved repeat by repeat."""
    from origami_anim.solvers import rotation_step

    cases = {"perturbed": scale.perturbed_scene_and_frames(family, n), "mid-fold": scale.mid_fold_scene_and_frames(family, n)}
    setting = COUPLED["gauss-newton, heavy ball"]
    chosen, times, rows = rotation_step.CG_ITERATIONS, {}, []
    try:
        for _ in range(repeats):
            for case, (scene, frames) in cases.items():
                for k in counts:
                    rotation_step.CG_ITERATIONS = k
                    if (case, k) not in times:
                        run_setting(scene.pattern, frames[:1], *setting)  # compile and warm the caches
                        times[(case, k)] = []
                    times[(case, k)].append(timed(lambda s=scene, f=frames: run_setting(s.pattern, f, *setting),
                                                  frames.n_frames)[0])
        for (case, k), t in times.items():
            scene, frames = cases[case]
            rotation_step.CG_ITERATIONS = k
            poses = run_setting(scene.pattern, frames, *setting)
            rows.append({"pattern": family, "case": case, "faces": scene.pattern.n_faces, "cg_iterations": k,
                         "cpu_ms": float(np.median(t)), "residual": residual(scene.pattern, frames, poses)})
    finally:
        rotation_step.CG_ITERATIONS = chosen
    return rows


def print_coupled(rows: list[dict], petal: list[dict]) -> None:
    print(f"coupled global step, {ITERATIONS} iterations (gap left: worst after over worst before, worst frame):")
    for r in rows:
        print(f"  {r['pattern']:12s} {r['case']:10s} {r['faces']:6d} faces  {r['setting']:24s} {r['cpu_ms']:7.2f} "
              f"ms/frame cpu  left {100 * r['residual']:6.2f} %  guard rejections {r['guard_rejections']:2d}  energy "
              f"rose: {'YES' if r['energy_rose'] else 'no'}  (factorisation once per pattern: {r['factorise_ms']:.1f} ms)",
              flush=True)
    for r in petal:
        print(f"  petal fold  carry {str(r['carry']).lower():5s} {r['frames']} frames  {r['setting']:24s} "
              f"{r['cpu_ms']:7.4f} ms/frame cpu  worst gap {r['worst_gap']:.3g} ({100 * r['residual']:.2f} % of the raw's)")
    default = {(r["pattern"], r["case"], r["faces"]): r["cpu_ms"] for r in rows if r["setting"] == "means, heavy ball"}
    for r in rows:
        if r["setting"] in TARGET_SETTINGS:
            cost = r["cpu_ms"] / default[(r["pattern"], r["case"], r["faces"])]
            print(target(f"2. {r['pattern']} {r['case']} {r['faces']} faces, global_step {r['setting']}: "
                         f"{100 * r['residual']:.2f} % left, {r['cpu_ms']:.2f} ms/frame ({cost:.1f}x the default's)",
                         r["residual"] <= TARGET_RESIDUAL, "<= 1 %"))


# ------------------------------------------------------------------ report
def target(text: str, met: bool, goal: str) -> str:
    return f"  [{'met' if met else 'NOT met'}] {text} (target {goal})"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=7, help="timed runs per case; the median is reported")
    parser.add_argument("--baseline", default="f3e77d9", help="git revision whose projection kernel is the baseline")
    parser.add_argument("--json", type=Path, help="also write every figure to this JSON file")
    parser.add_argument("--coupled-only", action="store_true", help="only the coupled global step's comparison (2b)")
    parser.add_argument("--cg-iterations", type=int, nargs="+", metavar="K",
                        help="instead: gauss-newton (heavy ball) at each count K of conjugate-gradient iterations per step")
    args = parser.parse_args(argv)
    load = os.getloadavg()
    if args.cg_iterations:
        print(f"load average {load[0]:.1f} on {os.cpu_count()} cores, median of {args.repeats} interleaved runs; "
              f"global_step gauss-newton, heavy ball, {ITERATIONS} iterations")
        rows = [r for family in scale.SIZES for n in COUPLED_SIZES
                for r in cg_sweep_rows(family, n, args.cg_iterations, args.repeats)]
        for r in rows:
            print(f"  {r['pattern']:12s} {r['case']:10s} {r['faces']:6d} faces  cg iterations {r['cg_iterations']:2d}  "
                  f"{r['cpu_ms']:7.2f} ms/frame cpu  left {100 * r['residual']:6.2f} %", flush=True)
        if args.json:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(json.dumps({"load": load, "cg_sweep": rows}, indent=2) + "\n")
        return 0
    if args.coupled_only:
        print(f"load average {load[0]:.1f} on {os.cpu_count()} cores, median of {args.repeats} interleaved runs")
        rows = [r for family in scale.SIZES for n in COUPLED_SIZES for r in coupled_rows(family, n, args.repeats)]
        petal = coupled_petal_rows(args.repeats)
        print_coupled(rows, petal)
        if args.json:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(json.dumps({"load": load, "coupled": rows, "coupled_petal": petal}, indent=2) + "\n")
        return 0
    old = load_baseline(args.baseline)
    bandwidth = bandwidth_gb_per_s(args.repeats)
    print(f"projection solver, {ITERATIONS} iterations, one thread, median of {args.repeats} interleaved runs; "
          f"baseline: the kernel of {args.baseline}; load average {load[0]:.1f} on {os.cpu_count()} cores; "
          f"copy bandwidth {bandwidth:.1f} GB/s")
    rows = []
    for family, sizes in scale.SIZES.items():
        for n in sizes:
            for r in speed_rows(old, family, n, args.repeats, bandwidth):
                rows.append(r)
                print(f"  {family:12s} {r['case']:10s} {r['faces']:6d} faces  {r['cpu_ms']:7.3f} ms/frame cpu "
                      f"({r['wall_ms']:7.3f} wall), baseline {r['baseline_cpu_ms']:7.3f} cpu: {r['speedup_cpu']:4.1f}x; "
                      f"bound {r['bound_ms']:.3f} ms ({r['over_bound']:.1f}x it); guard rejections "
                      f"{r['guard_rejections']}; left after 10: {100 * r['residual']:.2f} % (anderson {ANDERSON}: "
                      f"{100 * r['residual_anderson']:.2f} %, baseline {100 * r['baseline_residual']:.2f} %)", flush=True)
    exponents = {}
    for family in scale.SIZES:
        for case in ("perturbed", "mid-fold"):
            series = [r for r in rows if r["pattern"] == family and r["case"] == case]
            exponents[f"{family}, {case}"] = {"all sizes": growth(series, "cpu_ms"),
                                              "1,000 to 10,000": growth(series[1:], "cpu_ms")}
    coupled = [r for family in scale.SIZES for n in COUPLED_SIZES for r in coupled_rows(family, n, args.repeats)]
    coupled_petal = coupled_petal_rows(args.repeats)
    print_coupled(coupled, coupled_petal)
    carried = carried_rows(old, args.repeats)
    c = carried
    print(f"petal fold, carry: true, {c['frames']} frames x {ITERATIONS} iterations: {c['current']['cpu_ms']:.4f} "
          f"ms/frame cpu ({c['current']['wall_ms']:.4f} wall), baseline {c['baseline']['cpu_ms']:.4f} cpu "
          f"({c['baseline']['cpu_ms'] / c['current']['cpu_ms']:.1f}x); interpolation + correction "
          f"{c['pipeline']['cpu_ms']:.4f} cpu; worst gap {c['worst_gap']['current']:.3g} "
          f"(baseline {c['worst_gap']['baseline']:.3g})")
    print("targets:")
    for r in rows:
        if r["faces"] >= 10_000:
            print(target(f"1. {r['pattern']} {r['case']} {r['faces']} faces: {r['cpu_ms']:.2f} ms/frame cpu, "
                         f"{r['over_bound']:.1f}x the bound, {r['speedup_cpu']:.1f}x the baseline",
                         r["cpu_ms"] <= TARGET_MS and r["over_bound"] <= TARGET_BOUND_RATIO,
                         f"<= {TARGET_MS} ms and <= {TARGET_BOUND_RATIO}x the bound"))
    for name, e in exponents.items():
        print(target(f"1. growth {name}: {e['all sizes']:.2f} ({e['1,000 to 10,000']:.2f} from 1,000 to 10,000)",
                     e["1,000 to 10,000"] <= 1.1, "linear, <= 1.1"))
    for r in rows:
        if r["faces"] >= 1_000:
            best = min(r["residual"], r["residual_anderson"])
            print(target(f"2. {r['pattern']} {r['case']} {r['faces']} faces: {100 * r['residual']:.2f} % left "
                         f"(anderson {ANDERSON}: {100 * r['residual_anderson']:.2f} %; baseline "
                         f"{100 * r['baseline_residual']:.2f} %)", best <= TARGET_RESIDUAL, "<= 1 %"))
    ours = c["current"]["cpu_ms"]
    print(target(f"4. carried petal fold: {ours:.4f} ms/frame cpu, {c['baseline']['cpu_ms'] / ours:.1f}x the baseline",
                 ours <= TARGET_CARRIED_MS, f"<= {TARGET_CARRIED_MS} ms"))
    print(target(f"4. the paper's {PAPER_MS[0]:g}-{PAPER_MS[1]:g} ms per frame over ours: "
                 f"{PAPER_MS[0] / ours:.0f}-{PAPER_MS[1] / ours:.0f}x", PAPER_MS[0] / ours >= TARGET_PAPER_RATIO,
                 f">= {TARGET_PAPER_RATIO:g}x"))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"load": load, "bandwidth_gb_per_s": bandwidth, "baseline": args.baseline,
                                         "speed": rows, "growth": exponents, "carried": carried,
                                         "coupled": coupled, "coupled_petal": coupled_petal}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
