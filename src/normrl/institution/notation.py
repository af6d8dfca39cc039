"""The paper's norm notation: ``mustUse(Buyer, GetGoods, Goods)``,
``before((Buyer, GetGoods, Goods), (Buyer, Pay, PayPlace))``.

A small hand-written tokenizer and recursive-descent parser, so every error can point
at the column of the offending token.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from normrl._yaml import NAME_RULE, is_name

# a word is any run of name characters; is_name then applies the one naming rule to it
_TOKEN = re.compile(r"\s*(?:(?P<name>\w[\w\-]*)|(?P<punct>[(),])|(?P<bad>\S))")


@dataclass(frozen=True)
class Token:
    kind: str  # "name", "(", ")", ",", "end"
    text: str
    offset: int  # 0-based column inside the norm text


@dataclass(frozen=True)
class ParsedTriple:
    parts: tuple[Token, Token, Token]


@dataclass(frozen=True)
class ParsedNorm:
    qualifier: Token
    triples: tuple[ParsedTriple, ...]


class NotationError(Exception):
    def __init__(self, message: str, offset: int):
        super().__init__(message)
        self.message = message
        self.offset = offset


def tokenize(text: str) -> list[Token]:
    tokens: list[Token] = []
    position = 0
    while position < len(text):
        match = _TOKEN.match(text, position)
        if match is None:  # only trailing whitespace is left
            break
        if match.group("name"):
            word = match.group("name")
            if not is_name(word):
                raise NotationError(f"'{word}' is not a valid name ({NAME_RULE})",
                                    match.start("name"))
            tokens.append(Token("name", word, match.start("name")))
        elif match.group("punct"):
            tokens.append(Token(match.group("punct"), match.group("punct"), match.start("punct")))
        else:
            raise NotationError(f"unexpected character '{match.group('bad')}'", match.start("bad"))
        position = match.end()
    tokens.append(Token("end", "", len(text.rstrip())))
    return tokens


class _Parser:
    def __init__(self, text: str):
        self.tokens = tokenize(text)
        self.position = 0

    def peek(self) -> Token:
        return self.tokens[self.position]

    def take(self, kind: str, expected: str) -> Token:
        token = self.peek()
        if token.kind != kind:
            found = "the end of the norm" if token.kind == "end" else f"'{token.text}'"
            raise NotationError(f"expected {expected}, found {found}", token.offset)
        self.position += 1
        return token

    def triple_parts(self) -> ParsedTriple:
        role = self.take("name", "a role")
        self.take(",", "',' after the role")
        act = self.take("name", "an act")
        self.take(",", "',' after the act")
        target = self.take("name", "an art or a role")
        return ParsedTriple((role, act, target))

    def norm(self) -> ParsedNorm:
        qualifier = self.take("name", "a qualifier name such as mustUse or before")
        self.take("(", f"'(' after {qualifier.text}")
        triples: list[ParsedTriple] = []
        if self.peek().kind == "(":
            while True:
                self.take("(", "'(' opening a triple")
                triples.append(self.triple_parts())
                self.take(")", "')' closing the triple (a triple has exactly three parts)")
                if self.peek().kind != ",":
                    break
                self.take(",", "','")
        else:
            triples.append(self.triple_parts())
            if self.peek().kind == ",":  # the usual slip: a fourth part
                raise NotationError(f"expected ')' closing {qualifier.text}(...), found ','; a "
                                    "triple has exactly three parts (role, act, art or role)",
                                    self.peek().offset)
        self.take(")", f"')' closing {qualifier.text}(...)")
        self.take("end", "the end of the norm")
        return ParsedNorm(qualifier, tuple(triples))


def parse_norm_text(text: str) -> ParsedNorm:
    """Parse one norm; raises :class:`NotationError` with a 0-based column offset."""
    return _Parser(text).norm()
