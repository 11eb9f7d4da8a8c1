"""The simulator's hand: camera faults, pushes, placing the robot (409 on the real robot)."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException

from server.runtime.interface import RuntimeInterface
from server.service.bodies import FaultBody, PlaceBody, PushBody, errors, ok


def router(runtime: RuntimeInterface) -> APIRouter:
    router = APIRouter()

    def sim_only(what: str) -> None:
        if not runtime.is_sim:
            raise HTTPException(409, detail=f"{what}: only on the simulated robot")

    @router.post("/api/sim/fault", tags=["simulation"], responses=errors(409, 422))
    async def sim_fault(body: FaultBody) -> dict:
        """Inject a camera fault (lens_covered, darkness, overexposure, no_frames) or clear (kind null)."""
        sim_only("fault")
        runtime.inject_fault(body.kind, body.seconds)
        return ok("fault", kind=body.kind, seconds=body.seconds)

    @router.post("/api/sim/push", tags=["simulation"], responses=errors(409, 422))
    async def sim_push(body: PushBody) -> dict:
        """Turn the robot by hand: a yaw disturbance [deg]."""
        sim_only("push")
        runtime.push(body.yaw_deg)
        return ok("push", yaw_deg=body.yaw_deg)

    @router.post("/api/sim/place", tags=["simulation"], responses=errors(409, 422))
    async def sim_place(body: PlaceBody) -> dict:
        """Put the robot at (x, y) with a heading; must be on the map."""
        sim_only("place")
        world = runtime.world
        if world is not None and not world.contains(body.x, body.y):
            x0, y0, x1, y1 = world.bounds
            field = "x" if not (x0 <= body.x <= x1) else "y"
            raise HTTPException(
                422, detail=f"{field}: ({body.x}, {body.y}) is off the map x {x0:.2f}..{x1:.2f}, y {y0:.2f}..{y1:.2f}"
            )
        runtime.place(body.x, body.y, body.heading_deg)
        return ok("place", x=body.x, y=body.y, heading_deg=body.heading_deg)

    return router
