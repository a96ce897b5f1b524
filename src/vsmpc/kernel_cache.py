"""Where vsmpc's compiled kernels are kept between processes: a cache that survives installation.

numba's own cache keys a kernel by its source file's modification time and by the machine's CPU, so
a cache built anywhere else (a wheel's build) is stale after ``pip install`` and on another machine.
vsmpc's kernels (:func:`vsmpc.compiled.jit`) use this cache instead:

- **stamped by content**: a kernel's entries are valid while the bytes of its source file and of the
  files of every kernel it calls, transitively, are the same (:func:`dependencies`; their SHA-256),
  whatever the files' times. (numba's own cache checks the caller's file only: an edited callee left
  the compiled loop running its old, inlined code on a workspace of the new size, and the process
  crashed at exit with a corrupted heap.)
- **for a generic CPU**: vsmpc compiles its kernels for numba's ``generic`` x86-64 (or aarch64) target,
  unless ``NUMBA_CPU_NAME`` says otherwise, so that entries built on one machine load on every other
  of its architecture (measured on the paper's loop: as fast as code for this machine's CPU);
- **two folders**: the one shipped inside the package (``vsmpc/_kernels``, filled when the wheel is
  built: the first run after installing compiles nothing), read only; and a writable one for what it
  lacks, ``VSMPC_CACHE_DIR`` if set, else the user's cache folder (``$XDG_CACHE_HOME`` or ``~/.cache``,
  ``vsmpc/kernels``), else a folder in the temporary directory. With none writable (a read-only
  installation and home), kernels that are not shipped are compiled in each process, and one line
  says so;
- **checked**: an entry that cannot be read, or that holds another function (a damaged or swapped
  file), is discarded and compiled again, and the rebuilt entry replaces it.
"""

from __future__ import annotations

import hashlib
import os
import sys
import tempfile
import warnings
from collections.abc import Iterator
from functools import cache
from pathlib import Path
from typing import Any

PACKAGE = Path(__file__).resolve().parent
SHIPPED = PACKAGE / "_kernels"
"""The cache shipped inside the package (written by ``python -m vsmpc.warm_up --build``)."""


@cache
def source_stamp(path: str) -> str:
    """SHA-256 of a source file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _codes(code: Any) -> Iterator[Any]:
    """A code object and the code objects nested in it (closures, comprehensions)."""
    yield code
    for const in code.co_consts:
        if hasattr(const, "co_names"):
            yield from _codes(const)


def dependencies(py_func: Any) -> list[Path]:
    """The package's source files a kernel's machine code depends on: its own, and those of every
    kernel, intrinsic or function it names, transitively (a compiled caller carries its callees'
    code inlined, so a callee's edit must invalidate the caller's entries too)."""
    files: set[Path] = set()
    todo, seen = [py_func], set()
    while todo:
        fn = todo.pop()
        if id(fn) in seen:
            continue
        seen.add(id(fn))
        files.add(Path(fn.__code__.co_filename).resolve())
        for code in _codes(fn.__code__):
            for name in code.co_names:
                obj = fn.__globals__.get(name)
                inner = getattr(obj, "py_func", None) or getattr(obj, "_defn", None) or obj
                if hasattr(inner, "__code__") and hasattr(inner, "__globals__"):
                    todo.append(inner)
    return sorted(f for f in files if f.is_file())


def kernel_stamp(py_func: Any) -> str:
    """What a kernel's entries are valid for: the SHA-256 of its :func:`dependencies` (their paths, relative
    to the package for its own files, and their bytes): the same in every installation of the same sources."""
    h = hashlib.sha256()
    for path in dependencies(py_func):
        name = path.relative_to(PACKAGE).as_posix() if path.is_relative_to(PACKAGE) else str(path)
        h.update(name.encode() + b"\0" + source_stamp(str(path)).encode())
    return h.hexdigest()


@cache
def writable_dir() -> Path | None:
    """The folder new entries go to: ``VSMPC_CACHE_DIR``, the user's cache folder, a temporary one, or None."""
    candidates = []
    if os.environ.get("VSMPC_CACHE_DIR"):
        candidates.append(Path(os.environ["VSMPC_CACHE_DIR"]))
    else:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        candidates.append(Path(base) / "vsmpc" / "kernels")
        candidates.append(Path(tempfile.gettempdir()) / f"vsmpc-kernels-{os.getuid() if hasattr(os, 'getuid') else 0}")
    for path in candidates:
        try:
            path.mkdir(parents=True, exist_ok=True)
            tempfile.TemporaryFile(dir=path).close()
            return path
        except OSError:
            continue
    print(
        "vsmpc: no writable folder for the compiled kernels (set VSMPC_CACHE_DIR): kernels that are not "
        "shipped with the package are compiled in every process",
        file=sys.stderr,
    )
    return None


_NOTICE = {"shown": False}


def compiling_notice() -> None:
    """Say once per process, before the first kernel is compiled, that vsmpc compiles (so that a first
    run's long first step is explained): the first run after installing from source or updating; a wheel
    ships its kernels. ``VSMPC_QUIET_COMPILE=1`` silences it (the test suite sets it)."""
    if _NOTICE["shown"] or os.environ.get("VSMPC_QUIET_COMPILE"):
        return
    _NOTICE["shown"] = True
    print(
        "vsmpc: compiling the solver's kernels (the first run after installing or updating vsmpc from source; "
        "about 20-60 s on 2 cores): later runs load them",
        file=sys.stderr,
    )


def use_generic_cpu(numba: Any) -> None:
    """Compile for numba's generic CPU (portable entries) unless the user chose a CPU."""
    if "NUMBA_CPU_NAME" not in os.environ:
        numba.config.CPU_NAME = "generic"
        numba.config.CPU_FEATURES = ""


def kernel_cache(py_func: Any, bare: bool = False) -> Any:
    """The cache object of one kernel (what ``Dispatcher._cache`` holds); ``bare``: compiled without reference
    counting (:func:`vsmpc.compiled.bare_jit`), a flag numba's index does not hold, so it is in the entries' key."""
    from numba.core import caching

    class _Impl(caching.CompileResultCacheImpl):
        def __init__(self, func: Any, locator: Any) -> None:  # the locator is ours: no search
            self._lineno = func.__code__.co_firstlineno
            self._locator = locator
            modname = os.path.splitext(os.path.basename(func.__code__.co_filename))[0]
            fullname = f"{modname}.{func.__qualname__}"
            self._filename_base = self.get_filename_base(fullname, getattr(sys, "abiflags", ""))

    class _Locator(caching._CacheLocator):
        def __init__(self, func: Any, path: Path) -> None:
            self._func = func
            self._py_file = func.__code__.co_filename
            self._lineno = func.__code__.co_firstlineno
            self._path = str(path)

        def get_cache_path(self) -> str:
            return self._path

        def get_source_stamp(self) -> str:
            return kernel_stamp(self._func)

        def get_disambiguator(self) -> str:
            return f"{self._lineno}-bare" if bare else str(self._lineno)

        @classmethod
        def from_function(cls, py_func: Any, py_file: str) -> None:  # never searched for
            return None

    class KernelCache(caching.Cache):
        """Entries from the shipped folder or the writable one; new entries to the writable one."""

        _impl_class = _Impl  # type: ignore[assignment]

        def __init__(self, func: Any) -> None:
            self._name, self._py_func = repr(func), func
            self._user = writable_dir()
            self._impl = _Impl(func, _Locator(func, self._user if self._user is not None else SHIPPED))
            self._cache_path = str(self._user) if self._user is not None else str(SHIPPED)
            self._opened: list[Any] | None = None
            self.enable()

        @property
        def _files(self) -> list[Any]:
            """The index files, opened at the first load or save (when every callee is defined: the stamp
            covers their sources)."""
            if self._opened is None:
                stamp = self._impl.locator.get_source_stamp()
                base = self._impl.filename_base
                folders = (self._user, SHIPPED)
                self._opened = [caching.IndexDataCacheFile(str(d), base, stamp) for d in folders if d is not None]
            return self._opened

        @property
        def _writable(self) -> Any:
            return self._files[0] if self._user is not None else None

        @property  # numba's Cache keeps it as an attribute (flush() uses it)
        def _cache_file(self) -> Any:  # type: ignore[override]
            return self._files[0]

        def _load_overload(self, sig: Any, target_context: Any) -> Any:
            if not self._enabled:
                return None
            key = self._index_key(sig, target_context.codegen())
            for f in self._files:
                try:
                    data = f.load(key)
                    if data is None:
                        continue
                    cres = self._impl.rebuild(target_context, data)
                except Exception:  # a damaged entry: compile again (the new entry replaces it)
                    continue
                if cres.fndesc.qualname.split(".")[-1] != self._py_func.__name__:  # another function's entry
                    continue
                return cres
            compiling_notice()
            return None

        def _save_overload(self, sig: Any, data: Any) -> None:
            if not self._enabled or self._writable is None or not self._impl.check_cachable(data):
                return
            key = self._index_key(sig, data.codegen)
            try:
                self._writable.save(key, self._impl.reduce(data))
            except OSError as exc:  # a full disk, a folder gone read-only: keep the kernel in memory only
                if not _NOTICE.get("save_failed"):  # once a process, one line
                    _NOTICE["save_failed"] = True
                    warnings.warn(
                        f"vsmpc: cannot save a compiled kernel ({exc}); it is compiled again in the next process",
                        RuntimeWarning,
                        stacklevel=2,
                    )

    return KernelCache(py_func)
