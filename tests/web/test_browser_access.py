"""Headless Chromium (Debian's, through Playwright) against `hexroad serve` bound off loopback
(127.0.0.2) with a token, on the simulated robot: the dashboard, proxied by the REST port, is refused
without the token (nothing of viser loads, Start cannot be pressed, the robot stays idle); opened
once with ?token= it loads through the proxy alone (its websocket on the REST port's /dashboard),
its camera image updates and Start starts the robot; the cookie it set lets the teleop page in, and
a browser without the cookie is refused."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest
from live_service import wait_for as _wait

pytestmark = [pytest.mark.browser, pytest.mark.xdist_group("browser-access")]

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-quic"]
ROOT = Path(__file__).resolve().parents[2]
TOKEN = "browser-access-token-0123456789"


def _status(rest: str) -> dict:
    with urllib.request.urlopen(f"{rest}/api/status", timeout=10) as r:  # open without the token
        return json.loads(r.read())


@pytest.fixture(scope="module")
def service():
    if not Path(CHROMIUM).exists():
        pytest.skip("Debian chromium not installed (apt-get install chromium)")
    pytest.importorskip("playwright")
    env = dict(os.environ, MUJOCO_GL="egl", PYTHONUNBUFFERED="1")
    env.pop("HEXROAD_SERVICE__TOKEN", None)
    cmd = [sys.executable, "-m", "server.cli.main", "serve", "--host", "127.0.0.2", "--port", "0"]
    cmd += ["--dashboard-port", "0", "--no-rerun", "--world", "lab", "--token", TOKEN]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert proc.stdout is not None
    links: dict[str, str] = {}
    lines = []
    end = time.monotonic() + 180
    while time.monotonic() < end and "token" not in links:
        line = proc.stdout.readline()
        if not line:
            if proc.poll() is not None:
                break
            continue
        lines.append(line)
        m = re.match(r"\s+(REST|dashboard|token)\s+(\S+)", line)
        if m:
            links[m.group(1).lower()] = m.group(2)
    if "token" not in links:
        proc.kill()
        pytest.fail("hexroad serve did not come up:\n" + "".join(lines[-30:]))
    try:
        yield links
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
        assert proc.returncode == 0, f"hexroad serve exited with {proc.returncode} on SIGTERM"


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS, headless=True)
        yield b
        b.close()


def _camera_src(page) -> str | None:
    return page.evaluate(
        """() => { const im = Array.from(document.querySelectorAll('img')).find(i => i.naturalWidth >= 200
                       && (i.src.startsWith('blob:') || i.src.startsWith('data:')));
                   return im ? im.src.slice(0, 120) : null; }"""
    )


def test_dashboard_is_refused_without_the_token_and_the_robot_stays_idle(service, browser):
    rest = service["rest"]
    assert service["dashboard"] == f"{rest}/dashboard/?token={TOKEN}" and service["token"] == TOKEN
    ctx = browser.new_context()
    page = ctx.new_page()
    sockets: list[str] = []
    page.on("websocket", lambda ws: sockets.append(ws.url))
    try:
        r = page.goto(f"{rest}/dashboard/", wait_until="load")
        assert r is not None and r.status == 401
        assert "token required" in page.inner_text("body")
        r = page.goto(f"{rest}/dashboard/?token=not-the-token-000000", wait_until="load")
        assert r is not None and r.status == 401
        time.sleep(2.0)
        assert page.get_by_role("button", name="Start").count() == 0
        assert sockets == [] and ctx.cookies() == []
        s = _status(rest)
        assert not s["running"] and s["mode"] == "idle"
    finally:
        ctx.close()


def test_dashboard_through_the_proxy_with_the_token_and_its_cookie(service, browser):
    rest = service["rest"]
    ctx = browser.new_context(viewport={"width": 1400, "height": 900})
    page = ctx.new_page()
    requests: list[str] = []
    sockets: list[str] = []
    page.on("request", lambda q: requests.append(q.url))
    page.on("websocket", lambda ws: sockets.append(ws.url))
    try:
        r = page.goto(service["dashboard"], wait_until="domcontentloaded", timeout=60_000)
        assert r is not None and r.status == 200
        first = _wait(lambda: _camera_src(page), 90, "the camera image")
        _wait(lambda: (s := _camera_src(page)) and s != first, 60, "a new camera image")
        origin = rest.replace("http://", "")
        assert sockets == [f"ws://{origin}/dashboard"], sockets  # the REST port, not viser's
        assert all(u.startswith((rest, f"blob:{rest}", "data:")) for u in requests), requests
        (cookie,) = ctx.cookies()
        assert cookie["value"] == TOKEN and cookie["httpOnly"] and cookie["sameSite"] == "Strict"
        assert not _status(rest)["running"]
        # A DOM click on the button (React's onClick): on a loaded box Playwright's pointer click can
        # wait for ever to scroll a page whose renderer is busy drawing; tests/web/test_browser.py
        # clicks with the pointer.
        _wait(lambda: page.get_by_role("button", name="Start").is_enabled(), 30, "Start enabled")
        page.get_by_role("button", name="Start").dispatch_event("click", timeout=60_000)
        st = _wait(lambda: (s := _status(rest))["running"] and s, 30, "running after Start")
        assert st["mode"] == "autonomous"
        # the dashboard enables Stop once it has seen the robot running (web/control_state.py): a click
        # on the still-disabled button does nothing
        _wait(lambda: page.get_by_role("button", name="Stop").is_enabled(), 30, "Stop enabled")
        page.get_by_role("button", name="Stop").dispatch_event("click", timeout=60_000)
        _wait(lambda: not _status(rest)["running"], 30, "stopped after Stop")
        # the cookie lets the teleop page and its status stream in, without ?token=
        page.goto(f"{rest}/teleop", wait_until="load")
        _wait(lambda: page.locator("#conn").inner_text() == "connected", 30, "the status stream")
    finally:
        ctx.close()
    fresh = browser.new_context()  # another browser: no cookie
    try:
        r = fresh.new_page().goto(f"{rest}/teleop", wait_until="load")
        assert r is not None and r.status == 401
    finally:
        fresh.close()
