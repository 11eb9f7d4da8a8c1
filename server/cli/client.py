"""`hexroad status` and `hexroad stop`: talk to a running `hexroad serve` over its REST API.

The address is ``--host``/``--port`` or the settings' ``service.host``/``service.port``; with
``--token`` or ``HEXROAD_SERVICE__TOKEN`` every request carries ``Authorization: Bearer <token>``.
Nothing listening, a refused token or a bad answer is one line naming the address (exit 2).
"""

from __future__ import annotations

import argparse
import json
import os
import urllib.error
import urllib.request
from typing import Any

from server.config.settings import Settings
from server.service.client import TOKEN_ENV, auth_headers, client_token


def register(sub: argparse._SubParsersAction, bench: argparse._SubParsersAction) -> None:
    st = sub.add_parser("status", help="the running service's status (GET /api/status)")
    _common(st)
    st.add_argument("--json", action="store_true", help="print the whole status as JSON")
    st.set_defaults(func=run_status)
    sp = sub.add_parser("stop", help="halt the robot of the running service (POST /api/stop); the service goes on")
    _common(sp)
    sp.set_defaults(func=run_stop)


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--host", help="the service's address (default: service.host, 127.0.0.1)")
    p.add_argument("--port", type=int, help="the service's REST port (default: service.port, 8000)")
    p.add_argument("--token", help=f"bearer token (default: ${TOKEN_ENV})")
    p.add_argument("--timeout", type=float, default=5.0, help="seconds to wait for the answer (default 5)")


def base_url(args: argparse.Namespace) -> str:
    """``http://host:port`` of the service the arguments (or the settings) name."""
    s = Settings.load(os.environ.get("HEXROAD_CONFIG")).service if args.host is None or args.port is None else None
    host = args.host or (s.host if s else "127.0.0.1")
    port = args.port if args.port is not None else (s.port if s else 8000)
    return f"http://[{host}]:{port}" if ":" in host else f"http://{host}:{port}"


def request(args: argparse.Namespace, method: str, path: str) -> dict[str, Any]:
    """``method path`` on the service; its JSON answer, or OSError/ValueError as one line."""
    url = base_url(args) + path
    headers = {"Accept": "application/json", **auth_headers(client_token(args.token))}
    req = urllib.request.Request(url, method=method, headers=headers, data=b"" if method == "POST" else None)
    try:
        with urllib.request.urlopen(req, timeout=args.timeout) as r:
            return dict(json.loads(r.read() or b"{}"))
    except urllib.error.HTTPError as e:
        detail = _detail(e)
        hint = f" (give --token or set {TOKEN_ENV})" if e.code in (401, 403) else ""
        raise OSError(f"{method} {url}: {e.code} {e.reason}{': ' + detail if detail else ''}{hint}") from None
    except urllib.error.URLError as e:
        why = getattr(e.reason, "strerror", None) or str(e.reason)
        raise OSError(f"no hexroad service at {base_url(args)} ({why}); start one with `hexroad serve`") from None
    except (TimeoutError, ConnectionError) as e:
        raise OSError(f"no answer from {base_url(args)} within {args.timeout:g} s ({e})") from None
    except json.JSONDecodeError:
        raise ValueError(f"{url}: the answer is not JSON: is this a hexroad service?") from None


def _detail(e: urllib.error.HTTPError) -> str:
    try:
        return str(json.loads(e.read()).get("detail", ""))
    except (ValueError, AttributeError, OSError):
        return ""


def summary(status: dict[str, Any]) -> str:
    """One line of the status: mode, motion, who steers, terrain, image quality, pose, cycle, time."""
    pose = status.get("pose")
    where = "" if not pose else f", at ({pose['x']:.2f}, {pose['y']:.2f}) m {pose['heading_deg']:.0f} deg"
    faults = f", faults: {', '.join(status['faults'])}" if status.get("faults") else ""
    return (
        f"{status['mode']}, {'walking' if status['running'] else 'standing'}, controller {status['controller']}"
        f" (active {status['active_controller']}), terrain {status['terrain']}, image quality"
        f" {status['image_quality']:.2f}{where}, cycle {status['gait_cycle']}, t {status['t']:.1f} s{faults}"
    )


def run_status(args: argparse.Namespace) -> int:
    st = request(args, "GET", "/api/status")
    print(json.dumps(st, indent=2) if args.json else summary(st))
    return 0


def run_stop(args: argparse.Namespace) -> int:
    request(args, "POST", "/api/stop")
    print(f"stop sent to {base_url(args)}: the robot halts at the next gait tick and goes idle")
    return 0
