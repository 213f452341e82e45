"""Contact closed by the Newton barrier (effects/contact_barrier.py): crossings, gap, distance, time.

Per solver, keyframes/petal_fold_contact.yaml (or `--scene FILE`) run with its contact effect and
without it (`effects: []`): crossing pair-frames between faces sharing no vertex and at a shared
vertex, those added over the raw frames, the smallest distance between layers (over the
thickness), the worst gap, how far each key moved (worst fold angle, degrees), the worst corner
step over its segment's largest raw step, and the correction's time per frame. The machine is
shared: read the ratios of one run, not the absolute times.

    PYTHONPATH=$PWD python benchmarks/newton_contact.py [--solvers projection newton kinematic semi-implicit explicit]
    PYTHONPATH=$PWD python benchmarks/newton_contact.py --hessian diagonal --solvers newton
    PYTHONPATH=$PWD python benchmarks/newton_contact.py --miura 50 50 --frames 12

`--hessian diagonal` runs the barrier with only each vertex's own 3 x 3 Hessian block (the vertex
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
from origami_anim.effects import contact_barrier
from origami_anim.effects.contact import Contact
from origami_anim.errors import CorrectionError, NumericalError
from origami_anim.interpolation import key_frame_indices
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
    args = parser.parse_args()
    ipctk.set_logger_level(ipctk.LoggerLevel.error)
    contact_barrier.HESSIAN = args.hessian
    if args.miura:
        miura(*args.miura, args.frames, args.rho, args.thickness)
    else:
        scenes(args.scene, args.solvers)


if __name__ == "__main__":
    main()
