"""What measuring costs beside the correction: 1,000 and 10,000 faces (issue 12, target 5).

    .venv/bin/python benchmarks/measure.py [--repeats 5] [--baseline main|REV|none] [--json renders/measure.json]

For a Miura-ori and a square grid of n x n cells (n = 32, 100: 1,024 and 10,000 faces), 8
in-betweens of two keys (the mid-fold case of benchmarks/scale.py: Miura-ori between two states
of its rigid motion, the grid pleated along x then along y), corrected by projection (10
iterations, carry false). Prints, per frame, medians over the repeats:
- `correct`: the projection correction as the pipeline runs it (`correction.correct` on the
  resolved keys' schedule: the iterations and the poses to corners), the target's denominator;
- `scene form`: `origami_anim.correct(scene, raw)`, which resolves the keys again first (what the
  earlier runs of this benchmark timed: key resolution is half of it at 10,000 faces);
- `measure raw` / `measure corrected`: `metrics.measure` as the pipeline calls it on the raw and
  on the corrected frames (rigid faces: no deformation metrics), and its penetration part alone;
- the ratio of the two measure calls together to the correction: target 5 is `measure <= correct` (the verdict), with the margin <= 0.8x printed beside
  (judged on CPU time against the pipeline's correction; the ratio to the scene form beside it);
- `baseline`: the same two measure calls with another revision's origami_anim/metrics/ (`--baseline`,
  main by default), timed in the same turns, and every field of its results compared with this
  tree's by np.array_equal (a difference is printed and the exit code is 1).
CPU time (time.process_time: what one core spends, which the machine's other load inflates less)
and wall time (time.perf_counter) of each; within each repeat the five are run in turn, so a load
that comes and goes falls on the correction and the measuring alike. Targets are reported, not
asserted.
"""
import os

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_name] = "1"  # before numpy loads: one core, as the targets are stated

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from origami_anim import correct  # noqa: E402  (the scene form)
from origami_anim import correction  # noqa: E402
from origami_anim.interpolation import interpolate, schedule  # noqa: E402
from origami_anim.metrics.measure import measure  # noqa: E402
from origami_anim.metrics.penetration import penetration  # noqa: E402
from origami_anim.model import generators as gen  # noqa: E402
from origami_anim.model.keyframes import resolve_keyframes  # noqa: E402
from origami_anim.model.scene import Correction  # noqa: E402
from origami_anim.pipeline import deforms  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import record  # noqa: E402  (benchmarks/record.py)
from baseline_source import module_at  # noqa: E402

SIZES = (32, 100)  # n x n cells: 1,024 and 10,000 faces
FRAMES = 8
MARGIN_RATIO = 0.8
"""A margin under issue 12 target 5 (measuring <= correcting), printed beside the verdict: a noisy run should still be under 1."""
PROJECTION = Correction.from_flat(solver="projection", iterations=10, carry=False)


METRICS_MODULES = ("broad_phase", "penetration", "gaps", "deformation", "measure")
"""origami_anim/metrics/ modules a baseline revision's `measure` is loaded from, each after those it imports."""


def baseline_metrics(revision: str):
    """`revision`'s metrics modules as modules of their own, each importing the others of the same
    revision (put in sys.modules under the package's names while they load, then taken out again):
    returns its (measure, penetration) functions."""
    directory = Path(tempfile.mkdtemp(prefix="measure_baseline_"))
    names = [f"origami_anim.metrics.{name}" for name in METRICS_MODULES]
    current = {name: sys.modules[name] for name in names if name in sys.modules}
    loaded = {}
    try:
        for name, full in zip(METRICS_MODULES, names):
            loaded[name] = sys.modules[full] = module_at(revision, f"origami_anim/metrics/{name}.py",
                                                         f"{name}_baseline", directory, register=True)
    finally:
        for full in names:
            sys.modules.pop(full, None)
        sys.modules.update(current)
    return loaded["measure"].measure, loaded["penetration"].penetration


def mid_fold(family: str, n: int):
    """The scene and its in-betweens (the keys themselves left out), as in benchmarks/scale.py."""
    pattern, keys = gen.mid_fold_keys(family, n)
    scene = gen.fold_scene(pattern, keys, inbetweens=FRAMES, correction=PROJECTION)
    key_states = resolve_keyframes(scene)
    return scene, interpolate(scene, key_states)[1:-1], key_states[0].angles, schedule(scene, key_states)


def interleaved(works: dict, n_frames: int, repeats: int) -> tuple[dict, dict]:
    """Median CPU and wall ms per frame of each of `works` (name -> callable), run in turn within
    each repeat (so the machine's other load falls on all of them alike), and their last results."""
    cpu, wall, results = {k: [] for k in works}, {k: [] for k in works}, {}
    for _ in range(repeats):
        for name, work in works.items():
            c, w = time.process_time(), time.perf_counter()
            results[name] = work()
            cpu[name].append(1000.0 * (time.process_time() - c) / n_frames)
            wall[name].append(1000.0 * (time.perf_counter() - w) / n_frames)
    return {k: {"cpu": float(np.median(cpu[k])), "wall": float(np.median(wall[k]))} for k in works}, results


def case(family: str, n: int, repeats: int, baseline=None) -> dict:
    scene, raw, first, plan = mid_fold(family, n)
    p, frames = scene.pattern, raw.n_frames
    correct(scene, raw[:1], PROJECTION)  # warm the pattern's caches (operators, tables) and compile
    measure(p, raw.corners(p)[:1], first, deforming=False)
    result = correction.correct(p, raw, plan, scene.correction)
    raw_corners, corrected, deforming = raw.corners(p), result.corners, deforms(PROJECTION)
    works = {
        "correct": lambda: correction.correct(p, raw, plan, scene.correction),
        "scene form": lambda: correct(scene, raw, PROJECTION),
        "measure raw": lambda: measure(p, raw_corners, first, deforming=False),
        "measure corrected": lambda: measure(p, corrected, first, deforming=deforming),
        "penetration": lambda: penetration(p, corrected),
    }
    if baseline:
        base_measure = baseline[0]
        base_measure(p, raw_corners[:1], first, deforming=False)  # compile
        works["baseline raw"] = lambda: base_measure(p, raw_corners, first, deforming=False)
        works["baseline corrected"] = lambda: base_measure(p, corrected, first, deforming=deforming)
    ms, out = interleaved(works, frames, repeats)
    correct_ms, raw_ms, corrected_ms = ms["correct"], ms["measure raw"], ms["measure corrected"]
    both = {k: raw_ms[k] + corrected_ms[k] for k in ("cpu", "wall")}
    row = {"pattern": family, "faces": p.n_faces, "frames": frames, "correct_ms": correct_ms,
           "correct_scene_form_ms": ms["scene form"], "measure_raw_ms": raw_ms, "measure_corrected_ms": corrected_ms,
           "penetration_corrected_ms": ms["penetration"], "measure_both_ms": both,
           "ratio_cpu": both["cpu"] / correct_ms["cpu"], "ratio_wall": both["wall"] / correct_ms["wall"],
           "ratio_scene_form_cpu": both["cpu"] / ms["scene form"]["cpu"],
           "corrected_penetrations": int(out["measure corrected"].penetrations.sum())}
    if baseline:
        base_both = {k: ms["baseline raw"][k] + ms["baseline corrected"][k] for k in ("cpu", "wall")}
        row.update({"baseline_both_ms": base_both, "baseline_ratio_cpu": base_both["cpu"] / correct_ms["cpu"],
                    "differences": [f"{which} {field}" for which in ("raw", "corrected")
                                    for field in differing_fields(out[f"measure {which}"], out[f"baseline {which}"])]})
        for which, corners in (("raw", raw_corners), ("corrected", corrected)):  # the crossing pairs themselves
            ours, theirs = penetration(p, corners), baseline[1](p, corners)
            row["differences"] += [f"{which} penetration {field}" for field in ("pairs", "depth", "offending", "pair_depth")
                                   if not np.array_equal(getattr(ours, field), getattr(theirs, field))]
    return row


METRICS_FIELDS = ("gap_max", "gap_rms", "crossing_pairs", "penetration_depth", "fold_angles", "creases_folded_through",
                  "face_flatness", "edge_length_error", "deformation_measured")


def differing_fields(ours, theirs) -> list[str]:
    """The fields of two `Metrics` that are not the same arrays (np.array_equal: shape and every value)."""
    return [f for f in METRICS_FIELDS if not np.array_equal(getattr(ours, f), getattr(theirs, f))]


def line(r: dict) -> str:
    def pair(t):
        return f"{t['cpu']:7.2f} cpu {t['wall']:7.2f} wall"

    base = (f" | baseline both {r['baseline_both_ms']['cpu']:.2f} cpu = {r['baseline_ratio_cpu']:.2f} x correct, "
            f"{'identical' if not r['differences'] else 'DIFFERENT: ' + ', '.join(r['differences'])}"
            if "baseline_both_ms" in r else "")
    return (f"  {r['pattern']:12s} {r['faces']:6d} faces  correct {pair(r['correct_ms'])} (scene form "
            f"{r['correct_scene_form_ms']['cpu']:.2f} cpu) | measure raw {pair(r['measure_raw_ms'])} | corrected "
            f"{pair(r['measure_corrected_ms'])} (penetration {r['penetration_corrected_ms']['cpu']:.2f} cpu) | "
            f"both / correct {r['ratio_cpu']:.2f} cpu, {r['ratio_wall']:.2f} wall{base}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per case; the median is reported")
    parser.add_argument("--baseline", default="main",
                        help="git revision whose origami_anim/metrics/ is timed beside this tree's ('none': skip)")
    parser.add_argument("--json", type=Path, help="also write every figure to this JSON file")
    record.add_arguments(parser)
    args = parser.parse_args(argv)
    baseline = None if args.baseline == "none" else baseline_metrics(args.baseline)
    print(f"ms per frame, {FRAMES} mid-fold in-betweens, projection 10 iterations (medians of {args.repeats}"
          f"{', baseline ' + args.baseline if baseline else ''}):")
    rows = []
    for family in ("miura-ori", "square grid"):
        for n in SIZES:
            rows.append(case(family, n, args.repeats, baseline))
            print(line(rows[-1]), flush=True)
    print(f"target 5, measuring <= correcting, at 10,000 faces (the issue's), with the margin <= {MARGIN_RATIO} x "
          f"beside (load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores):")
    for r in rows:
        met = r["ratio_cpu"] <= 1.0
        margin = "within" if r["ratio_cpu"] <= MARGIN_RATIO else "outside"
        base = f"; baseline {r['baseline_ratio_cpu']:.2f} x" if "baseline_ratio_cpu" in r else ""
        print(f"  [{'met' if met else 'NOT met'}] {r['pattern']} {r['faces']} faces: measuring raw + corrected "
              f"{r['measure_both_ms']['cpu']:.2f} ms/frame cpu = {r['ratio_cpu']:.2f} x the correction "
              f"({r['correct_ms']['cpu']:.2f}; target <= 1, {margin} the margin {MARGIN_RATIO}); one measure {r['measure_corrected_ms']['cpu'] / r['correct_ms']['cpu']:.2f} x; "
              f"{r['ratio_scene_form_cpu']:.2f} x the scene form{base}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=1))
    record.write("measure", recorded_targets(rows), args)
    return 1 if any(r.get("differences") for r in rows) else 0


def recorded_targets(rows: list[dict]) -> list[record.Target]:
    """Target 5 as benchmarks/results/measure.json records it: the 10,000-face case whose measuring costs most."""
    cases = [record.Case(what=f"{r['pattern']} {r['faces']:,} faces, raw + corrected", figure=r["measure_both_ms"]["cpu"],
                         baseline_figure=r["correct_ms"]["cpu"], met=r["ratio_cpu"] <= 1.0)
             for r in rows if r["faces"] >= 10_000]
    return record.headline("12.5", f"measuring at 10,000 faces ({FRAMES} mid-fold frames), the dearest against its correction",
                           cases, unit="ms per frame (CPU)", goal="<= the correction's (ratio <= 1)",
                           baseline="the projection correction (10 iterations) as the pipeline runs it",
                           by=record.over_baseline)


if __name__ == "__main__":
    sys.exit(main())
