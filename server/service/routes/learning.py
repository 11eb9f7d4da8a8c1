"""The learning wizard (§4.4.4): its state, a session's start, the user's steps."""

from __future__ import annotations

import asyncio
from pathlib import Path

from fastapi import APIRouter, HTTPException, Query

from server.runtime.interface import RuntimeInterface
from server.service.bodies import LearningAction, LearningStartBody, errors


def router(runtime: RuntimeInterface) -> APIRouter:
    router = APIRouter()

    @router.get("/api/learning", tags=["learning"])
    async def learning_state() -> dict:
        """The learning wizard: state (place, collect, ask, ready, training, review, done, failed,
        cancelled), phase (train rounds, validate walk), terrain, progress (``in_round`` of
        ``round_cycles``, ``eta_s`` the round's time left), message (what to do next), files, result
        (validation accuracy, chosen gamma and C, the model's card); ``{"state": null}`` before the
        first session."""
        session = getattr(runtime, "learning", None)
        return session.view() if session is not None else {"state": None}

    @router.post("/api/learning/start", tags=["learning"], responses=errors(422))
    async def learning_start(body: LearningStartBody) -> dict:
        """Start a session: the robot stands until it is placed on the first terrain."""
        root = Path(runtime.settings.learning.out_root)

        def under_root(field: str, name: str | None) -> Path | None:
            """A client may name a directory under learning.out_root, not reach anywhere on the server."""
            if name is None:
                return None
            rel = Path(name)
            if rel.is_absolute() or ".." in rel.parts:
                raise HTTPException(
                    422, detail=f"{field}: {name!r} must be a relative name under learning.out_root, without '..'"
                )
            return root / rel

        out = under_root("out", body.out)
        extend = under_root("extend", body.extend)
        merge: list[str | Path] = [
            p for k, m in enumerate(body.merge) if (p := under_root(f"merge.{k}", m)) is not None
        ]
        view = await asyncio.to_thread(
            runtime.start_learning,
            body.terrains,
            body.cycles,
            body.drive,
            out,
            body.validation_cycles,
            extend,
            merge,
        )
        return {"ok": True, "learning": view}

    @router.post("/api/learning/{action}", tags=["learning"], responses=errors(422))
    async def learning_action(
        action: LearningAction,
        confirm: bool = Query(False, description="accept: load the model even below learning.min_validation_accuracy"),
    ) -> dict:
        """The user's step: ``placed`` (the robot stands on the terrain: walk and record), ``place``
        (sim: put it there), ``repeat`` (discard the round), ``more`` (keep it, another round of the
        same terrain), ``next``, ``train``, ``accept`` (load the model trained after a validation
        walk; ``?confirm=true`` when its validation accuracy is below the minimum), ``cancel``."""
        view = await asyncio.to_thread(runtime.learning_action, action, confirm)
        return {"ok": True, "learning": view}

    return router
