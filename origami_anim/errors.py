"""Errors a person can act on: one line per problem, `path:line:column: field: message`.

Loaders collect every `Problem` they find and raise one `SceneError` holding all of them; the
CLI prints `str(error)` to stderr and exits with code 2.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable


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


class SceneError(Exception):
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

