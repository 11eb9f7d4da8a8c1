"""LockstepClock: virtual time advances only when every loop sleeps, earliest deadline first."""

import asyncio

from server.runtime.clock import LiveClock, LockstepClock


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
