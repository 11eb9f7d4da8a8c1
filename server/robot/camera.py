"""The real robot's front camera: OpenCV VideoCapture by index (``0``) or path (``/dev/video0``, a file).

A grabber thread owns the capture: it opens it with the configured resolution and frame rate,
reads frames as they come, converts them to RGB (resized to the configured size if the device
ignored the request) and keeps only the latest one, so a slow consumer never sees a backlog. When
a read fails (camera unplugged, file gone or ended) it releases the capture and reopens it every
``reconnect_s`` until it works again. A video file is paced at its ``fps`` and starts over at its
end, which makes it a stand-in camera for tests and replays.

``latest()`` returns None when no frame is younger than ``timeout_s`` (``CameraSettings.timeout_s``):
a stalled or unplugged camera reads as "no frame", which the quality estimate turns into image
quality 0, so fusion hands steering to the tactile controller (§4.4.1).
"""

from __future__ import annotations

import logging
import os
import stat
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from server.robot.interfaces import Camera, Frame

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class CameraStatus:
    source: str
    connected: bool
    frames: int  # frames grabbed since start
    reconnects: int  # successful re-opens after a failure
    age_s: float | None  # age of the latest frame (None: none yet)
    fps: float  # measured over the last second or so
    error: str | None  # why the last open or read failed


def parse_source(source: int | str) -> int | str:
    """``"0"`` -> 0 (device index); anything else stays a path."""
    if isinstance(source, str) and source.strip().isdigit():
        return int(source)
    return source


class OpenCVCamera(Camera):
    """A USB camera (or video file) read by a grabber thread; ``latest()`` is the newest frame."""

    def __init__(
        self,
        source: int | str = 0,
        *,
        width: int = 320,
        height: int = 240,
        fps: float = 10.0,
        timeout_s: float = 0.5,
        reconnect_s: float = 0.5,
        clock: Callable[[], float] = time.monotonic,
        start: bool = True,
    ):
        self.source = parse_source(source)
        self.width, self.height, self.fps = width, height, fps
        self.timeout_s = timeout_s
        self.reconnect_s = reconnect_s
        self.clock = clock
        self._lock = threading.Lock()
        self._frame: Frame | None = None
        self._index = 0
        self._reconnects = 0
        self._connected = False
        self._error: str | None = None
        self._stamps: list[float] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="camera-grabber", daemon=True)
        if start:
            self._thread.start()

    @classmethod
    def from_settings(cls, source: int | str, camera_settings, **kw) -> OpenCVCamera:
        c = camera_settings
        return cls(source, width=c.width, height=c.height, fps=c.fps, timeout_s=c.timeout_s, **kw)

    # -- Camera -------------------------------------------------------------------------------
    def latest(self) -> Frame | None:
        """The newest frame, or None when there is none younger than ``timeout_s``."""
        with self._lock:
            f = self._frame
        if f is None or self.clock() - f.t > self.timeout_s:
            return None
        return f

    def latest_any(self) -> Frame | None:
        """The newest frame however old it is."""
        with self._lock:
            return self._frame

    def status(self) -> CameraStatus:
        now = self.clock()
        with self._lock:
            f = self._frame
            recent = [t for t in self._stamps if now - t <= 1.0]
            fps = (len(recent) - 1) / (recent[-1] - recent[0]) if len(recent) > 1 and recent[-1] > recent[0] else 0.0
            return CameraStatus(
                str(self.source),
                self._connected,
                self._index,
                self._reconnects,
                None if f is None else now - f.t,
                fps,
                self._error,
            )

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=3.0)

    # -- grabber ------------------------------------------------------------------------------
    def _is_file(self) -> bool:
        if not isinstance(self.source, str):
            return False
        try:
            return stat.S_ISREG(os.stat(self.source).st_mode)
        except OSError:
            return False

    def _open(self) -> cv2.VideoCapture | None:
        if (
            isinstance(self.source, str)
            and not self.source.startswith(("rtsp:", "http:", "https:"))
            and not os.path.exists(self.source)
        ):
            self._error = f"{self.source}: no such device or file"
            return None
        cap = cv2.VideoCapture(self.source)
        if not cap.isOpened():
            cap.release()
            self._error = f"{self.source}: cannot open"
            return None
        if not self._is_file():
            cap.set(cv2.CAP_PROP_FRAME_WIDTH, self.width)
            cap.set(cv2.CAP_PROP_FRAME_HEIGHT, self.height)
            cap.set(cv2.CAP_PROP_FPS, self.fps)
            cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)  # latest frame, not a queue (V4L2 honours it)
        return cap

    def _run(self) -> None:
        cap = None
        ever_opened = False
        next_t = 0.0
        while not self._stop.is_set():
            if cap is None:
                cap = self._open()
                if cap is None:
                    self._set_connected(False)
                    self._stop.wait(self.reconnect_s)
                    continue
                if ever_opened:
                    self._reconnects += 1
                    log.info("camera %s: reconnected", self.source)
                ever_opened = True
                paced = self._is_file()
                self._set_connected(True)
            ok, bgr = cap.read()
            if not ok or bgr is None:
                cap.release()
                cap = None
                self._error = f"{self.source}: no frame (unplugged or ended)"
                self._set_connected(False)
                self._stop.wait(self.reconnect_s if not paced else 0.0)
                continue
            if paced:  # a file plays at its nominal rate
                now = time.monotonic()
                next_t = max(next_t + 1.0 / self.fps, now) if next_t else now
                self._stop.wait(max(0.0, next_t - now))
            if bgr.shape[1] != self.width or bgr.shape[0] != self.height:
                bgr = cv2.resize(bgr, (self.width, self.height), interpolation=cv2.INTER_AREA)
            rgb = np.ascontiguousarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
            t = self.clock()
            with self._lock:
                self._frame = Frame(rgb, t, self._index)
                self._index += 1
                self._error = None
                self._stamps = [s for s in self._stamps if t - s <= 1.0] + [t]
        if cap is not None:
            cap.release()
        self._set_connected(False)

    def _set_connected(self, c: bool) -> None:
        with self._lock:
            self._connected = c
