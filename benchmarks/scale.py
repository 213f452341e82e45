"""How the projection solver scales: 100, 1,000 and 10,000 faces, and the petal fold.

    .venv/bin/python benchmarks/scale.py [--repeats 7] [--json renders/scale.json]

Prints, for a Miura-ori and a square grid at three sizes (n x n cells, n = 10, 32, 100):
- `perturbed`: an exact rigid folded state (every vertex closed), every face then moved by 0.01
  of a cell and turned by 0.01 rad about a random axis, 8 such frames corrected at once
  (carry: false): ms per frame for 10 iterations, the residual gap (the worst gap after 10
  iterations as a share of the worst gap before, worst frame), the iterations needed for 5 %, and
  the residual with over-relaxation 1.6;
- `mid-fold`: 8 in-betweens of two keys, interpolated by fold angles (Miura-ori: two states of
  its rigid motion, which linear angles leave; grid: pleated along x, then along y): the same;
then the growth exponent of cost with faces (the slope of a least-squares line through log ms
against log faces), and the petal fold (keyframes/petal_fold.yaml): 60 in-betweens x 10
projection iterations, ms per frame with carry false (all frames at once) and carry true (the
paper's frame-to-frame mode, sequential by nature).

Times, per frame, medians over the repeats, one thread:
- `wall`: what `correct()` reports (`CorrectionResult.seconds`: the correction alone);
- `cpu`: CPU time of the same work (make the state, iterate, read poses back; for the petal fold
  the `correct()` call), which the machine's other load does not inflate as it does wall time.
Targets (judged on cpu) are reported, not asserted.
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

from origami_anim.model import generators as gen  # noqa: E402
from origami_anim.solvers import projection  # noqa: E402
from origami_anim import correct  # noqa: E402  (the scene form)
from origami_anim.metrics.gaps import gap_stats  # noqa: E402
from origami_anim.interpolation import interpolate  # noqa: E402
from origami_anim.model.keyframes import resolve_keyframes  # noqa: E402
from origami_anim.model.scene import Correction  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SIZES = {"miura-ori": (10, 32, 100), "square grid": (10, 32, 100)}  # n x n cells: 100, 1,024, 10,000 faces
ITERATIONS = 10
FRAMES = 8
OVER_RELAXATION = 1.6  # the projection solver's `relaxation` option, for the residual figure beside the default
PROJECTION = Correction.from_flat(solver="projection", iterations=ITERATIONS, carry=False)


def pattern_and_angles(family: str, n: int):
    if family == "miura-ori":
        pattern = gen.miura_ori(n, n)
        return pattern, lambda t: gen.miura_fold_angles(pattern, t)
    pattern = gen.square_grid(n, n)
    return pattern, lambda t: gen.grid_pleat_angles(pattern, t)


def perturbed_scene_and_frames(family: str, n: int):
    pattern, angles = pattern_and_angles(family, n)
    exact = gen.folded_poses(pattern, angles(np.full(FRAMES, 1.5)))
    frames = gen.perturbed(exact, distance=0.01, angle=0.01, seed=n)
    return gen.fold_scene(pattern, [angles(1.5)] * 2, inbetweens=0, correction=PROJECTION), frames


def mid_fold_scene_and_frames(family: str, n: int):
    pattern, keys = gen.mid_fold_keys(family, n)
    scene = gen.fold_scene(pattern, keys, inbetweens=FRAMES, correction=PROJECTION)
    raw = interpolate(scene, resolve_keyframes(scene))
    return scene, raw[1:-1]  # the in-betweens only: the keys are closed already


def measure_correction(scene, frames, settings, repeats: int) -> dict:
    """Per frame: the median wall time `correct()` reports (the correction alone) and the median
    CPU time of the call (what one core spends, whatever else the machine runs), with the gaps."""
    before = gap_stats(scene.pattern, frames.corners(scene.pattern))[0]
    wall, cpu, result = [], [], None
    for _ in range(repeats):
        start = time.process_time()
        result = correct(scene, frames, settings)
        cpu.append(1000.0 * (time.process_time() - start) / frames.n_frames)
        wall.append(result.ms_per_frame)
    after = gap_stats(scene.pattern, result.corners)[0]
    return {"faces": scene.pattern.n_faces, "frames": frames.n_frames, "ms_per_frame": float(np.median(wall)),
            "ms_per_frame_min": float(min(wall)), "cpu_ms_per_frame": float(np.median(cpu)),
            "gap_before": float(before.max()), "gap_after": float(after.max()),
            "residual_share": float(np.max(after / before))}


def time_solver(pattern, frames, repeats: int) -> float:
    """Median CPU ms per frame of exactly what `correct()` times for projection with carry false
    (make the state, iterate, read the poses back), without the corner positions it adds after."""
    cpu = []
    for _ in range(repeats):
        start = time.process_time()
        state = projection.ProjectionState(pattern, frames)
        for _ in range(ITERATIONS):
            projection.projection_step(state, momentum=PROJECTION.momentum)
        state.poses()
        cpu.append(1000.0 * (time.process_time() - start) / frames.n_frames)
    return float(np.median(cpu))


def residual_share(pattern, frames, relaxation: float) -> float:
    """Worst gap after 10 projection iterations at `relaxation`, as a share of the first (worst frame)."""
    state = projection.ProjectionState(pattern, frames)
    before = gap_stats(pattern, state.corners())[0]
    for _ in range(ITERATIONS):
        projection.projection_step(state, relaxation)  # over-relaxation is the plain (momentum-free) step
    return float(np.max(gap_stats(pattern, state.corners())[0] / before))


def iterations_to_share(pattern, frames, share: float, cap: int = 100) -> int | None:
    """Projection iterations until every frame's worst gap is at most `share` of its first one."""
    state = projection.ProjectionState(pattern, frames)
    before = gap_stats(pattern, state.corners())[0]
    for k in range(1, cap + 1):
        projection.projection_step(state, momentum=PROJECTION.momentum)
        if np.all(gap_stats(pattern, state.corners())[0] <= share * before):
            return k
    return None


def growth_exponent(rows: list[dict], key: str = "cpu_ms_per_frame") -> float:
    faces = np.log([r["faces"] for r in rows])
    ms = np.log([r[key] for r in rows])
    return float(np.polyfit(faces, ms, 1)[0])


def scale_runs(repeats: int) -> tuple[list[dict], dict]:
    rows, exponents = [], {}
    for family, sizes in SIZES.items():
        for case, make in (("perturbed", perturbed_scene_and_frames), ("mid-fold", mid_fold_scene_and_frames)):
            series = []
            for n in sizes:
                scene, frames = make(family, n)
                correct(scene, frames[:1], PROJECTION)  # warm the pattern's caches (operators, trees)
                row = {"pattern": family, "case": case, **measure_correction(scene, frames, PROJECTION, repeats),
                       "cpu_ms_per_frame": time_solver(scene.pattern, frames, repeats),
                       "iterations_to_5_percent": iterations_to_share(scene.pattern, frames, 0.05),
                       f"residual_share_relaxed_{OVER_RELAXATION}": residual_share(scene.pattern, frames, OVER_RELAXATION)}
                print(f"  {family:12s} {case:10s} {row['faces']:6d} faces  {row['ms_per_frame']:8.3f} ms/frame wall  "
                      f"{row['cpu_ms_per_frame']:8.3f} cpu   worst gap {row['gap_before']:.3g} -> {row['gap_after']:.3g} "
                      f"({100 * row['residual_share']:.1f} %; 5 % after {row['iterations_to_5_percent']} iterations; "
                      f"no momentum, relaxation {OVER_RELAXATION}: {100 * row[f'residual_share_relaxed_{OVER_RELAXATION}']:.1f} %)",
                      flush=True)
                series.append(row)
            exponents[f"{family}, {case}"] = {"all sizes": growth_exponent(series),
                                              "1,000 to 10,000": growth_exponent(series[1:])}
            rows += series
    return rows, exponents


def petal_runs(repeats: int) -> dict:
    from origami_anim.io.scene_file import load_scene

    scene = load_scene(ROOT / "keyframes" / "petal_fold.yaml")
    raw = interpolate(scene, resolve_keyframes(scene))
    out = {}
    for carry in (False, True):
        settings = PROJECTION.with_(carry=carry)
        correct(scene, raw, settings)
        out[f"carry {str(carry).lower()}"] = measure_correction(scene, raw, settings, repeats)
    return out


def report_targets(rows: list[dict], exponents: dict, petal: dict) -> list[str]:
    big = [r for r in rows if r["faces"] >= 10_000]
    perturbed = [r for r in rows if r["case"] == "perturbed"]
    lines = []
    for name, r in petal.items():
        lines.append(_target(f"petal fold, {name}: {r['cpu_ms_per_frame']:.4f} ms/frame cpu, "
                             f"{r['ms_per_frame']:.4f} wall", r["cpu_ms_per_frame"] < 0.1, "< 0.1 ms"))
    for r in big:
        lines.append(_target(f"{r['pattern']} {r['case']} {r['faces']} faces: {r['cpu_ms_per_frame']:.2f} ms/frame cpu, "
                             f"{r['ms_per_frame']:.2f} wall", r["cpu_ms_per_frame"] < 16.0, "< 16 ms"))
    for name, e in exponents.items():
        lines.append(_target(f"growth {name}: exponent {e['all sizes']:.2f} (1,000 to 10,000: {e['1,000 to 10,000']:.2f})",
                             e["1,000 to 10,000"] <= 1.1, "linear, <= 1.1"))
    for r in perturbed:
        lines.append(_target(f"residual {r['pattern']} {r['faces']} faces: {100 * r['residual_share']:.1f} %",
                             r["residual_share"] <= 0.05, "<= 5 % after 10 iterations"))
    return lines


def _target(text: str, met: bool, goal: str) -> str:
    return f"  [{'met' if met else 'NOT met'}] {text} (target {goal})"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=7, help="timed runs per case; the median is reported")
    parser.add_argument("--json", type=Path, help="also write every figure to this JSON file")
    args = parser.parse_args(argv)
    print(f"projection solver, {ITERATIONS} iterations, one thread, median of {args.repeats} runs")
    rows, exponents = scale_runs(args.repeats)
    print("growth of cost with faces (log-log slope):")
    for name, e in exponents.items():
        print(f"  {name:24s} {e['all sizes']:.2f} over all sizes, {e['1,000 to 10,000']:.2f} from 1,000 to 10,000")
    petal = petal_runs(args.repeats)
    print("petal fold, 60 in-betweens per segment x 10 iterations:")
    for name, r in petal.items():
        print(f"  {name:12s} {r['ms_per_frame']:.4f} ms/frame wall, {r['cpu_ms_per_frame']:.4f} cpu "
              f"({r['frames']} frames), worst gap {r['gap_after']:.3g}")
    print("targets:")
    print("\n".join(report_targets(rows, exponents, petal)))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"scale": rows, "growth": exponents, "petal": petal}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
