"""The dashboard's control panel: the title and track legend, start/stop, mode, controller, the
teleop buttons (repeated by the update loop while held) and, in the simulation, faults and pushes.
Every command goes through ``ControlPanel.command``, which shows a refused one under the panel."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from control.fusion import Controller
from server.robot.interfaces import CameraFault
from server.runtime.interface import RuntimeInterface
from server.runtime.snapshot import Mode, Snapshot
from web.control_state import Enabled
from web.scene import TERRAIN_COLOURS

PUSH_DEG = 30.0
#: Teleop buttons, in their order -> (v, ω) as fractions of the gait's limits; ■ stops.
DRIVE_KEYS: dict[str, tuple[float, float]] = {
    "◀": (0.0, 1.0),
    "▲": (1.0, 0.0),
    "■": (0.0, 0.0),
    "▼": (-1.0, 0.0),
    "▶": (0.0, -1.0),
}


def legend_html() -> str:
    """The track's colour legend, one swatch per predicted terrain class."""
    legend = " ".join(
        '<span style="display:inline-block;width:.8em;height:.8em;'
        f'background:rgb{c};margin:0 .25em 0 .6em;border-radius:2px"></span>{k}'
        for k, c in TERRAIN_COLOURS.items()
    )
    return f'<div style="font-size:0.85em;padding:0 0 .3em .2em">track by predicted terrain:{legend}</div>'


class ControlPanel:
    """Builds the controls on ``server.gui`` and holds the dashboard's teleop command."""

    def __init__(self, server: Any, runtime: RuntimeInterface, teleop_url: str | None = None) -> None:
        import viser

        self.rt = runtime
        self._lock = threading.Lock()
        self._drive: tuple[float, float] | None = None  # dashboard teleop, repeated while set
        self._drive_sent = 0.0
        rt = runtime

        @server.on_client_disconnect
        def _(client: Any) -> None:
            if not server.get_clients():
                self.set_drive(None)  # nobody watching: the dashboard stops driving

        gui = server.gui
        gui.add_markdown(
            "**hexroad** — road following by vision and touch"
            + (f" · [teleop page]({teleop_url})" if teleop_url else "")
        )
        gui.add_html(legend_html())
        self._busy = gui.add_markdown("")  # what takes time now (web.control_state.busy)
        with gui.add_folder("Controls"):
            self._start = b_start = gui.add_button("Start", color="green", icon=viser.Icon.PLAYER_PLAY)
            self._stop = b_stop = gui.add_button("Stop", color="red", icon=viser.Icon.PLAYER_STOP, disabled=True)
            self._mode = gui.add_dropdown("Mode", [m.value for m in Mode], initial_value=rt.snapshot().mode)
            self._controller = gui.add_dropdown(
                "Controller", [c.value for c in Controller], initial_value=rt.snapshot().controller
            )
            self._drive_group = drive = gui.add_button_group(
                "Teleop",
                list(DRIVE_KEYS),
                hint="held until ■ or Stop; the runtime's deadman covers a lost dashboard",
            )
        self._message = gui.add_markdown("")
        self._clear: Any = None

        @b_start.on_click
        def _(ev: Any) -> None:
            self.command(rt.start)

        @b_stop.on_click
        def _(ev: Any) -> None:
            self.set_drive(None)
            self.command(rt.stop)

        @self._mode.on_update
        def _(ev: Any) -> None:
            if ev.client is not None:  # a person changed it (not our own sync)
                self.command(rt.set_mode, self._mode.value)

        @self._controller.on_update
        def _(ev: Any) -> None:
            if ev.client is not None:
                self.command(rt.set_controller, self._controller.value)

        @drive.on_click
        def _(ev: Any) -> None:
            lim = rt.settings.gait.params().limits()
            v, w = DRIVE_KEYS[ev.target.value]
            if v == 0 and w == 0:
                self.set_drive(None)
                self.command(rt.teleop, 0.0, 0.0)
            else:
                self.set_drive((0.8 * v * lim[0], 0.8 * w * lim[1]))

        if getattr(rt, "is_sim", False):
            self._build_simulation(gui)

    def _build_simulation(self, gui: Any) -> None:
        """Camera faults to inject and clear, and pushes that turn the robot by hand."""
        rt = self.rt
        with gui.add_folder("Simulation", expand_by_default=False):
            fault = gui.add_dropdown(
                "Fault", [f.value for f in CameraFault], initial_value=CameraFault.LENS_COVERED.value
            )
            secs = gui.add_number("Seconds (0 = until cleared)", 0.0, min=0.0, max=600.0, step=1.0)
            b_fault = gui.add_button("Inject fault", color="orange")
            self._clear = b_clear = gui.add_button("Clear faults", disabled=True)
            push = gui.add_button_group("Push (turn by hand)", [f"⟲ {PUSH_DEG:.0f}°", f"⟳ {PUSH_DEG:.0f}°"])

        @b_fault.on_click
        def _(ev: Any) -> None:
            self.command(rt.inject_fault, fault.value, secs.value or None)

        @b_clear.on_click
        def _(ev: Any) -> None:
            self.command(rt.inject_fault, None)

        @push.on_click
        def _(ev: Any) -> None:
            self.command(rt.push, PUSH_DEG if ev.target.value.startswith("⟲") else -PUSH_DEG)

    def command(self, fn: Callable[..., Any], *args: Any) -> None:
        """Call a runtime command; a ``ValueError`` (a refused command) is shown, not raised."""
        try:
            fn(*args)
            self._message.content = ""
        except ValueError as e:
            self._message.content = f"⚠️ {e}"

    def set_drive(self, cmd: tuple[float, float] | None) -> None:
        """Hold the teleop command ``(v, ω)`` (sent again and again), or drop it with ``None``."""
        with self._lock:
            self._drive = cmd
            self._drive_sent = 0.0

    def drive_due(self, now: float) -> tuple[float, float] | None:
        """The held teleop command when it is due again (often enough for the deadman), else None."""
        with self._lock:
            drive = self._drive
            if drive is None or now - self._drive_sent < min(0.1, self.rt.settings.service.deadman_s / 3):
                return None
            self._drive_sent = now
            return drive

    def sync(self, snap: Snapshot, can: Enabled, busy: str = "") -> None:
        """Show the runtime's mode and controller (changes that came from elsewhere) and what is
        busy; enable the buttons that can act (web.control_state)."""
        if busy != self._busy.content:
            self._busy.content = busy
        for handle, on in ((self._start, can.start), (self._stop, can.stop), (self._drive_group, can.teleop)):
            set_enabled(handle, on)
        if self._clear is not None:
            set_enabled(self._clear, can.clear_faults)
        if not can.teleop:
            self.set_drive(None)
        if self._mode.value != snap.mode and snap.mode in self._mode.options:
            self._mode.value = snap.mode
        if self._controller.value != snap.controller:
            self._controller.value = snap.controller


def set_enabled(handle: Any, on: bool) -> None:
    """Enable or disable a viser control, sending only a change."""
    if handle.disabled == on:
        handle.disabled = not on
