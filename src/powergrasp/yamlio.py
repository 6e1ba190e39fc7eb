"""The one YAML reader of powergrasp's input files (contacts files, ``--configuration`` files).

A YAML document is untrusted input. :func:`load_yaml` is PyYAML's safe loader with these rules,
each refused with one :class:`~powergrasp.errors.InputError` line (exit code 2) that names the
file and the line:

* **Size**: a file holds at most :data:`MAX_FILE_BYTES` bytes (1 MiB; contacts files are a few kB).
* **No duplicate keys**: a key written twice in one mapping (``contacts:`` twice, ``point`` twice
  in one contact, ...) is an error naming the key's path and both lines, never "last wins".
  (A merge key ``<<: *base`` may still be overridden by an explicit key, as YAML specifies.)
* **Bounded aliases**: the document, with every alias expanded, has at most :data:`MAX_NODES`
  values, and no alias refers to a node that contains it. A "billion laughs" document of a
  few hundred bytes is refused at once; it is never expanded.
* **Bounded nesting**: at most :data:`MAX_DEPTH` levels of lists and mappings (aliases expanded).
* **One number rule**: YAML 1.2 floats (``1e3``, ``2E-1``, ``1.5e3``, ``.5``, ``+1.5e-3``) are
  numbers everywhere, as in YAML 1.2 (PyYAML's YAML 1.1 rules read ``1e3`` as a string).
  Integers of more digits than Python converts (:data:`MAX_INT_DIGITS`) are refused with
  their line. What range a number of the file may have is the reader's rule
  (:data:`powergrasp.spec.MAX_NUMBER`).

Syntax errors read ``file: line L, column C: YAML syntax error: <problem>``.
"""

from __future__ import annotations

import os
import re
import sys
from typing import Any


def _seed_reader_pattern() -> None:
    """Let ``import yaml`` skip its slowest step: compiling the reader's character check.

    PyYAML's ``yaml.reader.Reader.NON_PRINTABLE`` is a negated class over all of Unicode, which ``re`` compiles into
    a table of every code point: about 15 ms of every process that imports yaml (a third of PyYAML's import).
    Before the first ``import yaml``, the same set of characters written as the positive class of its complement
    (compiled in ~2 ms) is put into ``re``'s cache under PyYAML's pattern, so the class body receives it. A version
    of ``re`` without that cache, or a PyYAML with another pattern, simply compiles its own (tests/test_cli_startup.py
    checks that the two classes accept the same characters).
    """
    cache = getattr(re, "_cache", None)
    if "yaml" in sys.modules or not isinstance(cache, dict):
        return
    cache.setdefault((str, PYYAML_NON_PRINTABLE, 0), re.compile(NON_PRINTABLE_COMPLEMENT))


PYYAML_NON_PRINTABLE = "[^\x09\x0A\x0D\x20-\x7E\x85\xA0-\uD7FF\uE000-\uFFFD\U00010000-\U0010ffff]"
"""The pattern string of ``yaml.reader.Reader.NON_PRINTABLE`` (PyYAML 5 and 6), the key of ``re``'s cache."""


NON_PRINTABLE_COMPLEMENT = "[\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x84\x86-\x9f\ud800-\udfff\ufffe\uffff]"
"""The characters PyYAML's reader refuses (``yaml.reader.Reader.NON_PRINTABLE``), as a positive class."""

_seed_reader_pattern()

import yaml  # noqa: E402  (after the seed above)
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode  # noqa: E402
from yaml.reader import ReaderError  # noqa: E402

from . import files  # noqa: E402
from .errors import InputError, excerpt, key_text  # noqa: E402

__all__ = ["decode_yaml_text", "load_yaml", "read_text", "read_yaml", "yaml_str", "MAX_FILE_BYTES", "MAX_NODES", "MAX_DEPTH",
           "MAX_INT_DIGITS"]

MAX_FILE_BYTES = 1 << 20
"""The largest input file read, in bytes (1 MiB)."""

MAX_NODES = 1_000_000
"""The most values (scalars, lists, mappings) a document may have with its aliases expanded."""

MAX_DEPTH = 64
"""The deepest nesting of lists and mappings in a document (aliases expanded)."""

MAX_INT_DIGITS = 4000
"""The most digits of an integer in a file (larger integers are refused with their line)."""

_MERGE_TAG = "tag:yaml.org,2002:merge"
_FLOAT_TAG = "tag:yaml.org,2002:float"
# YAML 1.2 floats that PyYAML's YAML 1.1 resolver reads as strings: an exponent without a dot or
# without a sign (1e3, 1.5e3, 2E-1, .5e3). The forms with a dot and a signed exponent are already floats.
_FLOAT_12 = re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9][0-9_]*)[eE][-+]?[0-9]+$")


class _Loader(yaml.SafeLoader):
    """SafeLoader with YAML 1.2 floats, bounded nesting and refused huge integers."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent: Node | None, index: Any) -> Node | None:
        self._depth += 1
        try:
            if self._depth - 1 > MAX_DEPTH:
                mark = self.peek_event().start_mark
                raise _Refused(f"nested more than {MAX_DEPTH} levels deep", mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_yaml_int(self, node: ScalarNode) -> int:
        digits = sum(ch.isdigit() for ch in str(node.value))
        if digits > MAX_INT_DIGITS:
            raise _Refused(f"an integer of {digits} digits is too large to be a number of this file", node.start_mark)
        try:
            return yaml.constructor.SafeConstructor.construct_yaml_int(self, node)
        except ValueError as exc:  # e.g. Python's int string-conversion limit
            raise _Refused(f"cannot read the number {excerpt(node.value)}: {exc}", node.start_mark) from None


_Loader.add_implicit_resolver(_FLOAT_TAG, _FLOAT_12, list("-+0123456789."))


class _Dumper(yaml.SafeDumper):
    """SafeDumper that quotes what :class:`_Loader` reads as a number (``1e3``)."""


_Dumper.add_implicit_resolver(_FLOAT_TAG, _FLOAT_12, list("-+0123456789."))
_PLAIN_OK = re.compile(r"[^\x00-\x1f\x7f-\x9f\u2028\u2029\ufeff\ud800-\udfff\ufffe\uffff]*")


def yaml_str(text: str) -> str:
    """``text`` as a one-line YAML scalar that :func:`load_yaml` reads back as the same string.

    Plain when that is unambiguous (``palm``), quoted otherwise (``'1e3'``, ``'a: b'``, ``'yes'``);
    control characters are written as double-quoted escapes (``"a\\nb"``).
    """
    if _PLAIN_OK.fullmatch(text):
        out = yaml.dump(text, Dumper=_Dumper, width=1 << 30, allow_unicode=True).rstrip("\n")
        out = out.removesuffix("\n...").rstrip("\n")
        if "\n" not in out:
            return out
    parts = ['"']
    for ch in text:
        code = ord(ch)
        if ch in '"\\':
            parts.append("\\" + ch)
        elif not _PLAIN_OK.fullmatch(ch):  # a control or non-printable character
            parts.append(f"\\x{code:02x}" if code <= 0xFF else f"\\u{code:04x}")
        else:
            parts.append(ch)
    parts.append('"')
    return "".join(parts)
_Loader.add_constructor("tag:yaml.org,2002:int", _Loader.construct_yaml_int)

_CSafeLoader: Any = getattr(yaml, "CSafeLoader", None)  # PyYAML built with libyaml
_CLoader: Any = None
if _CSafeLoader is not None:
    class _CLoader(_CSafeLoader):  # type: ignore[no-redef]
        """libyaml's parser with :class:`_Loader`'s constructors and resolvers (see :func:`_load_libyaml`)."""

    _CLoader.add_implicit_resolver(_FLOAT_TAG, _FLOAT_12, list("-+0123456789."))
    _CLoader.add_constructor("tag:yaml.org,2002:int", _Loader.construct_yaml_int)

_LIBYAML_TEXT = re.compile(r"[^\t?@`|>%!\\\x00-\x09\x0b\x0c\x0e-\x1f\x7f-\U0010ffff]*")
"""The documents :func:`_load_libyaml` reads: printable ASCII and line breaks (no tab, no Unicode line break or
byte order mark, nothing the pure reader refuses: where PyYAML and libyaml could differ, the pure loader reads)."""
_UNSURE = object()


def _load_libyaml(text: str) -> Any:
    """The document read by libyaml (PyYAML's C parser, ~10x faster than the pure one: a contacts file costs a
    one-shot command ~15 ms less), or :data:`_UNSURE`: then :func:`load_yaml` reads it with the pure loader.

    Only a document that libyaml reads without any error, :data:`_LIBYAML_TEXT` characters only and nested less
    than :data:`MAX_DEPTH` deep (counted on libyaml's events before its recursive composer runs) is taken, after
    the same checks (:func:`_check`) and with the same constructors; anything else, and every error, goes to the
    pure loader, which gives the one message of this module's rules. tests/test_yamlio_libyaml.py compares both.
    """
    if _CLoader is None or not _LIBYAML_TEXT.fullmatch(text):
        return _UNSURE
    loader: Any = None
    try:
        events = _CLoader(text)
        depth = 0
        while True:
            event = events.get_event()
            if event is None or isinstance(event, yaml.StreamEndEvent):
                break
            if isinstance(event, yaml.CollectionStartEvent):
                depth += 1
                if depth >= MAX_DEPTH - 1:
                    return _UNSURE
            elif isinstance(event, yaml.CollectionEndEvent):
                depth -= 1
        loader = _CLoader(text)
        node = loader.get_single_node()
        if node is None:
            return None
        _check(loader, node)
        return loader.construct_document(node)
    except Exception:  # noqa: BLE001  (any error: the pure loader reports it, with its message)
        return _UNSURE
    finally:
        if loader is not None:
            loader.dispose()


class _Refused(Exception):
    """A rule of this module refused the document at ``mark``."""

    def __init__(self, message: str, mark: Any = None, field: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.mark = mark
        self.field = field


def _where(mark: Any) -> str | None:
    if mark is None:
        return None
    return f"line {mark.line + 1}, column {mark.column + 1}"


def _path(parent: str, key: Any) -> str:
    """``parent.key`` (the field names of messages: ``contacts[0].point``)."""
    k = key_text(key)
    return f"{parent}.{k}" if parent else k


def _check(loader: _Loader, root: Node) -> None:
    """Refuse duplicate keys, alias cycles, too many values or too deep a nesting (aliases expanded).

    Memoised per node, so a document that expands to 10**9 values costs as much as its text.
    """
    size: dict[int, int] = {}
    height: dict[int, int] = {}
    active: set[int] = set()

    def visit(node: Node, depth: int, path: str) -> None:
        nid = id(node)
        if nid in size:
            if depth + height[nid] > MAX_DEPTH:
                raise _Refused(f"nested more than {MAX_DEPTH} levels deep (aliases expanded)", node.start_mark, path or None)
            return
        if nid in active:
            raise _Refused("an alias refers to a list or mapping that contains it", node.start_mark, path or None)
        if depth > MAX_DEPTH:
            raise _Refused(f"nested more than {MAX_DEPTH} levels deep (aliases expanded)", node.start_mark, path or None)
        active.add(nid)
        total, tall = 1, 0
        children: list[tuple[Node, str]] = []
        if isinstance(node, SequenceNode):
            children = [(child, f"{path}[{i}]") for i, child in enumerate(node.value)]
        elif isinstance(node, MappingNode):
            seen: dict[Any, int] = {}
            for key_node, value_node in node.value:
                name: Any = None
                if isinstance(key_node, ScalarNode) and key_node.tag != _MERGE_TAG:
                    name = loader.construct_object(key_node)
                    try:
                        first = seen.get(name)
                    except TypeError:  # unhashable: the constructor refuses it with its line
                        first = None
                    else:
                        if first is not None:
                            raise _Refused(
                                f"key given twice, on lines {first + 1} and {key_node.start_mark.line + 1} "
                                "(the second would silently replace the first; keep one)",
                                None,
                                _path(path, name),
                            )
                        seen[name] = key_node.start_mark.line
                children.append((key_node, path))
                children.append((value_node, _path(path, name) if name is not None else path))
        for child, child_path in children:
            visit(child, depth + 1, child_path)
            total += size[id(child)]
            tall = max(tall, height[id(child)] + 1)
            if total > MAX_NODES:
                raise _Refused(
                    f"holds more than {MAX_NODES:,} values with its aliases expanded (an alias bomb?)",
                    node.start_mark,
                    path or None,
                )
        active.discard(nid)
        size[nid], height[nid] = total, tall

    visit(root, 0, "")


def load_yaml(text: str, source: str = "<yaml>") -> Any:
    """Parse one YAML document of an input file under the rules of this module.

    Raises:
        InputError: a syntax error, a duplicate key, an alias bomb, too deep a nesting, a huge
            integer (each naming ``source`` and the line).
    """
    if len(text) > MAX_FILE_BYTES:
        raise InputError(f"is larger than {MAX_FILE_BYTES:,} bytes: not a contacts file", file=source)
    fast = _load_libyaml(text)
    return _load_pure(text, source) if fast is _UNSURE else fast


def _load_pure(text: str, source: str) -> Any:
    """:func:`load_yaml` with PyYAML's pure-Python loader: the reference, and the one that words every error."""
    loader: _Loader | None = None
    try:
        loader = _Loader(text)  # the reader refuses control characters here
        node = loader.get_single_node()
        if node is None:
            return None
        _check(loader, node)
        return loader.construct_document(node)
    except _Refused as exc:
        field = exc.field
        where = _where(exc.mark)
        if field and where:
            raise InputError(f"{exc.message} ({where})", file=source, field=field) from None
        raise InputError(exc.message, file=source, field=field or where) from None
    except ReaderError as exc:
        line, col = _line_col(text, exc.position)
        ch = exc.character
        what = f"#x{ord(ch):04x}" if isinstance(ch, str) else f"#x{int(ch):02x}"
        raise InputError(
            f"YAML syntax error: unacceptable character {what} (control characters are not allowed; a binary file?)",
            file=source,
            field=f"line {line}, column {col}",
        ) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = str(getattr(exc, "problem", None) or (str(exc).splitlines() or ["invalid YAML"])[0])
        if len(problem) > 160:
            problem = problem[:157] + "..."
        raise InputError(f"YAML syntax error: {problem}", file=source, field=_where(mark) or "YAML") from None
    except RecursionError:
        raise InputError(f"nested too deeply (at most {MAX_DEPTH} levels)", file=source) from None
    finally:
        if loader is not None:
            loader.dispose()


def _line_col(text: str, position: int) -> tuple[int, int]:
    before = text[: max(0, position)]
    line = before.count("\n") + 1
    return line, position - (before.rfind("\n") + 1) + 1


def read_text(path: str | os.PathLike[str], source: str | None = None, field: str | None = None) -> str:
    """The UTF-8 text of a YAML input file, at most :data:`MAX_FILE_BYTES` bytes (:func:`powergrasp.files.read_text`).

    Raises:
        InputError: missing, not a regular file, unreadable, too large, binary or not UTF-8.
    """
    return files.read_text(path, kind="YAML text file", max_bytes=MAX_FILE_BYTES, source=source, field=field)


def decode_yaml_text(data: bytes, source: str) -> str:
    """The checks of :func:`read_text` on bytes already read (standard input: at most :data:`MAX_FILE_BYTES` + 1)."""
    return files.decode_text(data, kind="YAML text file", max_bytes=MAX_FILE_BYTES, source=source)


def read_yaml(path: str | os.PathLike[str], source: str | None = None) -> Any:
    """:func:`read_text` then :func:`load_yaml`."""
    src = str(path) if source is None else source
    return load_yaml(read_text(path, src), src)
