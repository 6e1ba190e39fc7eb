"""powergrasp.yamlio reads a document with libyaml only when that gives what the pure loader gives (issue 15):
compared on the repository's YAML files, on random edits of them and on random documents in every style."""

from __future__ import annotations

import math

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import ROOT

from powergrasp import yamlio
from powergrasp.errors import InputError

pytestmark = pytest.mark.skipif(yamlio._CLoader is None, reason="PyYAML without libyaml")

FILES = sorted(p for p in ROOT.rglob("*.yaml") if ".venv" not in p.parts and "site" not in p.parts)
TEXTS = [p.read_text(encoding="utf-8") for p in FILES]


def same(a, b) -> bool:
    """Equal values of equal types all the way down (1 is not 1.0 nor True; nan equals nan)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, dict):
        return list(a) == list(b) and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and math.isnan(a):
        return math.isnan(b)
    return a == b


def compare(text: str) -> bool:
    """libyaml's result (when taken) is the pure loader's, which must not fail; True when libyaml's was taken."""
    fast = yamlio._load_libyaml(text)
    try:
        pure = yamlio._load_pure(text, "x.yaml")
    except Exception as exc:  # an InputError (or a bug of PyYAML's, e.g. `!!int ''`): libyaml must not have read it
        assert fast is yamlio._UNSURE, f"libyaml read a document the pure loader refuses ({exc!r}): {text!r}"
        return False
    if fast is yamlio._UNSURE:
        return False
    assert same(fast, pure), text
    return True


@pytest.mark.parametrize("text", TEXTS, ids=[str(p.relative_to(ROOT)) for p in FILES])
def test_repository_files_read_alike(text):
    compare(text)


def test_plain_contacts_files_are_read_by_libyaml():
    """The paper's contacts files (ASCII, no tag, block scalar or reserved character) take the fast path."""
    from conftest import FIG1, FIG6

    assert len(FILES) >= 5
    for path in (FIG1[1], FIG6[1]):
        assert compare(path.read_text(encoding="utf-8")), path


PIECES = st.sampled_from(list(":-?[]{},#&*!|>'\"%@`\\ \n\r\t.0123456789eE+xyz_") + [
    ": ", "- ", "\n  ", "\n- ", "<<: ", "&a ", "*a", "!!str ", "!!int ", "!!float ", "? ", "---\n", "...\n", "'", '"',
    "1e3", "0x1F", "0o17", "1_000", ".inf", "-.Inf", ".nan", "yes", "No", "on", "~", "null", "2001-12-14", "1:20",
    "{a: 1}", "[1, 2]", "|\n  x\n", ">-\n  y\n", "\\x41", "\\u0041", "é", "\u2028", "\ufeff", "#c\n"])


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(which=st.integers(0, 1000), at=st.integers(0, 10_000), cut=st.integers(0, 8),
       insert=st.lists(PIECES, max_size=4).map("".join))
def test_edited_files_read_alike(which, at, cut, insert):
    text = TEXTS[which % len(TEXTS)]
    at %= len(text) + 1
    compare(text[:at] + insert + text[at + cut:])


scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**20, 10**20), st.floats(allow_nan=True),
                    st.text(alphabet=st.characters(min_codepoint=32, max_codepoint=126), max_size=8),
                    st.sampled_from(["1e3", "yes", "~", "0x10", "1:20", "- a", "a: b", "#", "'q'", " lead", "trail "]))
documents = st.recursive(scalars, lambda ch: st.one_of(st.lists(ch, max_size=4),
                                                       st.dictionaries(st.text(max_size=6), ch, max_size=4)),
                         max_leaves=15)


@settings(max_examples=300, deadline=None)
@given(doc=documents, flow=st.sampled_from([None, True, False]), style=st.sampled_from([None, "'", '"', "|", ">"]),
       width=st.sampled_from([80, 20]))
def test_documents_of_every_style_read_alike(doc, flow, style, width):
    compare(yaml.safe_dump(doc, default_flow_style=flow, default_style=style, width=width, allow_unicode=False))


def test_deep_nesting_is_left_to_the_pure_loader():
    deep = "[" * (yamlio.MAX_DEPTH + 5) + "]" * (yamlio.MAX_DEPTH + 5)
    assert yamlio._load_libyaml(deep) is yamlio._UNSURE
    with pytest.raises(InputError, match="nested more than"):
        yamlio.load_yaml(deep, "deep.yaml")
    assert yamlio._load_libyaml("[" * 100_000) is yamlio._UNSURE  # never reaches libyaml's recursive composer
