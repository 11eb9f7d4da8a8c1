"""`hexroad detect ...`, `hexroad calibrate theta|quality ...`, `hexroad bench vision`: the vision commands.

Images are read with OpenCV (BGR) and converted to RGB here, at the I/O boundary; everything in
``perception.vision`` works on RGB.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import cv2
import numpy as np

from server.config.settings import Settings


class ImageFileError(OSError):
    """An image file that cannot be used; the message names the file and the problem."""


def read_rgb(path: str | Path) -> np.ndarray:
    """RGB uint8 (H, W, 3) of an image file, or ImageFileError naming the file and the problem."""
    p = Path(path)
    if not p.is_file():
        raise ImageFileError(f"{p}: no such image file")
    if p.stat().st_size == 0:
        raise ImageFileError(f"{p}: empty file")
    img = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ImageFileError(f"{p}: not an image OpenCV can read")
    if img.ndim == 2 or (img.ndim == 3 and img.shape[2] == 1):
        raise ImageFileError(f"{p}: one-channel image; a colour (RGB) image is needed")
    if img.size == 0:
        raise ImageFileError(f"{p}: zero-size image")
    if img.dtype != np.uint8:
        raise ImageFileError(f"{p}: {img.dtype} pixels; 8-bit colour is needed")
    code = cv2.COLOR_BGRA2RGB if img.shape[2] == 4 else cv2.COLOR_BGR2RGB
    return cv2.cvtColor(img, code)


def _theta_arg(s: str) -> float | str:
    if s == "auto":
        return s
    try:
        v = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--theta must be degrees in 0..180 or 'auto', got {s!r}") from None
    if not 0 <= v <= 180:
        raise argparse.ArgumentTypeError(f"--theta must be in 0..180 degrees, got {v}")
    return v


def register(sub: argparse._SubParsersAction, bench: argparse._SubParsersAction) -> None:
    p = sub.add_parser("detect", help="road masks, path and steering of images (JSON lines)")
    p.add_argument("images", nargs="+", metavar="IMAGE")
    p.add_argument("--method", choices=["colour", "intrinsic"], default=None, help="default: vision.method")
    p.add_argument(
        "--theta",
        type=_theta_arg,
        default=None,
        help="θ [deg] or 'auto' (one θ over all images); default vision.theta_deg, else auto",
    )
    p.add_argument("--tau", type=float, default=None, help="fixed threshold τ [0..255] instead of the adaptive one")
    p.add_argument("--out", required=True, help="directory for <stem>.png masks (255 road, 0 not)")
    p.set_defaults(func=run_detect)

    cal = sub.add_parser("calibrate", help="calibrate θ of the intrinsic image or the image-quality Gaussians")
    csub = cal.add_subparsers(dest="what", required=True, metavar="WHAT")
    t = csub.add_parser("theta", help="θ minimising the invariant's entropy over the images (Alg. 4.2)")
    t.add_argument("images", nargs="+", metavar="IMAGE")
    t.add_argument("--json", action="store_true", help='print {"theta_deg": ..., "entropy": [181 values]}')
    t.set_defaults(func=run_calibrate_theta)
    q = csub.add_parser("quality", help="fit the quality Gaussians (§4.4.1) from images marked good")
    q.add_argument("images", nargs="+", metavar="IMAGE")
    q.add_argument("--out", required=True, help="JSON file to write (use it as quality.model_file)")
    q.set_defaults(func=run_calibrate_quality)

    b = bench.add_parser(
        "vision", help="frames/s of the runtime's vision tick: frame -> mask -> path -> (ω, v) -> quality, one thread"
    )
    b.add_argument("--width", type=int, default=640)
    b.add_argument("--height", type=int, default=480)
    b.add_argument("--frames", type=int, default=300)
    b.add_argument("--json", action="store_true")
    b.set_defaults(func=run_bench)


def _vision(args: argparse.Namespace):
    from server.vision.facade import Vision

    s = Settings.load(getattr(args, "config", None))
    return s, Vision(s.vision, s.quality)


def run_detect(args: argparse.Namespace) -> int:
    s, vis = _vision(args)
    method = args.method or s.vision.method
    if args.tau is not None:
        if not 0 <= args.tau <= 255:
            raise ValueError(f"--tau must be in 0..255, got {args.tau}")
        vis.s = s.vision.model_copy(update={"threshold": "fixed", "tau": args.tau})
    # Independent images, not a stream: each learns its own colour table (no refresh across images).
    vis.s = vis.s.model_copy(update={"colour_refresh_frames": 1})
    images = [(Path(p), read_rgb(p)) for p in args.images]
    out = Path(args.out)
    inputs = {p.resolve() for p, _ in images}
    for p, _ in images:
        if (out / f"{p.stem}.png").resolve() in inputs:
            raise ValueError(
                f"{out / (p.stem + '.png')}: the mask would overwrite an input image; choose another --out"
            )
    out.mkdir(parents=True, exist_ok=True)
    if method == "intrinsic":
        theta = args.theta if args.theta is not None else s.vision.theta_deg
        if theta is None or theta == "auto":
            vis.calibrate([im for _, im in images])
        else:
            vis.theta_deg = float(theta)
    for p, rgb in images:
        r = vis.process(rgb, method)
        cv2.imwrite(str(out / f"{p.stem}.png"), r.mask * 255)
        print(
            json.dumps(
                {
                    "image": str(p),
                    "method": method,
                    "theta_deg": r.theta_deg,
                    "path_center_px": r.path.center_px,
                    "path_length_rows": r.path.length_rows,
                    "path_width_px": int(r.path.widths[-1]) if r.path.found else 0,
                    "omega": r.omega,
                    "v": r.v,
                    "quality": r.quality,
                    "mask": str(out / f"{p.stem}.png"),
                }
            )
        )
    return 0


def run_calibrate_theta(args: argparse.Namespace) -> int:
    from perception.vision.intrinsic import calibrate_theta

    theta, curve = calibrate_theta([read_rgb(p) for p in args.images])
    if args.json:
        print(json.dumps({"theta_deg": theta, "entropy": [round(float(e), 6) for e in curve]}))
    else:
        print(f"{theta:g}")
    return 0


def run_calibrate_quality(args: argparse.Namespace) -> int:
    from perception.vision.quality import fit
    from server.vision.facade import save_quality_model

    s = Settings.load(getattr(args, "config", None))
    q = s.quality
    model = fit(
        (read_rgb(p) for p in args.images),
        min_sigma=q.min_sigma,
        plateau=q.fit_plateau,
        clip_level=q.clip_level,
        min_sigma_clip=q.min_sigma_clip,
    )
    save_quality_model(model, args.out, fitted_from=len(args.images))
    out: dict[str, object] = {"mu_b": model.mu_b, "sigma_b": model.sigma_b}
    out.update(mu_c=model.mu_c, sigma_c=model.sigma_c)
    if model.b_range is not None and model.c_range is not None and model.clip_range is not None:
        out.update(b_range=list(model.b_range), c_range=list(model.c_range), clip_range=list(model.clip_range))
    print(json.dumps(out))
    return 0


def bench_vision(width: int = 640, height: int = 480, frames: int = 300, settings: Settings | None = None) -> dict:
    """Frames/s of exactly the runtime's vision tick, ``Vision.process`` (frame -> mask -> path ->
    (ω, v) -> image quality q; colour relearns its table every ``vision.colour_refresh_frames``;
    the invariant's equalisation for the viewers is the viewers' work now, timed apart as
    ``equalise_for_viewers``), over a stream of synthetic
    two-illuminant frames, cv2 single-threaded (``fps`` wall clock, ``cpu_fps`` per CPU second);
    then each stage alone (``stages_ms``: CPU time per call)."""
    from control.visual import steering
    from perception.vision.colour import colour_mask, learn_bottom_centre
    from perception.vision.image import bottom_centre
    from perception.vision.intrinsic import calibrate_theta, invariant_fast, shadow_pair_fast
    from perception.vision.pipeline import clean, display, equalise, threshold_fixed, threshold_roi, threshold_roi_pair
    from perception.vision.synthetic import render, true_theta_deg
    from server.vision.facade import Vision

    if width < 16 or height < 16 or frames < 1:
        raise ValueError("bench vision: need --width, --height >= 16 and --frames >= 1")
    cv2.setNumThreads(1)
    s = settings or Settings()
    vs = s.vision
    stream = [render(width, height, seed=k).rgb for k in range(1, 5)]  # 4 frames, each differs (noise, texture)
    rgb = stream[0]
    t0 = time.perf_counter()
    theta, _ = calibrate_theta(rgb)
    calibrate_ms = (time.perf_counter() - t0) * 1e3

    cpu_fps: dict[str, float] = {}

    def rate(method: str) -> float:
        vis = Vision(vs, s.quality, theta_deg=theta)  # a fresh stream: colour learns on its first frame
        vis.process(rgb, method)
        t, c = time.perf_counter(), time.process_time()
        for k in range(frames):
            vis.process(stream[k % len(stream)], method)
        cpu_fps[method] = round(frames / max(time.process_time() - c, 1e-9), 1)
        return frames / (time.perf_counter() - t)

    fps = {"colour": rate("colour"), "intrinsic": rate("intrinsic")}

    # each stage of Vision.process alone (Alg. 4.3, §4.3.1, Alg. 4.4, Eq. 4.17)
    vis = Vision(vs, s.quality, theta_deg=theta)
    det = vis.detector()
    p = det.params
    stages: dict[str, float] = {}
    repeats = max(20, frames // 3)

    def stage(name, f, n=repeats):  # CPU time of the process per call [ms]
        out = f()
        t = time.process_time()
        for _ in range(n):
            f()
        stages[name] = (time.process_time() - t) / n * 1e3
        return out

    blurred = stage("blur", lambda: cv2.GaussianBlur(rgb, det._ksize, p.blur_sigma))
    pair = p.mask_model == "shadow_pair" and p.threshold == "roi"
    if pair:  # the two shadow invariants (I, J) in one transform
        inv = stage("invariant", lambda: shadow_pair_fast(blurred, det._pair))
    else:
        inv = stage("invariant", lambda: invariant_fast(blurred, det._lut))
    stage("equalise_for_viewers", lambda: equalise(display(inv)))  # not in the tick: the viewers do it
    if pair:
        binary = stage("threshold", lambda: threshold_roi_pair(inv, p.roi_width, p.roi_height, p.roi_outside))
    elif p.threshold == "roi":  # on the invariant: equalisation is monotone and does not change the mask
        binary = stage("threshold", lambda: threshold_roi(inv, p.roi_width, p.roi_height, p.roi_outside))
    else:
        eq = equalise(inv)
        binary = stage("threshold", lambda: threshold_fixed(eq, p.tau, p.invert))
    roi = bottom_centre(binary.shape, p.roi_width, p.roi_height) if p.connected_to_roi else None
    mask = stage("open_contours", lambda: clean(binary, det._kernel, roi))
    path = stage("path", lambda: vis.path(mask))
    stage("steering", lambda: steering(path, vs.c_omega_rad_s, vs.c_v_m_s))
    learn = lambda: learn_bottom_centre(rgb, vs.colour_threshold, vs.roi_width_frac, vs.roi_height_frac)  # noqa: E731
    table = stage("colour_learn", learn, n=max(3, repeats // 10))
    stage("colour_lookup", lambda: colour_mask(rgb, table))
    stage("quality", lambda: vis.quality_model.quality_or_zero(rgb))
    return {
        "width": width,
        "height": height,
        "frames": frames,
        "threads": cv2.getNumThreads(),
        "fps": {k: round(v, 1) for k, v in fps.items()},
        "cpu_fps": cpu_fps,  # frames per CPU second of this process: what a busy shared machine hides in fps
        "colour_refresh_frames": vs.colour_refresh_frames,
        "stages_ms": {k: round(v, 4) for k, v in stages.items()},
        "calibrate_ms": round(calibrate_ms, 1),
        "theta_deg": theta,
        "theta_true_deg": round(true_theta_deg(), 2),  # of the synthetic two-illuminant scene
        "theta_error_deg": round(abs((theta - true_theta_deg() + 90) % 180 - 90), 2),
        "mask_model": vs.mask_model,
    }


def run_bench(args: argparse.Namespace) -> int:
    s = Settings.load(getattr(args, "config", None))
    r = bench_vision(args.width, args.height, args.frames, s)
    if args.json:
        print(json.dumps(r))
    else:
        print(
            f"colour {r['fps']['colour']:.0f} fps, intrinsic {r['fps']['intrinsic']:.0f} fps, "
            f"calibrate θ {r['calibrate_ms']:.0f} ms ({args.width}x{args.height}, 1 thread)"
        )
    return 0
