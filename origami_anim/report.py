"""Metrics -> report files: a short table, per-frame CSV and JSON, and a PNG plot.

The JSON records the settings, the tool version and the effects that ran, so any figure in it
can be reproduced; everything but the `timing` block is the same for the same input.
"""
from __future__ import annotations

import contextlib
import csv
import io
import json
import weakref
from dataclasses import asdict
from pathlib import Path

import numpy as np

from origami_anim import __version__
from origami_anim.io.atomic import atomic_path, check_outputs
from origami_anim.io.key_checks import key_moves, key_report
from origami_anim.io.scene_file import scene_inputs
from origami_anim.metrics.measure import Metrics
from origami_anim.plotting import new_figure, save_figure
from origami_anim.pipeline import Run

SEQUENCES = ("raw", "corrected")
KEY_MET = 1e-9
"""A key whose corners all lie within this share of the sheet's size of the written key is met."""
GAP_FLOOR = 1e-16
"""Gaps are drawn on a log scale; an exact zero is drawn at this floor (rounding's size)."""


_CONTACT = weakref.WeakKeyDictionary()


def contact_measures(run: Run) -> dict | None:
    """With the contact effect: its per-frame figures (`metrics.thickness.contact_measures`), once per run."""
    effect = next((e for e in run.scene.effects if e.kind == "contact" and e.kind in run.correction.effects), None)
    if effect is None:
        return None
    if run not in _CONTACT:
        from origami_anim.metrics.thickness import contact_measures as measures

        kept = [m.crossings if m is not None else None for m in (run.raw_metrics, run.corrected_metrics)]
        _CONTACT[run] = measures(run.scene.pattern, run.raw_corners(), run.corrected_corners(), run.key_frames,
                                 float(effect.params["thickness"]), *kept)  # the run's crossings, not found again
    return _CONTACT[run]


def sequence_dict(metrics: Metrics) -> dict:
    return {
        "gap_max": metrics.gap_max.tolist(),
        "gap_rms": metrics.gap_rms.tolist(),
        "penetrating_pairs": metrics.penetrations.astype(int).tolist(),
        "crossing_pairs": metrics.crossing_pairs.astype(int).tolist(),
        "penetration_depth": metrics.penetration_depth.tolist(),
        "creases_folded_through": metrics.creases_folded_through.astype(int).tolist(),
        "face_flatness": metrics.face_flatness.tolist(),
        "edge_length_error": metrics.edge_length_error.tolist(),
        "summary": metrics.summary(),
    }


def _deformation(summary: dict, key: str) -> str:
    return f"{summary[key]:.3g}" if summary["deformation_measured"] else "rigid faces"


WORSE_TOLERANCE = 1e-9
"""A corrected frame is worse than raw when its largest gap exceeds the raw one by more than this
many sheet sizes (so rounding on frames that are closed in both never counts)."""


class NonFiniteResult(FloatingPointError):
    """A metric came out NaN or infinite: it is an error (exit 3), never a number in a report."""


def check_finite(run: Run) -> None:
    """Raise NonFiniteResult naming the first non-finite metric (strict JSON has no NaN)."""
    for name in SEQUENCES:
        metrics = getattr(run, f"{name}_metrics")
        for field in ("gap_max", "gap_rms", "penetration_depth", "fold_angles", "face_flatness", "edge_length_error"):
            values = np.asarray(getattr(metrics, field), dtype=float)
            bad = ~np.isfinite(values.reshape(len(values), -1)).all(axis=1) if values.size else np.zeros(0, bool)
            if bad.any():
                frames = np.flatnonzero(bad)
                raise NonFiniteResult(f"the {name} frames' {field.replace('_', ' ')} is NaN or infinite at frame"
                                      f"{'s' if len(frames) > 1 else ''} {', '.join(map(str, frames[:5]))}"
                                      f"{', ...' if len(frames) > 5 else ''} ({len(frames)} of {len(bad)}); "
                                      "nothing was written")


def worse_than_raw(run: Run) -> dict:
    """Frames the correction left with a larger gap than the raw interpolation had, and by how much."""
    raw, corrected = run.raw_metrics.gap_max, run.corrected_metrics.gap_max
    floor = WORSE_TOLERANCE * run.scene.pattern.sheet_size
    frames = np.flatnonzero(corrected > raw + floor)
    out = {"count": int(len(frames)), "frames": frames.astype(int).tolist(), "tolerance": floor,
           "worst_frame": None, "worst_ratio": None, "effects": list(run.correction.effects)}
    if len(frames):
        ratio = corrected[frames] / np.maximum(raw[frames], floor)
        k = int(np.argmax(ratio))
        out.update(worst_frame=int(frames[k]), worst_ratio=float(ratio[k]), worst_raw_gap=float(raw[frames[k]]),
                   worst_corrected_gap=float(corrected[frames[k]]))
    return out


def worse_note(run: Run) -> str | None:
    """One line for stderr when the correction made frames worse than raw, else None."""
    w = worse_than_raw(run)
    if not w["count"]:
        return None
    s = run.scene.correction
    effects = f" with effects {', '.join(w['effects'])}" if w["effects"] else ""
    return (f"warning: the correction ({s.model}/{s.solver}{effects}) left {w['count']} of {run.n_frames} "
            f"frames with a larger gap than the raw interpolation; worst: frame {w['worst_frame']}, gap "
            f"{w['worst_corrected_gap']:.3g} against {w['worst_raw_gap']:.3g} raw ({w['worst_ratio']:.3g} times)")


def strict_json(data: dict) -> str:
    """The report as strict JSON (no NaN or Infinity); a non-finite number is a NonFiniteResult."""
    try:
        return json.dumps(data, indent=1, allow_nan=False)
    except ValueError as e:
        raise NonFiniteResult(f"the report holds a non-finite number ({e}); nothing was written") from None


class _RoundedRows(list):
    """An (N, K) array's rows rounded to 9 decimals, each made a list only as it is written out
    (`write_strict_json`: json.dump with an indent encodes in Python, iterating lists): every
    frame's fold angles as Python floats would be ~80 MB at 10,000 faces x 123 frames."""

    def __init__(self, array: np.ndarray):
        super().__init__()
        self.array = array

    def __iter__(self):
        return (np.round(row, 9).tolist() for row in self.array)

    def __len__(self) -> int:
        return len(self.array)


def report_dict(run: Run, rows_when_written: bool = False) -> dict:
    """The report as JSON-ready data. `rows_when_written`: the fold angles of every frame as
    `_RoundedRows`, made row by row as `write_strict_json` writes them (the same text)."""
    check_finite(run)
    angles = run.corrected_metrics.fold_angles
    scene, correction = run.scene, run.correction
    return {
        "tool": {"name": "origami-anim", "version": __version__},
        "scene": {"name": scene.name, "source": str(scene.source) if scene.source else None,
                  "faces": scene.pattern.n_faces, "creases": scene.pattern.n_creases, "keyframes": len(scene.keyframes)},
        "settings": {"animation": asdict(scene.animation), "correction": scene.correction.as_dict(),
                     "segments": [{"interpolation": m, "inbetweens": int(n), "easing": e}
                                  for m, n, e in zip(scene.segment_interpolation(), scene.segment_inbetweens(),
                                                     scene.segment_easing())],
                     "held_frames": scene.key_holds().astype(int).tolist()},
        "effects": [effect_dict(e) for e in scene.effects if e.kind in correction.effects],
        "stability": correction.stability,
        "frames": run.n_frames,
        "key_frames": run.key_frames.astype(int).tolist(),
        "iterations": correction.iterations.astype(int).tolist(),
        "sequences": {"raw": sequence_dict(run.raw_metrics), "corrected": sequence_dict(run.corrected_metrics)},
        "worse_than_raw": worse_than_raw(run),
        "keys": key_report(run),
        "crease_names": list(scene.pattern.crease_names),
        "fold_angles_corrected": _RoundedRows(angles) if rows_when_written else np.round(angles, 9).tolist(),
        **({"contact": {k: v.tolist() for k, v in contact.items()}} if (contact := contact_measures(run)) else {}),
        "timing": {"correct_ms_per_frame": run.timing_ms["correct_ms_per_frame"],
                   **{k: v for k, v in run.timing_ms.items() if k != "correct_ms_per_frame"}},
    }


def effect_dict(effect) -> dict:
    """An effect that ran, with the parameters it ran with (so the run can be reproduced)."""
    return {"kind": effect.kind, **{k: np.asarray(v).tolist() for k, v in dict(effect.params).items()}}


def summary_table(run: Run) -> str:
    rows = [("", "raw", "corrected")]
    raw, cor = run.raw_metrics.summary(), run.corrected_metrics.summary()
    n = run.n_frames
    rows += [
        ("worst gap", f"{raw['gap_max_worst']:.3g}", f"{cor['gap_max_worst']:.3g}"),
        ("mean gap (max per frame)", f"{raw['gap_max_mean']:.3g}", f"{cor['gap_max_mean']:.3g}"),
        ("mean gap (rms per frame)", f"{raw['gap_rms_mean']:.3g}", f"{cor['gap_rms_mean']:.3g}"),
        ("frames with penetrations", f"{raw['frames_with_penetration']} / {n}", f"{cor['frames_with_penetration']} / {n}"),
        ("worst penetration depth", f"{raw['penetration_depth_worst']:.3g}", f"{cor['penetration_depth_worst']:.3g}"),
        ("correction time per frame", "", f"{run.timing_ms['correct_ms_per_frame']:.3f} ms"),
    ]
    contact = contact_measures(run)
    if contact is not None:
        t = float(next(e for e in run.scene.effects if e.kind == "contact").params["thickness"])
        rows += [
            (f"frames with pairs closer than {t:g}", f"{np.count_nonzero(contact['raw_thickness_violations'])} / {n}",
             f"{np.count_nonzero(contact['thickness_violations'])} / {n}"),
            ("smallest distance / thickness", "", f"{contact['min_distance'].min() / t:.2f}"),
            ("crossings, faces sharing no vertex", "", f"{int(contact['crossings_apart'].sum())}"),
            ("crossings at a shared vertex", "", f"{int(contact['crossings_at_shared_vertex'].sum())}"),
            ("crossings added over raw", "", f"{int(contact['crossings_added'].sum())}"),
            ("worst corner step / raw", "", f"{contact['corner_step_ratio'].max():.2f}"),
        ]
    rows += _key_rows(run, None if contact is None else t)
    if run.correction.poses is None:  # a model whose faces deform: say how much
        rows += [("worst face flatness error", _deformation(raw, "face_flatness_worst"), _deformation(cor, "face_flatness_worst")),
                 ("worst edge length error", _deformation(raw, "edge_length_error_worst"),
                  _deformation(cor, "edge_length_error_worst"))]
    if run.scene.correction.until_gap is not None:
        its = run.correction.iterations
        rows.append(("iterations run per frame", "", f"mean {its.mean():.1f}, max {its.max()}"))
    width = [max(len(r[i]) for r in rows) for i in range(3)]
    s = run.scene.correction
    method = ("no correction (model: none)" if s.model == "none" else
              f"{s.model}/{s.solver}, {describe_iterations(s)} per frame, carry {'on' if s.carry else 'off'}")
    head = f"{run.scene.name}: {n} frames, {run.scene.pattern.n_faces} faces; {method}"
    lines = [head] + ["  ".join(r[i].ljust(width[i]) if i == 0 else r[i].rjust(width[i]) for i in range(3)) for r in rows]
    lines.append(run.correction.stability)
    return "\n".join(lines)


def _key_rows(run: Run, thickness: float | None) -> list[tuple[str, str, str]]:
    """How far the correction moved each key (`key_moves`), one figure per key in order: with
    contact always (its thickness moves folded keys; corners in thicknesses), otherwise only where
    some key moved (keys are met as written, to 1e-9: gravity fades out toward them; a correction
    still moves a key the springs must close)."""
    degrees, distances = key_moves(run)
    if thickness is None and distances.max(initial=0.0) <= KEY_MET * run.scene.pattern.sheet_size:
        return []
    scale, unit = (thickness, " / thickness") if thickness is not None else (1.0, "")
    return [("keys moved: worst crease (degrees)", "", " ".join(f"{d:.1f}" for d in degrees)),
            (f"keys moved: worst corner{unit}", "", " ".join(f"{d / scale:.2g}" for d in distances))]


def describe_iterations(s) -> str:
    if s.until_gap is not None:
        return f"iterations until gap < {s.until_gap:g} (at most {s.max_iterations})"
    return f"{s.iterations} iterations"


def per_frame_csv(run: Run) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    fields = {"gap_max": "gap_max", "gap_rms": "gap_rms", "penetrating_pairs": "penetrations",
              "crossing_pairs": "crossing_pairs", "penetration_depth": "penetration_depth"}  # column: Metrics field
    contact = contact_measures(run) or {}
    writer.writerow(["frame", "key", "iterations"] + [f"{s}_{f}" for s in SEQUENCES for f in fields]
                    + [f"contact_{name}" for name in contact])
    keys = set(run.key_frames.tolist())
    metrics = {"raw": run.raw_metrics, "corrected": run.corrected_metrics}
    columns = [getattr(metrics[s], field) for s in SEQUENCES for field in fields.values()] + list(contact.values())
    for i in range(run.n_frames):
        writer.writerow([i, int(i in keys), int(run.correction.iterations[i])] + [_cell(c[i]) for c in columns])
    return out.getvalue()


def _cell(value) -> str:
    return str(int(value)) if float(value).is_integer() and abs(value) < 1e15 else f"{float(value):.9g}"


def plot(run: Run, path: Path) -> Path:
    frames = np.arange(run.n_frames)
    # Fixed margins, not the constrained layout: its text measuring was half the plot's cost (0.15 s
    # of every `render` and `report`), and the labels here are always the same few.
    fig, (top, bottom) = new_figure(2, 1, figsize=(8, 5.5), sharex=True, layout=None)
    fig.subplots_adjust(left=0.1, right=0.98, top=0.94, bottom=0.09, hspace=0.06)
    for name, m, colour in (("raw", run.raw_metrics, "tab:red"), ("corrected", run.corrected_metrics, "tab:blue")):
        top.plot(frames, np.maximum(m.gap_max, GAP_FLOOR), color=colour, label=f"{name}: largest gap")
        top.plot(frames, np.maximum(m.gap_rms, GAP_FLOOR), color=colour, ls="--", lw=1, label=f"{name}: rms gap")
        bottom.step(frames, m.penetrations, color=colour, where="mid", label=name)
    holds = run.scene.key_holds()
    for k, held in zip(run.key_frames, holds):
        for ax in (top, bottom):
            ax.axvline(k, color="0.8", lw=0.8, zorder=0)
            if held:
                ax.axvspan(k, k + held, color="0.93", lw=0, zorder=0)
    top.set_ylabel(f"gap (sheet units, floor {GAP_FLOOR:g})")
    top.set_yscale("log")
    top.set_ylim(bottom=GAP_FLOOR / 2)
    top.legend(fontsize=8, ncol=2)
    bottom.set_ylabel("penetrating pairs")
    bottom.set_xlabel("frame (grey lines: keyframes; shaded: the frames a key is held)" if holds.any() else
                      "frame (grey lines: keyframes)")
    bottom.legend(fontsize=8)
    top.set_title(f"{run.scene.name}: gap and penetration per frame")
    return save_figure(fig, path, dpi=110)


def write_report(run: Run, out_dir: Path, stem: str) -> list[Path]:
    """The CSV, JSON and PNG, all three or none: each is written beside its place first and the
    three are renamed into place only once all are complete, so a failure or an interrupt on the
    way (out of disk, Ctrl-C) leaves the earlier report whole, not half old and half new."""
    out_dir = Path(out_dir)
    data = report_dict(run, rows_when_written=True)
    paths = [out_dir / f"{stem}.csv", out_dir / f"{stem}.json", out_dir / f"{stem}_report.png"]
    check_outputs(paths, scene_inputs(run.scene.source) if run.scene.source else ())  # never over the scene
    with contextlib.ExitStack() as stack:
        csv_tmp, json_tmp, png_tmp = (stack.enter_context(atomic_path(p)) for p in paths)
        csv_tmp.write_text(per_frame_csv(run))
        write_strict_json(data, json_tmp)
        plot(run, png_tmp)
    return paths


def write_strict_json(data: dict, path: Path) -> None:
    """`strict_json(data)` into `path`, encoded piece by piece: the text of every frame's fold
    angles is never held whole (at 10,000 faces it would be several times the angles' size)."""
    try:
        with open(path, "w") as out:
            json.dump(data, out, indent=1, allow_nan=False)
            out.write("\n")
    except ValueError as e:
        raise NonFiniteResult(f"the report holds a non-finite number ({e}); nothing was written") from None
