"""The maths core stays free of Pinocchio and the library free of the CLI."""

from __future__ import annotations

import re
import subprocess
import sys

from conftest import ROOT


def test_maths_core_imports_no_pinocchio_and_no_cli():
    code = (
        "import sys\n"
        "import powergrasp, powergrasp.analysis, powergrasp.cost, powergrasp.optimize, powergrasp.control\n"
        "bad = [m for m in ('pinocchio', 'coal', 'yourdfpy', 'typer', 'rich', 'matplotlib', 'powergrasp_cli')"
        " if m in sys.modules]\n"
        "print(','.join(bad))\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "", f"the maths core pulled in: {p.stdout.strip()}"


def test_library_never_imports_the_cli():
    pattern = re.compile(r"^\s*(from|import)\s+(powergrasp_cli|typer)\b", re.M)
    offenders = [p.name for p in (ROOT / "src" / "powergrasp").glob("*.py") if pattern.search(p.read_text())]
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
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0, p.stderr
    heavy, missing, version = p.stdout.splitlines()
    assert heavy == "", f"'import powergrasp' imported {heavy} eagerly"
    assert missing == "", f"public names that do not resolve: {missing}"
    from importlib.metadata import version as installed_version

    assert version == installed_version("powergrasp"), "one source for the version: pyproject reads powergrasp.__version__"
