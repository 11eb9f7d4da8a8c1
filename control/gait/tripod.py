"""Adaptive tripod gait with contact detection from femur position errors (§2.2.2, Fig. 2.5).

A gait cycle is two halves, one per triple (A = LF, RM, LR; B = RF, LM, RR), each of four phases
(§2.2.3): BL body levelling (all six feet down: fit the foothold plane, level and move the body,
Eq. 2.20-2.28), UP lift the triple, F swing it forward to the new footholds, D lay it down until
each leg's femur position error passes e_threshold (Eq. 2.19) — so a leg stops where the ground
is, whatever its height. The error is taken relative to the leg's own error in the air at the start
of D: a servo following a descending goal lags it by a few ticks (AX-12A compliance slope), as
much as the standing error at our lay-down speed, which the seed's slower descent did not meet.
The gait is a pure state machine: the runtime calls ``step`` every tick
with the present positions it read (the joints ``reads_needed`` asked for) and sends the goals it
returns; the gait never knows whether it drives the simulator or the real robot.

Body motion per half cycle: a step ``a`` and a yaw ``dpsi`` from the commanded speed and turn rate
(latched at the start of a cycle, so "commanded per cycle"), a = ¾ v T_half, dpsi = ω T_half, with
T_half the nominal duration of a half cycle, clipped to max_step_m and max_turn_deg (the ¾ because the
body advances 4a/3 a half cycle, below: so it walks v, the speed commanded). A swinging leg
is placed 1.5 steps ahead of its neutral foothold, turned by dpsi; BL re-centres the body over its
feet (Eq. 2.28) and adds half a step and the yaw, which Eq. 2.28 does not have (so the body turns
dpsi per half cycle and each foot sweeps [-dpsi, +dpsi] of yaw about its neutral foothold; the
first version turned the target by 1.5 dpsi, which biased every stance by +dpsi/2 in a turn). BL
re-centres the feet's centroid on the neutral stance's, not on the body's axis as Eq. 2.28 does: the
neutral stance below has its rear feet further back than its front feet forward (centroid 4.3 mm
behind the axis), and centring on the axis made the body drift back 2/3 of that every half cycle,
2.2 mm/s whatever the command (the robot stepping in place walked backwards). In steady state
(straight walking) the re-centring moves the body 5a/6 and the extra half step a/2, so the body
advances 4a/3 per half cycle (``STEADY_ADVANCE``) and every foot sweeps [-7a/6, +3a/2] around its
neutral foothold (touch-down at +3a/2, after the next levelling +a/6, lift-off at -7a/6).

The neutral stance (``neutral_stance``): each foot ``stance_radius_m`` from its coxa pivot along the
mount yaw, the front and rear feet then moved outward along x until the whole stride is reachable
with the foot lifted to 1.5 lift heights. Along the mount yaw the front and rear feet come close to
their pivots at the inner end of the stride (front legs at lift-off, rear legs at touch-down); with
the foot lifted the knee would have to bend past its 145° limit there. A swing whose lifted targets
would still be out of reach (sharp turns, feet on bumps) has its step and yaw scaled down for that
half cycle (``_fit_command``), so that ``unreachable`` counts only what the ground forced.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from control.gait.kinematics import LegGeometry, UnreachableError, angles_to_ticks
from control.gait.levelling import level
from control.params import param
from perception.records import FEMUR, FRONT_LEG_JOINTS, TRIPLE_A, TRIPLE_B, GaitCycle, ServoSample, joint

#: Body advance per half cycle in steady straight walking, in steps a: 5a/6 re-centring + a/2 (above).
STEADY_ADVANCE = 4.0 / 3.0

#: The PhantomX Mark II's leg geometry (the default everywhere).
PHANTOMX = LegGeometry()


@dataclass(frozen=True)
class GaitParams:
    """The gait's tunables with their defaults, units and bounds (server.config GaitSettings is built from them)."""

    body_height_m: float = param(0.09, "Body height h above the foothold plane [m] (Eq. 2.28)", gt=0, le=0.18)
    stance_radius_m: float = param(
        0.15, "Horizontal distance of a neutral foothold from its coxa pivot [m]", gt=0, le=0.25
    )
    lift_height_m: float = param(0.04, "Swing-leg lift above its foothold [m] (phase UP)", gt=0, le=0.1)
    max_step_m: float = param(
        0.04,
        "Largest commanded step per half cycle [m]; in steady state the body advances 4/3 of it (tripod.py)",
        gt=0,
        le=0.1,
    )
    max_turn_deg: float = param(12.0, "Largest body yaw per half cycle [deg]", gt=0, le=45)
    levelling_s: float = param(0.30, "Duration of body levelling and advance [s] (phase BL)", ge=0.02, le=10)
    lift_s: float = param(0.12, "Duration of the leg lift [s] (phase UP)", ge=0.05, le=10)
    forward_s: float = param(0.20, "Duration of the forward swing [s] (phase F)", ge=0.05, le=10)
    down_speed_m_s: float = param(0.06, "Speed of laying a leg down until contact [m/s] (phase D)", gt=0, le=1)
    max_down_m: float = param(0.06, "Deepest a leg reaches below its nominal foothold [m] (phase D)", gt=0, le=0.15)
    e_threshold_scale: float = param(
        1.0, "Factor on the standing femur error giving e_threshold [-] (Eq. 2.19)", gt=0, le=100
    )
    e_threshold_ticks: float | None = param(
        None,
        "Fixed contact threshold on the femur position error [ticks]; None = calibrate by standing (Eq. 2.19)",
        gt=0,
        le=1023,
    )
    tick_hz: float = param(
        50.0, "Gait control and servo-sample rate [Hz]: the bus rate (seed: ~20 Hz; the sim runs at any)", gt=0, le=500
    )
    stand_s: float = param(1.5, "Standing time before walking, for e_threshold calibration [s]", ge=0, le=60)

    @property
    def half_cycle_s(self) -> float:
        """Nominal duration of a half cycle [s] (laying down from the lift height on flat ground)."""
        return self.levelling_s + self.lift_s + self.forward_s + self.lift_height_m / self.down_speed_m_s

    def limits(self) -> tuple[float, float]:
        """Largest forward speed [m/s] and turn rate [rad/s] the gait can do: the body's advance at its
        largest step (4/3 max_step_m) and its largest yaw per half cycle (max_turn_deg), over the
        nominal half-cycle duration."""
        T = self.half_cycle_s
        return STEADY_ADVANCE * self.max_step_m / T, math.radians(self.max_turn_deg) / T


class Stage(Enum):
    STAND = "stand"  # moving to the neutral stance and calibrating e_threshold
    WALK = "walk"
    IDLE = "idle"  # standing still between cycles: the command was (0, 0)
    HALT = "halt"  # goals frozen where they are


@dataclass
class GaitOutput:
    """What one tick of the gait produces."""

    goals: np.ndarray  # (18,) goal positions [ticks, float]
    reads_needed: tuple[int, ...]  # joints to read before the next tick
    sample: ServoSample | None  # the sample of this tick (None while standing)
    cycle: GaitCycle | None  # the gait cycle that finished in this tick, if any


@dataclass
class _Half:
    triple: tuple[int, ...]
    phase0: int  # 0 for triple A, 4 for triple B
    advance: float
    yaw: float
    t0: float = 0.0
    phase: int = 0  # 0 BL, 1 UP, 2 F, 3 D
    start: np.ndarray = field(default_factory=lambda: np.zeros((6, 3)))
    end: np.ndarray = field(default_factory=lambda: np.zeros((6, 3)))
    down: set[int] = field(default_factory=set)
    ticks: int = 0  # ticks spent in D
    t_prev: float = 0.0  # time of the previous D tick
    baseline: dict[int, list[float]] = field(default_factory=dict)  # femur error in the air, per leg


#: Lay-down ticks before a leg's in-air femur error is measured, and ticks it is averaged over.
_SETTLE_TICKS = 2
_BASELINE_TICKS = 3


def _smooth(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s)


def _rotz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


#: Stride ends relative to the neutral foothold, in steps a (steady state, see the module docstring).
STRIDE_BACK, STRIDE_FRONT = -7.0 / 6.0, 1.5
#: Yaw of the swing target and of the lift-off point, in half-cycle yaws dpsi: nothing re-centres
#: the body's heading (Eq. 2.28 has no yaw), so each foot sweeps [-dpsi, +dpsi] about its neutral foothold.
YAW_BACK, YAW_FRONT = -1.0, 1.0
#: Head-room the stance keeps: the stride must be reachable with the foot this many lift heights up.
_STANCE_LIFT_FACTOR = 1.5
_STANCE_SHIFT_STEP_M = 0.001


def _reaches(geo: LegGeometry, leg: int, p: np.ndarray) -> bool:
    try:
        geo.leg_ik(leg, p)
        return True
    except UnreachableError:
        return False


def neutral_stance(params: GaitParams, geometry: LegGeometry = PHANTOMX) -> np.ndarray:
    """The neutral footholds (6, 3) [m] in the body frame: each foot ``stance_radius_m`` from its
    pivot along the mount yaw, ``body_height_m`` below, the front and rear feet moved outward along
    x by the least shift that makes the straight stride [-7a/6, +3a/2] (a = max_step_m) reachable
    with the foot 1.5 lift heights up (the knee's 145° limit binds where the foot is near its pivot)."""
    feet = geometry.neutral_feet(params.stance_radius_m, params.body_height_m)
    a = params.max_step_m
    up = np.array([0.0, 0.0, _STANCE_LIFT_FACTOR * params.lift_height_m])
    for leg in range(6):
        x0 = geometry.mounts[leg][0]
        if abs(x0) < 1e-9:
            continue
        out = np.sign(x0)
        for k in range(int(0.1 / _STANCE_SHIFT_STEP_M)):
            n = feet[leg] + np.array([out * k * _STANCE_SHIFT_STEP_M, 0.0, 0.0])
            ends = [n + up + np.array([f * a, 0.0, 0.0]) for f in np.linspace(STRIDE_BACK, STRIDE_FRONT, 9)]
            if all(_reaches(geometry, leg, p) for p in ends):
                feet[leg] = n
                break
    return feet


class TripodGait:
    """The adaptive tripod gait as a state machine over servo ticks."""

    def __init__(
        self,
        params: GaitParams,
        geometry: LegGeometry = PHANTOMX,
        center_tick: float = 512.0,
        signs: np.ndarray | None = None,
    ) -> None:
        self.p = params
        self.geo = geometry
        self.center = center_tick
        self.signs = np.ones(18) if signs is None else np.asarray(signs, dtype=float)
        self.neutral = neutral_stance(params, geometry)
        #: Where BL re-centres the feet: on the neutral stance's centroid in x and y (see the module's docstring).
        self.centre = np.array([*self.neutral[:, :2].mean(axis=0), 0.0])
        self.feet = self.neutral.copy()  # commanded feet in the body frame
        self.contact = np.ones(6, dtype=bool)
        self.stage = Stage.STAND
        self.e_threshold: float | None = params.e_threshold_ticks
        self._stand_t0: float | None = None
        self._stand_errors: list[np.ndarray] = []
        self._speed = 0.0
        self._turn = 0.0
        self._cycle_cmd = (0.0, 0.0)
        self._half: _Half | None = None
        self._samples: list[ServoSample] = []
        self._cycle_t0 = 0.0
        self._cycle_index = 0
        self._goals = self._ticks(self.feet)
        self.unreachable = 0  # ticks where a target was out of reach and the last goal was kept

    # -- commands ---------------------------------------------------------------------------
    def command(self, speed_m_s: float, turn_rad_s: float) -> None:
        """Forward speed [m/s] and turn rate [rad/s, CCW positive], taken at the next cycle."""
        self._speed = float(speed_m_s)
        self._turn = float(turn_rad_s)

    def halt(self) -> None:
        """Freeze every goal where it is (stop within one tick); ``resume`` continues."""
        if self.stage is not Stage.HALT:
            self._resume_stage = self.stage
            self.stage = Stage.HALT

    def resume(self) -> None:
        if self.stage is Stage.HALT:
            self.stage = getattr(self, "_resume_stage", Stage.WALK)

    @property
    def phase(self) -> int | None:
        """Current phase index into records.PHASES (None while standing)."""
        if self._half is None:
            return None
        return self._half.phase0 + self._half.phase

    @property
    def cycle_index(self) -> int:
        return self._cycle_index

    @property
    def goals(self) -> np.ndarray:
        return self._goals.copy()

    # -- one tick ---------------------------------------------------------------------------
    def reads_needed(self) -> tuple[int, ...]:
        """Joints to read this tick: the front legs (terrain features) and all femurs (contact)."""
        femurs = tuple(joint(leg, FEMUR) for leg in range(6))
        return tuple(sorted(set(FRONT_LEG_JOINTS) | set(femurs)))

    def step(self, t: float, present: dict[int, float]) -> GaitOutput:
        """Advance the gait to time t [s] given present positions [ticks] by joint index."""
        if self.stage is Stage.HALT:
            return GaitOutput(self._goals.copy(), self.reads_needed(), None, None)
        if self.stage is Stage.STAND:
            self._stand(t, present)
            return GaitOutput(self._goals.copy(), self.reads_needed(), None, None)
        if self.stage is Stage.IDLE or self._half is None:
            # Between cycles: a new cycle starts on this tick, with the command given meanwhile
            # (so the runtime can react to the cycle that just ended before the next one latches).
            if self._speed == 0.0 and self._turn == 0.0:
                self.stage = Stage.IDLE
                return GaitOutput(self._goals.copy(), self.reads_needed(), None, None)
            self.stage = Stage.WALK
            self._cycle_t0 = t
            self._start_half(t, TRIPLE_A, 0)
        cycle = self._walk(t, present)
        pres = np.full(18, np.nan)
        for j, v in present.items():
            pres[j] = v
        sample = ServoSample(
            t=t, phase=self.phase or 0, goal=self._goals.copy(), present=pres, contact=self.contact.copy()
        )
        self._samples.append(sample)
        return GaitOutput(self._goals.copy(), self.reads_needed(), sample, cycle)

    def femur_errors(self, present: dict[int, float]) -> np.ndarray:
        """Femur position error present - goal [ticks] per leg, sign-corrected so that load is positive."""
        out = np.full(6, np.nan)
        for leg in range(6):
            j = joint(leg, FEMUR)
            if j in present:
                out[leg] = (present[j] - self._goals[j]) * self.signs[j]
        return out

    # -- internals --------------------------------------------------------------------------
    def _ticks(self, feet: np.ndarray) -> np.ndarray:
        return angles_to_ticks(self.geo.ik(feet), self.center, self.signs)

    def _set_feet(self, feet: np.ndarray) -> None:
        """Command the feet; a target out of reach is pulled back toward the neutral foothold."""
        feet = np.array(feet, dtype=float)
        q = np.empty(18)
        for leg in range(6):
            try:
                q[3 * leg : 3 * leg + 3] = self.geo.leg_ik(leg, feet[leg])
            except UnreachableError:
                self.unreachable += 1
                feet[leg], q[3 * leg : 3 * leg + 3] = self._reachable(leg, feet[leg])
        self._goals = angles_to_ticks(q, self.center, self.signs)
        self.feet = feet

    def _reachable(self, leg: int, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The point nearest ``target`` on the segment from the neutral foothold that the leg reaches."""
        n = self.neutral[leg]
        lo, hi = 0.0, 1.0
        best = (n, self.geo.leg_ik(leg, n))
        for _ in range(12):
            mid = 0.5 * (lo + hi)
            p = n + mid * (target - n)
            try:
                best = (p, self.geo.leg_ik(leg, p))
                lo = mid
            except UnreachableError:
                hi = mid
        return best

    def _stand(self, t: float, present: dict[int, float]) -> None:
        """Stand on the neutral stance; e_threshold = mean standing femur error (Eq. 2.19)."""
        self._set_feet(self.neutral.copy())
        if self._stand_t0 is None:
            self._stand_t0 = t
        elapsed = t - self._stand_t0
        if elapsed > 0.5 * self.p.stand_s:
            e = self.femur_errors(present)
            if np.all(np.isfinite(e)):
                self._stand_errors.append(e)
        if elapsed >= self.p.stand_s:
            if self.e_threshold is None:
                if not self._stand_errors:
                    raise RuntimeError("no femur readings while standing: cannot calibrate e_threshold (Eq. 2.19)")
                mean = float(np.mean(self._stand_errors))  # (1/6) sum_i e_i, averaged over the ticks
                self.e_threshold = self.p.e_threshold_scale * max(mean, 1.0)
            self.stage = Stage.WALK
            self._half = None  # the first cycle starts on the next tick

    def _start_half(self, t: float, triple: tuple[int, ...], phase0: int) -> None:
        if phase0 == 0:
            self._cycle_cmd = (self._speed, self._turn)
        v, w = self._cycle_cmd
        T = self.p.half_cycle_s
        a = float(np.clip(v * T / STEADY_ADVANCE, -self.p.max_step_m, self.p.max_step_m))
        yaw = float(np.clip(w * T, -np.deg2rad(self.p.max_turn_deg), np.deg2rad(self.p.max_turn_deg)))
        a, yaw = self._fit_command(triple, a, yaw)
        h = _Half(triple=triple, phase0=phase0, advance=a, yaw=yaw, t0=t)
        h.start = self.feet.copy()
        # BL: level over the footholds (Eq. 2.20-2.28), then half the advance and the yaw.
        _, _, lev = level(self.feet, self.p.body_height_m)
        lev = lev + self.centre - np.array([0.5 * a, 0.0, 0.0])
        h.end = lev @ _rotz(-yaw).T
        self._half = h
        self.contact[:] = True

    def _swing_target(self, leg: int, h: _Half) -> np.ndarray:
        return self._target(leg, h.advance, h.yaw)

    def _target(self, leg: int, advance: float, yaw: float) -> np.ndarray:
        """Swing target: the neutral foothold turned by the half cycle's yaw and 1.5 steps ahead."""
        return _rotz(YAW_FRONT * yaw) @ self.neutral[leg] + np.array([STRIDE_FRONT * advance, 0.0, 0.0])

    def _fit_command(self, triple: tuple[int, ...], a: float, yaw: float) -> tuple[float, float]:
        """Scale step and yaw down (together, so the path keeps its curvature) until every leg of the
        swinging triple reaches its swing target and its lift-off point with the foot lifted."""
        up = np.array([0.0, 0.0, self.p.lift_height_m])

        def fits(k: float) -> bool:
            for leg in triple:
                tgt = self._target(leg, k * a, k * yaw)
                # Lift-off in steady state: the other end of the stride.
                lift = _rotz(YAW_BACK * k * yaw) @ self.neutral[leg] + np.array([STRIDE_BACK * k * a, 0.0, 0.0]) + up
                if not (
                    _reaches(self.geo, leg, tgt + up) and _reaches(self.geo, leg, tgt) and _reaches(self.geo, leg, lift)
                ):
                    return False
            return True

        if fits(1.0):
            return a, yaw
        lo, hi = 0.0, 1.0
        for _ in range(10):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if fits(mid) else (lo, mid)
        return lo * a, lo * yaw

    def _walk(self, t: float, present: dict[int, float]) -> GaitCycle | None:
        h = self._half
        assert h is not None
        p = self.p
        s = t - h.t0
        feet = self.feet.copy()
        if h.phase == 0:  # BL
            feet = h.start + (h.end - h.start) * _smooth(s / p.levelling_s)
            if s >= p.levelling_s:
                feet = h.end.copy()
                h.phase, h.t0 = 1, t
                h.start = feet.copy()
                for leg in h.triple:
                    self.contact[leg] = False
        elif h.phase == 1:  # UP
            k = _smooth(s / p.lift_s)
            for leg in h.triple:
                feet[leg] = h.start[leg] + np.array([0.0, 0.0, p.lift_height_m * k])
            if s >= p.lift_s:
                h.phase, h.t0 = 2, t
                h.start = feet.copy()
        elif h.phase == 2:  # F: swing forward at the lifted height
            k = _smooth(s / p.forward_s)
            for leg in h.triple:
                tgt = self._swing_target(leg, h)
                xy = h.start[leg][:2] + (tgt[:2] - h.start[leg][:2]) * k
                feet[leg] = [xy[0], xy[1], h.start[leg][2]]
            if s >= p.forward_s:
                h.phase, h.t0 = 3, t
                h.start = feet.copy()
        elif h.phase == 3:  # D: lower each leg until its femur error passes e_threshold (Eq. 2.19)
            e = self.femur_errors(present)
            # by elapsed time, so that a tick that came late (a loaded computer) does not slow the descent
            dz = (
                p.down_speed_m_s * min(max(t - h.t_prev, 0.0), 3.0 / p.tick_hz)
                if h.ticks
                else p.down_speed_m_s / p.tick_hz
            )
            h.t_prev = t
            h.ticks += 1
            for leg in h.triple:
                if leg in h.down:
                    continue
                if h.ticks > _SETTLE_TICKS and np.isfinite(e[leg]):
                    if h.ticks <= _SETTLE_TICKS + _BASELINE_TICKS:
                        h.baseline.setdefault(leg, []).append(e[leg])
                    elif e[leg] - float(np.mean(h.baseline.get(leg, [0.0]))) > self.e_threshold:
                        h.down.add(leg)
                        self.contact[leg] = True
                        continue
                z = feet[leg][2] - dz
                if z < -p.body_height_m - p.max_down_m:  # a hole: stand on the deepest reach
                    h.down.add(leg)
                    self.contact[leg] = True
                    continue
                feet[leg][2] = z
            self._set_feet(feet)
            if len(h.down) == len(h.triple):
                return self._end_half(t)
            return None
        self._set_feet(feet)
        return None

    def _end_half(self, t: float) -> GaitCycle | None:
        h = self._half
        assert h is not None
        if h.phase0 == 0:
            self._start_half(t, TRIPLE_B, 4)
            return None
        v, w = self._cycle_cmd
        cycle = GaitCycle(
            index=self._cycle_index,
            t_start=self._cycle_t0,
            t_end=t,
            samples=tuple(self._samples),
            speed_m_s=v,
            turn_rad_s=w,
        )
        self._cycle_index += 1
        self._samples = []
        self._half = None  # the next cycle starts on the next tick, with the command given now
        return cycle
