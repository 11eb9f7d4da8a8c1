"""The registry: every figure of the README's measured section and the command behind it.

Each recipe's ``rows`` turns the command's own JSON output into table rows, so the README quotes
the command's output and nothing else; the explanations around the table stay hand-written.
"""

from __future__ import annotations

from server.results.recipe import Recipe
from server.results.rows import (
    bus_rows,
    camera_rows,
    fuzz_rows,
    learn_rows,
    photos_rows,
    roads_block,
    roads_rows,
    serve_long_rows,
    serve_rows,
    sim_shadow_rows,
    soak_rows,
    suite_rows,
    terrain_model_rows,
    terrain_rows,
    verge_rows,
    vision_rows,
    walk_rows,
)

ROADS_ARGS = ("--scenarios", "lid,false-positive", "--controllers", "visual,tactile,fused", "--seeds", "0,1,2")


RECIPES: list[Recipe] = [
    Recipe(
        "walk",
        ("sim", "walk", "--world", "park-straight", "--seconds", "60", "--json"),
        0.2,
        walk_rows,
        quick_argv=("sim", "walk", "--world", "park-straight", "--seconds", "6", "--json"),
    ),
    Recipe(
        "verge",
        ("sim", "walk", "--world", "park-gravel", "--start", "0,0.6,60", "--seconds", "25", "--json"),
        0.1,
        verge_rows,
        quick_argv=("sim", "walk", "--world", "park-gravel", "--start", "0,0.6,60", "--seconds", "5", "--json"),
    ),
    Recipe(
        "camera",
        ("sim", "walk", "--world", "park-curved", "--seconds", "60", "--video", "results/camera.avi", "--json"),
        1.0,
        camera_rows,
        quick_argv=(
            "sim",
            "walk",
            "--world",
            "park-curved",
            "--seconds",
            "5",
            "--video",
            "results/camera.avi",
            "--json",
        ),
    ),
    Recipe(
        "vision",
        ("bench", "vision", "--json"),
        0.5,
        vision_rows,
        quick_argv=("bench", "vision", "--frames", "20", "--json"),
    ),
    Recipe("photos", ("bench", "photos", "--json"), 0.3, photos_rows, shared_data="../shared/data/roads"),
    Recipe(
        "terrain",
        ("bench", "terrain", "--json"),
        0.2,
        terrain_rows,
        quick_argv=("bench", "terrain", "--cycles", "20", "--json"),
    ),
    Recipe("bus", ("bench", "bus", "--json"), 0.3, bus_rows, quick_argv=("bench", "bus", "--seconds", "0.3", "--json")),
    Recipe(
        "serve",
        ("bench", "serve", "--json"),
        1.0,
        serve_rows,
        quick_argv=("bench", "serve", "--seconds", "5", "--json"),
    ),
    Recipe(
        "serve-long",
        ("bench", "serve", "--world", "park-straight", "--seconds", "300", "--clients", "0", "--browser", "--json"),
        6.0,
        serve_long_rows,
        heavy=True,
    ),
    Recipe(
        "learn",
        (
            "sim",
            "learn",
            "--world",
            "park-straight",
            "--terrains",
            "asphalt,grass,dirt,grass-asphalt,asphalt-dirt",
            "--cycles",
            "30",
            "--rounds",
            "1",
            "--drive",
            "semi-autonomous",
            "--seed",
            "5",
            "--out",
            "results/learn-session",
            "--json",
        ),
        3.0,
        learn_rows,
        quick_argv=(
            "sim",
            "learn",
            "--world",
            "park-straight",
            "--terrains",
            "asphalt,grass",
            "--cycles",
            "3",
            "--seed",
            "5",
            "--out",
            "results/quick/learn-session",
            "--json",
        ),
    ),
    Recipe(
        "soak",
        ("bench", "soak", "--seconds", "600", "--json"),
        11.0,
        soak_rows,
        quick_argv=("bench", "soak", "--seconds", "30", "--json"),
        heavy=True,
    ),
    Recipe(
        "terrain-model", ("bench", "terrain-model", "--workers", "2", "--json"), 30.0, terrain_model_rows, heavy=True
    ),
    Recipe(
        "roads",
        ("bench", "roads", *ROADS_ARGS, "--workers", "2", "--json"),
        20.0,
        roads_rows,
        quick_argv=(
            "bench",
            "roads",
            "--scenarios",
            "lid",
            "--controllers",
            "tactile",
            "--seeds",
            "0",
            "--seconds",
            "20",
            "--workers",
            "1",
            "--no-plots",
            "--out",
            "results/roads-quick.jsonl",
            "--json",
        ),
        heavy=True,
        block=roads_block,
    ),
    Recipe(
        "fuzz",
        ("-s", "-n", "0", "tests/server/service/test_api_fuzz.py"),
        4.0,
        fuzz_rows,
        parse="pytest",
        program=("pytest",),
        captures={"schemathesis_requests": r"schemathesis: (\d+) requests"},
    ),
    Recipe(
        "sim-shadow",
        ("-s", "-n", "0", "tests/perception/vision/test_sim_shadow.py"),
        1.5,
        sim_shadow_rows,
        parse="pytest",
        program=("pytest",),
        captures={"intrinsic": r"IoU intrinsic ([\d.]+)", "colour": r"IoU intrinsic [\d.]+ colour ([\d.]+)"},
    ),
    Recipe(
        "suite",
        ("-q", "-n", "2", "--dist", "loadgroup"),
        10.0,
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
