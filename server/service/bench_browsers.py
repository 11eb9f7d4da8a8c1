"""Browser clients of `hexroad bench serve --browser`, in a process of their own: headless Chromium
with the dashboard (twice), the teleop page and the rerun web viewer open, as a person would have
them; at the end a screenshot of the rerun viewer (its top bar shows the viewer's latency), taken
after the other pages are closed (four WebGL pages on two software-rendered cores starve the
compositor: a 120 s screenshot timed out once). Prints one JSON line: the pages opened, the
screenshot's path, and ``screenshot_error`` when it could not be taken (the figures still stand).

python -m server.service.bench_browsers SECONDS SCREENSHOT URL [URL ...]
"""

import json
import shutil
import sys
import time

from playwright.sync_api import Error as PlaywrightError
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
        viewer = [page for url, page in zip(urls, pages, strict=True) if "rerun" in url or "?url=" in url]
        for page in pages:
            if page not in viewer[:1]:
                page.close()
        out: dict[str, object] = {"pages": urls, "screenshot": None}
        if viewer:
            try:
                viewer[0].bring_to_front()
                viewer[0].screenshot(path=shot, timeout=120_000)
                out["screenshot"] = shot
            except PlaywrightError as e:  # a timeout included: the pages were open, the picture is missing
                out["screenshot_error"] = str(e).splitlines()[0][:200]
        browser.close()
    print(json.dumps(out))


main()
