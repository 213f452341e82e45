"""Code of another git revision, for the benchmarks that run it beside this tree's ("before")."""
from __future__ import annotations

import importlib.util
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def source_at(revision: str, path: str) -> str:
    """The text of `path` (from the repository's root) at git `revision`."""
    return subprocess.run(["git", "show", f"{revision}:{path}"], cwd=ROOT, check=True, capture_output=True,
                          text=True).stdout


def module_at(revision: str, path: str, name: str, directory: Path | None = None, register: bool = False):
    """`path` at `revision` loaded as the module `name` of its own (written to a temporary folder, so its
    numba cache lands there). `register`: put it in sys.modules before it runs, for modules whose
    dataclasses look their module up while it loads."""
    directory = directory or Path(tempfile.mkdtemp(prefix=f"{name}_"))
    file = directory / f"{name}.py"
    file.write_text(source_at(revision, path))
    spec = importlib.util.spec_from_file_location(name, file)
    module = importlib.util.module_from_spec(spec)
    if register:
        sys.modules[name] = module
    spec.loader.exec_module(module)
    return module
