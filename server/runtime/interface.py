"""The runtime's public surface: what the REST API, the dashboard, telemetry and test fakes use.

:class:`server.runtime.supervisor.Runtime` implements it, and so does ``tests/fake_runtime.py``
(tests/server/runtime/test_interface.py checks both against this protocol). Commands are validated
where they are called (ValueError naming the field, nothing changed) and applied at the next gait
tick; everything a viewer shows is in the immutable ``snapshot()``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Protocol

from server.config.settings import Settings
from server.learning.session import LearningSession
from server.runtime.snapshot import Snapshot


class RuntimeInterface(Protocol):
    """The supervisor as its clients see it."""

    settings: Settings
    world: Any  # server.robot.sim.world.World in the simulator, None on the real robot

    @property
    def is_sim(self) -> bool:
        """The backend is the simulator (faults, pushes and placing are allowed)."""

    @property
    def learning(self) -> LearningSession | None:
        """The learning wizard's session, if one was started."""

    def snapshot(self) -> Snapshot:
        """The state published after the last gait tick."""

    def limits(self) -> tuple[float, float]:
        """Largest forward speed [m/s] and turn rate [rad/s] the gait can do (teleop's bounds)."""

    def start(self) -> None: ...

    def stop(self) -> None: ...

    def set_mode(self, mode: str) -> None: ...

    def set_controller(self, controller: str) -> None: ...

    def teleop(self, speed_m_s: float, turn_rad_s: float) -> None: ...

    def get_params(self) -> dict[str, Any]: ...

    def set_params(self, changes: dict[str, Any]) -> dict[str, Any]: ...

    def load_terrain_model(self, path: str | Path | None) -> None:
        """Classify with the model at ``path``; None: the shipped one."""

    def start_learning(
        self,
        terrains: list[str],
        cycles: int | None = None,
        drive: str | None = None,
        out: str | Path | None = None,
        validate: int | None = None,
        extend: str | Path | None = None,
        merge: list[str | Path] | None = None,
    ) -> dict[str, Any]: ...

    def learning_action(self, action: str, confirm: bool = False) -> dict[str, Any]: ...

    def inject_fault(self, kind: str | None, seconds: float | None = None) -> None: ...

    def push(self, yaw_deg: float) -> None: ...

    def place(self, x: float, y: float, heading_deg: float) -> None: ...

    def close(self) -> None: ...

    async def run(self, seconds: float | None = None) -> None: ...
