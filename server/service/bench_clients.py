"""The clients of `hexroad bench serve`, in a process of their own: N websocket viewers of the dashboard
and a REST poller of GET /api/status; prints one JSON line (bytes per viewer, polls, REST latency).

python -m server.service.bench_clients DASHBOARD_URL REST_URL N POLL_HZ SECONDS VISER_VERSION [TOKEN]

With a token, DASHBOARD_URL is the service's /dashboard/?token=... proxy and the poller sends it too.
"""

import asyncio
import json
import sys
import time

import httpx2
import websockets
from websockets.typing import Subprotocol

dash, rest, n, hz, seconds = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4]), float(sys.argv[5])
token = sys.argv[7] if len(sys.argv) > 7 and sys.argv[7] else None


async def viewer(i, out):
    protocols = [Subprotocol("viser-v" + sys.argv[6])] if sys.argv[6] else None
    url = dash.replace("http", "ws", 1)  # with a token: the proxy, ?token= in the URL
    async with websockets.connect(url, max_size=None, subprotocols=protocols, proxy=None) as ws:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                m = await asyncio.wait_for(ws.recv(), timeout=max(0.05, end - time.monotonic()))
            except TimeoutError:
                break
            out[i] += len(m)


async def poller(lat):
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    async with httpx2.AsyncClient(base_url=rest, timeout=5.0, headers=headers) as c:
        period = 1.0 / hz
        nxt = time.monotonic()
        end = nxt + seconds
        while nxt < end and time.monotonic() < end:  # behind schedule under load: still stop on time
            t0 = time.perf_counter()
            r = await c.get("/api/status")
            r.raise_for_status()
            lat.append((time.perf_counter() - t0) * 1000.0)
            nxt += period
            await asyncio.sleep(max(0.0, nxt - time.monotonic()))


async def main():
    out = [0] * n
    lat: list[float] = []
    await asyncio.gather(*(viewer(i, out) for i in range(n)), *([poller(lat)] if hz > 0 else [asyncio.sleep(seconds)]))
    lat.sort()

    def p(q):
        return lat[min(len(lat) - 1, int(q * len(lat)))] if lat else None

    print(json.dumps({"bytes_per_client": out, "polls": len(lat), "rest_p50_ms": p(0.5), "rest_p99_ms": p(0.99)}))


asyncio.run(main())
