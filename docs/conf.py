"""Sphinx configuration of the vsmpc documentation (``make docs``; offline, no network needed).

Sphinx because the API reference is generated from the docstrings (autodoc with napoleon for their
Google style) and sphinx-gallery executes the tutorials in ``docs/tutorials`` at every build, so a
tutorial that stops working breaks the build; the tests run the same scripts in a short version.
"""

from __future__ import annotations

import os

from vsmpc import __version__

project = "vsmpc"
author = "the vsmpc authors"
release = version = __version__
extensions = ["sphinx.ext.autodoc", "sphinx.ext.napoleon", "sphinx_gallery.gen_gallery", "myst_parser"]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "generated/**/*.ipynb", "generated/**/*.py", "generated/**/*.zip", "tutorials"]
autodoc_member_order = "bysource"
autodoc_typehints = "description"
napoleon_google_docstring = True
html_theme = "alabaster"
suppress_warnings = ["myst.header"]
os.environ.setdefault("MPLBACKEND", "Agg")


def _plugin_page() -> None:
    """``generated/plugins.md``: every member of every registry, from the registries themselves."""
    from pathlib import Path

    from vsmpc.plugins import REGISTRIES, SET_BY, table

    lines = ["# Plug-ins", "", "Generated from the registries at every build (``vsmpc.plugins.table()``): the "
             "built-in members and any plug-in installed where the docs were built. How to add one: the "
             "tutorial \"Extending vsmpc\".", ""]
    for kind in REGISTRIES:
        name, where = SET_BY[kind]
        lines += [f"## {kind} (`vsmpc.{name}`, named by {where})", "", "| name | what it is | where it lives |",
                  "|---|---|---|"]
        lines += [f"| `{r['name']}` | {r['summary']} | `{r['target']}` |" for r in table() if r["kind"] == kind]
        lines.append("")
    out = Path(__file__).parent / "generated" / "plugins.md"
    out.parent.mkdir(exist_ok=True)
    out.write_text("\n".join(lines), encoding="utf-8")


_plugin_page()
sphinx_gallery_conf = {
    "examples_dirs": "tutorials",
    "gallery_dirs": "generated/tutorials",
    "filename_pattern": r"/t\d_",
    "download_all_examples": False,
    "within_subsection_order": "FileNameSortKey",
    "show_memory": False,
}
