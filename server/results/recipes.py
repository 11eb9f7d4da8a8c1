"""The registry: every figure of the README's measured section and the command behind it.

Each recipe's ``rows`` turns the command's own JSON output into table rows, so the README quotes
the command's output and nothing else; the explanations around the table stay hand-written.
"""

from __future__ import annotations

import shlex
from collections.abc import Callable
from typing import Any

from server.results.recipe import Recipe, Row
from server.results.rows import (
    blind_rows,
    bus_rows,
    camera_rows,
    fuzz_rows,
    learn_rows,
    photos_rows,
    roads_block,
    roads_rows,
    roads_speed_rows,
    seed_roads_rows,
    serve_long_rows,
    serve_rows,
    sim_shadow_rows,
    soak_rows,
    suite_rows,
    terrain_model_rows,
    terrain_rows,
    touch_seeds_rows,
    verge_rows,
    vision_rows,
    walk_rows,
)


def cmd(text: str) -> tuple[str, ...]:
    """An argv from the command line as the README writes it (after ``hexroad`` or ``pytest``)."""
    return tuple(shlex.split(text))


ROADS = "bench roads --controllers visual,tactile,fused --seeds 0"  # every shipped scenario (the suite); 5 seeds: next
BLIND = "bench roads --scenarios askew-left,askew-right --controllers tactile --seeds 0-9"  # Fig. 5.4, both sides
BLIND_QUICK = "bench roads --scenarios askew-left --controllers tactile --seeds 0 --seconds 20 --workers 1 --no-plots"
TERRAINS = "asphalt,grass,dirt,grass-asphalt,asphalt-dirt"
SERVE_LONG = "bench serve --world park-straight --seconds 300 --clients 0 --browser --json"
SPEED = "bench roads --scenarios lid,false-positive --controllers visual,fused --seeds 0,1"
SPEED_GRID = "--grid vision.forward_speed=constant,path"
SPEED_QUICK = "bench roads --scenarios lid --controllers visual --seeds 0 --seconds 20 --workers 1 --no-plots"
# the seed's configuration where it differs from the default's behaviour (the whole suite: next)
ROADS_SEED = "bench roads --controllers visual,tactile,fused --seeds 0"  # the whole suite, the seed's configuration
ROADS_QUICK = "bench roads --scenarios lid --controllers tactile --seeds 0 --seconds 20 --workers 1 --no-plots"
# the must-show's five seeds, where touch steers (a fault or a false positive); the other nine: next
TOUCH_SEEDS = (
    "bench roads --scenarios lid,darkness,false-positive,false-positive-right "
    "--controllers visual,tactile,fused --seeds 0-4"
)


def roads_recipe(
    name: str, full: str, quick: str, minutes: float, rows: Callable[[dict[str, Any]], list[Row]], plots: bool = False
) -> Recipe:
    """A ``bench roads`` recipe: its runs in results/NAME.jsonl (resumed), pictures in results/NAME/ if ``plots``."""
    pictures = f"--plots results/{name}" if plots else "--no-plots"
    return Recipe(
        name,
        cmd(f"{full} --workers 2 --out results/{name}.jsonl {pictures} --json"),
        minutes,
        rows,
        quick_argv=cmd(f"{quick} --out results/quick/{name}.jsonl --json"),
        heavy=True,
        block=roads_block,
    )


RECIPES: list[Recipe] = [
    Recipe(
        "walk",
        cmd("sim walk --world park-straight --seconds 60 --json"),
        0.2,
        walk_rows,
        quick_argv=cmd("sim walk --world park-straight --seconds 6 --json"),
    ),
    Recipe(
        "verge",
        cmd("sim walk --world park-gravel --start 0,0.6,60 --seconds 25 --json"),
        0.1,
        verge_rows,
        quick_argv=cmd("sim walk --world park-gravel --start 0,0.6,60 --seconds 5 --json"),
    ),
    Recipe(
        "camera",
        cmd("sim walk --world park-curved --seconds 60 --video results/camera.avi --json"),
        1.0,
        camera_rows,
        quick_argv=cmd("sim walk --world park-curved --seconds 5 --video results/quick/camera.avi --json"),
    ),
    Recipe("vision", cmd("bench vision --json"), 0.5, vision_rows, quick_argv=cmd("bench vision --frames 20 --json")),
    Recipe("photos", cmd("bench photos --json"), 0.5, photos_rows, shared_data="../shared/data/roads"),
    Recipe(
        "terrain", cmd("bench terrain --json"), 0.2, terrain_rows, quick_argv=cmd("bench terrain --cycles 20 --json")
    ),
    Recipe("bus", cmd("bench bus --json"), 0.3, bus_rows, quick_argv=cmd("bench bus --seconds 0.3 --json")),
    Recipe("serve", cmd("bench serve --json"), 1.0, serve_rows, quick_argv=cmd("bench serve --seconds 5 --json")),
    Recipe("serve-long", cmd(SERVE_LONG), 7.5, serve_long_rows, heavy=True),
    Recipe(
        "learn",
        cmd(
            f"sim learn --world park-straight --terrains {TERRAINS} --cycles 30 --rounds 1 --drive semi-autonomous "
            "--seed 5 --confirm --out results/learn-session --json"  # --confirm: the figure even below the minimum
        ),
        7.0,
        learn_rows,
        quick_argv=cmd(
            "sim learn --world park-straight --terrains asphalt,grass --cycles 5 --seed 5 --out "
            "results/quick/learn-session --json"
        ),
    ),
    Recipe(
        "soak",
        cmd("bench soak --seconds 600 --json"),
        11.0,
        soak_rows,
        quick_argv=cmd("bench soak --seconds 30 --json"),
        heavy=True,
    ),
    Recipe("terrain-model", cmd("bench terrain-model --workers 2 --json"), 8.0, terrain_model_rows, heavy=True),
    roads_recipe("roads", ROADS, ROADS_QUICK, 30.0, roads_rows, plots=True),
    roads_recipe("blind", BLIND, BLIND_QUICK, 6.0, blind_rows),
    roads_recipe("touch-seeds", TOUCH_SEEDS, ROADS_QUICK, 70.0, touch_seeds_rows),
    roads_recipe(
        "roads-seed", f"--config seed.toml {ROADS_SEED}", f"--config seed.toml {ROADS_QUICK}", 40.0, seed_roads_rows
    ),
    roads_recipe(
        "roads-speed", f"{SPEED} {SPEED_GRID}", f"{SPEED_QUICK} {SPEED_GRID}", 16.0, roads_speed_rows, plots=True
    ),
    Recipe(
        "fuzz",
        cmd("-s -n 0 tests/server/service/test_api_fuzz.py"),
        4.0,
        fuzz_rows,
        parse="pytest",
        program=("pytest",),
        captures={"schemathesis_requests": r"schemathesis: (\d+) requests"},
    ),
    Recipe(
        "sim-shadow",
        cmd("-s -n 0 tests/perception/vision/test_sim_shadow.py"),
        1.5,
        sim_shadow_rows,
        parse="pytest",
        program=("pytest",),
        captures={"intrinsic": r"IoU intrinsic ([\d.]+)", "colour": r"IoU intrinsic [\d.]+ colour ([\d.]+)"},
    ),
    Recipe(
        "suite",
        cmd("-q -n 2 --dist loadgroup"),
        15.0,
        suite_rows,
        heavy=True,
        parse="pytest",
        program=("pytest",),
    ),
]

BY_NAME = {r.name: r for r in RECIPES}


def select(only: list[str] | None = None, skip: list[str] | None = None) -> list[Recipe]:
    """The recipes named by ``only`` (default: all) less ``skip``; ValueError naming an unknown name."""
    for name in [*(only or []), *(skip or [])]:
        if name not in BY_NAME:
            raise ValueError(f"no recipe {name!r} (recipes: {', '.join(BY_NAME)})")
    picked = [BY_NAME[n] for n in only] if only else list(RECIPES)
    return [r for r in picked if r.name not in (skip or [])]
