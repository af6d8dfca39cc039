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
    for match in _TOKEN.finditer(text):  # every character but trailing whitespace is matched
        kind = match.lastgroup
        token, start = match.group(kind), match.start(kind)
        if kind == "name":
            if not is_name(token):
                raise NotationError(f"'{token}' is not a valid name ({NAME_RULE})", start)
            tokens.append(Token("name", token, start))
        elif kind == "punct":
            tokens.append(Token(token, token, start))
        else:
            raise NotationError(f"unexpected character '{token}'", start)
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
