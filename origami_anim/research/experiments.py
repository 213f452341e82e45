"""The paper's convergence experiment (Furuta, Mitani, Fukui, sec. 3.2, figures 4 and 5).

Patterns (shared/reference/test-folds.md): A is the unit square with one crease x = 0.5, B the
unit square with creases x = 0.5 and y = 0.5 (four faces); both folded 90 degrees along x = 0.5
(and 0 along y = 0.5). The half x < 0.5 is the fixed half, x > 0.5 the moving half. theta is the
fold angle between them: the angle between the normals (from corners, `kinematics.face_normals`,
so it works for faces that bend) of the faces on either side of the x = 0.5 crease, averaged over
its segments (one in A, two in B).

What we chose, and why (the paper does not say):
- The fixed half is held in place (its faces are put back and stopped after every step). Left
  free, the closing springs pull it toward the moving half as hard as they pull the moving half
  back, which turns it about the crease: theta then ends near 108 degrees in the rigid model, and
  that is right for a free hinge, not an error of the model. Holding it also stops drift.
- The crease is a free hinge in every model here: the zero-length springs hold the hinge line,
  nothing holds the angle, and relative damping does not see a turn about the hinge. So nothing
  pulls theta back to 90; "converges to 90" is only well posed for a displacement that opens the
  hinge without turning it. That is the default perturbation, `open`: the moving half is lifted
  0.1 away from the crease within its own plane and turned 10 degrees about the axis through its
  centroid, perpendicular to the crease, in its own plane (a twist: one end of its hinge edge goes
  forward, the other back; the hinge opens by 0.1 to 0.13). theta starts at 90; a model passes if
  it closes the hinge and keeps 90 and its faces flat. `turned` adds the turn about the crease
  direction instead (theta starts at 80): it shows that no model restores the angle.
- Settings: the paper's k = 1, D = 1, dt = 0.01, face mass = area (total 1), rotation share 0.7;
  the spring-mesh model the same k, D, dt (corner mass 1 / corners). Runs go through
  `solvers.SOLVERS`, so they are the solvers the tool corrects frames with (each takes the
  paper settings it has).
- Time is wall-clock time of the steps alone (measuring theta is not counted), as in the paper's
  figures, which plot theta against milliseconds with a marker per step.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from origami_anim import solvers
from origami_anim.plotting import new_figure, save_figure
from origami_anim.metrics.deformation import face_flatness_error
from origami_anim.metrics.gaps import gap_stats
from origami_anim.model.kinematics import face_normals, forward
from origami_anim.model.pattern import CreasePattern
from origami_anim.model.poses import Poses

PAPER_SETTINGS = dict(stiffness=1.0, damping=1.0, dt=0.01, rotation_share=0.7)
THETA_TOLERANCE = 0.5  # degrees from 90 that count as converged
CLOSED_GAP = 1e-3  # worst copy distance (sheet units) that counts as a closed hinge
RUNS = (  # (label, model, solver, settings beyond the paper's)
    ("spring-hinge explicit", "spring-hinge", "explicit", {}),
    ("spring-mesh explicit", "spring-mesh", "explicit", {}),
    ("spring-hinge semi-implicit dt=0.5", "spring-hinge", "semi-implicit", {"dt": 0.5}),
    ("spring-hinge projection", "spring-hinge", "projection", {}),
)
PROJECTION_STEPS = 100  # it has converged long before: more iterations only flatten the plot


@dataclass(frozen=True, eq=False)
class ConvergenceSetup:
    pattern: CreasePattern
    start: Poses  # one frame: folded, then the moving half displaced
    fixed: np.ndarray  # faces of the fixed half (x < 0.5)
    moving: np.ndarray  # faces of the moving half


def convergence_pattern(name: str) -> CreasePattern:
    """A: one crease x = 0.5 (two faces); B: creases x = 0.5 and y = 0.5 (four faces)."""
    if name == "A":
        return CreasePattern([[0, 0], [.5, 0], [1, 0], [1, 1], [.5, 1], [0, 1]], [[0, 1, 4, 5], [1, 2, 3, 4]],
                             {(1, 4): "V"}, name="A")
    if name == "B":
        vertices = [[x, y] for y in (0, .5, 1) for x in (0, .5, 1)]
        faces = [[0, 1, 4, 3], [1, 2, 5, 4], [3, 4, 7, 6], [4, 5, 8, 7]]
        return CreasePattern(vertices, faces, {(1, 4): "V", (4, 7): "V", (3, 4): "F", (4, 5): "F"}, name="B")
    raise ValueError(f"convergence pattern: {name!r} is not one of 'A', 'B'")


def convergence_setup(name: str, perturbation: str = "open", turn_deg: float = 10.0,
                      distance: float = 0.1) -> ConvergenceSetup:
    """The pattern folded 90 degrees along x = 0.5 and its moving half displaced (module notes)."""
    pattern = convergence_pattern(name)
    on_crease = np.isclose(pattern.vertices[pattern.creases, 0], 0.5).all(axis=1)
    angles = np.where(on_crease, np.pi / 2, 0.0)
    folded = forward(pattern, angles[None], root=0)
    moving = np.flatnonzero(pattern.centroids[:, 0] > 0.5)
    fixed = np.flatnonzero(pattern.centroids[:, 0] < 0.5)
    along = np.array([0.0, 1.0, 0.0])  # the crease x = 0.5 stays where the root face has it
    centre = folded.pos[0, moving].mean(axis=0)
    away = centre - np.array([0.5, centre[1], 0.0])
    away /= np.linalg.norm(away)
    axes = {"open": away, "turned": along}
    if perturbation not in axes:
        raise ValueError(f"perturbation: {perturbation!r} is not one of {', '.join(axes)}")
    turn = Rotation.from_rotvec(np.radians(turn_deg) * axes[perturbation])
    rot, pos = folded.rot.copy(), folded.pos.copy()
    rot[0, moving] = (turn * Rotation.from_quat(rot[0, moving])).as_quat()
    pos[0, moving] = centre + turn.apply(pos[0, moving] - centre) + distance * away
    return ConvergenceSetup(pattern, Poses(rot, pos), fixed, moving)


def half_angle(setup: ConvergenceSetup, corners: np.ndarray) -> np.ndarray:
    """theta per frame (N,), degrees: the mean angle between normals across the fixed-moving crease."""
    left, right = setup.pattern.crease_faces.T
    across = np.isin(left, setup.fixed) & np.isin(right, setup.moving) | np.isin(left, setup.moving) & np.isin(right, setup.fixed)
    normals = face_normals(setup.pattern, corners)
    cos = np.einsum("nki,nki->nk", normals[:, left[across]], normals[:, right[across]])
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))).mean(axis=1)


def convergence(pattern_name: str, model: str = "spring-hinge", solver: str = "explicit", steps: int = 1000,
                perturbation: str = "open", hold_fixed: bool = True, **settings) -> dict:
    """Run one model/solver on pattern A or B; theta, worst gap and flatness after every step.

    Returns arrays over steps 0..steps (step 0 is the start): `theta` (deg), `gap`, `flatness`,
    `ms` (cumulative wall milliseconds of the steps), `time` (simulated seconds, steps * dt), and
    `steps_to_theta` / `ms_to_theta` (first step from which |theta - 90| < 0.5 for the rest of the
    run, None if never), `steps_to_converge` / `ms_to_converge` (the same, with the hinge also
    closed: worst gap < CLOSED_GAP), `final_theta`, `final_gap`, `max_flatness` (and
    `late_flatness`, over the run's last quarter), `ms_per_step` (median).
    """
    setup = convergence_setup(pattern_name, perturbation)
    params = {**PAPER_SETTINGS, **settings}
    cls = solvers.SOLVERS[(model, solver)]
    own = {f.name for f in cls.settings_fields()}
    entry = cls(**{k: v for k, v in params.items() if k in own}).prepare(setup.pattern, None, None)
    substeps = entry.substeps_per_step
    start = entry.frames(setup.pattern, setup.start)
    entry.step(entry.init(setup.pattern, start), None)  # caches, not timed
    state = entry.init(setup.pattern, start)
    reference = entry.init(setup.pattern, start)
    held = setup.fixed if entry.rigid else np.flatnonzero(np.isin(setup.pattern.face_of_corner, setup.fixed))
    corners = [state.corners()[0]]
    ms = np.zeros(steps + 1)
    for k in range(1, steps + 1):
        start = time.perf_counter()
        entry.step(state, None)
        if hold_fixed:
            _hold(state, reference, held)
        ms[k] = ms[k - 1] + 1000.0 * (time.perf_counter() - start)
        corners.append(state.corners()[0])
    corners = np.array(corners)
    return _summarise(setup, corners, ms, model, solver, params["dt"], substeps)


def _hold(state, reference, held: np.ndarray) -> None:
    """Put the held faces (rigid states) or corners (mesh) back where they started, at rest."""
    if hasattr(state, "rows"):  # projection: poses live in `rows` (its pos / mat are copies)
        state.rows[:, held] = reference.rows[:, held]
        if getattr(state, "previous_rows", None) is not None:
            state.previous_rows[:, held] = reference.rows[:, held]
        if hasattr(state, "energy"):
            state.energy = None  # the held faces moved back: the cached energy is stale
        return
    for name in ("rot", "pos"):  # rigid dynamics: per face; mesh: `pos` per corner, no `rot`
        if hasattr(state, name):
            getattr(state, name)[:, held] = getattr(reference, name)[:, held]
    for name in ("vel", "omega"):
        if hasattr(state, name):
            getattr(state, name)[:, held] = 0.0


def _summarise(setup: ConvergenceSetup, corners: np.ndarray, ms: np.ndarray, model: str, solver: str, dt: float,
               substeps: int) -> dict:
    theta = half_angle(setup, corners)
    gap = gap_stats(setup.pattern, corners)[0]
    flatness = face_flatness_error(setup.pattern, corners)  # (N,): per frame
    near = np.abs(theta - 90.0) < THETA_TOLERANCE
    steps_to_theta = _from_then_on(near)
    steps_to_converge = _from_then_on(near & (gap < CLOSED_GAP))
    steps = len(theta) - 1
    return {
        "pattern": setup.pattern.name, "model": model, "solver": solver, "dt": dt, "substeps": substeps,
        "theta": theta, "gap": gap, "flatness": flatness, "ms": ms,
        "time": np.arange(steps + 1) * dt,
        "steps_to_theta": steps_to_theta, "ms_to_theta": _at(ms, steps_to_theta),
        "steps_to_converge": steps_to_converge, "ms_to_converge": _at(ms, steps_to_converge),
        "final_theta": float(theta[-1]), "final_gap": float(gap[-1]),
        "max_flatness": float(flatness.max()),
        "late_flatness": float(flatness[-(len(corners) // 4 + 1):].max()),
        "ms_per_step": float(np.median(np.diff(ms))) if steps else 0.0,
    }


def _from_then_on(ok: np.ndarray) -> int | None:
    """First index from which `ok` holds to the end, or None."""
    if not ok[-1]:
        return None
    bad = np.flatnonzero(~ok)
    return int(bad[-1] + 1) if len(bad) else 0


def _at(ms: np.ndarray, step: int | None) -> float | None:
    return None if step is None else float(ms[step])


# ---------------------------------------------------------------- the whole experiment
def run_convergence_experiment(out_dir, steps: int = 2000, plots: bool = True) -> tuple[dict, str]:
    """Patterns A and B, every run in RUNS, perturbations `open` (plotted) and `turned`.

    Dynamic runs cover the same simulated time (`steps` at the paper's dt = 0.01: a run with a
    larger dt takes fewer steps); the projection solver runs PROJECTION_STEPS iterations.

    Writes convergence_A.png and convergence_B.png to `out_dir` (theta and worst gap against wall
    milliseconds, a marker per step, and theta for the `turned` start). Returns a summary (runs
    without their per-step arrays, and `findings`: the paper's three claims, each with whether
    it holds here and the figures that say so) and a printable table.

    What it found (20 s simulated, `benchmarks/convergence.py`; times from one 2-core machine):
    1. "spring-mesh is faster per step and converges quickly in wall time": holds. 0.05 ms per
       step against 0.2 ms for the rigid model (4x); hinge closed below 1e-3 at 90 degrees after
       ~30 ms against ~300-400 ms.
    2. "spring-hinge takes fewer steps and reaches 90": half holds. It keeps 90 exactly and its
       faces flat, but needs more steps than the mesh (A 1325 against 576, B 1477 against 510):
       at the same k and D its faces (mass 0.25-0.5, 70 % of a step spent turning) are slower than
       the mesh's corners (mass 1/8, 1/16). And nothing in either model restores a turned hinge:
       from theta 80 every model ends elsewhere (86 to 107).
    3. "spring-mesh does not reach 90 because of twist": the twist is real (faces 0.02-0.04 out
       of plane, oscillating and barely damped: flat spring networks resist it only to second
       order and their dampers act along the springs), but theta from mean normals stays at 90 on
       this symmetric start, so the claim as stated does not hold here.
    The semi-implicit step at dt = 0.5 closes the hinge in 29-33 steps (~10 ms); the projection
    solver in 17-21 iterations (~0.1-0.2 ms).
    """
    out = Path(out_dir)
    results = {}
    for name in ("A", "B"):
        for perturbation in ("open", "turned"):
            for label, model, solver, extra in RUNS:
                n = min(steps, PROJECTION_STEPS) if solver == "projection" else _same_time(steps, extra)
                results[name, perturbation, label] = convergence(name, model, solver, n, perturbation, **extra)
    if plots:
        out.mkdir(parents=True, exist_ok=True)
        for name in ("A", "B"):
            plot_convergence(results, name, out / f"convergence_{name}.png")
    summary = {"runs": [_scalars(key, r) for key, r in results.items()], "findings": findings(results),
               "settings": PAPER_SETTINGS, "steps": steps}
    return summary, format_table(summary)


def _same_time(steps: int, extra: dict) -> int:
    """Steps that cover the simulated time of `steps` steps at the paper's dt."""
    return max(1, round(steps * PAPER_SETTINGS["dt"] / extra.get("dt", PAPER_SETTINGS["dt"])))


def _scalars(key, result: dict) -> dict:
    name, perturbation, label = key
    row = {"pattern": name, "perturbation": perturbation, "run": label}
    row.update({k: v for k, v in result.items() if not isinstance(v, np.ndarray) and k != "pattern"})
    return row


def findings(results: dict) -> list[dict]:
    """The paper's three findings, checked on the `open` runs (and `turned` for the angle)."""
    out = []
    for name in ("A", "B"):
        hinge = results[name, "open", "spring-hinge explicit"]
        mesh = results[name, "open", "spring-mesh explicit"]
        turned = [results[name, "turned", label] for label, *_ in RUNS]
        per_step = hinge["ms_per_step"] / mesh["ms_per_step"]
        wall = _faster(mesh["ms_to_converge"], hinge["ms_to_converge"])
        out.append({"pattern": name, "claim": "spring-mesh is faster per step and converges quickly in wall time",
                    **_verdict(per_step > 1, wall),
                    "evidence": (f"{mesh['ms_per_step']:.3f} vs {hinge['ms_per_step']:.3f} ms per step ({per_step:.1f}x); "
                                 f"converged (|theta-90| < {THETA_TOLERANCE}, gap < {CLOSED_GAP:g}) after "
                                 f"{_ms(mesh['ms_to_converge'])} vs {_ms(hinge['ms_to_converge'])}")})
        fewer = _faster(hinge["steps_to_converge"], mesh["steps_to_converge"])
        at_90 = abs(hinge["final_theta"] - 90) < THETA_TOLERANCE
        out.append({"pattern": name, "claim": "spring-hinge takes fewer steps and reaches the ideal 90 degrees",
                    **_verdict(fewer, at_90),
                    "evidence": (f"steps to converge: spring-hinge {hinge['steps_to_converge']}, spring-mesh "
                                 f"{mesh['steps_to_converge']}; final theta {hinge['final_theta']:.3f}; from the turned "
                                 f"start (theta 80) every model ends away from 90: "
                                 + ", ".join(f"{label} {r['final_theta']:.1f}" for (label, *_), r in zip(RUNS, turned))
                                 + " (the crease is a free hinge: nothing restores the angle)")})
        off_90 = abs(mesh["final_theta"] - 90) >= THETA_TOLERANCE
        twisted = mesh["max_flatness"] > 1e-3
        out.append({"pattern": name, "claim": "spring-mesh does not reach 90 degrees because its faces twist",
                    **_verdict(off_90, twisted, causal=True),
                    "evidence": (f"spring-mesh final theta {mesh['final_theta']:.3f} (the open start is symmetric, so "
                                 f"the mean normals stay at 90), but its faces leave their plane by up to "
                                 f"{mesh['max_flatness']:.3g} ({mesh['late_flatness']:.2g} in the last quarter of the run: "
                                 f"the twist does not settle) and its hinge reopens to a gap of {mesh['final_gap']:.2g} "
                                 f"(lowest {mesh['gap'].min():.2g}); spring-hinge faces stay flat to "
                                 f"{hinge['max_flatness']:.1g}, gap {hinge['final_gap']:.2g}")})
    return out


VERDICTS = ("holds", "half holds", "does not hold as stated", "does not hold")
"""What the CLI's table and the README say of each finding: `_verdict` is their one source."""


def _verdict(*parts: bool, causal: bool = False) -> dict:
    """A claim made of parts: every part true holds, some true half holds, none does not hold.

    A causal claim ("A because B") with A false does not hold, whatever B: as stated, when B is
    observed but A is not.
    """
    parts = [bool(p) for p in parts]
    if all(parts):
        verdict = "holds"
    elif causal and not parts[0]:
        verdict = "does not hold as stated" if any(parts[1:]) else "does not hold"
    else:
        verdict = "half holds" if any(parts) else "does not hold"
    return {"holds": verdict == "holds", "verdict": verdict}


def _faster(a, b) -> bool:
    return a is not None and (b is None or a < b)


def _ms(value) -> str:
    return "never" if value is None else f"{value:.1f} ms"


def format_table(summary: dict) -> str:
    head = (f"{'pattern':7} {'start':6} {'run':34} {'ms/step':>8} {'steps->90':>9} {'ms->90':>8} "
            f"{'steps->conv':>11} {'ms->conv':>9} {'final theta':>11} {'final gap':>9} {'flatness':>8}")
    lines = [f"convergence (k={PAPER_SETTINGS['stiffness']:g}, D={PAPER_SETTINGS['damping']:g}, "
             f"dt={PAPER_SETTINGS['dt']:g} unless named; {summary['steps'] * PAPER_SETTINGS['dt']:g} s simulated, "
             f"projection {PROJECTION_STEPS} iterations; "
             f"converged: |theta-90| < {THETA_TOLERANCE} and gap < {CLOSED_GAP:g} from then on)", head]
    for r in summary["runs"]:
        lines.append(f"{r['pattern']:7} {r['perturbation']:6} {r['run']:34} {r['ms_per_step']:8.4f} "
                     f"{_cell(r['steps_to_theta']):>9} {_cell(r['ms_to_theta'], '.1f'):>8} "
                     f"{_cell(r['steps_to_converge']):>11} {_cell(r['ms_to_converge'], '.1f'):>9} "
                     f"{r['final_theta']:11.3f} {r['final_gap']:9.2g} {r['max_flatness']:8.2g}")
    lines.append("findings:")
    for f in summary["findings"]:
        lines.append(f"  {f['pattern']}: {f['claim']}: {f['verdict']} ({f['evidence']})")
    return "\n".join(lines)


def _cell(value, fmt: str = "d") -> str:
    return "-" if value is None else format(value, fmt)


def plot_convergence(results: dict, name: str, path: Path) -> None:
    """theta and worst gap against wall milliseconds (log), a marker per step; theta of the turned start."""
    fig, (ax_theta, ax_gap, ax_turned) = new_figure(3, 1, figsize=(8, 10), sharex=True, layout="tight")
    for label, *_ in RUNS:
        for ax, key, perturbation in ((ax_theta, "theta", "open"), (ax_gap, "gap", "open"), (ax_turned, "theta", "turned")):
            r = results[name, perturbation, label]
            ax.plot(r["ms"][1:], r[key][1:], marker="o", markersize=1.5, linewidth=0.8, label=label)
    ax_theta.axhspan(90 - THETA_TOLERANCE, 90 + THETA_TOLERANCE, color="0.9")
    ax_theta.set_ylabel("theta (deg), open start")
    ax_theta.set_title(f"Pattern {name}: hinge opened 0.1 and twisted 10 deg, fixed half held "
                       f"(k=1, D=1, dt=0.01, rotation share 0.7)", fontsize=9)
    ax_gap.set_yscale("log")
    ax_gap.set_ylabel("worst gap (sheet units)")
    ax_turned.axhline(90, color="0.6", linewidth=0.8)
    ax_turned.set_ylabel("theta (deg), turned 10 deg about the crease")
    ax_turned.set_xlabel("wall time (ms), one marker per step")
    ax_turned.set_xscale("log")
    ax_theta.legend(fontsize=8)
    save_figure(fig, path, dpi=120)
