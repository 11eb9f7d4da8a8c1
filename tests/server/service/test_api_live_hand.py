"""Issue 17: a push or a placement on the live simulator must not freeze the service.

The simulator's ``place`` reset MuJoCo's clock to 0, and the live gait loop then stepped the physics
from 0 back to the runtime's time in one blocking call: at 148 s of uptime a push froze the status
for 6.7 s. Here the runtime runs live (real time) over the REST API, started at 60 s of robot time
(as after a minute of uptime) so that such a replay would be a minute of physics. The robot walks;
the test measures, as behaviour, the longest wall-clock gap between two changes of the status' robot
clock, once without and once with a push and a placement, and every physics step the gait loop
makes. A loaded machine makes every gap longer, so the gap with the hand is compared against the gap
without it (and 0.5 s): the replay of a minute of physics is seconds, far beyond either.
"""

from __future__ import annotations

import asyncio
import threading
import time

import pytest
from fastapi.testclient import TestClient

from server.config.settings import Settings
from server.robot.sim.backend import SimBackend, sim_settings
from server.runtime.clock import LiveClock
from server.runtime.supervisor import Runtime
from server.service.api import create_app

UPTIME_S = 60.0  # robot time at the start: a replay from 0 would step this much physics at once


@pytest.fixture
def live():
    settings = sim_settings(Settings())
    backend = SimBackend.open("park-straight", settings, camera=False)
    backend.sim.data.time = UPTIME_S  # as if the service had run for a minute
    steps: list[float] = []  # robot time each physics call of the gait loop stepped over
    advance = backend.advance_to

    def measured(t: float) -> None:
        steps.append(t - backend.sim.time)
        advance(t)

    backend.advance_to = measured  # type: ignore[method-assign]
    rt = Runtime(backend, settings, LiveClock(offset=backend.time), world=backend.world)
    thread = threading.Thread(target=lambda: asyncio.run(rt.run()), daemon=True)
    thread.start()
    try:
        yield TestClient(create_app(rt)), steps
    finally:
        rt.close()
        thread.join(timeout=30)
        backend.close()


def _longest_gap(client: TestClient, seconds: float) -> tuple[float, float, float]:
    """Poll the status for ``seconds`` of wall time: the longest wall gap between changes of its
    robot clock, and its robot clock at the first and last poll."""
    end = time.monotonic() + seconds
    t0 = last_t = client.get("/api/status").json()["t"]
    last_change = time.monotonic()
    gap = 0.0
    while time.monotonic() < end:
        t = client.get("/api/status").json()["t"]
        now = time.monotonic()
        if t != last_t:
            gap = max(gap, now - last_change)
            last_t, last_change = t, now
        time.sleep(0.02)
    gap = max(gap, time.monotonic() - last_change)
    return gap, t0, last_t


def test_push_and_place_while_walking_keep_the_status_updating(live):
    client, steps = live
    assert client.post("/api/start").status_code == 200
    deadline = time.monotonic() + 60
    while client.get("/api/status").json()["phase"] is None:  # standing calibrates first, then walks
        assert time.monotonic() < deadline, "the robot did not start walking"
        time.sleep(0.1)
    baseline, _, _ = _longest_gap(client, 1.5)
    steps.clear()
    x, y = client.get("/api/status").json()["pose"]["x"], client.get("/api/status").json()["pose"]["y"]
    assert client.post("/api/sim/push", json={"yaw_deg": 20}).status_code == 200
    gap_push, t0, t1 = _longest_gap(client, 1.5)
    assert client.post("/api/sim/place", json={"x": x, "y": y, "heading_deg": 0}).status_code == 200
    gap_place, _, t2 = _longest_gap(client, 1.5)
    # no single physics call replayed the elapsed time (each is about one gait tick)
    assert max(steps) < 5.0, f"one physics call stepped {max(steps):.1f} s of robot time"
    bound = max(0.5, 2.0 * baseline)
    assert gap_push <= bound and gap_place <= bound, (
        f"status froze {gap_push:.2f} s after a push, {gap_place:.2f} s after a place (walking alone: {baseline:.2f} s)"
    )
    assert t2 > t1 > t0 >= UPTIME_S, f"the status' robot clock stood still: {(t0, t1, t2)}"
