"""The README's examples work when copied in order.

Every fenced ``bash``/``sh``/``console`` and ``python`` block of README.md is executed, in README order, in
one temporary folder into which the repository's ``urdf/``, ``contacts/`` and ``examples/`` folders are copied
(so the README's relative paths work, and files written by one block are there for the next ones).
``tests/test_docs.py`` runs the documentation pages' blocks the same way, one folder per page.

* Shell blocks: each command (a line, joined with the following ones while it ends in ``\\``; blank lines and
  comment lines are ignored; a ``console`` line's leading ``$`` prompt is dropped) runs with ``bash -o pipefail``,
  with the venv's ``bin`` first on ``PATH``, ``POWERGRASP_BACKEND=numpy`` (unless the command sets it) and a
  timeout. It must exit 0.
* Python blocks share one namespace, in README order; each top-level statement runs with the temporary folder
  as working directory and ``POWERGRASP_BACKEND=numpy``.
* Documented output: the comment ``# prints: TEXT``, at the end of a command's last line or alone on a line
  right after it, states output. The output of that command (shell: its stdout and stderr; Python: what that
  top-level statement writes to stdout) must contain TEXT, whitespace runs compared as one space.
* A block is skipped only when the line right before its opening fence is
  ``<!-- readme-test: skip (the reason) -->``; the reason is required. Blocks in other languages (``yaml``,
  untagged) are not executed (``tests/test_docs.py`` checks the simulate page's ``history:``/``controller:`` example).
"""

from __future__ import annotations

import ast
import contextlib
import io
import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from conftest import ROOT

README = ROOT / "README.md"
SHELL = ("bash", "sh", "console")
TIMEOUT = 240.0  # seconds per shell command
PRINTS = re.compile(r"#\s*prints:\s*(.+?)\s*$")
SKIP = re.compile(r"^<!--\s*readme-test:\s*skip\s*\((.+)\)\s*-->\s*$")


@dataclass
class Block:
    lang: str
    line: int  # 1-based line of the opening fence
    text: str
    skip: str | None  # the reason, when marked to be skipped
    source: str = "README.md"  # the Markdown file, for messages

    @property
    def id(self) -> str:
        return f"L{self.line}-{self.lang}"


def parse_blocks(text: str, source: str = "README.md") -> list[Block]:
    """The fenced blocks of a Markdown text (``` fences only, as the README uses; indented fences are not run)."""
    lines = text.splitlines()
    blocks: list[Block] = []
    i = 0
    while i < len(lines):
        m = re.match(r"^```(\S*)\s*$", lines[i])
        if not m:
            i += 1
            continue
        start, lang = i, m.group(1).lower()
        j = i + 1
        while j < len(lines) and lines[j].strip() != "```":
            j += 1
        assert j < len(lines), f"{source}:{start + 1}: unclosed code fence"
        marker = SKIP.match(lines[start - 1].strip()) if start > 0 else None
        stray = start > 0 and "readme-test" in lines[start - 1] and marker is None
        assert not stray, f"{source}:{start}: malformed readme-test marker (write <!-- readme-test: skip (why) -->)"
        blocks.append(Block(lang, start + 1, "\n".join(lines[start + 1:j]), marker.group(1) if marker else None, source))
        i = j + 1
    return blocks


def squash(s: str) -> str:
    return " ".join(s.split())


def expected_output(line: str) -> str | None:
    """TEXT of a ``# prints: TEXT`` comment ending this line."""
    m = PRINTS.search(line)
    return squash(m.group(1)) if m else None


@dataclass
class Command:
    line: int  # README line of its first line
    text: str
    prints: list[str] = field(default_factory=list)


def shell_commands(block: Block) -> list[Command]:
    """The commands of a shell block, with the output each one is documented to print."""
    out: list[Command] = []
    pending: list[str] = []
    first = 0
    for k, raw in enumerate(block.text.splitlines()):
        line = raw.rstrip()
        if not pending:
            if block.lang == "console":
                if not line.lstrip().startswith("$"):
                    continue  # console output lines
                line = line.lstrip()[1:].lstrip()
            if line.lstrip().startswith("#"):
                want = expected_output(line)
                if want is not None:
                    assert out, f"{block.source}:{block.line + 1 + k}: '# prints:' before any command"
                    out[-1].prints.append(want)
                continue
            if not line.strip():
                continue
            first = block.line + 1 + k
        if line.endswith("\\"):
            pending.append(line)  # bash joins the lines itself
            continue
        pending.append(line)
        cmd = Command(first, "\n".join(pending))
        want = expected_output(line)
        if want is not None:
            cmd.prints.append(want)
        out.append(cmd)
        pending = []
    assert not pending, f"{block.source}:{first}: command ends in a line continuation"
    return out


def python_prints(block: Block, tree: ast.Module) -> list[list[str]]:
    """Per top-level statement, the output documented on its last line or on comment lines right after it."""
    src = block.text.splitlines()
    result: list[list[str]] = []
    for i, stmt in enumerate(tree.body):
        end = stmt.end_lineno or stmt.lineno
        stop = tree.body[i + 1].lineno - 1 if i + 1 < len(tree.body) else len(src)
        wants = [expected_output(src[end - 1])]
        for j in range(end, stop):  # 0-based indices of the lines after the statement
            if not src[j].lstrip().startswith("#"):
                break
            wants.append(expected_output(src[j]))
        result.append([w for w in wants if w is not None])
    return result


BLOCKS = parse_blocks(README.read_text(encoding="utf-8"))
RUN = [b for b in BLOCKS if b.lang in SHELL + ("python", "py")]


def test_readme_has_blocks_and_few_justified_skips() -> None:
    assert len(RUN) >= 8
    skipped = [b for b in RUN if b.skip]
    assert len(skipped) <= 4, [b.id for b in skipped]
    assert all(len(b.skip or "") >= 8 for b in skipped)


@dataclass
class Outcome:
    ok: bool
    detail: str = ""


@dataclass
class Workspace:
    """The temporary folder, the shared Python namespace and which blocks ran (in file order)."""

    folder: Path
    env: dict[str, str]
    blocks: list[Block] = field(default_factory=list)  # the runnable blocks of the file, in order
    namespace: dict[str, Any] = field(default_factory=lambda: {"__name__": "__readme__"})
    done: dict[int, Outcome] = field(default_factory=dict)

    def run_shell(self, block: Block) -> Outcome:
        for cmd in shell_commands(block):
            try:
                p = subprocess.run(["bash", "-o", "pipefail", "-c", cmd.text], cwd=self.folder, env=self.env,
                                   capture_output=True, text=True, timeout=TIMEOUT, stdin=subprocess.DEVNULL)
            except subprocess.TimeoutExpired:
                return Outcome(False, f"{block.source}:{cmd.line}: timed out after {TIMEOUT:.0f} s: {cmd.text}")
            where = f"{block.source}:{cmd.line}: {cmd.text}"
            if p.returncode != 0:
                return Outcome(False, f"{where}\nexit {p.returncode}; stderr: {p.stderr[-2000:]}")
            got = squash(p.stdout + "\n" + p.stderr)
            for want in cmd.prints:
                if want not in got:
                    return Outcome(False, f"{where}\noutput does not contain {want!r}:\n{(p.stdout + p.stderr)[-2000:]}")
        return Outcome(True)

    def run_python(self, block: Block) -> Outcome:
        tree = ast.parse(block.text, filename=f"{block.source}:{block.line + 1}")
        prints = python_prints(block, tree)
        old_cwd = os.getcwd()
        old_backend = os.environ.get("POWERGRASP_BACKEND")
        os.chdir(self.folder)
        os.environ["POWERGRASP_BACKEND"] = "numpy"
        try:
            for stmt, wants in zip(tree.body, prints):
                line = block.line + stmt.lineno
                code = compile(ast.Module(body=[stmt], type_ignores=[]), f"{block.source}:{line}", "exec")
                buf = io.StringIO()
                try:
                    with contextlib.redirect_stdout(buf):
                        exec(code, self.namespace)
                except Exception as exc:  # reported as the test's failure
                    return Outcome(False, f"{block.source}:{line}: {type(exc).__name__}: {exc}")
                for want in wants:
                    if want not in squash(buf.getvalue()):
                        return Outcome(False, f"{block.source}:{line}: printed {buf.getvalue()!r}, {block.source} says {want!r}")
        finally:
            os.chdir(old_cwd)
            if old_backend is None:
                os.environ.pop("POWERGRASP_BACKEND", None)
            else:
                os.environ["POWERGRASP_BACKEND"] = old_backend
        return Outcome(True)

    def run(self, block: Block) -> Outcome:
        if block.line not in self.done:
            if block.skip:
                self.done[block.line] = Outcome(True, "skipped")
            elif block.lang in SHELL:
                self.done[block.line] = self.run_shell(block)
            else:
                self.done[block.line] = self.run_python(block)
        return self.done[block.line]

    def run_through(self, block: Block) -> Outcome:
        """Run every earlier block not run yet (their files and names are this block's input), then this one."""
        for b in self.blocks:
            if b.line >= block.line:
                break
            self.run(b)
        return self.run(block)


def new_workspace(folder: Path, blocks: list[Block]) -> Workspace:
    """A workspace in ``folder`` (the repository's ``urdf/``, ``contacts/``, ``examples/`` copied in) for ``blocks``."""
    for name in ("urdf", "contacts", "examples"):
        shutil.copytree(ROOT / name, folder / name)
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    env["POWERGRASP_BACKEND"] = "numpy"
    env["MPLBACKEND"] = "Agg"
    env.pop("POWERGRASP_DEBUG", None)
    return Workspace(folder, env, blocks=blocks)


@pytest.fixture(scope="module")
def workspace(tmp_path_factory: pytest.TempPathFactory) -> Workspace:
    return new_workspace(tmp_path_factory.mktemp("readme"), RUN)


@pytest.mark.parametrize("block", RUN, ids=[b.id for b in RUN])
def test_readme_block(workspace: Workspace, block: Block) -> None:
    if block.skip:
        pytest.skip(block.skip)
    outcome = workspace.run_through(block)
    earlier = [f"L{n}" for n, o in workspace.done.items() if n < block.line and not o.ok]
    assert outcome.ok, outcome.detail + (f"\n(earlier blocks that failed: {', '.join(earlier)})" if earlier else "")


def test_readme_is_short_and_links_resolve() -> None:
    """The README stays a short entry point (about 12 KB) and every relative link in it names an existing file."""
    text = README.read_text(encoding="utf-8")
    assert len(text.encode("utf-8")) <= 12_500, len(text.encode("utf-8"))
    targets = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text)
    assert targets
    missing = [t for t in targets if "://" not in t and not (ROOT / t).exists()]
    assert not missing, f"README.md links to missing files: {missing}"
