"""The vision of the service, built from the settings: quality model file, θ, detector, path, steering.

``Vision`` glues the pure functions of ``perception.vision`` and ``control.visual`` with
``VisionSettings`` / ``QualitySettings``; the runtime and ``hexroad detect`` use it. Frames are RGB.
The quality Gaussians ship fitted in ``server/models/image_quality.json`` (see docs/vision.md for
how they were fitted); ``QualitySettings.model_file`` points elsewhere.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from control.visual import steering
from perception.vision.colour import learn_bottom_centre, colour_mask
from perception.vision.image import ImageError, check_rgb
from perception.vision.intrinsic import calibrate_theta
from perception.vision.path import Path as RoadPath, find_path
from perception.vision.pipeline import IntrinsicDetector, IntrinsicParams
from perception.vision.quality import QualityModel

QUALITY_MODEL = Path(__file__).parent / "models" / "image_quality.json"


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
        return QualityModel(*(float(data[k]) for k in ("mu_b", "sigma_b", "mu_c", "sigma_c")))
    except (KeyError, TypeError, ValueError) as e:
        raise ModelFileError(f"{p}: quality model needs numbers mu_b, sigma_b, mu_c, sigma_c ({e})") from None


def save_quality_model(model: QualityModel, path: str | Path, **provenance: object) -> None:
    data = {"mu_b": model.mu_b, "sigma_b": model.sigma_b, "mu_c": model.mu_c, "sigma_c": model.sigma_c}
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


class Vision:
    """Road recognition + path search + steering + quality, parametrised by the settings."""

    def __init__(self, vision, quality, theta_deg: float | None = None):
        self.s = vision
        self.quality_model = load_quality_model(quality.model_file)
        self.theta_deg = theta_deg if theta_deg is not None else vision.theta_deg
        self._detector: IntrinsicDetector | None = None
        #: path-search mode for this run when set (the learning wizard walks borders), else the setting
        self.search_mode: str | None = None

    def calibrate(self, images: Sequence[np.ndarray]) -> float:
        """θ by minimum entropy over ``images`` (Alg. 4.2); kept for the following frames."""
        self.theta_deg, _ = calibrate_theta(list(images))
        self._detector = None
        return self.theta_deg

    def intrinsic_params(self, **over) -> IntrinsicParams:
        s = self.s
        kw = dict(
            theta_deg=self.theta_deg, blur_sigma=s.blur_sigma_px, blur_ksize=s.blur_ksize_px, threshold=s.threshold,
            tau=s.tau, invert=s.tau_invert, roi_width=s.roi_width_frac, roi_height=s.roi_height_frac,
            roi_outside=s.roi_outside, open_px=s.open_px, connected_to_roi=s.connected_to_roi,
        )
        kw.update(over)
        return IntrinsicParams(**kw)

    def detector(self) -> IntrinsicDetector:
        if self.theta_deg is None:
            raise ValueError("vision: θ is not set; give --theta DEG or calibrate (--theta auto)")
        if self._detector is None:
            self._detector = IntrinsicDetector(self.intrinsic_params())
        return self._detector

    def mask(self, rgb: np.ndarray, method: str | None = None) -> np.ndarray:
        method = method or self.s.method
        if method == "intrinsic":
            return self.detector()(rgb)
        if method == "colour":
            table = learn_bottom_centre(rgb, self.s.colour_threshold, self.s.roi_width_frac, self.s.roi_height_frac)
            return colour_mask(rgb, table)
        raise ValueError(f"vision: method must be 'intrinsic' or 'colour', got {method!r}")

    def path(self, mask: np.ndarray) -> RoadPath:
        s = self.s
        return find_path(mask, s.eps_max_px, s.delta_max_rows, s.w_min_px, self.search_mode or s.search_mode)

    def process(self, rgb: object, method: str | None = None) -> VisionResult:
        """Frame -> mask -> path -> (ω, v), and q. A frame that is not an image gives q = 0, ω = v = 0."""
        method = method or self.s.method
        try:
            img = check_rgb(rgb)  # type: ignore[arg-type]
        except ImageError:
            empty = np.zeros((2, 2), np.uint8)
            return VisionResult(empty, find_path(empty, 1, 1, 0), 0.0, 0.0, 0.0, self.theta_deg, method)
        mask = self.mask(img, method)
        path = self.path(mask)
        omega, v = steering(path, self.s.c_omega_rad_s, self.s.c_v_m_s)
        q = self.quality_model.quality_or_zero(img)
        return VisionResult(mask, path, omega, v, q, self.theta_deg if method == "intrinsic" else None, method)
