"""Contact's cost from 100 to 10,000 faces against the bare projection solver, measured in one run.

The scenes (`scene_of`): a Miura-ori (`generators.miura_ori`, n x n cells) and a triangulated
square grid pleated as an accordion (`generators.square_grid` with diagonals), each folding from
`--start` (share of 180 degrees, default 0.9) to flat (180): the last frames are flat stacks, where
contact has the most to hold apart. `--frames` in-betweens, thickness 2 % of a cell, the projection
solver's defaults (10 iterations, carry: true), corrected by `correct()` as a scene runs:

- bare: `effects: []`, the projection solver's compiled carried loop;
- contact: `effects: [contact: {thickness}]`, frame by frame through the solver's contact hooks;
- before: the same with `origami_anim/effects/contact.py` and `contact_barrier.py` (the closing
  steps) of git revision `--baseline` (default: main before this work) loaded in their place, so
  before and after run on the same machine load.

Each repeat runs the three in turn (interleaved), times are the medians of `correct()`'s own wall
time per frame; the ratio contact / bare is what the issue's target judges (contact adds at most
3x the bare solver's time at 10,000 faces: contact / bare <= 4). Then, from one profiled contact
run, where contact's time goes (ipctk's CCD narrow phase, its broad phases, per-vertex safe
distances, the rigid fits, the closing steps' barrier Hessian and factorisation, the rest), which
is what bounds it; the crossings of the contact run
(between faces that share no vertex, and at a shared vertex: `metrics.thickness`), the smallest
distance over the thickness, and what measuring them costs per frame.

    PYTHONPATH=$PWD python benchmarks/contact.py [--sizes 10 32 50 100] [--families miura-ori grid]
        [--frames 8] [--repeat 2] [--baseline REV | --no-baseline] [--json renders/contact.json]

`--example FILE` instead runs a real pattern (a FOLD file from flat to folded, or a scene), e.g.
../shared/examples/origami-simulator/BoxPleatPyramid.fold (2,601 faces): its frames interpolated
by fold angles (`--inbetweens`), corrected by the projection solver with and without contact
(thickness `--thickness` times the sheet's diagonal), with the crossings of each. A scene with a
contact effect (keyframes/petal_fold_contact.yaml) runs as it is, and without its effects.
"""
from __future__ import annotations

import argparse
import cProfile
import dataclasses
import importlib.util
import inspect
import json
import pstats
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import ipctk
import numpy as np

from origami_anim.correction import correct
from origami_anim.effects.contact import Contact
from origami_anim.interpolation import interpolate, schedule
from origami_anim.metrics.penetration import penetration
from origami_anim.metrics.thickness import crossings_at_shared_vertex, thickness
from origami_anim.model import generators
from origami_anim.model.keyframes import resolve_keyframes
from origami_anim.model.scene import Correction, Effect

import record
from baseline_source import module_at

ROOT = Path(__file__).resolve().parent.parent
THICKNESS = 0.02  # of a cell
TARGET = 4.0  # contact / bare at 10,000 faces: contact adds at most 3x the bare solver's time
BASELINE = "8632d38"  # main before this work (branch contact-scale)
GRID_CELLS = {10: 7, 32: 22, 50: 35, 100: 71}  # a grid of n x n cells with diagonals has 2 n^2 faces
PARTS = (("CCD (narrow phase)", ("compute_collision_free_stepsize",)), ("broad phases", ("build",)),
         ("safe distances", ("compute_per_vertex_safe_distances",)), ("rigid fits", ("_fit_faces", "svd")),
         ("barrier Hessian", ("hessian",)),
         ("closing factorisation", ("cum:factorise",)))  # "cum:": the call's cumulative time (its own and its callees')
MODULES = ("contact", "contact_barrier")  # origami_anim/effects/*.py swapped for `--baseline`'s


def scene_of(family: str, n: int, frames: int, start: float, end: float = 1.0):
    """The scene folding from `start` to `end` (shares of 180 degrees), and its contact thickness."""
    if family == "miura-ori":
        pattern = generators.miura_ori(n, n)
        keys = [generators.miura_fold_angles(pattern, start * np.pi), generators.miura_fold_angles(pattern, end * np.pi)]
        cell = pattern.sheet_size / n
    else:
        cells = GRID_CELLS.get(n, n)
        pattern = generators.square_grid(cells, cells, diagonals=True)
        keys = [generators.grid_pleat_angles(pattern, start * np.pi, 0), generators.grid_pleat_angles(pattern, end * np.pi, 0)]
        cell = pattern.sheet_size / cells
    correction = Correction.from_flat(solver="projection", iterations=10, carry=True)
    return generators.fold_scene(pattern, keys, inbetweens=frames, correction=correction), THICKNESS * cell


def load_baseline(revision: str) -> dict:
    """origami_anim/effects/{contact,contact_barrier}.py of `revision`, as modules of their own (the
    barrier's module imports the contact module of the same revision)."""
    directory = Path(tempfile.mkdtemp(prefix="contact_baseline_"))
    modules = {}
    with contact_module(modules):
        for name in MODULES:
            modules[name] = sys.modules[f"origami_anim.effects.{name}"] = module_at(
                revision, f"origami_anim/effects/{name}.py", f"{name}_baseline", directory, register=True)
    if not hasattr(modules["contact"].ContactRun, "seconds"):
        modules["contact"].ContactRun.seconds = 0.0  # the solvers ask a contact run for its own clock; old ones kept none
    for run in (modules["contact"].ContactRun, modules["contact_barrier"].ClosedContactRun):
        if "frame" not in inspect.signature(run.finish).parameters:  # the store hook names the frame; old runs counted
            run.finish = _ignoring_frame(run.__dict__.get("finish", run.finish))
    return modules


def _ignoring_frame(finish):
    def finish_frame(self, corners, frame=None):
        return finish(self, corners)
    return finish_frame


@contextmanager
def contact_module(modules: dict | None):
    """The solvers' contact hooks import `origami_anim.effects.contact` (and `.contact_barrier`) when a
    run starts: `modules` in their place (those given; the others as they are)."""
    names = [f"origami_anim.effects.{name}" for name in MODULES]
    current = {name: importlib.import_module(name) for name in names}
    for name in MODULES:
        if modules and name in modules:
            sys.modules[f"origami_anim.effects.{name}"] = modules[name]
    try:
        yield
    finally:
        sys.modules.update(current)


@contextmanager
def counted_tries(module, counter: dict):
    """Count the barrier Newton tries (`_try_step` calls) of the closing `module` into counter["tries"]."""
    inner = module._try_step

    def counting(state, run):
        counter["tries"] += 1
        return inner(state, run)

    module._try_step = counting
    try:
        yield
    finally:
        module._try_step = inner


def open_frames(pattern, corners: np.ndarray, t: float, closing) -> int:
    """Frames whose worst gap is above what a closed frame may keep (`NewtonContact.acceptable`)."""
    from origami_anim.metrics.gaps import gap_stats

    bound = max(closing.UNCLOSED * pattern.sheet_size, closing.UNCLOSED_SHARE * t)
    return int((gap_stats(pattern, corners)[0] > bound).sum())


def profile_shares(run) -> dict:
    """Share of `run`'s time in each of `PARTS` (by the profiler's own time of those calls) and the rest."""
    profiler = cProfile.Profile()
    profiler.enable()
    run()
    profiler.disable()
    stats = pstats.Stats(profiler).stats
    total = sum(v[2] for v in stats.values())
    shares = {}
    for label, names in PARTS:
        own = [n for n in names if not n.startswith("cum:")]
        whole = [n[4:] for n in names if n.startswith("cum:")]
        shares[label] = (sum(v[2] for k, v in stats.items() if k[2] in own or any(
            k[2].endswith((f".{n}>", f" {n}>")) or f"'{n}'" in k[2] for n in own))
            + sum(v[3] for k, v in stats.items() if k[2] in whole)) / total
    shares["rest"] = 1.0 - sum(shares.values())
    return shares


def measure(family: str, n: int, frames: int, start: float, end: float, repeat: int, baseline) -> dict:
    scene, t = scene_of(family, n, frames, start, end)
    pattern = scene.pattern
    keys = resolve_keyframes(scene)
    raw, plan = interpolate(scene, keys), schedule(scene, keys)
    bare_settings = scene.correction
    with_contact = dataclasses.replace(scene, effects=(Effect("contact", {"thickness": t}),)).correction
    from origami_anim.effects import contact_barrier

    tries = {"contact": {"tries": 0}, "before": {"tries": 0}}

    def now():
        with counted_tries(contact_barrier, tries["contact"]):
            return correct(pattern, raw, plan, with_contact)

    runs = {"bare": lambda: correct(pattern, raw, plan, bare_settings), "contact": now}
    if baseline is not None:
        def before():
            with contact_module(baseline), counted_tries(baseline["contact_barrier"], tries["before"]):
                return correct(pattern, raw, plan, with_contact)
        runs["before"] = before
    correct(pattern, raw[:2], plan, bare_settings)  # load the compiled kernels, warm the pattern's caches: unclocked
    correct(pattern, raw[:2], plan, with_contact)
    times = {k: [] for k in runs}
    results = {}
    for counter in tries.values():
        counter["tries"] = 0
    for _ in range(repeat):
        for label, run in runs.items():
            results[label] = run()
            times[label].append(results[label].ms_per_frame)
    ms = {k: float(np.median(v)) for k, v in times.items()}
    out = results["contact"].corners
    at_vertex, apart = crossings_at_shared_vertex(pattern, penetration(pattern, out))
    start_clock = time.perf_counter()
    measured = thickness(pattern, out, t)
    thickness_ms = 1e3 * (time.perf_counter() - start_clock) / len(out)
    row = dict(family=family, faces=pattern.n_faces, frames=len(out), bare_ms=ms["bare"], contact_ms=ms["contact"],
               ratio=ms["contact"] / ms["bare"], before_ms=ms.get("before"),
               before_ratio=ms["before"] / ms["bare"] if "before" in ms else None,
               crossings_apart=int(apart.sum()), crossings_at_shared_vertex=int(at_vertex.sum()),
               sheet_crossings=int(sum(Contact(pattern, t).crossing(f) for f in out)),
               min_distance_share=float(measured.min_distance.min() / t), thickness_ms=thickness_ms,
               open_frames=open_frames(pattern, out, t, contact_barrier),
               tries_per_frame=tries["contact"]["tries"] / (repeat * len(out)))
    row["parts"] = profile_shares(runs["contact"])
    if "before" in results:
        before_at_vertex, before_apart = crossings_at_shared_vertex(pattern, penetration(pattern, results["before"].corners))
        row["before_crossings_apart"] = int(before_apart.sum())
        row["before_crossings_at_shared_vertex"] = int(before_at_vertex.sum())
        row["before_open_frames"] = open_frames(pattern, results["before"].corners, t, contact_barrier)
        row["before_tries_per_frame"] = tries["before"]["tries"] / (repeat * len(out))
    return row


def print_rows(rows: list[dict]) -> None:
    print(f"{'pattern':<10} {'faces':>6} {'bare ms':>8} {'contact ms':>10} {'ratio':>6} {'before ms':>10} "
          f"{'ratio':>6} {'speed-up':>8} {'x apart':>7} {'x vertex':>8} {'sheet x':>7} {'min d/T':>7} {'thick. ms':>9} "
          f"{'open':>5} {'tries/fr':>8}")
    for r in rows:
        before = (f"{r['before_ms']:>10.1f} {r['before_ratio']:>6.1f} {r['before_ms'] / r['contact_ms']:>7.1f}x"
                  if r["before_ms"] is not None else f"{'':>10} {'':>6} {'':>8}")
        print(f"{r['family']:<10} {r['faces']:>6} {r['bare_ms']:>8.2f} {r['contact_ms']:>10.1f} {r['ratio']:>6.1f} {before} "
              f"{r['crossings_apart']:>7} {r['crossings_at_shared_vertex']:>8} {r['sheet_crossings']:>7} "
              f"{r['min_distance_share']:>7.2f} {r['thickness_ms']:>9.2f} {r['open_frames']:>5} {r['tries_per_frame']:>8.1f}")
    print("\nwhere contact's time goes (one profiled run):")
    print(f"{'pattern':<10} {'faces':>6} " + " ".join(f"{label:>18}" for label, _ in PARTS) + f" {'rest':>8}")
    for r in rows:
        print(f"{r['family']:<10} {r['faces']:>6} " + " ".join(f"{100 * r['parts'][label]:>17.0f}%" for label, _ in PARTS)
              + f" {100 * r['parts']['rest']:>7.0f}%")


def print_targets(rows: list[dict]) -> None:
    for r in rows:
        if r["faces"] < 9000:
            continue
        worst = max(r["parts"], key=r["parts"].get)
        met = "[met]" if r["ratio"] <= TARGET else "[NOT met]"
        print(f"target: {r['family']} at {r['faces']} faces, contact adds {r['ratio'] - 1:.1f}x the bare solver's time "
              f"(contact / bare {r['ratio']:.1f}, at most {TARGET:g}) {met}; bounded by {worst} "
              f"({100 * r['parts'][worst]:.0f} % of contact's time)")
    for r in rows:
        if "before_crossings_apart" in r:
            print(f"crossings with before's code ({r['faces']} faces): apart {r['before_crossings_apart']}, at a shared "
                  f"vertex {r['before_crossings_at_shared_vertex']}, open frames {r['before_open_frames']}, barrier tries "
                  f"a frame {r['before_tries_per_frame']:.1f} (this code: {r['crossings_apart']}, "
                  f"{r['crossings_at_shared_vertex']}, {r['open_frames']}, {r['tries_per_frame']:.1f})")
    apart = sum(r["crossings_apart"] for r in rows)
    print(f"crossings between faces sharing no vertex, all rows: {apart} {'[met]' if apart == 0 else '[NOT met]'}")
    if len(rows) >= 2:
        for family in dict.fromkeys(r["family"] for r in rows):
            mine = [r for r in rows if r["family"] == family]
            if len(mine) >= 2:
                x = np.log([r["faces"] for r in mine])
                y = np.log([r["contact_ms"] for r in mine])
                print(f"growth ({family}): contact ms ~ faces^{np.polyfit(x, y, 1)[0]:.2f} from {mine[0]['faces']} "
                      f"to {mine[-1]['faces']} faces (faces x log(faces): ~1.1)")


def example(path: str, inbetweens: int, share: float) -> None:
    import dataclasses

    from origami_anim import pipeline
    from origami_anim.io.scene_file import load_scene
    from origami_anim.metrics.gaps import gap_stats
    from origami_anim.metrics.thickness import crossings_at_shared_vertex
    from origami_anim.model.scene import Effect

    scene = load_scene(path)
    own = next((e for e in scene.effects if e.kind == "contact"), None)
    if own is None:  # a pattern: fold it by its angles with the projection solver
        scene = scene.with_correction(solver="projection", carry=True)
        scene = dataclasses.replace(scene, animation=dataclasses.replace(scene.animation, inbetweens=inbetweens,
                                                                         interpolation="fold-angles"))
    pattern = scene.pattern
    t = float(own.params["thickness"]) if own else share * pattern.sheet_size  # a contact scene: as it is
    contact = Contact(pattern, t)
    print(f"{path}: {pattern.n_faces} faces, {scene.n_frames} frames, thickness {t:.3g}")
    for label, effects in (("bare", ()), ("contact", (Effect("contact", {"thickness": t}),))):
        run = pipeline.run(dataclasses.replace(scene, effects=effects), with_metrics=False)
        out = run.corrected_corners()
        at_vertex, apart = crossings_at_shared_vertex(pattern, penetration(pattern, out))
        print(f"{label:>8}: {run.correction.ms_per_frame:9.1f} ms per frame; frames whose sheet crosses "
              f"{sum(contact.crossing(f) for f in out)} / {len(out)}; crossing pair-frames: faces sharing no vertex "
              f"{int(apart.sum())}, at a shared vertex {int(at_vertex.sum())}; worst gap {gap_stats(pattern, out)[0].max():.3g}; "
              f"smallest distance / T {thickness(pattern, out, t).min_distance.min() / t:.2f}", flush=True)
        if effects:
            gaps = gap_stats(pattern, out)[0]
            print("   per frame (crossings at a shared vertex, apart; worst gap): " + ", ".join(
                f"{j}: {v}, {a}; {g:.2g}" for j, (v, a, g) in enumerate(zip(at_vertex, apart, gaps))), flush=True)
            print(f"target: with contact, 0 crossings between faces sharing no vertex: {int(apart.sum())} "
                  f"{'[met]' if apart.sum() == 0 else '[NOT met]'}; {run.correction.ms_per_frame:.0f} ms per frame "
                  f"({pattern.n_faces} faces); crossings at a shared vertex (projection's hinge gaps, left to the "
                  f"exact solvers): {int(at_vertex.sum())}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10, 32, 50, 100],
                        help="Miura-ori cells per side (n^2 faces); the grid takes 7, 22, 35, 71 for them (2 n^2 faces)")
    parser.add_argument("--families", nargs="+", default=["miura-ori", "grid"], choices=["miura-ori", "grid"])
    parser.add_argument("--frames", type=int, default=8, help="in-betweens from the start to flat")
    parser.add_argument("--start", type=float, default=0.9, help="first key's fold, share of 180 degrees")
    parser.add_argument("--end", type=float, default=1.0, help="last key's fold, share of 180 degrees (1: flat stacks)")
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--baseline", default=BASELINE, help="git revision of contact.py to run beside (before)")
    parser.add_argument("--no-baseline", action="store_true")
    parser.add_argument("--json", help="write the rows here")
    parser.add_argument("--example", help="a FOLD or scene file to fold with and without contact instead")
    parser.add_argument("--inbetweens", type=int, default=6)
    parser.add_argument("--thickness", type=float, default=0.005, help="as a share of the sheet's diagonal")
    record.add_arguments(parser)
    args = parser.parse_args()
    ipctk.set_logger_level(ipctk.LoggerLevel.error)
    if args.example:
        example(args.example, args.inbetweens, args.thickness)
        return
    baseline = None if args.no_baseline else load_baseline(args.baseline)
    print(f"ipctk {ipctk.__version__}, {ipctk.get_num_threads()} threads; thickness {THICKNESS} of a cell; folding from "
          f"{args.start:g} to {args.end:g} x 180 degrees in {args.frames} in-betweens; projection, 10 iterations, carry: true; "
          f"median of {args.repeat} interleaved repeats; before = effects/contact*.py at {args.baseline if baseline else '-'}",
          flush=True)
    rows = []
    for family in args.families:
        for n in args.sizes:
            rows.append(measure(family, n, args.frames, args.start, args.end, args.repeat, baseline))
            r = rows[-1]
            print(f"  {family} {r['faces']} faces: bare {r['bare_ms']:.2f} ms, contact {r['contact_ms']:.1f} ms "
                  f"({r['ratio']:.1f}x)" + (f", before {r['before_ms']:.1f} ms ({r['before_ratio']:.1f}x)"
                                             if r["before_ms"] is not None else ""), flush=True)
    print()
    print_rows(rows)
    print()
    print_targets(rows)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(rows, indent=1))
    record.write("contact", recorded_targets(rows, args.frames), args)


def recorded_targets(rows: list[dict], frames: int) -> list[record.Target]:
    """Issue 8's contact cost as benchmarks/results/contact.json records it: the 10,000-face case dearest against bare."""
    cases = [record.Case(what=f"{r['family']} {r['faces']:,} faces, crossings apart {r['crossings_apart']}, at a shared "
                              f"vertex {r['crossings_at_shared_vertex']}"
                              + (f", before {r['before_ms']:,.0f} ms" if r["before_ms"] is not None else ""),
                         figure=r["contact_ms"], baseline_figure=r["bare_ms"], met=r["ratio"] <= TARGET)
             for r in rows if r["faces"] >= 9000]
    return record.headline("8.contact", f"correct() with contact, {frames} in-betweens to flat stacks, the dearest against "
                           "bare", cases, unit="ms per frame (wall)",
                           goal=f"contact / bare <= {TARGET:g} (adds at most {TARGET - 1:g}x the bare solver's time)",
                           baseline="the bare projection solver (effects: [], carried)", by=record.over_baseline)


if __name__ == "__main__":
    main()
