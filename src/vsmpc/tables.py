"""A TOML table read with its path, so that every error names the field (``robots[1].sigma``).

The scenario file reader (:mod:`vsmpc.scenario_file`) and the trajectory tables
(:mod:`vsmpc.trajectory_file`) read every key through it: a missing key, a wrong type, NaN/inf or
a key nobody read (:meth:`Table.finish`) is an :class:`~vsmpc.errors.InputError` naming the key.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

from vsmpc.errors import InputError
from vsmpc.limits import check_integer, check_number

Vec2 = tuple[float, float]
_number = check_number


class Names(Protocol):
    """What :meth:`Table.registered` needs of a registry (:class:`vsmpc.registry.Registry`)."""

    def check(self, name: object, field: str | None = None) -> str: ...


class Table:
    """A TOML table read with its path, so that every error names the field."""

    def __init__(self, data: Any, path: str) -> None:
        if not isinstance(data, dict):
            raise InputError(path or "<root>", data, "expected a table")
        self.data = data
        self.path = path
        self.used: set[str] = set()

    def _key(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default: Any = ...) -> Any:
        self.used.add(key)
        if key not in self.data:
            if default is ...:
                raise InputError(self._key(key), None, "missing required field")
            return default
        return self.data[key]

    def number(self, key: str, default: Any = ..., *, positive: bool = False) -> float:
        value = self.raw(key, default)
        return _number(self._key(key), value, positive=positive)

    def integer(self, key: str, default: Any = ..., *, minimum: int | None = None) -> int:
        return check_integer(self._key(key), self.raw(key, default), minimum=minimum)

    def vec2(self, key: str, default: Any = ...) -> Vec2:
        name, value = self._key(key), self.raw(key, default)
        if not isinstance(value, (list, tuple)) or len(value) != 2:
            raise InputError(name, value, "expected a pair [x, y]")
        return (_number(f"{name}[0]", value[0]), _number(f"{name}[1]", value[1]))

    def registered(self, key: str, default: str, registry: Names) -> str:
        """A name that ``registry`` knows (InputError naming this field and the known names when it does not)."""
        return registry.check(self.raw(key, default), self._key(key))

    def choice(self, key: str, default: str, known: tuple[str, ...]) -> str:
        """One of the names ``known`` (InputError naming the field and the known names)."""
        value = self.raw(key, default)
        if value not in known:
            raise InputError(self._key(key), value, f"unknown model (known: {', '.join(known)})")
        return str(value)

    def boolean(self, key: str, default: bool) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise InputError(self._key(key), value, "expected true or false")
        return value

    def table(self, key: str) -> Table:
        return Table(self.raw(key), self._key(key))

    def finish(
        self, hint: Callable[[str], str | None] | None = None, order: Callable[[str], int] | None = None
    ) -> None:
        """Refuse a key nobody read, the first in the file first (or by ``order``); ``hint(key)`` may say what
        it means elsewhere (``only for model = …``)."""
        unknown = [k for k in self.data if k not in self.used]
        if order is not None:
            unknown.sort(key=order)
        if unknown:
            key = unknown[0]
            problem = (hint(key) if hint is not None else None) or "unknown key"
            raise InputError(self._key(key), self.data[key], problem)
