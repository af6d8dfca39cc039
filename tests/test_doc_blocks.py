"""Every runnable code block of README.md and docs/ runs, and shows what it prints.

The convention, for whoever writes a page: a block is a fenced block; an HTML comment on the
line just above its opening fence tells this test what to do with it.

* ``python`` blocks run by default, in order, one namespace per page, in a scratch
  directory that links every top-level entry of the repository (so ``institutions/...`` and
  ``examples/...`` resolve and nothing is written into the checkout).
* ``console`` blocks (a transcript: ``$ `` lines are commands, the lines after each its
  output) run by default too, each command in bash in the page's scratch directory, and
  what it prints is compared line by line (trailing spaces ignored) with the lines shown;
  the exit status is not checked, since a page may show a failing command.
* ``bash`` and ``sh`` blocks run only when marked ``<!-- doc-test: run -->``, as one
  ``bash -e`` script in the page's scratch directory, and must exit 0.
* ``<!-- doc-test: needs MODULE ... -->``: the page's remaining blocks are skipped, saying
  so, where a module (an optional extra) is not installed.
* ``<!-- doc-test: skip REASON -->`` leaves a block out; the reason is required (an install
  step, a multi-hour run, a fragment of the caller's code...).
* ``<!-- doc-test: smaller OLD => NEW; OLD2 => NEW2 -->`` runs the block (any language;
  it implies ``run``) with each OLD replaced by NEW: how a long run is run with a smaller
  budget. Each OLD must occur in the block.

Several markers may share one comment, separated by `` | ``. Blocks of other languages
(yaml, json, ...) are data, never run.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
FENCE = re.compile(r"^(?:<!--\s*doc-test:\s*(?P<marker>.*?)\s*-->\n)?```(?P<lang>[\w-]*)\n"
                   r"(?P<body>.*?)^```\s*$", re.S | re.M)
SHELL = ("bash", "sh", "console")


@dataclass
class Block:
    page: Path
    line: int
    lang: str
    body: str
    markers: dict[str, str]

    @property
    def where(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"

    @property
    def runs(self) -> bool:
        if "skip" in self.markers:
            return False
        if self.lang in ("python", "console"):
            return True
        return self.lang in SHELL and ("run" in self.markers or "smaller" in self.markers)

    def source(self) -> str:
        text = self.body
        for pair in filter(None, (p.strip() for p in self.markers.get("smaller", "").split(";"))):
            old, new = (s.strip() for s in pair.split("=>"))
            assert old in text, f"{self.where}: 'smaller' names {old!r}, not in the block"
            text = text.replace(old, new)
        return text


def parse_markers(comment: str | None, where: str) -> dict[str, str]:
    markers = {}
    for part in filter(None, (p.strip() for p in (comment or "").split("|"))):
        name, _, value = part.partition(" ")
        if name not in ("run", "skip", "smaller", "needs"):
            raise AssertionError(f"{where}: unknown doc-test marker {name!r}")
        if name == "skip" and not value.strip():
            raise AssertionError(f"{where}: 'skip' needs a reason")
        markers[name] = value.strip()
    return markers


def pages() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def blocks(page: Path) -> list[Block]:
    text = page.read_text()
    found = []
    for match in FENCE.finditer(text):
        line = text[:match.start("lang")].count("\n") + 1
        where = f"{page.relative_to(ROOT)}:{line}"
        found.append(Block(page, line, match.group("lang"), match.group("body"),
                           parse_markers(match.group("marker"), where)))
    return found


@pytest.fixture
def scratch(tmp_path, monkeypatch):
    """A directory that looks like the checkout's root, for a page's blocks to run in."""
    for entry in ROOT.iterdir():
        if not entry.name.startswith(".") and entry.name != "runs":
            (tmp_path / entry.name).symlink_to(entry)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def run_python(block: Block, namespace: dict) -> None:
    code = compile(block.source(), block.where, "exec")
    with contextlib.redirect_stdout(io.StringIO()):
        exec(code, namespace)  # noqa: S102 - the repository's own documentation


def run_shell(block: Block, cwd: Path) -> None:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [
        str(ROOT / "src"), os.environ.get("PYTHONPATH")]))}
    bin_dir = str(Path(sys.executable).parent)  # `normrl` and `python` of this interpreter
    env["PATH"] = bin_dir + os.pathsep + env.get("PATH", "")
    if block.lang != "console":
        result = subprocess.run(["bash", "-e", "-c", block.source()], cwd=cwd, env=env,
                                capture_output=True, text=True, timeout=900)
        assert result.returncode == 0, f"{block.where}: {result.stderr[-3000:]}"
        return
    command, shown = None, []

    def check():
        result = subprocess.run(["bash", "-c", command], cwd=cwd, env=env,
                                capture_output=True, text=True, timeout=900)
        printed = [line.rstrip() for line in (result.stdout + result.stderr).splitlines()]
        assert printed == [line.rstrip() for line in shown], \
            f"{block.where}: `{command}` printed\n" + "\n".join(printed)

    for line in block.source().splitlines():
        if line.startswith("$ "):
            if command is not None:
                check()
            command, shown = line[2:], []
        else:
            shown.append(line)
    if command is not None:
        check()


PAGES = [page for page in pages() if any(b.runs for b in blocks(page))]


@pytest.mark.parametrize("page", PAGES, ids=[str(p.relative_to(ROOT)) for p in PAGES])
def test_the_pages_blocks_run(page, scratch, monkeypatch):
    from normrl.semantics import builtins, qualifiers

    # a page starts from a fresh session's qualifiers: it registers its own, as a user would
    qualifiers.registered_qualifiers()
    builtin = {q.name.lower() for q in builtins.BUILTINS}
    for name in [name for name in qualifiers._REGISTRY if name not in builtin]:
        monkeypatch.delitem(qualifiers._REGISTRY, name)
    namespace: dict = {"__name__": "__doc_block__"}
    for block in blocks(page):
        if not block.runs:
            continue
        for module in block.markers.get("needs", "").split():
            pytest.importorskip(module, reason=f"{block.where} needs {module}")
        if block.lang == "python":
            run_python(block, namespace)
        else:
            run_shell(block, scratch)


def test_every_marker_is_known_and_every_smaller_applies():
    """Parsing every page checks its markers; a skipped block says why."""
    for page in pages():
        for block in blocks(page):
            if block.runs:
                block.source()
            if block.lang == "python" and "skip" in block.markers:
                assert block.markers["skip"], block.where


def test_the_collector_sees_marked_and_unmarked_blocks(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("text\n\n```python\nx = 1\n```\n\n<!-- doc-test: skip an install step -->\n"
                    "```bash\npip install foo\n```\n\n<!-- doc-test: smaller 1000 => 10 -->\n"
                    "```bash\necho 1000\n```\n\n```bash\nrm -rf /nowhere\n```\n")
    global ROOT
    saved, ROOT = ROOT, tmp_path
    try:
        found = blocks(page)
    finally:
        ROOT = saved
    assert [(b.lang, b.runs) for b in found] == [("python", True), ("bash", False),
                                                 ("bash", True), ("bash", False)]
    assert found[2].source() == "echo 10\n"


def test_sb3_is_installed_from_a_clone_with_the_cpu_torch_step_first(root):
    """Where docs/adapters-sb3-rllib.md introduces Stable-Baselines3, the install lines are
    those of a clone, quoted, after the CPU build of torch, as CI installs them (.ci/run)."""
    page = root / "docs" / "adapters-sb3-rllib.md"
    text = page.read_text()
    section = text[text.index("## Stable-Baselines3"):]
    section = section[:section.index("\n## ", 1)]
    install = next(b for b in blocks(page)
                   if b.lang == "bash" and b.body in section)
    lines = [line.split("#")[0].strip() for line in install.body.splitlines()]
    assert lines[0].startswith('pip install "torch') and lines[1] == 'pip install -e ".[gym,sb3]"'
    assert section.index(install.body) < section.index("from stable_baselines3 import PPO")
    ci = (root / ".ci" / "run").read_text()
    assert lines[0].split()[-1] in ci  # the same pinned torch as CI
