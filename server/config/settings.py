"""One settings model holding every tunable of hexroad, with its default from the seed.

Each field carries its unit and, where one applies, the seed's equation or section in its
description; ``hexroad config table`` (server/config/table.py) prints them as the reference table
of docs/parameters.md. The sections gait, tactile and fusion take their parameters (default,
bounds, description) from control's dataclasses GaitParams, TactileParams and FusionParams, which
declare them once (control/params.py); ``section.params()`` gives control's object.

Sources, highest priority first: keyword arguments, environment variables
(``HEXROAD_<SECTION>__<FIELD>``, e.g. ``HEXROAD_TACTILE__KP=0.4``), a TOML file
(``Settings.load(path)`` or ``HEXROAD_CONFIG=path``), then the defaults (below, or control's).
"""

from __future__ import annotations

import math
import os
import tomllib
from pathlib import Path
from typing import Annotated, Any, TypeVar, get_type_hints

from pydantic import BaseModel, ConfigDict, Field, SecretStr, ValidationError, create_model, field_validator
from pydantic_settings import (
    BaseSettings,
    PydanticBaseSettingsSource,
    SettingsConfigDict,
    TomlConfigSettingsSource,
)

from control.fusion import FusionParams
from control.gait.tripod import GaitParams
from control.params import parameters
from control.tactile import TactileParams
from server.resources import CONFIGS_DIR


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True, allow_inf_nan=False)


P = TypeVar("P")


def _params_section(params_cls: type) -> type[_Section]:
    """A section whose fields are the parameters of control's dataclass ``params_cls``: same names,
    types, defaults, bounds and descriptions (declared once, with control.params.param)."""
    hints = get_type_hints(params_cls)
    fields: dict[str, Any] = {
        f.name: (hints[f.name], Field(f.default, description=f.metadata["description"], **f.metadata["bounds"]))
        for f in parameters(params_cls)
    }
    return create_model(f"_{params_cls.__name__}Section", __base__=_Section, **fields)


def _params(params_cls: type[P], section: BaseModel) -> P:
    """An instance of control's dataclass ``params_cls`` from the section's values of its parameters."""
    return params_cls(**{f.name: getattr(section, f.name) for f in parameters(params_cls)})


class ServoSettings(_Section):
    """AX-12A servo model (anchors.md §3.2); used by the simulator and the hardware driver."""

    stall_torque_nm: float = Field(1.5, gt=0, le=10, description="Stall torque at 12 V [N·m] (AX-12A e-manual)")
    no_load_speed_rpm: float = Field(59.0, gt=0, le=1000, description="No-load speed at 12 V [rpm] (AX-12A e-manual)")
    ticks: int = Field(1024, ge=256, le=4096, description="Position resolution over the range [ticks] (10 bit)")
    range_deg: float = Field(300.0, gt=0, le=360, description="Position range [deg] (0.29 deg/tick)")
    center_tick: int = Field(512, ge=0, le=4095, description="Tick of the joint's neutral angle [ticks]")
    compliance_slope_ticks: float = Field(
        32.0,
        gt=0,
        le=254,
        description="Error at which the servo's P controller gives full torque [ticks] (compliance slope, addr 28/29)",
    )
    compliance_margin_ticks: float = Field(
        1.0,
        ge=0,
        le=255,
        description="Dead band around the goal with no torque [ticks] (compliance margin, addr 26/27)",
    )
    punch_fraction: float = Field(
        0.02, ge=0, le=1, description="Minimum torque outside the margin, fraction of stall [-] (punch, addr 48)"
    )
    damping_nm_s: float = Field(0.02, ge=0, le=10, description="Viscous friction of the gearbox [N·m·s/rad] (sim)")
    armature_kgm2: float = Field(
        0.0012, ge=0, le=1, description="Reflected rotor inertia through the 254:1 gear [kg·m²] (sim)"
    )
    frictionloss_nm: float = Field(0.03, ge=0, le=10, description="Dry friction of the gearbox [N·m] (sim)")


class GaitSettings(_params_section(GaitParams)):  # type: ignore[misc]  # built by create_model: mypy cannot follow
    """Adaptive tripod gait (§2.2.2)."""

    # Not a parameter of the gait: the runtime's command in autonomous modes.
    default_speed_m_s: float = Field(
        0.04,
        ge=0,
        le=0.5,
        description=(
            "Constant forward speed in autonomous modes [m/s] (§4.2.2); the gait clips it to its largest, gait.limits()"
        ),
    )

    def params(self) -> GaitParams:
        """The gait's parameters (control.gait.tripod)."""
        return _params(GaitParams, self)


class SimSettings(_Section):
    """MuJoCo simulation of the robot and its world."""

    timestep_s: float = Field(0.002, gt=0, le=0.01, description="Physics time step [s]")
    seed: int = Field(
        0, ge=0, le=2**32 - 1, description="Seed of every random draw in the simulator (terrain bumps, noise)"
    )
    hfield_cell_m: float = Field(0.02, gt=0, le=1, description="Terrain height-field resolution [m]")
    position_noise_ticks: float = Field(0.3, ge=0, le=100, description="Std of the present-position read noise [ticks]")
    shadow_size: int = Field(1024, ge=0, le=8192, description="MuJoCo shadow map size [px]; 0 turns shadows off")
    multisamples: int = Field(
        0,
        ge=0,
        le=16,
        description=(
            "Anti-aliasing samples of the rendered camera (MuJoCo's offsamples; its default 4 costs ~40 % of a "
            "frame on the CPU, docs/simulator.md); 0 = none"
        ),
    )
    visual_cell_m: float = Field(
        0.24,
        gt=0,
        le=2,
        description=(
            "Cell of the rendered ground height field [m] (colours stay at hfield_cell_m; 0.12 doubles a frame's cost)"
        ),
    )


class CameraSettings(_Section):
    """Front camera (sim and USB)."""

    width: int = Field(320, gt=0, le=4096, description="Image width [px]")
    height: int = Field(240, gt=0, le=4096, description="Image height [px]")
    fps: float = Field(10.0, gt=0, le=120, description="Frame rate [Hz]")
    fovy_deg: float = Field(60.0, gt=0, lt=180, description="Vertical field of view [deg]")
    pitch_deg: float = Field(
        15.0,
        ge=-90,
        le=90,
        description="Downward tilt of the optical axis [deg]; the path search (bottom half) then sees 0.35-1.6 m ahead",
    )
    mast_m: float = Field(
        0.2, ge=0, le=2, description="Height of the camera above the body's mid-plane [m] (sim; on a mast)"
    )
    timeout_s: float = Field(
        0.5, gt=0, le=60, description="A frame older than this counts as no frame: image quality 0 [s]"
    )


#: Largest numeric SVM gamma: the RBF kernel of 240 standardised features is ~0 off the diagonal long before.
SVM_GAMMA_MAX = 1000.0


class TerrainSettings(_Section):
    """Gait-phase terrain features and SVM (§2.2.3, §4.2.1)."""

    resample_hz: float = Field(
        100.0, gt=0, le=10_000, description="Resampling rate of the position errors [Hz] (§2.2.3)"
    )
    cycles_per_prediction: int = Field(
        1,
        ge=1,
        le=100,
        description="Gait cycles combined for one prediction; the seed's 3 lags a border by two cycles "
        "(measured worse, docs/touch.md) [cycles] (§4.2.2)",
    )
    svm_c: float = Field(10.0, gt=0, le=1e6, description="SVM regularisation C [-]")
    mirror_borders: bool = Field(
        False,
        description=(
            "Train on the mirror image (left and right legs swapped) of each border cycle whose other side was not "
            "recorded, so that a border walked on one side is known on the other; off: measured no better on the "
            "whole (perception/terrain/mirror.py, docs/touch.md) [-]"
        ),
    )
    svm_gamma: str | float = Field(
        "scale",
        description=(
            "SVM RBF kernel gamma [-]: scale = 1/240 on the standardised features, or a number; a session's "
            "few cycles generalise better with ~1e-3 (docs/learning.md)"
        ),
        json_schema_extra={"bounds": "(0, 1000] or scale, auto"},
    )

    @field_validator("svm_gamma", mode="before")
    @classmethod
    def _gamma(cls, v: Any) -> str | float:
        if v in ("scale", "auto"):
            return v
        try:
            g = float(v)
        except (TypeError, ValueError):
            g = float("nan")
        if not 0 < g <= SVM_GAMMA_MAX:
            raise ValueError(f"must be 'scale', 'auto' or a number in (0, {SVM_GAMMA_MAX:g}], got {v!r}")
        return g


class TactileSettings(_params_section(TactileParams)):  # type: ignore[misc]  # built by create_model: mypy cannot follow
    """Tactile road following (§4.2.2, defaults from §5.2.1)."""

    def params(self) -> TactileParams:
        """The control law's parameters (control.tactile)."""
        return _params(TactileParams, self)


class VisionSettings(_Section):
    """Road recognition, path search and steering (§4.3); see perception/vision and control/visual.py."""

    method: str = Field(
        "intrinsic",
        pattern="^(intrinsic|colour)$",
        description="Road recognition: intrinsic image (§4.3.2) or colour (§4.3.1)",
    )
    theta_deg: float | None = Field(
        None,
        ge=0,
        le=180,
        description="Invariant angle θ [deg] (Eq. 4.11); None = calibrate by minimum entropy (Alg. 4.2)",
    )
    blur_sigma_px: float = Field(1.0, ge=0, le=50, description="Gaussian blur σ_GB [px] (Alg. 4.3 line 2); 0 = no blur")
    blur_ksize_px: int = Field(
        5, ge=0, le=101, description="Gaussian blur kernel size [px], odd; 0 = from σ_GB (Alg. 4.3 line 2)"
    )
    threshold: str = Field(
        "roi",
        pattern="^(roi|fixed)$",
        description=(
            "Threshold of the equalised invariant: roi = band of the bottom-centre region (hexroad), fixed = τ "
            "(Alg. 4.3 line 5)"
        ),
    )
    tau: float = Field(
        128.0, ge=0, le=255, description="Fixed threshold τ on the equalised invariant [0..255] (Alg. 4.3 line 5)"
    )
    tau_invert: bool = Field(
        False, description="Fixed τ: road is the bright side (> τ) instead of the dark side (Fig. 4.2e)"
    )
    roi_width_frac: float = Field(
        1 / 3, gt=0, le=1, description="Bottom-centre region width, fraction of the image width [-] (§4.3.1)"
    )
    roi_height_frac: float = Field(
        1 / 6, gt=0, le=1, description="Bottom-centre region height, fraction of the image height [-] (§4.3.1)"
    )
    roi_outside: float = Field(
        0.05,
        gt=0,
        le=1,
        description=(
            "Adaptive threshold: road = |I - μ| <= σ/√p of the bottom-centre region's invariant; by Chebyshev "
            "at most p of the road lies outside [-]"
        ),
    )
    open_px: int = Field(
        5, ge=0, le=101, description="Morphological opening kernel size [px] (Alg. 4.3 line 6); 0 = none"
    )
    connected_to_roi: bool = Field(
        True,
        description=(
            "Redraw only the contours reaching the bottom-centre region (Alg. 4.3 lines 7-8); False = all contours"
        ),
    )
    mask_model: str = Field(
        "shadow_pair",
        pattern="^(shadow_pair|seed)$",
        description=(
            "Intrinsic road model: shadow_pair = bands on both shadow invariants I and J (hexroad; "
            "docs/vision.md), seed = the invariant I alone (Eq. 4.11), thresholded per vision.threshold"
        ),
    )
    shadow_ratio: float = Field(
        5.45,
        ge=0.5,
        le=50,
        description=(
            "shadow_pair: how much darker than bluer a shadow is, log-brightness over log-chromaticity "
            "change from sunlight to skylight [-] (5.45: the simulator's sun and sky)"
        ),
    )
    colour_threshold: float = Field(
        12.0,
        gt=0,
        le=500,
        description="Colour distance ΔE* below which a colour is road [HSV units, H 0..180] (Eq. 4.9)",
    )
    colour_refresh_frames: int = Field(
        10,
        ge=1,
        le=10_000,
        description="Autonomous colour learning: reset and relearn every N frames [frames] (§4.3.1)",
    )
    eps_max_px: int = Field(5, ge=1, le=4096, description="Largest noise gap inside a row ε_max [px] (Alg. 4.4)")
    delta_max_rows: int = Field(
        5, ge=1, le=4096, description="Rows without a path that end the search δ_max [rows] (Alg. 4.4)"
    )
    w_min_px: int = Field(20, ge=0, le=4096, description="Narrowest traversable path w_min [px] (Alg. 4.4)")
    search_mode: str = Field(
        "road",
        pattern="^(road|off_road|left_border|right_border)$",
        description="Path search mode (§4.3.3): road, off_road, left_border, right_border",
    )
    c_omega_rad_s: float = Field(
        0.5,
        ge=-10,
        le=10,
        description=(
            "Steering gain c_ω: turn rate for a path at the image edge [rad/s] (Alg. 4.4 line 50, normalised offset)"
        ),
    )
    c_v_m_s: float = Field(
        0.045,
        ge=0,
        le=1,
        description=(
            "Speed gain c_v: speed for a path reaching the middle row [m/s] (Alg. 4.4 line 51, normalised length)"
        ),
    )
    road_memory: bool = Field(
        True,
        description=(
            "Adaptive threshold: remember the road's band and threshold with it when the region in front of the "
            "robot does not look like road (hexroad, perception/vision/memory.py); False = each frame's own region "
            "(Alg. 4.3 with the roi threshold)"
        ),
    )
    memory_rate: float = Field(
        0.01, ge=0, le=1, description="Road memory: weight of a road-like region in the memory, per frame [-]"
    )
    memory_gate: float = Field(
        0.5,
        gt=0,
        le=100,
        description="Road memory: a region's mean within this fraction of the remembered band's half width [-]",
    )
    path_start: str = Field(
        "nearest",
        pattern="^(middle|nearest)$",
        description=(
            "Path search's first cursor: the image middle (Alg. 4.4) or the bottom row's road run nearest it "
            "(hexroad: astride a border the road is beside the robot)"
        ),
    )
    border_memory: bool = Field(
        True,
        description=(
            "The learning wizard's border modes judge their road-side region against the road memory (a region "
            "of verge is thresholded with the remembered road); false: each frame's region alone (Alg. 4.3)"
        ),
    )
    search_top: float = Field(
        0.5,
        ge=0.05,
        le=0.95,
        description=(
            "Path search's last row as a fraction of the image height from the top: 0.5 = the middle row (Alg. "
            "4.4); less looks further ahead [-]"
        ),
    )
    aim: str = Field(
        "last",
        pattern="^(last|mean)$",
        description=(
            "Steering offset: the path centre in the last row with a path (Alg. 4.4 line 50) or the mean over "
            "the path's rows (hexroad: the near rows say where the robot stands on the road)"
        ),
    )
    forward_speed: str = Field(
        "constant",
        pattern="^(constant|path)$",
        description=(
            "Forward speed while vision steers: constant = gait.default_speed_m_s (hexroad), path = v = c_v · path "
            "length, 0 without a path (the seed's Alg. 4.4 line 51; docs/fusion.md)"
        ),
    )


class QualitySettings(_Section):
    """Image quality (§4.4.1, Eq. 4.14-4.17); the switch thresholds are FusionSettings.quality_low/high."""

    model_file: str | None = Field(
        None,
        description=(
            "JSON with the fitted Gaussians mu_b, sigma_b, mu_c, sigma_c [0..255]; None = shipped "
            "server/models/image_quality.json (Eq. 4.17)"
        ),
    )
    min_sigma: float = Field(
        1.0,
        gt=0,
        le=255,
        description="Smallest σ_B, σ_C a fit may give [0..255] (keeps q from collapsing on near-identical images)",
    )
    stride_px: int = Field(
        2,
        ge=1,
        le=16,
        description=(
            "Brightness and contrast (Eq. 4.14-4.16) over every n-th pixel of every n-th row [px]; 1 = all pixels"
        ),
    )
    clip_level: int = Field(
        250, ge=1, le=255, description="calibrate quality: V at or above which a pixel counts as clipped [0..255]"
    )
    min_sigma_clip: float = Field(
        0.05, gt=0, le=1, description="calibrate quality: smallest σ of the clipped share a fit may give [share 0..1]"
    )
    fit_plateau: bool = Field(
        True,
        description=(
            "calibrate quality: q_B = q_C = 1 over the good images' range, Gaussian tails outside, and the "
            "clipped share's q_S likewise (hexroad); False = the seed's Gaussians peaked at the mean (Eq. 4.17)"
        ),
    )


class FusionSettings(_params_section(FusionParams)):  # type: ignore[misc]  # built by create_model: mypy cannot follow
    """Switching between the visual and tactile controllers (§4.4.2-4.4.3); see control/fusion.py."""

    def params(self) -> FusionParams:
        """The switch's thresholds (control.fusion)."""
        return _params(FusionParams, self)


class LearningSettings(_Section):
    """The learning wizard (§4.4.4); see control/learning.py and server/learning/session.py."""

    cycles_per_terrain: int = Field(
        30,
        ge=5,
        le=10_000,
        description=(
            "Straight gait cycles recorded per terrain and round "
            '(§4.4.4: "the specified number of steps"); >= 5 to train'
        ),
    )
    drive: str = Field(
        "semi-autonomous",
        pattern="^(semi-autonomous|manual)$",
        description=(
            "Who walks the robot while it learns: semi-autonomous (visual following, §4.3.3) or manual (teleop)"
        ),
    )
    out_root: str = Field("learning", description="Directory under which each session gets <world>-<UTC time>/")
    validation_cycles: int = Field(
        10,
        ge=0,
        le=10_000,
        description=(
            "Cycles per terrain of the validation walk after the training rounds, on which gamma and C are "
            "chosen (0: none, the seed's flow: the model is loaded at once)"
        ),
    )
    validation_turn_rad_s: float = Field(
        0.1,
        ge=0,
        le=2,
        description=(
            "Turn added to every other gait cycle of the validation walk, alternating left and right, so that it "
            "has the turning steps the runtime classifies after (§4.2.3) [rad/s]; 0: straight"
        ),
    )
    refit_with_validation: bool = Field(
        True,
        description=(
            "Once gamma and C are chosen on the validation walk, fit the model on the training rounds and the "
            "walk together (its cycles after turning steps are data too) when the walk scored at least "
            "min_validation_accuracy; false: on the training rounds alone. The validation accuracy reported "
            "is that of the fit without the walk either way"
        ),
    )
    min_validation_accuracy: float = Field(
        0.9,
        ge=0,
        le=1,
        description="Validation accuracy (generic class) below which the model is loaded only when confirmed [-]",
    )
    gamma_grid: tuple[str | float, ...] = Field(
        ("scale", 1e-3, 3e-4, 1e-4, 3e-5),
        min_length=1,
        max_length=20,
        description="SVM RBF gammas tried on the validation walk [-] (scale = 1/240 on the standardised features)",
        json_schema_extra={"bounds": "each (0, 1000] or scale, auto"},
    )
    c_grid: tuple[Annotated[float, Field(gt=0, le=1e6)], ...] = Field(
        (1.0, 10.0, 100.0), min_length=1, max_length=20, description="SVM C values tried on the validation walk [-]"
    )

    @field_validator("gamma_grid", mode="before")
    @classmethod
    def _gammas(cls, v: Any) -> tuple[str | float, ...]:
        if isinstance(v, (str, bytes)) or not hasattr(v, "__iter__"):
            raise ValueError(f"must be a list of gammas, got {v!r}")
        return tuple(TerrainSettings._gamma(g) for g in v)


class BusSettings(_Section):
    """Dynamixel AX-12A bus on Protocol 1.0 (the real robot)."""

    port: str | None = Field(None, description="Serial device of the servo bus; None = the simulator")
    baud: int = Field(1_000_000, gt=0, le=4_500_000, description="Bus baud rate [bit/s] (AX-12A: 7,843 to 1,000,000)")
    servo_ids: tuple[Annotated[int, Field(ge=0, le=253)], ...] = Field(
        (1, 3, 5, 13, 15, 17, 7, 9, 11, 2, 4, 6, 14, 16, 18, 8, 10, 12),
        min_length=18,
        max_length=18,
        description=(
            "Servo ID of each joint in gait order LF, LM, LR, RF, RM, RR x coxa, femur, tibia [-] (standard "
            "PhantomX IDs)"
        ),
    )
    timeout_s: float = Field(
        0.006,
        gt=0,
        le=1,
        description="Wait for a status packet beyond its wire time [s] (a missing servo costs this x (1 + retries))",
    )
    retries: int = Field(2, ge=0, le=10, description="Repeats of a read after no answer or a corrupt status packet [-]")
    return_delay_us: int = Field(
        0, ge=0, le=508, description="Return Delay Time written to each servo (addr 5, 2 µs units; factory 500) [µs]"
    )
    status_return_level: int = Field(
        1,
        ge=0,
        le=2,
        description="Status Return Level written to each servo (addr 16): 1 = answer only PING and READ [-]",
    )
    configure_servos: bool = Field(
        True, description="At start, write return delay and status return level to the servos whose EEPROM differs"
    )
    latency_timer_ms: int = Field(
        1,
        ge=0,
        le=255,
        description=(
            "FTDI latency timer expected in /sys/bus/usb-serial/devices/<tty>/latency_timer [ms]; more is warned about"
        ),
    )
    status_every: int = Field(
        10,
        ge=1,
        le=1000,
        description="Every n-th read also reads voltage and temperature of one servo, round robin [reads]",
    )
    fault_after_misses: int = Field(
        2, ge=1, le=100, description="Unanswered reads in a row (each after its retries) before a servo is faulted [-]"
    )
    probe_interval_s: float = Field(
        1.0, gt=0, le=60, description="A faulted, silent servo is asked again only this often, without retries [s]"
    )
    torque_off_legs: int = Field(
        2,
        ge=1,
        le=6,
        description="Legs with a faulted servo at which the safe action is torque off instead of stand [legs]",
    )
    neutral_ticks: tuple[Annotated[int, Field(ge=0, le=1023)], ...] = Field(
        (512,) * 18,
        min_length=18,
        max_length=18,
        description="Raw servo tick at each joint's neutral angle, gait joint order [ticks] (hexroad servo calibrate)",
    )
    direction: tuple[Annotated[int, Field(ge=-1, le=1)], ...] = Field(
        (1,) * 18,
        min_length=18,
        max_length=18,
        description=(
            "+1 or -1 per joint: sign from gait ticks to servo ticks, gait joint order [-] (hexroad servo calibrate)"
        ),
    )


class ServiceSettings(_Section):
    """The running service (REST, dashboard, telemetry)."""

    host: str = Field("127.0.0.1", description="Address every server binds to")
    port: int = Field(8000, ge=0, le=65535, description="REST port")
    dashboard_port: int = Field(8080, ge=0, le=65535, description="viser dashboard port")
    rerun_port: int = Field(9876, ge=0, le=65534, description="rerun gRPC port (web viewer on rerun_port + 1)")
    world: str = Field("park-curved", description="World the simulated robot starts in")
    deadman_s: float = Field(
        0.5,
        gt=0,
        le=10,
        description="Teleop deadman: speed and turn rate fall back to 0 this long after the last command [s]",
    )
    status_hz: float = Field(
        10.0, gt=0, le=100, description="Rate of the status stream (WebSocket /api/stream, SSE /api/events) [Hz]"
    )
    dashboard_hz: float = Field(
        10.0, gt=0, le=60, description="Rate the dashboard reads snapshots and moves the robot [Hz]"
    )
    dashboard_image_hz: float = Field(
        10.0, gt=0, le=30, description="Largest rate of camera images sent to the dashboard [Hz]"
    )
    dashboard_plot_hz: float = Field(2.0, gt=0, le=30, description="Rate of the dashboard's time-series plots [Hz]")
    plot_window_s: float = Field(60.0, gt=0, le=3600, description="Time span of the dashboard's time-series plots [s]")
    jpeg_quality: int = Field(75, ge=10, le=100, description="JPEG quality of camera images sent to viewers [-]")
    rerun_image_hz: float = Field(
        5.0, gt=0, le=10, description="Largest rate of images logged to rerun [Hz] (capped at 10)"
    )
    rerun_scalar_hz: float = Field(10.0, gt=0, le=50, description="Rate of the time series logged to rerun [Hz]")
    rerun_memory_limit: str = Field(
        "32MiB",
        pattern=r"^\d+(\.\d+)?\s*(B|KiB|MiB|GiB|KB|MB|GB|%)$",
        description="Buffer the rerun gRPC server keeps for late viewers, oldest dropped first (~0.4 MB/s of "
        "telemetry: 32MiB is the last ~80 s; a viewer that joins late replays all of it before it shows now)",
    )
    upload_max_bytes: int = Field(
        50_000_000,
        gt=0,
        le=1_000_000_000,
        description="Largest terrain-model upload accepted by POST /api/terrain-model [bytes]",
    )
    token: SecretStr | None = Field(
        None,
        description=(
            "Access token, needed off loopback (REST: Authorization: Bearer; pages: ?token= once, then a cookie); "
            "None = one generated at start and printed; read at start (server/service/auth.py)"
        ),
    )
    require_token: bool = Field(False, description="Require the token on loopback too (off loopback it always is)")

    @field_validator("token", mode="before")
    @classmethod
    def _token(cls, v: Any) -> Any:
        if isinstance(v, SecretStr):
            v = v.get_secret_value()
        return None if v is None or v == "" else check_token(v)

    def token_value(self) -> str | None:
        """The token as text (None: not set)."""
        return None if self.token is None else self.token.get_secret_value()


TOKEN_MIN_CHARS = 16
_TOKEN_CHARS = frozenset("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_.~")


def check_token(value: Any) -> str:
    """``value`` if it can be a token (URL- and cookie-safe, at least TOKEN_MIN_CHARS), else ValueError."""
    if not isinstance(value, str):
        raise ValueError("token: must be text")
    if len(value) < TOKEN_MIN_CHARS:
        raise ValueError(f"token: at least {TOKEN_MIN_CHARS} characters, got {len(value)}")
    if not set(value) <= _TOKEN_CHARS:
        raise ValueError("token: only letters, digits and - _ . ~ (it goes into URLs and a cookie)")
    return value


class Settings(BaseSettings):
    """Every parameter of hexroad, by section."""

    model_config = SettingsConfigDict(
        env_prefix="HEXROAD_", env_nested_delimiter="__", extra="forbid", validate_assignment=True
    )

    servo: ServoSettings = ServoSettings()
    gait: GaitSettings = GaitSettings()
    sim: SimSettings = SimSettings()
    camera: CameraSettings = CameraSettings()
    terrain: TerrainSettings = TerrainSettings()
    tactile: TactileSettings = TactileSettings()
    vision: VisionSettings = VisionSettings()
    quality: QualitySettings = QualitySettings()
    fusion: FusionSettings = FusionSettings()
    learning: LearningSettings = LearningSettings()
    bus: BusSettings = BusSettings()
    service: ServiceSettings = ServiceSettings()

    @classmethod
    def settings_customise_sources(
        cls,
        settings_cls: type[BaseSettings],
        init_settings: PydanticBaseSettingsSource,
        env_settings: PydanticBaseSettingsSource,
        dotenv_settings: PydanticBaseSettingsSource,
        file_secret_settings: PydanticBaseSettingsSource,
    ) -> tuple[PydanticBaseSettingsSource, ...]:
        path = settings_cls.model_config.get("toml_file") or os.environ.get("HEXROAD_CONFIG")
        sources: list[PydanticBaseSettingsSource] = [init_settings, env_settings]
        if path:
            sources.append(TomlConfigSettingsSource(settings_cls, toml_file=path))
        return tuple(sources)

    @classmethod
    def load(cls, path: str | Path | None = None, **overrides: Any) -> Settings:
        """Settings from a TOML file (if given), the environment and ``overrides``.

        Raises ConfigError naming the file and the field when the file is malformed.
        """
        if path is None:
            return _validated(lambda: cls(**overrides), "environment")
        path = Path(path)
        try:
            data = tomllib.loads(
                path.read_bytes().decode("utf-8")
            )  # as the TOML source reads it: no newline translation
        except OSError as e:
            raise ConfigError(f"{path}: cannot read settings file: {e.strerror}") from None
        except UnicodeDecodeError as e:
            raise ConfigError(f"{path}: malformed TOML: not UTF-8 text (byte {e.start})") from None
        except tomllib.TOMLDecodeError as e:
            raise ConfigError(f"{path}: malformed TOML: {e}") from None
        del data  # parsed here for the error message; the TOML source below reads it under the environment
        from_file = type(cls.__name__, (cls,), {"model_config": {**cls.model_config, "toml_file": str(path)}})
        return _validated(lambda: from_file(**overrides), str(path))


def config_path(name_or_path: str | Path) -> Path:
    """A settings file: the path if it exists, else a shipped one of that name (server/configs/,
    ``seed`` or ``seed.toml``); ConfigError naming the shipped ones otherwise."""
    path = Path(name_or_path)
    if path.exists():
        return path
    shipped = CONFIGS_DIR / (path.name if path.suffix == ".toml" else f"{path.name}.toml")
    if path.parent == Path(".") and shipped.exists():
        return shipped
    known = ", ".join(sorted(p.name for p in CONFIGS_DIR.glob("*.toml")))
    raise ConfigError(f"{name_or_path}: no such settings file (shipped: {known})")


def without_deadman(settings: Settings | None) -> Settings:
    """A copy of the settings for a headless run in lockstep, driven by one teleop command for its
    whole length: ``service.deadman_s`` infinite. Past the parameter's bound on purpose: no settings
    file, environment or REST call can turn the deadman off, a program that owns the robot can."""
    s = (settings or Settings()).model_copy(deep=True)
    s.service = s.service.model_copy(update={"deadman_s": math.inf})
    return s


class ConfigError(ValueError):
    """A settings file or value that cannot be used; the message names file and field."""


def _validated(make: Any, where: str) -> Settings:
    try:
        return make()
    except ValidationError as e:
        err = e.errors()[0]
        field = ".".join(str(p) or '""' for p in err["loc"]) or "(the file)"  # an empty TOML key is shown as ""
        raise ConfigError(f"{where}: {field}: {err['msg']}") from None
