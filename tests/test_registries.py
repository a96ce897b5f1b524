"""One conformance test per registry, run over every registered member (as qpsolvers tests every solver).

A new backend, controller, selection policy, estimator or model gets these checks by being
registered; the checks themselves are public (:mod:`vsmpc.testing`) so that a plug-in of another
package runs the same ones in its own tests. A model needs one test scenario that uses it:
``tests/models/<kind>-<name>.toml`` (the test asks for it).
"""

from __future__ import annotations

from pathlib import Path

import pytest

import vsmpc
from vsmpc import testing
from vsmpc.errors import InputError
from vsmpc.models import CAMERA_MODELS, REGISTRIES, ROBOT_MODELS, SENSOR_MODELS
from vsmpc.plugins import BACKENDS, CONTROLLERS, ESTIMATORS, SELECTIONS
from vsmpc.registry import Registry

MODELS = Path(__file__).parent / "models"


BACKEND_CASES = [
    pytest.param(
        name, n, id=f"{n}-{name}", marks=[pytest.mark.slow] if (name, n) == ("cobyla", 22) else []
    )  # 30 s: CI only
    for n in (1, 5, 22)
    for name in BACKENDS.names()
]


@pytest.mark.parametrize(("name", "horizon"), BACKEND_CASES)
def test_backend_conformance(name, horizon):
    testing.check_backend(name, horizons=(horizon,))


@pytest.mark.parametrize("name", CONTROLLERS.names())
def test_controller_conformance(name):
    testing.check_controller(name)


@pytest.mark.parametrize("name", SELECTIONS.names())
def test_selection_conformance(name):
    testing.check_selection(name)


@pytest.mark.parametrize("name", ESTIMATORS.names())
def test_estimator_conformance(name):
    testing.check_estimator(name)


MODEL_CASES = [(kind, name) for kind, reg in REGISTRIES.items() for name in reg.names()]


@pytest.mark.parametrize(("kind", "name"), MODEL_CASES, ids=[f"{k}-{n}" for k, n in MODEL_CASES])
def test_model_conformance(kind, name):
    path = MODELS / f"{kind}-{name}.toml"
    assert path.exists(), f"a {kind} model needs a test scenario {path} that uses it"
    testing.check_model(kind, name, vsmpc.load(path))


def test_every_model_scenario_file_names_a_model():
    names = {f"{k}-{n}" for k, n in MODEL_CASES}
    assert {p.stem for p in MODELS.glob("*.toml")} <= names


def test_the_checks_fail_on_a_broken_member():
    """A check that cannot fail proves nothing: a policy that leaves the targets is refused."""

    class Wrong:
        name = "wrong"

        def reset(self):
            pass

        def select(self, obs):
            return obs.k % 2  # never the second robot, and not repeatable in its name

    SELECTIONS.register("wrong-for-test", lambda s: Wrong())
    try:
        with pytest.raises(AssertionError, match="wrong-for-test: its name"):
            testing.check_selection("wrong-for-test")
    finally:
        SELECTIONS.unregister("wrong-for-test")
    assert "wrong-for-test" not in SELECTIONS


def test_backend_registry_errors_name_the_field():
    with pytest.raises(InputError, match=r"solver: unknown solver \(known: dp, qp, cobyla"):
        BACKENDS.get("gurobi")
    with pytest.raises(ValueError, match="registered already"):
        BACKENDS.register("qp", BACKENDS.get("qp"))


def test_registry_lists_in_order_and_rejects_unhashable_names():
    reg: Registry = Registry("thing", "things.kind", plugin="thing")
    reg.register("a", int)
    reg.register("b", float)
    assert reg.names() == ("a", "b") and list(reg) == ["a", "b"] and "a" in reg
    with pytest.raises(InputError, match=r"things.kind: unknown thing \(known: a, b\)"):
        reg.get(["a"])  # type: ignore[arg-type]


def test_lazy_entries_import_on_first_use(tmp_path, monkeypatch):
    (tmp_path / "lazy_member_mod.py").write_text("VALUE = 41 + 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    reg: Registry = Registry("thing", "things.kind", plugin="thing")
    reg.register("lazy", "lazy_member_mod:VALUE", "a lazy thing")
    import sys

    assert "lazy_member_mod" not in sys.modules and reg.names() == ("lazy",) and reg.summary("lazy") == "a lazy thing"
    assert reg.get("lazy") == 42 and "lazy_member_mod" in sys.modules
    reg.register("broken", "no_such_module_here:X")
    with pytest.raises(InputError, match=r"things.kind: the thing no_such_module_here:X could not be loaded"):
        reg.get("broken")


def test_models_are_found_by_file_name_with_the_paper_s_first():
    assert CAMERA_MODELS.names()[0] == "single-integrator" and "double-integrator" in CAMERA_MODELS.names()
    assert ROBOT_MODELS.names()[0] == "point" and "unicycle" in ROBOT_MODELS.names()
    assert SENSOR_MODELS.names()[0] == "square" and "pinhole" in SENSOR_MODELS.names()
    for kind, reg in REGISTRIES.items():
        for name in reg.names():
            target = reg.target(name)
            assert target == f"vsmpc.models.{kind}.{name.replace('-', '_')}:MODEL", target


SHARED = [
    "closed_loop.py",
    "world.py",
    "agent.py",
    "problem.py",
    "solution.py",
    "scenario_file.py",
    "scenario.py",
    "playback.py",
    "estimators/base.py",
    "backends/qp_dense.py",
    "horizon.py",
    "validation.py",
]
"""The code that runs every model: it asks the models and never which model it has."""


def _model_words() -> tuple[set[str], set[str]]:
    import vsmpc.models as models

    names = {n for reg in REGISTRIES.values() for n in reg.names()}
    classes = set()
    for reg in REGISTRIES.values():
        for n in reg.names():
            module = __import__(reg.target(n).split(":")[0], fromlist=["MODEL"])
            classes |= {k for k, v in vars(module).items() if isinstance(v, type) and v.__module__ == module.__name__}
    assert models  # the registries were read
    return names, classes


@pytest.mark.parametrize(
    "relative",
    SHARED + [f"controllers/{p.name}" for p in sorted((Path(vsmpc.__file__).parent / "controllers").glob("*.py"))],
)
def test_shared_code_names_no_model(relative):
    import ast

    path = Path(vsmpc.__file__).parent / relative
    tree = ast.parse(path.read_text(encoding="utf-8"))
    docstrings = {
        id(node.body[0].value)
        for node in ast.walk(tree)
        if isinstance(node, (ast.Module, ast.FunctionDef, ast.ClassDef, ast.AsyncFunctionDef))
        and node.body
        and isinstance(node.body[0], ast.Expr)
        and isinstance(node.body[0].value, ast.Constant)
    }
    names, classes = _model_words()
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docstrings:
            assert node.value not in names, f"{relative}:{node.lineno} names the model {node.value!r}"
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "isinstance" and len(node.args) == 2:
            used = {n.id for n in ast.walk(node.args[1]) if isinstance(n, ast.Name)}
            assert not used & classes, f"{relative}:{node.lineno} asks whether it has a {used & classes}"
        if isinstance(node, ast.Name):
            assert node.id not in classes, f"{relative}:{node.lineno} uses the model class {node.id}"
