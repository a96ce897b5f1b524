"""Gymnasium environments of the closed loop (``pip install 'vsmpc[gym]'``), registered on import.

- ``vsmpc/TargetSelection-v0`` (:class:`TargetSelectionEnv`): the action is the target to select
  this step, ``Discrete(N_r + 1)`` (0 the landmark, i robot i); the MPC flies the camera. With rule
  (20) as the policy and the same seed it reproduces ``vsmpc run`` bit for bit.
- ``vsmpc/CameraVelocity-v0`` (:class:`CameraVelocityEnv`): the action is the camera velocity
  [m/s], within the bounds (16).

Both take ``scenario=`` (any :class:`~vsmpc.scenario.Scenario`, or the name of a packaged one such
as ``"crowd"`` or a scenario file; the paper's by default), ``horizon=``, ``solver=``, ``steps=``,
``render_mode=`` (``"rgb_array"``: :meth:`~VsmpcEnv.render` returns the top view so far as an
(H, W, 3) uint8 frame; ``"human"``: a matplotlib window) and ``dtype=`` (``np.float32`` for a float32
observation); the velocity env also ``normalize_actions=True`` (actions in [−1, 1]²). The registered
specs have ``max_episode_steps`` 375, the paper scenario's K. The last step's info holds
``is_success`` (the run's strict) and ``lost`` (a robot lost).
An action outside the action space is an :class:`InvalidAction` (Gymnasium's
``gymnasium.error.InvalidAction``, also a ``ValueError``) naming the action and the space; which
actions are converted before the check is documented in :mod:`vsmpc.envs.core`. Observations,
reward and termination are documented on :class:`VsmpcEnv`. ``reset(seed=s)`` draws the noise of
seed s exactly as ``vsmpc run --seed s`` (the package's common random numbers); ``reset()``
without a seed draws a new seed from the environment's own generator.
"""

from __future__ import annotations

import gymnasium

from vsmpc.envs.core import CameraVelocityEnv, InvalidAction, TargetSelectionEnv, VsmpcEnv, as_observation

__all__ = ["CameraVelocityEnv", "InvalidAction", "TargetSelectionEnv", "VsmpcEnv", "as_observation"]

EPISODE_STEPS = 375
"""The registered ``max_episode_steps``: the paper scenario's K (every packaged scenario's)."""

for _id, _entry in (
    ("vsmpc/TargetSelection-v0", "vsmpc.envs.core:TargetSelectionEnv"),
    ("vsmpc/CameraVelocity-v0", "vsmpc.envs.core:CameraVelocityEnv"),
):
    if _id not in gymnasium.registry:  # the paper scenario's K steps (``max_episode_steps=`` to make() for more)
        gymnasium.register(id=_id, entry_point=_entry, max_episode_steps=EPISODE_STEPS)
