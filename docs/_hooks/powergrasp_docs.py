"""MkDocs hooks of the powergrasp site (``hooks:`` in mkdocs.yml).

* Pages written separately join the navigation when they exist (:data:`OPTIONAL_PAGES`), so the
  strict build never names a missing file.
* Equations: ``pymdownx.arithmatex`` (generic mode) leaves ``\\(...\\)`` and ``\\[...\\]``; they are
  converted to MathML here, at build time, with ``latex2mathml``: browsers draw MathML natively, so
  the site needs no MathJax or KaTeX script and nothing is downloaded, neither at build nor when read.
* Sphinx roles in docstrings (``:class:`~powergrasp.analysis.Analysis```) are shown as code names
  in the API reference.
"""

from __future__ import annotations

import html
import re
from pathlib import Path
from typing import Any

OPTIONAL_PAGES = (
    # (file, title, the nav entry it follows (a file) or the section it ends)
    ("install.md", "Installation", "getting-started.md"),
    ("torque-limits.md", "Torque limits", "contacts-file.md"),
    ("quality.md", "quality", "Commands"),
    ("batch.md", "batch", "Commands"),
)

_INLINE = re.compile(r'<span class="arithmatex">\\\((.+?)\\\)</span>', re.S)
_BLOCK = re.compile(r'<div class="arithmatex">\\\[(.+?)\\\]</div>', re.S)
_ROLE = re.compile(r":(?:class|func|meth|mod|data|attr|exc|obj):<code>~?([^<]+)</code>")


def _insert(nav: list[Any], file: str, title: str, where: str) -> bool:
    """Insert ``{title: file}`` after the entry for ``where`` (a file) or at the end of section ``where``."""
    for i, item in enumerate(nav):
        if isinstance(item, dict):
            ((name, value),) = item.items()
            if value == where:
                nav.insert(i + 1, {title: file})
                return True
            if name == where and isinstance(value, list):
                value.append({title: file})
                return True
            if isinstance(value, list) and _insert(value, file, title, where):
                return True
    return False


def on_config(config: Any, **kwargs: Any) -> Any:
    docs = Path(config["docs_dir"])
    nav = config["nav"]
    for file, title, where in OPTIONAL_PAGES:
        if (docs / file).is_file() and not _insert(nav, file, title, where):
            nav.append({title: file})
    return config


def _mathml(tex: str, display: str) -> str:
    from latex2mathml.converter import convert

    return convert(html.unescape(tex).strip(), display=display)


def on_page_content(content: str, **kwargs: Any) -> str:
    content = _BLOCK.sub(lambda m: f'<div class="math-block">{_mathml(m.group(1), "block")}</div>', content)
    content = _INLINE.sub(lambda m: _mathml(m.group(1), "inline"), content)
    return _ROLE.sub(lambda m: f"<code>{m.group(1).rsplit('.', 1)[-1]}</code>", content)
