"""The fleet's multi-agent environment: PettingZoo's parallel API over :class:`~vsmpc.fleet.loop.FleetLoop`.

``FleetTargetEnv(scenario="two-uavs")``: one agent per camera, ``camera_0`` … ``camera_{N_c−1}``; each step every
live camera chooses its target, ``Discrete(N_r + 1)`` (0 its own landmark need, i robot i), and its MPC flies it
there: the actions are the fleet assignment (:mod:`vsmpc.fleet.assignment`), passed to
:meth:`FleetLoop.step(targets=) <vsmpc.fleet.loop.FleetLoop.step>`.

Following ``info["paper_target"]`` reproduces ``FleetLoop(fleet, seed=s, assignment="paper").run()`` bit for bit
(every log array but ``solve_time``), and so ``vsmpc run FILE --selection paper``, with the search on a miss on or
off: given targets fly with the search of each camera's whole view, which is the paper assignment's own.

An action is an ``int``, a NumPy integer or a 0-d integer array in the agent's action space; anything else (a
bool, a float even 2.0, a string, None, an array of another shape, a target that does not exist) is an
:class:`InvalidAction` (Gymnasium's ``gymnasium.error.InvalidAction``, also a ``ValueError``) naming the agent and
the action, and the step is not taken.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray
from pettingzoo import ParallelEnv

from vsmpc.agent import NO_TARGET
from vsmpc.envs.core import InvalidAction
from vsmpc.errors import InputError
from vsmpc.fleet.log import FleetLog, fleet_metrics
from vsmpc.fleet.loop import FleetLoop
from vsmpc.fleet.scenario import FleetScenario
from vsmpc.noise import check_seed

FloatArray = NDArray[np.float64]

POSITION_BOUND = 1e6
"""The bound of the observation's positions [m] (± this)."""
RATIO_BOUND = 1e6
"""The bound of the observation's ratios p/p_max (clipped to [0, this])."""
StepResult = tuple[dict[str, FloatArray], dict[str, float], dict[str, bool], dict[str, bool], dict[str, dict[str, Any]]]
"""(observations, rewards, terminations, truncations, infos), each a dict over the agents."""


class InvalidAgentAction(InvalidAction):
    """An agent's action outside its action space (an :class:`InvalidAction`), naming the agent."""

    def __init__(self, agent: str, action: Any, space: spaces.Space[Any]) -> None:
        self.agent, self.action, self.space = agent, action, space
        text = " ".join(repr(action).split())
        text = text if len(text) <= 80 else text[:77] + "..."
        Exception.__init__(self, f"{agent}: action {text} ({type(action).__name__}) is not in the action space {space}")


def as_fleet(scenario: Any) -> FleetScenario:
    """``scenario`` as a :class:`FleetScenario`: one as it is, or a packaged name or a file read by
    :func:`vsmpc.fleet.file.load`; an InputError when it is anything else or not a fleet."""
    if isinstance(scenario, FleetScenario):
        return scenario
    if not isinstance(scenario, (str, os.PathLike)):
        raise InputError("scenario", scenario, "expected a FleetScenario, a packaged fleet's name or a scenario file")
    from vsmpc.fleet.file import load

    f = load(scenario)
    if not isinstance(f, FleetScenario):
        raise InputError(
            "scenario",
            str(scenario),
            "not a fleet (one camera and one landmark): FleetTargetEnv needs [[cameras]] or [[landmarks]] "
            "(vsmpc/TargetSelection-v0 runs a single camera)",
        )
    return f


class FleetTargetEnv(ParallelEnv):
    """The fleet's closed loop, every camera an agent choosing its target each step (PettingZoo's parallel API).

    Observation of camera c (a float64 ``Box`` of 2 + 2 N_r + 3 (N_r + 1), its view after the step's correction,
    docs/interpretation.md §18; target 0 is its own landmark need, j robot j):

        [0:2] its model position c_m(t_k) [m]; [2:2+2N_r] the robot models r_im(t_k), [x_1, y_1, x_2, …] [m]
        (within ±1e6); then three (N_r+1,) blocks: p_j/p_max_j of its view, p_j(t_{k+N})/p_max_j (the prediction
        (19) the paper rule compares), both clipped to [0, 1e6]; and 1.0 where target j is in its view at t_k.

    Reward of camera c: minus its view's threshold excess after the step, −Σ_j max(p_j/p_max_j − 1, 0) (zero while
    its view is strict; the robot entries are shared by every camera's view, the landmark need is its own).
    After the last step the loop observes nothing more: that step's observation repeats step K−1's and its
    reward is of the propagated (uncorrected) view.
    No termination; every agent is truncated at step K (``steps=`` or the scenario's), then ``agents`` is empty.

    Info of an agent: after ``reset`` ``k`` = 0, ``seed`` (the run's) and ``paper_target``; after a step ``k``
    (the step just run), ``target`` (the target flown), ``followed_paper`` (it is what the paper assignment chose
    for that step) and ``paper_target``: what the ``paper`` assignment (rule (20) camera by camera over the
    targets not yet taken) chooses on the returned observation, the action that follows the paper (:data:`NO_TARGET`
    after the last step); at the last step also ``is_success``, the run's strict (:func:`fleet_metrics`).

    ``reset(seed=s)`` draws the noise of seed s as ``FleetLoop(fleet, seed=s)``; ``reset()`` draws a new seed from
    the environment's generator (seeded by the last ``reset(seed=)``, else from entropy).

    Args:
        scenario: a :class:`FleetScenario`, the name of a packaged fleet (``"two-uavs"``, ``"fleet"``) or a file.
        horizon, solver, steps, estimator: as :class:`~vsmpc.fleet.loop.FleetLoop`'s.
    """

    metadata = {"name": "vsmpc_fleet_v0", "render_modes": [], "is_parallelizable": True}  # noqa: RUF012
    render_mode = None

    def __init__(
        self,
        scenario: FleetScenario | str | os.PathLike[Any] = "two-uavs",
        *,
        horizon: int | None = None,
        solver: str | None = None,
        steps: int | None = None,
        estimator: str | None = None,
    ) -> None:
        self.fleet = as_fleet(scenario)
        self.loop = FleetLoop(
            self.fleet, horizon=horizon, solver=solver, steps=steps, estimator=estimator, assignment="paper"
        )
        nc, nr = self.fleet.n_cameras, self.fleet.n_robots
        self.possible_agents = [f"camera_{c}" for c in range(nc)]
        self.agents: list[str] = []
        self._index = {a: c for c, a in enumerate(self.possible_agents)}
        nt = nr + 1
        low = np.concatenate([np.full(2 + 2 * nr, -POSITION_BOUND), np.zeros(3 * nt)])
        high = np.concatenate([np.full(2 + 2 * nr, POSITION_BOUND), np.full(2 * nt, RATIO_BOUND), np.ones(nt)])
        self._observation_spaces = {a: spaces.Box(low, high, dtype=np.float64) for a in self.possible_agents}
        self._action_spaces = {a: spaces.Discrete(nt) for a in self.possible_agents}
        self._state_space = spaces.Box(np.tile(low, nc), np.tile(high, nc), dtype=np.float64)
        self._rng: np.random.Generator | None = None
        self._paper: list[int] = [NO_TARGET] * nc
        self._observations: dict[str, FloatArray] = {}

    # ------------------------------------------------------------------ spaces
    def _agent(self, agent: Any) -> int:
        if agent not in self._index:
            raise InputError("agent", agent, f"unknown agent (the agents: {', '.join(self.possible_agents)})")
        return self._index[agent]

    def observation_space(self, agent: str) -> spaces.Box:
        """The agent's observation space (the same object at every call)."""
        return self._observation_spaces[self.possible_agents[self._agent(agent)]]

    def action_space(self, agent: str) -> spaces.Discrete:
        """``Discrete(N_r + 1)``: 0 the camera's own landmark need, i robot i (the same object at every call)."""
        return self._action_spaces[self.possible_agents[self._agent(agent)]]

    @property
    def state_space(self) -> spaces.Box:
        """The space of :meth:`state`: every camera's observation space, concatenated."""
        return self._state_space

    def state(self) -> FloatArray:
        """The global state: every camera's current observation, in the agents' order, concatenated."""
        return np.concatenate([self._observe(c) for c in range(self.fleet.n_cameras)])

    # ------------------------------------------------------------------ observations
    def _observe(self, c: int) -> FloatArray:
        v = self.loop.views[c]
        pos = np.concatenate([np.asarray(v.camera_model, dtype=np.float64), np.ravel(v.robots_model)])
        return np.concatenate(
            [
                np.clip(pos, -POSITION_BOUND, POSITION_BOUND),
                np.clip(v.uncertainty / v.thresholds, 0.0, RATIO_BOUND),
                np.clip(v.uncertainty_predicted / v.thresholds, 0.0, RATIO_BOUND),
                np.asarray(v.seen, dtype=np.float64),
            ]
        ).astype(np.float64, copy=False)

    def _paper_targets(self) -> list[int]:
        """The paper assignment on the loop's current views (stateless: the loop's state is not touched)."""
        return [int(j) for j in self.loop.assignment.assign(self.loop.views, self.loop.landmark)]

    # ------------------------------------------------------------------ the API
    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, FloatArray], dict[str, dict[str, Any]]]:
        """A new run from t_0: (observations, infos) of every camera."""
        if seed is not None:
            seed = check_seed(seed)
            self._rng = np.random.default_rng(seed)
        elif self._rng is None:
            self._rng = np.random.default_rng()
        run_seed = seed if seed is not None else int(self._rng.integers(0, 2**63 - 1))
        self.loop.reset(seed=run_seed)
        self.agents = list(self.possible_agents)
        self._paper = self._paper_targets()
        self._observations = {a: self._observe(c) for c, a in enumerate(self.agents)}
        infos = {a: {"k": 0, "seed": run_seed, "paper_target": self._paper[c]} for c, a in enumerate(self.agents)}
        return dict(self._observations), infos

    def _action(self, agent: str, action: Any) -> int:
        x = action
        if isinstance(x, np.ndarray) and x.shape == () and np.issubdtype(x.dtype, np.integer):
            x = x[()]
        if isinstance(x, np.integer):
            x = int(x)
        space = self._action_spaces[agent]
        if isinstance(x, bool) or not isinstance(x, int) or not space.contains(x):
            raise InvalidAgentAction(agent, action, space)
        return x

    def step(self, actions: dict[str, Any]) -> StepResult:
        """Step k with every camera flying to its action: (observations, rewards, terminations, truncations,
        infos), each a dict over the agents live before the step. ``actions``: one per live agent."""
        if not self.agents:
            raise RuntimeError("no live agents: call reset() to start a run")
        if not isinstance(actions, dict):
            raise InputError("actions", actions, f"expected a dict of one action per agent ({', '.join(self.agents)})")
        unknown = sorted(set(actions) - set(self.agents), key=str)
        missing = [a for a in self.agents if a not in actions]
        if unknown or missing:
            problem = "expected one action per live agent"
            problem += f"; missing: {', '.join(missing)}" if missing else ""
            problem += f"; not live: {', '.join(map(str, unknown))}" if unknown else ""
            raise InputError("actions", sorted(actions, key=str), problem)
        targets = [self._action(a, actions[a]) for a in self.agents]
        k, chosen_by_paper = self.loop.k, self._paper
        flown = self.loop.step(targets)
        done = self.loop.done
        unc, thr = self.loop.estimator.views()
        excess = np.maximum(unc / thr - 1.0, 0.0).sum(axis=1)
        if not done:
            self._paper = self._paper_targets()
            self._observations = {a: self._observe(c) for c, a in enumerate(self.agents)}
        else:
            self._paper = [NO_TARGET] * len(self.agents)
        agents = self.agents
        rewards = {a: -float(excess[c]) for c, a in enumerate(agents)}
        terminations = dict.fromkeys(agents, False)
        truncations = dict.fromkeys(agents, done)
        infos: dict[str, dict[str, Any]] = {
            a: {
                "k": k,
                "target": flown[c],
                "followed_paper": flown[c] == chosen_by_paper[c],
                "paper_target": self._paper[c],
            }
            for c, a in enumerate(agents)
        }
        if done:
            strict = bool(fleet_metrics(self.loop.log())["strict"])
            for info in infos.values():
                info["is_success"] = strict
            self.agents = []
        return dict(self._observations), rewards, terminations, truncations, infos

    def log(self) -> FleetLog:
        """The run's :class:`~vsmpc.fleet.log.FleetLog` so far (:meth:`FleetLoop.log`)."""
        return self.loop.log()

    def render(self) -> None:
        """No rendering (``render_modes`` is empty): the fleet's figures are drawn from :meth:`log`."""
        return None

    def close(self) -> None:
        """Nothing to free."""
