"""Sphinx configuration of the vsmpc documentation (``make docs``; offline, no network needed).

Sphinx because the API reference is generated from the docstrings (autodoc with napoleon for their
Google style) and sphinx-gallery executes the tutorials in ``docs/tutorials`` at every build, so a
tutorial that stops working breaks the build; the tests run the same scripts in a short version.
"""

from __future__ import annotations

import functools
import gc
import os
import sys
import weakref
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure
from sphinx_gallery.scrapers import figure_rst

from vsmpc import __version__

sys.path.insert(0, str(Path(__file__).parent))
import gen_pages  # (docs/gen_pages.py: the pages generated from the code)

project = "vsmpc"
author = "the vsmpc authors"
release = version = __version__
extensions = ["sphinx.ext.autodoc", "sphinx.ext.napoleon", "sphinx_gallery.gen_gallery", "myst_parser"]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = [
    "_build",
    "generated/**/*.ipynb",
    "generated/**/*.py",
    "generated/**/*.zip",
    "generated/plugin-table.md",
    "tutorials",
    "sg_execution_times.rst",  # left by builds before write_computation_times was off
    "generated/**/sg_execution_times.rst",
]
autodoc_member_order = "bysource"
autodoc_typehints = "description"
napoleon_google_docstring = True
html_theme = "alabaster"
suppress_warnings = ["myst.header"]
os.environ.setdefault("MPLBACKEND", "Agg")


def _plugin_page() -> None:
    """``generated/plugins.md``: every member of every registry, from the registries themselves; and
    ``generated/plugin-table.md``, the README's table (included by ``guide/extending.md``)."""
    from vsmpc.plugins import REGISTRIES, SET_BY, markdown_table, table

    lines = [
        "# Plug-ins",
        "",
        "Generated from the registries at every build (``vsmpc.plugins.table()``): the "
        "built-in members and any plug-in installed where the docs were built. How to add one: the "
        'tutorial "Extending vsmpc".',
        "",
    ]
    for kind in REGISTRIES:
        name, where = SET_BY[kind]
        lines += [
            f"## {kind} (`vsmpc.{name}`, named by {where})",
            "",
            "| name | what it is | where it lives |",
            "|---|---|---|",
        ]
        lines += [f"| `{r['name']}` | {r['summary']} | `{r['target']}` |" for r in table() if r["kind"] == kind]
        lines.append("")
    out = Path(__file__).parent / "generated" / "plugins.md"
    out.parent.mkdir(exist_ok=True)
    out.write_text("\n".join(lines), encoding="utf-8")
    (out.parent / "plugin-table.md").write_text(markdown_table() + "\n", encoding="utf-8")


_plugin_page()
gen_pages.write_cli_reference()  # generated/cli.md: every subcommand's --help, from the parsers


def _recorded_figures() -> list[weakref.ref[Figure]]:
    """Weak references to every :class:`~matplotlib.figure.Figure` made from now on, in order.

    The library draws on pyplot-free figures (``Figure(...)``, not ``plt.figure``), which the
    'matplotlib' scraper does not see (it asks pyplot for its figures): ``Figure.__init__`` is wrapped
    once per process to record them. Reading this file again (a test does) reuses the same record."""
    init = Figure.__init__
    if hasattr(init, "vsmpc_docs_figures"):
        return init.vsmpc_docs_figures  # type: ignore[no-any-return]
    figures: list[weakref.ref[Figure]] = []

    @functools.wraps(init)
    def recording_init(self: Figure, *args: Any, **kwargs: Any) -> None:
        init(self, *args, **kwargs)
        figures.append(weakref.ref(self))

    recording_init.vsmpc_docs_figures = figures  # type: ignore[attr-defined]
    Figure.__init__ = recording_init  # type: ignore[method-assign]
    return figures


_NEW_FIGURES = _recorded_figures()


def pyplot_free_scraper(block: Any, block_vars: dict[str, Any], gallery_conf: dict[str, Any], **kwargs: Any) -> str:
    """sphinx-gallery image scraper: every pyplot-free figure made since the last block and still alive.

    Pyplot's figures (those it numbered, closed or not) are left to the 'matplotlib' scraper, which runs
    beside this one; the record is emptied at each block, so each figure is shown once, after the
    block that made it. ``kwargs`` go to ``savefig``."""
    gc.collect()  # a figure is a reference cycle: one the block dropped is collected, not shown
    figures = [fig for ref in _NEW_FIGURES if (fig := ref()) is not None and getattr(fig, "number", None) is None]
    _NEW_FIGURES.clear()
    paths = []
    for fig, path in zip(figures, block_vars["image_path_iterator"], strict=False):
        fig.savefig(path, **kwargs)
        paths.append(path)
    return figure_rst(paths, gallery_conf["src_dir"])


sphinx_gallery_conf = {
    "examples_dirs": "tutorials",
    "gallery_dirs": "generated/tutorials",
    "filename_pattern": r"/t\d_",
    "download_all_examples": False,
    "within_subsection_order": "FileNameSortKey",
    "show_memory": False,
    # its execution-time pages load jQuery and DataTables from CDNs: the site must need no network
    "write_computation_times": False,
    # pyplot's figures, then the library's pyplot-free ones (each figure once: see pyplot_free_scraper);
    # by name (this file is the module ``conf``, docs/ being on the path), so that the config pickles
    "image_scrapers": ("matplotlib", "conf.pyplot_free_scraper"),
    # a block that ends in a figure shows it in the notebook; the page shows its image, not its repr
    "ignore_repr_types": r"matplotlib[.](figure|axes|text|lines|collections)",
}
