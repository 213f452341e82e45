"""Write-then-rename, so a failed or interrupted run never leaves a half-written file behind.

Outputs are checked before anything is written (`check_outputs`): an output must not be an input
of the run (through links too), must not be a device, FIFO or folder, must have a name the file
system can hold, and its folder must be a folder. The temporary file beside an output has a short
name of its own (`.<hash of the name>.partial-<pid>-<random><suffix>`, about 40 bytes), so a name
near the file-system limit still works, and a later run can remove the partial files of its own
outputs that a killed process (SIGKILL) left behind.
"""
from __future__ import annotations

import contextlib
import hashlib
import os
import stat
import tempfile
from pathlib import Path

from origami_anim.errors import BadInput

NAME_MAX = 255  # bytes in one file name, where the file system does not say


class OutputError(BadInput, ValueError):
    """An output path that cannot or must not be written; the message is one plain line."""


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike):
    """Yield a temporary path beside `path` (same suffix); rename it onto `path` only on success.

    The previous file at `path` stays intact until the rename; on any error, KeyboardInterrupt
    included, the temporary file is removed and the error goes on. A `path` that exists and is not
    a regular file (a device, a FIFO, a folder) is refused with OutputError, never replaced.
    """
    path = Path(path)
    check_output(path)
    with _naming_the_output(path):
        path.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_partials(path)
        fd, tmp = tempfile.mkstemp(prefix=_partial_prefix(path) + f"{os.getpid()}-", suffix=path.suffix[:12],
                                   dir=path.parent)
        os.close(fd)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes files private; the output is an ordinary file
        try:
            yield Path(tmp)
            check_output(path)  # something may have taken the name meanwhile: still never replace a device
            os.replace(tmp, path)
        except BaseException:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
            raise


@contextlib.contextmanager
def _naming_the_output(path: Path):
    """An OSError about the temporary file names the output it stands for (the user never named the temporary)."""
    try:
        yield
    except OSError as e:
        if e.filename and os.path.basename(os.fsdecode(e.filename)).startswith(_partial_prefix(path)):
            e.filename = str(path)
        raise


def write_text(path, text: str) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


# ------------------------------------------------------------------ checks
def check_outputs(outputs, inputs=()) -> None:
    """Raise OutputError for the first output that must not be written (see the module's doc)."""
    inputs = [Path(p) for p in inputs if p is not None]
    seen: dict = {}
    for out in outputs:
        out = Path(out)
        check_output(out, inputs)
        key = os.path.realpath(out)
        if key in seen:
            raise OutputError(f"{out}: this run would write two of its outputs to the same file "
                              f"({seen[key]} and {out}); give other names")
        seen[key] = out


def check_output(path: Path, inputs=()) -> None:
    path = Path(path)
    name = os.fsencode(path.name)
    if not name or path.name in (".", ".."):
        raise OutputError(f"{path}: not a file name; give the path of a file to write")
    folder = _existing_ancestor(path.parent)
    limit = _name_max(folder)
    if len(name) > limit:
        raise OutputError(f"{path}: the file name is {len(name)} bytes long; this file system allows "
                          f"{limit}: give a shorter name")
    if folder is not None and not folder.is_dir():
        raise OutputError(f"{path}: cannot write here: {folder} is {_kind(folder)}, not a folder")
    for source in inputs:
        if _same_file(path, source):
            raise OutputError(f"{path}: this output is an input of the run ({source}); writing it would "
                              "replace the input: give another output path")
    try:
        info = os.stat(path)  # follows links: a link to a regular file is fine, the link is replaced
    except FileNotFoundError:
        return  # does not exist yet (or a dangling link, which is replaced)
    except OSError as e:
        raise OutputError(f"{path}: cannot use this output path: {e.strerror}") from None
    if not stat.S_ISREG(info.st_mode):
        raise OutputError(f"{path}: exists and is {_kind_of_mode(info.st_mode)}, not a regular file; "
                          "origami-anim only replaces regular files: give the path of a file")


def _same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except (OSError, ValueError):
        return os.path.realpath(a) == os.path.realpath(b)


def _existing_ancestor(folder: Path) -> Path | None:
    folder = Path(folder)
    for candidate in (folder, *folder.parents):
        try:
            if os.path.lexists(candidate):
                return candidate
        except (OSError, ValueError):
            return None
    return None


def _name_max(folder: Path | None) -> int:
    try:
        return int(os.pathconf(folder if folder is not None and folder.is_dir() else ".", "PC_NAME_MAX"))
    except (OSError, ValueError, TypeError):
        return NAME_MAX


def _kind(path: Path) -> str:
    try:
        return _kind_of_mode(os.stat(path).st_mode)
    except OSError:
        return "not usable"


def _kind_of_mode(mode: int) -> str:
    kinds = ((stat.S_ISDIR, "a folder"), (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
             (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISSOCK, "a socket"), (stat.S_ISREG, "a file"))
    return next((what for test, what in kinds if test(mode)), "not a regular file")


# ---------------------------------------------------------------- partials
def _partial_prefix(path: Path) -> str:
    tag = hashlib.sha1(os.fsencode(path.name)).hexdigest()[:8]
    return f".{tag}.partial-"


def remove_stale_partials(path: Path) -> list[Path]:
    """Remove the temporary files of `path` whose writing process is gone (killed with SIGKILL)."""
    removed = []
    prefix = _partial_prefix(Path(path))
    try:
        candidates = [p for p in Path(path).parent.iterdir() if p.name.startswith(prefix)]
    except OSError:
        return removed
    for partial in candidates:
        pid = partial.name[len(prefix):].split("-", 1)[0]
        if pid.isdigit() and int(pid) != os.getpid() and not _alive(int(pid)):
            with contextlib.suppress(OSError):
                partial.unlink()
                removed.append(partial)
    return removed


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True
    return True


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
