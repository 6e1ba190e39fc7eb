"""The CLI's plain text (powergrasp_cli.plain, issue 15): whenever it prints a table or a line without rich, the bytes
are the ones rich prints (compared here on random tables and lines, and on the commands' real output)."""

from __future__ import annotations

import io
import random

import pytest

from conftest import FIG1, FIG6

from powergrasp_cli import common
from powergrasp_cli.plain import Styled, Table, render

ALPHABET = "abcxyz0123456789 ,.;:()[]/-_=+*'\"|^<>"


def rich_output(obj, width: int) -> str:
    """What the CLI's rich console prints for ``obj`` on a non-terminal ``width`` cells wide."""
    buf = io.StringIO()
    console = common._rich_console(file=buf, width=width, soft_wrap=False, color_system=None)
    console.print(obj)
    return buf.getvalue()


def random_text(rng: random.Random, longest: int = 40) -> str:
    kind = rng.random()
    if kind < 0.05:
        return ""
    if kind < 0.1:
        return " " * rng.randint(1, 3) + "lead and trail " * rng.randint(0, 2) + " " * rng.randint(0, 3)
    if kind < 0.13:
        return "tab\there" if rng.random() < 0.5 else "ctrl\x1b[2J\nline"  # escaped by the CLI
    if kind < 0.16:
        return "naïve µ ≤ 1 日本"  # not ASCII: rich measures it
    words = ["".join(rng.choice(ALPHABET) for _ in range(rng.randint(1, 12))) for _ in range(rng.randint(1, longest // 4 + 1))]
    sep = [rng.choice([" ", " ", " ", "  "]) for _ in words]
    text = "".join(w + s for w, s in zip(words, sep))
    return text.rstrip() if rng.random() < 0.8 else text


def random_table(rng: random.Random) -> Table:
    title = rng.choice([None, "", "Contacts", random_text(rng, 80), "Load w = (0, 0, 1, 1.5, -1, 0): particular solution"])
    t = Table(title=title, title_justify="left")
    ncol = rng.randint(1, 5)
    for _ in range(ncol):
        kw = {}
        if rng.random() < 0.5:
            kw["justify"] = rng.choice(["left", "right"])
        if rng.random() < 0.3:
            kw["no_wrap"] = rng.random() < 0.5
        t.add_column(rng.choice(["contact", "value", "e1", "along normal", "", "x" * rng.randint(1, 30)]), **kw)
    for _ in range(rng.randint(0, 5)):
        t.add_row(*[random_text(rng, rng.choice([8, 20, 60])) for _ in range(ncol)])
    return t


@pytest.mark.parametrize("seed", range(40))
def test_plain_tables_are_richs_bytes(seed):
    rng = random.Random(seed)
    plain_seen = 0
    for _ in range(25):
        t = random_table(rng)
        width = rng.choice([20, 40, 60, 80, 100, 120, 200])
        text = render(t, width)
        if text is not None:
            plain_seen += 1
            assert text == rich_output(t, width), (seed, width)
            assert t.natural_width() == max(len(line) for line in text.splitlines() if line and line[0] in "┏┃┡│└")
    assert plain_seen > 0  # the comparison is not vacuous


@pytest.mark.parametrize("seed", range(40))
def test_plain_lines_are_richs_bytes(seed):
    rng = random.Random(1000 + seed)
    plain_seen = 0
    for _ in range(40):
        line = " ".join(random_text(rng, 200) for _ in range(rng.randint(1, 4)))
        width = rng.choice([10, 20, 40, 80, 120])
        for obj in (line, Styled(("Note:", "bold"), f" {line}"), Styled(line[:5], (line[5:], "bold red"))):
            text = render(obj, width)
            if text is not None:
                plain_seen += 1
                assert text == rich_output(obj, width), (seed, width, line)
    assert plain_seen > 0


def test_what_plain_does_not_print_goes_to_rich():
    """Not ASCII, a word longer than the width, a table wider than the width, another box: rich prints them."""
    from rich import box

    assert render("naïve", 80) is None
    assert render("x" * 30, 20) is None
    wide = Table(title="t", title_justify="left")
    wide.add_column("a")
    wide.add_row("y" * 50)
    assert render(wide, 40) is None and render(wide, 60) is not None
    boxed = Table(box=box.SIMPLE_HEAD)
    boxed.add_column("a")
    assert render(boxed, 80) is None
    centred = Table(title="t")
    centred.add_column("a")
    assert render(centred, 80) is None
    assert rich_output(boxed, 80) == rich_output(boxed.__rich__(), 80)


@pytest.mark.parametrize("files", [FIG6, FIG1])
@pytest.mark.parametrize("extra", [(), ("--full",)])
def test_analyze_prints_the_same_with_and_without_rich(cli, monkeypatch, files, extra):
    """The whole `analyze` output printed plainly equals the output of the rich console (the plain path forced off)."""
    plain = cli("analyze", *files, *extra)
    assert plain.code == 0, plain.err
    monkeypatch.setattr(common, "render", lambda obj, width: None)
    rich = cli("analyze", *files, *extra)
    assert rich.code == 0 and rich.out == plain.out and rich.err == plain.err
    assert "┏" in plain.out and "Structure" in plain.out


def test_quiet_prints_nothing(cli):
    r = cli("analyze", *FIG6, "-q")
    assert r.code == 0 and r.out == "" and r.err == ""
