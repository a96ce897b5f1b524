"""Errors raised on bad user input.

Every rejection of something a user typed (a scenario file, a CLI option, a noise file, a run
folder) is an :class:`InputError`: one line naming the field, with its path, and the offending
value. The CLI turns it into that line on stderr and exit code 2, without a traceback.
"""

from __future__ import annotations


class InputError(ValueError):
    """Bad user input: ``field`` is the path of the field (``robots[1].sigma``), ``value`` what was given."""

    def __init__(self, field: str, value: object, problem: str) -> None:
        """``field`` names what the user gave (a scenario field, a library argument such as
        ``horizon``; the command line reports library arguments as its options, ``--horizon``)."""
        self.field = field
        self.value = value
        self.problem = problem
        got = "" if value is None else f" (got {_short(value)})"
        super().__init__(f"{field}: {problem}{got}")

    def __reduce__(self) -> tuple[type[InputError], tuple[str, object, str]]:
        """Picklable (a worker's error reaches its parent: multiprocessing, Dask)."""
        return (type(self), (self.field, self.value, self.problem))


def _short(value: object, limit: int = 80, path_limit: int = 1024) -> str:
    """The value on one line, at most ``limit`` characters (the start kept); a path (a string or path
    object naming a file: a path separator in it) up to ``path_limit``, and beyond that its start and its
    end, so that a long path keeps the file name."""
    import os

    text = " ".join(repr(value).split())  # one line: an array's or a container's repr spans several
    is_path = isinstance(value, os.PathLike) or (isinstance(value, str) and ("/" in value or os.sep in value))
    if is_path:
        if len(text) <= path_limit:
            return text
        half = (path_limit - 3) // 2
        return text[:half] + "..." + text[-half:]
    return text if len(text) <= limit else text[: limit - 3] + "..."
