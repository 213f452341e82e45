"""Every error the tool raises on purpose, as one hierarchy, and the located `Problem`.

    OrigamiError                      the base: the CLI catches it, so none can escape as a traceback
      BadInput          exit 2       something the person gave cannot be used
        SceneError                   a scene or FOLD file: one located `Problem` per line
        PatternError                 a crease pattern that cannot be built (ValueError)
        CorrectionError              correction settings that cannot run (ValueError)
          StabilityError             an explicit dt beyond the stability bound, or needing too many sub-steps
          KinematicError             a pattern too large for the kinematic solver
      NumericalError    exit 3       the numbers went wrong: NaN/Inf, a blow-up (FloatingPointError)
        DivergenceError
        ConvergenceError             an exact solver left a frame's gap above its tolerance
      EnvironmentProblem exit 4      the machine cannot do it (no GL context, no ffmpeg, ...)
        RenderError

Loaders collect every `Problem` they find and raise one `SceneError` holding all of them; the
CLI prints `str(error)` to stderr and exits with the error's `exit_code`. Settings checks (a
solver's or an effect's `problems()`) return `SettingProblem`s, which a loader locates in its file
and a run raises as the problem's `error` class.
"""
from __future__ import annotations

import sys
import warnings
from dataclasses import dataclass
from typing import Iterable


class OrigamiError(Exception):
    """Base of every error the tool raises on purpose; `exit_code` is what the CLI exits with."""

    exit_code = 1


class BadInput(OrigamiError):
    """Input a person can fix: a file, a setting, an argument."""

    exit_code = 2


class NumericalError(OrigamiError):
    """Numerical trouble found and reported (NaN, Inf, a blow-up), never passed on."""

    exit_code = 3


class EnvironmentProblem(OrigamiError):
    """What the machine lacks: a GL context, a video encoder, ..."""

    exit_code = 4

class OrigamiWarning(UserWarning):
    """Something a run that succeeded must say (a frame left open, ...): one line on stderr."""


def one_line_warnings() -> None:
    """Print this package's warnings as `warning: MESSAGE`, without Python's file, line and source
    line (other warnings as Python prints them). Called by the CLI and in every worker process."""
    if getattr(warnings.showwarning, "one_line", False):
        return
    python_way = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, OrigamiWarning):
            print(f"warning: {message}", file=file or sys.stderr)
        else:
            python_way(message, category, filename, lineno, file, line)

    show.one_line = True
    warnings.showwarning = show



@dataclass(frozen=True)
class Problem:
    """One thing wrong with an input file. `line` and `column` are 1-based, None when unknown."""

    path: str
    line: int | None
    column: int | None
    field: str
    message: str

    def where(self) -> str:
        if self.line is None:
            return self.path
        if self.column is None:
            return f"{self.path}:{self.line}"
        return f"{self.path}:{self.line}:{self.column}"

    def __str__(self) -> str:
        if self.field:
            return f"{self.where()}: {self.field}: {self.message}"
        return f"{self.where()}: {self.message}"


class SceneError(BadInput):
    """A scene or pattern file that cannot be used; `problems` lists everything found wrong."""

    def __init__(self, problems: Iterable[Problem]):
        problems = list(problems)
        if not problems:
            raise ValueError("SceneError needs at least one problem")
        # Sorted as an editor shows them: file by file, top to bottom (stable within a line).
        self.problems = sorted(problems, key=lambda p: (p.path, p.line or 0, p.column or 0))
        super().__init__(str(self))

    def __str__(self) -> str:
        return "\n".join(str(p) for p in self.problems)


class PatternError(BadInput, ValueError):
    """A crease pattern that cannot be built; `field` names what is wrong."""

    def __init__(self, field: str, message: str):
        super().__init__(f"{field}: {message}")
        self.field = field
        self.message = message


class CorrectionError(BadInput, ValueError):
    """Settings that cannot run (unknown solver, an effect the solver cannot simulate, ...)."""


class StabilityError(CorrectionError):
    """An explicit step that the stability bound says would blow up, with `stability: refuse`, or one
    that would need more sub-steps than a run can afford."""


class KinematicError(CorrectionError):
    """A pattern the kinematic solver cannot take (too large)."""


class DivergenceError(NumericalError, FloatingPointError):
    """The integration produced NaN/Inf or blew up: reported, never passed on."""


class ConvergenceError(NumericalError):
    """An exact solver (newton) could not close a frame to its tolerance: reported, never passed on."""


class RenderError(EnvironmentProblem, RuntimeError):
    """Rendering cannot run here (no GL context, no encoder) or failed while writing."""


@dataclass(frozen=True)
class SettingProblem:
    """What a run would refuse, found before it starts: `loc` is where in a scene file the setting
    is, e.g. ("correction", "dt") or ("effects", 0, "gravity"); `error` the class a run raises."""

    loc: tuple
    message: str
    error: type = CorrectionError

    @property
    def field(self) -> str:
        out = ""
        for part in self.loc:
            out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
        return out

    def __str__(self) -> str:
        return f"{self.field}: {self.message}"

    def exception(self) -> CorrectionError:
        return self.error(str(self))
