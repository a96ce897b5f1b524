"""The documentation: the tutorials' figures reach their pages, the API reference names every public
name and module, and the built site needs no network (the whole build is the slow test at the end)."""

from __future__ import annotations

import importlib.util
import pkgutil
import re
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest

import vsmpc

DOCS = Path(__file__).parents[1] / "docs"
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture
def conf(monkeypatch) -> ModuleType:
    """docs/conf.py as a module; the ``Figure.__init__`` it wraps and the ``sys.path`` it extends are
    put back afterwards. (Reading it writes the generated pages into docs/generated, as a build does.)"""
    from matplotlib.figure import Figure

    monkeypatch.setattr(Figure, "__init__", Figure.__init__)
    monkeypatch.setattr(sys, "path", list(sys.path))
    spec = importlib.util.spec_from_file_location("vsmpc_docs_conf", DOCS / "conf.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _scrape(conf: ModuleType, block_vars: dict, lineno: int) -> str:
    """One code block's images: the conf's scrapers in their order, as sphinx-gallery calls them."""
    from sphinx_gallery.scrapers import matplotlib_scraper

    gallery_conf = {
        "src_dir": str(block_vars["src_dir"]),
        "image_srcset": [],
        "matplotlib_animations": (False, None),
        "compress_images": (),
    }
    rst = []
    for scraper in conf.sphinx_gallery_conf["image_scrapers"]:
        if scraper == "matplotlib":
            scraper = matplotlib_scraper
        elif isinstance(scraper, str):  # "conf.NAME": this file's function
            module, _, name = scraper.rpartition(".")
            assert module == "conf", scraper
            scraper = getattr(conf, name)
        rst.append(scraper(("code", "", lineno), block_vars, gallery_conf))
    return "".join(rst)


def test_scrapers_show_every_figure_of_a_block_once(conf, tmp_path):
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure
    from sphinx_gallery.scrapers import ImagePathIterator

    block_vars = {"image_path_iterator": ImagePathIterator(tmp_path / "sphx_glr_t9_{0:03}.png"), "src_dir": tmp_path}
    conf._NEW_FIGURES.clear()  # (figures other tests made in this process)

    # the block: a pyplot-free figure kept, one dropped, and one of pyplot's
    kept = Figure(figsize=(3, 2))
    kept.add_subplot().plot([0, 1], [1, 0])
    Figure(figsize=(3, 2)).add_subplot()  # dropped: collected, not shown
    _pyplots, ax = plt.subplots(figsize=(3, 2))  # kept too: closed by the 'matplotlib' scraper, not shown again
    ax.plot([0, 1], [0, 1])
    try:
        rst = _scrape(conf, block_vars, 1)
    finally:
        plt.close("all")

    saved = sorted(tmp_path.glob("*.png"))
    assert [p.name for p in saved] == ["sphx_glr_t9_001.png", "sphx_glr_t9_002.png"]
    assert all(p.read_bytes().startswith(PNG) for p in saved)
    assert all(rst.count(f"image-sg:: /{p.name}") == 1 for p in saved), rst
    # the next block made no figure: nothing is shown again
    assert _scrape(conf, block_vars, 2) == ""
    assert len(list(tmp_path.glob("*.png"))) == 2


def test_scraper_sees_the_librarys_figures(conf, tmp_path):
    from sphinx_gallery.scrapers import ImagePathIterator

    from vsmpc.stats import rates_figure

    block_vars = {"image_path_iterator": ImagePathIterator(tmp_path / "sphx_glr_t9_{0:03}.png"), "src_dir": tmp_path}
    conf._NEW_FIGURES.clear()
    rates = {
        f"{name}_{k}": v for name in ("success", "strict", "held") for k, v in (("rate", 0.5), ("lo", 0.2), ("hi", 0.8))
    }
    rows = [{"horizon": n, "ok": 4, **rates} for n in (1, 2)]  # rows of a sweep's table
    fig = rates_figure(rows, [("horizon", [1, 2])], "test")
    assert getattr(fig, "number", None) is None  # pyplot does not know it: the 'matplotlib' scraper alone would miss it
    rst = _scrape(conf, block_vars, 1)
    assert [p.name for p in tmp_path.glob("*.png")] == ["sphx_glr_t9_001.png"]
    assert rst.count("image-sg:: /sphx_glr_t9_001.png") == 1


def _api_reference() -> tuple[set[str], dict[str, set[str]], set[str]]:
    """docs/api.rst: the modules of its ``automodule`` directives, the members each one lists, and the
    objects of its other directives (``.. data:: vsmpc.__version__``)."""
    text = (DOCS / "api.rst").read_text(encoding="utf-8")
    modules: set[str] = set()
    members: dict[str, set[str]] = {}
    for match in re.finditer(r"^\.\. automodule:: (\S+)\n((?:[ \t]+\S.*\n)*)", text + "\n", re.M):
        module, options = match.groups()
        modules.add(module)
        listed = re.search(r":members:(.*(?:\n[ \t]+(?!:)\S.*)*)", options)
        if listed:
            members.setdefault(module, set()).update(n for n in re.split(r"[\s,]+", listed.group(1)) if n)
    objects = set(re.findall(r"^\.\. (?:py:)?(?:data|class|function|exception|attribute):: (\S+)", text, re.M))
    return modules, members, objects


def _public_modules() -> list[str]:
    """Every module of the package but the private ones (``_`` names, ``python -m vsmpc``) and the
    internals of two documented packages: ``vsmpc.cli.*`` (its reference is the page generated from
    the parsers) and ``vsmpc.engine.*`` (the compiled loop's kernels, the Python loop written again)."""
    names = ["vsmpc"]
    for info in pkgutil.walk_packages(vsmpc.__path__, "vsmpc."):
        parts = info.name.split(".")
        if any(p.startswith("_") for p in parts) or info.name.startswith(("vsmpc.cli.", "vsmpc.engine.")):
            continue
        names.append(info.name)
    return names


def test_every_public_module_is_in_the_api_reference():
    modules, _, _ = _api_reference()
    assert [m for m in _public_modules() if m not in modules] == []
    assert {"vsmpc.cli", "vsmpc.engine"} <= modules  # the two packages whose internals are skipped
    # and nothing in the reference that the package no longer has
    assert sorted(modules - set(_public_modules())) == []


def test_every_name_of_vsmpc_all_is_in_the_api_reference():
    _, members, objects = _api_reference()
    documented = members.get("vsmpc", set()) | {o.removeprefix("vsmpc.") for o in objects if o.startswith("vsmpc.")}
    assert [name for name in vsmpc.__all__ if name not in documented] == []
    assert sorted(members["vsmpc"] - set(vsmpc.__all__)) == []  # every listed member is a public name


@pytest.mark.slow
def test_built_site_shows_every_tutorials_figures_and_needs_no_network(tmp_path):
    out = tmp_path / "html"
    build = subprocess.run(
        [sys.executable, "-m", "sphinx", "-b", "html", str(DOCS), str(out), "-q"],
        capture_output=True,
        text=True,
        timeout=3600,
    )
    assert build.returncode == 0, build.stderr[-3000:]

    tutorials = sorted((DOCS / "tutorials").glob("t*_*.py"))
    pages = sorted(p for p in (out / "generated" / "tutorials").glob("*.html") if p.name != "index.html")
    assert [p.stem for p in pages] == [t.stem for t in tutorials]
    for page in pages:
        html = page.read_text(encoding="utf-8")
        images = re.findall(r"<img [^>]*src=\"([^\"]+)\"", html)
        assert images, f"{page.name}: no figure"
        missing = [src for src in images if not src.startswith("data:") and not (page.parent / src).is_file()]
        assert missing == [], f"{page.name}: images not in the site"

    remote = re.compile(r"<script [^>]*src=\"(?:https?:)?//|<link [^>]*href=\"(?:https?:)?//[^\"]*\.css", re.I)
    offending = [str(p.relative_to(out)) for p in out.rglob("*.html") if remote.search(p.read_text(encoding="utf-8"))]
    assert offending == [], "pages that load scripts or styles from the network"
