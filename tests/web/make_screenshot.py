"""Make docs/img/dashboard.png: `hexroad serve`, start the fused controller, let a track build, capture
the dashboard in headless Chromium.  Run: .venv/bin/python tests/web/make_screenshot.py [seconds]"""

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

ROOT = Path(__file__).resolve().parents[2]
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-quic",
    "--no-first-run",
    "--disable-component-update",
    "--disable-sync",
]


def post(url, body=None):
    req = urllib.request.Request(
        url,
        data=None if body is None else json.dumps(body).encode(),
        method="POST",
        headers={"Content-Type": "application/json"},
    )
    return json.loads(urllib.request.urlopen(req, timeout=10).read())


def main(seconds: float = 60.0, out: str = "docs/img/dashboard.png") -> None:
    from playwright.sync_api import sync_playwright

    env = dict(os.environ, MUJOCO_GL="egl", PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "server.cli.main", "serve", "--port", "0", "--dashboard-port", "0", "--no-rerun"],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    assert proc.stdout is not None
    links: dict[str, str] = {}
    while not {"rest", "dashboard"} <= set(links):
        line = proc.stdout.readline()
        if not line and proc.poll() is not None:
            raise SystemExit("serve died")
        m = re.match(r"\s+(REST|dashboard)\s+(http://\S+)", line)
        if m:
            links[m.group(1).lower()] = m.group(2)
    try:
        post(links["rest"] + "/api/start")
        with sync_playwright() as p:
            b = p.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS)
            page = b.new_page(viewport={"width": 1600, "height": 1250})
            page.goto(links["dashboard"], wait_until="domcontentloaded")
            page.add_style_tag(content=".mantine-Notifications-root { display: none !important; }")
            time.sleep(seconds)
            page.screenshot(path=str(ROOT / out))
            b.close()
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=30)


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 60.0)
