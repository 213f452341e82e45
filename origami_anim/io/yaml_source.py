"""YAML with positions: plain Python data plus the 1-based line and column of every key and value.

Built on PyYAML's composer (its nodes carry marks), with these changes to what PyYAML does:
- only regular files are read (a device, a FIFO or /dev/zero is refused before it is opened), of
  at most 64 MB (`ORIGAMI_ANIM_MAX_INPUT_MB`), read with that bound;
- numbers and booleans are resolved as YAML 1.2's core schema does: `1e-3`, `1E5`, `-2.5e+3` are
  floats (PyYAML's YAML 1.1 resolver reads them as strings), `010` is ten (not octal 8), `1:00` is
  text (not 60), only true/false are booleans (`yes`, `no`, `on` are text); `.inf` and `.nan`
  stay floats, rejected later where not allowed; an integer of more than 4000 digits is an error
  at its position (Python refuses to read it);
- at most 1,000,000 values are composed, and aliases may not expand past that ("billion laughs"),
  each with its own message;
- a mapping that repeats a key is an error at the repeated key, not a silent overwrite;
- a tab inside a line (`dt:<TAB>0.01`) reads as a space; a tab in indentation is an error;
- every failure (syntax, tabs, undecodable bytes, empty file) is a `SceneError` with a position.

Locations are tuples of keys and sequence indices, e.g. ("keyframes", 1, "faces", 5, "quaternion"),
shown as `keyframes[1].faces.5.quaternion`.
"""
from __future__ import annotations

import math
import os
import re
import stat
import types
from dataclasses import dataclass, field
from typing import Any

import yaml
from yaml.nodes import MappingNode, ScalarNode, SequenceNode

from origami_anim.errors import Problem, SceneError

FLOAT_TAG = "tag:yaml.org,2002:float"
INT_TAG = "tag:yaml.org,2002:int"
BOOL_TAG = "tag:yaml.org,2002:bool"
# YAML 1.2 core schema: decimal integers (`010` is ten), `0o`/`0x` explicit; no sexagesimal
# (`1:00` is text, not 60); booleans are true/false only (`no` and `on` are text). Underscores
# between digits (`1_000`) are still read, as YAML 1.1 does: they never change the value.
_INT_12 = re.compile(r"^(?:[-+]?[0-9][0-9_]*|0o[0-7_]+|0x[0-9a-fA-F_]+)$")
_BOOL_12 = re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$")
_FLOAT_12 = re.compile(r"""^(?:
    [-+]?(?:[0-9][0-9_]*\.[0-9_]*|\.[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)?   # 1.5  .5  1.  1.5e3
  | [-+]?[0-9][0-9_]*[eE][-+]?[0-9]+                                    # 1e-3  1E5
  | [-+]?\.(?:inf|Inf|INF)
  | \.(?:nan|NaN|NAN)
)$""", re.X)
_DROPPED_TAGS = (FLOAT_TAG, INT_TAG, BOOL_TAG, "tag:yaml.org,2002:value", "tag:yaml.org,2002:yaml")
MAX_NODES = 1_000_000  # values in a file, and values reached through aliases ("billion laughs")
MAX_DIGITS = 4000  # Python refuses to read integers of more than 4300 digits
MAX_INPUT_MB = 64.0
INPUT_LIMIT_VARIABLE = "ORIGAMI_ANIM_MAX_INPUT_MB"


class _Limit(yaml.MarkedYAMLError):
    """A problem this module finds in well-formed YAML (recursive aliases, runaway expansion)."""


class _Schema12:
    """The YAML 1.2 core schema's numbers and booleans, for either loader."""

    def construct_yaml_int(self, node):
        text = self.construct_scalar(node).replace("_", "")
        digits = text.lstrip("+-")
        if len(digits) > MAX_DIGITS:
            raise _Limit(problem=f"a number of {len(digits):,} digits is too long to read (at most {MAX_DIGITS})",
                         problem_mark=node.start_mark)
        sign = -1 if text.startswith("-") else 1
        base = {"0o": 8, "0x": 16}.get(digits[:2], 10)
        return sign * int(digits[2:] if base != 10 else digits, base)

    def construct_yaml_float(self, node):
        text = self.construct_scalar(node)
        if len(text) > MAX_DIGITS:
            raise _Limit(problem=f"a number of {len(text):,} characters is too long to read (at most {MAX_DIGITS})",
                         problem_mark=node.start_mark)
        return super().construct_yaml_float(node)

    def construct_yaml_bool(self, node):
        return self.construct_scalar(node).lower() == "true"


class _Loader(_Schema12, yaml.SafeLoader):
    """SafeLoader with the YAML 1.2 core schema's numbers and booleans; `=` and `!` read as plain strings."""

    def compose_node(self, parent, index):
        # Counted while composing, so a huge file is refused before it is all held as nodes.
        self._composed = getattr(self, "_composed", 0) + 1
        if self._composed > MAX_NODES:
            raise _Limit(problem=f"the file holds more than {MAX_NODES:,} values, more than a scene file may; "
                         "a pattern this large belongs in a FOLD file (pattern: {fold: file.fold})",
                         problem_mark=self.peek_event().start_mark)
        return super().compose_node(parent, index)


_Loader.yaml_implicit_resolvers = {
    first: [(tag, rx) for tag, rx in resolvers if tag not in _DROPPED_TAGS]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_Loader.add_implicit_resolver(BOOL_TAG, _BOOL_12, list("tTfF"))
_Loader.add_implicit_resolver(INT_TAG, _INT_12, list("-+0123456789"))
_Loader.add_implicit_resolver(FLOAT_TAG, _FLOAT_12, list("-+0123456789."))
_Loader.add_constructor(INT_TAG, _Loader.construct_yaml_int)
_Loader.add_constructor(FLOAT_TAG, _Loader.construct_yaml_float)
_Loader.add_constructor(BOOL_TAG, _Loader.construct_yaml_bool)

_CLoader = None
if getattr(yaml, "__with_libyaml__", False):
    class _CLoader(_Schema12, yaml.CSafeLoader):
        """The same schema over libyaml's parser and composer (C): a large scene file is read several
        times faster and never held as Python tokens and events (see `_fast_loader`)."""

    _CLoader.yaml_implicit_resolvers = _Loader.yaml_implicit_resolvers
    for _tag in (INT_TAG, FLOAT_TAG, BOOL_TAG):
        _CLoader.add_constructor(_tag, _Loader.yaml_constructors[_tag])

LIBYAML_FROM = 64 * 1024
"""Texts from this many characters up are read by libyaml where PyYAML has it (the small ones,
which is where people make typos, keep PyYAML's own wording of syntax errors)."""


def _fast_loader(text: str):
    """libyaml's loader for a large text whose values surely number at most MAX_NODES (libyaml
    composes in C, where the count cannot be checked as it goes); else None (the Python loader).

    Every node begins at one of , : ? - [ { or a new line (a mapping's key and value both after
    one colon or comma), so this bound holds."""
    if _CLoader is None or len(text) < LIBYAML_FROM:
        return None
    bound = 2 * (text.count(",") + text.count(":") + text.count("?")) + sum(text.count(c) for c in "-[{\n") + 1
    return _CLoader if bound <= MAX_NODES else None


def _key(loc) -> tuple[str, ...]:
    return tuple(str(part) for part in loc)


@dataclass
class _Positions:
    values: dict = field(default_factory=dict)  # location -> (line, column) of the value
    keys: dict = field(default_factory=dict)  # location -> (line, column) of its mapping key
    sequences: set = field(default_factory=set)  # locations of sequences (their items print as [i])
    blocks: set = field(default_factory=set)  # block (not flow) collections: point at their key


@dataclass
class YamlDocument:
    """Parsed data and where each part of it is written.

    The positions (`values`, `keys`, `sequences`, `blocks`) are found when first asked for, by
    reading the text again: a valid file never needs them, and for a large pattern they would
    outweigh the data (a tuple and a position for each of hundreds of thousands of numbers)."""

    path: str
    data: Any
    text: str | None = None
    _positions: _Positions | None = None

    def _located(self) -> _Positions:
        if self._positions is None:
            positions = _Positions()
            if self.text is not None:
                _compose_and_build(self.text, self.path, positions)
            self._positions = positions
        return self._positions

    @property
    def values(self) -> dict:
        return self._located().values

    @property
    def keys(self) -> dict:
        return self._located().keys

    @property
    def sequences(self) -> set:
        return self._located().sequences

    @property
    def blocks(self) -> set:
        return self._located().blocks

    def locate(self, loc, *, key: bool = False) -> tuple[int | None, int | None]:
        """Line and column of `loc`, or of its nearest written ancestor (e.g. for a missing key)."""
        k = _key(loc)
        while k and k not in self.values:
            k, key = k[:-1], False  # a missing field: point at the mapping that should hold it
        if (key or k in self.blocks) and k in self.keys:
            return self.keys[k]
        return self.values.get(k, (None, None))

    def field_name(self, loc) -> str:
        """`keyframes[1].faces.5.quaternion`: sequence items as [i], mapping keys after a dot."""
        out = ""
        for n, part in enumerate(loc):
            parent = _key(loc[:n])
            if parent in self.sequences or (parent not in self.values and isinstance(part, int)):
                out += f"[{part}]"
            else:
                out += f".{part}" if out else str(part)
        return out

    def problem(self, loc, message: str, *, key: bool = False, field: str | None = None) -> Problem:
        line, column = self.locate(loc, key=key)
        return Problem(self.path, line, column, self.field_name(loc) if field is None else field, message)


def load_yaml(path) -> YamlDocument:
    """Read and parse a YAML file; raises SceneError for unreadable, empty or malformed files."""
    return parse_yaml(read_text(path), str(path))


def read_text(path) -> str:
    """The file as text; binary or undecodable content, missing files, devices, FIFOs and files over
    the size limit are SceneErrors (checked before reading: a FIFO would block, /dev/zero never end)."""
    name = str(path)
    what = file_problem(path)
    if what:
        raise SceneError([Problem(name, None, None, "", what)])
    limit = input_limit()
    try:
        with open(path, "rb") as f:
            raw = f.read(limit + 1)
    except OSError as e:
        raise SceneError([Problem(name, None, None, "", f"cannot read the file: {e.strerror}")]) from None
    if len(raw) > limit:
        raise SceneError([Problem(name, None, None, "", _too_large(limit))])
    return decode_text(raw, name)


def file_problem(path) -> str | None:
    """Why `path` cannot be read as an input file (missing, a folder, a device, too large), or None."""
    try:
        info = os.stat(path)  # follows links: a link to a device is a device
    except FileNotFoundError:
        return "file not found"
    except ValueError:
        return "the file name contains a NUL character"
    except OSError as e:
        return f"cannot read the file: {e.strerror}"
    if stat.S_ISDIR(info.st_mode):
        return "is a directory, not a file"
    if not stat.S_ISREG(info.st_mode):
        kind = ("a character device" if stat.S_ISCHR(info.st_mode) else "a block device" if stat.S_ISBLK(info.st_mode)
                else "a FIFO (named pipe)" if stat.S_ISFIFO(info.st_mode) else "a socket" if stat.S_ISSOCK(info.st_mode)
                else "not a regular file")
        return f"is {kind}, not a regular file; origami-anim reads scene and FOLD files from regular files"
    if info.st_size > input_limit():
        return _too_large(input_limit(), info.st_size)
    return None


def env_megabytes(variable: str, default_mb: float) -> float:
    """A size limit in bytes: the environment variable's megabytes where it holds a positive
    finite number, else the default."""
    text = os.environ.get(variable, "")
    try:
        mb = float(text) if text.strip() else default_mb
    except ValueError:
        mb = default_mb
    return (mb if math.isfinite(mb) and mb > 0 else default_mb) * 1e6


def input_limit() -> int:
    """Bytes an input file may hold: 64 MB, or ORIGAMI_ANIM_MAX_INPUT_MB."""
    return int(env_megabytes(INPUT_LIMIT_VARIABLE, MAX_INPUT_MB))


def _too_large(limit: int, size: int | None = None) -> str:
    held = f"{size / 1e6:,.1f} MB" if size is not None else "more than that"
    return (f"the file is too large to read: {held}, over the {limit / 1e6:g} MB limit for input files "
            f"(set {INPUT_LIMIT_VARIABLE} to raise it)")


def decode_text(raw: bytes, name: str) -> str:
    if b"\x00" in raw:
        line, _ = line_column(raw, raw.index(b"\x00"))
        raise SceneError([Problem(name, line, None, "", "the file is binary, not text (found a NUL byte); "
                                  "expected a UTF-8 text file")])
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line, column = line_column(raw, e.start)
        raise SceneError([Problem(name, line, column, "", f"the file is not UTF-8 text (byte 0x{raw[e.start]:02x} "
                                  "cannot be decoded); save it as UTF-8")]) from None


_EMPTY = "the file is empty; a scene file is a YAML mapping that starts with `origami-anim: 1`"


def parse_yaml(text: str, path: str = "<string>") -> YamlDocument:
    if not _has_content(text):
        raise SceneError([Problem(path, None, None, "", _EMPTY)])
    try:
        text = _spaces_for_inner_tabs(text)
        data, problems = _compose_and_build(text, path)
    except yaml.MarkedYAMLError as e:
        raise SceneError([_syntax_problem(e, text, path)]) from None
    except yaml.reader.ReaderError as e:
        line, column = line_column(text, e.position)
        raise SceneError([Problem(path, line, column, "", f"character U+{e.character:04X} is not allowed in YAML "
                                  "(control characters must not appear in a scene file)")]) from None
    except RecursionError:
        raise SceneError([Problem(path, None, None, "", "nesting is too deep to read")]) from None
    if problems:
        raise SceneError(problems)
    if data is None:
        raise SceneError([Problem(path, None, None, "", _EMPTY)])
    return YamlDocument(path, data, text)


class _NeedPositions(Exception):
    """A problem found while reading without positions: read again with them, to say where."""


def _compose_and_build(text: str, path: str, positions: _Positions | None = None):
    """(data, problems) of a text (tabs already handled), recording where everything is written
    into `positions` if given."""
    if positions is None:
        try:
            return _compose_and_build_once(text, path, None)
        except _NeedPositions:
            positions = _Positions()
    return _compose_and_build_once(text, path, positions)


def _compose_and_build_once(text: str, path: str, positions: _Positions | None):
    fast = _fast_loader(text)
    if fast is not None and positions is None:
        loader = fast(text)
        try:
            return _data_from_events(loader), []
        except _Fallback:
            pass
        finally:
            loader.dispose()
    loader = (fast or _Loader)(text)
    try:
        node = loader.get_single_node()
        builder = _Builder(loader, path, positions)
        return builder.build(node, ()), builder.problems
    finally:
        loader.dispose()


class _Fallback(Exception):
    """Something `_data_from_events` leaves to the node reader (`_Builder`), whose answer or message it is."""


_NO_KEY = object()
MAX_EVENT_DEPTH = 100
"""Collections nested deeper than this are left to the node reader (which says when nesting is too deep)."""


def _data_from_events(loader) -> Any:
    """A single document's data built from the parser's events as they come, one at a time, never
    holding the composed node tree: for a large file that tree (a node and two marks for each of
    hundreds of thousands of numbers) is ~50x the text, and the small objects built among its nodes
    kept the heap's pages resident after it was freed (a 2.2 MB scene left ~100 MB behind).

    The same data as `_Builder` for plain data: a repeated key raises _NeedPositions (read again with
    positions, to say where); anchors, aliases, merge keys, tags other than plain data, a key that is
    a collection, deep nesting and a second document raise _Fallback (the node reader handles them)."""
    loader.get_event()  # the stream's start
    if loader.check_event(yaml.StreamEndEvent):
        return None
    loader.get_event()  # the document's start
    stack: list[list] = []  # [the collection being filled, its pending key (a mapping's) or _NO_KEY]
    root = None
    while not loader.check_event(yaml.DocumentEndEvent):
        event = loader.get_event()
        if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None) is not None:
            raise _Fallback
        if isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            _check_collection_tag(loader, event)
            if len(stack) >= MAX_EVENT_DEPTH:
                raise _Fallback
            stack.append([[] if isinstance(event, yaml.SequenceStartEvent) else {}, _NO_KEY])
            continue
        scalar = isinstance(event, yaml.ScalarEvent)
        value = _scalar_value(loader, event) if scalar else stack.pop()[0]
        if not stack:
            root = value
        elif isinstance(stack[-1][0], list):
            stack[-1][0].append(value)
        elif stack[-1][1] is _NO_KEY:
            stack[-1][1] = _new_key(stack[-1][0], value, scalar)
        else:
            stack[-1][0][stack[-1][1]] = value
            stack[-1][1] = _NO_KEY
    loader.get_event()
    if not loader.check_event(yaml.StreamEndEvent):
        raise _Fallback  # a second document: the node reader's error
    return root


def _check_collection_tag(loader, event) -> None:
    kind = SequenceNode if isinstance(event, yaml.SequenceStartEvent) else MappingNode
    tag = event.tag if event.tag not in (None, "!") else loader.resolve(kind, None, event.implicit)
    if tag not in ("tag:yaml.org,2002:seq", "tag:yaml.org,2002:map"):
        raise _Fallback


def _scalar_value(loader, event) -> Any:
    tag = event.tag if event.tag not in (None, "!") else loader.resolve(ScalarNode, event.value, event.implicit)
    construct = loader.yaml_constructors.get(tag)
    if construct is None or tag == "tag:yaml.org,2002:merge":
        raise _Fallback
    value = construct(loader, ScalarNode(tag, event.value, event.start_mark, event.end_mark, event.style))
    if isinstance(value, types.GeneratorType):
        raise _Fallback
    return value


def _new_key(mapping: dict, key, scalar: bool):
    if not scalar:
        raise _Fallback
    try:
        repeated = key in mapping
    except TypeError:  # unhashable
        raise _Fallback from None
    if repeated:
        raise _NeedPositions
    return key


def _spaces_for_inner_tabs(text: str) -> str:
    """A tab after the start of a line's content (`dt:<TAB>0.01`) is plainly a space: read it as one.

    PyYAML rejects tabs even where YAML 1.2 allows them as separators. Tabs in indentation stay
    errors: how deep they indent is ambiguous. One character for one keeps every column.
    """
    if "\t" not in text:
        return text
    lines = text.split("\n")
    for n, line in enumerate(lines):
        body = line.lstrip(" \t")
        if "\t" in body:
            lines[n] = line[: len(line) - len(body)] + body.replace("\t", " ")
    return "\n".join(lines)


def _has_content(text: str) -> bool:
    return any(line.strip() and not line.lstrip().startswith("#") for line in text.splitlines())


def line_column(text: str | bytes, offset: int) -> tuple[int, int]:
    """1-based line and column of a character (or byte) offset into the text."""
    newline = "\n" if isinstance(text, str) else b"\n"
    line = text.count(newline, 0, offset) + 1
    return line, offset - (text.rfind(newline, 0, offset) + 1) + 1


def _syntax_problem(e: yaml.MarkedYAMLError, text: str, path: str) -> Problem:
    mark = e.problem_mark or e.context_mark
    line, column = (mark.line + 1, mark.column + 1) if mark else (None, None)
    what = (e.problem or "").strip()
    if mark and _is_tab_error(text, mark, what):
        return Problem(path, line, column, "", "tab character in indentation; YAML indents with spaces only "
                       "(replace the tab with spaces)")
    if isinstance(e, _Limit):
        return Problem(path, line, column, "", what)
    if isinstance(e, yaml.constructor.ConstructorError):
        return Problem(path, line, column, "", f"{what}; scene files use plain YAML values "
                       "(numbers, strings, true/false, lists, mappings)")
    context = ""
    if e.context and e.context.strip() != what:
        context = f" ({e.context.strip()}"
        start = e.context_mark
        if start is not None and mark is not None and start.line != mark.line:
            context += f" that starts at line {start.line + 1}, column {start.column + 1}"
        context += ")"
    if "expected a single document" in (e.context or ""):
        return Problem(path, line, column, "", "the file holds more than one YAML document (a second `---`); "
                       "a scene file is one document")
    hint = next((h for text_, h in _HINTS if text_ in what), "")
    return Problem(path, line, column, "", f"YAML syntax error: {what}{context}{hint}")


_HINTS = (
    ("mapping values are not allowed", "; check this line's indentation, or quote a value that contains ': '"),
    ("could not find expected ':'", "; a key needs a ':' after it, and a value with ': ' in it needs quotes"),
    ("cannot start any token", "; quote a value that starts with this character"),
    ("did not find expected key", "; check the indentation: keys of one mapping line up in one column"),
    ("did not find expected '-' indicator", "; items of one list line up in one column"),
)


def _is_tab_error(text: str, mark, what: str) -> bool:
    lines = text.splitlines()
    if "\\t" in what:
        return True
    if mark.line < len(lines):
        indent = lines[mark.line][: len(lines[mark.line]) - len(lines[mark.line].lstrip())]
        return "\t" in indent
    return False


class _Builder:
    """Turns composed nodes into Python data, recording positions and repeated keys."""

    def __init__(self, loader: _Loader, path: str, positions: _Positions | None = None):
        self.loader = loader
        self.path = path
        self.positions = positions  # None: data only, no positions recorded
        self.doc = YamlDocument(path, None, None, positions)  # names fields (with the positions) in problems
        self.problems: list[Problem] = []
        self.count = 0
        self.active: set[int] = set()

    def build(self, node, loc: tuple) -> Any:
        if node is None:
            return None
        self.count += 1
        if self.count > MAX_NODES:
            raise _Limit(problem=f"aliases expand too far: the values they repeat add up to more than {MAX_NODES:,}",
                         problem_mark=node.start_mark)
        record = self.positions is not None
        if record:
            k = _key(loc)
            self.positions.values[k] = (node.start_mark.line + 1, node.start_mark.column + 1)
        if isinstance(node, ScalarNode):
            return self.loader.construct_object(node, deep=True)
        if id(node) in self.active:
            raise _Limit(problem="an alias refers to a collection that contains it (recursive alias)",
                                       problem_mark=node.start_mark)
        if record and not node.flow_style:
            self.positions.blocks.add(k)
        self.active.add(id(node))
        try:
            if isinstance(node, SequenceNode) and node.tag == "tag:yaml.org,2002:seq":
                if record:
                    self.positions.sequences.add(k)
                return [self.build(item, loc + (i,)) for i, item in enumerate(node.value)]
            if isinstance(node, MappingNode) and node.tag == "tag:yaml.org,2002:map":
                return self._mapping(node, loc)
            raise yaml.constructor.ConstructorError(problem=f"unsupported YAML tag {node.tag!r}",
                                                    problem_mark=node.start_mark)
        finally:
            self.active.discard(id(node))

    def _mapping(self, node: MappingNode, loc: tuple) -> dict:
        self._check_duplicates(node, loc)
        self.loader.flatten_mapping(node)  # `<<` merge keys; explicit keys come last and win
        out = {}
        for key_node, value_node in node.value:
            key = self.build_key(key_node, loc)
            if self.positions is not None:
                self.positions.keys[_key(loc + (key,))] = (key_node.start_mark.line + 1, key_node.start_mark.column + 1)
            out[key] = self.build(value_node, loc + (key,))
        return out

    def build_key(self, key_node, loc: tuple):
        if not isinstance(key_node, ScalarNode):
            raise _Limit(
                problem="a mapping key must be a plain value (a name or a number), not a list or mapping",
                problem_mark=key_node.start_mark)
        key = self.loader.construct_object(key_node, deep=True)
        try:
            hash(key)
        except TypeError:
            raise _Limit(problem="a mapping key must be a plain value (a name or a number)",
                                                    problem_mark=key_node.start_mark) from None
        return key

    def _check_duplicates(self, node: MappingNode, loc: tuple) -> None:
        seen: dict = {}
        for key_node, _ in node.value:
            if not isinstance(key_node, ScalarNode) or key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.build_key(key_node, loc)
            mark = key_node.start_mark
            if key in seen:
                if self.positions is None:
                    raise _NeedPositions
                first = seen[key]
                self.problems.append(Problem(self.doc.path, mark.line + 1, mark.column + 1,
                                             self.doc.field_name(loc + (key,)),
                                             f"duplicate key {key!r} (first given at line {first}); "
                                             "each key may appear once in a mapping"))
            else:
                seen[key] = mark.line + 1
