"""Browser clients of `hexroad bench serve --browser`, in a process of their own: headless Chromium
with the dashboard (twice), the teleop page and the rerun web viewer open, as a person would have
them; at the end a screenshot of the rerun viewer (its top bar shows the viewer's latency).
Prints one JSON line: the pages opened and the screenshot's path.

python -m server.service.bench_browsers SECONDS SCREENSHOT URL [URL ...]
"""

import json
import shutil
import sys
import time

from playwright.sync_api import sync_playwright

ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking"]


def main() -> None:
    seconds, shot, urls = float(sys.argv[1]), sys.argv[2], sys.argv[3:]
    exe = shutil.which("chromium") or "/usr/bin/chromium"
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=exe, args=ARGS)
        pages = []
        for url in urls:
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.goto(url, timeout=60_000)
            pages.append(page)
        time.sleep(seconds)
        saved = None
        for url, page in zip(urls, pages, strict=True):
            if "rerun" in url or "?url=" in url:
                page.screenshot(path=shot, timeout=120_000)
                saved = shot
        browser.close()
    print(json.dumps({"pages": urls, "screenshot": saved}))


main()
