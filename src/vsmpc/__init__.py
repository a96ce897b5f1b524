"""vsmpc: active perception by model predictive control (Cazy, Wieber, Robuffo Giordano, Chaumette).

A camera on a UAV, with a small field of view, keeps several ground robots on their planned
trajectories by looking at them now and then, and at a known landmark to correct its own drift.
An MPC with uncertainty-driven tolerance constraints decides where it flies.
"""

from vsmpc.scenario import Scenario, load, paper_scenario
from vsmpc.simulation import RunLog, simulate

__version__ = "0.1.0"
__all__ = ["RunLog", "Scenario", "__version__", "load", "paper_scenario", "simulate"]
