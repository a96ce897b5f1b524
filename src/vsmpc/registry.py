"""One registry per kind of plug-in: backends, controllers, selection policies, estimators, vehicles.

A registry maps a name (as a scenario file or a command line writes it: ``qp``, ``round-robin``)
to a factory. A new implementation is one new file plus one ``register`` line in its package's
``__init__``; the conformance tests iterate over :meth:`Registry.names`, so a new member gets its
checks for free. An unknown name is an :class:`~vsmpc.errors.InputError` naming the field and the
known names.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Generic, TypeVar

from vsmpc.errors import InputError

F = TypeVar("F", bound=Callable[..., object])


class Registry(Generic[F]):
    """Named factories of one kind of plug-in.

    Attributes:
        kind: what the members are (``"solver"``), used in error messages.
        field: the field an unknown name is reported against (``"solver"``).
    """

    def __init__(self, kind: str, field: str) -> None:
        self.kind = kind
        self.field = field
        self._factories: dict[str, F] = {}

    def register(self, name: str, factory: F) -> F:
        """Add ``factory`` under ``name``; returns it. A name can be registered once."""
        if name in self._factories:
            raise ValueError(f"{self.kind} {name!r} is registered already")
        self._factories[name] = factory
        return factory

    def get(self, name: str) -> F:
        """The factory called ``name``; :class:`InputError` naming :attr:`field` if there is none."""
        try:
            return self._factories[name]
        except (KeyError, TypeError):
            raise InputError(self.field, name, f"unknown {self.kind} (known: {', '.join(self._factories)})") from None

    def names(self) -> tuple[str, ...]:
        """The registered names, in registration order."""
        return tuple(self._factories)

    def __contains__(self, name: object) -> bool:
        return name in self._factories

    def __iter__(self) -> Iterator[str]:
        return iter(self._factories)
