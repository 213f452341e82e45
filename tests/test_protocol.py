"""The solver protocol: solvers hold their own settings, effects are assembled once, validate refuses
what a run would refuse (located), errors form one hierarchy the CLI catches, the public API stays."""
import subprocess
import sys
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import origami_anim as oa
from origami_anim import errors
from origami_anim.cli import main
from origami_anim.correction import correct
from origami_anim.interpolation import interpolate, schedule
from origami_anim.io.scene_file import SOLVER_SCHEMAS, validate_scene
from origami_anim.model import generators as gen
from origami_anim.model.keyframes import resolve_keyframes
from origami_anim.model.scene import Correction, Effect
from origami_anim.solvers import SOLVERS, catalog, spring_hinge

ROOT = Path(__file__).resolve().parent.parent
VALLEY = """origami-anim: 1
pattern:
  vertices: [[0, 0], [0.5, 0], [1, 0], [1, 1], [0.5, 1], [0, 1]]
  faces: [[0, 1, 4, 5], [1, 2, 3, 4]]
  assignments: {"1-4": V}
animation: {inbetweens: 4}
"""
KEYS = """keyframes:
  - pose: flat
  - fold_angles: {"1-4": 90}
"""


def scene_file(tmp_path, correction: str = "", effects: str = "", name: str = "scene.yaml") -> Path:
    path = tmp_path / name
    path.write_text(VALLEY + correction + effects + KEYS)
    return path


def refused(path, capsys) -> str:
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err


# ------------------------------------------------------------------ defaults and schema
def test_spring_mesh_without_a_solver_runs_the_papers_explicit_solver(tmp_path, capsys):
    path = scene_file(tmp_path, "correction:\n  model: spring-mesh\n  dt: 0.005\n")
    scene = oa.load_scene(path)
    assert (scene.correction.model, scene.correction.solver, scene.correction.dt) == ("spring-mesh", "explicit", 0.005)
    assert main(["validate", str(path)]) == 0
    assert main(["report", str(path), "-o", str(tmp_path)]) == 0
    assert "spring-mesh/explicit" in capsys.readouterr().out


def test_a_setting_of_another_solver_is_refused_where_it_is_written(tmp_path, capsys):
    path = scene_file(tmp_path, "correction:\n  solver: explicit\n  momentum: 0.5\n")
    err = refused(path, capsys)
    assert f"{path}:9:3: correction.momentum: unknown key 'momentum'" in err
    assert "solver spring-hinge/explicit" in err and "momentum is a setting of spring-hinge/projection" in err


def test_a_solver_the_model_does_not_have_is_refused_with_the_ones_it_has(tmp_path, capsys):
    path = scene_file(tmp_path, "correction:\n  model: spring-mesh\n  solver: projection\n")
    err = refused(path, capsys)
    assert f"{path}:9:11: correction.solver: 'projection' is not a solver of model spring-mesh" in err
    assert "explicit, semi-implicit" in err


def test_each_solvers_schema_is_its_dataclass():
    for (model, name), cls in SOLVERS.items():
        schema = SOLVER_SCHEMAS[f"~{model}/{name}"]
        settings = [f.name for f in cls.settings_fields()]
        assert list(schema.model_fields) == ["model", "iterations", "carry", "solver", *settings]
        for f in cls.settings_fields():
            assert schema.model_fields[f.name].default == f.default
    assert "momentum" in SOLVER_SCHEMAS["~spring-hinge/projection"].model_fields
    assert "momentum" not in SOLVER_SCHEMAS["~spring-hinge/explicit"].model_fields


# ------------------------------------------------------------------ what a run would refuse
def test_kinematic_on_420_faces_is_refused_by_validate_and_report(tmp_path, capsys):
    grid = gen.square_grid(21, 20)
    assert grid.n_faces == 420
    text = ("origami-anim: 1\npattern:\n"
            f"  vertices: {np.round(grid.vertices, 12).tolist()}\n"
            f"  faces: {[list(map(int, f)) for f in grid.faces]}\n"
            "animation: {inbetweens: 1}\ncorrection:\n  solver: kinematic\nkeyframes:\n  - pose: flat\n  - pose: flat\n")
    path = tmp_path / "grid.yaml"
    path.write_text(text)
    err = refused(path, capsys)
    assert err.strip() == (f"{path}:7:11: correction.solver: kinematic handles up to 400 faces, this pattern has 420; "
                           "use solver: projection")
    assert main(["report", str(path), "-o", str(tmp_path)]) == 2
    assert "Traceback" not in capsys.readouterr().err
    assert main(["report", str(path), "--solver", "projection", "-o", str(tmp_path)]) == 0


def test_gravity_on_a_solver_without_forces_is_refused_at_the_effects_line(tmp_path, capsys):
    path = scene_file(tmp_path, "correction: {solver: projection}\n", "effects:\n  - gravity: {}\n")
    err = refused(path, capsys)
    assert f"{path}:9:14: effects[0].gravity: gravity is a force: it needs a dynamics solver" in err


def test_explicit_needing_too_many_substeps_is_refused_by_validate(tmp_path, capsys):
    path = scene_file(tmp_path, "correction:\n  solver: explicit\n  stiffness: 1e6\n  dt: 5\n")
    err = refused(path, capsys)
    assert f"{path}:10:7: correction.dt: 5 would need" in err and "semi-implicit, projection or kinematic" in err


def test_explicit_refusing_an_unstable_dt_is_refused_by_validate(tmp_path, capsys):
    path = scene_file(tmp_path, "correction:\n  solver: explicit\n  dt: 0.5\n  stability: refuse\n")
    err = refused(path, capsys)
    assert f"{path}:9:7: correction.dt: 0.5 exceeds the explicit-Euler stability bound" in err
    assert main(["validate", str(scene_file(tmp_path, "correction:\n  solver: explicit\n  dt: 0.5\n", name="s.yaml"))]) == 0


def test_command_line_overrides_are_checked_too(tmp_path, capsys):
    path = scene_file(tmp_path, "", "effects:\n  - gravity: {}\n")
    path.write_text(path.read_text().replace("effects:", "correction: {solver: explicit}\neffects:"))
    assert main(["report", str(path), "--solver", "projection", "-o", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}:9:14: effects[0].gravity: gravity is a force" in err and "command-line overrides" in err


def test_python_settings_are_each_solvers_own():
    c = Correction()
    with pytest.raises(errors.CorrectionError, match="correction.dt: not a setting of solver spring-hinge/projection"):
        c.with_(dt=0.1)
    explicit = c.with_(solver="explicit", dt=0.1)
    assert explicit.method == catalog.HingeExplicit(dt=0.1)
    assert explicit.with_(solver="semi-implicit").dt == 0.1  # shared settings carry over
    assert explicit.with_(model="spring-mesh").method == catalog.MeshExplicit(dt=0.1)
    assert c.with_(model="spring-mesh").solver == "explicit"  # the model's default solver


# ------------------------------------------------------------------ effects
def test_no_effects_runs_exactly_the_bare_kernel_loop():
    scene = gen.miura_scene(2, 2, rhos=(0.3, 1.0), inbetweens=2).with_correction(solver="explicit", carry=False,
                                                                                 iterations=7, dt=0.02)
    keys = resolve_keyframes(scene)
    raw = interpolate(scene, keys)
    result = correct(scene.pattern, raw, schedule(scene, keys), scene.correction)
    state = spring_hinge.DynamicsState(scene.pattern, raw)
    substeps = spring_hinge.check_stability(scene.pattern, 1.0, 1.0, 0.02).substeps
    for _ in range(7 * substeps):
        spring_hinge.explicit_step(state, 1.0, 1.0, 0.02 / substeps, 0.7, None, None)
    assert result.substeps == substeps and np.array_equal(result.corners, state.corners())
    assert scene.correction.method.gravity is None and result.effects == ()


def test_effects_are_assembled_into_the_solver_when_the_scene_is_built():
    scene = gen.miura_scene(2, 2, inbetweens=1).with_correction(solver="semi-implicit")
    falling = replace(scene, effects=(Effect("gravity", {"acceleration": 2.0}),))
    assert np.array_equal(falling.correction.method.gravity, [0.0, 0.0, -2.0])
    assert falling.with_correction(iterations=3).correction.method.gravity is not None  # kept through changes
    assert replace(falling, effects=()).correction.method.gravity is None
    problems = replace(falling, correction=falling.correction.with_(solver="projection")).problems()
    assert [p.field for p in problems] == ["effects[0].gravity"]


# ------------------------------------------------------------------ one hierarchy
def test_every_error_is_an_origami_error_with_its_exit_code():
    from origami_anim.correction import CorrectionError
    from origami_anim.model.pattern import PatternError
    from origami_anim.render.gl import RenderError
    from origami_anim.solvers.kinematic import KinematicError
    from origami_anim.solvers.spring_hinge import DivergenceError, StabilityError

    assert (CorrectionError, PatternError, RenderError, KinematicError, DivergenceError, StabilityError) == (
        errors.CorrectionError, errors.PatternError, errors.RenderError, errors.KinematicError,
        errors.DivergenceError, errors.StabilityError)
    for cls, code in [(errors.SceneError, 2), (PatternError, 2), (CorrectionError, 2), (StabilityError, 2),
                      (KinematicError, 2), (DivergenceError, 3), (RenderError, 4)]:
        assert issubclass(cls, errors.OrigamiError) and cls.exit_code == code
    assert issubclass(KinematicError, ValueError) and issubclass(DivergenceError, FloatingPointError)


def test_the_cli_catches_the_base_class(tmp_path, capsys, monkeypatch):
    class NewKindOfTrouble(errors.NumericalError):
        pass

    def trouble(args):
        raise NewKindOfTrouble("a face folded into nothing")

    monkeypatch.setattr("origami_anim.cli.cmd_report", trouble)
    assert main(["report", str(scene_file(tmp_path))]) == 3
    assert "a face folded into nothing" in capsys.readouterr().err


# ------------------------------------------------------------------ the public API
API_SCRIPT = """
import warnings
import numpy as np
import origami_anim as oa

pattern = oa.CreasePattern([[0, 0], [0.5, 0], [1, 0], [1, 1], [0.5, 1], [0, 1]], [[0, 1, 4, 5], [1, 2, 3, 4]],
                           {(1, 4): "V"})
keys = (oa.KeyframeSpec(name="flat", flat=True), oa.KeyframeSpec(name="folded", fold_angles={"1-4": 90}))
scene = oa.Scene("valley", pattern, keys).with_correction(solver="explicit", dt=0.005, iterations=5)
result = oa.run(scene)
assert result.raw_corners().shape == result.corrected_corners().shape == (62, 8, 3)
assert result.raw_metrics.gap_max.shape == result.corrected_metrics.gap_max.shape == (62,)
assert result.key_frames.tolist() == [0, 61]
petal = oa.load_scene("keyframes/petal_fold.yaml")
again = oa.correct(petal, oa.run(petal).raw)
assert np.array_equal(again.corners, oa.run(petal).corrected_corners())
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    old = oa.CorrectionSettings(model="spring-hinge", solver="explicit", dt=0.005, iterations=5)
assert caught and issubclass(caught[0].category, DeprecationWarning)
assert np.array_equal(oa.run(scene, old).corrected_corners(), result.corrected_corners())
assert callable(oa.render_comparison)
print("api ok")
"""


def test_a_script_using_the_public_api_runs():
    done = subprocess.run([sys.executable, "-c", API_SCRIPT], cwd=ROOT, capture_output=True, text=True,
                          env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "api ok"


@pytest.mark.render
@pytest.mark.slow
def test_render_comparison_from_the_api(tmp_path):
    scene = oa.load_scene(ROOT / "tests" / "data" / "valley.yaml")
    result = oa.run(scene)
    out = tmp_path / "valley.gif"
    oa.render_comparison(scene.pattern, result.raw_corners(), result.corrected_corners(), out, quality="l",
                         format="gif")
    assert out.stat().st_size > 0


def test_deprecated_settings_still_validate_like_the_file():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        s = oa.CorrectionSettings(solver="kinematic")
    assert s.method == catalog.HingeKinematic()
    assert s == validate_scene(ROOT / "keyframes" / "petal_fold.yaml").correction  # the file's settings, as the file has them


def test_the_kinematic_face_limit_is_the_kernels():
    from origami_anim.solvers import kinematic

    assert catalog.KINEMATIC_MAX_FACES == kinematic.MAX_FACES


def test_scenes_with_assembled_solvers_pickle():
    import pickle

    gravity = Effect("gravity", {"acceleration": 9.81})
    scene = replace(oa.load_scene(ROOT / "keyframes" / "petal_fold_paper.yaml"), effects=(gravity,))
    back = pickle.loads(pickle.dumps(scene))
    assert back.correction == scene.correction and np.array_equal(back.correction.method.gravity, [0, 0, -9.81])


def test_a_new_setting_is_one_dataclass_field(monkeypatch):
    from dataclasses import dataclass
    from typing import ClassVar

    from pydantic import ValidationError

    from origami_anim.io.scene_file import _solver_schema
    from origami_anim.solvers.protocol import setting

    @dataclass(frozen=True)
    class Tuned(catalog.HingeProjection):
        name: ClassVar[str] = "tuned"
        sweeps: int = setting(3, "an integer >= 1", ge=1)

    schema = _solver_schema(Tuned)
    assert schema.model_validate({"solver": "tuned", "sweeps": 5}).sweeps == 5
    with pytest.raises(ValidationError, match="greater than or equal to 1"):
        schema.model_validate({"solver": "tuned", "sweeps": 0})
    monkeypatch.setitem(SOLVERS, Tuned.key(), Tuned)
    c = Correction().with_(solver="tuned", sweeps=4)
    assert c.sweeps == 4 and c.as_dict()["sweeps"] == 4 and c.momentum == 0.7


def test_projections_global_step_is_read_and_checked_where_it_is_written(tmp_path, capsys):
    path = scene_file(tmp_path, "correction:\n  solver: projection\n  global_step: Laplacian\n  anderson: 5\n")
    assert main(["validate", str(path)]) == 0
    capsys.readouterr()
    from origami_anim.io.scene_file import load_scene

    assert load_scene(path).correction.global_step == "laplacian"
    path = scene_file(tmp_path, "correction:\n  solver: projection\n  global_step: Gauss-Newton\n")
    assert main(["validate", str(path)]) == 0
    capsys.readouterr()
    assert load_scene(path).correction.global_step == "gauss-newton"
    path = scene_file(tmp_path, "correction:\n  solver: projection\n  global_step: cholesky\n")
    err = refused(path, capsys)
    assert f"{path}:9:16: correction.global_step:" in err and "means | laplacian | gauss-newton" in err
    path = scene_file(tmp_path, "correction:\n  solver: newton\n  global_step: laplacian\n")
    assert "global_step is a setting of spring-hinge/projection" in refused(path, capsys)
