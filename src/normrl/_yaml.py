"""YAML loading that keeps line and column of every value.

``yaml.compose`` with the safe loader builds a node tree without constructing any
Python object, so loading a user file never runs code; every node carries its
start mark, which the loaders turn into ``file:line:col`` in their errors.
"""

from __future__ import annotations

from dataclasses import dataclass, field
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
    # a scalar's text as written in the file (quotes, block header and line breaks included),
    # so a position inside its value can be traced back to the file even when it spans lines
    source: str | None = field(default=None, repr=False, compare=False)
    style: str | None = None  # the scalar's style ("'", '"', "|", ">") or "flow" for [...] / {...}

    def error(self, cls: type[NormrlError], message: str, column_offset: int = 0) -> NormrlError:
        return cls(message, self.path, self.line, self.column + column_offset)

    def error_at(self, cls: type[NormrlError], message: str, offset: int) -> NormrlError:
        """An error at character ``offset`` of this scalar's value."""
        line, column = self.position(offset)
        return cls(message, self.path, line, column)

    def position(self, offset: int) -> tuple[int, int]:
        """(line, column) in the file of character ``offset`` of this scalar's value."""
        fallback = (self.line, self.column + (1 if self.quoted else 0) + offset)
        if self.source is None or not isinstance(self.value, str):
            return fallback
        index = _source_index(self.value, self.source, _content_start(self.source, self.style),
                              offset)
        if index is None:  # escapes or doubled quotes: the value is not a copy of the source
            return fallback
        before = self.source[:index]
        breaks = before.count("\n")
        if not breaks:
            return self.line, self.column + index
        return self.line + breaks, index - before.rfind("\n")


def _content_start(source: str, style: str | None) -> int:
    if style in ("|", ">"):  # the text starts on the line after the block header
        newline = source.find("\n")
        return len(source) if newline < 0 else newline + 1
    return 1 if style in ("'", '"') else 0


def _source_index(value: str, source: str, start: int, offset: int) -> int | None:
    """Index in ``source`` of ``value[offset]``, matching their non-blank characters in order.

    YAML folds line breaks and indentation of a scalar into spaces but keeps every other
    character, so the n-th non-blank character of the value is the n-th of the source.
    """
    position, last_value, last_source = start, None, start
    for index in range(min(offset + 1, len(value))):
        char = value[index]
        if char.isspace():
            continue
        while position < len(source) and source[position].isspace():
            position += 1
        if position >= len(source) or source[position] != char:
            return None
        last_value, last_source = index, position
        position += 1
    if last_value is None:
        return start + offset
    return last_source + (offset - last_value)


def _convert(node: yaml.Node, path: str, text: str, error_cls: type[NormrlError]) -> Located:
    line, column = node.start_mark.line + 1, node.start_mark.column + 1
    if isinstance(node, yaml.ScalarNode):
        value = node.value
        quoted = node.style in ("'", '"')
        if not quoted and node.tag == "tag:yaml.org,2002:null":
            value = None
        source = text[node.start_mark.index:node.end_mark.index]
        return Located(value, path, line, column, quoted, source, node.style)
    style = "flow" if getattr(node, "flow_style", False) else None
    if isinstance(node, yaml.SequenceNode):
        return Located([_convert(item, path, text, error_cls) for item in node.value], path, line,
                       column, style=style)
    if isinstance(node, yaml.MappingNode):
        mapping: dict[str, tuple[Located, Located]] = {}
        for key_node, value_node in node.value:
            key = _convert(key_node, path, text, error_cls)
            if not isinstance(key.value, str):
                raise key.error(error_cls, "expected a plain name as a mapping key")
            if key.value in mapping:
                first = mapping[key.value][0]
                raise key.error(error_cls, f"duplicate key '{key.value}' (first at line "
                                           f"{first.line})")
            mapping[key.value] = (key, _convert(value_node, path, text, error_cls))
        return Located(mapping, path, line, column, style=style)
    raise error_cls("unsupported YAML node", path, line, column)  # pragma: no cover


def load_located(path: str | Path, error_cls: type[NormrlError] = NormrlError) -> Located:
    """Parse a YAML file into :class:`Located` nodes; YAML errors name the file, line and column."""
    path = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise error_cls(f"cannot read file: {exc.strerror or exc}", path) from None
    except UnicodeDecodeError as exc:
        line, column = _line_column(exc.object, exc.start)
        raise error_cls(f"not UTF-8 text (invalid byte 0x{exc.object[exc.start]:02x}); expected "
                        "a UTF-8 YAML file", path, line, column) from None
    return load_located_text(text, path, error_cls)


def load_located_text(text: str, path: str = "<string>",
                      error_cls: type[NormrlError] = NormrlError) -> Located:
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as exc:
        raise _syntax_error(exc, path, error_cls) from None
    except yaml.reader.ReaderError as exc:  # a control character: PyYAML gives only its index
        before = text[:exc.position]
        raise error_cls(f"YAML syntax error: unacceptable character #x{exc.character:04x} "
                        f"({exc.reason})", path, before.count("\n") + 1,
                        exc.position - before.rfind("\n")) from None
    except yaml.YAMLError as exc:  # pragma: no cover - every YAMLError PyYAML raises is above
        raise error_cls(f"YAML syntax error: {exc}", path, 1, 1) from None
    if node is None:
        raise error_cls("the file is empty; expected a YAML mapping", path, 1, 1)
    return _convert(node, path, text, error_cls)


def _syntax_error(exc: yaml.MarkedYAMLError, path: str,
                  error_cls: type[NormrlError]) -> NormrlError:
    mark = exc.problem_mark or exc.context_mark
    message = f"YAML syntax error: {exc.problem or exc.context or 'invalid YAML'}"
    context = exc.context_mark
    # an unclosed bracket or quote is reported where YAML gave up, often lines later;
    # naming where the construct started points at the real mistake
    if exc.problem and exc.context and context is not None and mark is not None \
            and (context.line, context.column) != (mark.line, mark.column):
        message += f" ({exc.context} started at line {context.line + 1}, column " \
                   f"{context.column + 1})"
    if mark is None:  # pragma: no cover - PyYAML marks every syntax error
        return error_cls(message, path, 1, 1)
    return error_cls(message, path, mark.line + 1, mark.column + 1)


def _line_column(data: bytes, index: int) -> tuple[int, int]:
    """1-based line and column of byte ``index`` (columns counted in bytes)."""
    line = data.count(b"\n", 0, index) + 1
    return line, index - (data.rfind(b"\n", 0, index) + 1) + 1


def describe(value: Any) -> str:
    """What a converted YAML value is, for "expected X, got Y" messages."""
    if value is None:
        return "nothing"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return "a list"
    return f"'{value}'" if value.strip() else "an empty name"


def expect_mapping(node: Located, cls: type[NormrlError], what: str) -> dict[str, tuple[Located, Located]]:
    if not isinstance(node.value, dict):
        raise node.error(cls, f"expected a mapping for {what}, got {describe(node.value)}")
    return node.value


def expect_names(node: Located, cls: type[NormrlError], what: str) -> list[Located]:
    """A list of plain names (``[a, b]``); a single name is accepted as a one-element list."""
    items = node.value if isinstance(node.value, list) else [node]
    for item in items:
        if not isinstance(item.value, str) or not item.value.strip():
            raise item.error(cls, f"expected a name or a list of names in {what}, "
                                  f"got {describe(item.value)}")
        if not _is_identifier(item.value):
            raise item.error(cls, f"'{item.value}' in {what} is not a valid name "
                                  "(letters, digits, '_' and '-', starting with a letter)")
    return items


def _is_identifier(text: str) -> bool:
    return text[:1].isalpha() and all(ch.isalnum() or ch in "_-" for ch in text)


def nested_section(node: Located, section: str) -> Located | None:
    """The mapping under ``section`` when a setting file nests it (``institution: {name: ...}``),
    with its ``name`` key read as the section's name key; None for a flat file."""
    if not isinstance(node.value, dict) or section not in node.value:
        return None
    inner = node.value[section][1]
    if not isinstance(inner.value, dict):
        return None
    mapping = {(section if key == "name" else key): entry for key, entry in inner.value.items()}
    return Located(mapping, inner.path, inner.line, inner.column)
