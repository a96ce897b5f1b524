"""Replay a run: its logged measurements fed to a fresh agent, which answers the run's commands again.

The log holds every step's measurement (``measurement``, ``seen``, ``measurement_sigma``, the models'
on-board states; the truth in ``camera`` and ``robots``), so a run needs no world to be run again:
:func:`replay` builds an :class:`~vsmpc.agent.Agent` from the run's scenario, horizon, solver and
controller, gives it the measurement of each step and collects its commands. For a deterministic
solver (``dp``, ``qp``) they are the run's, bit for bit (:meth:`Replay.differences` says where not):
the agent reads nothing but its measurements. COBYLA's wall-clock cap makes its runs depend on the
machine's load, so their replays may differ (``solver.cobyla_max_time = 0`` makes them repeatable).

The same loop, with a measurement source of one's own, is how an agent is driven by a recorded data
set or by hardware (docs, "Driving the agent").
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vsmpc.agent import Agent
from vsmpc.errors import InputError
from vsmpc.messages import Command, Measurement
from vsmpc.models import log_arrays
from vsmpc.runlog import RunLog
from vsmpc.scenario import Scenario

FloatArray = NDArray[np.float64]

_AGENT_OPTIONS = frozenset({"controller", "selection", "estimator", "solver"})
"""What :func:`replay` passes on to the :class:`~vsmpc.agent.Agent`."""


@dataclass
class Replay:
    """What the agent answered to the logged measurements.

    Attributes:
        commands: the agent's command of every step.
        arrays: the commands and the agent's observations in the log's layout: ``selected``,
            ``u_camera``, ``camera_model``, ``robots_model``, ``uncertainty`` and the models' input
            arrays (``camera_acceleration``, ``robots_input``, ``climb_rate``, when the models have them).
    """

    commands: list[Command]
    arrays: dict[str, NDArray[Any]] = field(default_factory=dict)

    def differences(self, logged: dict[str, NDArray[Any]]) -> list[str]:
        """The arrays (of :attr:`arrays`) that differ from the log's, bit for bit; empty when the replay
        is the run."""
        out = []
        for name, mine in self.arrays.items():
            theirs = logged.get(name)
            if theirs is None:
                continue
            if mine.shape != theirs.shape or not np.array_equal(mine, theirs):
                out.append(name)
        return out


def measurement_of(arrays: dict[str, NDArray[Any]], k: int, state_names: tuple[str, ...]) -> Measurement:
    """Step k's measurement as the log holds it."""
    return Measurement(
        arrays["measurement"][k],
        arrays["seen"][k],
        float(arrays["measurement_sigma"][k]),
        {name: arrays[name][k] for name in state_names},
        {"camera": arrays["camera"][k], "robots": arrays["robots"][k]},
    )


def _from_folder(folder: Path) -> tuple[Scenario, int, str, str, dict[str, NDArray[Any]]]:
    """A run folder's scenario, horizon, solver, controller and arrays, checked (:func:`vsmpc.results.read_run`)."""
    from vsmpc.results import read_run

    log = read_run(folder)
    return log.scenario, log.horizon, log.solver, log.controller, log.arrays


def replay(source: RunLog | str | Path, **agent_options: Any) -> Replay:
    """Feed the measurements of a run (a :class:`~vsmpc.runlog.RunLog` or a run folder) to a fresh agent.

    The agent is the run's: its scenario (estimator, selection policy and search included), horizon,
    solver and controller; ``agent_options`` (``selection=``, ``estimator=``, ``controller=``, objects or
    names) replace them, e.g. a policy object the run was given in code. A fleet run (a
    :class:`~vsmpc.fleet.log.FleetLog` or its folder) is replayed by :func:`vsmpc.fleet.loop.replay_fleet`.
    """
    from vsmpc.fleet.log import FleetLog, is_fleet_folder

    if isinstance(source, FleetLog) or (isinstance(source, (str, os.PathLike)) and is_fleet_folder(Path(source))):
        if agent_options:
            first = sorted(agent_options)[0]
            raise InputError(first, agent_options[first], "a fleet run is replayed with its own agent")
        from vsmpc.fleet.loop import replay_fleet

        return replay_fleet(source if isinstance(source, FleetLog) else Path(source))  # type: ignore[return-value]
    unknown = sorted(set(agent_options) - _AGENT_OPTIONS)
    if unknown:
        raise InputError(
            unknown[0], agent_options[unknown[0]], f"not an agent option ({', '.join(sorted(_AGENT_OPTIONS))})"
        )
    if isinstance(source, RunLog):
        s, horizon, controller, arrays = source.scenario, source.horizon, source.controller, source.arrays
        solver = source.solver
        if not isinstance(s, Scenario):
            raise InputError("log.scenario", s, "expected a Scenario")
        from vsmpc.results import check_run_arrays

        check_run_arrays(arrays, s.n_robots, "log", s)
    elif isinstance(source, (str, os.PathLike)):
        s, horizon, solver, controller, arrays = _from_folder(Path(source))
    else:
        raise InputError("source", source, "expected a RunLog or a run folder")
    if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or horizon < 1:
        raise InputError("horizon", horizon, "must be an integer >= 1")
    missing = [n for n in ("measurement", "measurement_sigma") if n not in arrays]
    if missing:
        raise InputError(
            "RUN_DIR",
            ", ".join(missing),
            "the log has no measurements (written before logs held them): run it again to replay it",
        )
    from vsmpc.validation import check_runnable

    steps = int(arrays["t"].size)
    options: dict[str, Any] = {"controller": controller, **agent_options}
    if options["controller"] == "mpc":
        options["solver"] = solver
    desired = check_runnable(
        s, horizon, steps, options.get("solver", "baseline") if options["controller"] == "mpc" else "baseline"
    )
    agent = Agent(s, horizon, desired, **options)
    extras = log_arrays(s)
    states = tuple(a.name for a in extras if a.role == "state")
    inputs = {a.name: np.empty(a.full_shape(steps, s.n_robots)) for a in extras if a.role == "input"}
    out: dict[str, NDArray[Any]] = {
        "selected": np.empty(steps, dtype=np.int64),
        "u_camera": np.empty((steps, 2)),
        "camera_model": np.empty((steps, 2)),
        "robots_model": np.empty((steps, s.n_robots, 2)),
        "uncertainty": np.empty((steps, s.n_robots + 1)),
    }
    commands = []
    for k in range(steps):
        obs = agent.observe(k, measurement_of(arrays, k, states))
        out["camera_model"][k], out["robots_model"][k], out["uncertainty"][k] = (
            obs.camera_model,
            obs.robots_model,
            obs.uncertainty,
        )
        cmd = agent.act(obs)
        agent.propagate(cmd)
        commands.append(cmd)
        out["selected"][k], out["u_camera"][k] = cmd.target, cmd.velocity
        for name, value in agent.input_arrays(cmd).items():
            inputs[name][k] = value
    return Replay(commands, {**out, **inputs})
