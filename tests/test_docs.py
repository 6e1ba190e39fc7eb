"""The documentation: the site builds offline and strictly, its examples run, and the contacts file's JSON Schema
follows the one reader.

* ``mkdocs build --strict`` into a temporary folder (skipped when MkDocs, Material, mkdocstrings or latex2mathml
  are not installed): no broken link, anchor or docstring reference; nothing in the built pages is fetched from
  the network; every equation became MathML.
* The runnable blocks of every page under ``docs/`` run as the README's do (``tests/test_readme.py``: one
  temporary folder per page, ``# prints:`` checked, ``<!-- readme-test: skip (why) -->`` to skip).
* The schema (:mod:`powergrasp.schema`): every key the reader accepts is described, every ``*_KEYS`` tuple of the
  readers is a section, the bundled files validate, an unknown key is refused by both the reader and the schema
  in every section, and the shipped schema file and the documentation's key tables are what the code generates.
"""

from __future__ import annotations

import copy
import importlib.util
import json
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Any, Callable

import pytest
import yaml

from conftest import CONTACTS, FIG6, ROOT
from test_readme import SHELL, Block, Workspace, new_workspace, parse_blocks

from powergrasp import errors, scenario, schema, spec
from powergrasp.errors import InputError

DOCS = ROOT / "docs"
PAGES = sorted(p for p in DOCS.rglob("*.md") if not p.relative_to(DOCS).parts[0].startswith(("_", "generated")))


# --- the site ---------------------------------------------------------------------------------------------------

def _have(*modules: str) -> bool:
    return all(importlib.util.find_spec(m) is not None for m in modules)


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if not _have("mkdocs", "material", "mkdocstrings", "mkdocstrings_handlers.python", "latex2mathml"):
        pytest.skip("the documentation tools are not installed (mkdocs-material, mkdocstrings[python], latex2mathml)")
    out = tmp_path_factory.mktemp("site")
    p = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)], cwd=ROOT,
                       capture_output=True, text=True, timeout=600, env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert p.returncode == 0, p.stderr[-4000:]
    return out


def test_site_builds_strict_and_offline(site: Path) -> None:
    pages = sorted(site.rglob("*.html"))
    assert {"index.html", "theory.html", "api.html", "troubleshooting.html"} <= {p.name for p in pages}
    remote = re.compile(r"""(?:src|href)\s*=\s*["'](?:https?:)?//""", re.I)
    fetched = {p.name: remote.findall(p.read_text(encoding="utf-8")) for p in pages}
    assert not {k: v for k, v in fetched.items() if v}, "pages that load something from the network"
    theory = (site / "theory.html").read_text(encoding="utf-8")
    assert theory.count("<math") >= 8, "equations not converted to MathML"
    assert "\\(" not in theory and "\\[" not in theory, "an equation left as TeX"
    api = (site / "api.html").read_text(encoding="utf-8")
    for name in ("analysis.analyze", "optimize.optimize", "control.simulate", "schema.contacts_schema",
                 "errors.InfeasibleError"):
        assert f'id="powergrasp.{name}"' in api, name


def test_site_has_the_pages_written_separately_when_they_exist(site: Path) -> None:
    sys.path.insert(0, str(DOCS / "_hooks"))
    try:
        import powergrasp_docs
    finally:
        sys.path.pop(0)
    index = (site / "index.html").read_text(encoding="utf-8")  # its navigation lists every page of the nav
    for file, _title, _where in powergrasp_docs.OPTIONAL_PAGES:
        in_nav = f'href="{file.replace(".md", ".html")}"' in index
        assert in_nav == (DOCS / file).exists(), file


def test_optional_pages_join_the_nav_after_their_entry() -> None:
    sys.path.insert(0, str(DOCS / "_hooks"))
    try:
        import powergrasp_docs
    finally:
        sys.path.pop(0)
    nav: list[Any] = [{"Home": "index.md"}, {"Getting started": "getting-started.md"},
                      {"Commands": [{"analyze": "commands/analyze.md"}]}]
    assert powergrasp_docs._insert(nav, "install.md", "Installation", "getting-started.md")
    assert powergrasp_docs._insert(nav, "quality.md", "quality", "Commands")
    assert nav[2] == {"Installation": "install.md"}
    assert nav[3]["Commands"][-1] == {"quality": "quality.md"}
    assert not powergrasp_docs._insert(nav, "x.md", "x", "no such entry")


# --- the pages' examples ----------------------------------------------------------------------------------------

def _page_blocks() -> list[tuple[Path, Block]]:
    out = []
    for page in PAGES:
        name = str(page.relative_to(ROOT))
        for b in parse_blocks(page.read_text(encoding="utf-8"), name):
            if b.lang in SHELL + ("python", "py"):
                out.append((page, b))
    return out


BLOCKS = _page_blocks()
_WORKSPACES: dict[Path, Workspace] = {}


def test_pages_have_examples_to_run() -> None:
    pages = {p.name for p, b in BLOCKS if not b.skip}
    assert {"getting-started.md", "analyze.md", "optimize.md", "simulate.md", "view.md", "python.md"} <= pages, pages


@pytest.mark.parametrize("page, block", BLOCKS, ids=[f"{p.relative_to(DOCS)}:{b.id}" for p, b in BLOCKS])
def test_page_block(tmp_path_factory: pytest.TempPathFactory, page: Path, block: Block) -> None:
    if block.skip:
        pytest.skip(block.skip)
    ws = _WORKSPACES.get(page)
    if ws is None:
        ws = _WORKSPACES[page] = new_workspace(tmp_path_factory.mktemp(page.stem), [b for p, b in BLOCKS if p == page])
    outcome = ws.run_through(block)
    assert outcome.ok, outcome.detail


def test_simulate_page_history_example_runs_within_duration(cli: Any, tmp_path: Path) -> None:
    """The simulate page's ``history:``/``controller:`` example, added to fig6.yaml, simulates without a warning."""
    page = DOCS / "commands" / "simulate.md"
    example = next(b for b in parse_blocks(page.read_text(encoding="utf-8"), str(page))
                   if b.lang == "yaml" and "history:" in b.text and "controller:" in b.text)
    doc = yaml.safe_load(example.text)
    duration = float(doc["controller"]["duration"])
    for ev in doc["history"]:
        for key in ("time", "start", "end"):
            if key in ev:
                assert float(ev[key]) < duration, (ev, duration)
    f = tmp_path / "fig6_history.yaml"
    f.write_text(FIG6[1].read_text() + example.text + "\n")
    r = cli("simulate", FIG6[0], f)
    assert r.code == 0, r.err
    assert "warning" not in r.err.lower(), r.err


def test_troubleshooting_names_every_error_class_and_exit_code() -> None:
    text = (DOCS / "troubleshooting.md").read_text(encoding="utf-8")
    from powergrasp import output

    classes = [c for mod in (errors, output, schema) for c in vars(mod).values()
               if isinstance(c, type) and issubclass(c, Exception) and c.__module__ == mod.__name__]
    assert {"PowerGraspError", "InputError", "InfeasibleError", "OutputExistsError", "SchemaGap"} <= {c.__name__ for c in classes}
    for c in classes:
        assert f"`{c.__name__}`" in text, f"docs/troubleshooting.md does not describe {c.__name__}"
    codes = {c.exit_code for c in classes if issubclass(c, errors.PowerGraspError)} | {0, 1, 130}
    main = (ROOT / "cli" / "powergrasp_cli" / "main.py").read_text(encoding="utf-8")
    codes |= {int(x) for x in re.findall(r"sys\.exit\((\d+)\)", main)}
    rows = set(re.findall(r"^\| (\d+) \|", text, flags=re.M))
    assert {str(c) for c in codes} <= rows, (codes, rows)


# --- the JSON Schema --------------------------------------------------------------------------------------------

def test_every_key_the_reader_accepts_is_described() -> None:
    for section, keys in schema.SECTIONS.items():
        described = set(schema.PROPERTIES.get(section, {}))
        assert set(keys) == described, (section, set(keys) ^ described)
        for k in keys:
            assert schema.PROPERTIES[section][k].get("description"), f"{section}.{k}: no description"


def test_every_key_tuple_of_the_readers_is_a_section() -> None:
    tuples = {f"{m.__name__}.{name}": v for m in (spec, scenario) for name, v in vars(m).items()
              if name.endswith("_KEYS") and isinstance(v, tuple)}
    sections = [id(v) for v in schema.SECTIONS.values()]
    missing = [name for name, v in tuples.items() if id(v) not in sections]
    assert not missing, f"key tuples of the reader that powergrasp.schema.SECTIONS does not list: {missing}"


def test_a_key_without_a_description_is_named(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(schema.SECTIONS, "object", spec.OBJECT_KEYS + ("zz_new",))
    monkeypatch.setitem(schema.SECTIONS, "load", tuple(k for k in spec.LOAD_KEYS if k != "at"))
    with pytest.raises(schema.SchemaGap) as exc:
        schema.contacts_schema()
    assert exc.value.missing == {"object": ("zz_new",)} and exc.value.stale == {"load": ("at",)}
    assert "object: zz_new" in str(exc.value) and "PROPERTIES" in str(exc.value)


@pytest.fixture(scope="module")
def validator() -> Any:
    jsonschema = pytest.importorskip("jsonschema")
    s = schema.contacts_schema()
    jsonschema.Draft202012Validator.check_schema(s)
    return jsonschema.Draft202012Validator(s)


def _fig6() -> dict:
    return yaml.safe_load(FIG6[1].read_text())


def _errors(validator: Any, doc: dict) -> list[str]:
    return [e.message for e in validator.iter_errors(json.loads(json.dumps(doc)))]


@pytest.mark.parametrize("path", sorted(CONTACTS.glob("*.yaml")), ids=lambda p: p.name)
def test_bundled_contacts_files_validate(validator: Any, path: Path) -> None:
    from powergrasp.yamlio import load_yaml

    doc = load_yaml(path.read_text(), str(path))
    assert _errors(validator, doc) == []


# Where each section's mapping sits in a valid document built on fig6.yaml (fig. 6 has 6 actuated joints, h = 4).
SAMPLES: dict[str, Callable[[dict], dict]] = {
    "": lambda d: d,
    "object": lambda d: d.setdefault("object", {"origin": [1, 1.5, 1]}),
    "defaults": lambda d: d.setdefault("defaults", {"mu": 0.7}),
    "contacts[]": lambda d: d["contacts"][0],
    "transmission": lambda d: d.setdefault("transmission", {"matrix": [[1] for _ in range(6)]}),
    "load": lambda d: d.setdefault("load", {"force": [0, 0, 1]}),
    "hand": lambda d: d.setdefault("hand", {"name": "fig6_two_fingers", "fingerprint": "0123abcd"}),
    "history[]": lambda d: d.setdefault("history", [{"kind": "step", "time": 0.1, "force": [0, 0, 1]}])[0],
    "controller": lambda d: d.setdefault("controller", {"dt": 0.01}),
    "controller.weights": lambda d: d.setdefault("controller", {}).setdefault("weights", {"friction": 1}),
}


def _read(doc: dict) -> None:
    """The reader on ``doc``: the grasp, then its history and controller sections (h = 4 for fig. 6)."""
    g = spec.parse_spec(yaml.safe_dump(doc), source="doc.yaml")
    scenario.scenario_from_spec(g, h=4)


def test_samples_cover_every_section() -> None:
    assert set(SAMPLES) == set(schema.SECTIONS)


@pytest.mark.parametrize("section", list(SAMPLES))
def test_reader_and_schema_accept_each_section_and_refuse_an_unknown_key(validator: Any, section: str) -> None:
    doc = _fig6()
    SAMPLES[section](doc)
    _read(doc)
    assert _errors(validator, doc) == [], section
    bad = copy.deepcopy(doc)
    SAMPLES[section](bad)["zz_unknown"] = 1
    with pytest.raises(InputError, match="unknown key"):
        _read(bad)
    assert _errors(validator, bad), f"the schema accepts an unknown key in {section or 'the top level'}"


@pytest.mark.parametrize("change", [
    lambda d: d.__setitem__("hand_pose", [0, 0, 0.1, 0, 0, 1.57]),
    lambda d: d.__setitem__("torque_limits", "urdf"),
    lambda d: d.__setitem__("torque_limits", {"joint1": 2.5}),
    lambda d: d.__setitem__("object", {"mesh": "cup.obj", "scale": 0.01, "pose": [1, 1, 1]}),
    lambda d: d.__setitem__("object", {"shape": "sphere", "size": 0.5}),
    lambda d: d["contacts"][0].__setitem__("stiffness", [[2, 1, 0], [1, 2, 0], [0, 0, 1]]),
    lambda d: d.__setitem__("transmission", [[1, 0], [1, 0], [0, 1], [0, 1], [0, 1], [1, 0]]),
    lambda d: d.__setitem__("controller", {"y0": "auto", "Z": [1, 2, 3, 4], "method": "gradient"}),
], ids=["hand-pose", "torque-urdf", "torque-map", "mesh", "sphere-number", "stiffness-3x3", "transmission",
        "controller"])
def test_reader_and_schema_accept_the_same_variants(validator: Any, change: Callable[[dict], Any]) -> None:
    doc = _fig6()
    change(doc)
    _read(doc)
    assert _errors(validator, doc) == []


@pytest.mark.parametrize("key", [k for k in spec.TOP_KEYS if k != "contacts"])
def test_an_empty_top_level_section_counts_as_absent_for_both(validator: Any, key: str) -> None:
    doc = _fig6()
    doc[key] = None
    _read(doc)
    assert _errors(validator, doc) == []


@pytest.mark.parametrize("change", [
    lambda d: d["contacts"][0].__setitem__("point", [0, 1]),
    lambda d: d["contacts"][0].__setitem__("normal", "up"),
    lambda d: d["contacts"][0].__setitem__("frame", "body"),
    lambda d: d["contacts"][0].__setitem__("mu", -1),
    lambda d: d["contacts"][0].__setitem__("snap", "yes"),
    lambda d: d["contacts"][0].pop("link"),
    lambda d: d.__setitem__("contacts", []),
    lambda d: d.__setitem__("load", {"wrench": [1, 2, 3]}),
    lambda d: d.__setitem__("object", {"shape": "cone", "size": [1]}),
    lambda d: d.__setitem__("controller", {"method": "bfgs"}),
    lambda d: d.__setitem__("controller", {"dt": 0}),
    lambda d: d.__setitem__("history", [{"kind": "pulse", "time": 1, "force": [0, 0, 1]}]),
    lambda d: d.__setitem__("configuration", {"joint1": 1e16}),
    lambda d: d.__setitem__("hand_pose", [0, 0, 0, 0]),
    lambda d: d.__setitem__("torque_limits", "effort"),
    lambda d: d.__setitem__("torque_limits", {"joint1": 0}),
    lambda d: d.__setitem__("object", {"mesh": "a.obj", "scale": [1, 0, 1]}),
    lambda d: d.__setitem__("hand", {"name": ""}),
], ids=["point-length", "normal-type", "frame", "mu-negative", "snap-type", "link-missing", "no-contacts",
        "wrench-length", "shape", "method", "dt-zero", "event-kind", "number-too-large", "hand-pose-length",
        "torque-limits-word", "torque-limit-zero", "mesh-scale-zero", "hand-name-empty"])
def test_reader_and_schema_refuse_the_same_mistakes(validator: Any, change: Callable[[dict], Any]) -> None:
    doc = _fig6()
    change(doc)
    with pytest.raises(InputError):
        _read(doc)
    assert _errors(validator, doc)


def test_shipped_schema_and_key_tables_are_generated() -> None:
    shipped = schema.SCHEMA_FILE.read_text(encoding="utf-8")
    assert shipped == schema.schema_text(), "regenerate: python -m powergrasp.schema > src/powergrasp/contacts.schema.json"
    tables = (DOCS / "generated" / "contacts-keys.md").read_text(encoding="utf-8")
    assert tables == schema.markdown_tables(), \
        "regenerate: python -m powergrasp.schema --markdown > docs/generated/contacts-keys.md"
    for section, keys in schema.SECTIONS.items():
        for k in keys:
            assert f"| `{k}`" in tables, (section, k)


def test_written_contacts_files_name_the_schema() -> None:
    import numpy as np

    from powergrasp.contact_search import FoundContact, Primitive, contacts_document

    text = contacts_document([FoundContact("palm", np.zeros(3), np.array([0, 0, 1.0]), 0.0)],
                             Primitive("sphere", (1.0,), np.eye(4)), {}, header="a test")
    first, second = text.splitlines()[:2]
    assert first == schema.schema_comment() and second == "# a test"
    uri = first.split("$schema=", 1)[1]
    assert uri.startswith("file://") and Path(uri.removeprefix("file://")).resolve() == schema.SCHEMA_FILE.resolve()
    spec.parse_spec(text, source="written.yaml")  # the comment line is still a valid contacts file
