"""`origami-anim batch FILES`: report (and with `render`, render) many scenes, each scene one task.

Each task is the command a person would type for that scene (`report FILE -o OUT --workers 1`,
or `render FILE -o OUT/<stem>.mp4 -q Q`), run by the CLI's own `main` with its output captured,
so a scene in a batch is checked, run and written exactly as on its own: nothing half-written,
a bad scene's one-line messages (`path:line:column: field: message`) kept for the summary, and
the other scenes go on. The tasks run where `parallel.executor` says (this process, processes
on this machine, a Dask cluster); a scene's own run stays in its task's process.
"""
from __future__ import annotations

import contextlib
import io
import json
from dataclasses import dataclass
from pathlib import Path

from origami_anim.errors import BadInput

STATUS = {0: "ok", 2: "bad input", 3: "numerical trouble", 4: "environment"}
COLUMNS = ("scene", "faces", "frames", "solver", "raw gap", "corrected gap", "pen. frames", "ms/frame", "status")


@dataclass(frozen=True)
class BatchOptions:
    out_dir: str
    render: bool = False
    quality: str = "m"


SHARED_MODULES = ("origami_anim.pipeline", "origami_anim.report", "matplotlib.figure", "matplotlib.backends.backend_agg")
"""What every scene's task imports (the run with numba and scipy, the report and its plot)."""
RENDER_MODULES = ("origami_anim.render.comparison", "moderngl", "PIL.Image", "PIL.ImageFilter")
"""What a render task imports besides (no GL context is made here: a forked worker makes its own)."""


def run_batch(files, out_dir, render: bool = False, quality: str = "m", executor=None) -> list[dict]:
    """One summary row per scene file, in the files' order (see `scene_task`)."""
    from origami_anim.parallel import Processes, Serial

    options = BatchOptions(str(out_dir), render, quality)
    if isinstance(executor, Processes) and len(files) > 1:
        preload(render)
    return (executor or Serial()).map(scene_task, [str(f) for f in files], options)


def preload(render: bool) -> None:
    """Import here, before the worker processes are forked from this one, what each scene's task
    would import again in every worker: forked, they share it (about 0.9 s of CPU a worker, 1.2 s
    with the renderer's, that a busy machine no longer has to find; on two free cores the wall
    time is the same, the workers importing side by side as this process does alone)."""
    import importlib

    for name in SHARED_MODULES + (RENDER_MODULES if render else ()):
        importlib.import_module(name)


def scene_task(path: str, options: BatchOptions) -> dict:
    """Run one scene's command and read its report back: a summary row (status, figures, messages)."""
    from origami_anim.cli import main

    stem, out = Path(path).stem, Path(options.out_dir)
    if options.render:
        # one process a scene: the scenes are the tasks spread over the workers
        argv = ["render", path, "-o", str(out / f"{stem}.mp4"), "-q", options.quality, "--workers", "1"]
    else:
        argv = ["report", path, "-o", str(out), "--workers", "1"]
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = main(argv)
    if code >= 128:  # interrupted (SIGINT, SIGTERM, SIGHUP): the whole batch stops, as one command would
        raise KeyboardInterrupt
    text = stderr.getvalue().strip()
    row = {"file": path, "code": code, "status": STATUS.get(code, f"exit {code}"),
           "message": text if code else "", "warnings": text.splitlines() if not code else []}
    if code == 0:
        row.update(_figures(json.loads((out / f"{stem}.json").read_text())))
    return row


def _figures(report: dict) -> dict:
    raw, corrected = report["sequences"]["raw"]["summary"], report["sequences"]["corrected"]["summary"]
    correction = report["settings"]["correction"]
    return {"scene": report["scene"]["name"], "faces": report["scene"]["faces"], "frames": report["frames"],
            "solver": f"{correction.get('model')}/{correction.get('solver')}",
            "raw_gap": raw["gap_max_worst"], "corrected_gap": corrected["gap_max_worst"],
            "penetrating_frames": corrected["frames_with_penetration"],
            "ms_per_frame": report["timing"]["correct_ms_per_frame"]}


def summary_table(rows: list[dict], where: str = "") -> str:
    lines = [COLUMNS]
    for r in rows:
        if r["code"] == 0:
            lines.append((r["file"], str(r["faces"]), str(r["frames"]), r["solver"], f"{r['raw_gap']:.3g}",
                          f"{r['corrected_gap']:.3g}", f"{r['penetrating_frames']} / {r['frames']}",
                          f"{r['ms_per_frame']:.3g}", "ok"))
        else:
            lines.append((r["file"], "", "", "", "", "", "", "", f"{r['status']} (exit {r['code']})"))
    widths = [max(len(line[k]) for line in lines) for k in range(len(COLUMNS))]
    text = ["  ".join(cell.ljust(w) for cell, w in zip(line, widths)).rstrip() for line in lines]
    bad = sum(r["code"] != 0 for r in rows)
    foot = f"{len(rows)} scenes, {len(rows) - bad} ok, {bad} not" + (f"; ran on {where}" if where else "")
    return "\n".join(text[:1] + ["-" * len(text[0])] + text[1:] + [foot])


def exit_code(rows: list[dict]) -> int:
    """2 if any scene was bad input; else the worst other failure's code; else 0."""
    codes = {r["code"] for r in rows}
    return BadInput.exit_code if BadInput.exit_code in codes else max(codes, default=0)
