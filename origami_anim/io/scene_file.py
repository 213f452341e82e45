"""Scene files, format version 1 (YAML): load and validate into a `scene.Scene`.

```yaml
origami-anim: 1                    # required: the format version
name: Valley fold                  # optional, default: the file's stem
pattern:                           # inline ...
  vertices: [[0, 0], [0.5, 0], [1, 0], [1, 1], [0.5, 1], [0, 1]]   # 2D, at least 3
  faces: [[0, 1, 4, 5], [1, 2, 3, 4]]  # counter-clockwise convex polygons of vertex indices
  assignments: {"1-4": V}          # optional, by crease "i-j": M, V, F, U, B or C
# pattern: {fold: patterns/bird_base.fold}   # ... or a FOLD 1.x file, relative to this file
# pattern: {svg: crane.svg}       # ... or an SVG crease pattern in Origami Simulator's colours (io/svg.py)
animation:                         # optional, defaults shown
  inbetweens: 60                   # 0..10000 frames between consecutive keys (0: the keys only)
  fps: 30                          # 1..240
  interpolation: slerp             # linear | nlerp | slerp | fold-angles
  easing: linear                   # linear | ease-in | ease-out | ease-in-out: when in-betweens are shown, not their shape
  hold: 0                          # 0..60 seconds every key stays on screen (repeated frames)
correction:                        # optional, defaults shown; checked by the schema of its solver
  model: spring-hinge              # spring-hinge | spring-mesh | none
  solver: projection               # spring-hinge: projection | kinematic | explicit | semi-implicit;
                                   # spring-mesh: explicit | semi-implicit (its default: explicit, the paper's)
  iterations: 10                   # 0..100000 per frame, or {until: <gap > 0>, max: <0..100000>}
  carry: true
  # and the solver's own settings, nothing else (`momentum` under `solver: explicit` is an unknown key):
  # projection:     relaxation: 1.0 (0 < w < 2), momentum: 0.7 (0 <= b < 1, heavy-ball acceleration),
  #                 anderson: 0 (0..20 past steps mixed instead of the heavy ball), global_step: means |
  #                 laplacian (vertex targets: each vertex's copies averaged, or all solved together
  #                 from the faces' rotations, a Laplacian factorised once per pattern: slow long-
  #                 wavelength errors close, at ~4x the time per iteration at 10,000 faces; use with anderson: 5)
  #                 | gauss-newton (the faces' small turns solved with the targets, conjugate gradients on
  #                 the same factor: <= 0.5 % of a gap left after 10 iterations, ~10x the means' time)
  # kinematic:      none
  # explicit:       stiffness: 1.0 (> 0), damping: 1.0 (>= 0), dt: 0.01 (> 0; `1e-3` is a number, as in
  #                 YAML 1.2), rotation_share: 0.7 (0 < s <= 1; spring-hinge only), stability: substep | refuse
  # semi-implicit:  stiffness, damping, dt, rotation_share (spring-hinge only)
effects:                           # optional list; each entry is a one-key mapping {kind: {parameters}}
  - gravity: {sag: 0.005, direction: [0, 0, -1]}   # both optional; sag: the gap it opens, a share of the sheet
                                   # (or acceleration: sheet units per s^2, the older form)
  - contact: {thickness: 0.005}    # > 0, pattern units: frames never cross, layers ~thickness apart
  - pin: {faces: [0]}              # or {vertices: [4]}: those faces stay exactly at their interpolated pose
keyframes:                         # at least 2
  - name: flat                     # optional
    pose: flat                     # every face at its crease-pattern place (stands alone)
  - fold_angles: {"1-4": 90}       # degrees in -180..180, valley positive; "4-1" names the same crease
    root: 0                        # the face kinematics keeps in place, default 0
    interpolation: slerp           # optional, for the segment that starts at this key
    inbetweens: 30                 # optional, likewise
    easing: ease-in-out            # optional, likewise
    hold: 0.5                      # optional: seconds this key is held before its segment starts
    faces:                         # optional explicit poses by face index
      1: {position: [0.75, 0.5, 0], quaternion: [0, 0, 0, 1]}   # scalar-last x, y, z, w; |q| = 1 +- 1e-3
      # 1: {position: [...], axis: [0, 1, 0], angle: 90}       # or axis (nonzero) + angle in degrees
  - pose: folded                   # only with a FOLD pattern: the file's edges_foldAngle (and faceOrders)
    face_orders: [[1, 0, 1]]       # optional, any key: FOLD faceOrders [f, g, s] of its flat stacks (s 1: f above g
                                   # on g's top side, -1 below): the renderer's layer order there, contact's start
solve: rest                        # optional, every key's default for `solve` (default none)
crease_groups:                     # optional: named lists of creases, for fold exceptions
  hinge: ["1-4"]
# driven keys (model/closure.py): the creases a key lists are held, the others solved so it closes
#  - fold_angles: {"1-4": 45}
#    solve: rest                   # rest: solve the unlisted creases | none: they keep their angles
#  - fold: 0.5                     # 0..1 of every crease's target (edges_foldAngle, else M -180, V +180)
#  - fold: {amount: 0.5, except: {"1-4": 0, hinge: 1}}   # creases or groups held at their own 0..1
#  - fold: {amount: 0.5, targets: {"1-4": 90}}          # full folds in degrees (default: the FOLD/SVG file's)
```
A key with an empty value (`fps:`) counts as not given. Numbers and booleans are YAML 1.2's:
`010` is ten, `1:00` and `yes` are text (refused where a number or true/false is asked for). A `.fold` file given instead of a scene
file is read as a scene of two keys, flat and folded (its edges_foldAngle, else +-180 for V/M).

Checks, each reported as `path:line:column: field: message` with every problem found: YAML syntax,
tabs, duplicate keys (yaml_source); unknown keys, wrong types, missing fields and ranges (pydantic
models below, `extra='forbid'`; each solver's `correction:` schema is derived from its dataclass,
`solvers.catalog`); references (vertex and face indices, crease names, root faces); rotations
(quaternion norm, zero axes); the sheet's geometry (pattern_checks); positions, the sheet's size, each effect given once and the memory a run
would take (`over_budget`); and last, what a run would
refuse: the solver's and the effects' `problems()` (kinematic above 400 faces, an explicit dt
needing more than 10,000 sub-steps or refused as unstable, gravity on a solver without forces)
and driven keys that do not close (at the key, or at the crease that conflicts most).
Keys that cannot be folded as written are warnings (`io/key_checks.py`), not errors.
"""
from __future__ import annotations

import difflib
import math
import re
from pathlib import Path
from typing import Annotated, Any, Literal, Union, get_args

from pydantic import (BaseModel, BeforeValidator, ConfigDict, Discriminator, Field, Tag, ValidationError, ValidationInfo,
                      create_model, field_validator, model_validator)

from origami_anim.errors import Problem, SceneError
from origami_anim.heap import release_free_memory
from origami_anim.io.fold_format import FoldImport, read_fold, resolve_fold_path
from origami_anim.model.pattern import ASSIGNMENTS, CreasePattern, PatternError, crease_key, crease_name, face_sides
from origami_anim.io.pattern_checks import MAX_COORDINATE, pattern_problems
from origami_anim.model.scene import (EASINGS, EFFECTS, INTERPOLATIONS, MODELS, AnimationSettings, Correction, Effect, FacePose,
                                      KeyframeSpec, Scene)
from origami_anim.solvers import DEFAULT_SOLVER, SOLVERS as SOLVER_CLASSES, solver_names
from origami_anim.io.yaml_source import YamlDocument, env_megabytes, file_problem, load_yaml

FORMAT_VERSION = 1
QUATERNION_TOLERANCE = 1e-3
MAX_INBETWEENS = 10_000
MAX_HOLD = 60.0
MAX_ITERATIONS = 100_000
MAX_POSITION = 1e3  # sheet sizes a face may be placed from the sheet's centre
LIST_CREASES_UP_TO = 12
MAX_LISTED = 10


# ---------------------------------------------------------------- schema
def _not_bool(value):
    if isinstance(value, bool):
        raise ValueError(f"expected a number, got {str(value).lower()}")
    return value


def _upper(value):
    return value.upper() if isinstance(value, str) else value


def _lower(value):
    return value.lower() if isinstance(value, str) else value


def _number_to_text(value):
    return str(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else value


def _not_text(value):
    if isinstance(value, str):  # pydantic would read "1_0" as 10: a YAML 1.2 number is never quoted or split
        raise ValueError(f"expected a valid integer (a whole number, not text), got {value!r}")
    return value


Float = Annotated[float, BeforeValidator(_not_bool)]
Int = Annotated[int, BeforeValidator(_not_text), BeforeValidator(_not_bool)]
Coordinate = Annotated[Float, Field(ge=-MAX_COORDINATE, le=MAX_COORDINATE)]
Vec3 = tuple[Float, Float, Float]
Point3 = tuple[Coordinate, Coordinate, Coordinate]
Degrees = Annotated[Float, Field(ge=-180, le=180)]
Assignment = Annotated[Literal[ASSIGNMENTS], BeforeValidator(_upper)]
Interpolation = Annotated[Literal[INTERPOLATIONS], BeforeValidator(_lower)]
Inbetweens = Annotated[Int, Field(ge=0, le=MAX_INBETWEENS)]
Easing = Annotated[Literal[EASINGS], BeforeValidator(_lower)]
Hold = Annotated[Float, Field(ge=0, le=MAX_HOLD)]
Name = Annotated[str, BeforeValidator(_number_to_text)]


def _fields_by_key(model) -> dict:
    return {info.alias or name: info for name, info in model.model_fields.items()}


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)

    @model_validator(mode="before")
    @classmethod
    def _empty_means_absent(cls, data):
        if isinstance(data, dict):
            known = _fields_by_key(cls)
            return {k: v for k, v in data.items() if v is not None or k not in known}
        return data


class InlinePattern(_Model):
    vertices: list[tuple[Coordinate, Coordinate]] = Field(
        min_length=3, description="a list of at least 3 [x, y] points, e.g. [[0, 0], [1, 0], [1, 1]]")
    faces: list[Annotated[list[Int], Field(min_length=3)]] = Field(
        min_length=1, description="a list of faces, each a counter-clockwise list of at least 3 vertex indices")
    assignments: dict[Name, Assignment] = Field(
        default_factory=dict, description="a mapping from crease name 'i-j' to one of " + ", ".join(ASSIGNMENTS))


class FoldPattern(_Model):
    fold: Name = Field(description="the path of a FOLD 1.x file, relative to the scene file")

    @model_validator(mode="before")
    @classmethod
    def _not_both(cls, data):
        inline = sorted(set(data) & set(InlinePattern.model_fields)) if isinstance(data, dict) else []
        if inline:
            raise ValueError(f"a pattern is either {{fold: file.fold}} or inline {{vertices, faces, assignments}}, "
                             f"not both: remove fold or {', '.join(inline)}")
        return data


class SvgPattern(_Model):
    svg: Name = Field(description="the path of an SVG crease pattern (Origami Simulator's colours), relative to "
                      "the scene file")


def _pattern_form(value) -> str:
    if isinstance(value, dict) and "svg" in value and "fold" not in value:
        return "~svg"
    return "~fold" if isinstance(value, dict) and "fold" in value else "~inline"


PatternSpec = Annotated[Union[Annotated[InlinePattern, Tag("~inline")], Annotated[FoldPattern, Tag("~fold")],
                              Annotated[SvgPattern, Tag("~svg")]],
                        Discriminator(_pattern_form)]


class AnimationModel(_Model):
    inbetweens: Inbetweens = Field(AnimationSettings.inbetweens,
                                   description=f"in-between frames per segment, 0..{MAX_INBETWEENS}")
    fps: Annotated[Int, Field(ge=1, le=240)] = Field(AnimationSettings.fps, description="frames per second, 1..240")
    interpolation: Interpolation = Field(AnimationSettings.interpolation, description=" | ".join(INTERPOLATIONS))
    easing: Easing = Field(AnimationSettings.easing, description=" | ".join(EASINGS))
    hold: Hold = Field(AnimationSettings.hold, description=f"seconds each key is held, 0..{MAX_HOLD:g}")


class IterationsUntil(_Model):
    until: Annotated[Float, Field(gt=0)] = Field(description="stop once the worst gap is below this, > 0")
    max: Annotated[Int, Field(ge=0, le=MAX_ITERATIONS)] = Field(
        Correction.max_iterations, description=f"the most iterations per frame, 0..{MAX_ITERATIONS}")


Iterations = Annotated[
    Union[Annotated[Annotated[Int, Field(ge=0, le=MAX_ITERATIONS)], Tag("~count")],
          Annotated[IterationsUntil, Tag("~until")]],
    Discriminator(lambda v: "~until" if isinstance(v, dict) else "~count")]


Model = Annotated[Literal[MODELS], BeforeValidator(_lower)]


class CorrectionBase(_Model):
    """What every `correction:` mapping holds: the model, its solver and the iteration loop."""

    model: Model = Field("spring-hinge", description=" | ".join(MODELS))
    iterations: Iterations = Field(Correction.iterations, description=(
        f"an integer 0..{MAX_ITERATIONS} per frame, or {{until: <gap>, max: <count>}}"))
    carry: bool = Field(Correction.carry, description="true or false")


_SETTING_TYPES = {"float": Float, "int": Int, "bool": bool, "str": str}
_BOUNDS = ("gt", "ge", "lt", "le")


def _setting_type(f):
    """The pydantic type of one solver setting, from its dataclass field (see `solvers.protocol.setting`)."""
    constraints = f.metadata["constraints"]
    if "choices" in constraints:
        return Annotated[Literal[tuple(constraints["choices"])], BeforeValidator(_lower)]
    base = _SETTING_TYPES[f.type if isinstance(f.type, str) else f.type.__name__]
    bounds = {k: v for k, v in constraints.items() if k in _BOUNDS}
    return Annotated[base, Field(**bounds)] if bounds else base


def _solver_schema(cls) -> type[CorrectionBase]:
    """The `correction:` schema of one registered solver: the common keys and the solver's own settings."""
    fields = {"model": (Annotated[Literal[(cls.model,)], BeforeValidator(_lower)], Field(cls.model, description=" | ".join(MODELS))),
              "solver": (Annotated[Literal[(cls.name,)], BeforeValidator(_lower)],
                         Field(cls.name, description=" | ".join(solver_names(cls.model))))}
    for f in cls.settings_fields():
        fields[f.name] = (_setting_type(f), Field(f.default, description=f.metadata["description"]))
    name = "".join(part.capitalize() for part in re.split(r"[-/]", cls.label()))
    return create_model(f"{name}Correction", __base__=CorrectionBase, **fields)


class NoCorrection(CorrectionBase):
    """`model: none`: the raw frames as they are; no solver."""

    model: Annotated[Literal["none"], BeforeValidator(_lower)] = Field("none", description=" | ".join(MODELS))


class UnknownSolver(_Model):
    """A model/solver pair no solver is registered for: says which solvers the model has."""

    model_config = ConfigDict(extra="allow", allow_inf_nan=False, frozen=True)
    model: Model = Field("spring-hinge", description=" | ".join(MODELS))
    solver: Any = Field(None, description=" | ".join(solver_names()))

    @field_validator("solver")
    @classmethod
    def _registered(cls, value, info: ValidationInfo):
        model = info.data.get("model")
        if model is not None and (model, value) not in SOLVER_CLASSES:
            raise ValueError(f"{_describe(value)} is not a solver of model {model} "
                             f"(allowed: {', '.join(solver_names(model))})")
        return value


SOLVER_SCHEMAS = {f"~{m}/{s}": _solver_schema(cls) for (m, s), cls in SOLVER_CLASSES.items()}
"""Discriminator tag -> the schema of that solver's `correction:` mapping."""
_SCHEMA_SOLVER = {schema: SOLVER_CLASSES[tag[1:].split("/", 1)[0], tag[1:].split("/", 1)[1]]
                  for tag, schema in SOLVER_SCHEMAS.items()}


def _correction_form(value) -> str:
    """Which schema a `correction:` mapping is checked by: its model and solver (default: by model)."""
    if not isinstance(value, dict):
        return f"~spring-hinge/{DEFAULT_SOLVER['spring-hinge']}"
    model = _lower(value.get("model")) if value.get("model") is not None else "spring-hinge"
    if model == "none":
        return "~none"
    solver = _lower(value.get("solver")) if value.get("solver") is not None else DEFAULT_SOLVER.get(model)
    tag = f"~{model}/{solver}"
    return tag if tag in SOLVER_SCHEMAS else "~unknown"


CorrectionSpec = Annotated[
    Union[tuple(Annotated[schema, Tag(tag)] for tag, schema in SOLVER_SCHEMAS.items())
          + (Annotated[NoCorrection, Tag("~none")], Annotated[UnknownSolver, Tag("~unknown")])],
    Discriminator(_correction_form)]


class GravityModel(_Model):
    sag: Annotated[Float, Field(ge=0, le=0.5)] | None = Field(None, description=(
        "the gap gravity opens at the least-held hinge, as a share of the sheet's size, 0..0.5 (default 0.005)"))
    acceleration: Annotated[Float, Field(ge=0)] | None = Field(None, description=(
        "a number >= 0, sheet units per s^2 (the older form; prefer sag)"))
    direction: Vec3 = Field((0.0, 0.0, -1.0), description="a nonzero direction [x, y, z]")

    @model_validator(mode="after")
    def _one_strength(self):
        if self.sag is not None and self.acceleration is not None:
            raise ValueError("give sag (a share of the sheet's size, e.g. sag: 0.005) or acceleration "
                             "(sheet units per s^2), not both")
        return self


class ContactModel(_Model):
    thickness: Annotated[Float, Field(gt=0)] = Field(description="a length > 0 in the pattern's units, e.g. 0.005")


class PinModel(_Model):
    faces: list[Int] = Field(default_factory=list, description="face indices held at their interpolated pose")
    vertices: list[Int] = Field(default_factory=list, description="vertex indices: every face touching one is held")


class EffectEntry(_Model):
    gravity: GravityModel | None = Field(None, description="gravity: {sag: 0.005, direction: [0, 0, -1]}")
    contact: ContactModel | None = Field(None, description="contact: {thickness: 0.005}")
    pin: PinModel | None = Field(None, description="pin: {faces: [0]} or pin: {vertices: [4]}")

    @field_validator("gravity", mode="before")
    @classmethod
    def _defaults(cls, value):
        return {} if value is None else value

    @model_validator(mode="before")
    @classmethod
    def _empty_means_absent(cls, data):  # overrides the base: here `- gravity:` means its defaults
        if isinstance(data, dict):
            return {k: ({} if v is None else v) for k, v in data.items()}
        return data

    @model_validator(mode="after")
    def _one_kind(self):
        if len(self.model_fields_set) != 1:
            raise ValueError(f"an effect entry names exactly one effect (one of {', '.join(EFFECTS)}), "
                             "e.g. `- gravity: {acceleration: 9.81}`")
        return self


class FacePoseModel(_Model):
    position: Point3 = Field(description="[x, y, z], where the face's centroid goes")
    quaternion: tuple[Float, Float, Float, Float] | None = Field(
        None, description="a unit quaternion [x, y, z, w], scalar last")
    axis: Vec3 | None = Field(None, description="a nonzero rotation axis [x, y, z], with angle")
    angle: Float | None = Field(None, description="degrees about axis")


Fraction = Annotated[Float, Field(ge=0, le=1)]
SOLVE_MODES = ("rest", "none")
Solve = Annotated[Literal[SOLVE_MODES], BeforeValidator(_lower)]


class FoldSchedule(_Model):
    """`fold: {amount: 0.5, except: {"3-7": 0, petal: 1}}`: a fold percentage with exceptions."""

    amount: Fraction = Field(description="the fraction 0..1 of every crease's target angle")
    except_: dict[Name, Fraction] = Field(default_factory=dict, alias="except", description=(
        "fractions 0..1 of particular creases ('i-j') or crease groups (by their name in crease_groups), "
        "held there"))
    targets: dict[Name, Degrees] | None = Field(None, description=(
        "each crease's full fold in degrees, -180..180 (default: the FOLD or SVG file's, else M -180, V +180)"))


FoldSpec = Annotated[Union[Annotated[Fraction, Tag("~amount")], Annotated[FoldSchedule, Tag("~schedule")]],
                     Discriminator(lambda v: "~schedule" if isinstance(v, dict) else "~amount")]


class KeyframeModel(_Model):
    name: Name | None = Field(None, description="a name for the key")
    pose: Annotated[Literal["flat", "folded"], BeforeValidator(_lower)] | None = Field(None, description="flat, or folded (a FOLD pattern's fold angles)")
    fold_angles: dict[Name, Degrees] = Field(
        default_factory=dict, description="degrees in -180..180 (valley positive) by crease name 'i-j'")
    root: Int = Field(0, description="a face index")
    solve: Solve | None = Field(None, description="rest (solve the creases fold_angles does not list so the key "
                                "closes) | none (they keep their previous angles)")
    fold: FoldSpec | None = Field(None, description="a fraction 0..1 of every crease's target angle, or "
                                  "{amount: 0.5, except: {'3-7': 0}}")
    interpolation: Interpolation | None = Field(None, description=" | ".join(INTERPOLATIONS))
    inbetweens: Inbetweens | None = Field(None, description=f"in-between frames after this key, 0..{MAX_INBETWEENS}")
    easing: Easing | None = Field(None, description=" | ".join(EASINGS) + ", for the segment after this key")
    hold: Hold | None = Field(None, description=f"seconds this key is held, 0..{MAX_HOLD:g}")
    faces: dict[Int, FacePoseModel] = Field(
        default_factory=dict, description="face index -> {position, quaternion} or {position, axis, angle}")
    face_orders: list[Any] | None = Field(None, description=(
        "FOLD faceOrders of this key's flat stacks: [[f, g, s], ...], s = 1 f above g (on g's top side), "
        "-1 below, 0 unknown"))


class SceneModel(_Model):
    version: Int = Field(alias="origami-anim", description=f"the format version, `origami-anim: {FORMAT_VERSION}`")
    name: Name | None = Field(None, description="a name for the scene")
    pattern: PatternSpec = Field(description="{vertices, faces, assignments} or {fold: file.fold}")
    animation: AnimationModel = Field(AnimationModel(), description="{inbetweens, fps, interpolation, easing, hold}")
    correction: CorrectionSpec = Field(default_factory=lambda: SOLVER_SCHEMAS[_correction_form({})](), description=(
        "{model, solver, iterations, carry, and the solver's own settings}"))
    effects: list[EffectEntry] = Field(default_factory=list, description="a list like [{gravity: {}}]")
    solve: Solve | None = Field(None, description="rest | none: every key's default for solve")
    crease_groups: dict[Name, list[Name]] = Field(default_factory=dict, description=(
        "named lists of creases ('i-j') for fold: {except: {group: fraction}}"))
    keyframes: list[KeyframeModel] = Field(min_length=2, description="a list of at least 2 keyframes")

    @field_validator("version")
    @classmethod
    def _known_version(cls, value):
        if value != FORMAT_VERSION:
            raise ValueError(f"unsupported format version {value}; this origami-anim reads "
                             f"`origami-anim: {FORMAT_VERSION}`")
        return value


_TAGGED = {"~inline": InlinePattern, "~fold": FoldPattern, "~svg": SvgPattern, "~until": IterationsUntil,
           "~count": None, "~amount": None, "~schedule": FoldSchedule, **SOLVER_SCHEMAS, "~none": NoCorrection,
           "~unknown": UnknownSolver}


# ------------------------------------------------------- public functions
def load_scene(path, adjust=None) -> Scene:
    """Read a scene file (or a FOLD file) into a Scene; raises SceneError listing every problem."""
    return validate_scene(path, adjust)


def validate_scene(path, adjust=None) -> Scene:
    """Check everything a run would use and return the Scene; raises SceneError with all problems.

    `adjust` (Scene -> Scene, e.g. command-line overrides) is applied before the checks of what a
    run would refuse, which are located in the file all the same."""
    if str(path).lower().endswith(".fold"):
        scene = _scene_from_fold(Path(path))
    elif str(path).lower().endswith(".svg"):
        from origami_anim.io.svg import scene_from_svg

        scene = scene_from_svg(Path(path))
    if str(path).lower().endswith((".fold", ".svg")):
        scene = adjust(scene) if adjust else scene
        problems = [Problem(str(path), None, None, p.field, p.message) for p in scene.problems()]
        if problems:
            raise SceneError(problems)
        return scene
    written = _written(Path(path))
    doc = load_yaml(path)
    if written is not None:  # what scene_inputs would read the file again for (a large scene: seconds, and its memory)
        _INPUTS.clear()
        _INPUTS[written] = _inputs_of(Path(path), doc.data)
    model = _validate_schema(doc)
    scene = _SceneBuilder(doc, model, Path(path)).build(adjust)
    if doc.text is not None and len(doc.text) >= RELEASE_FROM:
        del doc, model
        release_free_memory()  # the parsed data's pages (~20 MB at 10,000 faces), before the run needs them
    return scene


RELEASE_FROM = 1 << 20
"""Scene texts from this many characters up give their parse's freed pages back once read."""


def scene_inputs(path) -> list[Path]:
    """The files a run of this scene reads: the scene file and, if it names one, its FOLD file."""
    path = Path(path)
    if str(path).lower().endswith(".fold"):
        return [path]
    written = _written(path)
    if written is None or written not in _INPUTS:
        inputs = _read_inputs(path)
        if written is None:
            return inputs
        _INPUTS.clear()  # one file's answer: a command asks about its scene several times
        _INPUTS[written] = inputs
    return list(_INPUTS[written])


_INPUTS: dict = {}
"""scene_inputs' last answer, by the file's path, modification time and size: a command checks
its outputs against its inputs more than once, and a large scene file takes seconds to read."""


def _written(path: Path):
    """The file's path, modification time and size (what scene_inputs keeps its answer by), None if unreadable."""
    try:
        stat = path.stat()
        return str(path.resolve()), stat.st_mtime_ns, stat.st_size
    except OSError:
        return None


def _read_inputs(path: Path) -> list[Path]:
    try:
        data = load_yaml(path).data
    except SceneError:
        return [path]
    return _inputs_of(path, data)


def _inputs_of(path: Path, data) -> list[Path]:
    inputs = [path]
    pattern = data.get("pattern") if isinstance(data, dict) else None
    for key in ("fold", "svg"):
        if isinstance(pattern, dict) and isinstance(pattern.get(key), (str, int, float)):
            inputs.append(resolve_fold_path(path, str(pattern[key])))
    return inputs


def scene_warnings(path, scene: Scene, keys=None) -> list[Problem]:
    """Warnings about keys that cannot be folded as written, located in the scene file."""
    from origami_anim.io.key_checks import key_warnings

    warnings = key_warnings(scene, None, keys)
    if not warnings or str(path).lower().endswith(".fold"):
        return warnings  # nothing to locate: the scene file need not be read again
    try:
        doc = load_yaml(path)
    except SceneError:
        return warnings
    return key_warnings(scene, doc, keys)


# ----------------------------------------------------------------- schema
def _validate_schema(doc: YamlDocument) -> SceneModel:
    if not isinstance(doc.data, dict):
        raise SceneError([doc.problem((), f"a scene file is a YAML mapping that starts with "
                                      f"`origami-anim: {FORMAT_VERSION}`; this file holds {_describe(doc.data)}")])
    try:
        return SceneModel.model_validate(doc.data)
    except ValidationError as e:
        raise SceneError([_schema_problem(doc, err) for err in e.errors(include_url=False)]) from None


def _schema_problem(doc: YamlDocument, err: dict) -> Problem:
    raw = tuple(err["loc"])
    is_key = bool(raw) and raw[-1] == "[key]"
    loc = tuple(p for p in raw if p != "[key]" and not (isinstance(p, str) and p.startswith("~")))
    kind = err["type"]
    model, info = _walk(raw[:-1] if kind == "extra_forbidden" else raw)
    name = loc[-1] if loc else ""
    allowed = f" (allowed: {info.description})" if info is not None and info.description else ""
    if kind == "missing" and isinstance(name, int):
        return doc.problem(loc[:-1], f"too few items: item {name} is missing{allowed}")
    if kind == "missing":
        present = _key_present(doc, loc)
        what = f"key {name!r} has no value" if present else f"required key {name!r} is missing"
        return doc.problem(loc, what + allowed, key=True)
    if kind == "extra_forbidden":
        return doc.problem(loc, _unknown_key(model, name), key=True)
    if kind == "invalid_key":
        return doc.problem(loc, f"keys must be names, got {_describe(name)}", key=True)
    if kind == "value_error":  # our own validators: the message is complete
        return doc.problem(loc, _what(err), key=is_key)
    if kind in ("too_short", "too_long"):
        ctx = err.get("ctx", {})
        bound = f"at least {ctx.get('min_length')}" if kind == "too_short" else f"at most {ctx.get('max_length')}"
        limit = ctx.get("min_length") if kind == "too_short" else ctx.get("max_length")
        noun = "item" if limit == 1 else "items"
        return doc.problem(loc, f"needs {bound} {noun}, got {ctx.get('actual_length')}{allowed}")
    what, got = _what(err), _describe(err.get("input"))
    got = f" ({got})" if ", got " in what else f", got {got}"
    return doc.problem(loc, f"{what}{got}{allowed}", key=is_key)


def _key_present(doc: YamlDocument, loc) -> bool:
    return tuple(str(p) for p in loc) in doc.keys


def _what(err: dict) -> str:
    kind, msg = err["type"], err["msg"]
    if kind in ("model_type", "model_attributes_type", "dict_type"):
        return "expected a mapping"
    if kind in ("list_type", "tuple_type"):
        return "expected a list"
    for prefix in ("Value error, ", "Assertion failed, "):
        if msg.startswith(prefix):
            msg = msg[len(prefix):]
    return msg[0].lower() + msg[1:] if msg else kind


def _unknown_key(model, name) -> str:
    fields = _fields_by_key(model) if model is not None else {}
    if model is EffectEntry:
        return f"unknown effect {name!r}; allowed: {', '.join(EFFECTS)}"
    close = difflib.get_close_matches(str(name), list(fields), n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    solver = _SCHEMA_SOLVER.get(model)
    if solver is None:
        return f"unknown key {name!r}{hint} (allowed keys: {', '.join(fields)})"
    owners = [f"{m}/{s}" for (m, s), cls in SOLVER_CLASSES.items() if name in {f.name for f in cls.settings_fields()}]
    elsewhere = f"; {name} is a setting of {', '.join(owners)}" if owners else ""
    return f"unknown key {name!r}{hint} (allowed keys for solver {solver.label()}: {', '.join(fields)}){elsewhere}"


def _walk(loc):
    """The model a pydantic error location ends in, and the last named field on the way."""
    model, info = SceneModel, None
    for part in loc:
        if isinstance(part, str) and part.startswith("~"):
            model = _TAGGED.get(part)
            continue
        fields = _fields_by_key(model) if model is not None else {}
        if isinstance(part, str) and part in fields:
            info = fields[part]
            model = _first_model(info.annotation)
    return model, info


def _first_model(annotation):
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in get_args(annotation):
        found = _first_model(arg)
        if found is not None:
            return found
    return None


def _describe(value: Any) -> str:
    if value is None:
        return "nothing (an empty value)"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, (list, tuple)):
        return f"a list of {len(value)} item{'s' if len(value) != 1 else ''}"
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


# -------------------------------------------------------------- semantics
class _SceneBuilder:
    """Checks references, rotations and geometry of a schema-valid scene, then builds it."""

    def __init__(self, doc: YamlDocument, model: SceneModel, path: Path):
        self.doc, self.model, self.path = doc, model, path
        self.problems: list[Problem] = []
        self.fold: FoldImport | None = None

    def report(self, loc, message: str, *, key: bool = False) -> None:
        self.problems.append(self.doc.problem(loc, message, key=key))

    def build(self, adjust=None) -> Scene:
        pattern = self.pattern()
        self.groups = self.crease_groups(pattern)
        keyframes = tuple(self.keyframe(i, k, pattern) for i, k in enumerate(self.model.keyframes))
        effects = tuple(self.effect(i, e) for i, e in enumerate(self.model.effects))
        self.check_repeated_effects()
        if self.problems:
            raise SceneError(self.problems)
        scene = Scene(name=self.model.name or self.path.stem, pattern=pattern, keyframes=keyframes,
                      animation=AnimationSettings(**self.model.animation.model_dump()),
                      correction=self.correction(), effects=effects, source=self.path)
        self.check_driven_keys(scene)
        adjusted = adjust(scene) if adjust else scene
        # What a run would refuse (the solver's limits, an effect it cannot take), at its line.
        note = " (with the command-line overrides)" if adjusted.correction != scene.correction else ""
        problems = [self.doc.problem(p.loc, p.message + note) for p in adjusted.problems()]
        if problems:
            raise SceneError(problems)
        over = over_budget(adjusted)
        if over:
            loc = ("animation", "inbetweens") if "inbetweens" in self.model.animation.model_fields_set else ("animation",)
            if "animation" not in self.model.model_fields_set:
                loc = ("keyframes",)
            raise SceneError([self.doc.problem(loc, over)])
        return adjusted

    # ---------------------------------------------------------- pattern
    def pattern(self) -> CreasePattern | None:
        spec = self.model.pattern
        name = self.model.name or self.path.stem
        if isinstance(spec, SvgPattern):
            pattern = self.svg_pattern(spec)
            locate = self.fold.problem if self.fold else None
        elif isinstance(spec, FoldPattern):
            pattern = self.fold_pattern(spec)
            locate = self.fold.problem if self.fold else None
        else:
            pattern = self.inline_pattern(spec, name)
            locate = self.inline_problem
        if pattern is not None:
            self.problems += [locate(f, m) for f, m in pattern_problems(pattern)]
        return pattern

    def inline_problem(self, field: str, message: str) -> Problem:
        return self.doc.problem(("pattern",) + _parse_field(field), message)

    def fold_pattern(self, spec: FoldPattern) -> CreasePattern | None:
        return self.external_pattern("fold", "FOLD", spec.fold, lambda path: read_fold(path, check_geometry=False))

    def svg_pattern(self, spec: SvgPattern) -> CreasePattern | None:
        from origami_anim.io.svg import read_svg

        return self.external_pattern("svg", "SVG", spec.svg, read_svg)

    def external_pattern(self, field: str, kind: str, written_path: str, read) -> CreasePattern | None:
        """A crease pattern read from a FOLD or SVG file beside the scene; kept as self.fold, whose
        fold_angles `pose: folded` takes. A file that cannot be used is reported at `pattern.<field>`."""
        path = resolve_fold_path(self.path, written_path)
        what = file_problem(path)
        if what:
            relative = " (the path is relative to the folder of the scene file)"
            if what == "file not found":
                self.report(("pattern", field), f"{kind} file not found: {path}{relative}")
            elif what.startswith("is a directory"):
                self.report(("pattern", field), f"is a folder, not a {kind} file: {path}{relative}")
            else:
                self.report(("pattern", field), f"the {kind} file {path} {what}")
            return None
        try:
            self.fold = read(path)
        except SceneError as e:
            self.problems += e.problems
            self.report(("pattern", field), f"the {kind} file {path} cannot be used as it is (its problems are "
                        "listed with its own name)")
            return None
        return self.fold.pattern

    def inline_pattern(self, spec: InlinePattern, name: str) -> CreasePattern | None:
        n = len(spec.vertices)
        found = []
        for k, face in enumerate(spec.faces):
            found += [self.doc.problem(("pattern", "faces", k, m), f"vertex {v} does not exist (vertices are "
                                       f"0..{n - 1})") for m, v in enumerate(face) if not 0 <= v < n]
            if len(set(face)) != len(face):
                twice = next(v for v in face if face.count(v) > 1)
                found.append(self.doc.problem(("pattern", "faces", k), f"face {face} lists vertex {twice} twice"))
            if len(found) > MAX_LISTED:
                found[MAX_LISTED:] = [Problem(self.doc.path, None, None, "pattern.faces",
                                              "... and more faces with problems like these")]
                break
        if found:
            self.problems += found
            return None
        assignments = self.assignments(spec)
        try:
            return CreasePattern(spec.vertices, spec.faces, assignments, name=name)
        except PatternError as e:
            self.problems.append(self.inline_problem(e.field, e.message))
            return None

    def assignments(self, spec: InlinePattern) -> dict:
        sides = face_sides(spec.faces)
        out: dict = {}
        for name, value in spec.assignments.items():
            loc = ("pattern", "assignments", name)
            key = _parse_crease(name)
            if key is None:
                self.report(loc, f"{name!r} is not a crease name; creases are named 'i-j' by their two "
                            "vertex indices, e.g. '1-4'", key=True)
            elif key not in sides:
                self.report(loc, f"{crease_name(*key)} is not a side of any face, so it cannot be assigned", key=True)
            elif key in out:
                self.report(loc, f"{name!r} names crease {crease_name(*key)} a second time", key=True)
            else:
                out[key] = value
        return out

    # -------------------------------------------------------- keyframes
    def keyframe(self, i: int, k: KeyframeModel, pattern: CreasePattern | None) -> KeyframeSpec | None:
        loc = ("keyframes", i)
        if k.pose and (k.fold_angles or k.faces):
            self.report(loc + ("pose",), f"`pose: {k.pose}` stands alone: give either pose or "
                        "fold_angles/faces in one key", key=True)
        angles = self.folded_angles(loc) if k.pose == "folded" else {}
        angles.update(self.fold_angles(loc, k.fold_angles, pattern))
        if pattern is not None and not 0 <= k.root < pattern.n_faces:
            self.report(loc + ("root",), f"root face {k.root} does not exist (faces are 0..{pattern.n_faces - 1})")
        faces = {}
        for face, pose in k.faces.items():
            where = loc + ("faces", face)
            if pattern is not None and not 0 <= face < pattern.n_faces:
                self.report(where, f"face {face} does not exist (faces are 0..{pattern.n_faces - 1})", key=True)
            faces[face] = self.face_pose(where, pose)
            if pattern is not None:
                self.check_position(where + ("position",), pose.position, pattern)
        return KeyframeSpec(name=k.name or "", fold_angles=angles, faces=faces, flat=k.pose == "flat",
                            root=k.root, interpolation=k.interpolation, inbetweens=k.inbetweens,
                            easing=k.easing, hold=k.hold, face_orders=self.face_orders(loc, k, pattern),
                            **self.driven_fields(loc, k, pattern))

    def face_orders(self, loc, k: KeyframeModel, pattern: CreasePattern | None) -> tuple:
        """The key's `face_orders` (each bad triple at its line); `pose: folded` takes the FOLD file's."""
        from origami_anim.io.face_orders import face_order_problems

        if k.face_orders is None:
            stated = getattr(self.fold, "face_orders", ()) if k.pose == "folded" else ()  # an SVG states none
            return tuple(stated)
        if pattern is None:
            return ()
        orders, problems = face_order_problems(k.face_orders, pattern.n_faces)
        for tail, message in problems:
            self.report(loc + ("face_orders",) + tail, message)
        return () if orders is None else tuple(map(tuple, orders.tolist()))

    # ---------------------------------------------------- driven keys
    def driven_fields(self, loc, k: KeyframeModel, pattern: CreasePattern | None) -> dict:
        """`solve` (the key's, else the scene's default for keys of fold angles) and a fold percentage's fields."""
        solve = k.solve or (self.model.solve if not (k.pose or k.faces) else None) or "none"
        driven = solve == "rest" or k.fold is not None
        if driven and (k.pose or k.faces):
            what = f"pose: {k.pose}" if k.pose else "faces"
            field = "fold" if k.fold is not None else "solve"
            self.report(loc + (field if k.fold is not None or k.solve else "pose",),
                        f"a driven key ({field}) is solved from fold angles; it cannot also give {what}", key=True)
        if k.fold is None:
            return {"solve": solve}
        schedule = k.fold if isinstance(k.fold, FoldSchedule) else FoldSchedule(amount=k.fold)
        targets = dict(self.fold.fold_angles) if self.fold is not None and self.fold.fold_angles else None
        if schedule.targets is not None:
            written = self.fold_angles(loc + ("fold", "targets"), schedule.targets, pattern, field=None)
            targets = {**(targets or {}), **written}
        return {"solve": "rest", "fold": schedule.amount, "fold_targets": targets,
                "fold_except": self.fold_exceptions(loc + ("fold", "except"), schedule.except_, pattern)}

    def fold_exceptions(self, loc, given: dict, pattern: CreasePattern | None) -> dict:
        """Exceptions by crease name, crease groups expanded; a crease named itself wins over its group."""
        out: dict = {}
        for name, amount in given.items():
            if name in self.groups:
                out.update(dict.fromkeys(self.groups[name], amount))
        for name, amount in given.items():
            if name in self.groups:
                continue
            if _parse_crease(name) is None and self.groups:
                self.report(loc + (name,), f"{name!r} is neither a crease name 'i-j' nor a crease group (groups: "
                            f"{', '.join(self.groups)})", key=True)
                continue
            crease = self.crease(loc + (name,), name, pattern)
            if crease is not None:
                out[crease] = amount
        return out

    def crease_groups(self, pattern: CreasePattern | None) -> dict:
        groups = {}
        for name, creases in self.model.crease_groups.items():
            found = [self.crease(("crease_groups", name, m), c, pattern) for m, c in enumerate(creases)]
            groups[name] = [c for c in dict.fromkeys(found) if c is not None]
        return groups

    def check_driven_keys(self, scene: Scene) -> None:
        """A driven key that does not close is refused here, at its line, as a run would refuse it."""
        if not any(k.driven for k in scene.keyframes):
            return
        from origami_anim.model.keyframes import KeyClosureError, resolve_keyframes

        try:
            resolve_keyframes(scene)
        except KeyClosureError as e:
            given = self.model.keyframes[e.index]
            field = "fold_angles" if given.fold_angles else "fold" if given.fold is not None else "solve"
            where = ("keyframes", e.index) + ((field,) if field in given.model_fields_set else ())
            written = [n for n in given.fold_angles if _parse_crease(n) and crease_name(*_parse_crease(n)) == e.error.crease]
            where += tuple(written[:1]) if field == "fold_angles" else ()
            raise SceneError([self.doc.problem(where, str(e.error), key=True)]) from None

    def folded_angles(self, loc) -> dict:
        if self.fold is None:
            if isinstance(self.model.pattern, InlinePattern):
                self.report(loc + ("pose",), "`pose: folded` takes the fold angles of a FOLD pattern "
                            "(pattern: {fold: file.fold}); with an inline pattern give fold_angles")
            return {}
        if not self.fold.fold_angles:
            self.report(loc + ("pose",), f"`pose: folded`: the FOLD file {self.fold.path} has no "
                        "edges_foldAngle values; give fold_angles instead")
        return dict(self.fold.fold_angles)

    def fold_angles(self, loc, given: dict, pattern: CreasePattern | None, field: str | None = "fold_angles") -> dict:
        out: dict = {}
        for name, degrees in given.items():
            where = loc + ((field,) if field else ()) + (name,)
            canonical = self.crease(where, name, pattern)
            if canonical is None:
                continue
            if canonical in out:
                self.report(where, f"{name!r} names crease {canonical} a second time", key=True)
            out[canonical] = float(degrees)
        return out

    def crease(self, where, name, pattern: CreasePattern | None) -> str | None:
        """The canonical name of crease `name`, or None after reporting why it is none."""
        key = _parse_crease(name)
        if key is None:
            self.report(where, f"{name!r} is not a crease name; creases are named 'i-j' by their two "
                        f"vertex indices{_crease_example(pattern)}", key=True)
            return None
        canonical = crease_name(*key)
        if pattern is not None and canonical not in pattern.crease_index:
            self.report(where, _not_a_crease(canonical, key, pattern), key=True)
            return None
        return canonical

    def face_pose(self, where, pose: FacePoseModel) -> FacePose:
        q = (0.0, 0.0, 0.0, 1.0)
        if pose.quaternion is not None and (pose.axis is not None or pose.angle is not None):
            self.report(where, "give either quaternion or axis + angle, not both", key=True)
        elif pose.quaternion is not None:
            q = self.unit_quaternion(where + ("quaternion",), pose.quaternion)
        elif pose.axis is not None or pose.angle is not None:
            q = self.axis_angle(where, pose)
        else:
            self.report(where, "a face pose needs a rotation: quaternion: [x, y, z, w], or axis: [x, y, z] "
                        "with angle: degrees", key=True)
        return FacePose(quaternion=q, position=tuple(float(x) for x in pose.position))

    def check_position(self, where, position, pattern: CreasePattern) -> None:
        centre = 0.5 * (pattern.vertices.min(axis=0) + pattern.vertices.max(axis=0))
        offset = math.hypot(position[0] - centre[0], position[1] - centre[1], position[2])
        if offset > MAX_POSITION * pattern.sheet_size:
            self.report(where, f"position {list(position)} is {offset / pattern.sheet_size:.3g} sheet sizes from the "
                        f"sheet's centre; at most {MAX_POSITION:g} can be computed with (the sheet is "
                        f"{pattern.sheet_size:.3g} across)")

    def unit_quaternion(self, where, q) -> tuple:
        norm = math.hypot(*q)
        if norm < 1e-12:
            self.report(where, f"quaternion {list(q)} has norm 0 and is no rotation; give a unit quaternion "
                        "[x, y, z, w] (scalar last), e.g. [0, 0, 0, 1] for no turn")
            return (0.0, 0.0, 0.0, 1.0)
        if abs(norm - 1) > QUATERNION_TOLERANCE:
            self.report(where, f"quaternion {list(q)} has norm {norm:.6g}; a rotation quaternion has norm 1 "
                        f"(within {QUATERNION_TOLERANCE:g}), scalar last [x, y, z, w]")
        return tuple(x / norm for x in q)

    def axis_angle(self, where, pose: FacePoseModel) -> tuple:
        if pose.axis is None or pose.angle is None:
            missing = "axis: [x, y, z]" if pose.axis is None else "angle: degrees"
            self.report(where, f"axis and angle go together: add {missing}", key=True)
            return (0.0, 0.0, 0.0, 1.0)
        length = math.hypot(*pose.axis)
        if length < 1e-12:
            self.report(where + ("axis",), f"axis {list(pose.axis)} has length 0; give a nonzero rotation "
                        "axis [x, y, z]")
            return (0.0, 0.0, 0.0, 1.0)
        half = math.radians(pose.angle) / 2
        s = math.sin(half) / length
        return (pose.axis[0] * s, pose.axis[1] * s, pose.axis[2] * s, math.cos(half))

    # ---------------------------------------------------------- settings
    def correction(self) -> Correction:
        c = self.model.correction.model_dump(exclude={"iterations"})
        iterations = self.model.correction.iterations
        if isinstance(iterations, IterationsUntil):
            c.update(iterations=iterations.max, until_gap=iterations.until, max_iterations=iterations.max)
        else:
            c.update(iterations=iterations)
        return Correction.from_flat(**c)

    def check_repeated_effects(self) -> None:
        """Each effect kind once: a second entry would not apply, yet the report would list it as run."""
        first: dict = {}
        for i, entry in enumerate(self.model.effects):
            for kind in sorted(entry.model_fields_set):
                if kind in first:
                    self.report(("effects", i, kind), f"a second {kind} effect (the first is effects[{first[kind]}]); "
                                "each effect is given once: merge the two into one entry", key=True)
                else:
                    first[kind] = i

    def effect(self, i: int, entry: EffectEntry) -> Effect | None:
        if entry.gravity is not None:
            g = entry.gravity
            length = math.hypot(*g.direction)
            if length < 1e-12:
                self.report(("effects", i, "gravity", "direction"), f"direction {list(g.direction)} has length 0; "
                            "give a nonzero direction [x, y, z], e.g. [0, 0, -1]")
                return None
            unit = tuple(x / length for x in g.direction)
            if g.acceleration is not None:
                return Effect("gravity", {"acceleration": g.acceleration, "direction": unit,
                                          "vector": tuple(g.acceleration * x for x in unit)})
            from origami_anim.effects.gravity import DEFAULT_SAG

            return Effect("gravity", {"sag": DEFAULT_SAG if g.sag is None else g.sag, "direction": unit})
        if entry.contact is not None:
            return Effect("contact", {"thickness": entry.contact.thickness})
        if entry.pin is not None:
            params = {name: tuple(getattr(entry.pin, name)) for name in ("faces", "vertices")
                      if getattr(entry.pin, name)}
            return Effect("pin", params)
        return None


_CREASE = re.compile(r"\s*(\d{1,18})\s*-\s*(\d{1,18})\s*")  # longer indices name no vertex of any sheet


def _parse_crease(name) -> tuple[int, int] | None:
    match = _CREASE.fullmatch(str(name))
    if not match:
        return None
    i, j = int(match.group(1)), int(match.group(2))
    return None if i == j else crease_key(i, j)


def _crease_example(pattern: CreasePattern | None) -> str:
    return f", e.g. '{pattern.crease_names[0]}'" if pattern is not None and pattern.n_creases else ", e.g. '1-4'"


def _not_a_crease(name: str, key: tuple[int, int], pattern: CreasePattern) -> str:
    if max(key) >= pattern.n_vertices:
        why = f"vertex {max(key)} does not exist (vertices are 0..{pattern.n_vertices - 1})"
    elif any((pattern.boundary_edges == key).all(axis=1)):
        why = "it is a boundary edge (a side of one face only), which does not fold"
    else:
        why = "no two faces share the side " + name
    if pattern.n_creases == 0:
        return f"{name} is not a crease: {why}; this pattern has no creases"
    if pattern.n_creases <= LIST_CREASES_UP_TO:
        return f"{name} is not a crease: {why} (creases: {', '.join(pattern.crease_names)})"
    return (f"{name} is not a crease: {why} (the pattern has {pattern.n_creases} creases, named 'i-j' by "
            f"vertex indices with i < j, e.g. {pattern.crease_names[0]})")


_FIELD_PART = re.compile(r"([^.\[\]]+)|\[([^\]]*)\]")


def _parse_field(field: str) -> tuple:
    """`faces[3]` -> ("faces", 3); `assignments[1-4]` -> ("assignments", "1-4")."""
    parts = []
    for name, index in _FIELD_PART.findall(field):
        value = name or index
        parts.append(int(value) if value.isdigit() else value)
    return tuple(parts)


# --------------------------------------------------------------- budget
BYTES_PER_FRAME = 20_000
BYTES_PER_FRAME_ITEM = 600
"""Memory a run and its report hold per frame, and per frame and face or crease: poses, corners,
metrics, fold angles, the report's lists. Measured (peak Python allocation, its growth with the
frame count): the Petal fold (16 faces, 20 creases) 35 KB a frame, a 30 x 30 grid (900 faces,
1740 creases) 1.25 MB a frame; tests/test_stress.py checks the estimate is not below either.
Since frames are corrected and measured in chunks (pipeline.py) a run keeps poses and metrics,
not corners: the grid's growth fell to 0.82 MB a frame (304 bytes per face or crease), so the
estimate is above what streaming needs; it is kept for the render, which still holds its two
sequences' corner arrays whole (about 700 bytes per face or crease a frame at 10,000 faces)."""
MEMORY_BUDGET_MB = 4000.0
BUDGET_VARIABLE = "ORIGAMI_ANIM_MEMORY_MB"


def memory_budget() -> float:
    """Bytes a run may be estimated to hold: 4000 MB, or ORIGAMI_ANIM_MEMORY_MB."""
    return env_megabytes(BUDGET_VARIABLE, MEMORY_BUDGET_MB)


def estimated_bytes(scene: Scene) -> float:
    items = scene.pattern.n_faces + scene.pattern.n_creases
    return float(scene.n_frames) * (BYTES_PER_FRAME + items * BYTES_PER_FRAME_ITEM)


def over_budget(scene: Scene) -> str | None:
    """Why the scene is too big to run (frames x faces, and the memory that takes), or None."""
    need, budget = estimated_bytes(scene), memory_budget()
    if need <= budget:
        return None
    return (f"this scene makes {scene.n_frames:,} frames of {scene.pattern.n_faces:,} faces "
            f"({scene.n_frames * scene.pattern.n_faces:,} face-frames), about {need / 1e6:,.0f} MB in memory, over "
            f"the {budget / 1e6:,.0f} MB budget: use fewer in-betweens, keys or faces, or raise the budget with "
            f"{BUDGET_VARIABLE}={math.ceil(need / 1e6)}")


# ------------------------------------------------------------ FOLD scene
def _scene_from_fold(path: Path) -> Scene:
    """A FOLD file as a scene: flat, then folded to its fold angles (or +-180 for V/M creases).
    A 3D folded form is unfolded into its crease pattern and animated from flat to its shape."""
    from origami_anim.io.folded_form import fold_file_is_folded_form, scene_from_folded_form

    if fold_file_is_folded_form(path):
        return scene_from_folded_form(path)
    fold = read_fold(path)
    angles = dict(fold.fold_angles)
    if not angles:
        signs = {"V": 180.0, "M": -180.0}
        angles = {n: signs[a] for n, a in fold.assignments.items() if a in signs and n in fold.pattern.crease_index}
    if not angles:
        raise SceneError([Problem(str(path), None, None, "", "nothing to fold: the FOLD file has no "
                                  "edges_foldAngle and no M or V creases; write a scene file with keyframes")])
    keys = (KeyframeSpec(name="flat", flat=True), KeyframeSpec(name="folded", fold_angles=angles,
                                                                face_orders=fold.face_orders))
    scene = Scene(name=path.stem, pattern=fold.pattern, keyframes=keys, source=path)
    over = over_budget(scene)
    if over:
        raise SceneError([Problem(str(path), None, None, "", over)])
    return scene
