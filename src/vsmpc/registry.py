"""One registry per kind of plug-in: backends, controllers, selection policies, estimators, models.

A registry maps a name (as a scenario file or a command line writes it: ``qp``, ``round-robin``)
to a member: a factory, or a model's description. Entries are **lazy**, as Gymnasium's
``register``: a member is given as ``"module:attribute"`` and imported the first time it is asked
for, so checking a name, listing the names or building the command line imports nothing heavy.
A member comes from one of three places:

- ``register(name, "module:attribute")`` (or the object itself) in the package's registry modules;
- **discovery**: a registry may own a package of modules (the models: ``vsmpc.models.robot``),
  each module one member named after its file (``per_axis.py`` is ``per-axis``) and holding it as
  :data:`MODEL`; a new model is then one new file and no edit anywhere else;
- the **entry-point group** ``vsmpc.plugins`` of installed distributions: an entry point named
  ``<kind>.<name>`` (``solver.mine``, ``robot.legged``; kinds :data:`KINDS`) whose value is
  ``module:attribute``. Such a plug-in is then valid wherever the built-ins are: scenario files,
  the command line's options and sweeps.

An unknown name is an :class:`~vsmpc.errors.InputError` naming the field and the known names.
"""

from __future__ import annotations

import importlib
import importlib.util
import pkgutil
import threading
import warnings
from collections.abc import Iterator
from typing import Any, Generic, TypeVar

from vsmpc.errors import InputError

T = TypeVar("T")

GROUP = "vsmpc.plugins"
"""The entry-point group of third-party plug-ins."""
KINDS = ("solver", "controller", "selection", "estimator", "camera", "robot", "sensor")
"""The prefixes of the entry points' names, one per registry (``solver.mine = "pkg.mod:factory"``)."""

_ENTRY_POINTS: list[tuple[str, str, str, str]] | None = None
"""(kind, name, value, distribution) of every entry point of :data:`GROUP`, read once per process."""


def plugin_entry_points() -> list[tuple[str, str, str, str]]:
    """Every installed entry point of :data:`GROUP` as (kind, name, ``module:attribute``, distribution),
    from the distributions' metadata (nothing is imported)."""
    global _ENTRY_POINTS
    if _ENTRY_POINTS is None:
        from importlib.metadata import entry_points

        found = []
        for ep in entry_points(group=GROUP):
            kind, _, name = ep.name.partition(".")
            dist = getattr(getattr(ep, "dist", None), "name", None) or "?"
            found.append((kind, name, ep.value, dist))
        _ENTRY_POINTS = found
    return _ENTRY_POINTS


def forget_entry_points() -> None:
    """Read the entry points again on next use (after installing a plug-in in a running process)."""
    global _ENTRY_POINTS
    _ENTRY_POINTS = None


def load_target(target: str) -> Any:
    """The object ``"module:attribute"`` names (``attribute`` may be dotted)."""
    module, _, attr = target.partition(":")
    obj: Any = importlib.import_module(module)
    for part in attr.split(".") if attr else ():
        obj = getattr(obj, part)
    return obj


class Registry(Generic[T]):
    """Named members of one kind of plug-in, imported on first use.

    Args:
        kind: what the members are (``"solver"``), used in error messages.
        field: the field an unknown name is reported against (``"solver"``).
        plugin: the entry-point prefix of this registry (one of :data:`KINDS`).
        package: the package whose modules are members (discovery), or None.
        first: with ``package``, the member listed first (the paper's model); the others follow
            sorted by name.
    """

    def __init__(
        self, kind: str, field: str, *, plugin: str, package: str | None = None, first: str | None = None
    ) -> None:
        self.kind = kind
        self.field = field
        self.plugin = plugin
        self.package = package
        self.first = first
        self._targets: dict[str, T | str] = {}
        self._summaries: dict[str, str] = {}
        self._origin: dict[str, str] = {}
        self._loaded: dict[str, T] = {}
        self._scanned = False
        self._lock = threading.RLock()  # sweep workers may ask from several threads at once

    # ------------------------------------------------------------------ adding members
    def register(self, name: str, target: T | str, summary: str = "") -> T | str:
        """Add ``target`` (an object, or ``"module:attribute"`` imported on first use) under ``name``;
        returns it. A name can be registered once."""
        with self._lock:
            self._add(name, target, summary, "registered")
        return target

    def unregister(self, name: str) -> None:
        """Remove ``name`` (a member registered in code, e.g. by a notebook or a test that cleans up)."""
        with self._lock:
            self.check(name)
            for table in (self._targets, self._summaries, self._origin, self._loaded):
                table.pop(name, None)

    def _add(self, name: str, target: T | str, summary: str, origin: str) -> None:
        if name in self._targets:
            raise ValueError(f"{self.kind} {name!r} is registered already")
        self._targets[name] = target
        self._summaries[name] = summary
        self._origin[name] = origin

    def _scan(self) -> None:
        """The package's modules and the installed entry points, once (names only, no import)."""
        if self._scanned:
            return
        with self._lock:
            if not self._scanned:
                self._scan_now()
                self._scanned = True

    def _scan_now(self) -> None:
        if self.package is not None:
            spec = importlib.util.find_spec(self.package)
            paths = list(spec.submodule_search_locations or []) if spec is not None else []
            found = sorted(m.name for m in pkgutil.iter_modules(paths) if not m.name.startswith("_"))
            names = {m.replace("_", "-"): m for m in found}
            order = sorted(names, key=lambda n: (n != self.first, n))
            for name in order:
                if name in self._targets:
                    warnings.warn(
                        f"vsmpc: the module {self.package}.{names[name]} is ignored: {self.kind} {name!r} "
                        "was registered first",
                        RuntimeWarning,
                        stacklevel=3,
                    )
                    continue
                self._add(name, f"{self.package}.{names[name]}:MODEL", "", f"module {self.package}.{names[name]}")
        for kind, name, value, dist in plugin_entry_points():
            if kind != self.plugin:
                continue
            if name in self._targets:
                warnings.warn(
                    f"vsmpc: the plug-in {self.plugin}.{name} of {dist} is ignored: {self.kind} {name!r} "
                    "exists already",
                    RuntimeWarning,
                    stacklevel=3,
                )
                continue
            self._add(name, value, "", f"plug-in of {dist}")

    # ------------------------------------------------------------------ reading
    def names(self) -> tuple[str, ...]:
        """The names, built-ins first in registration order, then the installed plug-ins."""
        self._scan()
        return tuple(self._targets)

    def check(self, name: object, field: str | None = None) -> str:
        """``name`` if it is a member, else InputError naming ``field`` (default :attr:`field`)."""
        self._scan()
        try:
            known = name in self._targets
        except TypeError:  # unhashable
            known = False
        if not known:
            raise InputError(field or self.field, name, f"unknown {self.kind} (known: {', '.join(self.names())})")
        return str(name)

    def get(self, name: str) -> T:
        """The member called ``name``, imported if it was lazy; InputError naming :attr:`field` if there is
        none, or if its module cannot be imported."""
        name = self.check(name)
        if name in self._loaded:
            return self._loaded[name]
        with self._lock:
            if name in self._loaded:
                return self._loaded[name]
            target = self._targets[name]
            if isinstance(target, str):
                try:
                    obj = load_target(target)
                except Exception as exc:
                    raise InputError(
                        self.field,
                        name,
                        f"the {self.kind} {target} could not be loaded: {exc.__class__.__name__}: {exc}",
                    ) from None
            else:
                obj = target
            self._loaded[name] = obj
        return self._loaded[name]

    def target(self, name: str) -> str:
        """Where the member lives: ``"module:attribute"``."""
        self.check(name)
        t = self._targets[name]
        if isinstance(t, str):
            return t
        return f"{getattr(t, '__module__', '?')}:{getattr(t, '__qualname__', type(t).__qualname__)}"

    def origin(self, name: str) -> str:
        """How the member came in: ``registered``, ``module …`` (discovered) or ``plug-in of DIST``."""
        self.check(name)
        return self._origin[name]

    def summary(self, name: str, load: bool = True) -> str:
        """A one-line description: given at registration, else the member's ``summary`` attribute or the
        first line of its docstring (which imports it; with ``load=False``, where it came from)."""
        self.check(name)
        if self._summaries.get(name):
            return self._summaries[name]
        if not load:
            return self._origin[name]
        obj = self.get(name)
        text = getattr(obj, "summary", None) or (getattr(obj, "__doc__", None) or "").strip().splitlines()
        line = text if isinstance(text, str) else (text[0] if text else "")
        return line.strip().rstrip(".")

    def __contains__(self, name: object) -> bool:
        self._scan()
        try:
            return name in self._targets
        except TypeError:
            return False

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())
