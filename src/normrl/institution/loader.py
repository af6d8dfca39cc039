"""Reading an institution from YAML, with errors that name file:line:column.

```yaml
institution: Store
roles: [Buyer]
acts: [GetGoods, Pay]
arts: [Goods, PayPlace]
norms:
  - mustUse(Buyer, GetGoods, Goods)
  - before((Buyer, GetGoods, Goods), (Buyer, Pay, PayPlace))
```
"""

from __future__ import annotations

from pathlib import Path

from normrl._yaml import (SECTION_KEYS, Located, describe, expect_mapping, expect_names,
                          load_located, load_located_text, nested_section, refuse_unknown_keys)
from normrl.errors import SpecError, did_you_mean, expected_one_of
from normrl.institution.model import Institution, Norm, Triple
from normrl.institution.notation import NotationError, ParsedNorm, Token, parse_norm_text
from normrl.semantics.qualifiers import get_qualifier, registered_qualifiers



def load_institution(path: str | Path) -> Institution:
    """Load an institution file (or the ``institution`` section of a setting file)."""
    return institution_from_node(load_located(path, SpecError))


def parse_institution(text: str, path: str = "<string>") -> Institution:
    return institution_from_node(load_located_text(text, path, SpecError))


def institution_from_node(node: Located) -> Institution:
    mapping = expect_mapping(node, SpecError, "an institution")
    nested = nested_section(node, "institution")
    if nested is not None:
        return institution_from_node(nested)
    return _institution_from_section(node, mapping)


def _institution_from_section(node: Located, mapping) -> Institution:
    refuse_unknown_keys(mapping, "institution", SpecError)
    required_keys = SECTION_KEYS["institution"]
    for required in required_keys:
        if required not in mapping:
            raise node.error(SpecError, f"missing key '{required}' in the institution; an "
                                        f"institution needs {', '.join(required_keys)}")
    name = mapping["institution"][1]
    if not isinstance(name.value, str):
        raise name.error(SpecError, "expected the institution's name")

    seen: dict[str, tuple[str, Located]] = {}
    declared: dict[str, tuple[str, ...]] = {}
    for kind, key in (("role", "roles"), ("act", "acts"), ("art", "arts")):
        names = []
        for item in expect_names(mapping[key][1], SpecError, key):
            if item.value in seen:
                other_kind, other = seen[item.value]
                raise item.error(SpecError, f"duplicate name '{item.value}': already declared as "
                                            f"{other_kind} at line {other.line}")
            seen[item.value] = (kind, item)
            names.append(item.value)
        declared[key] = tuple(names)

    norms_node = mapping["norms"][1]
    if not isinstance(norms_node.value, list):
        raise norms_node.error(SpecError, "expected a list of norms under 'norms'")
    if not norms_node.value:  # nothing to adhere to: refused rather than adhered to trivially
        raise norms_node.error(SpecError, "an institution needs at least one norm; 'norms' is "
                                          "empty")
    kinds = {name: kind for name, (kind, _) in seen.items()}
    in_flow = norms_node.style == "flow"
    norms = tuple(_norm_from_node(item, kinds, in_flow) for item in norms_node.value)
    seen_norms: set[Norm] = set()
    for norm in norms:
        if norm in seen_norms:
            raise SpecError(f"duplicate norm {norm}", norms_node.path, norm.line, norm.column)
        seen_norms.add(norm)
    return Institution(name.value, declared["roles"], declared["acts"], declared["arts"], norms,
                       path=node.path)


def _norm_from_node(node: Located, kinds: dict[str, str], in_flow: bool = False) -> Norm:
    if not isinstance(node.value, str):
        # an unquoted norm containing ': ' becomes a mapping; say how to keep it a string
        hint = " (quote a norm that contains ': ')" if isinstance(node.value, dict) else ""
        raise node.error(SpecError, "expected a norm such as mustUse(Buyer, GetGoods, Goods), "
                                    f"got {describe(node.value)}{hint}")
    text = node.value

    def fail(message: str, offset: int) -> SpecError:
        return node.error_at(SpecError, message, offset)

    try:
        parsed: ParsedNorm = parse_norm_text(text)
    except NotationError as exc:
        # YAML splits an unquoted norm at its commas inside [...]: say so, not just "expected"
        hint = ("; inside [...] quote each norm, or list the norms one per line with '- '"
                if in_flow and not node.quoted else "")
        raise fail(f"{exc.message} in norm '{text}'{hint}", exc.offset) from None

    qualifier = get_qualifier(parsed.qualifier.text)
    if qualifier is None:
        names = list(registered_qualifiers())
        raise fail(f"unknown qualifier '{parsed.qualifier.text}'"
                   f"{did_you_mean(parsed.qualifier.text, names)}; {expected_one_of(names)}",
                   parsed.qualifier.offset)
    if len(parsed.triples) != qualifier.arity:
        word = "triple" if qualifier.arity == 1 else "triples"
        raise fail(f"{qualifier.name} takes {qualifier.arity} {word}, got {len(parsed.triples)}; "
                   f"expected {_written_form(qualifier.name, qualifier.arity)}",
                   parsed.qualifier.offset)

    def check(token: Token, allowed: tuple[str, ...], position: str) -> str:
        kind = kinds.get(token.text)
        wanted = " or ".join(allowed)
        if kind is None:
            candidates = [n for n, k in kinds.items() if k in allowed]
            raise fail(f"unknown {wanted} '{token.text}'{did_you_mean(token.text, candidates)} "
                       f"in {position}", token.offset)
        if kind not in allowed:
            raise fail(f"expected {'an' if wanted[0] in 'aeiou' else 'a'} {wanted} in {position}, "
                       f"found {kind} '{token.text}' (a triple is (role, act, art or role))",
                       token.offset)
        return token.text

    triples = []
    for number, triple in enumerate(parsed.triples, start=1):
        role, act, target = triple.parts
        where = f"triple {number}" if qualifier.arity > 1 else "the triple"
        triples.append(Triple(check(role, ("role",), f"the first place of {where}"),
                              check(act, ("act",), f"the second place of {where}"),
                              check(target, ("art", "role"), f"the third place of {where}")))
    return Norm(qualifier.name, tuple(triples), node.line, node.column)


def _written_form(qualifier: str, arity: int) -> str:
    """How a norm of this arity is written, e.g. ``before((role, act, art), (role, act, art))``."""
    if arity == 1:
        return f"{qualifier}(role, act, art)"
    return f"{qualifier}({', '.join(['(role, act, art)'] * arity)})"
