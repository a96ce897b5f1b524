"""Drive the agent from outside: a fake external clock and a fake camera/robot rig on their own thread.

The agent (:class:`vsmpc.Agent`) meets the world only through messages: it is given a
:class:`vsmpc.Measurement` each sampling period and answers a :class:`vsmpc.Command`. Here the
"hardware" is a thread that owns the simulated world, ticks its own clock every τ, publishes each
measurement on a queue and waits for the command on another, as a camera driver and the robots'
base controllers would over ROS 2 topics. The agent's side is the node: a callback per
measurement that corrects, acts, publishes and propagates. No object is shared between the two
sides but the messages.

Run it: ``python examples/hardware_loop.py``. It checks that the commands are those of
``vsmpc.simulate`` with the same seed: the agent does not know whether its world is real.
"""

from __future__ import annotations

import queue
import threading
from dataclasses import dataclass

import numpy as np

import vsmpc
from vsmpc.validation import check_runnable

STEPS = 150
SEED = 7


@dataclass
class FakeClock:
    """An external clock with period τ: the hardware's, not the agent's (a ROS 2 timer would be this)."""

    tau: float
    ticks: int = 0

    def tick(self) -> float:
        self.ticks += 1
        return (self.ticks - 1) * self.tau


def hardware(scenario: vsmpc.Scenario, measurements: queue.Queue, commands: queue.Queue) -> None:
    """The rig: its own world, its own clock; publishes (t, measurement), applies what comes back."""
    world = vsmpc.World(scenario)
    world.reset(vsmpc.simulation.draw_noise(SEED, STEPS, scenario.n_robots))
    clock = FakeClock(scenario.tau)
    for k in range(STEPS):
        t = clock.tick()
        m = world.measure(k)
        # what a real camera driver knows: the measurements and the on-board states, not the truth
        measurements.put((t, vsmpc.Measurement(m.values, m.seen, m.sigma, m.known)))
        world.apply(commands.get(timeout=60))
    measurements.put(None)


class AgentNode:
    """What a ROS 2 node around the agent does: a subscription callback per measurement."""

    def __init__(self, scenario: vsmpc.Scenario, publish) -> None:
        horizon = vsmpc.horizon.resolve(scenario)
        self.agent = vsmpc.Agent(scenario, horizon, check_runnable(scenario, horizon, STEPS))
        self.agent.prepare()  # load the compiled solver now, not in the first measurement's callback
        self.publish, self.tau, self.sent = publish, scenario.tau, []

    def on_measurement(self, t: float, measurement: vsmpc.Measurement) -> None:
        k = round(t / self.tau)  # the step the stamp belongs to
        obs = self.agent.observe(k, measurement)
        command = self.agent.act(obs)
        self.publish(command)  # to the camera's and the robots' controllers
        self.agent.propagate(command)
        self.sent.append(command)


def main() -> None:
    scenario = vsmpc.load("three-robots")
    measurements: queue.Queue = queue.Queue()
    commands: queue.Queue = queue.Queue()
    rig = threading.Thread(target=hardware, args=(scenario, measurements, commands), daemon=True)
    rig.start()
    node = AgentNode(scenario, commands.put)
    while (message := measurements.get(timeout=60)) is not None:
        node.on_measurement(*message)
    rig.join()
    log = vsmpc.simulate(scenario, seed=SEED, steps=STEPS)
    same = np.array_equal([c.target for c in node.sent], log["selected"]) and np.array_equal(
        [c.velocity for c in node.sent], log["u_camera"]
    )
    print(f"{len(node.sent)} steps driven by the rig's clock; commands equal to the simulated run's: {same}")


if __name__ == "__main__":
    main()
