"""The README's Python examples run as written, and the README and the docs' generated pages are true
to the code: the plug-in table to the registries, the command list and the CLI reference to the
parsers, the run-log table to its one definition, every link to a file that exists."""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"
PAGES = sorted([*(DOCS / "guide").glob("*.md"), *(DOCS / "results").glob("*.md")])
"""The hand-written pages of the guide and the results (each in docs/index.rst's toctree)."""
GENERATED = {"generated/cli.md", "generated/plugins.md", "generated/plugin-table.md"}
"""Pages ``make docs`` writes (docs/conf.py), which a clean clone does not have."""


def gen_pages():
    spec = importlib.util.spec_from_file_location("gen_pages", DOCS / "gen_pages.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("gen_pages", module)
    spec.loader.exec_module(module)
    return module


def section(text: str, title: str) -> str:
    """The body of the ``## title`` section of a Markdown text."""
    start = text.index(f"\n## {title}\n")
    end = text.find("\n## ", start + 1)
    return text[start : end if end != -1 else len(text)]


def python_blocks(text: str | None = None) -> list[str]:
    text = README.read_text(encoding="utf-8") if text is None else text
    return re.findall(r"```python\n(.*?)```", section(text, "Python API"), flags=re.S)


def test_readme_python_api_examples_run(capsys):
    blocks = python_blocks()
    assert len(blocks) == 2
    namespace: dict = {}
    exec(compile(blocks[0], "README-loop", "exec"), namespace)
    loop, log = namespace["loop"], namespace["log"]
    assert log["t"].size == 375 and loop.k == 0 and loop.seed == 1
    exec(compile(blocks[1], "README-policy", "exec"), {})
    out = capsys.readouterr().out
    assert out.startswith("max p/p_max per target:")


def test_the_python_guide_shows_the_tested_examples():
    guide = (DOCS / "guide" / "python.md").read_text(encoding="utf-8")
    assert re.findall(r"```python\n(.*?)```", guide, flags=re.S) == python_blocks()


def test_the_readme_is_short():
    assert len(README.read_text(encoding="utf-8").splitlines()) <= 250


def test_the_plugin_table_is_the_registries():
    from vsmpc.plugins import REGISTRIES, SET_BY, markdown_table

    text = README.read_text(encoding="utf-8")
    assert markdown_table() in text
    rows = re.findall(r"^\| `vsmpc\.(\w+)` \| .* \| (.*) \|$", section(text, "Plug-ins"), flags=re.M)
    by_name = {SET_BY[kind][0]: reg for kind, reg in REGISTRIES.items()}
    assert [name for name, _ in rows] == list(by_name)
    for name, members in rows:
        assert re.findall(r"`([^`]+)`", members) == list(by_name[name].names()), name
    assert "lookahead" in dict(rows)["SELECTIONS"]


def subcommands() -> dict:
    return gen_pages().subcommands()


def test_the_command_list_is_every_subcommand():
    listed = re.findall(r"^- `vsmpc ([a-z-]+)", section(README.read_text(encoding="utf-8"), "Commands"), flags=re.M)
    assert listed == list(subcommands())


def test_the_cli_reference_has_every_subcommand_and_option():
    page = gen_pages().cli_reference()
    assert page.startswith("# Command-line reference")
    for name, parser in subcommands().items():
        assert f"\n## vsmpc {name}\n" in page, name
        body = page[page.index(f"\n## vsmpc {name}\n") :]
        body = body[: body.find("\n## ", 1)]
        for action in parser._actions:
            for option in action.option_strings:
                assert option in body, (name, option)


def test_the_cli_guide_names_every_subcommand():
    guide = (DOCS / "guide" / "cli.md").read_text(encoding="utf-8")
    for name in subcommands():
        assert f"vsmpc {name}" in guide, name


def test_the_run_log_page_is_current():
    module = gen_pages()
    text = module.RUN_LOG_PAGE.read_text(encoding="utf-8")
    assert module.run_log_page(text) == text, "docs/guide/run-log.md is not current: run python docs/gen_pages.py"
    from vsmpc.runlog import schema

    for name in schema():
        assert f"| `{name}` |" in text, name


def links(path: Path) -> list[str]:
    """The relative targets of a Markdown page's links and images (code blocks and spans left out)."""
    text = re.sub(r"```.*?```", "", path.read_text(encoding="utf-8"), flags=re.S)
    text = re.sub(r"`[^`\n]*`", "", text)
    return [t for t in re.findall(r"\]\(([^)\s]+)\)", text) if not re.match(r"[a-z]+:", t)]


@pytest.mark.parametrize("page", [README, *PAGES, *sorted(DOCS.glob("*.md"))], ids=lambda p: p.name)
def test_links_point_at_files_that_exist(page):
    for target in links(page):
        file, _, anchor = target.partition("#")
        assert not (file.endswith("README.md") and anchor), f"{page.name}: {target} (the README keeps no anchors)"
        if not file:
            continue
        where = (page.parent / file).resolve()
        rel = where.relative_to(DOCS).as_posix() if where.is_relative_to(DOCS) else None
        if rel in GENERATED or (rel or "").startswith("generated/tutorials/"):
            continue
        assert where.exists(), f"{page.name}: {target}"


def test_every_page_is_in_the_toctree():
    index = (DOCS / "index.rst").read_text(encoding="utf-8")
    entries = set(re.findall(r"^   (\S+)$", index, flags=re.M))
    for page in PAGES:
        assert page.relative_to(DOCS).with_suffix("").as_posix() in entries, page
    assert {"generated/cli", "generated/plugins"} <= entries


def test_no_page_loads_from_a_cdn():
    # sphinx-gallery's execution-time pages load jQuery and DataTables from CDNs unless told not to
    assert '"write_computation_times": False' in (DOCS / "conf.py").read_text(encoding="utf-8")
