"""Both mask models and both quality models on rendered frames of sim worlds: the sim tables of docs/vision.md.

Frames: ``server.vision.sim_frames.clear_frames`` (24 random poses on the road per world, seed 1);
IoU over the whole frame against the world-geometry truth; q with the simulated camera's plateau
model and its seed-style fit; faults applied as the sim camera does. Run from the repository root::

    MUJOCO_GL=egl .venv/bin/python tests/perception/vision/vision_sim.py [WORLD[:AZ:EL] ...]

(default: the shipped worlds and the vision test world under three suns).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
DEFAULT = [
    "park-straight",
    "park-curved",
    "park-gravel",
    "lab",
    str(HERE / "worlds" / "vision-winding-dirt.toml"),
    str(HERE / "worlds" / "vision-winding-dirt.toml") + ":90:60",
    str(HERE / "worlds" / "vision-winding-dirt.toml") + ":180:35",
    "park-curved:20:25",
    "park-straight:330:70",
]


def main(specs: list[str], n: int = 24) -> None:
    from server.config.settings import Settings
    from server.resources import MODELS_DIR
    from server.robot.sim.backend import SIM_THETA_DEG
    from server.robot.sim.camera import apply_fault
    from server.vision.facade import Vision, load_quality_model
    from server.vision.sim_frames import clear_frames, parse_spec

    vis = {}
    for model in ("shadow_pair", "seed"):
        s = Settings()
        s.vision.mask_model = model
        vis[model] = Vision(s.vision, s.quality, theta_deg=SIM_THETA_DEG)
    q_models = {
        "plateau": load_quality_model(MODELS_DIR / "image_quality_sim.json"),
        "seed": load_quality_model(MODELS_DIR / "image_quality_sim_seed.json"),
    }
    rng = np.random.default_rng(0)
    print(
        "| world (sun az/el) | IoU shadow_pair mean / min | IoU seed mean / min "
        "| q plateau min | q seed fit min | q under faults, max |"
    )
    print("|---|---|---|---|---|---|")
    for spec in specs:
        world, sun = parse_spec(spec)
        ious: dict[str, list[float]] = {k: [] for k in vis}
        qs: dict[str, list[float]] = {k: [] for k in q_models}
        faulted = []
        for rgb, truth in clear_frames(world, n, seed=1, sun=sun):
            for k, v in vis.items():
                m = v.mask(rgb) > 0
                ious[k].append(np.count_nonzero(m & truth) / max(1, int(np.count_nonzero(m | truth))))
            for k, qm in q_models.items():
                qs[k].append(qm.quality(rgb))
            for fault in ("lens_covered", "darkness", "overexposure"):
                faulted.append(q_models["plateau"].quality(apply_fault(rgb, fault, rng)))
        name = Path(world).stem + (f" ({sun[0]:g}/{sun[1]:g})" if sun else "")
        a, b = np.array(ious["shadow_pair"]), np.array(ious["seed"])
        print(
            f"| {name} | {a.mean():.2f} / {a.min():.2f} | {b.mean():.2f} / {b.min():.2f} | "
            f"{min(qs['plateau']):.2f} | {min(qs['seed']):.2f} | {max(faulted):.3f} |",
            flush=True,
        )


if __name__ == "__main__":
    main(sys.argv[1:] or DEFAULT)
