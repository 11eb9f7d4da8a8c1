"""The vision of the service, built from the settings: quality model file, θ, detector, path, steering.

``Vision`` glues the pure functions of ``perception.vision`` and ``control.visual`` with
``VisionSettings`` / ``QualitySettings``; the runtime and ``hexroad detect`` use it. Frames are RGB.
The quality Gaussians ship fitted in ``server/models/image_quality.json`` (see docs/vision.md for
how they were fitted); ``QualitySettings.model_file`` points elsewhere.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path

import numpy as np

from control.visual import steering
from perception.vision.colour import AutonomousColour, colour_mask, learn_bottom_centre
from perception.vision.image import ImageError, check_rgb
from perception.vision.intrinsic import calibrate_theta
from perception.vision.memory import MemoryParams
from perception.vision.path import Path as RoadPath
from perception.vision.path import find_path
from perception.vision.pipeline import IntrinsicDetector, IntrinsicParams, display, equalise
from perception.vision.quality import QualityModel
from server.resources import MODELS_DIR

QUALITY_MODEL = MODELS_DIR / "image_quality.json"
#: Astride a border the road's reference region is a narrow strip at the road's side of the image
#: (its middle at this fraction of the width from that side; Vision.walk_on).
BORDER_ROI_CENTRE = 0.1
BORDER_ROI_WIDTH = 1 / 6
BORDER_ROI_OUTSIDE = 0.25


class ModelFileError(ValueError):
    """A model file that cannot be used; the message names the file and the problem."""


def load_quality_model(path: str | Path | None = None) -> QualityModel:
    """The quality Gaussians from ``path`` (None = the shipped default)."""
    p = Path(path) if path else QUALITY_MODEL
    try:
        data = json.loads(p.read_text())
    except OSError as e:
        raise ModelFileError(f"{p}: cannot read quality model: {e.strerror}") from None
    except json.JSONDecodeError as e:
        raise ModelFileError(f"{p}: malformed JSON: {e}") from None
    try:
        mu_b, sigma_b, mu_c, sigma_c = (float(data[k]) for k in ("mu_b", "sigma_b", "mu_c", "sigma_c"))
        model = QualityModel(
            mu_b,
            sigma_b,
            mu_c,
            sigma_c,
            b_range=_range(data.get("b_range")),
            c_range=_range(data.get("c_range")),
            clip_range=_range(data.get("clip_range")),
        )
        if "sigma_clip" in data:
            model = replace(model, sigma_clip=float(data["sigma_clip"]))
        if "clip_level" in data:
            model = replace(model, clip_level=int(data["clip_level"]))
        return model
    except (KeyError, TypeError, ValueError) as e:
        raise ModelFileError(
            f"{p}: quality model needs numbers mu_b, sigma_b, mu_c, sigma_c and optionally "
            f"b_range, c_range, clip_range = [low, high], sigma_clip, clip_level ({e})"
        ) from None


def _range(v: object) -> tuple[float, float] | None:
    """A plateau [low, high] of a model file, or None (the seed's Gaussian peak)."""
    if v is None:
        return None
    if not isinstance(v, list) or len(v) != 2:
        raise ValueError(f"a range is [low, high], got {v!r}")
    return float(v[0]), float(v[1])


def save_quality_model(model: QualityModel, path: str | Path, **provenance: object) -> None:
    data: dict[str, object] = {
        "mu_b": model.mu_b,
        "sigma_b": model.sigma_b,
        "mu_c": model.mu_c,
        "sigma_c": model.sigma_c,
    }
    if model.b_range is not None:
        data["b_range"] = list(model.b_range)
    if model.c_range is not None:
        data["c_range"] = list(model.c_range)
    if model.clip_range is not None:
        data.update(clip_range=list(model.clip_range), sigma_clip=model.sigma_clip, clip_level=model.clip_level)
    data.update(provenance)
    Path(path).write_text(json.dumps(data, indent=2) + "\n")


@dataclass(frozen=True)
class VisionResult:
    """One frame through the vision: mask (uint8 0/1), path, steering, quality, θ used."""

    mask: np.ndarray
    path: RoadPath
    omega: float
    v: float
    quality: float
    theta_deg: float | None
    method: str
    invariant_raw: np.ndarray | None = None  # the invariant (Eq. 4.11) the intrinsic mask came from, float32

    @cached_property
    def invariant(self) -> np.ndarray | None:
        """The invariant scaled and equalised for display, uint8 (H, W), made when first asked for: the
        viewers ask, the control loop does not (it cost 0.3 ms of the 3.5 ms tick at 640x480)."""
        return None if self.invariant_raw is None else equalise(self.invariant_raw)


class Vision:
    """Road recognition + path search + steering + quality, parametrised by the settings."""

    def __init__(self, vision, quality, theta_deg: float | None = None):
        self.s = vision
        self.quality_model = replace(load_quality_model(quality.model_file), stride=quality.stride_px)
        self.theta_deg = theta_deg if theta_deg is not None else vision.theta_deg
        self._detector: IntrinsicDetector | None = None
        self._road_detector: IntrinsicDetector | None = None  # the centred region's, with the road memory
        self._colour: AutonomousColour | None = None
        #: path-search mode and reference-region centre while the learning wizard walks a terrain
        self.search_mode: str | None = None
        self.roi_centre = 0.5
        self._walk_mode: str | None = None

    def calibrate(self, images: Sequence[np.ndarray]) -> float:
        """θ by minimum entropy over ``images`` (Alg. 4.2); kept for the following frames."""
        self.theta_deg, _ = calibrate_theta(list(images))
        self._detector = self._road_detector = None
        return self.theta_deg

    def intrinsic_params(self, **over) -> IntrinsicParams:
        s = self.s
        kw = {
            "theta_deg": self.theta_deg,
            "blur_sigma": s.blur_sigma_px,
            "blur_ksize": s.blur_ksize_px,
            "threshold": s.threshold,
            "tau": s.tau,
            "invert": s.tau_invert,
            "roi_width": s.roi_width_frac,
            "roi_height": s.roi_height_frac,
            "roi_outside": s.roi_outside,
            "open_px": s.open_px,
            "connected_to_roi": s.connected_to_roi,
            "mask_model": s.mask_model,
            "shadow_ratio": s.shadow_ratio,
            "memory": MemoryParams(rate=s.memory_rate, gate=s.memory_gate) if s.road_memory else None,
        }
        kw.update(over)
        return IntrinsicParams(**kw)

    def walk_on(self, mode: str | None) -> None:
        """Follow the terrain the learning wizard walks (§4.4.4 with the modes of §4.3.3); None: the road.

        The adaptive threshold takes the road's invariant from the region in front of the robot,
        which astride a border is half verge. There the reference is a strip at the road's side of
        the image (``BORDER_ROI_*``: 1/6 of the width, its middle 0.1 of the width from that side)
        and the band is narrower (p_out = 0.25, k = 2): with the road's default band the brown
        dirt of park-straight fell inside the asphalt's band and the whole ground was "road".
        Measured with that: 70 of 72 recorded cycles on the sub-terrain being learnt (docs/learning.md).
        On a verge (Off) the region in front *is* the verge, so the mask is the verge and the plain
        road search follows it; the seed's inverted ``off_road`` search is for a mask of the road
        (fixed τ, colour), where it is kept.
        """
        if mode == self._walk_mode:
            return  # called every gait tick: nothing to change
        self._walk_mode = mode
        adaptive = self.s.method == "intrinsic" and self.s.threshold == "roi"
        centre = {"left_border": 1 - BORDER_ROI_CENTRE, "right_border": BORDER_ROI_CENTRE}.get(mode or "", 0.5)
        self.search_mode = "road" if (mode == "off_road" and adaptive) else mode
        self.roi_centre = centre  # detector() rebuilds when its region is not this one

    def detector(self) -> IntrinsicDetector:
        """The intrinsic detector for the reference region set by :meth:`walk_on`. The border modes'
        narrow region on the road side shares the road detector's memory (``vision.border_memory``):
        a robot drifted onto the verge samples verge there, and the remembered road says so."""
        if self.theta_deg is None:
            raise ValueError("vision: θ is not set; give --theta DEG or calibrate (--theta auto)")
        centre = self.roi_centre  # set by walk_on from the gait loop, read here in the vision thread
        det = self._detector
        if det is None or det.params.roi_centre != centre:
            if centre == 0.5:
                det = self._road_detector or IntrinsicDetector(self.intrinsic_params())
                self._road_detector = det
            else:
                over = {"roi_centre": centre, "roi_width": BORDER_ROI_WIDTH, "roi_outside": BORDER_ROI_OUTSIDE}
                road = self._road_detector
                shared = self.s.border_memory and road is not None and road.memory is not None
                det = IntrinsicDetector(self.intrinsic_params(**over, **({} if shared else {"memory": None})))
                if shared:
                    assert road is not None
                    det.memory = road.memory
            self._detector = det
        return det

    def colour(self) -> AutonomousColour:
        """The frame stream's colour recognition: relearns its table every ``colour_refresh_frames`` (§4.3.1)."""
        s = self.s
        c = self._colour
        key = (s.colour_threshold, s.colour_refresh_frames, s.roi_width_frac, s.roi_height_frac)
        if c is None or (c.threshold, c.every_n, c.width_frac, c.height_frac) != key:
            c = self._colour = AutonomousColour(*key)
        return c

    def mask(self, rgb: np.ndarray, method: str | None = None) -> np.ndarray:
        """The road mask of one image on its own (colour: a table learnt from this image); a frame
        stream goes through :meth:`process`, whose colour table is relearnt only every N frames."""
        method = method or self.s.method
        if method == "intrinsic":
            det = self.detector()
            if det.memory is None:
                return det(rgb)
            return IntrinsicDetector(det.params)(rgb)  # a memory of its own: this image says what the road is
        if method == "colour":
            table = learn_bottom_centre(rgb, self.s.colour_threshold, self.s.roi_width_frac, self.s.roi_height_frac)
            return colour_mask(rgb, table)
        raise ValueError(f"vision: method must be 'intrinsic' or 'colour', got {method!r}")

    def path(self, mask: np.ndarray) -> RoadPath:
        s = self.s
        return find_path(
            mask,
            s.eps_max_px,
            s.delta_max_rows,
            s.w_min_px,
            self.search_mode or s.search_mode,
            s.path_start,
            s.search_top,
        )

    def process(self, rgb: object, method: str | None = None) -> VisionResult:
        """Frame -> mask -> path -> (ω, v), and q, for the next frame of a stream (the runtime's).

        A frame that is not an image gives q = 0, ω = v = 0. Colour relearns its table from the
        bottom centre on the first frame and then every ``vision.colour_refresh_frames`` (§4.3.1)."""
        method = method or self.s.method
        try:
            img = check_rgb(rgb)  # type: ignore[arg-type]
        except ImageError:
            empty = np.zeros((2, 2), np.uint8)
            return VisionResult(empty, find_path(empty, 1, 1, 0), 0.0, 0.0, 0.0, self.theta_deg, method)
        invariant = None
        if method == "intrinsic":  # the invariant once: for the mask, and kept for the viewers
            det = self.detector()
            inv = det.invariant(img)
            mask = det.mask_of(inv)
            invariant = display(inv)
        elif method == "colour":
            mask = self.colour()(img)
        else:
            mask = self.mask(img, method)
        path = self.path(mask)
        omega, v = steering(path, self.s.c_omega_rad_s, self.s.c_v_m_s, self.s.aim)
        q = self.quality_model.quality_or_zero(img)
        theta = self.theta_deg if method == "intrinsic" else None
        return VisionResult(mask, path, omega, v, q, theta, method, invariant)
