"""YAML loading that keeps line and column of every value.

``yaml.compose`` with the safe loader builds a node tree without constructing any
Python object, so loading a user file never runs code; every node carries its
start mark, which the loaders turn into ``file:line:col`` in their errors.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from normrl.errors import NormrlError


@dataclass(frozen=True)
class Located:
    """A scalar, sequence or mapping from a YAML file with the position it starts at."""

    value: Any
    path: str
    line: int
    column: int
    quoted: bool = False

    def error(self, cls: type[NormrlError], message: str, column_offset: int = 0) -> NormrlError:
        return cls(message, self.path, self.line, self.column + column_offset)


def _convert(node: yaml.Node, path: str) -> Located:
    line, column = node.start_mark.line + 1, node.start_mark.column + 1
    if isinstance(node, yaml.ScalarNode):
        value = node.value
        quoted = node.style in ("'", '"')
        if not quoted and node.tag == "tag:yaml.org,2002:null":
            value = None
        return Located(value, path, line, column, quoted)
    if isinstance(node, yaml.SequenceNode):
        return Located([_convert(item, path) for item in node.value], path, line, column)
    if isinstance(node, yaml.MappingNode):
        mapping: dict[str, tuple[Located, Located]] = {}
        for key_node, value_node in node.value:
            key = _convert(key_node, path)
            if not isinstance(key.value, str):
                raise NormrlError("a mapping key must be a plain name", path, key.line, key.column)
            if key.value in mapping:
                raise NormrlError(f"duplicate key '{key.value}'", path, key.line, key.column)
            mapping[key.value] = (key, _convert(value_node, path))
        return Located(mapping, path, line, column)
    raise NormrlError("unsupported YAML node", path, line, column)  # pragma: no cover


def load_located(path: str | Path, error_cls: type[NormrlError] = NormrlError) -> Located:
    """Parse a YAML file into :class:`Located` nodes; YAML errors name the file, line and column."""
    path = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise error_cls(f"cannot read file: {exc.strerror or exc}", path) from None
    return load_located_text(text, path, error_cls)


def load_located_text(text: str, path: str = "<string>",
                      error_cls: type[NormrlError] = NormrlError) -> Located:
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        problem = exc.problem or exc.context or "invalid YAML"
        if mark is None:
            raise error_cls(f"YAML syntax error: {problem}", path) from None
        raise error_cls(f"YAML syntax error: {problem}", path, mark.line + 1,
                        mark.column + 1) from None
    except yaml.YAMLError as exc:
        raise error_cls(f"YAML syntax error: {exc}", path) from None
    if node is None:
        raise error_cls("the file is empty; expected a YAML mapping", path, 1, 1)
    return _convert(node, path)


def expect_mapping(node: Located, cls: type[NormrlError], what: str) -> dict[str, tuple[Located, Located]]:
    if not isinstance(node.value, dict):
        raise node.error(cls, f"expected a mapping for {what}")
    return node.value


def expect_names(node: Located, cls: type[NormrlError], what: str) -> list[Located]:
    """A list of plain names (``[a, b]``); a single name is accepted as a one-element list."""
    items = node.value if isinstance(node.value, list) else [node]
    for item in items:
        if not isinstance(item.value, str) or not item.value.strip():
            raise item.error(cls, f"expected a name in {what}")
        if not _is_identifier(item.value):
            raise item.error(cls, f"'{item.value}' in {what} is not a valid name "
                                  "(letters, digits, '_' and '-', starting with a letter)")
    return items


def _is_identifier(text: str) -> bool:
    return text[:1].isalpha() and all(ch.isalnum() or ch in "_-" for ch in text)
