"""Contact's cost from 100 to 10,000 faces, against the bare projection solver in the same run.

The scene: a triangulated square grid pleated as an accordion from 162 degrees to flat (180),
every frame's faces disturbed (hinges opened by 1 % of a cell, turned 0.5 degrees), so the solver
has gaps to close and contact has layers to hold apart (thickness 2 % of a cell) at the end.

Per frame: bare = 10 projection iterations (momentum 0.7) from the frame; contact = the same 10
iterations as 2 rounds of 5, each followed by contact, after contact's move from the previous
corrected frame (`Contact.frame`). Also the metrics per frame: thickness violations
(`metrics.thickness`) and crossings (`metrics.penetration`). Times are wall-clock medians over
repeats; the machine is shared, so read the ratios (measured in one run), not the absolute times.

    PYTHONPATH=$PWD python benchmarks/contact.py [--sizes 7 22 50 71] [--frames 5] [--repeat 2]

`--example FILE` instead runs a real pattern (a FOLD file from flat to folded, or a scene), e.g.
../shared/examples/origami-simulator/BoxPleatPyramid.fold (2,601 faces): its frames interpolated
by fold angles (`--inbetweens`), corrected by the projection solver with and without contact
(thickness `--thickness` times the sheet's diagonal), with the crossings of each. A scene with a
contact effect (keyframes/petal_fold_contact.yaml) runs as it is, and without its effects.
"""
from __future__ import annotations

import argparse
import time

import ipctk
import numpy as np

from origami_anim.effects.contact import Contact, rigid_motions
from origami_anim.metrics.penetration import penetration
from origami_anim.metrics.thickness import thickness
from origami_anim.model import generators
from origami_anim.model.poses import Poses
from origami_anim.solvers import projection

THICKNESS = 0.02
ITERATIONS = 10


def frames_of(n: int, count: int) -> tuple:
    pattern = generators.square_grid(n, n, diagonals=True)
    rho = np.linspace(0.9 * np.pi, np.pi, count)
    exact = generators.folded_poses(pattern, generators.grid_pleat_angles(pattern, rho, 0))
    disturbed = generators.perturbed(exact, 0.01, np.radians(0.5), seed=1)
    start = Poses(np.concatenate([exact.rot[:1], disturbed.rot[1:]]), np.concatenate([exact.pos[:1], disturbed.pos[1:]]))
    return pattern, start.corners(pattern)


def solver(pattern, iterations: int):
    state = projection.ProjectionState(pattern, Poses.flat(pattern))

    def solve(corners: np.ndarray) -> np.ndarray:
        rot, pos = rigid_motions(pattern, corners)
        state.set_poses(rot[None], pos[None])
        state.previous_rows = state.energy = None
        for _ in range(iterations):
            projection.projection_step(state, 1.0, None, 0.7)
        return state.corners()[0]
    return solve


def timed(run, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def measure(n: int, count: int, repeat: int) -> dict:
    pattern, frames = frames_of(n, count)
    contact = Contact(pattern, THICKNESS)
    bare_solve, half_solve = solver(pattern, ITERATIONS), solver(pattern, ITERATIONS // 2)
    bare_solve(frames[0])  # compile and warm the caches outside the clock
    contact.check_start(frames[0])
    out = np.empty_like(frames)

    def bare():
        for frame in frames[1:]:
            bare_solve(frame)

    def with_contact():
        out[0] = frames[0]
        for j in range(1, count):
            out[j] = contact.frame(out[j - 1], frames[j], half_solve, rounds=2)

    steps = count - 1
    t_bare = timed(bare, repeat) / steps
    t_contact = timed(with_contact, repeat) / steps
    t_thickness = timed(lambda: thickness(pattern, out[1:], THICKNESS), repeat) / steps
    t_penetration = timed(lambda: penetration(pattern, out[1:]), repeat) / steps
    crossings = int(penetration(pattern, out).pairs.sum())
    sheet_crossings = sum(contact.crossing(frame) for frame in out)
    return dict(faces=pattern.n_faces, bare=t_bare, contact=t_contact, thickness=t_thickness,
                penetration=t_penetration, crossings=crossings, sheet_crossings=sheet_crossings,
                min_distance=float(thickness(pattern, out, THICKNESS).min_distance.min()))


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[7, 22, 50, 71], help="grid cells per side (2 n^2 faces)")
    parser.add_argument("--frames", type=int, default=5)
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--example", help="a FOLD or scene file to fold with and without contact instead")
    parser.add_argument("--inbetweens", type=int, default=6)
    parser.add_argument("--thickness", type=float, default=0.005, help="as a share of the sheet's diagonal")
    args = parser.parse_args()
    ipctk.set_logger_level(ipctk.LoggerLevel.error)
    if args.example:
        example(args.example, args.inbetweens, args.thickness)
        return
    print(f"ipctk {ipctk.__version__}, {ipctk.get_num_threads()} threads; thickness {THICKNESS} cell; "
          f"{args.frames} frames, {ITERATIONS} projection iterations per frame")
    print(f"{'faces':>6} {'bare ms':>9} {'contact ms':>11} {'ratio':>7} {'thick. ms':>10} {'penet. ms':>10} "
          f"{'crossings':>9} {'sheet x':>7} {'min d / T':>9}")
    for n in args.sizes:
        r = measure(n, args.frames, args.repeat)
        print(f"{r['faces']:>6} {1e3 * r['bare']:>9.2f} {1e3 * r['contact']:>11.2f} {r['contact'] / r['bare']:>7.1f} "
              f"{1e3 * r['thickness']:>10.2f} {1e3 * r['penetration']:>10.2f} {r['crossings']:>9} "
              f"{r['sheet_crossings']:>7} {r['min_distance'] / THICKNESS:>9.2f}", flush=True)


if __name__ == "__main__":
    main()
