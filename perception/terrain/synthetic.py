"""Synthetic gait cycles whose servo-error traces differ per terrain: for tests and benchmarks only,
before (or without) the simulator. Not a model of any real terrain.

Each terrain has a softness (the femur and tibia sag more in the stance phases) and a roughness
(noisier errors); a leg's errors follow the terrain under its own side, plus a fraction
``crosstalk`` of the other side's (§4.2.1: one side's legs affect the other's trajectories).
"""

from __future__ import annotations

import numpy as np

from perception.records import FRONT_LEG_JOINTS, N_JOINTS, GaitCycle, ServoSample

#: terrain -> (softness [ticks], roughness [ticks])
TERRAINS: dict[str, tuple[float, float]] = {
    "asphalt": (0.0, 0.4),
    "wood": (0.0, 0.3),
    "grass": (6.0, 1.2),
    "dirt": (2.5, 0.8),
    "pillows": (10.0, 1.0),
    "gravel": (4.0, 1.6),
}
_PHASE_S = (0.40, 0.15, 0.25, 0.20)  # BL, UP, F, D (Fig. 2.6 order), repeated for triple B


def synthetic_cycle(
    label: str,
    rng: np.random.Generator,
    *,
    index: int = 0,
    t0: float = 0.0,
    bus_hz: float = 40.0,
    missing: float = 0.2,
    crosstalk: float = 0.3,
    turn_rad_s: float = 0.0,
) -> GaitCycle:
    """One gait cycle on sub-terrain ``label`` ("grass" or "<left>-<right>")."""
    parts = label.split("-")
    left, right = (parts[0], parts[0]) if len(parts) == 1 else (parts[0], parts[1])
    sl, rl = TERRAINS[left]
    sr, rr = TERRAINS[right]
    durations = np.array(_PHASE_S * 2) * rng.uniform(0.9, 1.1, 8)
    bounds = t0 + np.concatenate(([0.0], np.cumsum(durations)))
    t = t0 + np.cumsum(rng.uniform(0.6, 1.4, int(bounds[-1] * bus_hz * 1.5) + 10) / bus_hz)
    t = t[t < bounds[-1]]
    phase = np.clip(np.searchsorted(bounds, t, side="right") - 1, 0, 7)
    samples = []
    for ti, ph in zip(t, phase):
        goal = np.full(N_JOINTS, 512.0)
        present = np.full(N_JOINTS, np.nan)
        s = (ti - bounds[ph]) / durations[ph]  # progress through the phase
        for k, j in enumerate(FRONT_LEG_JOINTS):
            own_left = k < 3
            soft = (sl if own_left else sr) + crosstalk * (sr if own_left else sl)
            rough = (rl if own_left else rr) + crosstalk * (rr if own_left else rl)
            part = k % 3
            stance = ph in ((4, 5, 6, 7) if own_left else (0, 1, 2, 3))  # LF in triple A, RF in B
            base = (2.0, -3.0, 1.5)[part] * np.sin(np.pi * (ph + s) / 4)
            sag = soft * (1.0 if stance else 0.3) * (0.5, 1.0, 0.8)[part] * np.sin(np.pi * s)
            if not rng.random() < missing:
                present[j] = goal[j] + base + sag + rng.normal(0, rough)
        samples.append(ServoSample(float(ti), int(ph), goal, present, np.ones(6, dtype=bool)))
    # a servo must be read at least twice; force reads at the ends if the dice said otherwise
    for j in FRONT_LEG_JOINTS:
        for end in (0, -1):
            if np.isnan(samples[end].present[j]):
                samples[end].present[j] = samples[end].goal[j] + rng.normal(0, 0.5)
    return GaitCycle(index, float(bounds[0]), float(bounds[-1]), tuple(samples), 0.045, turn_rad_s, {"label": label})
