"""Contact closed by the Newton barrier (effects/contact_barrier.py): crossings, gap, distance, time.

Per solver, keyframes/petal_fold_contact.yaml (or `--scene FILE`) run with its contact effect and
without it (`effects: []`): crossing pair-frames between faces sharing no vertex and at a shared
vertex, those added over the raw frames, the smallest distance between layers (over the
thickness), the worst gap, how far each key moved (worst fold angle, degrees; worst corner once
the sheet is aligned rigidly, in thicknesses), the worst corner
step over its segment's largest raw step, and the correction's time per frame. The machine is
shared: read the ratios of one run, not the absolute times.

    PYTHONPATH=$PWD python benchmarks/newton_contact.py [--solvers projection newton kinematic semi-implicit explicit]
    PYTHONPATH=$PWD python benchmarks/newton_contact.py --hessian diagonal --solvers newton
    PYTHONPATH=$PWD python benchmarks/newton_contact.py --miura 50 50 --frames 12
    PYTHONPATH=$PWD python benchmarks/newton_contact.py --solvers projection --thicknesses 0.0005 0.001 0.0025 0.005
    PYTHONPATH=$PWD python benchmarks/newton_contact.py --solvers projection --reclose 0.0005 0.001 0.0025 0.005

`--reclose` runs the scene once, then closes each key's corrected pose again at each thickness in
turn (from the last one, pulled toward the written key): how much of a key's move thickness needs.
`--once` corrects every segment once (correction.py corrects a segment that pops again: its cost
and its effect, compared). `--thicknesses` runs the scene with contact at each thickness and prints how far each key moves:
on the Petal fold the last key's worst crease turns like sqrt(T) (see correction.py's note on keys
with contact). `--hessian diagonal` runs the barrier with only each vertex's own 3 x 3 Hessian block (the vertex
system's fixed pattern) instead of the full one, to compare. `--miura NX NY` instead folds a
Miura-ori of NX x NY parallelograms from flat toward flat (`--rho` the last frame's zigzag angle,
degrees) on its rigid motion, every frame reached by the Newton solver with the barrier from the
one before (`contact_barrier.close`), thickness `--thickness` times a cell.
"""
from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import ipctk
import numpy as np

from origami_anim import pipeline
from origami_anim.effects import contact, contact_barrier
from origami_anim.effects.contact import Contact
from origami_anim.errors import CorrectionError, NumericalError
from origami_anim.interpolation import key_frame_indices, schedule
from origami_anim.io.key_checks import aligned_distance
from origami_anim.io.scene_file import load_scene
from origami_anim.metrics.gaps import gap_stats
from origami_anim.metrics.measure import continuous_fold_angles
from origami_anim.metrics.penetration import penetration
from origami_anim.metrics.smoothness import step_ratio
from origami_anim.metrics.thickness import added_crossings, crossings_at_shared_vertex, thickness
from origami_anim.model import generators

ROOT = Path(__file__).resolve().parent.parent


def measure(scene, t: float) -> dict:
    run = pipeline.run(scene, with_metrics=False)
    pattern, raw, out = scene.pattern, run.raw_corners(), run.corrected_corners()
    result = penetration(pattern, out)
    at_vertex, apart = crossings_at_shared_vertex(pattern, result)
    keys = key_frame_indices(scene)
    moved = np.degrees(np.abs(continuous_fold_angles(pattern, out)[keys] - continuous_fold_angles(pattern, raw)[keys]))
    return {"apart": int(apart.sum()), "at vertex": int(at_vertex.sum()),
            "added": int(added_crossings(penetration(pattern, raw), result)[0].sum()),
            "distance / T": float(thickness(pattern, out, t).min_distance.min() / t),
            "worst gap": float(gap_stats(pattern, out)[0].max()),
            "keys moved (deg)": " ".join(f"{m:.1f}" for m in moved.max(axis=1)),
            "keys moved (T)": " ".join(f"{aligned_distance(raw[k], out[k]) / t:.1f}" for k in keys),
            "step / raw": float(step_ratio(raw, out, keys).max()),
            "ms / frame": run.correction.ms_per_frame}


def scenes(path: Path, solvers) -> None:
    base = load_scene(path)
    t = float(base.effects[0].params["thickness"])
    print(f"{path.name}: thickness {t:g}")
    rows = []
    for name in solvers:
        scene = base.with_correction(solver=name)
        for label, variant in ((f"{name} + contact", scene), (f"{name} bare", dataclasses.replace(scene, effects=()))):
            try:
                rows.append((label, measure(variant, t)))
            except (CorrectionError, NumericalError) as error:  # e.g. the diagonal Hessian's frames that do not close
                print(f"{label}: refused: {error}")
    if rows:
        table(rows)


def thickness_scan(path: Path, solver: str, thicknesses) -> None:
    """How far each key moves with the thickness: the scene with contact at each T, one run each."""
    from origami_anim.model.scene import Effect

    base = load_scene(path).with_correction(solver=solver)
    print(f"{path.name}, {solver} + contact: keys moved (worst fold angle, degrees; worst corner / T) by thickness")
    for t in thicknesses:
        scene = dataclasses.replace(base, effects=(Effect("contact", {"thickness": t}),))
        row = measure(scene, t)
        print(f"  T {t:<8g} degrees {row['keys moved (deg)']:>22s}   corner / T {row['keys moved (T)']:>18s}   "
              f"step / raw {row['step / raw']:.2f}")


def reclose(path: Path, solver: str, thicknesses) -> None:
    """Whether the keys' moves are thickness's: the scene run once at its own thickness, then each
    key's corrected pose closed again at each thickness in turn (from the last, with a pull toward
    the written key that fades slowly: PULL_DECAY 0.9 over 250 barrier steps), printing the worst
    crease's turn from the written key. Moves that shrink with T are what thickness needs there."""
    from origami_anim.metrics.measure import continuous_fold_angles
    from origami_anim.model.poses import Poses
    from origami_anim.model.rotations import matrix_to_quat
    from origami_anim.solvers import newton

    scene = load_scene(path).with_correction(solver=solver)
    run = pipeline.run(scene, with_metrics=False)
    pattern, raw, out = scene.pattern, run.raw_corners(), run.corrected_corners()
    keys = key_frame_indices(scene)[1:]
    root = schedule(scene, run.keys).root
    contact_barrier.PULL_DECAY = 0.9
    print(f"{path.name}, {solver} + contact: each key's pose closed again at thickness T, worst crease turn (degrees)")
    print(f"  {'T':>8s}" + "".join(f"{'key at frame ' + str(k):>18s}" for k in keys))
    current = {k: out[k] for k in keys}
    for t in thicknesses:
        cells = []
        for k in keys:
            closing = contact_barrier.NewtonContact(Contact(pattern, t))
            rot, pos = contact.rigid_motions(pattern, current[k])
            sides = np.sign(continuous_fold_angles(pattern, out[k - 1:k + 1])[-1:])
            state = newton.NewtonState(pattern, Poses(matrix_to_quat(rot)[None], pos[None]), root, sides)
            closing.begin(state, here=True)
            closing.target, closing.mu = closing.contact.points(raw[k]), contact_barrier.PULL
            for _ in range(250):
                contact_barrier.barrier_step(state, closing)
            contact_barrier.settle(state, closing, 100)
            current[k] = state.corners()[0]
            turn = continuous_fold_angles(pattern, np.stack([out[k], current[k]]))[-1] - \
                continuous_fold_angles(pattern, np.stack([out[k], raw[k]]))[-1]
            closed = closing.settled(state)
            cells.append(f"{np.degrees(np.abs(turn)).max():.2f}{'' if closed else ' (open)'}")
        print(f"  {t:8g}" + "".join(f"{c:>18s}" for c in cells))


def table(rows) -> None:
    columns = list(rows[0][1])
    print(f"{'':24s}" + "".join(f"{c:>18s}" for c in columns))
    for label, row in rows:
        cells = [f"{v:18.3g}" if isinstance(v, float) else f"{v!s:>18s}" for v in row.values()]
        print(f"{label:24s}" + "".join(cells))


def miura(nx: int, ny: int, frames: int, rho_end: float, share: float) -> None:
    pattern = generators.miura_ori(nx, ny)
    rho = np.radians(np.linspace(0.0, rho_end, frames))
    raw = generators.folded_poses(pattern, generators.miura_fold_angles(pattern, rho)).corners(pattern)
    t = share  # the cell's sides are 1
    run = contact_barrier.NewtonContact(Contact(pattern, t))
    out, seconds = [], []
    for frame in raw:
        started = time.perf_counter()
        out.append(contact_barrier.close(run, frame).corners()[0])
        seconds.append(time.perf_counter() - started)
    out = np.stack(out)
    result = penetration(pattern, out)
    at_vertex, apart = crossings_at_shared_vertex(pattern, result)
    raw_result = penetration(pattern, raw)
    print(f"Miura-ori {nx} x {ny}: {pattern.n_faces} faces, {frames} frames, zigzag 0 -> {rho_end:g} degrees, "
          f"thickness {t:g}")
    print(f"  raw: crossing pair-frames {int(raw_result.pairs.sum())}, distance / T "
          f"{thickness(pattern, raw, t).min_distance.min() / t:.3g}")
    print(f"  newton + contact: apart {int(apart.sum())}, at a shared vertex {int(at_vertex.sum())}, "
          f"distance / T {thickness(pattern, out, t).min_distance.min() / t:.3g}, worst gap "
          f"{gap_stats(pattern, out)[0].max():.3g}, barrier steps {run.steps}")
    print(f"  time per frame: median {1000 * np.median(seconds):.0f} ms, worst {1000 * max(seconds):.0f} ms")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", type=Path, default=ROOT / "keyframes" / "petal_fold_contact.yaml")
    parser.add_argument("--solvers", nargs="+", default=["projection", "newton", "kinematic", "semi-implicit", "explicit"])
    parser.add_argument("--hessian", choices=["full", "diagonal"], default="full")
    parser.add_argument("--miura", type=int, nargs=2, metavar=("NX", "NY"))
    parser.add_argument("--frames", type=int, default=12)
    parser.add_argument("--rho", type=float, default=170.0)
    parser.add_argument("--thickness", type=float, default=0.01)
    parser.add_argument("--reclose", type=float, nargs="+", metavar="T",
                        help="instead: each key's corrected pose closed again at each thickness T in turn")
    parser.add_argument("--once", action="store_true",
                        help="correct every segment once (no second pass where a segment pops), to compare")
    parser.add_argument("--thicknesses", type=float, nargs="+", metavar="T",
                        help="instead: run the scene's first solver with contact at each thickness T")
    args = parser.parse_args()
    ipctk.set_logger_level(ipctk.LoggerLevel.error)
    contact_barrier.HESSIAN = args.hessian
    if args.once:
        from origami_anim import correction

        correction.RECORRECT_ABOVE = float("inf")
    if args.miura:
        miura(*args.miura, args.frames, args.rho, args.thickness)
    elif args.reclose:
        reclose(args.scene, args.solvers[0], args.reclose)
    elif args.thicknesses:
        thickness_scan(args.scene, args.solvers[0], args.thicknesses)
    else:
        scenes(args.scene, args.solvers)


if __name__ == "__main__":
    main()
