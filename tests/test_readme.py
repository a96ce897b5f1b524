"""The README's Python examples run as written."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def python_blocks() -> list[str]:
    text = README.read_text(encoding="utf-8")
    section = text[text.index("## Python API") :]
    section = section[: section.index("\n## ", 1)]
    return re.findall(r"```python\n(.*?)```", section, flags=re.S)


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


def test_the_plugin_table_is_the_registries():
    from vsmpc.plugins import markdown_table

    assert markdown_table() in README.read_text(encoding="utf-8")


def test_the_run_log_table_names_every_array():
    from vsmpc.runlog import schema

    text = README.read_text(encoding="utf-8")
    section = text[text.index("## The run log") : text.index("## Python API")]
    for name in schema():
        assert f"`{name}`" in section, name
