"""Progress on long work: a tqdm bar on a terminal, a plain line every few seconds elsewhere.

On a terminal the bar redraws itself in place. Piped output (CI logs, ``tee``, notebooks) would get
either nothing (tqdm's ``disable=None`` on a non-terminal) or a stream of carriage returns, so
there :class:`LineProgress` writes one plain line every :data:`PERIOD` seconds, and one at the end.
"""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO

PERIOD = 10.0
"""Seconds between two progress lines on a non-terminal."""


class LineProgress:
    """``desc: 120/375 steps (32 %), 3.1 s`` every :data:`PERIOD` seconds; tqdm's small interface."""

    def __init__(self, total: int, desc: str, unit: str, initial: int = 0, file: TextIO | None = None) -> None:
        self.total, self.desc, self.unit, self.n = total, desc, unit, initial
        self.file = file if file is not None else sys.stderr
        self.start = self.last = time.monotonic()
        self.postfix = ""

    def update(self, n: int = 1) -> None:
        self.n += n
        now = time.monotonic()
        if now - self.last >= PERIOD:
            self.last = now
            self._line(now)

    def set_postfix(self, refresh: bool = False, **values: Any) -> None:
        self.postfix = ", " + ", ".join(f"{k} {v}" for k, v in values.items())

    def _line(self, now: float) -> None:
        share = f" ({self.n / self.total:.0%})" if self.total else ""
        print(
            f"{self.desc}: {self.n}/{self.total} {self.unit}s{share}, {now - self.start:.1f} s{self.postfix}",
            file=self.file,
            flush=True,
        )

    def close(self) -> None:
        if time.monotonic() - self.start >= PERIOD:  # short work needs no line
            self._line(time.monotonic())

    def __enter__(self) -> LineProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def progress(total: int, desc: str, unit: str, enabled: bool = True, initial: int = 0) -> Any:
    """A tqdm bar on a terminal, a :class:`LineProgress` on a pipe, or a silent bar if not ``enabled``."""
    from tqdm import tqdm

    if enabled and not sys.stderr.isatty():
        return LineProgress(total, desc, unit, initial)
    return tqdm(
        total=total,
        initial=initial,
        desc=desc,
        unit=unit,
        disable=not enabled,
        leave=False,
        file=sys.stderr,
        smoothing=0.05,
    )
