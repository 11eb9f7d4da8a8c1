"""The dashboard's "Terrain model" folder: which model classifies, and "Revert to the shipped model"
(the wizard's model replaces the shipped one; this brings it back). The load runs in a thread of its
own and shows as busy until the snapshot names the shipped model (or the load was refused)."""

from __future__ import annotations

import threading
from typing import Any

from server.runtime.interface import RuntimeInterface
from server.runtime.snapshot import Snapshot
from web.control_state import Enabled, model_markdown
from web.controls import set_enabled


class ModelPanel:
    """The terrain model in use and the revert button."""

    def __init__(self, gui: Any, runtime: RuntimeInterface) -> None:
        self.rt = runtime
        self._loading = False  # a load this panel started has not shown in the snapshot yet
        self._sent = threading.Event()  # the load returned (the runtime applies it at its next tick)
        self._error = ""
        with gui.add_folder("Terrain model"):
            self._markdown = gui.add_markdown(model_markdown(runtime.snapshot().status()))
            self._revert = gui.add_button("Revert to the shipped model", disabled=True)
        self._revert.on_click(lambda ev: self.revert())

    @property
    def loading(self) -> bool:
        return self._loading

    def revert(self) -> None:
        """Load the shipped model in a thread; busy until it classifies."""
        if self._loading:
            return
        self._loading, self._error = True, ""
        self._sent.clear()
        set_enabled(self._revert, False)
        threading.Thread(target=self._load, name="dashboard-model-load", daemon=True).start()

    def _load(self) -> None:
        try:
            self.rt.load_terrain_model(None)
        except ValueError as e:
            self._error = f"⚠️ {e}"
        finally:
            self._sent.set()

    def update(self, snap: Snapshot, can: Enabled) -> None:
        """Show the model in use (and a refused load); enable the button when it can act."""
        status = snap.status()
        model = status.get("terrain_model") or {}
        if self._loading and self._sent.is_set() and (self._error or model.get("source") == "shipped"):
            self._loading = False
        text = model_markdown(status) + (f"\n\n{self._error}" if self._error else "")
        if text != self._markdown.content:
            self._markdown.content = text
        set_enabled(self._revert, can.revert_model)
