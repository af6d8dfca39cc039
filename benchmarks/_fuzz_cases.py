"""The inputs of benchmarks/fuzz_inputs.py: the shipped files it starts from, the edge
cases, the text mutations, and the damaged checkpoints (with the small checkpoint they are
made from)."""

from __future__ import annotations

import io
import json
import os
import random
import tempfile
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = ROOT / "src" / "normrl" / "institutions"

# (institution, domain, grounding) triples as the library ships them
SETTINGS = [("store.yaml", "store-3.domain.yaml", "store-3.grounding.yaml"),
            ("store.yaml", "store-13.domain.yaml", "store-13.grounding.yaml"),
            ("store-basic.yaml", "store-3.domain.yaml", "store-basic.grounding.yaml"),
            ("store-basic.yaml", "factory.domain.yaml", "factory-basic.grounding.yaml"),
            ("store.yaml", "factory.domain.yaml", "factory.grounding.yaml"),
            ("market.yaml", "market-3.domain.yaml", "market.grounding.yaml"),
            ("courtesy.yaml", "market-13.domain.yaml", "courtesy-market.grounding.yaml")]

YAML_TOKENS = ["&a ", "*a", "&a [*a]", "[", "]", "{", "}", ": ", "- ", "? ", ",", "'", '"', "|",
               ">", "#", "\t", "\n", "\r", "\x00", "\x85", "\u2028", "\ufeff", "---\n", "...\n",
               "%YAML 1.1\n", "%TAG ! tag:x,2000:\n", "!!python/object/apply:os.system ['true']",
               "!!binary aGVsbG8=", "!!str ", "!!map ", "!!set ", "<<: *a\n", "~", "null", "true",
               "1e999", "-1", "0x1F", ".nan", "Käufer", "é", "_x", "1abc", "a-b", "mustUse(",
               "before((", ")", "))", "(Buyer, Pay, PayPlace)", "mustUse(Buyer, GetGoods, Goods)",
               "norms: []\n", "roles: []\n", "grounding: {}\n", "classes: {has: []}\n",
               "institution: X\n", "domain: X\n", "a" * 300, "[" * 100, "{" * 100]
JSON_TOKENS = ["{", "}", "[", "]", '"', ",", ":", "\\u0000", "\\ud800", "NaN", "Infinity", "-0",
               "1e309", "true", "null", '"robby"', '"forward"', '"active"', '"used"', '"at"',
               "[[", "]]", "\n", "\x00", "\xff", "[" * 1000, '"' + "x" * 1000 + '"']


def is_key(leaf) -> bool:
    import jax

    return jax.dtypes.issubdtype(leaf.dtype, jax.dtypes.prng_key)


def checkpoint_tree(seed: int = 0):
    import jax
    import jax.numpy as jnp

    key = jax.random.PRNGKey(seed)
    return {"w": jax.random.normal(key, (8, 4)), "b": jnp.arange(4, dtype=jnp.float32),
            "step": jnp.int32(7), "key": key, "typed_key": jax.random.key(seed),
            "done": jnp.array([True, False, True]), "ns": jnp.zeros((2, 5), jnp.int8)}


def checkpoint_header() -> dict:
    from normrl.train.config import TrainConfig

    config = TrainConfig(out="runs/fuzz", precision="float32", hidden=(8,), num_envs=8,
                         num_steps=16, minibatch_size=64, total_steps=512)
    return {"config": config.to_json(), "updates": 2, "env_steps": 2 * config.batch_size,
            "wall_seconds": 12.5, "norms": ["mustUse(Buyer, GetGoods, Goods)"],
            "observation_size": 40, "num_actions": 7, "view": config.view}


def checkpoint_original():
    """The template, the original leaves as numpy, and the header as load returns it."""
    import jax
    import numpy as np

    tree = checkpoint_tree()
    leaves = [np.asarray(jax.random.key_data(x) if is_key(x) else x)
              for x in jax.tree.leaves(tree)]
    header = dict(checkpoint_header(), format="normrl-checkpoint-1", leaves=len(leaves))
    return checkpoint_tree(1), leaves, header


def checkpoint_bytes() -> bytes:
    from normrl.train.checkpoint import save_checkpoint

    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory) / "checkpoint.npz"
        save_checkpoint(path, checkpoint_tree(), checkpoint_header())
        return path.read_bytes()


def _mutate_text(rng: random.Random, data: bytes, tokens: list[str], others: list[bytes]) -> bytes:
    text = bytearray(data)
    for _ in range(rng.randint(1, 4)):
        choice = rng.randrange(9)
        at = rng.randrange(len(text) + 1)
        if choice == 0 and text:  # flip a byte
            text[min(at, len(text) - 1)] = rng.randrange(256)
        elif choice == 1:  # insert a token
            text[at:at] = rng.choice(tokens).encode("utf-8", "surrogatepass")
        elif choice == 2 and text:  # delete a span
            text[at:at + rng.randint(1, 12)] = b""
        elif choice in (3, 4):  # lines: duplicate, delete, swap
            lines = bytes(text).split(b"\n")
            i, j = rng.randrange(len(lines)), rng.randrange(len(lines))
            if choice == 3:
                lines.insert(j, lines[i])
            else:
                lines[i], lines[j] = lines[j], lines[i]
            text = bytearray(b"\n".join(lines))
        elif choice == 5:  # splice a line from another shipped file
            other = rng.choice(others).split(b"\n")
            lines = bytes(text).split(b"\n")
            lines.insert(rng.randrange(len(lines) + 1), rng.choice(other))
            text = bytearray(b"\n".join(lines))
        elif choice == 6 and text:  # misspell a name: drop, double or change a character
            at = min(at, len(text) - 1)
            if chr(text[at]).isalpha():
                text[at:at + 1] = rng.choice([b"", bytes([text[at]]) * 2,
                                              bytes([rng.randrange(97, 123)])])
        elif choice == 7:  # truncate
            text = text[:at]
        else:  # change the indentation of a line
            lines = bytes(text).split(b"\n")
            i = rng.randrange(len(lines))
            lines[i] = b" " * rng.randint(0, 6) + lines[i].lstrip()
            text = bytearray(b"\n".join(lines))
    return bytes(text)


def _alias_bomb(levels: int) -> str:
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    lines += [f"a{n}: &a{n} [{', '.join([f'*a{n - 1}'] * 9)}]" for n in range(1, levels)]
    return "\n".join(lines) + "\n"


def edge_cases(kind: str, original: bytes) -> list[bytes]:
    """Inputs a hostile but fair user would try first."""
    text = original.decode("utf-8")
    near_mb = 2**20 - 64
    cases = ["", "\ufeff", " \n\t\n", "null", "[]", "{}", "~", "'x'", "institution: &x [*x]",
             "[" * 490, "{" * 490, "- " * 490, "a:\n" + "  " * 200 + "b: c", _alias_bomb(9),
             "grounding:\n  roles: " + _alias_bomb(9).replace("\n", " "),
             text + "\n---\n" + text, text.replace(":", ": &x", 1), "x: " + "a" * near_mb,
             "[" + "a, " * (near_mb // 3) + "]", "# " + "c" * near_mb, text * 3,
             text.replace("norms:", "norms: []\nold_norms:"), text + "\nunknown_key: 1\n",
             text + "\ngrounding_typo: {}\n", text.replace("e", "é"), text.replace("\n", "\r"),
             text.replace("\n", "\r\n"), text.replace("  ", "\t")]
    if kind == "setting" and name_is_combined(text):
        cases += big_settings()
    if kind == "trajectory":
        cases += ["{}\n", "[]\n", '{"active": [["robby", "forward"]]}' * 1000,
                  "[" * 100_000, '{"active": ' + "[" * 10_000 + "]" * 10_000 + "}\n",
                  '{"active": [["robby", "forward"]], "active": []}\n',
                  '{"active": [["\\ud800", "forward"]]}\n', '{"active": NaN}\n',
                  ('{"active": [["robby", "forward"]]}\n' * 20_000)]
    out = [case.encode("utf-8", "surrogatepass") for case in cases]
    out += [b"\xff\xfe" + original, original[:len(original) // 2] + b"\x80\x81",
            bytes(range(256)), b"\x00" * 1000]
    return out


def name_is_combined(text: str) -> bool:
    return "domain:" in text and "grounding:" in text and "norms:" in text


def big_settings(names: int = 6000) -> list[str]:
    """Settings near the value limit whose checks would be quadratic if written naively:
    a wide domain (its affordance table), many norms (their duplicate check), many agents
    per role (admissibility)."""
    agents = ", ".join(f"a{i}" for i in range(names))
    behaviors = ", ".join(f"b{i}" for i in range(names))
    wide = (f"institution: I\nroles: [R]\nacts: [K]\narts: [A]\nnorms: ['mustUse(R, K, A)']\n"
            f"domain: d\nagents: [{agents}]\nbehaviors: [{behaviors}]\nobjects: [o]\n"
            f"can: {{a0: [b0]}}\ngrounding: {{roles: {{R: [{agents}]}}, acts: {{K: [b0]}}, "
            "arts: {A: [o]}}\n")
    arts = ", ".join(f"A{i}" for i in range(names))
    norms = "\n".join(f"  - before((R, K, A), (R, K, A{i}))" for i in range(names))
    many = (f"institution: I\nroles: [R]\nacts: [K]\narts: [A, {arts}]\nnorms:\n{norms}\n"
            "domain: d\nagents: [a]\nbehaviors: [b]\nobjects: [o]\ncan: {a: [b]}\n"
            "grounding: {roles: {R: [a]}, acts: {K: [b]}, arts: {A: [o]}}\n")
    return [wide, many, many.replace("A0))", "A0))\n" + norms.splitlines()[0], 1)]


def text_inputs(count: int, rng: random.Random):
    """``count`` (kind, name, bytes) text inputs: the edge cases first, then mutations."""
    sources = _text_sources()
    everything = [data for _, _, data in sources]
    jobs = [(kind, name, case) for kind, name, data in sources for case in edge_cases(kind, data)]
    if len(jobs) > count // 2:  # a small run still mutates: half of it at most is edge cases
        jobs = rng.sample(jobs, count // 2)
    while len(jobs) < count:
        kind, name, data = rng.choice(sources)
        tokens = JSON_TOKENS if kind == "trajectory" else YAML_TOKENS
        jobs.append((kind, name, _mutate_text(rng, data, tokens, everything)))
    return jobs


def _text_sources() -> list[tuple[str, str, bytes]]:
    institutions = sorted({t[0] for t in SETTINGS})
    domains = sorted({t[1] for t in SETTINGS})
    groundings = sorted({t[2] for t in SETTINGS})
    store = b"\n".join((SHIPPED / name).read_bytes() for name in SETTINGS[0])
    return ([("institution", n, (SHIPPED / n).read_bytes()) for n in institutions]
            + [("domain", n, (SHIPPED / n).read_bytes()) for n in domains]
            + [("grounding", n, (SHIPPED / n).read_bytes()) for n in groundings]
            + [("setting", "ride.yaml", (ROOT / "examples" / "taxi" / "ride.yaml").read_bytes()),
               ("setting", "store.setting.yaml", store),
               ("trajectory", "store-robby.jsonl",
                (ROOT / "examples" / "store-robby.jsonl").read_bytes())])


def checkpoint_inputs(count: int, rng: random.Random, original: bytes):
    """``count`` (bytes, edited) damaged checkpoints; ``edited`` marks those rewritten with a
    valid CRC (a hand-edited header or member), which may load and differ."""
    fields = _zip_fields(original)
    jobs = []
    for index in range(count):
        choice = index % 10
        data = bytearray(original)
        if choice < 4:  # random bytes anywhere
            for _ in range(rng.randint(1, 8)):
                data[rng.randrange(len(data))] = rng.randrange(256)
        elif choice < 7:  # one zip header field one value off, or random
            start, size = rng.choice(fields)
            value = int.from_bytes(data[start:start + size], "little")
            value = rng.choice([value + 1, value - 1, value ^ (1 << rng.randrange(8 * size)),
                                rng.randrange(256 ** size), 0, 256 ** size - 1]) % 256 ** size
            data[start:start + size] = value.to_bytes(size, "little")
        elif choice == 7:  # truncated, or with bytes inserted or appended
            action = rng.randrange(3)
            at = rng.randrange(len(data))
            if action == 0:
                data = data[:at]
            elif action == 1:
                data[at:at] = os.urandom(rng.randint(1, 64))
            else:
                data += os.urandom(rng.randint(1, 64))
        else:  # a member rewritten with a valid CRC: the JSON header or an array's .npy header
            jobs.append((_edited(bytes(data), rng), True))
            continue
        jobs.append((bytes(data), False))
    return jobs


HEADER_EDITS = [
    lambda h, r: h.pop("config"), lambda h, r: h.pop("leaves"), lambda h, r: h.pop("updates"),
    lambda h, r: h["config"].update(hidden="abc"), lambda h, r: h["config"].update(hidden=[-5]),
    lambda h, r: h["config"].update(hidden=[]), lambda h, r: h.update(updates="many"),
    lambda h, r: h.update(updates=-1), lambda h, r: h.update(updates=10**30),
    lambda h, r: h.update(leaves=10**9), lambda h, r: h.update(leaves=3),
    lambda h, r: h.update(env_steps=1), lambda h, r: h.update(wall_seconds=float("nan")),
    lambda h, r: h.update(norms="x"), lambda h, r: h.update(view=3),
    lambda h, r: h.update(observation_size=0), lambda h, r: h["config"].update(seeds=0),
    lambda h, r: h["config"].update(lr="fast"), lambda h, r: h["config"].update(env=None),
    lambda h, r: h["config"].update(typo_field=1), lambda h, r: h["config"].update(view="side"),
    lambda h, r: h["config"].update(precision="float64"), lambda h, r: h.update(format="other"),
    lambda h, r: h.update(config=[1, 2]), lambda h, r: h["config"].update(anneal_lr=1),
    lambda h, r: h["config"].update(goods="battery"), lambda h, r: h.update(wall_seconds=99.0),
]


def _edited(original: bytes, rng: random.Random) -> bytes:
    import numpy as np

    source = zipfile.ZipFile(io.BytesIO(original))
    members = {name: source.read(name) for name in source.namelist()}
    if rng.random() < 0.6:  # the JSON header, edited by hand
        header = json.loads(np.load(io.BytesIO(members["header.npy"])).tobytes())
        if rng.random() < 0.8:
            rng.choice(HEADER_EDITS)(header, rng)
            text = json.dumps(header)
        else:
            text = json.dumps(header)
            at = rng.randrange(len(text))
            text = text[:at] + rng.choice(['"', "{", "}", ",", "[" * 5000, "\\", "1e999"]) \
                + text[at + 1:]
        stream = io.BytesIO()
        np.save(stream, np.frombuffer(text.encode(), np.uint8))
        members["header.npy"] = stream.getvalue()
    else:  # an array's .npy header: another shape, dtype, order, version or garbage
        name = rng.choice([n for n in members if n.startswith("leaf_")])
        raw = bytearray(members[name])
        end = 10 + int.from_bytes(raw[8:10], "little")
        head = raw[10:end].decode("latin1")
        head = rng.choice([head.replace("(", "(2, ", 1), head.replace("<f4", "<f8"),
                           head.replace("<f4", "|O"), head.replace("False", "True"),
                           head.replace("'shape': (", "'shape': (-1, "), head[:-5] + "(((",
                           head.replace("}", "'extra': 1}"), head.replace("'", '"')])
        encoded = head.encode("latin1")
        raw = raw[:8] + len(encoded).to_bytes(2, "little") + encoded + raw[end:]
        if rng.random() < 0.2:
            raw[6] = rng.choice([2, 3, 9])  # .npy format version
        members[name] = bytes(raw)
    stream = io.BytesIO()
    with zipfile.ZipFile(stream, "w") as target:
        for name, data in members.items():
            target.writestr(name, data)
    return stream.getvalue()


def _zip_fields(data: bytes) -> list[tuple[int, int]]:
    """(offset, size) of every field of every local and central zip header (and the end
    record): version, flags, compression method, CRC, sizes, name and extra lengths, offsets."""
    fields = []
    local = [(4, 2), (6, 2), (8, 2), (10, 2), (12, 2), (14, 4), (18, 4), (22, 4), (26, 2),
             (28, 2)]
    central = [(4, 2), (6, 2), (8, 2), (10, 2), (16, 4), (20, 4), (24, 4), (28, 2), (30, 2),
               (32, 2), (34, 2), (38, 4), (42, 4)]
    end = [(4, 2), (6, 2), (8, 2), (10, 2), (12, 4), (16, 4), (20, 2)]
    for signature, layout in ((b"PK\x03\x04", local), (b"PK\x01\x02", central),
                              (b"PK\x05\x06", end), (b"PK\x06\x06", [(24, 8), (32, 8), (40, 8),
                                                                     (48, 8)])):
        at = data.find(signature)
        while at >= 0:
            fields += [(at + offset, size) for offset, size in layout]
            at = data.find(signature, at + 1)
    return fields
