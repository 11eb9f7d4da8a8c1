"""Schemathesis against the service's own OpenAPI schema, on the real runtime (simulated robot, lockstep,
camera on): every operation with generated valid and invalid requests (stateless), and random
sequences of operations along links (stateful), the simulator stepped between the calls so that
each accepted command is applied by a gait tick. No response may be a 5xx, carry a status code the
schema does not document, or break its documented body schema; the runtime's loops must not raise.

Moves stay harmless: it is the simulator, learning sessions are written under a temporary
``learning.out_root``, and the SSE stream (endless by design) is left out. Each test prints how
many requests it sent (``pytest -s``); the README's figure is from that line.
"""

from __future__ import annotations

import asyncio
import copy
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import schemathesis
from hypothesis import HealthCheck, Phase, given, settings
from schemathesis import GenerationMode
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import (
    content_type_conformance,
    response_schema_conformance,
    status_code_conformance,
)

from server.runtime.supervisor import Runtime
from server.service.api import create_app

CHECKS = [not_a_server_error, status_code_conformance, content_type_conformance, response_schema_conformance]
#: Simulated seconds the runtime runs after each request (five gait ticks at 50 Hz).
STEP_S = 0.1
#: Left out: an endless server-sent event stream.
EXCLUDED = {("GET", "/api/events")}
#: Examples per operation (stateless) and sequences (stateful); HEXROAD_FUZZ_SCALE=10 for a longer hunt.
SCALE = float(os.environ.get("HEXROAD_FUZZ_SCALE", "1"))

#: Links for the stateful run: which call may follow which (OpenAPI links, added to the app's
#: schema here; the API has no resource ids to pass along, so the links carry no parameters).
LINKS: dict[tuple[str, str], list[tuple[str, str]]] = {
    ("post", "/api/start"): [("get", "/api/status"), ("post", "/api/stop"), ("put", "/api/controller")],
    ("put", "/api/mode"): [("post", "/api/teleop"), ("post", "/api/start"), ("get", "/api/status")],
    ("post", "/api/teleop"): [("post", "/api/teleop"), ("post", "/api/stop"), ("post", "/api/sim/push")],
    ("post", "/api/stop"): [("get", "/api/status"), ("post", "/api/start"), ("put", "/api/mode")],
    ("patch", "/api/params"): [("get", "/api/params"), ("post", "/api/start")],
    ("post", "/api/sim/fault"): [("get", "/api/camera.jpg"), ("get", "/api/status"), ("post", "/api/sim/fault")],
    ("post", "/api/sim/place"): [("post", "/api/start"), ("get", "/api/status")],
    ("post", "/api/sim/push"): [("get", "/api/status"), ("post", "/api/stop")],
    ("post", "/api/learning/start"): [("post", "/api/learning/{action}"), ("get", "/api/learning")],
    ("post", "/api/learning/{action}"): [("post", "/api/learning/{action}"), ("get", "/api/learning")],
    ("get", "/api/status"): [("post", "/api/start"), ("post", "/api/sim/fault"), ("patch", "/api/params")],
    ("get", "/api/info"): [("post", "/api/teleop"), ("put", "/api/mode"), ("post", "/api/learning/start")],
    ("post", "/api/terrain-model"): [("get", "/api/status")],
}


class Sim:
    """The runtime under test and the count of requests sent to it."""

    def __init__(self, out_root: Path) -> None:
        self.rt = Runtime.for_sim("park-straight", lockstep=True, seed=1, camera=True)
        self.rt.settings.learning.out_root = str(out_root)
        self.app = create_app(self.rt, links={"dashboard": "http://127.0.0.1:8080"})
        self.requests = 0
        self.step()  # a first frame for /api/camera.jpg

    def step(self) -> None:
        """Run the gait (and vision) for STEP_S simulated seconds: the commands queued so far apply."""
        asyncio.run(self.rt.run(STEP_S))

    def call(self, case: schemathesis.Case) -> None:
        self.requests += 1
        case.call_and_validate(checks=CHECKS)
        self.step()


@pytest.fixture(scope="module")
def sim(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Sim]:
    s = Sim(tmp_path_factory.mktemp("learning"))
    yield s
    print(f"\nschemathesis: {s.requests} requests")
    s.rt.backend.close()


def _schema(sim: Sim, links: bool) -> Any:
    raw = copy.deepcopy(sim.app.openapi())
    if links:
        for (method, path), targets in LINKS.items():
            op = raw["paths"][path][method]
            ok = op["responses"]["200"]
            ok["links"] = {
                f"to_{m}_{p.strip('/').replace('/', '_').replace('{', '').replace('}', '')}": {
                    "operationId": raw["paths"][p][m]["operationId"]
                }
                for m, p in targets
            }
    schema = schemathesis.openapi.from_dict(raw)
    schema.app = sim.app
    return schema.exclude(func=lambda ctx: (ctx.operation.method.upper(), ctx.operation.path) in EXCLUDED)


def _operations() -> list[tuple[str, str]]:
    """(METHOD, path) of every operation the schema has (the schema does not depend on the runtime)."""
    from fake_runtime import FakeRuntime

    paths = create_app(FakeRuntime()).openapi()["paths"]
    ops = [(m.upper(), p) for p, item in paths.items() for m in item]
    return [op for op in ops if op not in EXCLUDED]


@pytest.fixture(scope="module")
def api_schema(sim: Sim) -> Any:
    return _schema(sim, links=False)


@pytest.mark.parametrize("method, path", _operations())
def test_every_operation_answers_as_documented(method: str, path: str, api_schema: Any, sim: Sim) -> None:
    # schemathesis' own pytest plugin (schema.parametrize) breaks on pytest 9's items; hypothesis is driven here
    operation = api_schema[path][method]

    @given(case=operation.as_strategy(GenerationMode.POSITIVE) | operation.as_strategy(GenerationMode.NEGATIVE))
    @settings(
        max_examples=int(20 * SCALE),
        deadline=None,
        derandomize=True,
        database=None,
        suppress_health_check=list(HealthCheck),
        phases=[Phase.explicit, Phase.generate],
    )
    def fuzz(case: schemathesis.Case) -> None:
        sim.call(case)

    fuzz()


def test_sequences_of_operations_answer_as_documented(sim: Sim) -> None:
    machine = _schema(sim, links=True).as_state_machine()

    class Workflow(machine):  # type: ignore[misc, valid-type]
        def call(self, case: schemathesis.Case, **kwargs: Any) -> Any:
            sim.requests += 1
            response = case.call(**kwargs)
            sim.step()
            if case.path == "/api/stop" and response.status_code == 200:
                assert not sim.rt.snapshot().running, "POST /api/stop answered 200 and the gait still runs"
            return response

        def validate_response(self, response: Any, case: schemathesis.Case, **kwargs: Any) -> None:
            case.validate_response(response, checks=CHECKS)

    before = sim.requests
    Workflow.run(
        settings=settings(
            max_examples=int(12 * SCALE),
            stateful_step_count=8,
            deadline=None,
            derandomize=True,
            database=None,
            suppress_health_check=list(HealthCheck),
        )
    )
    assert sim.requests > before
