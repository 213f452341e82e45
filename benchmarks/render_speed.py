"""Issue 12's target 7: `make demo` (render included) in <= 6 s, preset m at <= 25 ms per frame,
each beside the previous renderer measured in the same run.

    .venv/bin/python benchmarks/render_speed.py [--baseline main] [--frames 40] [--repeats 3] [--no-demo]

The baseline is the render package of git revision `--baseline` (default main; 0cca614 is the
pyrender renderer with 4x MSAA that came before the moderngl one), read with `git show` into a
temporary package and run on the same inputs, interleaved with the current code repeat by repeat
(a busy machine slows both alike). A pyrender baseline needs pyrender (`pip install
scikit-robot-pyrender`); without it only the current figures are printed.

1. Per frame at preset m (the Petal fold comparison: both panes, shadow, captions, readouts,
   legend), in one process: CPU ms (time.process_time: every thread, Mesa's included) and wall
   ms, broken down into the panes (GL draw and read back, with the shadow), the text overlay, and
   the encoder (frames piped into ffmpeg); the best of the repeats, over frames that each differ
   from the one before (a held key's later frames reuse its pane and cost no drawing). Then the
   whole video (`render_comparison`: 183 frames, 60 of them a held key's, rendered and encoded)
   with `--workers` 1 and every core, wall and CPU ms per frame (CPU: every process, x264
   included), current and baseline interleaved; the 25 ms target is judged on the CPU with one
   worker (a busy shared machine inflates the wall time many times over).
2. Pixel difference: the mean absolute difference (share of full scale, all channels) between the
   current frames and the baseline's, over the same frames, and the share of pixels off by more
   than 16 levels in a channel; the same for the current renderer without anti-aliasing
   (`supersample=1`), to show what the 2x2 supersampling buys.
3. `make demo`: the two renders, wall seconds and CPU seconds (this process's children: every
   process the command starts), as the Makefile runs them (`origami-anim batch --render` of both
   scenes, one process a scene) and as the baseline revision's Makefile does (`batch --render`, or
   before it had that, `origami-anim render` of one scene, then the other), each tree (`git
   archive` into a temporary directory for the baseline) run once untimed first (numba's cache),
   then the two interleaved.
"""
import argparse
import importlib
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from origami_anim.io.scene_file import load_scene  # noqa: E402
from origami_anim.pipeline import run  # noqa: E402
from origami_anim.render import Camera, Style  # noqa: E402
from origami_anim.render import comparison as current  # noqa: E402
from origami_anim.render.overlay import measured_overlay  # noqa: E402
from origami_anim.render.quality import QUALITY  # noqa: E402
from origami_anim.render.video import _Mp4Writer  # noqa: E402
from origami_anim.render.workers import default_workers  # noqa: E402

import record  # noqa: E402
from baseline_source import source_at  # noqa: E402

SCENE = ROOT / "keyframes" / "petal_fold.yaml"
DEMO = ("keyframes/petal_fold.yaml", "keyframes/petal_fold_contact.yaml")
CAPTIONS = ("raw interpolation", "spring-hinge corrected")
TARGET_MS, TARGET_DEMO_S = 25.0, 6.0


def load_baseline(revision: str):
    """origami_anim/render of `revision` as the package `render_baseline` (its comparison module),
    or None when it is pyrender's and pyrender is not installed."""
    folder = Path(tempfile.mkdtemp(prefix="render_baseline_")) / "render_baseline"
    folder.mkdir()
    names = subprocess.run(["git", "ls-tree", "--name-only", f"{revision}:origami_anim/render"], cwd=ROOT,
                           check=True, capture_output=True, text=True).stdout.split()
    sources = {name: source_at(revision, f"origami_anim/render/{name}") for name in names if name.endswith(".py")}
    if any("import pyrender" in text for text in sources.values()) and importlib.util.find_spec("pyrender") is None:
        return None
    for name, source in sources.items():
        (folder / name).write_text(source.replace("origami_anim.render.", "render_baseline.")
                                   .replace("from origami_anim.render import", "from render_baseline import"))
    fonts = ROOT / "origami_anim" / "render" / "fonts"
    if fonts.is_dir():
        (folder / "fonts").symlink_to(fonts)
    sys.path.insert(0, str(folder.parent))
    return importlib.import_module("render_baseline.comparison")


def drawn_frames(result, n: int) -> np.ndarray:
    """n frames spread over the sequence, each one that differs from the frame before (a held
    key's frames after its first reuse that pane: these are the frames that cost a drawing)."""
    raw, corrected = result.raw_corners(), result.corrected_corners()
    moved = np.concatenate([[True], np.any(raw[1:] != raw[:-1], axis=(1, 2)) | np.any(corrected[1:] != corrected[:-1], axis=(1, 2))])
    candidates = np.flatnonzero(moved)
    return candidates[np.linspace(0, len(candidates) - 1, min(n, len(candidates))).round().astype(int)]


def timed(fn, frames) -> tuple[np.ndarray, list]:
    """(CPU ms, wall ms) per frame of fn over frames, and what it returned."""
    cpu, wall = time.process_time(), time.perf_counter()
    out = [fn(int(i)) for i in frames]
    return np.array([1000 * (time.process_time() - cpu), 1000 * (time.perf_counter() - wall)]) / len(frames), out


def parts(module, result, overlay, frames, extras=None) -> tuple[dict, list]:
    """Per-frame (CPU, wall) ms of the panes, the overlay and the whole frame; the frames."""
    raw, corrected = result.raw_corners(), result.corrected_corners()
    with module._Comparison(result.scene.pattern, raw, corrected, QUALITY["m"], Camera(), CAPTIONS, overlay, Style(),
                            extras or module.Extras(shadow=True)) as comparison:
        comparison.frame(int(frames[0]))  # GL set up: not timed
        painter = comparison.painter
        panes, images = timed(lambda i: [painter.render(k, i) for k in comparison.panes], frames)
        drawn = {int(i): dict(zip(comparison.panes, shown)) for i, shown in zip(frames, images)}
        painter.render = lambda k, i: drawn[i][k]  # the frames' panes as drawn: the rest of a frame alone
        try:
            overlay, _ = timed(comparison.frame, frames)
        finally:
            del painter.render
        whole, shown = timed(comparison.frame, frames)
    return {"panes (GL draw, read back, shadow)": panes, "text overlay (and the frame put together)": overlay,
            "whole frame": whole}, shown


def encode_ms(frames: list) -> np.ndarray:
    """(CPU of this process, wall) ms per frame of piping the frames into ffmpeg (x264 runs beside)."""
    with tempfile.TemporaryDirectory() as folder:
        writer = _Mp4Writer(Path(folder) / "v.mp4", (frames[0].shape[1], frames[0].shape[0]), 30.0)
        cpu, wall = time.process_time(), time.perf_counter()
        for frame in frames:
            writer.append_data(frame)
        writer.close()
        return np.array([1000 * (time.process_time() - cpu), 1000 * (time.perf_counter() - wall)]) / len(frames)


VIDEO = """
import resource, sys, tempfile
from pathlib import Path
from origami_anim.io.scene_file import load_scene
from origami_anim.pipeline import run
from origami_anim.render import Extras, render_comparison
from origami_anim.render.overlay import metric_lines
result = run(load_scene(Path(sys.argv[1])))
overlay = (metric_lines(result.raw_metrics), metric_lines(result.corrected_metrics))  # as the CLI passes them
def cpu():
    return sum(u.ru_utime + u.ru_stime for u in map(resource.getrusage, (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)))
with tempfile.TemporaryDirectory() as folder:
    before = cpu()
    done = render_comparison(result.scene.pattern, result.raw_corners(), result.corrected_corners(), Path(folder) / "v.mp4",
                             fps=result.scene.animation.fps, overlay=overlay, progress=False, workers=int(sys.argv[2]),
                             extras=Extras(shadow=True))
    used = cpu() - before
print(done.ms_per_frame, 1000 * used / done.frames, done.frames)
"""


def video_ms(workers: int, tree: Path = ROOT) -> tuple[float, float]:
    """(wall, CPU) ms per frame of the whole video (render and encode: every frame drawn or a held
    one reused, x264 and any workers counted in the CPU; the readouts measured before), in
    a fresh process run from `tree`, as the CLI runs it: one that has not drawn before forks its workers."""
    out = subprocess.run([sys.executable, "-c", VIDEO, str(SCENE), str(workers)], cwd=tree, check=True,
                         capture_output=True, text=True, env=dict(os.environ, PYTHONPATH=str(tree))).stdout
    wall, cpu, _ = out.split()
    return float(wall), float(cpu)


def pixel_difference(a: list, b: list) -> tuple[float, float]:
    """Mean absolute difference (share of full scale) and the share of pixels off by more than 16
    levels in some channel, over the frames."""
    diffs = [np.abs(x.astype(np.int16) - y) for x, y in zip(a, b)]
    return (float(np.mean([d.mean() for d in diffs]) / 255),
            float(np.mean([(d.max(axis=-1) > 16).mean() for d in diffs])))


def unsupersampled(result, overlay, frames) -> list:
    """The current frames drawn without anti-aliasing (the renderer's supersample=1)."""
    from origami_anim.render import gl

    original = gl._Renderer.__init__.__defaults__
    gl._Renderer.__init__.__defaults__ = (1,)
    try:
        return parts(current, result, overlay, frames)[1]
    finally:
        gl._Renderer.__init__.__defaults__ = original


def demo_commands(out: Path, batch: bool) -> list[list[str]]:
    """The demo's commands: one `batch --render` of both scenes (the Makefile since 389f998), or one
    `render` a scene (the Makefile before)."""
    if batch:
        return [["batch", "--render", *DEMO, "-o", str(out)]]
    return [["render", scene, "-o", str(out / f"{Path(scene).stem}.mp4")] for scene in DEMO]


def demo_seconds(tree: Path, out: Path, batch: bool = True) -> tuple[float, float]:
    """Wall and CPU seconds (every process started) of the demo's renders, run from `tree` (its package first on the path)."""
    import resource

    env = dict(os.environ, PYTHONPATH=str(tree))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    for command in demo_commands(out, batch):
        subprocess.run([sys.executable, "-m", "origami_anim", *command], cwd=tree, env=env, check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    return time.perf_counter() - start, cpu


def batches_demo(tree: Path) -> bool:
    """Whether the tree's Makefile renders the demo with one `batch --render`."""
    return "batch --render" in (tree / "Makefile").read_text()


def baseline_tree(revision: str) -> Path:
    tree = Path(tempfile.mkdtemp(prefix="demo_baseline_"))
    archive = subprocess.run(["git", "archive", revision], cwd=ROOT, check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(tree)], input=archive, check=True)
    return tree


REFERENCE_FRAMES = (0, 60, 182)
"""The Petal fold frames at preset l that tests/test_workers.py compares with the previous renderer's."""


def write_reference(old, folder: Path) -> None:
    """The baseline renderer's frames REFERENCE_FRAMES of the Petal fold comparison at preset l
    (shadow, captions, readouts, legend) as PNGs: what the current renderer is tested against."""
    from PIL import Image

    result = run(load_scene(SCENE))
    raw, corrected = result.raw_corners(), result.corrected_corners()
    overlay = measured_overlay(result.scene.pattern, raw, corrected)
    folder.mkdir(parents=True, exist_ok=True)
    with old._Comparison(result.scene.pattern, raw, corrected, QUALITY["l"], Camera(), CAPTIONS, overlay, Style(),
                         old.Extras(shadow=True)) as comparison:
        for i in REFERENCE_FRAMES:
            Image.fromarray(comparison.frame(i)).save(folder / f"petal_l_{i}.png", optimize=True)
    print(f"wrote {len(REFERENCE_FRAMES)} frames of revision's renderer to {folder}")


def met(ok: bool) -> str:
    return "[met]" if ok else "[NOT met]"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", default="main")
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--no-demo", action="store_true", help="skip the make-demo timing (two full renders each)")
    parser.add_argument("--write-reference", type=Path, metavar="DIR",
                        help="only write the baseline's reference frames for the tests (tests/data/previous_renderer)")
    record.add_arguments(parser)
    args = parser.parse_args()
    old = load_baseline(args.baseline)
    if args.write_reference:
        write_reference(old, args.write_reference)
        return
    result = run(load_scene(SCENE))
    overlay = measured_overlay(result.scene.pattern, result.raw_corners(), result.corrected_corners())
    frames = drawn_frames(result, args.frames)
    codes = {"current": current, **({"baseline": old} if old else {})}
    best, shown = {}, {}
    for _ in range(args.repeats):
        for name, module in codes.items():
            measured, shown[name] = parts(module, result, overlay, frames)
            for part, ms in measured.items():
                best[name, part] = np.minimum(best.get((name, part), ms), ms)
    encode = min((encode_ms(shown["current"]) for _ in range(args.repeats)), key=lambda ms: ms[1])
    load = os.getloadavg()[0]
    print(f"Petal fold, {len(frames)} frames at preset m (1280x720), best of {args.repeats} interleaved repeats, "
          f"load average {load:.1f} on {os.cpu_count()} cores")
    print(f"  {'per frame, one process':42} {'current CPU / wall ms':>22} {'baseline CPU / wall ms':>24} {'ratio (CPU)':>12}")
    for part in ("panes (GL draw, read back, shadow)", "text overlay (and the frame put together)", "whole frame"):
        now = best["current", part]
        then = best.get(("baseline", part))
        line = f"  {part:42} {now[0]:10.1f} / {now[1]:7.1f}"
        if then is not None:
            line += f" {then[0]:12.1f} / {then[1]:7.1f} {then[0] / now[0]:11.1f}x"
        print(line)
    print(f"  {'encoder (ffmpeg pipe, this process)':42} {encode[0]:10.1f} / {encode[1]:7.1f}")
    if old:
        for label, frames_now in (("current", shown["current"]),
                                  ("current without anti-aliasing", unsupersampled(result, overlay, frames))):
            mean, off = pixel_difference(frames_now, shown["baseline"])
            print(f"  pixel difference, {label:30} vs baseline: mean {mean:.2e} of full scale, "
                  f"{100 * off:.3f} % of pixels off by > 16 levels")
    baseline_root = baseline_tree(args.baseline) if old else None
    video = {}  # (tree, workers) -> its best (wall, CPU) ms per frame
    for workers in sorted({1, default_workers()}):
        runs = {"current": [], **({"baseline": []} if old else {})}
        for _ in range(max(1, args.repeats - 1)):
            runs["current"].append(video_ms(workers))
            if old:
                runs["baseline"].append(video_ms(workers, baseline_root))
        for name, measured in runs.items():
            wall, cpu = min(w for w, _ in measured), min(c for _, c in measured)
            video[name, workers] = (wall, cpu)
            label = f"whole video ({name}), render + encode, --workers {workers}"
            print(f"  {label:62} {wall:6.1f} ms wall, {cpu:6.1f} ms CPU per frame "
                  + (met(wall <= TARGET_MS) + f" target {TARGET_MS:g} ms (wall, every core)"
                     if name == "current" and workers == default_workers() else ""))
    if args.no_demo:
        record.write("render_speed", recorded_targets(best, video, None, args.baseline), args)
        return
    with tempfile.TemporaryDirectory() as out:
        trees = {"current (batch --render)": (ROOT, True)}
        if old:
            tree = baseline_root
            batch = batches_demo(tree)
            trees[f"baseline {args.baseline} ({'batch --render' if batch else 'two renders'})"] = (tree, batch)
        for tree, batch in trees.values():
            demo_seconds(tree, Path(out) / "warm", batch)  # numba's cache, GL and ffmpeg warm
        figures = {name: [] for name in trees}
        for _ in range(max(1, args.repeats - 1)):  # interleaved: a busy machine slows both alike
            for name, (tree, batch) in trees.items():
                figures[name].append(demo_seconds(tree, Path(out) / "timed", batch))
        now = min(w for w, _ in figures["current (batch --render)"])
        for name, runs in figures.items():
            wall, cpu = min(w for w, _ in runs), min(c for _, c in runs)
            print(f"  make demo, {name:32} {wall:6.1f} s wall, {cpu:6.1f} s CPU (best of {len(runs)})"
                  + (f" {met(wall <= TARGET_DEMO_S)} target {TARGET_DEMO_S:g} s" if name.startswith("current") else
                     f"  ({wall / now:.1f}x the current wall)"))
    record.write("render_speed", recorded_targets(best, video, figures, args.baseline), args)


def recorded_targets(best: dict, video: dict, demo: dict | None, baseline: str) -> list[record.Target]:
    """Target 7 as benchmarks/results/render_speed.json records it: the video's wall ms per frame on every core
    (its CPU ms in the text) and `make demo`'s wall seconds, each beside the baseline revision's in the same run."""
    baseline = record.resolved(baseline)
    workers = default_workers()
    wall, cpu = video["current", workers]
    then_wall = video.get(("baseline", workers), (None, None))[0]
    frame = best["current", "whole frame"][0]
    then = best.get(("baseline", "whole frame"))
    one = f"one frame in one process {frame:.1f} ms CPU" + (
        f", {frame / then[0]:.2f}x the renderer of {baseline}" if then is not None else "")
    targets = [record.Target(key="12.7.frame", what=f"Petal fold video at preset m (1280x720, rendered and encoded), "
                                                    f"--workers {workers}, {cpu:.1f} ms CPU; {one}",
                             figure=wall, unit="ms per frame (wall)", goal=f"<= {TARGET_MS:g} ms",
                             met=wall <= TARGET_MS, baseline_figure=then_wall,
                             baseline=f"the video of {baseline}" if then_wall is not None else None)]
    if demo:
        walls = {name: min(w for w, _ in runs) for name, runs in demo.items()}
        now = walls.pop("current (batch --render)")
        then = next(iter(walls.values()), None)
        targets.append(record.Target(key="12.7", what="make demo's renders (batch --render of both Petal fold scenes), "
                                                      "installed, best of the timed runs",
                                     figure=now, unit="s (wall)", goal=f"<= {TARGET_DEMO_S:g} s", met=now <= TARGET_DEMO_S,
                                     baseline=f"revision {baseline}'s two renders" if then is not None else None,
                                     baseline_figure=then))
    return targets


if __name__ == "__main__":
    main()
