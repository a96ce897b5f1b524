"""Property-based tests: random valid scenarios always complete and keep the loop's invariants.

200 examples in the main test (``VSMPC_PROPERTY_EXAMPLES`` to change it) and 1000 more in a test
marked slow, which ``make test`` runs too.
"""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vsmpc.models.sensor import in_view
from vsmpc.scenario import Camera, Robot, Scenario, Sensor, Tolerance
from vsmpc.simulation import draw_noise, simulate
from vsmpc.solution import Status
from vsmpc.trajectories import Circle

EXAMPLES = int(os.environ.get("VSMPC_PROPERTY_EXAMPLES", "200"))

coord = st.floats(0.0, 1.5)
sigma = st.floats(0.005, 0.15)


@st.composite
def robots(draw):
    centre = (draw(coord), draw(coord))
    circle = Circle(
        centre=centre,
        radius=draw(st.floats(0.05, 0.3)),
        angular_speed=draw(st.floats(0.2, 2.0)),
        direction=draw(st.sampled_from(["ccw", "cw"])),
        phase=draw(st.floats(-3.14, 3.14)),
    )
    start = tuple(float(v) for v in circle.position(np.zeros(1))[0] + draw(st.floats(-0.05, 0.05)))
    return Robot(position=start, sigma=draw(sigma), gain=draw(st.floats(0.5, 3.0)), trajectory=circle)


@st.composite
def scenarios(draw):
    speed = draw(st.floats(0.5, 3.0))
    half = draw(st.floats(0.03, 0.15))
    return Scenario(
        name="random",
        tau=draw(st.floats(0.01, 0.1)),
        steps=draw(st.integers(3, 25)),
        horizon=draw(st.integers(1, 40)),
        camera=Camera(
            position=(draw(coord), draw(coord)),
            velocity_min=(-speed, -speed),
            velocity_max=(speed, speed),
            sigma=draw(sigma),
        ),
        landmark=(draw(coord), draw(coord)),
        sensor=Sensor(fov_min=(-half, -half), fov_max=(half, half), sigma=draw(st.floats(0.001, 0.02))),
        tolerance=Tolerance(delta_plus=draw(st.floats(0.5, 3.0)), delta_minus=-half * draw(st.floats(0.0, 1.0))),
        robots=tuple(draw(st.lists(robots(), min_size=1, max_size=6))),
    )


def check_invariants(s: Scenario, seed: int) -> None:
    log = simulate(s, seed=seed)
    k, nr = s.steps, s.n_robots
    # shapes and dtypes as documented
    assert log["camera"].shape == (k, 2) and log["robots"].shape == (k, nr, 2)
    assert log["uncertainty"].shape == (k, nr + 1) and log["seen"].dtype == bool
    assert np.issubdtype(log["selected"].dtype, np.integer) and np.issubdtype(log["solver_status"].dtype, np.integer)
    assert np.all((log["selected"] >= 0) & (log["selected"] <= nr))
    # velocities within bounds (16)
    assert np.all(log["u_camera"] >= np.array(s.camera.velocity_min))
    assert np.all(log["u_camera"] <= np.array(s.camera.velocity_max))
    assert np.all(np.isfinite(log["camera"])) and np.all(np.isfinite(log["robots_model"]))
    # corrected only when the noisy measurement is in view (12)
    noise = draw_noise(seed, k, nr)
    fmin, fmax = np.array(s.sensor.fov_min), np.array(s.sensor.fov_max)
    s_c = log["camera"] - np.array(s.landmark) + s.sensor.sigma * noise.measurements[:, 0]
    s_r = log["robots"] - log["camera"][:, None] + s.sensor.sigma * noise.measurements[:, 1:]
    assert np.array_equal(log["seen"][:, 0], in_view(s_c, fmin, fmax))
    assert np.array_equal(log["seen"][:, 1:], in_view(s_r, fmin, fmax))
    # p_j ≥ σ_s², and p_j = σ_s² exactly on correction (17)
    p = log["uncertainty"]
    assert np.all(p >= s.sensor.sigma**2)
    assert np.all(p[log["seen"]] == s.sensor.sigma**2)
    assert not np.any(log["solver_status"] & Status.FAILED)
    # determinism by seed
    again = simulate(s, seed=seed)
    for key in ("camera", "robots", "robots_model", "u_camera", "selected", "seen", "uncertainty"):
        assert np.array_equal(log[key], again[key]), key


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(s=scenarios(), seed=st.integers(0, 2**32 - 1))
def test_random_scenarios_keep_invariants(s, seed):
    check_invariants(s, seed)


@pytest.mark.slow
def test_random_scenarios_large_profile():
    """1000 more examples, run in CI too."""

    @settings(max_examples=1000, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(s=scenarios(), seed=st.integers(0, 2**32 - 1))
    def inner(s, seed):
        check_invariants(s, seed)

    inner()
