"""The simulated front camera: MuJoCo rendering in a thread of its own, with injectable faults.

A MuJoCo Renderer is bound to the thread that made it (apis.md §3), so one render thread owns it
and a private MjData; callers hand it a copy of the robot's state (qpos, time). Two ways to use it:

- lockstep: ``render(qpos, t)`` renders that instant and returns the frame (deterministic);
- live: ``submit(qpos, t)`` queues the newest state and returns at once; the frame shows up in
  ``latest()``. A slow renderer drops states, never the caller's time.

Faults (sim only, for the fusion experiments): the kinds of ``server.robot.interfaces.CameraFault``,
``lens_covered`` (black), ``darkness``, ``overexposure`` and ``no_frames`` (the camera stops delivering).
"""

from __future__ import annotations

import contextlib
import queue
import threading
from concurrent.futures import Future

import mujoco
import numpy as np

from server.robot.interfaces import Camera, CameraFault, Frame

#: Night: what is left of the scene's light [-], and the sensor's read noise at full gain [DN]. The
#: road (~100 DN by day) falls to ~1 DN under noise of 2: nothing of it is left to see. (At x0.07 and
#: noise 1.5, the illumination-invariant image still found the road, and vision alone followed a
#: bend through the whole "darkness": docs/fusion.md.)
DARK_GAIN, DARK_NOISE = 0.01, 2.0
#: The sun in the lens: exposure x4 and veiling glare; anything above ~14 DN saturates.
GLARE_GAIN, GLARE_OFFSET = 4.0, 200.0


def apply_fault(rgb: np.ndarray, fault: str | None, rng: np.random.Generator) -> np.ndarray:
    """The image as the fault makes it (the camera's own noise kept): lens covered, the noise of a
    black frame; darkness and overexposure as above (``DARK_*``, ``GLARE_*``)."""
    if fault is None or fault == CameraFault.NO_FRAMES:
        return rgb
    img: np.ndarray = rgb.astype(np.float32)
    if fault == CameraFault.LENS_COVERED:
        img = rng.normal(4.0, 1.5, img.shape)
    elif fault == CameraFault.DARKNESS:
        img = img * DARK_GAIN + rng.normal(0.0, DARK_NOISE, img.shape)
    elif fault == CameraFault.OVEREXPOSURE:
        img = img * GLARE_GAIN + GLARE_OFFSET
    else:
        raise ValueError(f"unknown camera fault {fault!r} (known: {', '.join(CameraFault)})")
    return np.clip(img, 0, 255).astype(np.uint8)


class SimCamera(Camera):
    """The robot's front camera ("front" in the MJCF), rendered off the caller's thread."""

    def __init__(self, model: mujoco.MjModel, width: int, height: int, seed: int = 0, camera: str = "front") -> None:
        self.model = model
        self.width, self.height = width, height
        self.camera = camera
        self.fault: str | None = None
        self._rng = np.random.default_rng(seed + 11)
        self._latest: Frame | None = None
        self._index = 0
        self._jobs: queue.Queue = queue.Queue(maxsize=1)
        self._lock = threading.Lock()
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="sim-camera", daemon=True)
        self._thread.start()
        self._ready.wait(60)
        if self._error:
            raise RuntimeError(f"camera renderer failed to start: {self._error}") from self._error

    # -- API ------------------------------------------------------------------------------------
    def set_fault(self, fault: str | None) -> None:
        if fault is not None and fault not in tuple(CameraFault):
            raise ValueError(f"unknown camera fault {fault!r} (known: {', '.join(CameraFault)})")
        self.fault = fault

    def latest(self) -> Frame | None:
        with self._lock:
            return self._latest

    def render(self, qpos: np.ndarray, t: float) -> Frame | None:
        """Render the state (qpos, t) now and return the frame (None under ``no_frames``)."""
        fut: Future = Future()
        self._jobs.put(("front", qpos, t, fut, None))
        return fut.result(timeout=60)

    def submit(self, qpos: np.ndarray, t: float) -> None:
        """Queue the newest state for rendering; an older pending one is dropped."""
        with contextlib.suppress(queue.Empty):
            self._jobs.get_nowait()
        with contextlib.suppress(queue.Full):
            self._jobs.put_nowait(("front", qpos, t, None, None))

    def view(self, qpos: np.ndarray, cam: mujoco.MjvCamera, width: int = 640, height: int = 480) -> np.ndarray:
        """An RGB picture of the scene from a free camera (for documentation and the dashboard)."""
        fut: Future = Future()
        self._jobs.put(("view", qpos, 0.0, fut, (cam, width, height)))
        return fut.result(timeout=60)

    def close(self) -> None:
        self._jobs.put(None)
        self._thread.join(timeout=10)

    # -- render thread ----------------------------------------------------------------------
    def _run(self) -> None:
        try:
            data = mujoco.MjData(self.model)
            renderer = mujoco.Renderer(self.model, height=self.height, width=self.width)
            big: dict[tuple[int, int], mujoco.Renderer] = {}
        except BaseException as e:  # reported to the constructor
            self._error = e
            self._ready.set()
            return
        self._ready.set()
        while True:
            job = self._jobs.get()
            if job is None:
                break
            kind, qpos, t, fut, extra = job
            try:
                data.qpos[:] = qpos
                mujoco.mj_forward(self.model, data)
                if kind == "view":
                    cam, w, h = extra
                    r = big.get((w, h))
                    if r is None:
                        r = big[(w, h)] = mujoco.Renderer(self.model, height=h, width=w)
                    r.update_scene(data, camera=cam)
                    fut.set_result(r.render().copy())
                    continue
                if self.fault == CameraFault.NO_FRAMES:
                    if fut:
                        fut.set_result(None)
                    continue
                if self.fault == CameraFault.LENS_COVERED:  # the lid hides the scene: nothing to render
                    rgb = apply_fault(np.zeros((self.height, self.width, 3), np.uint8), self.fault, self._rng)
                else:
                    renderer.update_scene(data, camera=self.camera)
                    rgb = apply_fault(renderer.render(), self.fault, self._rng)
                self._index += 1
                frame = Frame(rgb=rgb.copy(), t=t, index=self._index)
                with self._lock:
                    self._latest = frame
                if fut:
                    fut.set_result(frame)
            except BaseException as e:  # handed to the waiting caller
                if fut:
                    fut.set_exception(e)
        renderer.close()
        for r in big.values():
            r.close()
