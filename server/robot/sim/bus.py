"""The servo bus of the simulated robot: the same ServoBus the hardware driver implements."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from server.robot.interfaces import ServoBus, ServoBusError, ServoReading
from server.robot.servo_map import JOINT_OF_ID, SERVO_IDS
from server.robot.sim.simulator import SimRobot


class SimServoBus(ServoBus):
    """18 simulated AX-12A on one bus, addressed by the standard PhantomX IDs (servo_map.py)."""

    def __init__(self, robot: SimRobot, servo_ids: Sequence[int] = SERVO_IDS) -> None:
        self.robot = robot
        self._ids = tuple(servo_ids)
        self._joint = {sid: j for j, sid in enumerate(self._ids)}
        self.vanished: set[int] = set()  # servos that stopped answering (fault injection)

    @property
    def servo_ids(self) -> tuple[int, ...]:
        return self._ids

    def _joints(self, ids: Sequence[int]) -> np.ndarray:
        try:
            return np.array([self._joint[i] for i in ids], dtype=int)
        except KeyError as e:
            raise ServoBusError(f"no servo with ID {e.args[0]} on the bus", servo_id=e.args[0]) from None

    def sync_write_goals(self, goals: Mapping[int, int]) -> None:
        live = {i: g for i, g in goals.items() if i not in self.vanished}
        if live:
            self.robot.set_goal_ticks(self._joints(list(live)), np.array(list(live.values())))

    def read_present(self, ids: Sequence[int]) -> dict[int, ServoReading]:
        for i in ids:
            if i in self.vanished:
                raise ServoBusError(f"servo {i} did not answer", servo_id=i, error="timeout")
        joints = self._joints(ids)
        pos = self.robot.present_ticks(joints)
        load = self.robot.load_ticks(joints)
        t = self.robot.time
        return {i: ServoReading(i, int(p), int(lo), t) for i, p, lo in zip(ids, pos, load)}

    def set_torque(self, enabled: bool, ids: Sequence[int] | None = None) -> None:
        self.robot.set_torque(enabled, None if ids is None else self._joints(ids))


__all__ = ["JOINT_OF_ID", "SimServoBus"]
