"""YAML loading that keeps line and column of every value.

``yaml.compose`` with the safe loader builds a node tree without constructing any
Python object, so loading a user file never runs code; every node carries its
start mark, which the loaders turn into ``file:line:col`` in their errors.
"""

from __future__ import annotations

import os
import re
import stat
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from normrl.errors import NormrlError, did_you_mean, expected_one_of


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


# Limits that keep any file cheap to load: a setting file is a few levels deep and a few
# hundred nodes, so these leave room for big domains while a hostile file stops early.
MAX_DEPTH = 64
MAX_NODES = 20_000
MAX_BYTES = 4 * 2**20


# PyYAML's own parser words its errors best but parses about 15x slower than libyaml's:
# it reads files up to this size, libyaml (where installed) the bigger ones
PURE_PYTHON_BYTES = 32 * 2**10


def _parser_class(size: int) -> type:
    if size <= PURE_PYTHON_BYTES:
        return yaml.SafeLoader
    return getattr(yaml, "CSafeLoader", yaml.SafeLoader)


_NULL = yaml.resolver.Resolver()


def _is_null(event: yaml.ScalarEvent) -> bool:
    return event.implicit[0] and _NULL.resolve(yaml.ScalarNode, event.value,
                                               event.implicit) == "tag:yaml.org,2002:null"


def _build(text: str, path: str, error_cls: type[NormrlError]) -> Located | None:
    """The document's nodes as :class:`Located`, built from PyYAML's event stream.

    Working from events rather than ``yaml.compose`` keeps the builder iterative (no
    recursion however deep the file nests) and lets it stop at the first anchor or alias, at
    :data:`MAX_DEPTH` and at :data:`MAX_NODES`, before anything is expanded.
    """
    stack: list[list] = []  # [Located being built, pending key (mappings)]
    root: Located | None = None
    nodes = 0
    documents = 0

    def fail(message: str, mark) -> NormrlError:
        return error_cls(message, path, mark.line + 1, mark.column + 1)

    def attach(node: Located) -> None:
        nonlocal root
        if not stack:
            root = node
            return
        frame = stack[-1]
        parent = frame[0]
        if isinstance(parent.value, list):
            parent.value.append(node)
        elif frame[1] is None:
            if not isinstance(node.value, str):
                raise node.error(error_cls, "expected a plain name as a mapping key")
            frame[1] = node
        else:
            key, frame[1] = frame[1], None
            if key.value in parent.value:
                first = parent.value[key.value][0]
                raise key.error(error_cls, f"duplicate key '{key.value}' (first at line "
                                           f"{first.line})")
            parent.value[key.value] = (key, node)

    for event in yaml.parse(text, Loader=_parser_class(len(text))):
        if isinstance(event, yaml.DocumentStartEvent):
            documents += 1
            if documents > 1:
                raise fail("expected a single document, found a second one (a '---' line)",
                           event.start_mark)
            continue
        if isinstance(event, yaml.AliasEvent):
            raise fail(f"YAML aliases are not supported (found '*{event.anchor}'); write the "
                       "value out again", event.start_mark)
        if isinstance(event, yaml.NodeEvent):
            if event.anchor is not None:
                raise fail(f"YAML anchors are not supported (found '&{event.anchor}'); a "
                           "setting file never needs them", event.start_mark)
            nodes += 1
            if nodes > MAX_NODES:
                raise fail(f"too many values: the limit is {MAX_NODES:,} scalars, lists and "
                           "mappings", event.start_mark)
        mark = event.start_mark
        line, column = mark.line + 1, mark.column + 1
        if isinstance(event, yaml.ScalarEvent):
            style = event.style or None
            quoted = style in ("'", '"')
            value = None if not quoted and _is_null(event) else event.value
            source = text[mark.index:event.end_mark.index]
            attach(Located(value, path, line, column, quoted, source, style))
        elif isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            if len(stack) >= MAX_DEPTH:
                raise fail(f"nested too deeply: the limit is {MAX_DEPTH} levels of lists and "
                           "mappings", mark)
            style = "flow" if event.flow_style else None
            empty: list | dict = [] if isinstance(event, yaml.SequenceStartEvent) else {}
            stack.append([Located(empty, path, line, column, style=style), None])
        elif isinstance(event, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
            attach(stack.pop()[0])
    return root


def load_located(path: str | Path, error_cls: type[NormrlError] = NormrlError) -> Located:
    """Parse a YAML file into :class:`Located` nodes; YAML errors name the file, line and column."""
    path = str(path)
    data = read_bounded(path, error_cls)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line, column = _line_column(exc.object, exc.start)
        raise error_cls(f"not UTF-8 text (invalid byte 0x{exc.object[exc.start]:02x}); expected "
                        "a UTF-8 YAML file", path, line, column) from None
    return load_located_text(text, path, error_cls)


def read_bounded(path: str, error_cls: type[NormrlError], limit: int = MAX_BYTES) -> bytes:
    """A regular file's bytes, refusing one over ``limit`` (and a pipe or device, which could
    block or never end) before reading it."""
    try:
        with open(path, "rb") as handle:
            if not stat.S_ISREG(os.fstat(handle.fileno()).st_mode):
                raise error_cls("not a regular file", path)
            data = handle.read(limit + 1)
    except OSError as exc:
        raise error_cls(f"cannot read file: {exc.strerror or exc}", path) from None
    if len(data) > limit:
        raise error_cls(f"the file is too big (over {limit:,} bytes)", path)
    return data


def load_located_text(text: str, path: str = "<string>",
                      error_cls: type[NormrlError] = NormrlError) -> Located:
    if len(text) > MAX_BYTES:
        raise error_cls(f"the text is too big ({len(text):,} characters; the limit is "
                        f"{MAX_BYTES:,})", path)
    try:
        node = _build(text, path, error_cls)
    except yaml.MarkedYAMLError as exc:
        raise _syntax_error(exc, path, error_cls) from None
    except yaml.reader.ReaderError as exc:  # a control character: PyYAML gives only its index
        before = text[:exc.position]
        raise error_cls(f"YAML syntax error: unacceptable character #x{exc.character:04x} "
                        f"({exc.reason})", path, before.count("\n") + 1,
                        exc.position - before.rfind("\n")) from None
    except yaml.YAMLError as exc:  # pragma: no cover - every YAMLError PyYAML raises is above
        raise error_cls(f"YAML syntax error: {exc}", path, 1, 1) from None
    except UnicodeEncodeError as exc:  # a lone surrogate, only possible in a Python string
        before = text[:exc.start]
        raise error_cls("not valid Unicode text (a lone surrogate character)", path,
                        before.count("\n") + 1, exc.start - before.rfind("\n")) from None
    if node is None:
        raise error_cls("the file is empty; expected a YAML mapping", path, 1, 1)
    return node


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
        if not is_name(item.value):
            raise item.error(cls, f"'{item.value}' in {what} is not a valid name ({NAME_RULE})")
    return items


# One rule for every name, in the lists of a file and in the norm notation alike.
NAME_RULE = "letters, digits, '_' and '-', starting with a letter; any script's letters count"


_NAME_CHARACTERS = re.compile(r"[\w-]+")  # \w: what str.isalnum() accepts, and '_'


def is_name(text: str) -> bool:
    return text[:1].isalpha() and _NAME_CHARACTERS.fullmatch(text) is not None


# the top-level keys of each section; a setting file holds all three side by side
SECTION_KEYS = {"institution": ("institution", "roles", "acts", "arts", "norms"),
                "domain": ("domain", "agents", "behaviors", "objects", "can", "classes"),
                "grounding": ("grounding",)}


def refuse_unknown_keys(mapping: dict[str, tuple[Located, Located]], section: str,
                        cls: type[NormrlError]) -> None:
    """Refuse a key that belongs to no section; in a setting file that holds other sections
    too, the suggestions cover theirs, since a typo may be meant for them."""
    own = SECTION_KEYS[section]
    others = tuple(key for name, keys in SECTION_KEYS.items() if name != section for key in keys)
    known = own + (others if set(mapping) & set(others) else ())
    for key, (key_node, _) in mapping.items():
        if key not in own and key not in others:
            raise key_node.error(cls, f"unknown key '{key}'{did_you_mean(key, known)}; "
                                      f"{expected_one_of(known)}")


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
