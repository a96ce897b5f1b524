"""The paper's backend: NLopt ``LN_COBYLA`` on the formulation (13)–(16), (21) with hard boxes.

Variables are the 2N velocities u_c(t_k … t_{k+N−1}) with the bounds (16) as NLopt bounds; every
target's boxes (21) are inequality constraints (selected target with δ⁻, the others with δ⁺),
as the paper writes them. Each call is capped by ``maxtime`` (the paper's 40 ms), ``maxeval``
(NLopt's COBYLA can overrun ``maxtime``, NLopt issues #370/#182/#476) and ``xtol_rel`` /
``xtol_abs`` (without them it runs to the cap on every call). It starts from the plan the
controller passes, the previous solution shifted by one step.

COBYLA reports success on infeasible points, and with the zero-width box of δ⁻ = −s_max the hard
problem is infeasible during most transits: we evaluate what it returns and flag VIOLATION, hitting
a cap (TIME_CAP, EVAL_CAP) and overrunning the time cap by more than 10 % (OVERRUN).

The wall-clock cap makes a run depend on the machine's speed and load (not repeatable bit for bit);
``solver.cobyla_max_time = 0`` leaves only ``maxeval``, which is deterministic.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import socket
import subprocess
import sys
import time
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess

import nlopt
import numpy as np
from numpy.typing import NDArray

from vsmpc.problem import MPCProblem, StepData
from vsmpc.scenario import Scenario, SolverSettings
from vsmpc.solution import Solution, Status, finish

FloatArray = NDArray[np.float64]

STARTUP_TIMEOUT = 120.0
"""[s] for the child process to import vsmpc and build its optimiser (slow on a loaded machine)."""

_FAILURES = {nlopt.FAILURE, nlopt.INVALID_ARGS, nlopt.OUT_OF_MEMORY, nlopt.ROUNDOFF_LIMITED, nlopt.FORCED_STOP}


@dataclass(frozen=True)
class CobylaSettings:
    """The COBYLA backend's settings (the ``cobyla_*`` keys of the scenario's ``[solver]`` table).

    Attributes:
        max_time: NLopt ``maxtime`` per call [s] (the paper's 40 ms); 0: no time cap (deterministic).
        max_eval: NLopt ``maxeval`` per call.
        xtol_rel: NLopt ``xtol_rel``.
        xtol_abs: NLopt ``xtol_abs`` on every velocity [m/s].
        watchdog: a call with no answer after this long [s] is a hang; 0 runs in this process.
    """

    max_time: float = 0.04
    max_eval: int = 2000
    xtol_rel: float = 1e-6
    xtol_abs: float = 1e-6
    watchdog: float = 1.0

    @classmethod
    def from_solver_settings(cls, s: SolverSettings) -> CobylaSettings:
        return cls(s.cobyla_max_time, s.cobyla_max_eval, s.cobyla_xtol_rel, s.cobyla_xtol_abs, s.cobyla_watchdog)


class _Cobyla:
    """The NLopt optimiser of one problem, run where it is built (this process or the child)."""

    def __init__(self, problem: MPCProblem, settings: CobylaSettings) -> None:
        self.problem = p = problem
        n = p.horizon
        self.opt = opt = nlopt.opt(nlopt.LN_COBYLA, 2 * n)
        opt.set_exceptions_enabled(False)
        opt.set_lower_bounds(np.tile(p.u_min, n))
        opt.set_upper_bounds(np.tile(p.u_max, n))
        opt.set_min_objective(self._objective)
        n_con = 2 * p.n_targets * n * 2
        opt.add_inequality_mconstraint(self._constraints, np.full(n_con, 1e-10))
        if settings.max_time > 0:  # 0: evaluation cap only, deterministic
            opt.set_maxtime(settings.max_time)
        opt.set_maxeval(settings.max_eval)
        opt.set_xtol_rel(settings.xtol_rel)
        opt.set_xtol_abs(settings.xtol_abs)
        self._data: StepData | None = None

    def _positions(self, x: FloatArray) -> FloatArray:
        assert self._data is not None
        return self._data.camera_model + self.problem.tau * np.cumsum(x.reshape(-1, 2), axis=0)

    def _objective(self, x: FloatArray, grad: FloatArray) -> float:
        assert self._data is not None
        c = self._positions(x)
        lm = self.problem.landmark
        return float(np.sum((c - lm) ** 2) + np.sum((self._data.robots_pred - c[:, None, :]) ** 2))

    def _constraints(self, result: FloatArray, x: FloatArray, grad: FloatArray) -> None:
        assert self._data is not None
        c = self._positions(x)[None]
        half = result.size // 2
        result[:half] = (self._data.lower - c).ravel()
        result[half:] = (c - self._data.upper).ravel()

    def run(self, data: StepData, x0: FloatArray) -> tuple[FloatArray, int, int, float]:
        """(x, NLopt result code, evaluations, wall time [s]) of one call from ``x0``."""
        self._data = data
        start = time.perf_counter()
        x = self.opt.optimize(x0)
        elapsed = time.perf_counter() - start
        return np.asarray(x, dtype=float), int(self.opt.last_optimize_result()), int(self.opt.get_numevals()), elapsed


def die_with_parent() -> None:
    """Ask Linux to kill this process when its parent dies (a hung child would spin for ever)."""
    try:
        import ctypes
        import signal

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: the parent's watchdog and exit still stop it
        pass


def serve(conn: Connection, scenario: Scenario, horizon: int, settings: CobylaSettings) -> None:
    """The child process: answer (data, x0) requests with :meth:`_Cobyla.run` until None."""
    die_with_parent()
    cobyla = _Cobyla(MPCProblem(scenario, horizon), settings)
    conn.send("ready")
    while True:
        try:
            request = conn.recv()
        except EOFError:
            return
        if request is None:
            return
        conn.send(cobyla.run(*request))


CHILD_CODE = (
    "import sys\n"
    "from multiprocessing.connection import Connection\n"
    "conn = Connection(int(sys.argv[1]))\n"
    "sys.path[:] = conn.recv()\n"
    "from vsmpc.backends.cobyla import child_main\n"
    "child_main(conn)\n"
)
"""What the child interpreter runs: it takes the parent's ``sys.path``, then its target and arguments, over
the connection; it never imports the parent's ``__main__`` (see :class:`_Child`)."""


def child_main(conn: Connection) -> None:
    """The child's entry point: receive (target, args) and run ``target(conn, *args)``. An error ends the
    child with one line on stderr, no traceback; before it is ready, the parent raises it."""
    import sys

    try:
        target, args = conn.recv()
        target(conn, *args)
    except (EOFError, KeyboardInterrupt):
        pass
    except Exception as exc:
        message = f"{type(exc).__name__}: {exc}"
        with contextlib.suppress(OSError, EOFError, ValueError):
            conn.send(("error", message))
        print(f"vsmpc: the COBYLA child process stopped: {message}", file=sys.stderr)
        sys.exit(1)


class _Child:
    """A child process running :func:`serve`, killed and restarted when a call hangs.

    On POSIX it is a fresh interpreter (:data:`CHILD_CODE`) talking over a socket pair, not a
    ``multiprocessing`` process: the ``spawn`` and ``forkserver`` start methods re-import the parent's
    main module in the child, which runs a script's top-level code again (a script calling vsmpc
    without an ``if __name__ == "__main__":`` guard then starts a process while the child starts, and
    fails) and cannot be done at all for a script read from stdin (``python - < script.py``); ``fork``
    is unsafe in a process with threads. Elsewhere (Windows) it is a ``spawn`` process, whose script
    needs the guard, as :mod:`multiprocessing` documents."""

    def __init__(self, scenario: Scenario, horizon: int, settings: CobylaSettings, target: Callable[..., None]) -> None:
        self.args = (scenario, horizon, settings)
        self.target = target
        self.proc: subprocess.Popen[bytes] | BaseProcess | None = None
        self.conn: Connection | None = None

    def _alive(self) -> bool:
        if isinstance(self.proc, subprocess.Popen):
            return self.proc.poll() is None
        return self.proc is not None and self.proc.is_alive()

    def _launch(self) -> Connection:
        if os.name != "posix":
            ctx = multiprocessing.get_context("spawn")
            parent, child = ctx.Pipe()
            self.proc = ctx.Process(target=self.target, args=(child, *self.args), daemon=True, name="vsmpc-cobyla")
            self.proc.start()
            child.close()
            return parent
        ours, theirs = socket.socketpair()
        try:
            flags: list[str] = getattr(subprocess, "_args_from_interpreter_flags", list)()
            self.proc = subprocess.Popen(
                [sys.executable, *flags, "-c", CHILD_CODE, str(theirs.fileno())],
                pass_fds=(theirs.fileno(),),
                stdin=subprocess.DEVNULL,
            )
        except BaseException:
            ours.close()
            raise
        finally:
            theirs.close()
        parent = Connection(ours.detach())
        parent.send(list(sys.path))
        return parent

    def _start(self) -> None:
        parent = self.conn = self._launch()
        answer: object = None
        try:
            if isinstance(self.proc, subprocess.Popen):
                parent.send((self.target, self.args))
            if parent.poll(STARTUP_TIMEOUT):
                answer = parent.recv()
        except (EOFError, OSError):
            answer = None
        if answer != "ready":
            self.close(kill=True)
            why = f": {answer[1]}" if isinstance(answer, tuple) and len(answer) == 2 else ""
            raise RuntimeError(f"the COBYLA child process did not start{why}")

    def call(self, data: StepData, x0: FloatArray, timeout: float) -> tuple[FloatArray, int, int, float] | None:
        """The child's answer, or None if it gave none within ``timeout`` [s] (it is then killed)."""
        if not self._alive():
            self._start()  # before the clock of this call starts
        assert self.conn is not None and self.proc is not None
        try:
            self.conn.send((data, x0))
            if self.conn.poll(timeout):
                answer: tuple[FloatArray, int, int, float] = self.conn.recv()
                if len(answer) == 4:
                    return answer
        except (EOFError, OSError):
            pass
        self.close(kill=True)
        return None

    def close(self, kill: bool = False) -> None:
        if self.proc is None:
            return
        proc = self.proc
        try:
            if not kill and self.conn is not None:
                self.conn.send(None)
                _wait(proc, 1.0)
        except (OSError, EOFError):
            pass
        if self._alive():
            proc.kill()
            _wait(proc, 1.0)
        if self.conn is not None:
            self.conn.close()
        self.proc, self.conn = None, None


def _wait(proc: subprocess.Popen[bytes] | BaseProcess, timeout: float) -> None:
    if isinstance(proc, subprocess.Popen):
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(timeout)
    else:
        proc.join(timeout)


class CobylaBackend:
    """NLopt COBYLA with hard boxes and its own :class:`CobylaSettings`.

    NLopt's COBYLA can loop for ever inside its ``trstlp`` subroutine, which checks neither
    ``maxtime`` nor ``maxeval`` (NLopt issue #370; we hit it at N = 22 in about half of the runs of
    a sweep). So by default each call runs in a child process: a call with no answer after
    ``settings.watchdog`` seconds is a hang, the child is killed (and restarted for the next
    step) and the step is FAILED, falling back to the previous plan. ``watchdog = 0`` runs
    in this process, as does a daemonic process (e.g. a sweep worker, whose own ``--timeout``
    guards the run), which may not have children.
    """

    name = "cobyla"
    exact = False

    def __init__(
        self,
        problem: MPCProblem,
        settings: CobylaSettings | None = None,
        serve_target: Callable[..., None] = serve,
    ) -> None:
        self.problem = problem
        self.settings = settings = settings if settings is not None else CobylaSettings()
        self.max_time = settings.max_time
        self.watchdog = settings.watchdog
        if self.watchdog > 0 and multiprocessing.current_process().daemon:
            self.watchdog = 0.0
        self._local = _Cobyla(problem, settings) if self.watchdog == 0 else None
        self._child = _Child(problem.scenario, problem.horizon, settings, serve_target) if self.watchdog > 0 else None
        if self._child is not None:
            self._child._start()  # now, so that the first step's watchdog does not count the start-up
            weakref.finalize(self, self._child.close)
        self.hangs = 0
        """Calls killed by the watchdog."""

    def reset(self) -> None:
        """Nothing to forget: every call starts from the plan it is given."""

    def solve(self, data: StepData, warm: FloatArray | None = None) -> Solution:
        p = self.problem
        x0 = np.zeros((p.horizon, 2)) if warm is None else np.asarray(warm, dtype=float)
        x0 = np.clip(x0, p.u_min, p.u_max).ravel()
        start = time.perf_counter()
        if self._local is not None:
            answer: tuple[FloatArray, int, int, float] | None = self._local.run(data, x0)
        else:
            assert self._child is not None
            answer = self._child.call(data, x0, self.watchdog)
        if answer is None:  # hung: killed by the watchdog
            self.hangs += 1
            elapsed = time.perf_counter() - start
            return Solution(
                x0.reshape(p.horizon, 2),
                np.nan,
                np.nan,
                np.nan,
                elapsed,
                int(Status.FAILED | Status.OVERRUN),
                0,
                self.name,
            )
        x, code, evals, elapsed = answer
        status = int(Status.OK)
        if code == nlopt.MAXTIME_REACHED:
            status |= Status.TIME_CAP
        elif code == nlopt.MAXEVAL_REACHED:
            status |= Status.EVAL_CAP
        elif code in _FAILURES:
            status |= Status.FAILED
        if self.max_time > 0 and elapsed > 1.1 * self.max_time:
            status |= Status.OVERRUN
        u = x.reshape(p.horizon, 2)
        return finish(p, data, u, solve_time=elapsed, status=status, iterations=evals, backend=self.name)
