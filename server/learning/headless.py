"""The learning wizard run headless in the simulator, in lockstep (`hexroad sim learn`).

What a person does at the dashboard, scripted: for each terrain of the plan and each round, the
sim's hand places the robot on it (``place``), the wizard walks it (``placed``; semi-autonomous:
the visual following in the terrain's search mode; manual: straight ahead at the default speed)
until the round's cycles are recorded, ``more`` for another round, ``next`` after the last; then
the validation walk (one round per terrain, ``validate`` cycles each, from another place), then
``train`` and, with a validation walk, ``accept`` (``confirm``: also below
``learning.min_validation_accuracy``; else the session stays in review, the model not loaded).
Deterministic by seed; the result says, round by round, how many recorded cycles the simulator's
ground truth puts on the terrain named, and the validation accuracy with the chosen gamma and C.
``repeat_below``: as a person reading the round's message would, ``repeat`` a round of which fewer
than this fraction of cycles were on the terrain by ground truth (at most ``max_repeats`` times).
A round the wizard interrupts because the robot faulted (walked off the world, tipped over:
server/robot/sim/faults.py) is listed as repeated, with ``faulted`` (the wizard's message), and
walked again from another place, within the same ``max_repeats``.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Sequence
from pathlib import Path

from control.learning import plan_from
from server.config.settings import Settings, without_deadman


def learn_in_sim(
    world: str | Path,
    terrains: Sequence[str],
    out: str | Path,
    *,
    cycles: int | None = None,
    rounds: int = 1,
    drive: str | None = None,
    seed: int | None = None,
    settings: Settings | None = None,
    validate: int | None = None,
    confirm: bool = False,
    extend: str | Path | None = None,
    merge: list[str | Path] | None = None,
    repeat_below: float | None = None,
    max_repeats: int = 2,
    round_limit_s: float = 600.0,
    train_limit_s: float = 600.0,
) -> dict:
    """Run a whole wizard session; returns its view with per-round ground truth and timings."""
    from server.runtime.supervisor import Runtime

    if rounds < 1:
        raise ValueError(f"rounds: must be >= 1, got {rounds}")
    if repeat_below is not None and not 0.0 < repeat_below <= 1.0:
        raise ValueError(f"repeat_below: must be in (0, 1], got {repeat_below}")
    if max_repeats < 0:
        raise ValueError(f"max_repeats: must be >= 0, got {max_repeats}")
    settings = without_deadman(settings)  # manual drive: one straight command for the session
    drive = drive or settings.learning.drive
    validate = settings.learning.validation_cycles if validate is None else validate
    plan_from(
        list(terrains), settings.learning.cycles_per_terrain if cycles is None else cycles, drive, validate
    )  # before the sim starts
    rt = Runtime.for_sim(world, settings, lockstep=True, seed=seed, camera=drive == "semi-autonomous")
    t0 = time.monotonic()
    per_round: list[dict] = []
    try:
        run = lambda s: asyncio.run(rt.run(seconds=s))  # noqa: E731
        rt.start_learning(list(terrains), cycles, drive, out, validate, extend, merge)
        session = rt.learning
        assert session is not None
        rt.teleop(settings.gait.default_speed_m_s, 0.0)
        run(0.1)
        walks = [("train", terrains, rounds)] + ([("validate", terrains, 1)] if validate else [])
        for phase, names, n_rounds in walks:
            for terrain in names:
                for r in range(n_rounds):
                    for attempt in range(max_repeats + 1):
                        rt.learning_action("place")
                        rt.learning_action("placed")
                        t_end = rt.clock.now() + round_limit_s
                        while session.wizard.state.value == "collect":
                            if rt.clock.now() > t_end:
                                want = session.wizard.round_cycles
                                raise ValueError(
                                    f"sim learn: {terrain}: no {want} classified cycles in {round_limit_s:.0f} s"
                                )
                            run(2.0)
                        on, n = session.truth
                        if session.wizard.state.value == "place":  # interrupted: the robot faulted
                            per_round.append(
                                {
                                    "phase": phase, "terrain": terrain, "round": r + 1, "cycles": n,
                                    "on_terrain_by_ground_truth": on, "repeated": True,
                                    "faulted": session.wizard.message,
                                }
                            )  # fmt: skip
                            if attempt < max_repeats:
                                continue  # set aside by the wizard: place it again
                            raise ValueError(f"sim learn: {terrain}: the last of {max_repeats + 1} tries faulted: "
                                             f"{session.wizard.message}")  # fmt: skip
                        bad = repeat_below is not None and n and on < repeat_below * n and attempt < max_repeats
                        per_round.append(
                            {
                                "phase": phase, "terrain": terrain, "round": r + 1, "cycles": n,
                                "on_terrain_by_ground_truth": on, "repeated": bool(bad),
                            }
                        )  # fmt: skip
                        if not bad:
                            break
                        rt.learning_action("repeat")
                    rt.learning_action("more" if r < n_rounds - 1 else "next")
        rt.learning_action("train")
        t_end = time.monotonic() + train_limit_s
        while session.wizard.state.value == "training" and time.monotonic() < t_end:
            run(0.5)
            time.sleep(0.1)
        if session.wizard.state.value == "review":
            try:
                rt.learning_action("accept", confirm)
            except ValueError as e:  # below the minimum, not confirmed: the model waits in review
                rt.log(f"sim learn: {e}")
        run(0.1)
        view = dict(session.view())  # the session caches its view: a copy to add to
        view.update(
            world=rt.world.name,
            seed=seed,
            rounds=per_round,
            sim_s=round(rt.clock.now(), 1),
            wall_s=round(time.monotonic() - t0, 1),
            validation_accuracy=session.result.get("validation_accuracy"),
            svm_gamma=session.result.get("svm_gamma"),
            svm_c=session.result.get("svm_c"),
        )
        return view
    finally:
        rt.backend.close()
