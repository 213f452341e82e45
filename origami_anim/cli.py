"""`origami-anim render|report|validate|bench|batch|experiment`: a thin shell over the package.

It parses arguments, calls the pipeline's functions, prints and writes. Bad input (a scene file
or a setting that cannot run) prints one line per problem, `path:line:column: field: message`,
and exits 2 without a traceback and without writing anything.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import sys
import threading
from dataclasses import replace
from pathlib import Path

from origami_anim import __version__
from origami_anim.errors import (BadInput, EnvironmentProblem, NumericalError, OrigamiError, SceneError,
                                 one_line_warnings)
from origami_anim.io.atomic import OutputError, check_outputs
from origami_anim.render.quality import DEFAULT_QUALITY, QUALITY, quality_help
from origami_anim.model.scene import INTERPOLATIONS, MODELS, Scene
from origami_anim.solvers import solver_names

EXIT_BAD_INPUT = BadInput.exit_code
EXIT_NUMERICAL = NumericalError.exit_code
EXIT_ENVIRONMENT = EnvironmentProblem.exit_code
EXIT_INTERRUPTED = 130  # SIGINT (Ctrl-C); SIGTERM gives 143 and SIGHUP 129: 128 + the signal's number
STOP_SIGNALS = tuple(s for s in (getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None)) if s is not None)
KEPT = "no partial file was left and unfinished outputs keep their earlier versions"


class CliError(OrigamiError):
    """A message already worded for the command line, with its exit code."""

    def __init__(self, message: str, code: int):
        super().__init__(message)
        self.code = self.exit_code = code


class Stopped(KeyboardInterrupt):
    """SIGTERM or SIGHUP (timeout, systemd, a container stop, a closed terminal): handled as SIGINT is."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    one_line_warnings()
    try:
        with _noting_interrupts() as interrupted:
            try:
                return args.command(args) or 0
            except BaseException as e:
                if interrupted and not isinstance(e, KeyboardInterrupt):
                    # Ctrl-C can surface as another error (ctypes, a broken pipe to ffmpeg)
                    raise (Stopped(interrupted[0]) if interrupted[0] != signal.SIGINT else KeyboardInterrupt()) from None
                raise
    except (SceneError, CliError, OutputError) as e:  # worded and located already
        print(str(e), file=sys.stderr)
        return e.exit_code
    except (NumericalError, FloatingPointError) as e:
        print(f"{_subject(args)}: numerical trouble: {e}", file=sys.stderr)
        return EXIT_NUMERICAL
    except EnvironmentProblem as e:
        print(f"{_subject(args)}: {e}", file=sys.stderr)
        return e.exit_code
    except OrigamiError as e:  # the base class: no error of ours leaves as a traceback
        print(f"{_subject(args)}: {e}", file=sys.stderr)
        return e.exit_code
    except MemoryError:
        print(f"{_subject(args)}: out of memory; nothing was written ({KEPT}). Make the scene "
              "smaller (fewer in-betweens or faces)", file=sys.stderr)
        return EXIT_ENVIRONMENT
    except OSError as e:  # out of disk, no permission, ...: files are written whole or not at all
        where = f"{e.filename}: " if e.filename else f"{_subject(args)}: "
        print(f"{where}cannot write: {e.strerror or e}; {KEPT}", file=sys.stderr)
        return EXIT_ENVIRONMENT
    except Stopped as e:
        print(f"stopped by {signal.Signals(e.signum).name}: {KEPT}", file=sys.stderr)
        return 128 + e.signum
    except KeyboardInterrupt:
        print(f"interrupted: {KEPT}", file=sys.stderr)
        return EXIT_INTERRUPTED


def _subject(args) -> str:
    return str(getattr(args, "file", "") or getattr(args, "name", "") or "origami-anim")


@contextlib.contextmanager
def _noting_interrupts():
    """Record SIGINT, SIGTERM and SIGHUP while a command runs and raise KeyboardInterrupt (Stopped
    for SIGTERM and SIGHUP), so every one of them ends the same way: outputs kept, no partial file.

    A KeyboardInterrupt raised inside a ctypes call into OpenGL comes out as ctypes.ArgumentError,
    and Ctrl-C also stops ffmpeg, whose broken pipe may come out first as an OSError: with the
    record, any error after a signal is reported as the interrupt it is, without a traceback.
    """
    seen: list[int] = []
    if threading.current_thread() is not threading.main_thread() or signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield seen  # someone else handles SIGINT here: leave it to them
        return

    def note(signum, frame):
        first = not seen
        seen.append(signum)
        if signum == signal.SIGINT:
            signal.default_int_handler(signum, frame)
        elif first:
            raise Stopped(signum)

    previous = {s: signal.getsignal(s) for s in STOP_SIGNALS}
    signal.signal(signal.SIGINT, note)
    for s in STOP_SIGNALS:
        if previous[s] in (signal.SIG_DFL, None):  # not if the caller ignores it (nohup) or handles it
            signal.signal(s, note)
    try:
        yield seen
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        for s, handler in previous.items():
            signal.signal(s, handler if handler is not None else signal.SIG_DFL)


def say(text: str) -> None:
    """Print to stdout; a reader that went away (`| head`) ends the printing quietly, not the run."""
    if getattr(sys.stdout, "_origami_closed", False):
        return
    try:
        print(text, flush=True)
    except BrokenPipeError:
        # Point stdout at /dev/null so the interpreter's final flush does not fail again.
        with contextlib.suppress(OSError, ValueError):
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            os.close(devnull)
        with contextlib.suppress(AttributeError):
            sys.stdout._origami_closed = True


# ------------------------------------------------------------------ parser
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="origami-anim", description=(
        "Keyframed origami folds: interpolate the in-betweens, correct them with the spring-hinge model, "
        "measure gap and penetration, render raw | corrected side by side."))
    parser.add_argument("--version", action="version", version=f"origami-anim {__version__}")
    sub = parser.add_subparsers(required=True, metavar="COMMAND")

    p = sub.add_parser("validate", help="check scene files; exit 0 when valid, 2 with one line per problem")
    p.add_argument("files", nargs="+", type=Path, metavar="FILE")
    p.add_argument("--show-keys", action="store_true",
                   help="print every crease's resolved angle per key (* marks the angles the key lists) and each key's gap")
    p.set_defaults(command=cmd_validate, file="")

    p = sub.add_parser("report", help="gap and penetration per frame, raw vs corrected: table, CSV, JSON, plot")
    _scene_arguments(p)
    p.add_argument("--json", action="store_true", help="print the JSON report to stdout instead of the table")
    p.add_argument("-o", "--out-dir", type=Path, default=Path("renders"), help="where the report files go (default renders/)")
    _worker_arguments(p)
    p.set_defaults(command=cmd_report)

    p = sub.add_parser("render", help="render raw | corrected side by side to a video, with the report beside it")
    _scene_arguments(p)
    p.add_argument("-o", "--output", type=Path, help="video path (default renders/<stem>.<format>)")
    p.add_argument("--quality", "-q", choices=list(QUALITY), default=DEFAULT_QUALITY, help=quality_help())
    p.add_argument("--format", choices=("mp4", "gif"), help="video format (default from -o's suffix, else mp4)")
    p.add_argument("--azimuth", type=float, help="camera azimuth, degrees about +z from +x")
    p.add_argument("--elevation", type=float, help="camera elevation above the sheet, degrees")
    p.add_argument("--distance", type=float, help="camera distance in sheet units (default: fit the fold)")
    p.add_argument("--orbit", type=float, default=0.0, help="degrees of azimuth the camera turns over the video")
    p.add_argument("--still", type=int, metavar="FRAME", help="also write a PNG of this frame beside the video (negative counts from the end: -1 is the last)")
    p.add_argument("--workers", type=_worker_count, metavar="N",
                   help="processes rendering the frames, each with its own GL context (default: every core)")
    _authoring_arguments(p)
    p.set_defaults(command=cmd_render)

    p = sub.add_parser("export", help="write the fold to glTF/GLB (animation), FOLD, OBJ or STL; or save the scene as YAML")
    _scene_arguments(p)
    p.add_argument("-o", "--output", type=Path, help="OUT.glb | .gltf (animation), .fold (every frame, or --frame), "
                   ".obj | .stl (one frame)")
    p.add_argument("--frame", type=int, help="one frame: a plain folded-form .fold, or the .obj/.stl frame "
                   "(default for meshes: the last)")
    p.add_argument("--sequence", choices=("corrected", "raw", "both"), default="corrected",
                   help="which frames: corrected (default), raw, or both (glTF: two animations)")
    p.add_argument("--save-scene", type=Path, metavar="SCENE.yaml", help="also write the scene (as loaded, "
                   "overrides applied; driven keys as resolved, every crease's angle) as a scene file")
    p.set_defaults(command=cmd_export)

    p = sub.add_parser("view", help="write one self-contained HTML page to scrub the fold in (three.js, no network)")
    _scene_arguments(p)
    p.add_argument("-o", "--output", type=Path, help="page path (default renders/<stem>.html)")
    p.add_argument("--serve", action="store_true", help="then serve it on http://127.0.0.1:PORT until Ctrl-C (opens nothing)")
    p.add_argument("--port", type=int, default=8000, help="port for --serve (default 8000; 0: any free port)")
    p.set_defaults(command=cmd_view)

    p = sub.add_parser("bench", help="what accuracy costs in time: every solver x iteration count, one run")
    _scene_arguments(p, overrides=False)
    p.add_argument("--json", action="store_true", help="print the rows as JSON")
    p.add_argument("--repeats", type=int, default=5, help="timed repeats per row (median reported)")
    p.add_argument("--iterations", dest="iteration_counts", type=_int_list, default=(0, 1, 2, 5, 10, 20, 50, 100),
                   help="comma-separated iteration counts (default 0,1,2,5,10,20,50,100)")
    p.add_argument("-o", "--out-dir", type=Path, default=Path("renders"))
    _worker_arguments(p, what="settings (each solver x iteration count, timed on its worker)")
    p.set_defaults(command=cmd_bench)

    p = sub.add_parser("batch", help="report (and with --render, render) many scenes, each a task on the workers; "
                       "one summary table; exit 2 if any scene was bad")
    p.add_argument("files", nargs="+", type=Path, metavar="FILE", help="scene files (e.g. scenes/*.yaml)")
    p.add_argument("-o", "--out-dir", type=Path, default=Path("renders"), help="where each scene's outputs go "
                   "(default renders/): <stem>.csv, .json, _report.png, and <stem>.mp4 with --render")
    p.add_argument("--render", action="store_true", help="also render each scene's video (as `render FILE`)")
    p.add_argument("--quality", "-q", choices=list(QUALITY), default=DEFAULT_QUALITY, help="render quality with --render")
    p.add_argument("--json", action="store_true", help="print the summary rows as JSON instead of the table")
    _worker_arguments(p, what="scenes")
    p.set_defaults(command=cmd_batch, file="")

    p = sub.add_parser("experiment", help="the paper's experiments")
    p.add_argument("name", choices=("convergence",), help="convergence: section 3.2, figures 4 and 5")
    p.add_argument("-o", "--out-dir", type=Path, default=Path("renders"))
    p.add_argument("--json", action="store_true")
    p.set_defaults(command=cmd_experiment, file="")
    return parser


def _scene_arguments(p, overrides: bool = True) -> None:
    p.add_argument("file", type=Path, metavar="FILE", help="scene file (YAML)")
    if not overrides:
        return
    p.add_argument("--solver", choices=solver_names(), help="override correction.solver")
    p.add_argument("--model", choices=MODELS, help="override correction.model (its default solver unless "
                   "--solver or the scene's solver is one of its own)")
    p.add_argument("--iterations", type=int, help="override correction.iterations")
    p.add_argument("--interpolation", choices=INTERPOLATIONS, help="override every segment's interpolation")
    carry = p.add_mutually_exclusive_group()
    carry.add_argument("--carry", dest="carry", action="store_true", default=None, help="paper's carry-over mode")
    carry.add_argument("--no-carry", dest="carry", action="store_false", help="correct every frame independently")


def _worker_arguments(p, what: str = "chunks of frames (keys to keys when carried)") -> None:
    from origami_anim.parallel import default_workers

    p.add_argument("--workers", type=int, metavar="N", help=f"processes on this machine that share the {what} "
                   f"(default: every core, {default_workers()} here, except for a small run; 1: this process only)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run the same tasks on an existing Dask cluster, e.g. "
                   "tcp://10.0.0.5:8786 (needs dask.distributed: pip install distributed)")


SMALL_RUN = 50_000
"""Face-frames below which a run without --workers stays in this process: starting workers would cost more."""


@contextlib.contextmanager
def _workers(args, face_frames: int | None = None):
    """The executor --workers and --scheduler ask for (parallel.executor), closed afterwards."""
    from origami_anim.parallel import executor

    if args.workers is not None and args.scheduler is not None:
        raise CliError("--workers and --scheduler: give one (the cluster's workers are its own)", EXIT_BAD_INPUT)
    small = args.workers is None and args.scheduler is None and face_frames is not None and face_frames < SMALL_RUN
    where = executor(1 if small else args.workers, args.scheduler)
    try:
        yield where
    finally:
        where.close()


def _authoring_arguments(p) -> None:
    p.add_argument("--only", choices=("corrected", "raw"), help="one pane, the video's full width, instead of both")
    p.add_argument("--title", nargs="?", const="", metavar="TEXT",
                   help="open with a title card (default text: the scene's name and its keys)")
    p.add_argument("--frames", type=_frame_range, metavar="A:B", help="only frames A to B, both shown (A: or :B open)")
    p.add_argument("--no-shadow", dest="shadow", action="store_false", help="no soft ground shadow under the fold")
    p.add_argument("--no-key-captions", dest="key_captions", action="store_false",
                   help="no caption of the key (or keys) each frame shows, from the keys' names")


def _worker_count(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected a number of processes, 1 or more, got {text!r}")
    return n


def _frame_range(text: str) -> tuple[int | None, int | None]:
    first, sep, last = text.partition(":")
    try:
        bounds = (int(first) if first.strip() else None, int(last) if last.strip() else None)
    except ValueError:
        bounds = None
    if not sep or bounds is None or any(b is not None and b < 0 for b in bounds):
        raise argparse.ArgumentTypeError(f"expected FIRST:LAST frame numbers (0 or more, either may be left out), got {text!r}")
    return bounds


def _int_list(text: str) -> tuple[int, ...]:
    try:
        values = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated whole numbers, got {text!r}") from None
    if any(v < 0 for v in values):
        raise argparse.ArgumentTypeError("iteration counts must be 0 or more")
    return values


# ------------------------------------------------------------------ commands
def load(args) -> Scene:
    from origami_anim.io.scene_file import load_scene

    return load_scene(args.file, adjust=lambda scene: apply_overrides(scene, args))


def apply_overrides(scene: Scene, args) -> Scene:
    from origami_anim.io.scene_file import MAX_ITERATIONS

    changes = {k: getattr(args, k, None) for k in ("solver", "model", "iterations", "carry")}
    changes = {k: v for k, v in changes.items() if v is not None}
    if "iterations" in changes:
        if not 0 <= changes["iterations"] <= MAX_ITERATIONS:
            raise CliError(f"--iterations: must be 0..{MAX_ITERATIONS} (as correction.iterations in a scene file), "
                           f"got {changes['iterations']}", EXIT_BAD_INPUT)
        changes["until_gap"] = None
    if changes:
        scene = scene.with_correction(**changes)
    if getattr(args, "interpolation", None):
        scene = replace(scene, animation=replace(scene.animation, interpolation=args.interpolation),
                        keyframes=tuple(replace(k, interpolation=None) for k in scene.keyframes))
    return scene


def run_inputs(args) -> list[Path]:
    """The files a run reads (the scene file and its FOLD file): no output may be one of them."""
    from origami_anim.io.scene_file import scene_inputs

    return scene_inputs(args.file)


def report_paths(out_dir: Path, stem: str) -> list[Path]:
    return [out_dir / f"{stem}.csv", out_dir / f"{stem}.json", out_dir / f"{stem}_report.png"]


def _closure_gaps(scene) -> str:
    from origami_anim.io.key_checks import key_closure_gaps

    gaps = key_closure_gaps(scene)
    if len(gaps) <= 12:
        return "key closure gaps " + ", ".join(f"{g:.3g}" for g in gaps)
    worst = int(gaps.argmax())
    return f"largest key closure gap {gaps[worst]:.3g} (key {worst})"


def cmd_validate(args) -> int:
    from origami_anim.io.scene_file import load_scene, scene_warnings

    problems = []
    for path in args.files:
        try:
            scene = load_scene(path)
        except SceneError as e:
            problems.append(str(e))
            continue
        say(f"{path}: valid: {scene.pattern.n_faces} faces, {scene.pattern.n_creases} creases, "
            f"{len(scene.keyframes)} keyframes, {scene.n_frames} frames; {_closure_gaps(scene)}")
        for warning in scene_warnings(path, scene):
            print(warning, file=sys.stderr)
        if getattr(args, "show_keys", False):
            from origami_anim.model.keyframes import keys_table, resolve_keyframes

            print(keys_table(resolve_keyframes(scene)))
    if problems:
        print("\n".join(problems), file=sys.stderr)
        return EXIT_BAD_INPUT
    return 0


def cmd_report(args) -> int:
    from origami_anim.pipeline import run
    from origami_anim.report import check_finite, report_dict, strict_json, summary_table, write_report

    scene = load(args)
    check_outputs(report_paths(args.out_dir, args.file.stem), run_inputs(args))
    with _workers(args, scene.n_frames * scene.pattern.n_faces) as where:
        result = run(scene, executor=where)
    check_finite(result)
    paths = write_report(result, args.out_dir, args.file.stem)
    warn_about(result)
    if args.json:
        say(strict_json(report_dict(result)))
    else:
        say(summary_table(result))
        say("wrote " + ", ".join(str(p) for p in paths))
    return 0


def warn_about(result) -> None:
    """Warnings about a run that succeeded (stderr: stdout stays the table or the JSON)."""
    from origami_anim.io.key_checks import moved_notes
    from origami_anim.io.scene_file import scene_warnings
    from origami_anim.report import worse_note

    where = result.scene.source or result.scene.name
    for warning in scene_warnings(where, result.scene, result.keys):
        print(warning, file=sys.stderr)
    for note in [worse_note(result), *moved_notes(result)]:
        if note:
            print(f"{where}: {note}", file=sys.stderr)


def video_format(args) -> str:
    """The format from --format and -o's suffix (in any case); a mismatch of the two is an error."""
    suffix = args.output.suffix.lstrip(".").lower() if args.output is not None else ""
    if args.format is not None:
        if suffix in ("mp4", "gif") and suffix != args.format:
            raise CliError(f"{args.output}: --format {args.format} would write {args.format.upper()} into a file "
                           f"named .{suffix}: name it .{args.format}, or drop --format", EXIT_BAD_INPUT)
        return args.format
    if args.output is None or not suffix:
        return "mp4"
    if suffix not in ("mp4", "gif"):
        raise CliError(f"{args.output}: format: {suffix!r} is not a video format (mp4 or gif); name the file "
                       ".mp4 or .gif, or pass --format", EXIT_BAD_INPUT)
    return suffix


def still_frame(args, n_frames: int) -> int | None:
    """--still as the API takes it: 0..n-1, or negative from the end (-1: the last frame)."""
    if args.still is None:
        return None
    if not -n_frames <= args.still < n_frames:
        raise CliError(f"--still: frame {args.still} is out of range: this scene has {n_frames} frames, "
                       f"0..{n_frames - 1} (or -{n_frames}..-1 counted from the end)", EXIT_BAD_INPUT)
    return args.still % n_frames


def cmd_render(args) -> int:
    from origami_anim.pipeline import run
    from origami_anim.report import check_finite, summary_table, write_report

    scene = load(args)
    fmt = video_format(args)
    output = args.output or Path("renders") / f"{args.file.stem}.{fmt}"
    frame = still_frame(args, scene.n_frames)
    still = output.with_name(f"{output.stem}_frame{frame}.png") if frame is not None else None
    check_outputs([output, *([still] if still else []), *report_paths(output.parent, output.stem)], run_inputs(args))
    _check_gif_memory(scene, fmt, args.quality, output)
    camera = _camera(args, scene)
    render = _render_module()
    result = run(scene)
    check_finite(result)
    overlay = _overlay(result)
    captions = ("raw interpolation", "not corrected (model: none)" if scene.correction.model == "none" else
                f"{scene.correction.model} corrected")
    n = result.n_frames
    shown, extras = _shown_frames(args, n), replace(_extras(args, scene), layers=_layers(result))
    try:
        # The run's poses (or corners, for faces that deform): the renderer makes each frame's
        # corners as it draws it, never every frame's at once.
        render.render_comparison(scene.pattern, result.raw[shown], _corrected_frames(result)[shown], output,
                                 quality=args.quality, camera=camera, fps=scene.animation.fps,
                                 overlay=[o[shown] for o in overlay], format=fmt, captions=captions,
                                 extras=_range_of(extras, shown, n), workers=args.workers)
        if still is not None:
            render.render_still(scene.pattern, result.raw, _corrected_frames(result), still, frame=frame,
                                quality=args.quality, camera=camera, overlay=overlay, captions=captions, extras=extras)
    except render.RenderError as e:
        raise CliError(f"render: {e}", EXIT_ENVIRONMENT) from None
    except render.CameraError as e:
        raise CliError(f"{args.file}: {e}", EXIT_BAD_INPUT) from None
    paths = write_report(result, output.parent, output.stem)
    warn_about(result)
    say(summary_table(result))
    say("wrote " + ", ".join(str(p) for p in [output, *([still] if still else []), *paths]))
    return 0


def _corrected_frames(result):
    """What the corrected sequence is kept as: rigid poses, or the corners of faces that deform."""
    return result.corrected if result.corrected is not None else result.correction.kept_corners


def _render_module():
    try:
        from origami_anim import render
    except ImportError as e:  # a rendering dependency missing: say so in one line
        raise CliError(f"render: cannot import the renderer ({e}); reinstall with `pip install -e .`", EXIT_ENVIRONMENT) from None
    return render


def _check_gif_memory(scene, fmt: str, quality: str, output: Path) -> None:
    """A GIF is held whole until it is written (pillow): its frames count against the memory budget."""
    if fmt != "gif":
        return
    from origami_anim.io.scene_file import BUDGET_VARIABLE, estimated_bytes, memory_budget
    from origami_anim.render.quality import get_quality
    from origami_anim.render.video import _frame_schedule

    q = get_quality(quality)
    picks, _ = _frame_schedule(scene.n_frames, scene.animation.fps, q.fps)
    need = len(picks) * q.width * q.height * 3 + estimated_bytes(scene)
    if need > memory_budget():
        raise CliError(f"{output}: a GIF of {len(picks):,} frames at {q.width}x{q.height} is held in memory until it "
                       f"is written: about {need / 1e6:,.0f} MB, over the {memory_budget() / 1e6:,.0f} MB budget; "
                       f"write an mp4 (streamed), use a lower -q, or raise the budget with "
                       f"{BUDGET_VARIABLE}={int(need / 1e6) + 1}", EXIT_BAD_INPUT)


MAX_CAMERA_DISTANCE = 1e4  # sheet sizes: beyond this the depth range cannot be rendered


def _camera(args, scene: Scene):
    from origami_anim.render import Camera

    defaults = Camera()
    if args.distance is not None:
        limit = MAX_CAMERA_DISTANCE * scene.pattern.sheet_size
        if not (0 < args.distance <= limit):
            raise CliError(f"--distance: must be a positive number of sheet units up to {limit:g} "
                           f"({MAX_CAMERA_DISTANCE:g} sheet sizes), got {args.distance:g}", EXIT_BAD_INPUT)
    try:
        return Camera(azimuth=defaults.azimuth if args.azimuth is None else args.azimuth,
                      elevation=defaults.elevation if args.elevation is None else args.elevation,
                      distance=args.distance, orbit=args.orbit)
    except ValueError as e:
        raise CliError(f"{e}", EXIT_BAD_INPUT) from None


def _overlay(result):
    import numpy as np

    from origami_anim.render.overlay import metric_lines

    return (np.array(metric_lines(result.raw_metrics), dtype=object),
            np.array(metric_lines(result.corrected_metrics), dtype=object))


def _shown_frames(args, n: int) -> slice:
    first, last = args.frames or (None, None)
    first, last = (0 if first is None else first), (n - 1 if last is None else last)
    if not first <= last < n:
        raise CliError(f"--frames: {first}:{last} is not a range of this scene's {n} frames (0 to {n - 1})", EXIT_BAD_INPUT)
    return slice(first, last + 1)


def _extras(args, scene: Scene):
    """The video's title card, key captions, single pane and shadow, as the options ask."""
    from origami_anim.interpolation import frame_captions, key_names
    from origami_anim.render import Extras

    title = None
    if args.title is not None:
        panes = (f"{scene.correction.model} corrected ({scene.correction.solver})" if args.only == "corrected" else
                 "raw interpolation" if args.only == "raw" else
                 f"left: raw interpolation, right: {scene.correction.model} corrected ({scene.correction.solver})")
        title = (args.title or scene.name, ", then ".join(key_names(scene)), panes)
    banners = tuple(frame_captions(scene)) if args.key_captions else None
    return Extras(only=args.only, banners=banners, title=title, shadow=args.shadow)


def _layers(result):
    """What the renderer knows of the layers: the corrected frames' lie apart with contact on; the
    keys' stated face orders, on every frame showing them."""
    from origami_anim.interpolation import key_face_orders
    from origami_anim.render.paper_mesh import Layers

    contact = "contact" in result.correction.effects
    return Layers(real=(False, contact), orders=key_face_orders(result.scene))


def _range_of(extras, shown: slice, n: int):
    """The extras of the frames `shown` of n: banners cut to them, readouts numbered as in the whole."""
    banners = extras.banners[shown] if extras.banners else None
    layers = extras.layers
    if layers is not None and layers.orders:
        layers = replace(layers, orders={j - shown.start: o for j, o in layers.orders.items()
                                         if shown.start <= j < shown.stop})
    return replace(extras, banners=banners, first_frame=shown.start, total_frames=n, layers=layers)


EXPORT_FORMATS = ("glb", "gltf", "fold", "obj", "stl")


def cmd_export(args) -> int:
    if args.output is None and args.save_scene is None:
        raise CliError(f"{args.file}: export: give -o OUT.{{{','.join(EXPORT_FORMATS)}}} and/or --save-scene SCENE.yaml",
                       EXIT_BAD_INPUT)
    fmt = args.output.suffix.lower().lstrip(".") if args.output else None
    if args.output is not None and fmt not in EXPORT_FORMATS:
        raise CliError(f"{args.output}: format: {fmt or 'no suffix'!r} is not one of {', '.join(EXPORT_FORMATS)}",
                       EXIT_BAD_INPUT)
    if fmt in ("glb", "gltf") and args.frame is not None:
        raise CliError(f"{args.output}: --frame: a glTF file holds the whole animation; --frame is for .fold, .obj "
                       "and .stl", EXIT_BAD_INPUT)
    if fmt not in (None, "glb", "gltf") and args.sequence == "both":
        raise CliError(f"{args.output}: --sequence: both goes into glTF only (two animations); choose corrected "
                       "or raw", EXIT_BAD_INPUT)
    scene = load(args)
    check_outputs([p for p in (args.save_scene, args.output) if p is not None], run_inputs(args))
    written = []
    if args.save_scene is not None:
        from origami_anim.io.scene_writer import save_scene
        from origami_anim.model.keyframes import resolved_scene

        # driven keys are written as what they resolved to, every crease's angle: frozen
        written.append(save_scene(resolved_scene(scene) if any(k.driven for k in scene.keyframes) else scene,
                                  args.save_scene))
    if args.output is not None:
        written.append(_export_run(scene, args, fmt))
    say("wrote " + ", ".join(str(p) for p in written))
    return 0


def _export_run(scene: Scene, args, fmt: str) -> Path:
    from origami_anim.pipeline import run

    if args.frame is not None and not -scene.n_frames <= args.frame < scene.n_frames:
        raise CliError(f"{args.file}: --frame: {args.frame} is not a frame (the scene has {scene.n_frames}, "
                       f"0..{scene.n_frames - 1})", EXIT_BAD_INPUT)
    result = run(scene)
    if fmt in ("glb", "gltf"):
        from origami_anim.export.gltf import export_gltf

        sequences = ("corrected", "raw") if args.sequence == "both" else (args.sequence,)
        if result.corrected is None and len(sequences) > 1:
            raise CliError(f"{args.output}: --sequence both: the {scene.correction.model} model's faces deform, so "
                           "its frames are morph targets; export corrected or raw", EXIT_BAD_INPUT)
        return export_gltf(result, args.output, sequences=sequences)
    if fmt == "fold":
        from origami_anim.export.fold import export_fold

        return export_fold(result, args.output, frame=args.frame, sequence=args.sequence)
    from origami_anim.export.mesh import export_mesh

    return export_mesh(result, args.output, frame=-1 if args.frame is None else args.frame, sequence=args.sequence)


def cmd_view(args) -> int:
    from origami_anim.pipeline import run
    from origami_anim.view import serve, write_view

    scene = load(args)
    output = args.output or Path("renders") / f"{args.file.stem}.html"
    if output.suffix.lower() not in (".html", ".htm"):
        raise CliError(f"{output}: the page is HTML: name it .html", EXIT_BAD_INPUT)
    page = write_view(run(scene), output)
    print(f"wrote {page} (open it in a browser: it needs no network)")
    if args.serve:
        server = serve(page, args.port)
        print(f"serving http://127.0.0.1:{server.server_address[1]}/{page.name} (Ctrl-C stops)", flush=True)
        try:
            server.serve_forever()
        finally:
            server.server_close()
    return 0


def cmd_bench(args) -> int:
    from origami_anim import bench
    from origami_anim.io.scene_file import MAX_ITERATIONS

    if args.repeats < 1:
        raise CliError(f"--repeats: must be 1 or more, got {args.repeats}", EXIT_BAD_INPUT)
    if max(args.iteration_counts) > MAX_ITERATIONS:
        raise CliError(f"--iterations: each count must be 0..{MAX_ITERATIONS}, got {max(args.iteration_counts)}",
                       EXIT_BAD_INPUT)
    scene = load(args)
    name = f"bench_{args.file.stem}"
    check_outputs([args.out_dir / f"{name}.{ext}" for ext in ("csv", "json", "png")], run_inputs(args))
    carry = scene.correction.carry if scene.effects else False  # effects such as contact need the scene's carry
    with _workers(args) as where:
        rows = bench.bench(scene, iterations=args.iteration_counts, repeats=args.repeats, carry=carry, executor=where)
    paths = bench.write_outputs(rows, args.out_dir, name, title=scene.name)
    if args.json:
        say(bench.rows_to_json(rows))
    else:
        say(bench.format_table(rows))
        say("wrote " + ", ".join(str(p) for p in paths))
    return 0


def cmd_batch(args) -> int:
    from origami_anim import batch

    stems = [f.stem for f in args.files]
    twice = sorted({stem for stem in stems if stems.count(stem) > 1})
    if twice:
        raise CliError(f"batch: scenes named {', '.join(twice)} would write the same outputs in {args.out_dir}: "
                       "give each scene its own file name", EXIT_BAD_INPUT)
    with _workers(args) as where:
        rows = batch.run_batch(args.files, args.out_dir, render=args.render, quality=args.quality, executor=where)
    say(json.dumps(rows, indent=1, allow_nan=False) if args.json else batch.summary_table(rows, where.where))
    for row in rows:
        if row["status"] != "ok":
            print(row["message"], file=sys.stderr)
    return batch.exit_code(rows)


def cmd_experiment(args) -> int:
    from origami_anim.research.experiments import run_convergence_experiment

    check_outputs([args.out_dir / f"convergence_{name}.png" for name in ("A", "B")])
    summary, table = run_convergence_experiment(args.out_dir)
    say(json.dumps(summary, indent=1, allow_nan=False) if args.json else table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
