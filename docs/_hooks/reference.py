"""The site's build hooks (mkdocs.yml, ``hooks:``).

- The reference pages are generated from the code (:mod:`navkit.cli.reference`), and the
  headings' anchors are GitHub's (:func:`navkit.cli.reference.slug`, the toc's ``slugify``).
  So the site is built by the mkdocs installed beside navkit (``.venv/bin/mkdocs build
  --strict`` from the checkout); any other mkdocs is told so in one line.
- The home page is the project's README, its ``docs/...`` links made links within the site.
- Files ``exclude_docs`` leaves out (the data and run folders) are dropped from the site's
  files altogether, so that a page linking one fails the strict build ("not found among
  documentation files") instead of shipping a dead link.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from mkdocs.config.defaults import MkDocsConfig
from mkdocs.exceptions import PluginError
from mkdocs.structure.files import File, Files

try:
    from navkit.cli import reference
except ImportError as exc:  # a mkdocs installed apart from navkit: on_config says what to do
    reference = None
    NAVKIT_MISSING = f"{type(exc).__name__}: {exc}"

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"


def on_config(config: MkDocsConfig) -> MkDocsConfig:
    """GitHub's anchors for the toc; a build by a mkdocs that cannot import navkit stops
    here, with one line saying which mkdocs to run."""
    if reference is None:
        raise PluginError(
            f"docs/_hooks/reference.py: this mkdocs runs on {sys.executable}, which cannot import navkit "
            f"({NAVKIT_MISSING}); the reference pages are generated from navkit, so build the site with the "
            'mkdocs installed beside it, from the checkout: .venv/bin/pip install -e ".[docs]", then '
            ".venv/bin/mkdocs build --strict"
        )
    config.mdx_configs.setdefault("toc", {})["slugify"] = reference.slug
    return config


def home_page(readme: str) -> str:
    """The README as the site's home page: ``](docs/page.md)`` links become ``](page.md)``,
    and a table's ``\\|`` inside a code span (which GitHub needs) a plain ``|`` (which
    Python-Markdown's tables need)."""
    text = re.sub(r"\]\(docs/", "](", readme)
    lines = [
        re.sub(r"`[^`]*`", lambda m: m.group(0).replace("\\|", "|"), line) if line.startswith("|") else line
        for line in text.splitlines()
    ]
    return "\n".join(lines) + "\n"


def on_files(files: Files, config: MkDocsConfig) -> Files:
    for file in list(files):
        if file.inclusion.is_excluded():
            files.remove(file)
    files.append(File.generated(config, "index.md", content=home_page(README.read_text(encoding="utf-8"))))
    for path, text in reference.pages().items():
        files.append(File.generated(config, path, content=text))
    return files


def on_serve(server, config: MkDocsConfig, builder):
    # The home page follows the README. The generated pages follow the code only when
    # mkdocs serve is restarted: the navkit it imported stays loaded.
    server.watch(str(README))
    return server
