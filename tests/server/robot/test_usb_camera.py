"""The OpenCV camera over a video file written with cv2.VideoWriter, and a path that vanishes."""

import time

import cv2
import numpy as np
import pytest

from server.robot.camera import OpenCVCamera, parse_source


def write_video(path, n=10, size=(64, 48), fps=20.0, colour=(0, 0, 255)):
    w = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"MJPG"), fps, size)
    assert w.isOpened(), "OpenCV cannot write MJPG/AVI here"
    for i in range(n):
        img = np.zeros((size[1], size[0], 3), np.uint8)
        img[:] = colour  # BGR
        cv2.putText(img, str(i), (5, 30), cv2.FONT_HERSHEY_SIMPLEX, 0.8, (255, 255, 255), 2)
        w.write(img)
    w.release()


def wait_for(cond, timeout=5.0):
    t = time.monotonic()
    while time.monotonic() - t < timeout:
        v = cond()
        if v:
            return v
        time.sleep(0.02)
    return cond()


def test_frames_are_rgb_at_the_configured_size(tmp_path):
    p = tmp_path / "road.avi"
    write_video(p, colour=(0, 0, 255))  # pure red in BGR
    cam = OpenCVCamera(str(p), width=32, height=24, fps=20.0, timeout_s=0.5)
    try:
        f = wait_for(cam.latest)
        assert f is not None
        assert f.rgb.shape == (24, 32, 3) and f.rgb.dtype == np.uint8
        r, g, b = (int(np.median(f.rgb[..., c])) for c in range(3))
        assert r > 200 and g < 50 and b < 50  # red stays red: BGR was converted
        i0 = f.index
        f2 = wait_for(lambda: (lambda x: x if x and x.index > i0 + 3 else None)(cam.latest()))
        assert f2 is not None and f2.t > f.t
        assert 5.0 < cam.status().fps < 40.0  # a file is paced at its fps (20), not read flat out
    finally:
        cam.close()


def test_vanishing_path_gives_no_frame_then_reconnects(tmp_path):
    p = tmp_path / "cam.avi"
    write_video(p, n=6, fps=20.0)
    cam = OpenCVCamera(str(p), width=64, height=48, fps=20.0, timeout_s=0.3, reconnect_s=0.05)
    try:
        assert wait_for(cam.latest) is not None
        p.unlink()  # the camera goes away
        assert wait_for(lambda: cam.latest() is None, timeout=5.0)
        st = cam.status()
        assert not st.connected and st.error and "no such" in st.error
        age = cam.status().age_s
        assert cam.latest_any() is not None and age is not None and age > 0.3
        write_video(p, n=6, fps=20.0)  # plugged back in
        assert wait_for(cam.latest, timeout=5.0) is not None
        assert cam.status().reconnects >= 1 and cam.status().connected
    finally:
        cam.close()


def test_missing_device_never_gives_a_frame(tmp_path):
    cam = OpenCVCamera(str(tmp_path / "video9"), timeout_s=0.1, reconnect_s=0.05)
    try:
        time.sleep(0.3)
        assert cam.latest() is None and cam.latest_any() is None
        assert not cam.status().connected
    finally:
        cam.close()


@pytest.mark.parametrize("src,expected", [("0", 0), ("2", 2), ("/dev/video0", "/dev/video0"), (1, 1)])
def test_parse_source(src, expected):
    assert parse_source(src) == expected
