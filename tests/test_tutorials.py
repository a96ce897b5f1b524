"""The documentation's tutorials run (a short version of each: VSMPC_SMOKE=1); `make docs` runs them whole."""

from __future__ import annotations

import runpy
from pathlib import Path

import pytest

TUTORIALS = sorted((Path(__file__).parents[1] / "docs" / "tutorials").glob("t*_*.py"))


def test_there_are_nine_tutorials():
    assert [p.name[:2] for p in TUTORIALS] == ["t1", "t2", "t3", "t4", "t5", "t6", "t7", "t8", "t9"]


@pytest.fixture(autouse=True)
def _registries_restored():
    """A tutorial may register plug-ins (t8 does): they are removed after it, as a fresh process would be."""
    from vsmpc.plugins import REGISTRIES

    before = {kind: set(reg.names()) for kind, reg in REGISTRIES.items()}
    yield
    for kind, reg in REGISTRIES.items():
        for name in set(reg.names()) - before[kind]:
            reg.unregister(name)


@pytest.mark.parametrize("path", TUTORIALS, ids=lambda p: p.stem)
def test_tutorial_runs(path, monkeypatch, capsys):
    import matplotlib

    matplotlib.use("Agg")
    monkeypatch.setenv("VSMPC_SMOKE", "1")
    runpy.run_path(str(path), run_name="__main__")
    assert capsys.readouterr().out.strip()  # every tutorial prints what it measured
