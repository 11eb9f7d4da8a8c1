"""The learning wizard (§4.4.4): its state, a session's start, the user's steps."""

from __future__ import annotations

import asyncio
from pathlib import Path

from fastapi import APIRouter, HTTPException

from server.runtime.interface import RuntimeInterface
from server.service.bodies import LearningAction, LearningStartBody, errors


def router(runtime: RuntimeInterface) -> APIRouter:
    router = APIRouter()

    @router.get("/api/learning", tags=["learning"])
    async def learning_state() -> dict:
        """The learning wizard: state (place, collect, ask, ready, training, done, failed,
        cancelled), terrain, progress, message, files; ``{"state": null}`` before the first session."""
        session = getattr(runtime, "learning", None)
        return session.view() if session is not None else {"state": None}

    @router.post("/api/learning/start", tags=["learning"], responses=errors(422))
    async def learning_start(body: LearningStartBody) -> dict:
        """Start a session: the robot stands until it is placed on the first terrain."""
        out = None
        if body.out is not None:  # a client may name a session, not write anywhere on the server
            rel = Path(body.out)
            if rel.is_absolute() or ".." in rel.parts:
                raise HTTPException(
                    422, detail=f"out: {body.out!r} must be a relative name under learning.out_root, without '..'"
                )
            out = Path(runtime.settings.learning.out_root) / rel
        view = await asyncio.to_thread(runtime.start_learning, body.terrains, body.cycles, body.drive, out)
        return {"ok": True, "learning": view}

    @router.post("/api/learning/{action}", tags=["learning"], responses=errors(422))
    async def learning_action(action: LearningAction) -> dict:
        """The user's step: ``placed`` (the robot stands on the terrain: walk and record), ``place``
        (sim: put it there), ``repeat`` (discard the round), ``more`` (keep it, another round of the
        same terrain), ``next``, ``train``, ``cancel``."""
        view = await asyncio.to_thread(runtime.learning_action, action)
        return {"ok": True, "learning": view}

    return router
