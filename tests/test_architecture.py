"""The maths core stays free of Pinocchio and the library free of the CLI."""

from __future__ import annotations

import re

from conftest import ROOT, cli_env, run_python


def pulled_in(imports: str, forbidden: tuple[str, ...]) -> str:
    """The ``forbidden`` modules that running ``imports`` in a fresh interpreter loads, comma-separated."""
    code = f"import sys\n{imports}\nprint(','.join(m for m in {forbidden!r} if m in sys.modules))\n"
    p = run_python(code, env=cli_env(POWERGRASP_BACKEND=None))
    assert p.code == 0, p.err
    return p.out.strip()


def test_maths_core_imports_no_pinocchio_and_no_cli():
    bad = pulled_in(
        "import powergrasp, powergrasp.analysis, powergrasp.cost, powergrasp.optimize, powergrasp.control",
        ("pinocchio", "coal", "yourdfpy", "typer", "rich", "matplotlib", "powergrasp_cli"),
    )
    assert bad == "", f"the maths core pulled in: {bad}"


def test_library_never_imports_the_cli():
    pattern = re.compile(r"^\s*(from|import)\s+(powergrasp_cli|typer)\b", re.M)
    package = ROOT / "src" / "powergrasp"
    offenders = [str(p.relative_to(package)) for p in package.rglob("*.py") if pattern.search(p.read_text())]
    assert offenders == []


def test_import_powergrasp_is_light_and_every_public_name_resolves():
    code = (
        "import sys\n"
        "import powergrasp\n"
        "heavy = [m for m in ('numpy', 'scipy', 'pinocchio', 'yaml', 'matplotlib', 'numba') if m in sys.modules]\n"
        "print(','.join(heavy))\n"
        "missing = [n for n in powergrasp.__all__ if getattr(powergrasp, n, None) is None]\n"
        "print(','.join(missing))\n"
        "print(powergrasp.__version__)\n"
    )
    p = run_python(code, env=cli_env(POWERGRASP_BACKEND=None))
    assert p.code == 0, p.err
    heavy, missing, version = p.out.splitlines()
    assert heavy == "", f"'import powergrasp' imported {heavy} eagerly"
    assert missing == "", f"public names that do not resolve: {missing}"
    from importlib.metadata import version as installed_version

    assert version == installed_version("powergrasp"), "one source for the version: pyproject reads powergrasp.__version__"


def test_maths_core_imports_no_yaml_and_no_file_reader():
    """The maths core (grasp, analysis, cost, optimize, control and what they import: conic, kernels, the controller's
    settings) reads no file: no YAML, no contacts-file reader, no URDF loading, no Pinocchio."""
    bad = pulled_in(
        "import powergrasp.grasp, powergrasp.analysis, powergrasp.cost, powergrasp.optimize, powergrasp.control\n"
        "import powergrasp.conic, powergrasp.controller, powergrasp.kernels._numpy\n"
        "from powergrasp import Controller, LoadEvent, LoadHistory, simulate",
        ("yaml", "powergrasp.spec", "powergrasp.scenario", "powergrasp.yamlio", "powergrasp.loading", "pinocchio"),
    )
    assert bad == "", f"the maths core pulled in: {bad}"
