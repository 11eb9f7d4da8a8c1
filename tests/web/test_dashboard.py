"""Dashboard and rerun telemetry over the fake runtime: they serve, update, drop frames instead of
waiting, and a recording passes ``rerun rrd verify``."""

from __future__ import annotations

import asyncio
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from fake_runtime import FakeRuntime

from server.runtime.snapshot import TrackPoint
from web.camera_view import draw_camera
from web.dashboard import Dashboard
from web.scene import TERRAIN_COLOURS, srgb_to_linear, terrain_map, track_segments
from web.telemetry import Telemetry


def _walk(rt: FakeRuntime, stop: threading.Event) -> threading.Thread:
    def go() -> None:
        while not stop.is_set():
            rt.step(0.02, camera=rt.ticks % 5 == 0)
            time.sleep(0.01)

    t = threading.Thread(target=go, daemon=True)
    t.start()
    return t


def test_terrain_map_and_camera_overlay():
    rt = FakeRuntime()
    img, (x0, y0, x1, y1) = terrain_map(rt.world, cell=0.1)
    assert img.dtype == np.uint8 and img.ndim == 3 and x1 > x0 and y1 > y0
    assert len(np.unique(img.reshape(-1, 3), axis=0)) >= 3  # road, two verges
    rt.step(0.02)
    out = draw_camera(rt.snapshot())
    frame = rt.snapshot().frame
    assert out is not None and frame is not None
    assert out.shape == frame.rgb.shape
    assert not np.array_equal(out, frame.rgb)  # mask and path drawn
    assert set(TERRAIN_COLOURS) == {"On", "Off", "Off_left", "Off_right"}


def test_srgb_to_linear_hand_computed():
    # IEC 61966-2-1: 128 -> ((0.50196 + 0.055) / 1.055) ** 2.4 = 0.2158 -> 55; 10 -> 0.0392 / 12.92 -> 1
    assert srgb_to_linear((128, 10, 0)).tolist() == [55, 1, 0]
    assert srgb_to_linear(TERRAIN_COLOURS["On"]).tolist() == [5, 32, 233]
    assert srgb_to_linear((255, 255, 255)).tolist() == [255, 255, 255]


def test_track_segments_keep_one_shape_and_colour_by_predicted_terrain():
    pts = [
        TrackPoint(float(i), 0.1 * i, 0.0, t, None, "visual") for i, t in enumerate(["On", "On", "Off_left", "Bogus"])
    ]
    segs, cols = track_segments(pts, capacity=5)
    assert segs.shape == cols.shape == (5, 2, 3)
    assert np.allclose(segs[0], [[0.0, 0.0, 0.03], [0.1, 0.0, 0.03]])
    assert np.allclose(segs[2], [[0.2, 0.0, 0.03], [0.3, 0.0, 0.03]])
    assert np.allclose(segs[3:], [0.3, 0.0, 0.03])  # unused: collapsed on the last point
    assert cols[0, 0].tolist() == [5, 32, 233]  # On, linearised
    assert cols[1, 1].tolist() == srgb_to_linear(TERRAIN_COLOURS["Off_left"]).tolist()
    assert cols[2].tolist() == [[0, 0, 0]] * 2  # an unknown class is black, not an error
    # more points than segments: the newest are kept, the shape does not change
    segs, cols = track_segments(pts, capacity=2)
    assert segs.shape == (2, 2, 3) and np.isclose(segs[-1, 1, 0], 0.3) and np.isclose(segs[0, 0, 0], 0.1)
    empty, _ = track_segments([], capacity=3)
    assert empty.shape == (3, 2, 3)


def test_dashboard_serves_and_updates_connected_clients():
    import viser
    import websockets
    from websockets.typing import Subprotocol

    rt = FakeRuntime()
    rt.set_mode("autonomous")
    rt.start()
    dash = Dashboard(rt, host="127.0.0.1", port=0)
    port = dash.start()
    stop = threading.Event()
    walker = _walk(rt, stop)
    try:

        async def watch() -> int:
            n = 0
            async with websockets.connect(
                f"ws://127.0.0.1:{port}", subprotocols=[Subprotocol(f"viser-v{viser.__version__}")], max_size=None
            ) as ws:
                end = time.monotonic() + 2.5
                while time.monotonic() < end:
                    try:
                        m = await asyncio.wait_for(ws.recv(), timeout=0.5)
                    except TimeoutError:
                        continue
                    n += len(m)
            return n

        received = asyncio.run(watch())
        assert received > 10_000, (received, dash.updates, dash.frames_sent, dash.errors)
        assert dash.updates > 5 and dash.frames_sent >= 3 and dash.errors == 0
        # the dashboard's teleop buttons: repeated while set, dropped when nobody watches
        dash._set_drive((0.01, 0.0))
        time.sleep(0.4)
        assert any(c[0] == "teleop" for c in rt.calls)
    finally:
        stop.set()
        walker.join()
        dash.stop()


def test_dashboard_loop_does_not_wait_for_the_runtime():
    """A snapshot that does not change costs nothing; the dashboard never calls into the loops."""
    rt = FakeRuntime()
    dash = Dashboard(rt, host="127.0.0.1", port=0)
    dash.start()
    try:
        time.sleep(0.5)
        assert dash.errors == 0
        assert dash.updates <= 1  # an unchanged snapshot is not pushed again
    finally:
        dash.stop()


def test_telemetry_records_a_verifiable_rrd(tmp_path: Path):
    rt = FakeRuntime()
    rt.set_mode("autonomous")
    rt.start()
    rec = tmp_path / "run.rrd"
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        grpc_port = s.getsockname()[1]
    tele = Telemetry(rt, host="127.0.0.1", grpc_port=grpc_port, web_port=None, record=rec)
    tele.start()
    stop = threading.Event()
    walker = _walk(rt, stop)
    try:
        time.sleep(2.0)
        listening = subprocess.run(["ss", "-ltn"], capture_output=True, text=True).stdout
    finally:
        stop.set()
        walker.join()
        tele.close()
    assert tele.errors == 0 and tele.images_logged >= 3 and tele.scalars_logged >= 5
    assert tele.images_logged <= 2.0 * 10 + 2  # rate-limited to <= 10 Hz
    assert f"127.0.0.1:{grpc_port}" in listening  # bound to the host, not 0.0.0.0
    cli = Path(sys.executable).parent / "rerun"
    r = subprocess.run([str(cli), "rrd", "verify", str(rec)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    stats = subprocess.run([str(cli), "rrd", "stats", str(rec)], capture_output=True, text=True, timeout=60).stdout
    for entity in ("/camera", "/series/image_quality", "/series/terrain", "/series/active_controller"):
        assert entity in stats or entity.lstrip("/") in stats, stats[:2000]


def test_learning_panel_text_and_the_terrains_a_world_offers(tmp_path):
    from control.learning import plan_from
    from server.learning.session import LearningSession
    from server.robot.sim.world import load_world
    from web.learning_panel import default_terrains, learning_markdown

    assert default_terrains(load_world("park-straight")) == [
        "asphalt",
        "grass",
        "dirt",
        "grass-asphalt",
        "asphalt-dirt",
    ]
    s = LearningSession(plan_from(["asphalt", "grass"], 5, "manual"), tmp_path, world="park-straight")
    text = learning_markdown(s.view())
    assert text.startswith("**place** — place the robot on asphalt (1 of 2), facing along the road, then press placed")
    assert "kept cycles: asphalt 0, grass 0" in text and "5 cycles each, manual" in text
    assert learning_markdown(None).startswith("No session")
    # after training with a validation walk: its accuracy against the minimum, and the kernel chosen on it
    v = LearningSession(plan_from(["asphalt", "grass"], 5, "manual", 5), tmp_path / "v", world="park-straight").view()
    v = {**v, "state": "review", "below_minimum": True, "min_validation_accuracy": 0.9}
    v["result"] = {
        "model": "m.skops",
        "cv_accuracy": 1.0,
        "validation_accuracy": 0.8,
        "validation_cycles": 10,
        "svm_gamma": 0.0001,
        "svm_c": 10.0,
    }
    text = learning_markdown(v)
    assert "**validation walk 80.0%** on 10 cycles (minimum 90%: BELOW, confirm to load it)" in text
    assert "gamma 0.0001, C 10 chosen on it" in text and "validation walk 5 each" in text


def test_rerun_image_rate_halves_when_logging_is_slow_and_climbs_back_when_quick():
    from web.telemetry import MIN_IMAGE_HZ, adapt_period

    base = 0.2  # 5 Hz
    assert adapt_period(0.2, 0.06, base) == 0.4  # 60 ms > a quarter of 200 ms: half the rate
    assert adapt_period(1.6, 0.5, base) == 1.0 / MIN_IMAGE_HZ  # never below MIN_IMAGE_HZ
    assert adapt_period(0.4, 0.05, base) == 0.4  # between: kept
    assert adapt_period(0.4, 0.01, base) == pytest.approx(0.4 / 1.1)  # quick: a tenth faster
    assert adapt_period(0.21, 0.001, base) == base  # never above the setting's rate
