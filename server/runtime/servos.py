"""The servo bus side of a gait tick: read what the gait needs, write its goals, obey the bus's health.

The safety rules of a faulty bus (server/robot/hardware.py names the action): any fault halts the
gait (goals frozen); "torque_off" also turns the torque off, once per fault, even after a halt.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from typing import Any

import numpy as np

from control.gait.tripod import Stage, TripodGait
from server.robot.interfaces import Backend, ServoBusError
from server.robot.servo_map import SERVO_IDS


class ServoLink:
    """The gait's servos on the backend's bus; ``call`` runs blocking bus work (a thread when live)."""

    def __init__(
        self,
        backend: Backend,
        gait: TripodGait,
        log: Callable[[str], None],
        call: Callable[..., Awaitable[Any]],
    ) -> None:
        self.backend, self.gait, self.log, self.call = backend, gait, log, call
        self.present: dict[int, float] = {}  # joint -> present position [ticks] of the last read
        self.torque_off = False

    async def read(self) -> dict[int, float]:
        """The present positions of the joints the gait asks for (those that answered)."""
        need = self.gait.reads_needed()
        try:
            readings = await self.call(self.backend.bus.read_present, [SERVO_IDS[j] for j in need])
        except ServoBusError as e:
            self.log(f"bus: {e}")
            readings = {}
        self.present = {j: float(readings[SERVO_IDS[j]].position) for j in need if SERVO_IDS[j] in readings}
        return self.present

    async def guard(self) -> None:
        """Halt on a bus fault; torque off when the faults call for it."""
        health = self.backend.health()
        if health != "ok" and self.gait.stage is not Stage.HALT:
            self.gait.halt()
            why = "; ".join(self.backend.faults())
            self.log(f"bus health {health}: halted" + (f" ({why})" if why else ""))
        if health == "torque_off" and not self.torque_off:
            # also after a "stand" halt or a user's stop: a fault on a second leg still torques off
            await self.call(self.backend.bus.set_torque, False, None)
            self.torque_off = True
            self.log("bus health torque_off: torque off")
        elif health == "ok":
            self.torque_off = False

    async def write(self, goals: np.ndarray) -> None:
        """Every joint's goal [ticks] in one sync write."""
        await self.call(self.backend.bus.sync_write_goals, {SERVO_IDS[j]: int(round(g)) for j, g in enumerate(goals)})
