"""LockstepClock: virtual time advances only when every loop sleeps, earliest deadline first.
LiveClock: real time; elastic for the simulator (its world waits for a late gait)."""

import asyncio
import time

import numpy as np

from server.config.settings import Settings
from server.robot.sim.backend import simulated
from server.runtime.clock import LiveClock, LockstepClock
from server.runtime.supervisor import Runtime


def test_lockstep_interleaves_loops_in_deadline_order_and_steps_the_sim_to_each_deadline():
    stepped: list[float] = []
    clock = LockstepClock(stepped.append)
    log = []

    async def loop(name, period, n):
        try:
            for k in range(1, n + 1):
                await clock.sleep_until(k * period)
                log.append((round(clock.now(), 6), name))
        finally:
            clock.unregister()

    async def main():
        clock.register()
        clock.register()
        await asyncio.gather(loop("gait", 0.02, 10), loop("vision", 0.1, 2))

    asyncio.run(main())
    times = [t for t, _ in log]
    assert times == sorted(times)
    # at t = 0.1 both are due: the gait registered its wait first at every step, so ties keep order
    assert (0.1, "vision") in log and (0.1, "gait") in log
    assert [round(t, 6) for t in stepped] == sorted({round(t, 6) for t in stepped})
    assert round(stepped[-1], 6) == 0.2  # the vision loop's last deadline


def test_lockstep_time_stands_still_while_a_loop_is_busy():
    clock = LockstepClock(lambda t: None)
    seen: list[float | tuple[str, float]] = []

    async def busy():
        try:
            await asyncio.sleep(0.05)  # real work (e.g. rendering) in progress
            seen.append(clock.now())
            await clock.sleep_until(1.0)
        finally:
            clock.unregister()

    async def fast():
        try:
            await clock.sleep_until(0.5)
            seen.append(("fast", clock.now()))
        finally:
            clock.unregister()

    async def main():
        clock.register()
        clock.register()
        await asyncio.gather(busy(), fast())

    asyncio.run(main())
    assert seen[0] == 0.0  # the fast loop could not run ahead while the busy one worked
    assert seen[1] == ("fast", 0.5)


def test_live_clock_sleeps_in_real_time():
    clock = LiveClock()

    async def main():
        t0 = clock.now()
        await clock.sleep_until(t0 + 0.05)
        return clock.now() - t0

    assert asyncio.run(main()) >= 0.05


def test_an_elastic_clock_is_held_back_and_a_sleeper_waits_for_the_held_time():
    clock = LiveClock(elastic=True)
    time.sleep(0.05)
    held = clock.hold(0.0)
    assert held >= 0.05 and clock.now() < 0.01 and clock.holds == 1
    assert LiveClock().hold(0.0) == 0.0  # the real robot's clock cannot wait

    async def main():
        await clock.sleep_until(0.03)
        return clock.now()

    assert asyncio.run(main()) >= 0.03


def _live_tick_times(elastic: bool) -> tuple[list[float], float]:
    """Robot times of the gait ticks of a live sim runtime whose ticks 5-15 take 60 ms (an overloaded machine)."""
    rt = Runtime.for_sim("park-straight", Settings(), seed=0, camera=False)
    if not elastic:
        rt.clock = LiveClock(offset=simulated(rt.backend).time)
    seen: list[float] = []

    def slow(ev):
        seen.append(ev.t)
        if 5 <= len(seen) <= 15:
            time.sleep(0.06)

    rt.add_tick_hook(slow)
    try:
        asyncio.run(rt.run(seconds=1.0))
    finally:
        rt.backend.close()
    return seen, getattr(rt.clock, "held_s", 0.0)


def test_live_simulator_ticks_every_gait_tick_when_the_machine_falls_behind():
    """The simulated world slows down instead of the gait skipping ticks: each tick sees the physics
    one tick (20 ms) later, as in lockstep, so live classification matches lockstep's."""
    dt = 1.0 / Settings().gait.tick_hz
    ticks, held = _live_tick_times(elastic=True)
    steps = np.diff(ticks)
    assert np.allclose(steps, dt, atol=1e-9), steps
    assert held > 0.3  # 11 ticks x 40 ms over their period were given up by the simulated world
    ticks, _ = _live_tick_times(elastic=False)
    assert np.diff(ticks).max() > 2 * dt  # the real robot's clock skips the ticks it missed
