"""YAML reading with line numbers, duplicate-key detection and a canonical hash.

PyYAML silently keeps the last of two duplicate keys and forgets where a value came from.
:func:`load` composes the node graph itself and returns :class:`Node` objects that remember
the line of every mapping key and sequence item, so the model can report
``openrov.yaml:42: error: controllers.distance.rules.cells.Z: ...``.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from . import limits
from .errors import FuzzygenError


@dataclass
class Node:
    """A YAML value with its source position.

    ``value`` is a plain scalar (str, int, float, bool, None), a ``dict[str, Node]`` or a
    ``list[Node]``. ``line`` is 1-based; ``path`` is the dotted field path from the root.
    """

    value: Any
    line: int
    path: str
    file: str
    tag: str = ""
    key_lines: dict[str, int] = field(default_factory=dict)
    key_line: int = 0   # line of the key this value belongs to (0 for the root and list items)

    # -- navigation -----------------------------------------------------------------------
    def error(self, message: str, line: int | None = None, path: str | None = None) -> FuzzygenError:
        """Make an error pointing at this node (or at ``path``/``line`` below it)."""
        return FuzzygenError(message, file=self.file, line=line or self.line, field=path or self.path or "<root>")

    @property
    def is_map(self) -> bool:
        return isinstance(self.value, dict)

    @property
    def is_seq(self) -> bool:
        return isinstance(self.value, list)

    def expect_map(self, what: str = "a mapping") -> dict[str, "Node"]:
        if not self.is_map:
            raise self.error(f"expected {what}, got {describe(self)}")
        return self.value

    def expect_seq(self, what: str = "a list") -> list["Node"]:
        if not self.is_seq:
            raise self.error(f"expected {what}, got {describe(self)}")
        return self.value

    def get(self, key: str) -> "Node | None":
        return self.expect_map().get(key)

    def require(self, key: str) -> "Node":
        node = self.expect_map().get(key)
        if node is None:
            raise self.error(f"missing required field '{key}'", line=self.key_line or self.line,
                             path=_join(self.path, key))
        return node

    def check_keys(self, allowed: set[str] | frozenset[str]) -> None:
        """Reject keys outside ``allowed``, naming the closest allowed spelling."""
        for key, node in self.expect_map().items():
            if key not in allowed:
                hint = _closest(key, allowed)
                extra = f" (did you mean '{hint}'?)" if hint else ""
                raise FuzzygenError(
                    f"unknown field '{key}'{extra}; allowed: {', '.join(sorted(allowed))}",
                    file=self.file, line=self.key_lines.get(key, node.line), field=node.path)

    # -- typed scalars --------------------------------------------------------------------
    def as_str(self) -> str:
        if self.is_map or self.is_seq or self.value is None or isinstance(self.value, bool):
            raise self.error(f"expected a string, got {describe(self)}")
        return str(self.value)

    def as_number(self) -> float:
        v = self.value
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.error(f"expected a number, got {describe(self)}")
        f = float(v)
        if f != f or f in (float("inf"), float("-inf")):
            raise self.error(f"expected a finite number, got {v}")
        return f

    def as_int(self) -> int:
        v = self.value
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.error(f"expected an integer, got {describe(self)}")
        return int(v)

    def as_bool(self) -> bool:
        if not isinstance(self.value, bool):
            raise self.error(f"expected true or false, got {describe(self)}")
        return self.value

    def plain(self) -> Any:
        """The value as plain Python data (for hashing and export)."""
        if self.is_map:
            return {k: v.plain() for k, v in self.value.items()}
        if self.is_seq:
            return [v.plain() for v in self.value]
        return self.value


def describe(node: Node) -> str:
    """Short human description of a node's type and value for error messages."""
    v = node.value
    if isinstance(v, dict):
        return "a mapping"
    if isinstance(v, list):
        return "a list"
    if v is None:
        return "nothing (null)"
    if isinstance(v, bool):
        return f"a boolean ({str(v).lower()})"
    if isinstance(v, (int, float)):
        return f"a number ({v})"
    return f"the string '{v}'"


def _join(path: str, key: str | int) -> str:
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else key


def _closest(word: str, options: set[str] | frozenset[str]) -> str | None:
    import difflib

    match = difflib.get_close_matches(word, sorted(options), n=1, cutoff=0.6)
    return match[0] if match else None


class _Loader(yaml.SafeLoader):
    """SafeLoader that keeps YAML's own scalar typing but builds :class:`Node` trees.

    Dates stay strings (``description: 2024-05-01``); composition stops at
    :data:`~fuzzygen.limits.MAX_DEPTH` levels, conversion at :data:`~fuzzygen.limits.MAX_NODES`
    nodes (aliases counted at every use), and only plain scalars, lists and mappings are accepted.
    """

    yaml_implicit_resolvers = {
        k: [(tag, rx) for tag, rx in v if tag != "tag:yaml.org,2002:timestamp"]
        for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()}

    def __init__(self, stream) -> None:
        super().__init__(stream)
        self._depth = 0
        self._nodes = 0
        self._file = "<string>"

    def compose_node(self, parent, index):  # noqa: D102 - bounded recursion
        self._depth += 1
        try:
            if self._depth > limits.MAX_DEPTH:
                mark = self.peek_event().start_mark
                raise FuzzygenError(f"nesting deeper than {limits.MAX_DEPTH} levels", file=self._file,
                                    line=mark.line + 1)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


_PLAIN_TAGS = frozenset(f"tag:yaml.org,2002:{t}" for t in ("str", "int", "float", "bool", "null", "seq", "map"))


def _convert(loader: _Loader, node: yaml.Node, path: str, file: str, depth: int = 0) -> Node:
    line = node.start_mark.line + 1
    loader._nodes += 1
    if loader._nodes > limits.MAX_NODES:
        raise FuzzygenError(f"more than {limits.MAX_NODES:,} values (aliases count at every use)",
                            file=file, line=line, field=path or "<root>")
    if depth > limits.MAX_DEPTH:
        raise FuzzygenError(f"nesting deeper than {limits.MAX_DEPTH} levels (a recursive alias?)",
                            file=file, line=line, field=path or "<root>")
    if node.tag not in _PLAIN_TAGS:
        raise FuzzygenError(f"YAML tag '{node.tag.replace('tag:yaml.org,2002:', '!!')}' is not supported "
                            "(plain scalars, lists and mappings only)", file=file, line=line, field=path or "<root>")
    if isinstance(node, yaml.MappingNode):
        if any(k.tag == "tag:yaml.org,2002:merge" for k, _ in node.value):
            raise FuzzygenError("merge keys ('<<') are not supported", file=file, line=line, field=path or "<root>")
        out: dict[str, Node] = {}
        key_lines: dict[str, int] = {}
        for key_node, value_node in node.value:
            if not isinstance(key_node, yaml.ScalarNode) or key_node.tag not in _PLAIN_TAGS:
                raise FuzzygenError("mapping keys must be plain names", file=file,
                                    line=key_node.start_mark.line + 1, field=path or "<root>")
            key = _scalar(loader, key_node, path, file)
            if not isinstance(key, (str, int, float, bool)) or isinstance(key, bool):
                raise FuzzygenError("mapping keys must be plain names", file=file,
                                    line=key_node.start_mark.line + 1, field=path or "<root>")
            key = str(key)
            kline = key_node.start_mark.line + 1
            if key in out:
                raise FuzzygenError(
                    f"duplicate key '{key}' (first defined on line {key_lines[key]})",
                    file=file, line=kline, field=_join(path, key))
            key_lines[key] = kline
            out[key] = _convert(loader, value_node, _join(path, key), file, depth + 1)
            out[key].key_line = kline
        return Node(out, line, path, file, node.tag, key_lines)
    if isinstance(node, yaml.SequenceNode):
        items = [_convert(loader, item, _join(path, i), file, depth + 1) for i, item in enumerate(node.value)]
        return Node(items, line, path, file, node.tag)
    return Node(_scalar(loader, node, path, file), line, path, file, node.tag)


def _scalar(loader: _Loader, node: yaml.ScalarNode, path: str, file: str):
    if node.tag == "tag:yaml.org,2002:int" and len(node.value) > limits.MAX_INT_DIGITS:
        raise FuzzygenError(f"integer literal of {len(node.value)} characters is too long",
                            file=file, line=node.start_mark.line + 1, field=path or "<root>")
    try:
        return loader.construct_object(node, deep=True)
    except (ValueError, OverflowError) as exc:
        raise FuzzygenError(f"invalid {node.tag.rsplit(':', 1)[-1]} '{node.value[:40]}': {exc}",
                            file=file, line=node.start_mark.line + 1, field=path or "<root>") from None


def load(path: str | Path) -> Node:
    """Read a YAML file into a :class:`Node` tree.

    Raises
    ------
    FuzzygenError
        If the file is missing, unreadable, not YAML, uses anchors across documents,
        or repeats a key within a mapping.
    """
    p = Path(path)
    name = str(path)
    limits.check_size(p)
    try:
        data = p.read_bytes()
        text = data.decode("utf-8")
    except FileNotFoundError:
        raise FuzzygenError("no such file", file=name) from None
    except IsADirectoryError:
        raise FuzzygenError("is a directory, expected a YAML file", file=name) from None
    except UnicodeDecodeError as exc:
        raise FuzzygenError(f"not UTF-8 text ({exc.reason} at byte {exc.start})", file=name,
                            line=data.count(b"\n", 0, exc.start) + 1) from None
    except OSError as exc:
        raise FuzzygenError(f"cannot read: {exc.strerror}", file=name) from None
    return loads(text, name)


def loads(text: str, name: str = "<string>") -> Node:
    """Parse YAML text (see :func:`load`)."""
    if len(text) > limits.MAX_FILE_BYTES:
        raise FuzzygenError(f"the text is {len(text):,} characters; the limit is {limits.MAX_FILE_BYTES:,}",
                            file=name, line=1)
    limits.check_text(text, name)
    loader = _Loader(text)
    loader._file = name
    try:
        root = loader.get_single_node()
        if root is None:
            raise FuzzygenError("the file is empty", file=name, line=1)
        return _convert(loader, root, "", name)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark else None
        msg = exc.problem or str(exc)
        if exc.context:
            msg = f"{exc.context}, {msg}"
        raise FuzzygenError(f"invalid YAML: {msg}", file=name, line=line) from None
    except yaml.YAMLError as exc:
        raise FuzzygenError(f"invalid YAML: {exc}", file=name, line=1) from None
    except RecursionError:
        raise FuzzygenError(f"nesting too deep to read", file=name, line=1) from None
    finally:
        loader.dispose()


def canonical_json(data: Any) -> str:
    """Canonical text of plain data: sorted keys, no whitespace, floats via repr."""
    return json.dumps(data, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=False)


def canonical_hash(node: Node) -> str:
    """SHA-256 (hex) of the canonicalised document: comments, key order and layout don't count."""
    return hashlib.sha256(canonical_json(node.plain()).encode("ascii")).hexdigest()
