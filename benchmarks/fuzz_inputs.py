"""Mutate the shipped input files and count how normrl's loaders take them.

    python benchmarks/fuzz_inputs.py [--inputs 20000] [--checkpoints 10000] [--seed 0]
                                     [--timeout 5] [--json FILE] [--examples 5]

Kinds: institution, domain, grounding and setting files (the shipped YAML under
institutions/ and examples/taxi/), a trajectory (examples/store-robby.jsonl) and a training
checkpoint (a small one written here with a real run's header). Each input is the shipped
file after one to four random mutations (bytes flipped, inserted or deleted, lines
duplicated, swapped or spliced from another file, names misspelt, YAML and JSON tokens
dropped in), or one of a fixed list of edge cases (anchors and aliases, deep nesting, alias
bombs, an empty norm list, invalid UTF-8, files near 1 MB); checkpoints also get damaged zip
and ``.npy`` headers, and hand-edited JSON headers written with a valid CRC.

Each input runs through the real loader in a worker process and is counted as:

- accepted: it loaded (a checkpoint: and equals the original, unless it was hand-edited);
- clean error: a :class:`NormrlError` of one line naming the file (``unlocated`` counts those
  of text files without a line number);
- crash: any other exception, or an error of several lines or naming no file;
- hang: no answer within ``--timeout`` seconds (the worker is killed and restarted);
- silently different: a checkpoint with damaged bytes that loaded but differs from the
  original.

Exit status 1 if there is any crash, hang or silently different load. The worker of the
text kinds runs under a 1 GiB address-space limit, so an input that would grow memory
without bound shows up as a crash (MemoryError) rather than filling the machine.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import random
import sys
import tempfile
import time
import traceback
import zipfile
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = ROOT / "src" / "normrl" / "institutions"
TEXT_KINDS = ("institution", "domain", "grounding", "setting", "trajectory")
MEMORY_LIMIT = 2**30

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


# --------------------------------------------------------------------------------------------
# the worker: one input at a time through the real loaders

def _worker(connection, kinds: str) -> None:
    if kinds == "text":
        try:
            import resource

            resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))
        except (ImportError, ValueError, OSError):
            pass
    directory = Path(tempfile.mkdtemp(prefix="normrl-fuzz-"))
    state: dict = {}
    while True:
        try:
            job = connection.recv()
        except EOFError:
            return
        if job is None:
            return
        kind, name, data, edited = job
        path = directory / name
        path.write_bytes(data)
        connection.send(_classify(kind, path, edited, state))
        path.unlink()


def _classify(kind: str, path: Path, edited: bool, state: dict) -> tuple[str, str]:
    from normrl.errors import NormrlError

    try:
        same = _load(kind, path, state)
    except NormrlError as exc:
        text = str(exc)
        # an error may rightly point into a shipped file the mutated one is loaded with
        named = [str(f) for f in _files(kind, path) if str(f) in text]
        if "\n" in text or "\r" in text or not named:
            return "crash", f"{type(exc).__name__} not one line naming the file: {text[:300]!r}"
        located = kind == "checkpoint" or any(
            text.startswith(f"{name}:") and text[len(name) + 1:].split(":", 1)[0].isdigit()
            for name in named)
        return ("clean" if located else "unlocated"), text.replace(str(path), path.name)
    except BaseException as exc:  # noqa: BLE001 - what the fuzzer is here to find
        frame = traceback.extract_tb(exc.__traceback__)[-1]
        where = f"{Path(frame.filename).name}:{frame.lineno}"
        return "crash", f"{type(exc).__name__} at {where}: {str(exc)[:300]}"
    if same is False:
        return ("edited" if edited else "silent"), "loaded, and differs from the original"
    return "accepted", ""


def _files(kind: str, path: Path) -> list[Path]:
    """The files an input of ``kind`` is loaded with: the mutated one first."""
    stem = path.name.split("~", 1)[1]
    if kind == "institution":
        triple = next(t for t in SETTINGS if t[0] == stem)
        return [path, SHIPPED / triple[1], SHIPPED / triple[2]]
    if kind == "grounding":
        triple = next(t for t in SETTINGS if t[2] == stem)
        return [SHIPPED / triple[0], SHIPPED / triple[1], path]
    if kind == "setting" and stem == "ride.yaml":
        return [path, ROOT / "examples" / "taxi" / "taxi.domain.yaml"]
    return [path]


def _load(kind: str, path: Path, state: dict) -> bool | None:
    """Load ``path`` as ``kind``; for a checkpoint, whether it equals the original."""
    if kind == "checkpoint":
        return _load_checkpoint(path, state)
    from normrl.domain import load_domain
    from normrl.institution.loader import load_institution
    from normrl.semantics.timeline import read_trajectory
    from normrl.setting import load_setting

    files = _files(kind, path)
    if kind == "institution":
        load_institution(path)
        load_setting(*files)
    elif kind == "domain":
        load_domain(path)
    elif kind in ("grounding", "setting"):
        load_setting(*files)
    else:
        if "domain" not in state:
            state["domain"] = load_domain(SHIPPED / "store-3.domain.yaml")
        read_trajectory(path, state["domain"], progress=False)
    return None


def _load_checkpoint(path: Path, state: dict) -> bool:
    import numpy as np

    from normrl.train.checkpoint import load_checkpoint, read_header

    if "template" not in state:
        state["template"], state["original"], state["header"] = checkpoint_original()
    header = read_header(path)
    tree, loaded_header = load_checkpoint(path, state["template"], schema=True)
    import jax

    leaves = [np.asarray(jax.random.key_data(x) if _is_key(x) else x)
              for x in jax.tree.leaves(tree)]
    return (header == state["header"] == loaded_header
            and len(leaves) == len(state["original"])
            and all(a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
                    for a, b in zip(leaves, state["original"])))


def _is_key(leaf) -> bool:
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
    leaves = [np.asarray(jax.random.key_data(x) if _is_key(x) else x)
              for x in jax.tree.leaves(tree)]
    header = dict(checkpoint_header(), format="normrl-checkpoint-1", leaves=len(leaves))
    return checkpoint_tree(1), leaves, header


def checkpoint_bytes() -> bytes:
    from normrl.train.checkpoint import save_checkpoint

    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory) / "checkpoint.npz"
        save_checkpoint(path, checkpoint_tree(), checkpoint_header())
        return path.read_bytes()


# --------------------------------------------------------------------------------------------
# inputs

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
    import io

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


# --------------------------------------------------------------------------------------------
# running

class Pool:
    """One worker process; a job that takes longer than ``timeout`` kills and replaces it."""

    def __init__(self, kinds: str, timeout: float):
        self.kinds, self.timeout = kinds, timeout
        self.context = multiprocessing.get_context("spawn")
        self._start()

    def _start(self) -> None:
        self.connection, child = self.context.Pipe()
        self.process = self.context.Process(target=_worker, args=(child, self.kinds), daemon=True)
        self.process.start()
        child.close()

    def run(self, job, timeout: float | None = None) -> tuple[str, str, float]:
        start = time.perf_counter()
        self.connection.send(job)
        if self.connection.poll(timeout or self.timeout):
            try:
                outcome, detail = self.connection.recv()
                return outcome, detail, time.perf_counter() - start
            except EOFError:
                pass
        else:
            self.process.kill()
            self.process.join()
            self._start()
            return "hang", f"no answer in {self.timeout:g} s", time.perf_counter() - start
        self.process.join()  # the worker died (a signal, or the memory limit in C code)
        code = self.process.exitcode
        self._start()
        return "crash", f"the worker died (exit {code})", time.perf_counter() - start

    def close(self) -> None:
        try:
            self.connection.send(None)
        except OSError:
            pass
        self.process.join(5)
        if self.process.is_alive():
            self.process.kill()


def fuzz(inputs: int = 20000, checkpoints: int = 10000, seed: int = 0, timeout: float = 5.0,
         examples: int = 5, log=None) -> dict:
    """Run the fuzzer; returns the counts (overall and per kind), the slowest input and a
    few examples of each outcome."""
    rng = random.Random(seed)
    counts: dict[str, Counter] = {}
    samples: dict[str, list[str]] = {}
    slowest = (0.0, "")

    def record(kind: str, outcome: str, detail: str, seconds: float, name: str) -> None:
        nonlocal slowest
        counts.setdefault(kind, Counter())[outcome] += 1
        if outcome != "accepted" and len(samples.setdefault(outcome, [])) < examples:
            samples[outcome].append(f"{kind} {name}: {detail}")
        if seconds > slowest[0]:
            slowest = (seconds, f"{kind} {name}")

    started = time.perf_counter()
    if inputs:
        pool = Pool("text", timeout)
        try:
            pool.run(("domain", "warm~x", b"{}", False), timeout=120)  # imports, off the clock
            for number, (kind, name, data) in enumerate(text_inputs(inputs, rng), start=1):
                outcome, detail, seconds = pool.run((kind, f"{number:06d}~{name}", data, False))
                record(kind, outcome, detail, seconds, f"#{number} ({name}, {len(data):,} bytes)")
                if log and number % 1000 == 0:
                    log(f"{number:,} text inputs, {time.perf_counter() - started:.0f} s")
        finally:
            pool.close()
    if checkpoints:
        original = checkpoint_bytes()
        pool = Pool("checkpoint", timeout)
        try:
            pool.run(("checkpoint", "warm~checkpoint.npz", original, False), timeout=300)
            jobs = checkpoint_inputs(checkpoints, rng, original)
            for number, (data, edited) in enumerate(jobs, start=1):
                outcome, detail, seconds = pool.run(
                    ("checkpoint", f"{number:06d}~checkpoint.npz", data, edited))
                record("checkpoint", outcome, detail, seconds, f"#{number}")
                if log and number % 1000 == 0:
                    log(f"{number:,} checkpoints, {time.perf_counter() - started:.0f} s")
        finally:
            pool.close()
    total = sum(counts.values(), Counter())
    return {"inputs": inputs, "checkpoints": checkpoints, "seed": seed, "timeout_s": timeout,
            "total": dict(total), "by_kind": {k: dict(v) for k, v in counts.items()},
            "slowest_s": round(slowest[0], 3), "slowest": slowest[1],
            "wall_s": round(time.perf_counter() - started, 1), "examples": samples}


def failures(result: dict) -> int:
    return sum(result["total"].get(k, 0) for k in ("crash", "hang", "silent"))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--inputs", type=int, default=20000, help="text inputs (default 20000)")
    parser.add_argument("--checkpoints", type=int, default=10000,
                        help="damaged checkpoints (default 10000)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timeout", type=float, default=5.0, help="seconds before a hang")
    parser.add_argument("--examples", type=int, default=5, help="examples kept per outcome")
    parser.add_argument("--json", metavar="FILE", help="also write the result as JSON")
    args = parser.parse_args(argv)
    log = lambda line: print(line, file=sys.stderr, flush=True)  # noqa: E731
    result = fuzz(args.inputs, args.checkpoints, args.seed, args.timeout, args.examples, log)
    print(f"{'kind':12} {'accepted':>9} {'clean':>7} {'unlocated':>9} {'edited':>7} "
          f"{'crash':>6} {'hang':>5} {'silent':>6}")
    for kind, c in [*result["by_kind"].items(), ("all", result["total"])]:
        print(f"{kind:12} {c.get('accepted', 0):9,} {c.get('clean', 0):7,} "
              f"{c.get('unlocated', 0):9,} {c.get('edited', 0):7,} {c.get('crash', 0):6,} "
              f"{c.get('hang', 0):5,} {c.get('silent', 0):6,}")
    print(f"slowest input: {result['slowest_s']} s ({result['slowest']}); "
          f"wall {result['wall_s']} s")
    for outcome, lines in result["examples"].items():
        print(f"{outcome}:")
        for line in lines:
            print(f"  {line}")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    return 1 if failures(result) else 0


if __name__ == "__main__":
    sys.exit(main())
