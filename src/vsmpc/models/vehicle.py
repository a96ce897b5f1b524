"""The runtime interfaces of the models: what the world, the agent and the MPC ask of each.

- :class:`CameraModel`: the camera's kinematics (1)–(3), its command bounds (16), its positions
  over a horizon from a plan (4), (7), its extra state (a velocity) and its block of the dense QP;
- :class:`RobotModel`: the robots' kinematics (1)–(3), their law (8), their noise as the world
  draws it and as the estimators read it, and their models' prediction over a horizon;
- :class:`SensorModel`: the measurements (9)–(12), the field of view at a state, its extra state
  (an altitude) and its inputs;
- :class:`ProblemPart`: what a model adds to the MPC problem (13)–(16), (21): decision variables,
  rows, costs and bounds. The paper's models add none, so the paper's problem is exactly the
  paper's; a model beyond it adds a part (:meth:`CameraModel.problem_part`).

Every method that needs a model's extra state takes the step's on-board states, a mapping by
log-array name (:data:`~vsmpc.models.spec.State`), and reads its own entries; a model's
``start_state`` and ``advance`` return its entries of that mapping. Shared code passes the mapping
along and never asks which model it holds.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from vsmpc.messages import Measurement

FloatArray = NDArray[np.float64]
State = Mapping[str, Any]
"""The on-board states of a step by log-array name (``{"robots_heading": θ}``): what every model
method that needs its extra state is given; each model reads its own entries."""
Plan = Mapping[str, FloatArray]
"""The planned inputs a problem part adds, by name, each (N, …) (``{"climb_rate": w}``)."""
Key = tuple[str, int]
"""A block of the dense QP: (variable or row name, axis); 0 for a block of both axes."""


class DenseQP(Protocol):
    """The dense QP in the states (:mod:`vsmpc.backends.qp_dense`) as the models see it while they add
    their blocks. Variables and rows come in blocks of N (one per horizon step)."""

    n: int
    tau: float
    H: FloatArray
    f: FloatArray
    bl: FloatArray
    bu: FloatArray
    eye: FloatArray
    """I (N × N)."""
    diff: FloatArray
    """The first difference D (N × N): (D x)_n = x_n − x_{n−1}, x_0 given in the first row's bounds."""

    def col(self, key: Key) -> int:
        """The first column of a variable block."""
        ...

    def row(self, key: Key) -> int:
        """The first entry of a row block in ``bl``/``bu`` (variables' own bounds come first)."""
        ...

    def add_rows(self, key: Key, blocks: dict[Key, FloatArray]) -> None:
        """Rows ``Σ_b blocks[b] · x[b]`` (each block N × N) under ``key``."""
        ...


class ProblemPart(Protocol):
    """What a model adds to the MPC problem (see the module docstring); see :class:`PartBase`.

    Attributes:
        name: the model's name.
        widens: whether its plan widens the boxes (21) (then the non-selected boxes are all kept).
        couples_axes: whether its variables tie the axes together (one dense QP for both).
        qp_variables: its variable blocks in the dense QP (one per name, for both axes).
    """

    name: str
    widens: bool
    couples_axes: bool
    qp_variables: tuple[str, ...]

    def default_plan(self) -> dict[str, FloatArray]:
        """Its planned inputs when a backend gives none (zeros)."""
        ...

    def clip(self, plan: Plan) -> tuple[dict[str, FloatArray], float]:
        """Its planned inputs within their bounds, and the largest violation before clipping."""
        ...

    def widening(self, data: Any, plan: Plan) -> FloatArray | None:
        """How much every box (21) widens on each side at the plan [m], (N, 2), or None."""
        ...

    def cost(self, data: Any, plan: Plan) -> float:
        """What it adds to the cost (14) [m²]."""
        ...

    def bound_violation(self, data: Any, u: FloatArray, plan: Plan) -> float:
        """The largest violation of its bounds by the camera's plan ``u`` (N, 2) and its inputs."""
        ...

    def qp_box_terms(self, axis: int) -> dict[Key, float]:
        """Coefficients of its variables in the lower rows of the boxes of ``axis`` (the upper rows
        take the opposite)."""
        ...

    def qp_rows(self, qp: DenseQP) -> None:
        """Its rows (after every axis' rows)."""
        ...

    def qp_bounds(self, qp: DenseQP) -> None:
        """Its constant cost terms and bounds."""
        ...

    def qp_update(self, qp: DenseQP, data: Any) -> FloatArray | None:
        """Its bounds of this step; returns how far the box rows' bounds shift per axis (2,), or None."""
        ...

    def qp_plan(self, qp: DenseQP, x: FloatArray, data: Any) -> dict[str, FloatArray]:
        """Its planned inputs from the QP's solution ``x``."""
        ...


class PartBase:
    """Defaults of :class:`ProblemPart`: nothing added (a part overrides what it adds)."""

    name = "part"
    widens = False
    couples_axes = False
    qp_variables: tuple[str, ...] = ()

    def default_plan(self) -> dict[str, FloatArray]:
        return {}

    def clip(self, plan: Plan) -> tuple[dict[str, FloatArray], float]:
        return dict(plan), 0.0

    def widening(self, data: Any, plan: Plan) -> FloatArray | None:
        return None

    def cost(self, data: Any, plan: Plan) -> float:
        return 0.0

    def bound_violation(self, data: Any, u: FloatArray, plan: Plan) -> float:
        return 0.0

    def qp_box_terms(self, axis: int) -> dict[Key, float]:
        return {}

    def qp_rows(self, qp: DenseQP) -> None:
        pass

    def qp_bounds(self, qp: DenseQP) -> None:
        pass

    def qp_update(self, qp: DenseQP, data: Any) -> FloatArray | None:
        return None

    def qp_plan(self, qp: DenseQP, x: FloatArray, data: Any) -> dict[str, FloatArray]:
        return {}


class CameraModel(Protocol):
    """What the world, the agent and the MPC need of the camera's vehicle.

    Attributes:
        name: the model's name.
        tau: sampling period τ [s].
        velocity_min, velocity_max: velocity bounds u_c⁻, u_c⁺ per axis [m/s], eq. (16), (2,).
        start: the initial position c(t0) [m], world frame, (2,).
        command_min, command_max: bounds of its command per axis (the MPC's decision variables):
            the velocity bounds (16) [m/s] for the paper's camera.
        sigma: σ_c [m/s], the velocity noise per axis (the world's draws are σ_c z).
        chain: whether the MPC in its commands is the paper's per-axis chain (c_n − c_{n−1} bounded),
            which ``dp``, ``cobyla`` and the paper's ``qp`` solve.
        velocity_input: whether its command is a velocity (a step may then be given one).
        input_array: the log array of its command, or None when the command is the velocity (logged as
            ``u_camera``).
        qp_states: its variable blocks per axis in the dense QP; ``"c"`` the positions c_1 … c_N.
        settle_steps: steps the MPC takes beyond a leg's flight to centre the target (the look-ahead's
            default ``settle``).
    """

    name: str
    tau: float
    velocity_min: FloatArray
    velocity_max: FloatArray
    start: FloatArray
    command_min: FloatArray
    command_max: FloatArray
    sigma: float
    chain: bool
    velocity_input: bool
    input_array: str | None
    qp_states: tuple[str, ...]
    settle_steps: float

    def start_state(self) -> dict[str, Any]:
        """Its extra states at t_0 (none for the paper's camera)."""
        ...

    def actuate(self, state: State, command: FloatArray) -> tuple[FloatArray, dict[str, Any], FloatArray]:
        """The command of a step applied from the state: (the mean velocity over the step that
        :meth:`step` takes [m/s], its extra states at t_{k+1}, the command as applied, within its bounds)."""
        ...

    def step(self, x: FloatArray, velocity: FloatArray, noise: FloatArray | None = None) -> FloatArray:
        """One step of (1) (``noise`` n_c already scaled by σ_c) or of the model (3) (``noise`` None)."""
        ...

    def scale_noise(self, standard: FloatArray) -> FloatArray:
        """The velocity noise n_c of every step from standard normals (K, 2)."""
        ...

    def positions(self, x0: FloatArray, u: FloatArray, state: State) -> FloatArray:
        """c(t_{k+1..k+N}) from c(t_k) = ``x0`` and the state under the plan ``u`` (N, 2), eqs (4), (7)."""
        ...

    def reach(self, horizon: int) -> tuple[FloatArray, FloatArray] | None:
        """The camera's reachable set n steps ahead as offsets from c(t_k), (N, 2) each, or None when
        it depends on more than c(t_k)."""
        ...

    def command_towards(self, velocity: FloatArray, state: State) -> FloatArray:
        """The command that flies towards ``velocity`` (1, 2) at once (the full-speed baselines)."""
        ...

    def leg_steps(
        self, here: FloatArray, places: FloatArray, half_view: FloatArray, settle: float, state: State
    ) -> tuple[FloatArray, FloatArray]:
        """Leg times [steps] of a flight that brings a place within ``half_view`` (2,) of the camera: from
        ``here`` (2,) in ``state`` to each of ``places`` (n, 2), (n,), and between places, from rest, (n, n);
        each plus ``settle``. What the look-ahead and the schedulability test ask of the vehicle."""
        ...

    def problem_part(self, horizon: int) -> ProblemPart | None:
        """What it adds to the MPC problem (None for the paper's camera)."""
        ...

    def qp_rows(self, qp: DenseQP, axis: int) -> None:
        """Its rows of ``axis`` in the dense QP (the rates (16) for the paper's camera)."""
        ...

    def qp_bounds(self, qp: DenseQP, axis: int) -> None:
        """The constant bounds of its variables and rows of ``axis``."""
        ...

    def qp_update(self, qp: DenseQP, axis: int, data: Any) -> None:
        """The bounds of this step (from c_m(t_k) and its state)."""
        ...

    def qp_command(self, qp: DenseQP, axis: int, x: FloatArray, data: Any) -> FloatArray:
        """Its commands along ``axis`` (N,) from the QP's solution ``x``."""
        ...


class Predictor(Protocol):
    """A robot model's predictions over a fixed horizon N (:meth:`RobotModel.predictor`)."""

    def __call__(
        self,
        robots_model: FloatArray,
        desired_window: FloatArray,
        out: FloatArray | None = None,
        state: State | None = None,
    ) -> FloatArray: ...


class RobotModel(Protocol):
    """What the world, the agent and the MPC need of the ground robots (all N_r of them).

    Attributes:
        name: the model's name.
        tau: sampling period τ [s].
        gains: k_i of the law (8) [1/s], (N_r,).
        start: initial positions r_i(t0) [m], (N_r, 2).
        sigmas: σ_i [m/s], (N_r,): the bound of (18) and (25) (the model's :meth:`ModelSpec.noise_bound`).
        isotropic: whether :meth:`process_covariance` is τ²σ_i² I in every state (the Kalman filter is
            then one per axis).
        input_array: the log array of the robots' inputs, or None (not logged).
    """

    name: str
    tau: float
    gains: FloatArray
    start: FloatArray
    sigmas: FloatArray
    isotropic: bool
    input_array: str | None

    def start_state(self) -> dict[str, Any]:
        """Their extra states at t_0 (none for the paper's points)."""
        ...

    def control(self, desired: FloatArray, models: FloatArray, state: State) -> FloatArray:
        """The robots' inputs from r_i*(t_k) and the models r_im(t_k), (N_r, 2) each; eq. (8)."""
        ...

    def step(
        self, x: FloatArray, u: FloatArray, noise: FloatArray | None = None, state: State | None = None
    ) -> FloatArray:
        """One step of (1) (``noise`` already scaled) or of the models (3) (``noise`` None)."""
        ...

    def advance(self, state: State, u: FloatArray, noise: FloatArray | None = None) -> dict[str, Any]:
        """Their extra states at t_{k+1} under the inputs ``u`` (and the noise, for the real ones)."""
        ...

    def scale_noise(self, standard: FloatArray) -> FloatArray:
        """The actuation noise from standard normals (K, N_r, 2)."""
        ...

    def process_covariance(self, state: State) -> FloatArray:
        """The covariance of one step's drift of each position r_i [m²], (N_r, 2, 2), at the state."""
        ...

    def nominal(self, desired: FloatArray) -> FloatArray:
        """The nominal closed loop from :attr:`start` along ``desired`` (K, N_r, 2): perfect model, no noise."""
        ...

    def predictor(self, horizon: int) -> Predictor:
        """What the MPC needs, built once per horizon N: ``(r_im(t_k) (N_r, 2), r*(t_k … t_{k+N−1})
        (N, N_r, 2), out=None, state=None) -> r_im(t_{k+1} … t_{k+N})`` (N, N_r, 2), the models under
        the robots' own law, written into ``out`` when given."""
        ...


class SensorModel(Protocol):
    """What the world, the agent and the MPC need of the camera's sensor.

    Attributes:
        name: the model's name.
        fov_min, fov_max: s_min, s_max [m], (2,): the field of view of the boxes (21) (at the nominal
            state when it varies).
        sigma: σ_s [m] (at the nominal state).
        landmark: m [m], (2,).
    """

    name: str
    fov_min: FloatArray
    fov_max: FloatArray
    sigma: float
    landmark: FloatArray

    def start_state(self) -> dict[str, Any]:
        """Its extra states at t_0 (none for the paper's sensor)."""
        ...

    def measure(self, camera: FloatArray, robots: FloatArray, standard: FloatArray, state: State) -> Measurement:
        """Eqs (9)–(12) from the real positions; ``standard`` (N_r+1, 2) standard normals it scales."""
        ...

    def advance(self, state: State, inputs: Mapping[str, float]) -> tuple[dict[str, Any], dict[str, float]]:
        """Its extra states at t_{k+1} under its inputs of the step (the first entries of its planned
        inputs; missing ones are 0), and the inputs as applied."""
        ...

    def fov(self, state: State) -> tuple[FloatArray, FloatArray]:
        """(s_min, s_max) [m] at the state."""
        ...

    def problem_part(self, horizon: int) -> ProblemPart | None:
        """What it adds to the MPC problem (None for a fixed field of view)."""
        ...
