"""What accuracy costs in time: every model/solver x iteration count on one scene, in one run.

`bench(scene)` interpolates the scene's raw frames once, then corrects them with every solver
registered in `solvers.SOLVERS` (so new solvers appear by themselves), and with each of the
settings a solver class lists in `bench_variants` (rows named e.g. `projection {global_step:
laplacian, anderson: 5}`), at every iteration count,
plus one `until` run per solver (iterate each frame until its worst gap is below a threshold, with
a cap). Each repeat runs all settings once, interleaved, so that a noisy machine slows them alike
and their ratios hold; a setting's time is the median over repeats of the correction alone
(`CorrectionResult.seconds`: no interpolation, no measuring). Accuracy is measured once per
setting (the solvers are deterministic): worst and mean gap, penetrating pairs.

Row fields (one dict per setting; `bench FILE --json` prints them):
- `model`, `solver`, `mode` ("fixed" or "until"), `carry`, `iterations` (asked for, or for
  `until` the most any frame ran), `iterations_mean`, `until_gap`, `substeps`;
- `gap_max`: the worst copy distance over all frames; `gap_mean`: the mean over frames of each
  frame's worst gap; `gap_rms`: root mean square of all copy distances of all frames;
- `penetrating_pairs`: penetrating face pairs (and creases folded through) summed over frames,
  `penetrating_frames`: frames with any, `penetration_depth`: the deepest (sheet units; layers
  of a flat fold that a correction leaves a hair apart cross at depths near the gap);
- `ms_per_frame` (median over repeats), `ms_per_frame_min`, `ms_per_iteration`, `repeats`;
- `<effect>_share` per effect kind (`contact_share`, `gravity_share`): the share of the correction
  time spent in that effect of the scene (median over repeats), for effects that keep their own
  clock (contact: `ContactRun`); None when the scene lacks the effect or it runs inside the
  solver's own step (gravity: a force term in the same kernel, not separable);
- `status`: "ok", "refused" (the solver declines the setting), "not converged" (an exact
  solver, newton, left a frame above its tolerance in the row's iterations), "diverged", "error",
  "skipped";
  `note` says why, or what the solver did (sub-steps); `pareto`: no other row is both faster
  and more accurate (by `gap_max`).

The MuJoCo peer (rows with model "mujoco", only when `mujoco` imports): the same correction by a
general physics engine. Faces are free bodies with their own mass and inertia, the copies of a
vertex are tied by `connect` equality constraints (each copy to the vertex's first copy), no
gravity, no contacts; each frame starts from its raw poses at rest and runs as many steps as the
row's iterations. Its constraint stiffness is the stiffest MuJoCo allows (solref time constant =
2 timesteps, critically damped), so its result does not depend on the timestep chosen.
"""
from __future__ import annotations

import csv
import io
import json
import math
import time
import warnings
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from origami_anim.effects import EFFECT_TERMS
from origami_anim.solvers import SOLVERS
from origami_anim.io.atomic import write_text
from origami_anim.plotting import new_figure, save_figure
from origami_anim.correction import correct
from origami_anim.errors import BadInput, ConvergenceError, NumericalError
from origami_anim.metrics.gaps import pair_distances
from origami_anim.interpolation import Schedule, interpolate, schedule
from origami_anim.model.keyframes import resolve_keyframes
from origami_anim.metrics.measure import measure
from origami_anim.model.pattern import CreasePattern
from origami_anim.model.poses import Poses
from origami_anim.model.scene import Scene

ITERATIONS = (0, 1, 2, 5, 10, 20, 50, 100)
UNTIL_GAP = 1e-3
"""Default `until` threshold, sheet units: a thousandth of a unit sheet, below what a render shows."""
UNTIL_CAP = 1000

EFFECT_KINDS = tuple(EFFECT_TERMS)
SHARE_FIELDS = tuple(f"{kind}_share" for kind in EFFECT_KINDS)
"""One column per effect kind: its share of the correction time."""

FIELDS = ("model", "solver", "mode", "carry", "iterations", "iterations_mean", "until_gap", "substeps",
          "gap_max", "gap_mean", "gap_rms", "penetrating_pairs", "penetrating_frames", "penetration_depth",
          "ms_per_frame", "ms_per_frame_min", "ms_per_iteration", *SHARE_FIELDS, "frames", "repeats", "resolved",
          "status", "note", "pareto")


@dataclass(frozen=True)
class Setting:
    model: str
    solver: str
    iterations: int
    until_gap: float | None = None
    cap: int = UNTIL_CAP
    carry: bool = False
    variant: tuple = ()  # (name, value) pairs of solver settings from the class's `bench_variants`

    @property
    def mode(self) -> str:
        return "fixed" if self.until_gap is None else "until"

    @property
    def label(self) -> str:
        """The row's solver name: the solver's, with the variant's settings as a scene file writes them."""
        return self.solver if not self.variant else f"{self.solver} {{{', '.join(f'{k}: {v}' for k, v in self.variant)}}}"


def bench(scene: Scene, iterations: Sequence[int] = ITERATIONS, until: float | None = UNTIL_GAP,
          until_cap: int = UNTIL_CAP, repeats: int = 5, solvers: Iterable | None = None,
          carry: bool | Sequence[bool] = False, peers: bool = True, mujoco_timestep: float = 0.01,
          slow_seconds: float = 2.0, executor=None) -> list[dict]:
    """Rows of the accuracy/time table for `scene` (see the module docstring for the fields).

    `solvers`: (model, solver) pairs or "model/solver" names; None means every registered one.
    `carry`: False corrects all frames at once, each from its raw pose; True is the paper's
    carried mode; a pair of both gives rows for each. `peers`: add the MuJoCo rows when it imports.
    A setting whose one run takes longer than `slow_seconds` is not repeated (its row's `repeats`
    says so): a median is not needed to tell 100 ms per frame from 0.1.
    `executor` (`parallel.executor`) with more than one worker: each setting is one task, warmed
    up and repeated on its worker (so settings are interleaved only with those on the same
    worker); accuracy is the same as in one process, times are each worker's own.
    """
    iterations = _check_iterations(iterations)
    repeats = max(int(repeats), 1)
    scene = evenly_timed(scene)
    keys = resolve_keyframes(scene)
    raw = interpolate(scene, keys)
    start_angles = keys[0].angles
    timing = schedule(scene, keys)
    settings = _settings(_solver_names(solvers), iterations, until, until_cap, _carries(carry))
    runs = {s: _Run(s) for s in settings}
    if peers:
        from origami_anim.research.mujoco_peer import MujocoPeer
    peer = MujocoPeer.maybe(scene.pattern, mujoco_timestep) if peers else None
    peer_times = []
    spread = executor is not None and executor.workers > 1
    if spread:
        shared = _BenchShared(scene, raw, timing, start_angles, repeats, slow_seconds)
        runs = dict(zip(settings, executor.map(_setting_task, settings, shared)))
    else:
        _warm_up(scene, raw, timing, settings)
    for r in range(repeats):
        for s in [] if spread else _rotated(settings, r):
            runs[s].once(scene, raw, timing, start_angles, slow_seconds)
        if peer is not None and peer.available:
            peer_times.append(peer.run(raw, iterations, keep_poses=r == 0))
    rows = [run.row(raw.n_frames) for run in runs.values()]
    if peer is not None:
        rows += _peer_rows(peer, peer_times, iterations, raw.n_frames, start_angles)
    return mark_pareto(rows)


# ------------------------------------------------------------------ settings
def evenly_timed(scene: Scene) -> Scene:
    """The scene without holds or easing: the bench times the solvers on the fold's path at even
    steps; held copies of keys (closed already) would only dilute the per-frame costs."""
    keys = tuple(replace(k, hold=0.0, easing="linear") for k in scene.keyframes)
    return replace(scene, keyframes=keys, animation=replace(scene.animation, hold=0.0, easing="linear"))


def _check_iterations(iterations: Sequence[int]) -> tuple[int, ...]:
    values = sorted({int(n) for n in iterations})
    if not values or values[0] < 0:
        raise ValueError(f"iterations: need whole numbers >= 0, got {list(iterations)!r}")
    return tuple(values)


def _solver_names(solvers) -> list[tuple[str, str]]:
    if solvers is None:
        return list(SOLVERS)
    return [tuple(s.split("/", 1)) if isinstance(s, str) else tuple(s) for s in solvers]


def _carries(carry) -> tuple[bool, ...]:
    return (bool(carry),) if isinstance(carry, (bool, np.bool_)) else tuple(dict.fromkeys(bool(c) for c in carry))


def _settings(names, iterations, until, cap, carries) -> list[Setting]:
    out = []
    for c in carries:
        for model, solver in names:
            cls = SOLVERS.get((model, solver))
            for variant in [()] + [tuple(v.items()) for v in (cls.bench_variants if cls else ())]:
                out += [Setting(model, solver, n, carry=c, variant=variant) for n in iterations]
                if until is not None:
                    out.append(Setting(model, solver, cap, float(until), int(cap), c, variant))
    return out


def _warm_up(scene: Scene, raw: Poses, timing: Schedule, settings: list[Setting]) -> None:
    """Run every solver once on two frames, untimed: numba compiles on a function's first call
    (tens of milliseconds), which would otherwise land in the first timed rows."""
    frames = raw[: min(2, raw.n_frames)]
    for s in {(s.model, s.solver, s.carry, s.mode, s.variant): s for s in settings}.values():
        run = _Run(replace(s, iterations=min(s.iterations, 2), cap=2))
        run.once(scene, frames, timing, np.zeros(scene.pattern.n_creases))


@dataclass(frozen=True, eq=False)
class _BenchShared:
    scene: Scene
    raw: Poses
    timing: Schedule
    start_angles: np.ndarray
    repeats: int
    slow_seconds: float


def _setting_task(setting: Setting, shared: _BenchShared) -> "_Run":
    """One setting on a worker: warmed up untimed, then timed `repeats` times."""
    _warm_up(shared.scene, shared.raw, shared.timing, [setting])
    run = _Run(setting)
    for _ in range(shared.repeats):
        run.once(shared.scene, shared.raw, shared.timing, shared.start_angles, shared.slow_seconds)
    return run


def _rotated(items: list, r: int) -> list:
    """A different starting setting each repeat, so none always runs first (on a cold cache)."""
    k = r % len(items) if items else 0
    return items[k:] + items[:k]


# ----------------------------------------------------------------------- runs
class _Run:
    """One setting across the repeats: its times, its measured accuracy, or why it failed."""

    def __init__(self, setting: Setting):
        self.setting = setting
        self.ms: list[float] = []
        self.shares: dict[str, list[float]] = {}
        self.stats: dict | None = None
        self.failure: tuple[str, str] | None = None

    def once(self, scene: Scene, raw: Poses, timing: Schedule, start_angles: np.ndarray,
             slow_seconds: float = math.inf) -> None:
        if self.failure is not None or (self.ms and self.ms[0] * raw.n_frames > 1000.0 * slow_seconds):
            return
        s = self.setting
        try:
            settings = scene.correction.with_(model=s.model, solver=s.solver, carry=s.carry, iterations=s.iterations,
                                              until_gap=s.until_gap, max_iterations=s.cap, **dict(s.variant))
            with warnings.catch_warnings(), np.errstate(all="ignore"):
                warnings.simplefilter("ignore", RuntimeWarning)
                result = correct(scene.pattern, raw, timing, settings)
            if self.stats is None:
                self.stats = _accuracy(scene.pattern, result.corners, start_angles)
                self.stats.update(_solver_facts(result))
        except BadInput as e:  # the solver declines the setting (stability, size, effects, no such solver)
            self.failure = ("refused", str(e))
            return
        except ConvergenceError as e:
            self.failure = ("not converged", str(e))
            return
        except (NumericalError, FloatingPointError) as e:
            self.failure = ("diverged", str(e))
            return
        except Exception as e:  # a bench reports a broken solver as a row; it does not stop
            self.failure = ("error", f"{type(e).__name__}: {e}")
            return
        self.ms.append(1000.0 * result.seconds / max(raw.n_frames, 1))
        for kind, seconds in result.effect_seconds.items():
            self.shares.setdefault(kind, []).append(seconds / result.seconds if result.seconds > 0 else 0.0)

    def row(self, n_frames: int) -> dict:
        s = self.setting
        row = _blank_row(s.model, s.label, s.mode, s.carry, s.iterations, s.until_gap, n_frames)
        if self.failure is not None:
            row["status"], row["note"] = self.failure
            return row
        row.update(self.stats)
        row.update(_timing(self.ms, row["iterations_mean"], n_frames))
        row.update({f"{kind}_share": float(np.median(v)) for kind, v in self.shares.items()})
        return row


def _blank_row(model, solver, mode, carry, iterations, until_gap, frames) -> dict:
    row = dict.fromkeys(FIELDS)
    row.update(model=model, solver=solver, mode=mode, carry=carry, iterations=int(iterations),
               iterations_mean=float(iterations), until_gap=until_gap, frames=int(frames), repeats=0,
               status="ok", note="", pareto=False)
    return row


def _accuracy(pattern: CreasePattern, corners: np.ndarray, start_angles: np.ndarray) -> dict:
    metrics = measure(pattern, corners, start_angles)
    d = pair_distances(pattern, corners)
    return {
        "gap_max": float(metrics.gap_max.max(initial=0.0)),
        "gap_mean": float(metrics.gap_max.mean()),
        "gap_rms": float(np.sqrt(np.mean(d * d))) if d.size else 0.0,
        "penetrating_pairs": int(metrics.penetrations.sum()),
        "penetrating_frames": int(np.count_nonzero(metrics.penetrations)),
        "penetration_depth": float(metrics.penetration_depth.max(initial=0.0)),
    }


def _solver_facts(result) -> dict:
    facts = {"iterations": int(result.iterations.max(initial=0)), "iterations_mean": float(result.iterations.mean()),
             "substeps": int(result.substeps)}
    if result.substeps > 1:
        facts["note"] = f"{result.substeps} sub-steps per iteration: dt is above the explicit-Euler stability bound"
    return facts


CLOCK_TICKS = 1000
"""A run shorter than this many ticks of the clock is below what it can time."""
SPREAD = 0.5
"""Repeats that spread by more than this share of their median do not resolve the time."""


def _timing(ms: list[float], iterations_mean: float, frames: int = 1) -> dict:
    median = float(np.median(ms))
    tick_ms = 1000.0 * time.get_clock_info("perf_counter").resolution
    resolved = median * frames >= CLOCK_TICKS * tick_ms and (len(ms) < 3 or max(ms) - min(ms) <= SPREAD * median)
    return {"ms_per_frame": median, "ms_per_frame_min": float(min(ms)), "repeats": len(ms),
            "ms_per_iteration": median / iterations_mean if iterations_mean > 0 else None, "resolved": resolved}


def mark_pareto(rows: list[dict]) -> list[dict]:
    """Set `pareto` on the rows no other row beats in both ms_per_frame and gap_max."""
    ok = [r for r in rows if r["status"] == "ok" and _finite(r["gap_max"]) and _finite(r["ms_per_frame"])]
    for r in rows:
        r["pareto"] = False
    for r in ok:
        r["pareto"] = not any(o["ms_per_frame"] <= r["ms_per_frame"] and o["gap_max"] <= r["gap_max"]
                              and (o["ms_per_frame"] < r["ms_per_frame"] or o["gap_max"] < r["gap_max"]) for o in ok)
    return rows


def _finite(x) -> bool:
    return x is not None and math.isfinite(x)


# ---------------------------------------------------------------- MuJoCo peer
def _peer_rows(peer, runs: list[dict], steps: Sequence[int], n_frames: int, start_angles) -> list[dict]:
    if not peer.available:
        row = _blank_row("mujoco", "connect", "fixed", False, 0, None, n_frames)
        row["status"], row["note"] = peer.status, peer.note
        return [row]
    first = runs[0]
    rows = []
    for k, n in enumerate(steps):
        row = _blank_row("mujoco", "connect", "fixed", False, n, None, n_frames)
        row["note"] = peer.note
        if first["unstable"]:
            row["status"], row["note"] = "diverged", f"MuJoCo reported unstable accelerations in {first['unstable']} frames"
            rows.append(row)
            continue
        row.update(_accuracy(peer.pattern, first["poses"][k].corners(peer.pattern), start_angles))
        ms = [1000.0 * r["seconds"][k] / max(n_frames, 1) for r in runs]
        row.update(_timing(ms, n, n_frames))
        rows.append(row)
    return rows


# -------------------------------------------------------------------- outputs
TABLE_NOTES = (
    "*: on the Pareto front (no other row is both faster and has a smaller gap max)",
    "~: not resolved: the repeats spread by more than {spread:.0%} of their median, or one run is shorter "
    "than {ticks} clock ticks; the figure is noise, not a cost",
    "until < G: N max, M mean: each frame iterates until its worst gap is below G (at most {cap}); "
    "N is the most iterations a frame needed, M their mean over frames",
)


def format_table(rows: list[dict]) -> str:
    """The rows as an aligned text table, with notes on its markers: `*` marks the Pareto front,
    `~` a time the bench could not resolve."""
    show_carry = any(r["carry"] for r in rows)
    kinds = effect_kinds(rows)
    header = ["model/solver"] + (["carry"] if show_carry else []) + ["iterations", "gap max", "gap mean", "gap rms",
                                                                    "pen. pairs", "pen. depth", "ms/frame", ""] + [
        f"{kind} %" for kind in kinds] + ["status"]
    lines = [header]
    for r in rows:
        ok = r["status"] == "ok"
        lines.append([f"{r['model']}/{r['solver']}"] + ([str(r["carry"]).lower()] if show_carry else []) + [
            _iterations_cell(r), _num(r["gap_max"]), _num(r["gap_mean"]), _num(r["gap_rms"]),
            str(r["penetrating_pairs"]) if ok else "-", _num(r["penetration_depth"]), _ms_cell(r), "*" if r["pareto"] else ""]
            + [_percent(r.get(f"{kind}_share")) for kind in kinds] + [r["status"] if ok else f"{r['status']}: {r['note']}"])
    widths = [max(len(line[k]) for line in lines) for k in range(len(header))]
    text = ["  ".join(cell.ljust(w) for cell, w in zip(line, widths)).rstrip() for line in lines]
    notes = [n.format(spread=SPREAD, ticks=CLOCK_TICKS, cap=UNTIL_CAP) for n in TABLE_NOTES]
    return "\n".join(text[:1] + ["-" * len(text[0])] + text[1:] + [""] + notes)


def effect_kinds(rows: list[dict]) -> list[str]:
    """The effect kinds some row has a time share for: the table's and the plot's effect columns."""
    return [kind for kind in EFFECT_KINDS if any(r.get(f"{kind}_share") is not None for r in rows)]


def _percent(share) -> str:
    return "-" if share is None else f"{100.0 * share:.0f}"


def _ms_cell(r: dict) -> str:
    cell = _num(r["ms_per_frame"], ".4f")
    return cell + ("~" if r.get("resolved") is False else "")


def _iterations_cell(r: dict) -> str:
    if r["mode"] == "until":
        ran = f": {r['iterations']} max, {r['iterations_mean']:.1f} mean" if r["status"] == "ok" else ""
        return f"until < {r['until_gap']:g}{ran}"
    return str(r["iterations"])


def _num(x, fmt: str = ".3g") -> str:
    return "-" if x is None else format(x, fmt)


def rows_to_json(rows: list[dict]) -> str:
    return json.dumps(rows, indent=2, allow_nan=False, default=_json_default)


def _json_default(x):
    if isinstance(x, np.generic):
        return x.item()
    raise TypeError(f"not JSON: {type(x).__name__}")


def write_json(rows: list[dict], path) -> None:
    write_text(path, rows_to_json(rows) + "\n")


def write_csv(rows: list[dict], path) -> None:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, FIELDS, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    writer.writerows({k: ("" if v is None else v) for k, v in r.items()} for r in rows)
    write_text(path, buffer.getvalue())


def plot(rows: list[dict], path, title: str = "") -> None:
    """Residual worst gap against ms per frame, log-log, one curve per solver, the Pareto front marked."""
    ok = [r for r in rows if r["status"] == "ok"]
    kinds = effect_kinds(ok)
    floor = 0.5 * min((r["gap_max"] for r in ok if r["gap_max"] > 0), default=1e-16)
    fig, ax = new_figure(figsize=(8, 5.5), layout="tight")
    for label, curve in _curves(ok).items():
        x = [r["ms_per_frame"] for r in curve]
        y = [max(r["gap_max"], floor) for r in curve]
        (line,) = ax.plot(x, y, "o-", ms=4, label=label)
        for r, xi, yi in zip(curve, x, y):
            ax.annotate(str(r["iterations"]) + _shares_label(r, kinds), (xi, yi), textcoords="offset points",
                        xytext=(3, 3), fontsize=7, color=line.get_color())
        for r in (u for u in ok if u["mode"] == "until" and _curve_label(u) == label):
            ax.plot(r["ms_per_frame"], max(r["gap_max"], floor), "*", ms=11, color=line.get_color())
    front = sorted((r for r in ok if r["pareto"]), key=lambda r: r["ms_per_frame"])
    if front:
        ax.step([r["ms_per_frame"] for r in front], [max(r["gap_max"], floor) for r in front], "k--", where="post",
                lw=1, alpha=0.6, label="Pareto front")
        ax.plot([r["ms_per_frame"] for r in front], [max(r["gap_max"], floor) for r in front], "o", ms=10,
                mfc="none", mec="k")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("correction time per frame (ms, median)")
    ax.set_ylabel("worst gap after correction (sheet units)")
    shares = f"; in brackets: {', '.join(kinds)} % of the time" if kinds else ""
    ax.set_title(f"{title + ': ' if title else ''}accuracy against time (numbers: iterations; stars: until{shares})",
                 **({"fontsize": 9} if kinds else {}))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    save_figure(fig, path, dpi=120)


def _shares_label(r: dict, kinds: list[str]) -> str:
    cells = [_percent(r.get(f"{kind}_share")) for kind in kinds]
    return f" ({'/'.join(cells)}%)" if cells and any(c != "-" for c in cells) else ""


def _curves(rows: list[dict]) -> dict[str, list[dict]]:
    curves: dict[str, list[dict]] = {}
    for r in rows:
        if r["mode"] == "fixed":
            curves.setdefault(_curve_label(r), []).append(r)
    return {k: sorted(v, key=lambda r: r["iterations"]) for k, v in curves.items()}


def _curve_label(r: dict) -> str:
    return f"{r['model']}/{r['solver']}" + (" (carry)" if r["carry"] else "")


def write_outputs(rows: list[dict], directory, name: str, title: str = "") -> list[Path]:
    """The table's CSV, JSON and plot side by side: directory/name.csv, .json, .png."""
    directory = Path(directory)
    paths = [directory / f"{name}.{ext}" for ext in ("csv", "json", "png")]
    write_csv(rows, paths[0])
    write_json(rows, paths[1])
    plot(rows, paths[2], title)
    return paths
