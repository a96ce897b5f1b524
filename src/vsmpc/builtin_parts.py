"""The package's own components by the exact name of their class, checked without importing them.

The compiled engine (:mod:`vsmpc.engine`) runs these and only these (a subclass may change what a step
does, so it runs the Python loop); the agent (:mod:`vsmpc.agent`) gives them the observation itself
and gives any other controller or selection policy read-only views. A leaf module: it imports nothing
of vsmpc, so either can read it without importing the other.
"""

from __future__ import annotations

SUPPORTED: dict[str, tuple[str, ...]] = {
    "camera model": ("vsmpc.models.camera.single_integrator.SingleIntegrator",),
    "robot model": ("vsmpc.models.robot.point.PointRobots",),
    "sensor model": ("vsmpc.models.sensor.square.SquareCamera",),
    "estimator": ("vsmpc.estimators.paper.PaperEstimator", "vsmpc.estimators.kalman.KalmanEstimator"),
    "controller": ("vsmpc.controllers.mpc.MPCController", "vsmpc.controllers.full_speed.FullSpeedController"),
    "solver": ("vsmpc.backends.dp.DPBackend",),
    "search": ("vsmpc.controllers.search.Search",),
    "selection policy": (
        "vsmpc.controllers.selection.PaperSelection",
        "vsmpc.controllers.selection.RoundRobinSelection",
        "vsmpc.controllers.selection.GreedySelection",
        "vsmpc.controllers.lookahead.LookaheadSelection",
    ),
}
"""The components the engine runs, by the exact class (a subclass may change what a step does, so it runs
the Python loop). Named, not imported: checking a loop imports none of them."""


def kind(obj: object) -> str:
    """The qualified name of ``obj``'s class (what :data:`SUPPORTED` lists)."""
    t = type(obj)
    return f"{t.__module__}.{t.__qualname__}"
